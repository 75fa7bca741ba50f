"""vehicles.disk_cache: a vehicle's designs come back from the disk as they were computed, a
changed number designs afresh, and a damaged or unwritable cache costs only the design."""

import dataclasses
import pickle

import numpy as np

from vehicles import build, disk_cache, registry

SPEC = registry.spec("quad_electric")


def _counting(value):
    calls = []

    def compute():
        calls.append(1)
        return value

    return compute, calls


def test_a_value_is_computed_once_and_a_changed_spec_is_computed_again(tmp_path, monkeypatch):
    monkeypatch.setenv("UAM_DET_CACHE", str(tmp_path))
    compute, calls = _counting({"gain": np.arange(3.0)})
    first = disk_cache.cached("test", SPEC, compute)
    again = disk_cache.cached("test", SPEC, compute)
    assert len(calls) == 1 and np.array_equal(again["gain"], first["gain"])
    heavier = dataclasses.replace(SPEC, gross_mass=SPEC.gross_mass + 1.0)
    disk_cache.cached("test", heavier, compute)
    assert len(calls) == 2 and len(list((tmp_path / "designs").glob("quad_electric-test-*.pkl"))) == 2


def test_a_damaged_file_is_computed_again_and_an_unwritable_cache_still_answers(tmp_path, monkeypatch):
    monkeypatch.setenv("UAM_DET_CACHE", str(tmp_path))
    compute, calls = _counting([1.0, 2.0])
    disk_cache.cached("test", SPEC, compute)
    (path,) = (tmp_path / "designs").glob("*.pkl")
    path.write_bytes(path.read_bytes()[:10])  # a partial file
    assert disk_cache.cached("test", SPEC, compute) == [1.0, 2.0] and len(calls) == 2
    assert disk_cache.cached("test", SPEC, compute) == [1.0, 2.0] and len(calls) == 2  # rewritten whole
    blocked = tmp_path / "file"
    blocked.write_text("not a folder")
    monkeypatch.setenv("UAM_DET_CACHE", str(blocked))
    assert disk_cache.cached("test", SPEC, compute) == [1.0, 2.0] and len(calls) == 3
    assert not list(tmp_path.glob("**/*.tmp"))


def test_the_least_recently_used_designs_beyond_the_limit_are_removed(tmp_path, monkeypatch):
    import os

    monkeypatch.setenv("UAM_DET_CACHE", str(tmp_path))
    specs = [dataclasses.replace(SPEC, gross_mass=SPEC.gross_mass + k) for k in range(4)]
    compute, calls = _counting(np.zeros(1000))  # ~8 kB a file
    for k, s in enumerate(specs[:3]):
        disk_cache.cached("test", s, compute)
        for p in (tmp_path / "designs").glob("*.pkl"):  # older files, one second apart
            os.utime(p, (p.stat().st_mtime - 10, p.stat().st_mtime - 10))
    size = next((tmp_path / "designs").glob("*.pkl")).stat().st_size
    disk_cache.cached("test", specs[0], compute)  # read: the first is now the most recent
    assert len(calls) == 3
    monkeypatch.setattr(disk_cache, "MAX_BYTES", 3 * size)
    disk_cache.cached("test", specs[3], compute)  # a fourth: one must go, the least recently used
    left = len(list((tmp_path / "designs").glob("*.pkl")))
    assert left == 3 and len(calls) == 4
    disk_cache.cached("test", specs[0], compute)  # kept
    disk_cache.cached("test", specs[2], compute)  # kept
    assert len(calls) == 4
    disk_cache.cached("test", specs[1], compute)  # the one removed: designed again
    assert len(calls) == 5


def test_designs_come_back_from_the_disk_bit_for_bit():
    """Every array of the quadrotor's designs (trims, linearisations, gains, allocation tables)
    and every number of its envelopes survives the round trip."""
    for value in (build.designs(SPEC), build.envelopes(SPEC)):
        back = pickle.loads(pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL))
        assert _numbers(value) > 20 and _same(value, back)


def _numbers(x) -> int:
    """How many numbers are in x (arrays, scalars), through dataclasses and sequences."""
    if dataclasses.is_dataclass(x):
        return sum(_numbers(getattr(x, f.name)) for f in dataclasses.fields(x))
    if isinstance(x, (tuple, list)):
        return sum(_numbers(v) for v in x)
    return np.size(x) if isinstance(x, (np.ndarray, float, int, np.generic)) else 0


def _same(x, y) -> bool:
    if type(x) is not type(y):
        return False
    if dataclasses.is_dataclass(x):
        return all(_same(getattr(x, f.name), getattr(y, f.name)) for f in dataclasses.fields(x))
    if isinstance(x, (tuple, list)):
        return len(x) == len(y) and all(_same(a, b) for a, b in zip(x, y))
    if isinstance(x, (np.ndarray, np.generic, float)):
        return bool(np.array_equal(x, y, equal_nan=True))
    return x == y


def test_an_edited_model_file_changes_the_digest(tmp_path):
    root = tmp_path / "models"
    (root / "sub").mkdir(parents=True)
    (root / "a.py").write_text("X = 1\n")
    (root / "sub" / "b.py").write_text("Y = 2\n")
    (root / "notes.txt").write_text("not code")
    before = disk_cache.source_digest((root,))
    (root / "notes.txt").write_text("edited, still not code")
    assert disk_cache.source_digest((root,)) == before
    (root / "sub" / "b.py").write_text("Y = 3\n")
    assert disk_cache.source_digest((root,)) != before
    assert len(disk_cache.code_digest()) == 64


def _design_slowly(folder: str, log: str) -> None:
    """One process's request of a design that takes 3 s, logging each time it is computed."""
    import os
    import time

    os.environ["UAM_DET_CACHE"] = folder

    def compute():
        with open(log, "a") as f:
            f.write("computed\n")
        time.sleep(3.0)
        return "design"

    assert disk_cache.cached("test", SPEC, compute) == "design"


def test_two_processes_asking_at_once_design_once(tmp_path):
    import multiprocessing

    log = tmp_path / "log"
    ctx = multiprocessing.get_context("spawn")
    procs = [ctx.Process(target=_design_slowly, args=(str(tmp_path), str(log))) for _ in range(2)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(60)
    assert [p.exitcode for p in procs] == [0, 0]
    assert log.read_text().count("computed") == 1
