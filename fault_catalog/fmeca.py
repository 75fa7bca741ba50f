"""FMECA worksheets (MIL-STD-1629A quantitative criticality) from CSV, checked against a vehicle.

One row per failure mode of an item. On import: mode criticality Cm = beta alpha lambda t
(the expected number of occurrences of the mode's end effect per mission) and item
criticality Cr = sum of Cm over the item's modes of the same severity class. Checked: alpha
sums to 1 per item (within 1e-6), rates >= 0, probabilities in [0, 1], failure mode ids
unique, and every ``component`` / ``sim_effect`` exists on the vehicle.

Units: ``lambda_item_per_h`` [1/h], ``t_op_h`` [h], ``duration_s`` and
``detection_latency_s`` [s]. A ``component`` is a slot name (``motor3``, ``battery2``) or a
glob pattern over slot names (``motor*``): one :class:`FaultMode` per matching slot, each at
rate lambda_item alpha per flight hour (the item is one unit of that kind). ``battery`` is the
whole battery: one mode per pack, each at lambda_item alpha / n for n packs
(:data:`WHOLE_BATTERY`).

Optional columns (docs/formats.md):

- ``rate_basis``: ``flight_hour`` (default, as before) or ``operating_hour``. An operating-hour
  rate lambda_op becomes the flight-hour rate lambda_op t_op / T_flight, with T_flight the
  worksheet's longest ``t_op_h`` (a part that runs the whole flight); Cm keeps
  beta alpha lambda t_op, which is lambda_op's own convention (MIL-STD-1629A, MIL-HDBK-217F).
- ``error_factor``: lognormal EF = 95th / 50th percentile = exp(1.645 sigma), the convention
  of NUREG/CR-6823; the catalog rate is the median. Empty: :data:`EF_ESTIMATE` when
  ``data_source`` starts with ``ESTIMATE``, else :data:`EF_SOURCED` (a handbook or report figure).
- ``mitigation``: ``continue``, ``divert`` or ``land_now``, what the vehicle flies once the mode
  is detected. Empty: the vehicle's default for the component and effect
  (vehicles.build.MITIGATION: a motor's cooling failure diverts, the pack's lands now).
- ``hazard``, ``hazard_driver``, ``activation_energy_ev``, ``reference_temp_k``,
  ``load_exponent``, ``reference_load``: a state-dependent rate (fault_catalog.hazard).
"""

from __future__ import annotations

import fnmatch
import math
from dataclasses import replace
from pathlib import Path

import pandas as pd

from fault_catalog.csvio import Row, read_rows
from fault_catalog.errors import InputError
from fault_catalog.hazard import COLUMNS as HAZARD_COLUMNS
from fault_catalog.hazard import hazard_of
from fault_catalog.modes import MITIGATIONS, FaultMode
from fault_catalog.vehicles import slot_names
from sim_jax.faults import ALLOWED, DEFAULT_LATENCY_S, DEFAULT_MAGNITUDE, Component, Effect

COLUMNS = (
    "item_id",
    "item_name",
    "indenture_level",
    "function",
    "mission_phase",
    "failure_mode_id",
    "failure_mode",
    "failure_cause",
    "local_effect",
    "next_higher_effect",
    "end_effect",
    "detection_method",
    "compensating_provisions",
    "severity_class",
    "lambda_item_per_h",
    "alpha",
    "beta",
    "t_op_h",
    "component",
    "sim_effect",
    "magnitude",
    "duration_s",
    "detection_latency_s",
    "fta_basic_event_id",
    "data_source",
)
OPTIONAL_COLUMNS = ("error_factor", "rate_basis", "mitigation", *HAZARD_COLUMNS)
RATE_BASES = ("flight_hour", "operating_hour")
EF_SOURCED = 3.0  # default error factor of a rate from a handbook or report
EF_ESTIMATE = 10.0  # default error factor of an ESTIMATE
SEVERITIES = ("I", "II", "III", "IV")  # catastrophic, critical, marginal, minor
PHASES = frozenset(
    {
        "takeoff",
        "hover_2",
        "climb",
        "cruise",
        "descent",
        "hover_5",
        "hover_6",
        "landing",
        "divert",
        "emergency_landing",
        "hover",
    }
)  # DESIGN.md 13 (airborne phases)
ALPHA_TOLERANCE = 1e-6
WHOLE_BATTERY = "battery"
"""A ``component`` naming the battery as one item: every pack, each at 1/n of the row's rate
(estimate: a cell fault's rate scales with the cells, and n packs share the battery's cells)."""


def _slots(row: Row, inv: dict[Component, int]) -> list[tuple[Component, int]]:
    pattern = row.text("component")
    if pattern == WHOLE_BATTERY:
        pattern = "battery*"
    names = slot_names(inv)
    matched = [names[n] for n in names if fnmatch.fnmatchcase(n, pattern)]
    if not matched:
        raise row.error(
            "component", f"{pattern!r} matches no slot of the vehicle (slots: {', '.join(names)})"
        )
    kinds = {c for c, _ in matched}
    if len(kinds) > 1:
        raise row.error(
            "component",
            f"{pattern!r} matches slots of several kinds "
            f"({', '.join(sorted(k.name.lower() for k in kinds))})",
        )
    return matched


def _effect(row: Row, kind: Component) -> Effect:
    raw = row.text("sim_effect").lower()
    try:
        effect = Effect[raw.upper()]
    except KeyError:
        effect = None
    if effect is None or effect not in ALLOWED.get(kind, ()):
        ok = ", ".join(sorted(e.name.lower() for e in ALLOWED.get(kind, ())))
        raise row.error(
            "sim_effect", f"{raw!r} is not an effect of {kind.name.lower()} (allowed: {ok})"
        )
    return effect


# What the magnitude of each effect means and the values that make sense (sim_jax.faults,
# DEFAULT_MAGNITUDE's comment): (low, high, low open, high open, meaning); None: no bound.
_MAGNITUDE: dict[Effect, tuple[float | None, float | None, bool, bool, str]] = {
    Effect.LOW_TORQUE: (0.0, 1.0, True, True, "remaining torque capacity fraction"),
    Effect.TORQUE_RIPPLE: (0.0, None, True, False, "ripple amplitude / rated torque"),
    Effect.HIGH_TORQUE: (None, None, False, False, "torque offset / rated torque"),
    Effect.SHORT_CIRCUIT_1: (0.0, None, True, False, "transient amplitude / rated torque"),
    Effect.SHORT_CIRCUIT_2: (0.0, None, True, False, "oscillation amplitude / rated torque"),
    Effect.SHORT_CIRCUIT_3: (0.0, None, True, False, "oscillation amplitude / rated torque"),
    Effect.BEARING_SPALL: (0.0, 1.0, True, False, "remaining efficiency fraction"),
    Effect.GEAR_SURFACE: (0.0, 1.0, True, False, "remaining efficiency fraction"),
    Effect.CLUTCH_DEGRADE: (0.0, 1.0, True, False, "remaining efficiency fraction"),
    Effect.GEAR_TOOTH_FRACTURE: (0.0, 1.0, True, False, "remaining efficiency fraction"),
    Effect.CELL_FAILURE: (0.0, 1.0, True, True, "remaining capacity fraction"),
    Effect.COOLING_FAILURE: (0.0, 1.0, True, False, "fraction of the heat rejection lost"),
}


def _magnitude(row: Row, effect: Effect) -> float:
    """The row's magnitude (empty: the effect's default), within its effect's range."""
    name = effect.name.lower()
    if effect not in _MAGNITUDE:
        if row.text("magnitude", required=False):
            raise row.error("magnitude", f"{name} takes no magnitude: leave the cell empty")
        return DEFAULT_MAGNITUDE.get(effect, 1.0)
    value = row.number("magnitude", default=DEFAULT_MAGNITUDE.get(effect, 1.0))
    lo, hi, lo_open, hi_open, meaning = _MAGNITUDE[effect]
    below = lo is not None and (value < lo or (lo_open and value == lo))
    above = hi is not None and (value > hi or (hi_open and value == hi))
    if below or above:
        rng = (
            f"{'(' if lo_open or lo is None else '['}{'-inf' if lo is None else f'{lo:g}'}, "
            f"{'inf' if hi is None else f'{hi:g}'}{')' if hi_open or hi is None else ']'}"
        )
        raise row.error("magnitude", f"{value:g} is outside {rng} for {name} (the {meaning})")
    return value


def _phases(row: Row) -> frozenset[str] | None:
    raw = row.text("mission_phase").lower()
    if raw == "all":
        return None
    phases = frozenset(p.strip() for p in raw.split(";") if p.strip())
    unknown = sorted(phases - PHASES)
    if unknown or not phases:
        raise row.error(
            "mission_phase",
            f"unknown phase {unknown[0] if unknown else raw!r} "
            f"('all' or ';'-separated: {', '.join(sorted(PHASES))})",
        )
    return phases


def _record(row: Row, inv: dict[Component, int]) -> dict:
    """The checked, typed cells of one FMECA row plus its slots and effect."""
    rec = {c: row.text(c, required=False) for c in COLUMNS + OPTIONAL_COLUMNS}
    for c in ("item_id", "failure_mode_id", "failure_mode", "end_effect", "data_source"):
        rec[c] = row.text(c)
    sev = row.text("severity_class").upper()
    if sev not in SEVERITIES:
        raise row.error("severity_class", f"{sev!r} is not one of {'/'.join(SEVERITIES)}")
    rec["severity_class"] = sev
    rec["lambda_item_per_h"] = row.number("lambda_item_per_h", lo=0.0)
    rec["alpha"] = row.number("alpha", 0.0, 1.0)
    rec["beta"] = row.number("beta", 0.0, 1.0)
    rec["t_op_h"] = row.number("t_op_h", lo=0.0)
    estimate = rec["data_source"].upper().startswith("ESTIMATE")
    rec["error_factor"] = row.number(
        "error_factor", lo=1.0, default=EF_ESTIMATE if estimate else EF_SOURCED
    )
    rec["rate_basis"] = row.text("rate_basis", required=False).lower() or "flight_hour"
    if rec["rate_basis"] not in RATE_BASES:
        raise row.error("rate_basis", f"{rec['rate_basis']!r} is not one of {'|'.join(RATE_BASES)}")
    rec["mitigation"] = row.text("mitigation", required=False).lower() or None
    if rec["mitigation"] is not None and rec["mitigation"] not in MITIGATIONS:
        raise row.error("mitigation", f"{rec['mitigation']!r} is not one of {'|'.join(MITIGATIONS)} (or empty)")
    slots = _slots(row, inv)
    effect = _effect(row, slots[0][0])
    rec["magnitude"] = _magnitude(row, effect)
    rec["duration_s"] = row.number("duration_s", lo=0.0, default=math.inf)
    if effect == Effect.FLAMEOUT and math.isinf(rec["duration_s"]):
        raise row.error("duration_s", "flameout is recoverable: give its duration")
    rec["detection_latency_s"] = row.number(
        "detection_latency_s", lo=0.0, default=DEFAULT_LATENCY_S
    )
    rec["phases"] = _phases(row)
    rec["_hazard"] = hazard_of(row, slots[0][0])
    rec["_slots"], rec["_effect"], rec["_line"] = slots, effect, row.line
    rec["_share"] = 1.0 / len(slots) if rec["component"] == WHOLE_BATTERY else 1.0
    return rec


def read_fmeca(path: str | Path, inv: dict[Component, int]) -> list[dict]:
    """Checked FMECA records of a worksheet (see module docstring for the checks)."""
    records, seen = [], {}
    for row in read_rows(path, COLUMNS, OPTIONAL_COLUMNS):
        rec = _record(row, inv)
        fm = rec["failure_mode_id"]
        if fm in seen:
            raise row.error("failure_mode_id", f"{fm!r} is used twice (first on line {seen[fm]})")
        seen[fm] = row.line
        records.append(rec)
    if not records:
        raise InputError(str(path), 0, "", "no failure modes")
    _check_alpha(str(path), records)
    return records


def _check_alpha(file: str, records: list[dict]) -> None:
    totals: dict[str, list] = {}
    for r in records:
        totals.setdefault(r["item_id"], []).append(r)
    for item, rows in totals.items():
        total = math.fsum(r["alpha"] for r in rows)
        if abs(total - 1.0) > ALPHA_TOLERANCE:
            raise InputError(
                file,
                rows[-1]["_line"],
                "alpha",
                f"item {item!r}: failure mode ratios sum to {total:.9g}, not 1 "
                f"(lines {', '.join(str(r['_line']) for r in rows)})",
            )
        lams = {r["lambda_item_per_h"] for r in rows}
        if len(lams) > 1:
            raise InputError(
                file,
                rows[-1]["_line"],
                "lambda_item_per_h",
                f"item {item!r} has several item failure rates ({', '.join(map(repr, sorted(lams)))})",
            )


def criticality_table(records: list[dict]) -> pd.DataFrame:
    """One row per failure mode: the worksheet's columns plus ``Cm`` and ``Cr`` (the item
    criticality of the mode's item and severity class), in worksheet order."""
    df = pd.DataFrame([{c: r[c] for c in COLUMNS + OPTIONAL_COLUMNS} for r in records])
    df["Cm"] = df["beta"] * df["alpha"] * df["lambda_item_per_h"] * df["t_op_h"]
    df["Cr"] = df.groupby(["item_id", "severity_class"])["Cm"].transform("sum")
    return df


def flight_hour_rate(record: dict, flight_h: float) -> float:
    """Rate of the record's mode per flight hour [1/FH]: lambda_item alpha, times
    t_op_h / flight_h [-] for an operating-hour rate."""
    rate = record["lambda_item_per_h"] * record["alpha"]
    if record["rate_basis"] == "operating_hour":
        rate *= record["t_op_h"] / flight_h if flight_h > 0 else 0.0
    return rate


def fault_modes(records: list[dict]) -> tuple[FaultMode, ...]:
    """One FaultMode per failure mode and slot; ids ``FM`` or ``FM/slot`` for patterns. The
    slots of one row share its uncertain rate (``rate_id`` = the row's failure mode id)."""
    modes, flight_h = [], max(r["t_op_h"] for r in records)
    for r in records:
        many = len(r["_slots"]) > 1
        for comp, slot in r["_slots"]:
            mode = FaultMode(
                r["failure_mode_id"],
                comp,
                slot,
                r["_effect"],
                flight_hour_rate(r, flight_h) * r["_share"],
                r["magnitude"],
                r["duration_s"],
                r["detection_latency_s"],
                r["phases"],
                r["beta"],
                r["severity_class"],
                r["data_source"],
                r["error_factor"],
                r["failure_mode_id"],
                r["_hazard"],
                r["mitigation"],
            )
            if many:
                mode = replace(mode, mode_id=f"{r['failure_mode_id']}/{mode.slot_label}")
            modes.append(mode)
    return tuple(modes)
