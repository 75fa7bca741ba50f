"""A study checked against what it names, before the set-up (trim, controller design and the
nominal flight take 10-30 s): the vehicle, the mission and its phases, the wind, the catalog and
its selection, the fault slots and the sampled parameters. A typo then costs a second.

Cheapest first: the vehicle, mission and phase names need no JAX (vehicles.registry.NAMES,
sim_jax.mission.phase_labels), so the commonest mistakes are refused in a few tenths of a second;
the wind and the catalog import the models. Every refusal is a StudyError naming the study
file, the line and the key (what a catalog's own rows get wrong stays an InputError naming the
CSV file, its line and column).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from det.study import Study, select_modes
from det.wind import parse_wind, wind_fields
from sim_jax.mission import phase_labels
from vehicles import registry

if TYPE_CHECKING:
    from fault_catalog.catalog import Catalog
    from sim_jax.atmosphere import WindParams


@dataclass(frozen=True)
class Named:
    """What a checked study names, loaded: its fault catalog and its wind."""

    catalog: Catalog
    wind: WindParams


def check_names(study: Study) -> tuple[str, ...]:
    """The checks that need no JAX: vehicle, mission, phase and wind names. Returns the mission's
    phases."""
    why = registry.unknown(study.vehicle.name)
    if why is not None:
        raise study.error("vehicle.name", why)
    try:
        phases = phase_labels(study.mission.name)
    except ValueError as e:
        raise study.error("mission.name", str(e)) from None
    check_phases(study, phases)
    try:
        wind_fields(study.mission.wind)
    except ValueError as e:
        raise study.error("mission.wind", str(e)) from None
    return phases


def check_design(study: Study) -> None:
    """Each [vehicle.design] override, and each value of a [design] sweep, is a design parameter
    of the vehicle inside its range (vehicles.design)."""
    from vehicles.design import DesignError, check

    base = registry.spec(study.vehicle.name)
    checks = [(f"vehicle.design.{k}", k, v) for k, v in study.vehicle.design.items()]
    checks += [(f"design.sweep.{k}", k, v) for k, vs in study.design.sweep.items() for v in vs]
    for where, key, value in checks:
        try:
            check(base, key, value)
        except DesignError as e:
            raise study.error(where, e.what) from None


def preflight(study: Study) -> Named:
    """Every check that needs only the study, its mission and its catalog (module docstring);
    returns the catalog and wind it names, loaded."""
    check_names(study)
    check_design(study)
    from fault_catalog.catalog import load_catalog, load_default_catalog  # these import JAX (about a
    from sim_jax.vehicle import VehicleConfig  # second): after the checks above

    f, name = study.faults, study.vehicle.name
    packs = registry.spec(study.vehicle.variant).battery_packs  # a variant may split the battery
    catalog = (load_catalog(f.fmeca, name, f.fta or None, battery_packs=packs) if f.fmeca
               else load_default_catalog(name, packs))
    selected(study, list(catalog.modes))
    check_depth(study, VehicleConfig.n_fault_slots)
    wind = parse_wind(study.mission.wind)
    _check_parameters(study, wind)
    return Named(catalog, wind)


def check_phases(study: Study, phases) -> None:
    """Refuse a ``[branching.phase_intervals]`` name that is none of the mission's ``phases``
    (labels; the engine checks them again against the flown nominal's)."""
    for name in study.branching.phase_intervals:
        if name not in phases:
            raise study.error(f"branching.phase_intervals.{name}",
                              f"no phase {name!r} in mission {study.mission.name} (phases: {', '.join(phases)})")


def check_depth(study: Study, slots: int) -> None:
    """Refuse a ``max_depth`` above the simulator's fault events per branch."""
    if study.branching.max_depth > slots:
        raise study.error("branching.max_depth",
                          f"the simulator carries {slots} fault events per branch, fewer than {study.branching.max_depth}")


def selected(study: Study, modes: list) -> list:
    """The catalog ``modes`` the study's include/exclude keep; refused where they keep none of
    a catalog that has some."""
    kept = select_modes(modes, study.faults)
    if modes and not kept:
        key = "faults.include" if study.faults.include else "faults.exclude"
        raise study.error(key, f"include/exclude leave no fault mode of the catalog's {len(modes)}")
    return kept


def _check_parameters(study: Study, wind) -> None:
    """Refuse sampled parameters the vehicle or the mission's wind lacks."""
    from vehicles import parameter_samples

    bad = parameter_samples.unavailable(registry.spec(study.vehicle.variant), study.uncertainty.parameters.names, wind)
    if bad:
        name, what = next(iter(bad.items()))
        raise study.error(f"uncertainty.parameters.{name}", what)
