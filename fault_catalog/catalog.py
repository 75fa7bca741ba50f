"""The fault catalog the DET branches on: FMECA modes, criticality table, optional fault tree.

:func:`load_catalog` reads an FMECA worksheet (and optionally the fault tree of its top
event), checks both against the vehicle's slots and against each other, and freezes the
result. :func:`load_default_catalog` loads the catalog shipped for a vehicle.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
import pandas as pd

from fault_catalog.errors import InputError
from fault_catalog.fmeca import criticality_table, fault_modes, read_fmeca
from fault_catalog.fta_csv import load_fta_csv
from fault_catalog.modes import FaultMode
from fault_catalog.tree import FaultTree
from fault_catalog.vehicles import inventory
from sim_jax.faults import Component, FaultSet, fault_set, slot_name


@dataclass(frozen=True, eq=False)
class Catalog:
    """Failure modes of one vehicle, their FMECA criticality, and the static fault tree."""

    vehicle: str
    modes: tuple[FaultMode, ...]
    criticality: pd.DataFrame = field(repr=False)  # fmeca.COLUMNS + Cm, Cr; one row per FMECA row
    fault_tree: FaultTree | None = None
    mission_time_h: float | None = None  # FMECA operating time per flight t_op_h, if one value

    @property
    def rates_per_h(self) -> np.ndarray:
        """(n_modes,) occurrence rates [1/h], in ``modes`` order."""
        return np.array([m.rate_per_h for m in self.modes], dtype=np.float64)

    def __post_init__(self):
        object.__setattr__(self, "_by_id", {m.mode_id: m for m in self.modes})

    def mode(self, mode_id: str) -> FaultMode:
        """The mode with this id (KeyError if none)."""
        return self._by_id[mode_id]

    def fault_set(self, events: list[tuple[str, float]], k: int) -> FaultSet:
        """Simulator fault arrays (K = k) for (mode_id, onset [s]) pairs of this catalog."""
        return fault_set([self.mode(m).event(t) for m, t in events], k)


def _expand_event_id(template: str, component: Component, slot: int) -> str:
    """``BE-RSH-*`` -> ``BE-RSH-3`` for slot rshaft3 (the star is the 1-based slot index)."""
    return template.replace("*", str(slot + 1))


def _link(
    fmeca_path: str, records: list[dict], modes: tuple[FaultMode, ...], tree: FaultTree
) -> None:
    """FMECA rows and basic events must point at each other's existing ids."""
    mode_ids = {m.mode_id for m in modes} | {r["failure_mode_id"] for r in records}
    for ev in tree.events.values():
        if ev.failure_mode_id and ev.failure_mode_id not in mode_ids:
            raise ev.origin.error(
                "failure_mode_id",
                f"event {ev.event_id!r}: failure mode "
                f"{ev.failure_mode_id!r} is not in {fmeca_path}",
            )
    for r in records:
        template = r["fta_basic_event_id"]
        if not template:
            continue
        for comp, slot in r["_slots"]:
            eid = _expand_event_id(template, comp, slot)
            if eid not in tree.events:
                raise InputError(
                    fmeca_path,
                    r["_line"],
                    "fta_basic_event_id",
                    f"basic event {eid!r} (for {slot_name(comp, slot)}) is not in the fault tree",
                )


def load_catalog(
    fmeca_path: str | Path,
    vehicle: str,
    fta_paths: tuple[str | Path, ...] | list[str | Path] | None = None,
    top: str | None = None,
    battery_packs: int = 1,
) -> Catalog:
    """Read a catalog: FMECA worksheet, and optionally (gates.csv, basic_events.csv[, house.csv]),
    for ``vehicle`` with its battery in ``battery_packs`` packs."""
    try:
        inv = inventory(vehicle, battery_packs)
    except KeyError as err:
        raise InputError("--vehicle", 0, "", str(err.args[0])) from None
    records = read_fmeca(fmeca_path, inv)
    modes = fault_modes(records)
    times = {r["t_op_h"] for r in records}
    mission = times.pop() if len(times) == 1 else None
    tree = None
    if fta_paths:
        if len(fta_paths) not in (2, 3):
            raise InputError(
                "--fta", 0, "", "give gates.csv and basic_events.csv (and optionally house.csv)"
            )
        tree = load_fta_csv(*fta_paths, top=top, mission_time_h=mission)
        _link(str(fmeca_path), records, modes, tree)
    return Catalog(vehicle, modes, criticality_table(records), tree, mission)


def default_paths(vehicle: str) -> tuple[Path, tuple[Path, ...] | None]:
    """The shipped FMECA and (if present) fault tree CSVs of ``vehicle``."""
    data = Path(str(resources.files("fault_catalog") / "data"))
    fmeca = data / f"{vehicle}_fmeca.csv"
    if not fmeca.exists():
        shipped = sorted(p.name.removesuffix("_fmeca.csv") for p in data.glob("*_fmeca.csv"))
        raise KeyError(f"no default catalog for vehicle {vehicle!r} (have: {', '.join(shipped)})")
    fta = (data / f"{vehicle}_gates.csv", data / f"{vehicle}_basic_events.csv")
    return fmeca, fta if fta[0].exists() else None


def load_default_catalog(vehicle: str, battery_packs: int = 1) -> Catalog:
    """The catalog shipped in ``fault_catalog/data`` for ``vehicle``. With its battery split
    into several packs it has no fault tree: the shipped tree's battery event is the whole
    battery's loss, which one pack's failure no longer is."""
    fmeca, fta = default_paths(vehicle)
    return load_catalog(fmeca, vehicle, fta if battery_packs == 1 else None, battery_packs=battery_packs)
