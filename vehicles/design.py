"""Design variants: a vehicle with some of its design numbers changed, re-sized where the change
has a mass, then re-trimmed and its controllers redesigned like any new vehicle.

A variant is named ``base[key=value,...]`` (keys sorted, values as written by ``repr`` of
a float), e.g. ``quad_electric[battery_energy_kwh=400.0]``: the name alone rebuilds it, so
``vehicles.registry.spec`` takes it wherever a vehicle name goes (a Ray actor, the design cache,
a report's title). Each parameter is in the study file's units (named in its key), has a range
relative to the vehicle's own value (or absolute where the number is a ratio) and says what else
it re-sizes:

- ``battery_energy_kwh``: the battery's energy; the gross mass changes by the pack mass at the
  NASA basis of 400 Wh/kg (sim_jax.battery.pack_params, DESIGN.md 8).
- ``battery_packs``: the battery split into this many equal packs in parallel on the bus, each
  its own fault slot (sim_jax.battery); the gross mass changes by PACK_OVERHEAD_KG per pack
  added (EST: the cells are the same, each added pack brings its contactors, fuse, BMS and an
  enclosure with propagation barriers).
- ``motor_continuous_torque_nm``: each drive's continuous (MCP) torque at its rated speed, the
  peak (IRP) torque keeping its ratio to it; the gross mass changes by the motors' mass at
  MOTOR_SPECIFIC_POWER of IRP (the vehicle files' estimate, ~10 kW/kg for a 125 kW PMSM).
- ``motor_peak_ratio``: IRP over MCP torque; the mass changes as above (a drive sized for the
  higher peak).
- ``max_speed_ratio``: variable RPM's rotor-speed ceiling over nominal; no mass (EST: the rotor
  and hub are not re-sized for the higher centrifugal load).
- ``rotor_radius_m``: the rotor radius at the same tip speed and solidity, so the rotor speed,
  the hub ring (hub spacing is a ratio of the diameter) and the inertias (radii of gyration over
  R) follow; no mass: there is no rotor or airframe mass model (give ``gross_mass_kg`` too).
- ``gross_mass_kg``: the gross mass itself, applied after every other key: it replaces their
  re-sized mass.

A variant keeps its base's blade section drag (VehicleSpec.profile_drag): the base vehicle's is
calibrated to its figure of merit in hover, and calibrating the variant's afresh would hold the
figure of merit instead, so that a heavier variant paid exactly W^1.5 in hover.
"""
from __future__ import annotations

import dataclasses
import re
from collections.abc import Callable
from dataclasses import dataclass

from vehicles.common import VehicleSpec

BATTERY_SPECIFIC_ENERGY = 400.0 * 3600.0  # [J/kg] NASA pack basis (sim_jax.battery.pack_params)
MOTOR_SPECIFIC_POWER = 10.0e3  # [W/kg of IRP] EST: the vehicle files' 125 kW-class PMSM, ~10 kW/kg (~12 kg)
KWH = 3.6e6  # [J]
PACK_OVERHEAD_KG = 5.0  # [kg per pack] EST: HV contactor pair and fuse ~2 kg, BMS and harness ~1 kg,
#   enclosure walls and fire barrier ~2 kg


class DesignError(ValueError):
    """A design override that does not apply: ``key`` (the parameter, or "" for the name) and why."""

    def __init__(self, key: str, what: str):
        super().__init__(f"{key}: {what}" if key else what)
        self.key, self.what = key, what


@dataclass(frozen=True)
class Parameter:
    """One design number a study may change."""

    doc: str  # what it is, with its unit (what else it re-sizes: the module docstring)
    applies: Callable[[VehicleSpec], bool]  # the vehicle has it
    get: Callable[[VehicleSpec], float]  # its value on the vehicle, in the key's unit
    put: Callable[[VehicleSpec, float], VehicleSpec]  # the vehicle with it set (and re-sized)
    relative: tuple[float, float] | None = None  # allowed range as multiples of the vehicle's value
    absolute: tuple[float, float] | None = None  # allowed range in the key's unit
    integer: bool = False  # a count: only whole values


def _electric(s: VehicleSpec) -> bool:
    return s.motors is not None


def _battery(s: VehicleSpec, kwh: float) -> VehicleSpec:
    energy = kwh * KWH
    mass = s.gross_mass + (energy - s.battery_energy) / BATTERY_SPECIFIC_ENERGY
    return dataclasses.replace(s, battery_energy=energy, gross_mass=mass)


def _packs(s: VehicleSpec, n: float) -> VehicleSpec:
    mass = s.gross_mass + (n - s.battery_packs) * PACK_OVERHEAD_KG
    return dataclasses.replace(s, battery_packs=int(n), gross_mass=mass)


def _motors(s: VehicleSpec, mcp: float, irp: float) -> VehicleSpec:
    mass = s.gross_mass + s.n_rotors * (irp - s.motors.irp) / MOTOR_SPECIFIC_POWER
    return dataclasses.replace(s, motors=dataclasses.replace(s.motors, mcp=mcp, irp=irp), gross_mass=mass)


def _torque(s: VehicleSpec, nm: float) -> VehicleSpec:
    mcp = nm * s.motors.rated_speed
    return _motors(s, mcp, mcp * s.motors.irp / s.motors.mcp)


def _peak(s: VehicleSpec, ratio: float) -> VehicleSpec:
    return _motors(s, s.motors.mcp, ratio * s.motors.mcp)


PARAMETERS: dict[str, Parameter] = {  # in the order applied: gross_mass_kg last, overriding the re-sizing
    "battery_energy_kwh": Parameter(
        "battery energy [kWh]",
        lambda s: s.battery_energy is not None, lambda s: s.battery_energy / KWH, _battery, relative=(0.25, 4.0)),
    "battery_packs": Parameter(
        "battery packs in parallel on the bus [-]",
        lambda s: s.battery_energy is not None, lambda s: s.battery_packs, _packs, absolute=(1, 8), integer=True),
    "motor_continuous_torque_nm": Parameter(
        "each drive's continuous torque at rated speed [N m] (peak keeps its ratio)",
        _electric, lambda s: s.motors.mcp / s.motors.rated_speed, _torque, relative=(0.5, 3.0)),
    "motor_peak_ratio": Parameter(
        "each drive's peak (IRP, 30 min) over continuous (MCP) torque [-]",
        _electric, lambda s: s.motors.irp / s.motors.mcp, _peak, absolute=(1.0, 3.0)),
    "max_speed_ratio": Parameter(
        "variable RPM's highest rotor speed over nominal [-]",
        lambda s: s.thrust_control == "rpm", lambda s: s.max_speed_ratio,
        lambda s, r: dataclasses.replace(s, max_speed_ratio=r), absolute=(1.0, 2.0)),
    "rotor_radius_m": Parameter(
        "rotor radius [m] at the same tip speed and solidity",
        lambda s: True, lambda s: s.radius, lambda s, r: dataclasses.replace(s, radius=r), relative=(0.5, 2.0)),
    "gross_mass_kg": Parameter(
        "gross mass [kg], replacing the re-sized one",
        lambda s: True, lambda s: s.gross_mass, lambda s, m: dataclasses.replace(s, gross_mass=m),
        relative=(0.5, 2.0)),
}


def values(s: VehicleSpec) -> dict[str, float]:
    """The design parameters vehicle ``s`` has, with its own values (in the keys' units)."""
    return {k: p.get(s) for k, p in PARAMETERS.items() if p.applies(s)}


def check(s: VehicleSpec, key: str, value: float) -> None:
    """DesignError unless ``key`` is a parameter of vehicle ``s`` and ``value`` is in its range."""
    p = PARAMETERS.get(key)
    if p is None:
        raise DesignError(key, f"not a design parameter (known: {', '.join(PARAMETERS)})")
    if not p.applies(s):
        raise DesignError(key, f"vehicle {s.name!r} has no {p.doc} (its design parameters: {', '.join(values(s))})")
    if p.relative is not None:
        lo, hi = (f * p.get(s) for f in p.relative)
        rng = f"{p.relative[0]:g}-{p.relative[1]:g} x the vehicle's {p.get(s):.4g}"
    else:
        lo, hi = p.absolute
        rng = f"{lo:g}-{hi:g}"
    if not lo <= value <= hi:
        raise DesignError(key, f"{value:g} is outside {rng}")
    if p.integer and value != int(value):
        raise DesignError(key, f"{value:g} is not a whole number of {p.doc.split(' [')[0]}")


def variant(s: VehicleSpec, overrides: dict[str, float]) -> VehicleSpec:
    """Vehicle ``s`` with ``overrides`` {key: value} applied (each checked), named as a variant
    (``s`` itself without overrides, or where each equals the vehicle's own value: the same
    vehicle, whose design is the base's)."""
    for key, value in overrides.items():
        check(s, key, value)
    if all(value == PARAMETERS[key].get(s) for key, value in overrides.items()):
        return s
    out = s
    for key in PARAMETERS:
        if key in overrides:
            out = PARAMETERS[key].put(out, float(overrides[key]))
    from vehicles.build import calibrated_profile_drag  # the models: only once a variant is built

    name = variant_name(s.name, overrides)
    cd0 = calibrated_profile_drag(s) if s.profile_drag is None else s.profile_drag  # the base's blades
    return dataclasses.replace(out, name=name, description=f"{s.description}; variant {name[len(s.name):]}",
                               profile_drag=cd0)


def variant_name(base: str, overrides: dict[str, float]) -> str:
    """``base[key=value,...]`` (keys sorted), or ``base`` without overrides."""
    if not overrides:
        return base
    return f"{base}[" + ",".join(f"{k}={float(overrides[k])!r}" for k in sorted(overrides)) + "]"


_VARIANT = re.compile(r"([A-Za-z0-9_.-]+)\[([^\]]*)\]")


def parse_variant(name: str) -> tuple[str, dict[str, float]]:
    """(base, overrides) of a vehicle name (no brackets: no overrides); DesignError if malformed."""
    if "[" not in name:
        return name, {}
    m = _VARIANT.fullmatch(name)
    if m is None:
        raise DesignError("", f"malformed vehicle variant {name!r} (expected base[key=value,...])")
    overrides = {}
    for part in filter(None, m[2].split(",")):
        key, eq, value = part.partition("=")
        try:
            overrides[key.strip()] = float(value)
        except ValueError:
            raise DesignError(key.strip(), f"not a number: {value!r} in {name!r}") from None
        if not eq:
            raise DesignError(key.strip(), f"expected key=value in {name!r}")
    return m[1], overrides
