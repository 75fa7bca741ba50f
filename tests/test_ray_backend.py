"""det.ray_backend on a local Ray cluster started here (ray.init(num_cpus=4), one per module):
the same tables as the local backend, bit for bit (the JAX simulator on a 60 s hover, the
actors flying 16-slot one-device programs, the local run 32: sim_jax/linalg.py says which agree;
`-m slow`); with
the fake simulator (tests/fake_sim.py) in the actors: `det run --backend ray` gives the local
tables, an actor process killed mid-flight changes nothing and its rows are counted once, and
--resume works across backends."""

from __future__ import annotations

import json
import os
import signal
import sys
import threading
import time
from functools import partial
from pathlib import Path

import pyarrow.parquet as pq
import pytest

ray = pytest.importorskip("ray", reason="ray is not installed: pip install -e '.[ray]'")

from det import runner  # noqa: E402
from uam_det import cli  # noqa: E402
from det.engine import run_study  # noqa: E402
from det.progress import NoProgress  # noqa: E402
from det.ray_backend import RaySimulator  # noqa: E402
from det.study import load_study  # noqa: E402
from fault_catalog.catalog import load_default_catalog  # noqa: E402
from tests.fake_det import ReportingFakeSim, SlowFakeSim, prebuilt  # noqa: E402
from tests.fake_sim import FakeSim  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
TABLES = ("branches.parquet", "events.parquet", "summary.parquet", "exposure.parquet")
FAKE_STUDY = ROOT / "tests" / "data" / "ray_fake_study.toml"
REAL_STUDY = ROOT / "tests" / "data" / "ray_real_study.toml"


class Counter(NoProgress):
    """Progress that keeps the branches reported ended, and the smallest report."""

    def __init__(self):
        self.done, self.least = 0, 0

    def advance(self, n: int, note: str = "") -> None:
        self.done, self.least = self.done + n, min(self.least, n)


@pytest.fixture(scope="module")
def cluster():
    # 4 logical CPUs: the module-scoped two-actor pool and a test's own two actors fit together
    ray.init(num_cpus=4, include_dashboard=False, log_to_driver=False,
             runtime_env={"env_vars": {"PYTHONPATH": str(ROOT)}})
    yield
    ray.shutdown()


@pytest.fixture(scope="module")
def fake_pool(cluster, tmp_path_factory):
    """Two actors flying the fake simulator, 0.2 s a call; ``pool.flags``: see ReportingFakeSim."""
    flags = tmp_path_factory.mktemp("flags")
    pool = RaySimulator(partial(ReportingFakeSim, 0.2, flags), slots=8, actors=2)
    pool.flags = flags
    yield pool
    pool.close()


def _study(path: Path):
    study = load_study(path)
    return study, list(load_default_catalog(study.vehicle.name).modes)


def _same_tables(a: Path, b: Path) -> None:
    for name in TABLES:
        assert pq.read_table(a / name).equals(pq.read_table(b / name)), name


@pytest.mark.slow  # 25-40 s (actors start, load the compiled programs, fly): past CI's budget
def test_ray_gives_the_local_tables_bit_for_bit(tmp_path, cluster, hover_sim, monkeypatch):
    study, modes = _study(REAL_STUDY)
    # the actors get the session's simulator (trimmed once, its programs in the cache), 16 slots
    pool = RaySimulator(partial(prebuilt, hover_sim), slots=8, actors=2)
    monkeypatch.setattr(hover_sim, "batch_size", 32)  # the local run flies another pool's program
    try:
        run_study(study, hover_sim, modes, tmp_path / "local", progress=NoProgress())
        run_study(study, pool, modes, tmp_path / "ray", progress=NoProgress())
    finally:
        pool.close()
    _same_tables(tmp_path / "local", tmp_path / "ray")
    branches = pq.read_table(tmp_path / "ray" / "branches.parquet").to_pandas()
    assert {"catastrophic", "minor"} <= set(branches["outcome"])  # a study that can differ
    assert (pool.rows_per_actor > 0).all()  # both actors flew rows


def test_det_run_backend_ray(tmp_path, cluster, monkeypatch, det_cli_env, capsys):
    """`det run --backend ray` (the fake simulator in the actors) writes the local run's tables."""
    monkeypatch.setattr(runner, "JaxSimulator", SlowFakeSim)
    monkeypatch.setenv("FAKE_DET_DELAY_S", "0")
    args = ["run", str(FAKE_STUDY), "--no-report", "--out"]
    assert cli.main([*args, str(tmp_path / "local")]) == 0
    assert cli.main([*args, str(tmp_path / "ray"), "--backend", "ray", "--actors", "2"]) == 0
    _same_tables(tmp_path / "local", tmp_path / "ray")
    command = json.loads((tmp_path / "ray" / "manifest.json").read_text())["command"]
    assert "--backend ray" in command
    monkeypatch.setitem(sys.modules, "det.ray_backend", None)  # as if Ray were not installed
    assert cli.main([*args, str(tmp_path / "none"), "--backend", "ray"]) == 2
    assert 'pip install -e ".[ray]"' in capsys.readouterr().err


def test_an_actor_killed_mid_study_changes_nothing(tmp_path, fake_pool):
    study, modes = _study(FAKE_STUDY)
    run_study(study, FakeSim(), modes, tmp_path / "local", progress=NoProgress())
    calls, flags = fake_pool.calls, fake_pool.flags

    deadline = time.monotonic() + 120.0  # a run that outpaces the killer fails, it does not hang

    def kill() -> None:  # the first actor to start flying once the second batch has gone out
        while fake_pool.calls < calls + 2 and time.monotonic() < deadline:
            time.sleep(0.005)
        (flags / "arm").touch()
        while not (pids := [p for p in flags.iterdir() if p.name != "arm"]) and time.monotonic() < deadline:
            time.sleep(0.005)
        (flags / "arm").unlink()
        if pids:
            os.kill(int(pids[0].name), signal.SIGKILL)  # amid its 0.2 s flight

    killer, count = threading.Thread(target=kill), Counter()
    killer.start()
    run_study(study, fake_pool, modes, tmp_path / "ray", progress=count)
    killer.join(timeout=150.0)
    _same_tables(tmp_path / "local", tmp_path / "ray")
    assert sorted(len(i) for i in fake_pool.incarnations) == [1, 2]  # one actor was restarted
    assert fake_pool.reflown == 1  # the share it was flying when killed, and only that one
    n = pq.read_metadata(tmp_path / "ray" / "branches.parquet").num_rows
    # every branch reported ended once: a re-flown share's reports are not counted twice (the
    # engine would then take the excess back with a negative report at the batch's end)
    assert count.done == n and count.least >= 0


class Interrupting:
    """A simulator whose call number ``at`` is interrupted (Ctrl-C) before it flies."""

    def __init__(self, sim, at: int):
        self.sim, self.at, self.calls = sim, at, 0

    def __getattr__(self, name):
        return getattr(self.sim, name)

    def run(self, *args, **kwargs):
        self.calls += 1
        if self.calls == self.at:
            raise KeyboardInterrupt
        return self.sim.run(*args, **kwargs)


@pytest.mark.parametrize("first", ["local", "ray"])
def test_resume_across_backends(tmp_path, fake_pool, first):
    study, modes = _study(FAKE_STUDY)
    run_study(study, FakeSim(), modes, tmp_path / "clean", progress=NoProgress())
    sims = {"local": FakeSim(), "ray": fake_pool}
    out = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt):
        run_study(study, Interrupting(sims[first], 4), modes, out, progress=NoProgress())
    assert len(list((out / "parts").glob("*.parquet"))) == 3  # three batches were committed
    second = sims["ray" if first == "local" else "local"]
    run_study(study, second, modes, out, resume=True, progress=NoProgress())
    _same_tables(tmp_path / "clean", out)


def test_ray_flies_sampled_parameters_and_hazards_as_the_local_backend(tmp_path, cluster):
    """A study with wind samples (each row names its sample) and a winding-temperature hazard
    (each result carries its hazard knots): the Ray backend writes the local tables."""
    import dataclasses

    from det.study import parse_study
    from det.tree import hazard_channels
    from fault_catalog.hazard import Hazard
    from fault_catalog.modes import FaultMode
    from sim_jax import hazard as hz
    from sim_jax.faults import Component, Effect
    from tests.fake_sim import WindFakeSim

    tiny = ROOT / "tests" / "data" / "tiny_study.toml"
    s = parse_study(tiny.read_text() + '\n[uncertainty.parameters]\nsamples = 3\n'
                    'wind_speed_mps = {dist = "uniform", low = 0, high = 10}\n', tmp_path / "s.toml")
    s = dataclasses.replace(s, branching=dataclasses.replace(s.branching, max_depth=2, probability_cutoff=0.0))
    winding = Hazard(hz.Model.ARRHENIUS, hz.Driver.WINDING_TEMP, 1.0, 350.0)
    modes = [FaultMode(f"EM-{i + 1}", Component.MOTOR, i, Effect.NO_TORQUE, 2e-4, hazard=winding) for i in range(2)]
    make = partial(WindFakeSim, hazard_channels=hazard_channels(modes), drive_temp=(360.0, 380.0))
    pool = RaySimulator(partial(prebuilt, make()), slots=8, actors=2)
    try:
        run_study(s, make(), modes, tmp_path / "local", progress=NoProgress())
        run_study(s, pool, modes, tmp_path / "ray", progress=NoProgress())
    finally:
        pool.close()
    _same_tables(tmp_path / "local", tmp_path / "ray")
    assert pq.read_table(tmp_path / "ray" / "samples.parquet").equals(pq.read_table(tmp_path / "local" / "samples.parquet"))
    assert pq.read_table(tmp_path / "ray" / "branches.parquet").column("sample").to_pylist().count(2) > 1
