"""docs/query.md: its pandas block (and its SQL, where DuckDB is installed) run on a generated
run folder in the `det run` format and give the numbers the report's tables are made of."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

from tests.big_run import MISSION_S, write_big_run

DOC = Path(__file__).resolve().parents[1] / "docs" / "query.md"


def _block(lang: str) -> str:
    return re.search(rf"```{lang}\n(.*?)```", DOC.read_text(), re.S).group(1)


@pytest.fixture()
def in_results(tmp_path, monkeypatch):
    run = write_big_run(tmp_path / "results" / "quad_electric", n_windows=4, n_children=3)
    monkeypatch.chdir(tmp_path)
    return run


def test_pandas_block_gives_top_paths_and_class_mass_per_phase(in_results, capsys):
    scope: dict = {}
    exec(_block("python"), scope)
    top, per_phase, leaves = scope["top"], scope["per_phase"], scope["leaves"]
    cat = leaves[leaves["outcome"] == "catastrophic"]
    assert len(top) == 10 and top["per_fh"].is_monotonic_decreasing
    assert top["per_fh"].iloc[0] == cat["leaf_probability"].max() / (MISSION_S / 3600)
    assert math.isclose(per_phase.to_numpy().sum(), 1.0, rel_tol=1e-12)  # nothing pruned here
    assert "catastrophic" in capsys.readouterr().out


def test_sql_block_runs_in_duckdb(in_results):
    duckdb = pytest.importorskip("duckdb", reason="DuckDB not installed (pip install duckdb)")
    statements = [s for s in _block("sql").split(";") if s.strip()]
    top, per_phase, rshaft = (duckdb.sql(s).df() for s in statements)
    assert len(top) == 10 and top["per_fh"].is_monotonic_decreasing
    assert math.isclose(per_phase.drop(columns="phase").sum().sum(), 1.0, rel_tol=1e-12)
    assert rshaft["per_flight"].sum() > 0
