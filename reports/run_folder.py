"""Read a finished study run folder (DESIGN.md 7) into plain tables for the report.

The report is built from these files alone, never from in-memory state, so `det report DIR`
gives the same page as the end of `det run`. Optional parts (static-vs-dynamic table, fault-tree
result, time series) are ``None`` / empty when the folder does not have them.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace

import pandas as pd
import pyarrow.parquet as pq

from det.outcomes import Outcome
from det.sensitivity import COLUMNS
from det.schema import (
    BRANCHES,
    EVENTS,
    MODES,
    PARAMETER_UNCERTAINTY,
    RATE_IMPORTANCE,
    SUMMARY,
    UNCERTAINTY,
    flips_schema,
    samples_schema,
)

MANIFEST_KEYS = (
    "vehicle",
    "mission",
    "mission_time_s",
    "pruned_probability",
    "errored_probability",
    "n_branches",
)
SAMPLES_CORE = samples_schema([])  # the columns every samples.parquet has (+ one per quantity)
FLIPS_CORE = flips_schema([])
SENSITIVITIES = SimpleNamespace(names=COLUMNS)  # det sensitivity's table: its columns
_BRANCH_TS = re.compile(r"branch_(\d+)\.parquet$")


class ReportInputError(ValueError):
    """A run folder that cannot be reported on: the message names the file and the field."""


@dataclass
class RunData:
    """Everything the report shows, as read from one run folder."""

    run_dir: Path
    manifest: dict
    study_text: str  # study.toml as resolved by the run ("" if absent)
    branches: pd.DataFrame  # BRANCHES schema
    events: pd.DataFrame  # EVENTS schema
    summary: pd.DataFrame  # SUMMARY schema
    nominal: pd.DataFrame | None  # DESIGN.md 13 columns of the no-fault flight
    branch_ts: dict[int, pd.DataFrame] = field(default_factory=dict)  # branch_id -> time series
    static_dynamic: pd.DataFrame | None = None  # per failure mode: beta vs measured fractions
    fta: dict | None = None  # fault-tree top event, probability, cut sets, importance
    modes: pd.DataFrame | None = None  # MODES schema: the rates flown, their EFs and sources
    uncertainty: pd.DataFrame | None = None  # UNCERTAINTY schema: bands per class
    rate_importance: pd.DataFrame | None = None  # RATE_IMPORTANCE schema
    samples: pd.DataFrame | None = None  # det.schema.samples_schema: parameter samples (hybrid DET)
    parameter_spread: pd.DataFrame | None = None  # PARAMETER_UNCERTAINTY schema
    flips: pd.DataFrame | None = None  # det.schema.flips_schema: paths whose class depends on the sample
    sensitivities: pd.DataFrame | None = None  # det.sensitivity.COLUMNS: boundaries and their derivatives

    @property
    def mission_hours(self) -> float:
        """Mission duration [h] used to turn per-flight into per-flight-hour probabilities."""
        return float(self.manifest["mission_time_s"]) / 3600.0

    @property
    def study_name(self) -> str:
        return str(self.manifest.get("study", self.manifest.get("name", self.run_dir.name)))

    @property
    def leaves(self) -> pd.DataFrame:
        """Leaves, with the probability they hold as leaves in ``abs_probability``. A `det run`
        table has ``leaf_probability``: a branch with children keeps its "no further fault"
        remainder as its own leaf (docs/parquet.md). Without it, the ``is_leaf`` rows."""
        b = self.branches
        if "leaf_probability" not in b:
            return b[b["is_leaf"]]
        held = b[b["is_leaf"] | (b["leaf_probability"] > 0)]
        return held.assign(abs_probability=held["leaf_probability"])


def _read_table(path: Path, schema) -> pd.DataFrame:
    if not path.is_file():
        raise ReportInputError(f"{path}: missing (a finished run folder has it, DESIGN.md 7)")
    table = pq.read_table(path)
    missing = [n for n in schema.names if n not in table.column_names]
    if missing:
        raise ReportInputError(f"{path}: missing column(s) {', '.join(missing)}")
    return table.to_pandas()


def _optional_table(path: Path, schema) -> pd.DataFrame | None:
    """A table the run may lack (older runs, rate uncertainty off): None if absent."""
    return _read_table(path, schema) if path.is_file() else None


def _check_branches(path: Path, branches: pd.DataFrame) -> pd.DataFrame:
    """One root (one per parameter sample), unique ids, known outcome names, absolute
    probabilities in [0, 1]."""
    known = {o.name.lower() for o in Outcome}
    roots = branches.loc[branches["parent_id"] < 0, "branch_id"].tolist()
    n_roots = branches["sample"].nunique() if "sample" in branches else 1
    if len(roots) != n_roots:
        raise ReportInputError(
            f"{path}: parent_id: need exactly {n_roots} root(s) (parent_id < 0, one per sample), "
            f"found {roots[:5]}"
        )
    dup = branches.loc[branches["branch_id"].duplicated(), "branch_id"].tolist()
    if dup:
        raise ReportInputError(f"{path}: branch_id: duplicated ids {dup[:5]}")
    for row in branches.itertuples():
        where = f"{path}: branch {row.branch_id}"
        if row.outcome not in known:
            raise ReportInputError(f"{where}: outcome {row.outcome!r} not in {sorted(known)}")
        if not 0.0 <= row.abs_probability <= 1.0 + 1e-12:
            raise ReportInputError(f"{where}: abs_probability {row.abs_probability} not in [0, 1]")
    return branches


def _read_manifest(path: Path) -> dict:
    if not path.is_file():
        raise ReportInputError(f"{path}: missing")
    try:
        manifest = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise ReportInputError(f"{path}: line {err.lineno}: invalid JSON ({err.msg})") from None
    missing = [k for k in MANIFEST_KEYS if k not in manifest]
    if missing:
        raise ReportInputError(f"{path}: missing key(s) {', '.join(missing)}")
    if not float(manifest["mission_time_s"]) > 0:
        raise ReportInputError(
            f"{path}: mission_time_s must be > 0, got {manifest['mission_time_s']}"
        )
    return manifest


def _read_timeseries(folder: Path) -> tuple[pd.DataFrame | None, dict[int, pd.DataFrame]]:
    nominal_path = folder / "nominal.parquet"
    nominal = pq.read_table(nominal_path).to_pandas() if nominal_path.is_file() else None
    branch_ts = {}
    for path in sorted(folder.glob("branch_*.parquet")):
        match = _BRANCH_TS.search(path.name)
        if match:
            branch_ts[int(match.group(1))] = pq.read_table(path).to_pandas()
    for name, frame in [("nominal.parquet", nominal)] + [
        (f"branch_{k}.parquet", v) for k, v in branch_ts.items()
    ]:
        if frame is not None and "t" not in frame.columns:
            raise ReportInputError(f"{folder / name}: missing column t")
    return nominal, branch_ts


def _read_fta(path: Path) -> dict | None:
    if not path.is_file():
        return None
    try:
        fta = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise ReportInputError(f"{path}: line {err.lineno}: invalid JSON ({err.msg})") from None
    for key in ("top", "probability", "cut_sets"):
        if key not in fta:
            raise ReportInputError(f"{path}: missing key {key}")
    return fta


def load_run(run_dir: str | Path) -> RunData:
    """Read the run folder ``run_dir``; raise :class:`ReportInputError` naming what is wrong."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise ReportInputError(f"{run_dir}: not a folder")
    study = run_dir / "study.toml"
    sd_path, branches_path = run_dir / "static_dynamic.parquet", run_dir / "branches.parquet"
    nominal, branch_ts = _read_timeseries(run_dir / "timeseries")
    return RunData(
        run_dir=run_dir,
        manifest=_read_manifest(run_dir / "manifest.json"),
        study_text=study.read_text() if study.is_file() else "",
        branches=_check_branches(branches_path, _read_table(branches_path, BRANCHES)),
        events=_read_table(run_dir / "events.parquet", EVENTS),
        summary=_read_table(run_dir / "summary.parquet", SUMMARY),
        nominal=nominal,
        branch_ts=branch_ts,
        static_dynamic=pq.read_table(sd_path).to_pandas() if sd_path.is_file() else None,
        fta=_read_fta(run_dir / "fta.json"),
        modes=_optional_table(run_dir / "modes.parquet", MODES),
        uncertainty=_optional_table(run_dir / "uncertainty.parquet", UNCERTAINTY),
        rate_importance=_optional_table(run_dir / "uncertainty_importance.parquet", RATE_IMPORTANCE),
        samples=_optional_table(run_dir / "samples.parquet", SAMPLES_CORE),
        parameter_spread=_optional_table(run_dir / "parameter_uncertainty.parquet", PARAMETER_UNCERTAINTY),
        flips=_optional_table(run_dir / "sample_flips.parquet", FLIPS_CORE),
        sensitivities=_optional_table(run_dir / "sensitivities.parquet", SENSITIVITIES),
    )
