"""Run folder I/O: atomic writes, per-batch commits, resume keys."""

import os

import numpy as np
import pyarrow as pa
import pytest

from det import schema
from det.results import (
    RunFolderError,
    RunStore,
    atomic_write,
    result_arrays,
    result_table,
    write_text,
)


def test_atomic_write_keeps_the_old_file_when_writing_fails(tmp_path):
    p = tmp_path / "a.txt"
    write_text(p, "old")

    def broken(tmp):
        tmp.write_text("half")
        raise OSError("disk full")

    with pytest.raises(OSError):
        atomic_write(p, broken)
    assert p.read_text() == "old" and sorted(x.name for x in tmp_path.iterdir()) == ["a.txt"]


def parts(n=3):
    ids = np.arange(1, n + 1)
    metrics = {m: np.linspace(0.0, 1.0, n) for m, _, _ in schema.METRICS}
    table = result_table(ids, metrics, np.ones(n, bool), np.ones(n, bool), np.zeros(n, np.int8))
    leaves = [np.arange(2 * n, dtype=np.float32).reshape(n, 2), np.ones(n)]
    return table, leaves


def test_commit_load_round_trip(tmp_path):
    store = RunStore(tmp_path, "study text", resume=False)
    table, leaves = parts()
    store.commit("d1_b00000", table, leaves)
    store.close()
    again = RunStore(tmp_path, "study text", resume=True)
    assert again.resumed and again.has("d1_b00000") and not again.has("d1_b00001")
    t2, l2 = again.load("d1_b00000")
    assert t2.equals(table) and all(
        np.array_equal(a, b) and a.dtype == b.dtype for a, b in zip(l2, leaves)
    )
    res = result_arrays(t2)
    assert res["branch_id"].tolist() == [1, 2, 3] and res["mitigation"].dtype == np.int8


def test_zero_children_batch_round_trips(tmp_path):
    store = RunStore(tmp_path, "k", resume=False)
    table, _ = parts(1)
    store.commit("d2_b00000", table, [np.zeros((0, 4))])
    store.close()
    assert RunStore(tmp_path, "k", resume=True).load("d2_b00000")[1][0].shape == (0, 4)


def test_resume_with_another_study_is_refused_and_fresh_runs_clear_parts(tmp_path):
    store = RunStore(tmp_path, "study A", resume=False)
    store.commit("d0_b00000", *parts())
    store.close()
    with pytest.raises(RunFolderError, match="study changed"):
        RunStore(tmp_path, "study B", resume=True)
    fresh = RunStore(tmp_path, "study A", resume=False)
    assert not fresh.has("d0_b00000") and list((tmp_path / "parts").iterdir()) == []


def test_result_table_types_follow_the_schema():
    table, _ = parts()
    for name, _, _ in schema.METRICS:
        assert table.schema.field(name).type == pa.float64()
    assert table.schema.field("branch_id").type == pa.int64()


def test_every_column_is_documented():
    from pathlib import Path

    from det.results import BRANCHES

    doc = (Path(__file__).resolve().parent.parent / "docs" / "parquet.md").read_text()
    for sch in (BRANCHES, schema.EVENTS, schema.SUMMARY, schema.MODES, schema.EXPOSURE,
                schema.UNCERTAINTY, schema.RATE_IMPORTANCE):
        for f in sch:
            assert f"| `{f.name}` |" in doc, f.name


def test_fresh_run_removes_the_files_of_an_earlier_run(tmp_path):
    for name in ("manifest.json", "branches.parquet", "timeseries/branch_000007.parquet"):
        (tmp_path / name).parent.mkdir(exist_ok=True)
        (tmp_path / name).write_text("old")
    (tmp_path / "notes.txt").write_text("mine")
    RunStore(tmp_path, "k", resume=False)
    files = sorted(p.name for p in tmp_path.rglob("*") if p.is_file())
    assert files == [".det-run.lock", "notes.txt"]  # the lock file stays (flock is released)


def test_a_second_store_on_a_folder_in_use_is_refused_until_the_first_closes(tmp_path):
    first = RunStore(tmp_path, "k", resume=False)
    with pytest.raises(RunFolderError, match=f"in use by another det run \\(pid {os.getpid()}\\)"):
        RunStore(tmp_path, "k", resume=True)
    first.close()
    with RunStore(tmp_path, "k", resume=True) as again:  # the lock file left behind is no lock
        assert (tmp_path / ".det-run.lock").exists() and not again.done
