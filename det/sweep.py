"""Design sweeps: ``[design] sweep = { parameter = [values] }`` runs the study once per value of
one design parameter (vehicles.design), each a variant re-trimmed and redesigned, each in its
own run folder ``<out>/<parameter>=<value>``, and tabulates every class per flight and per
flight hour against the value (``sweep.parquet`` in ``<out>``; docs/parquet.md), and how each
class splits over the component kind of its paths' first fault (``sweep_components.parquet``: a
split battery's answer is the battery's share).
"""
from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

import pandas as pd
import pyarrow as pa

from det.results import write_parquet
from det.study import DesignSpec, Study

SWEEP_FILE = "sweep.parquet"
COMPONENTS_FILE = "sweep_components.parquet"
CLASSES = ("minor", "major", "critical", "catastrophic")


def folder(parameter: str, value: float) -> str:
    """A value's run folder name, e.g. ``battery_energy_kwh=400``."""
    return f"{parameter}={value:g}"


def variants(study: Study) -> list[tuple[float, Study]]:
    """(value, the study of that variant) for each value of the sweep: the vehicle's design with
    the parameter set, no sweep, the study named after the value."""
    (parameter, values), = study.design.sweep.items()
    out = []
    for v in values:
        vehicle = dataclasses.replace(study.vehicle, design={**study.vehicle.design, parameter: v})
        info = dataclasses.replace(study.study, name=f"{study.study.name}_{folder(parameter, v)}")
        out.append((v, dataclasses.replace(study, study=info, vehicle=vehicle, design=DesignSpec())))
    return out


def reference(study: Study) -> float:
    """The sweep's value nearest the vehicle's own (its base design, other overrides applied):
    what each value's change is measured from."""
    from vehicles import registry
    from vehicles.design import values

    (parameter, swept), = study.design.sweep.items()
    own = values(registry.spec(study.vehicle.variant))[parameter]
    return min(swept, key=lambda v: abs(v - own))


def table(parameter: str, runs: list[tuple[float, Path]], cannot: dict[float, str] | None = None,
          ref: float | None = None) -> pd.DataFrame:
    """One row per value and class: the run's summary (probability per flight and per FH, the
    time-grid bound) with the unresolved mass (pruned + truncated + errored: any class may hold
    it), the variant's gross mass, and the rate-uncertainty band where the run sampled rates.
    ``cannot``: {value: why} for the values whose nominal flight does not fly the mission (no
    run; their probabilities are null, ``flies_mission`` false). With ``ref`` (a value flown:
    :func:`reference`), each row's change per FH and in gross mass from that value's, and the
    change per kg (null where the mass does not change): what a kg of the change buys."""
    nan = float("nan")
    rows = [{"parameter": parameter, "value": v, "outcome": cls, "flies_mission": False, "note": why}
            for v, why in (cannot or {}).items() for cls in CLASSES]
    for value, run in runs:
        summary = pd.read_parquet(run / "summary.parquet").set_index("outcome")
        manifest = json.loads((run / "manifest.json").read_text())
        unresolved = sum(float(summary.loc[k, "probability_per_flight"]) for k in ("pruned", "truncated", "sim_error")
                         if k in summary.index)
        band = pd.read_parquet(run / "uncertainty.parquet").set_index("outcome") \
            if (run / "uncertainty.parquet").exists() else None
        hours = float(manifest["mission_time_s"]) / 3600.0
        for cls in CLASSES:
            s = summary.loc[cls]
            rows.append({
                "parameter": parameter, "value": value, "vehicle": manifest["vehicle"], "outcome": cls,
                "flies_mission": True, "note": "",
                "gross_mass_kg": float(manifest.get("vehicle_params", {}).get("gross_mass_kg", nan)),
                "probability_per_flight": float(s["probability_per_flight"]),
                "probability_per_fh": float(s["probability_per_fh"]),
                "discretisation_bound": float(s["discretisation_bound"]),
                "unresolved_per_flight": unresolved,
                "bound_per_fh": (float(s["probability_per_flight"]) + float(s["discretisation_bound"]) + unresolved) / hours,
                "target_per_fh": float(s["target_per_fh"]),
                "p05_per_fh": float(band.loc[cls, "p05_per_fh"]) if band is not None else nan,
                "p95_per_fh": float(band.loc[cls, "p95_per_fh"]) if band is not None else nan,
                "run": str(run),
            })
    frame = pd.DataFrame(rows, columns=COLUMNS)
    base = frame[frame["value"] == ref].set_index("outcome") if ref is not None else frame.iloc[:0]
    if len(base):
        by = frame["outcome"]
        frame["reference"] = frame["value"] == ref
        frame["change_per_fh"] = frame["probability_per_fh"] - by.map(base["probability_per_fh"])
        frame["mass_change_kg"] = frame["gross_mass_kg"] - by.map(base["gross_mass_kg"])
        moved = frame["mass_change_kg"].abs() > 1e-9
        frame["change_per_fh_per_kg"] = (frame["change_per_fh"] / frame["mass_change_kg"]).where(moved)
    return frame.sort_values(["value", "outcome"], key=_class_order, kind="stable").reset_index(drop=True)


COLUMNS = ("parameter", "value", "vehicle", "outcome", "flies_mission", "note", "gross_mass_kg",
           "probability_per_flight", "probability_per_fh", "discretisation_bound", "unresolved_per_flight",
           "bound_per_fh", "target_per_fh", "p05_per_fh", "p95_per_fh", "run", "reference", "change_per_fh",
           "mass_change_kg", "change_per_fh_per_kg")


def first_component(path) -> str:
    """The component kind of a fault path's first fault (``battery3.cell_failure@700`` ->
    ``battery``), ``none`` for the fault-free flight."""
    return re.sub(r"\d+$", "", path[0].split(".")[0]) if len(path) else "none"


def component_shares(parameter: str, runs: list[tuple[float, Path]]) -> pd.DataFrame:
    """One row per value, class and component kind of the first fault on a path: the class's
    leaf probability per flight and per FH held by those paths, and its share of the class."""
    rows = []
    for value, run in runs:
        hours = float(json.loads((run / "manifest.json").read_text())["mission_time_s"]) / 3600.0
        b = pd.read_parquet(run / "branches.parquet", columns=["fault_path", "outcome", "leaf_probability"])
        b = b[b["outcome"].isin(CLASSES)].assign(component=b["fault_path"].map(first_component))
        for (cls, comp), p in b.groupby(["outcome", "component"])["leaf_probability"].sum().items():
            total = float(b.loc[b["outcome"] == cls, "leaf_probability"].sum())
            rows.append({"parameter": parameter, "value": value, "outcome": cls, "component": comp,
                         "probability_per_flight": float(p), "probability_per_fh": float(p) / hours,
                         "share": float(p) / total if total > 0 else 0.0})
    frame = pd.DataFrame(rows, columns=COMPONENT_COLUMNS)
    return frame.sort_values(["value", "outcome", "probability_per_flight"], ascending=[True, True, False],
                             key=_class_order, kind="stable").reset_index(drop=True)


COMPONENT_COLUMNS = ("parameter", "value", "outcome", "component", "probability_per_flight", "probability_per_fh",
                     "share")


def _class_order(col: pd.Series) -> pd.Series:
    return col.map(CLASSES.index) if col.name == "outcome" else col


def write(out: Path, frame: pd.DataFrame, name: str = SWEEP_FILE) -> Path:
    """``sweep.parquet`` (or another of the sweep's tables) in ``out`` (atomic)."""
    path = Path(out) / name
    write_parquet(path, pa.Table.from_pandas(frame, preserve_index=False))
    return path


def lines(frame: pd.DataFrame) -> list[str]:
    """The table as the CLI prints it: per value, each class per FH."""
    wide = frame.pivot(index="value", columns="outcome", values="probability_per_fh")[list(CLASSES)]
    flies = frame.groupby("value")["flies_mission"].all()
    head = f"{frame['parameter'].iloc[0]:>28} " + " ".join(f"{c:>13}" for c in CLASSES) + "   [1/FH]"
    return [head] + [f"{v:>28g} " + (" ".join(f"{wide.loc[v, c]:>13.3g}" for c in CLASSES) if flies[v]
                                     else "   cannot fly the mission without a fault") for v in wide.index]


def change_lines(frame: pd.DataFrame, cls: str = "catastrophic") -> list[str]:
    """Per value, the change of class ``cls`` per FH from the reference value's, its mass and
    per kg (none without a reference flown)."""
    rows = frame[(frame["outcome"] == cls) & frame["flies_mission"] & frame["reference"].notna()]
    if not len(rows) or not rows["reference"].any():
        return []
    ref = rows.loc[rows["reference"].astype(bool), "value"].iloc[0]
    out = [f"{cls} per FH against {frame['parameter'].iloc[0]} = {ref:g}:"]
    for r in rows[~rows["reference"].astype(bool)].itertuples():
        per_kg = "" if pd.isna(r.change_per_fh_per_kg) else f" ({r.change_per_fh_per_kg:+.2g} per kg)"
        out.append(f"{r.value:>28g}  {r.change_per_fh:+.3g} for {r.mass_change_kg:+.1f} kg{per_kg}")
    return out


def component_lines(shares: pd.DataFrame, cls: str = "catastrophic", top: int = 3) -> list[str]:
    """Per value, the largest shares of class ``cls`` by the first fault's component kind."""
    out = [f"{cls} by first fault:"]
    for value, g in shares[shares["outcome"] == cls].groupby("value", sort=True):
        parts = ", ".join(f"{r.component} {r.share:.0%}" for r in g.head(top).itertuples())
        out.append(f"{value:>28g}  {parts}")
    return out
