"""`det run` refuses a bad study before its set-up: every file it names opened and decoded
once, unknown names listed, a step the models do not justify, more devices than cores, a plan
above its budget; each exits 2 naming the study file, line and key, with no traceback."""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from uam_det import cli as det_cli
from det import workload
from det.engine import run_study
from det.progress import NoProgress
from det.study import MIN_DT, load_study, usable_cpus
from sim_jax.faults import Component as C
from sim_jax.mission import phase_labels
from tests.fake_sim import FakeSim
from tests.test_engine import MODES, TINY

ROOT = Path(__file__).resolve().parents[1]
FLAGSHIP = (ROOT / "studies" / "quad_electric.toml").read_text()
LONG = "a" * 300 + ".csv"


def _variant(old: str, new: str) -> str:
    assert old in FLAGSHIP, old
    return FLAGSHIP.replace(old, new, 1)


# name -> (study text, key refused, words of the message); the five of the issue first
BAD = {
    "name too long": (_variant('catalog = "default"', f'fmeca = "{LONG}"'), "faults.fmeca", "File name too long"),
    "unknown vehicle": (_variant('[vehicle]\nname = "quad_electric"', '[vehicle]\nname = "quad_electrik"'),
                        "vehicle.name", "known: hexa_vp, hexa_vrpm"),
    "step too small": (_variant("dt = 0.1 ", "dt = 1e-9 "), "run.dt", "smallest step the models justify"),
    "misspelt phase": (_variant("cruise = 3 ", "cruse = 3 "), "branching.phase_intervals.cruse",
                       "phases: takeoff, hover_2, climb, cruise"),
    "too many devices": (_variant("devices = 2 ", "devices = 1000 "), "run.devices", "CPUs"),
    "missing file": (_variant('catalog = "default"', 'fmeca = "nope.csv"'), "faults.fmeca", "No such file"),
    "a directory": (_variant('catalog = "default"', 'fmeca = "folder"'), "faults.fmeca", "Is a directory"),
    "not utf-8": (_variant('catalog = "default"', 'fmeca = "latin1.csv"'), "faults.fmeca", "not UTF-8"),
    "fault tree missing": (_variant('catalog = "default"', 'fmeca = "ok.csv"\nfta = ["gates.csv"]'),
                           "faults.fta", "No such file"),
    "hover of no time": (_variant('[mission]\nname = "ndarc"', '[mission]\nname = "hover:0"'),
                         "mission.name", "hover time must be positive"),
    "unknown mission": (_variant('[mission]\nname = "ndarc"', '[mission]\nname = "ndark"'),
                        "mission.name", "ndarc | ndarc:leg2 | hover:SECONDS"),
    "unknown catalog": (_variant('catalog = "default"', 'catalog = "nasa"'), "faults.catalog", '"default"'),
    "unknown wind part": (_variant('[mission]\nname = "ndarc"', '[mission]\nname = "ndarc"\nwind = "stedy=3,0"'),
                          "mission.wind", "calm, steady=, gust=, turbulence="),
    "bad wind number": (_variant('[mission]\nname = "ndarc"', '[mission]\nname = "ndarc"\nwind = "gust=0,6,0@x+4"'),
                        "mission.wind", "'x' is not a number"),
}
NO_JAX = ("name too long", "unknown vehicle", "step too small", "misspelt phase", "too many devices",
          "missing file", "a directory", "not utf-8", "hover of no time", "unknown wind part")


def _write(tmp_path: Path, text: str) -> Path:
    (tmp_path / "folder").mkdir(exist_ok=True)
    (tmp_path / "latin1.csv").write_bytes("mode_id,r\u00e9f\n".encode("latin-1"))
    (tmp_path / "ok.csv").write_bytes((ROOT / "fault_catalog" / "data" / "quad_electric_fmeca.csv").read_bytes())
    path = tmp_path / "study.toml"
    path.write_text(text)
    return path


def _line_of(text: str, key: str) -> int:
    """1-based line where dotted ``key`` is written (below its table's header)."""
    table, last = key.rsplit(".", 1)
    lines = text.splitlines()
    start = lines.index(f"[{table}]")
    return next(i for i, s in enumerate(lines[start:], start + 1) if s.strip().startswith((last + " ", last + "=")))


@pytest.fixture
def no_set_up(monkeypatch):
    """Fail the test if det run gets as far as building the simulator."""
    def refuse(*a, **k):
        raise AssertionError("the set-up was reached")

    monkeypatch.setattr(det_cli, "_simulator", refuse)


@pytest.mark.parametrize("case", BAD)
def test_a_bad_study_exits_2_naming_file_line_and_key(tmp_path, capsys, det_cli_env, no_set_up, case):
    text, key, words = BAD[case]
    path = _write(tmp_path, text)
    assert det_cli.main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert f"{path}:{_line_of(text, key)}: [{key}]" in err, err
    assert words in err and "Traceback" not in err, err
    assert not (tmp_path / "out").exists()


def test_an_empty_selection_is_refused_at_its_key(tmp_path, capsys, det_cli_env, no_set_up):
    text = _variant('catalog = "default"', 'catalog = "default"\ninclude = ["warp_drive*"]')
    path = _write(tmp_path, text)
    assert det_cli.main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert f"{path}:{_line_of(text, 'faults.include')}: [faults.include] include/exclude leave no fault mode" in err


def test_a_file_without_read_permission(tmp_path, capsys, det_cli_env, no_set_up, monkeypatch):
    """As root every file is readable, so the refusal of the operating system is simulated."""
    path = _write(tmp_path, _variant('catalog = "default"', 'fmeca = "ok.csv"'))
    locked, read = (tmp_path / "ok.csv").resolve(), Path.read_bytes

    def read_bytes(self):
        if self.resolve() == locked:
            raise PermissionError(13, "Permission denied", str(self))
        return read(self)

    monkeypatch.setattr(Path, "read_bytes", read_bytes)
    assert det_cli.main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert f"[faults.fmeca] {locked}: cannot open: Permission denied" in err, err


def test_devices_on_the_command_line_above_the_cpus(tmp_path, capsys, det_cli_env, no_set_up):
    path = _write(tmp_path, FLAGSHIP)
    assert det_cli.main(["run", str(path), "--devices", str(usable_cpus() + 1), "--out", str(tmp_path / "o")]) == 2
    assert f"this machine's {usable_cpus()} CPUs" in capsys.readouterr().err


def test_the_smallest_step_is_accepted(tmp_path):
    path = _write(tmp_path, _variant("dt = 0.1 ", f"dt = {MIN_DT} "))
    assert load_study(path).run.dt == MIN_DT


def test_name_errors_are_found_without_starting_jax(tmp_path):
    """The commonest mistakes cost no import of the models (a fresh process: no JAX loaded)."""
    paths = []
    for case in NO_JAX:
        folder = tmp_path / case.replace(" ", "_")
        folder.mkdir()
        paths.append(str(_write(folder, BAD[case][0])))
    code = (
        "import sys\nfrom uam_det.cli import main\n"
        f"codes = [main(['run', p, '--out', p + '.out']) for p in {paths!r}]\n"
        "print(codes, 'jax' in sys.modules)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.stdout.strip() == f"{[2] * len(paths)} False", done.stdout + done.stderr
    assert "Traceback" not in done.stderr


@pytest.mark.parametrize("mission", ["ndarc", "ndarc:leg2", "hover:60"])
def test_phase_labels_are_the_nominal_flights(mission, leg2, hover_sim):
    """The labels known without flying are those the flown nominal gives (the engine's windows)."""
    if mission == "ndarc":
        assert phase_labels("ndarc") == phase_labels("ndarc:leg2")  # the same leg twice
        return
    sim = leg2 if mission == "ndarc:leg2" else hover_sim
    assert phase_labels(mission) == tuple(dict.fromkeys(p.label for p in sim.phases()))


def _tiny(**run):
    s = load_study(TINY)
    return dataclasses.replace(s, run=dataclasses.replace(s.run, **run))


@pytest.mark.parametrize("survivable", [True, False])
def test_the_planned_work_is_what_the_engine_flies(tmp_path, survivable):
    """Depth 1 exactly; depth 2 its bound when every branch survives (no rotor-shaft break:
    every fake fault is minor, major or critical), less when some do not; branch-steps from
    each onset to the mission's end."""
    modes = [m for m in MODES if m.component != C.RSHAFT] if survivable else MODES
    s, sim = _tiny(), FakeSim()
    work = workload.planned(s, sim, modes)
    out = run_study(s, sim, modes, tmp_path / "run", progress=NoProgress())
    man = json.loads((out / "manifest.json").read_text())
    flown = tuple(v for k, v in sorted(man["branches_per_depth"].items()) if int(k) > 0)
    assert work.complete and work.branches[0] == flown[0]
    assert (work.branches[1] == flown[1]) if survivable else (work.branches[1] > flown[1])
    if survivable:  # then the engine flies just the branches planned
        b = pq.read_table(out / "branches.parquet").to_pandas()
        planned_s = math.fsum(sim.mission_time_s - t for t in b[b.depth > 0].t_branch)
        assert work.branch_steps == pytest.approx(planned_s / sim.dt_s, rel=1e-9)


def test_a_plan_above_the_budget_is_refused_before_flying(tmp_path, capsys, det_cli_env, monkeypatch):
    text = TINY.read_text().replace("[run]\n", "[run]\nmax_branch_steps = 1000\n")
    path = tmp_path / "tiny.toml"
    path.write_text(text)
    monkeypatch.setattr(det_cli, "_simulator", lambda *a, **k: FakeSim())

    def refuse(*a, **k):
        raise AssertionError("the study was flown")

    monkeypatch.setattr("det.engine.run_study", refuse)
    monkeypatch.setenv("UAM_DET_CACHE", str(tmp_path / "cache"))
    assert det_cli.main(["run", str(path), "--out", str(tmp_path / "out"), "--no-report"]) == 2
    cap = capsys.readouterr()
    assert "planned: at most" in cap.out and "branch-steps" in cap.out
    assert f"{path}:{_line_of(text, 'run.max_branch_steps')}: [run.max_branch_steps] the plan needs" in cap.err
    assert "Traceback" not in cap.err


def test_a_finished_run_leaves_its_rate_for_the_next_estimate(tmp_path, monkeypatch):
    monkeypatch.setenv("UAM_DET_CACHE", str(tmp_path / "cache"))
    rate, source = workload.remembered_rate("quad_electric", 2)
    assert rate == workload.REFERENCE_RATE and "estimate" in source
    workload.remember_rate({"vehicle": "quad_electric", "devices": 2, "planned": {"branch_steps": 9e6}, "wall_time_s": 18.0})
    workload.remember_rate({"vehicle": "quad_electric", "devices": 2, "planned": {"branch_steps": 1e6}, "wall_time_s": 1.0,
                            "resumed": True})  # a resumed run flew only part of its steps: not kept
    rate, source = workload.remembered_rate("quad_electric", 2)
    assert rate == pytest.approx(5e5) and "last run on this machine" in source
    assert workload.remembered_rate("quad_electric", 1)[0] == workload.REFERENCE_RATE


def test_every_vehicle_name_is_its_modules_spec():
    """registry.NAMES is checked without importing the vehicles: each must name its module's SPEC."""
    from vehicles import registry

    assert [registry.spec(n).name for n in registry.NAMES] == list(registry.NAMES)
    assert list(registry.VEHICLES) == list(registry.NAMES)
