"""A vehicle as plain numbers for a run folder's manifest (docs/report.md): its VehicleSpec as a
flat dict with the unit in each key, and its drive's EM + ESC efficiency map on a grid.

Every numeric VehicleSpec field must have a key in SPEC_KEYS (tests/test_run_end_to_end.py
checks it), so a new vehicle number cannot silently miss the report.
"""
from __future__ import annotations

import dataclasses

import jax
import numpy as np

from sim_jax import efficiency_map as em
from sim_jax import electric_drive as ed
from vehicles import build
from vehicles.common import VehicleSpec

# VehicleSpec field -> manifest key (unit as suffix; none for a pure number). Tuple fields are
# per body axis: "{}" in their key takes x, y, z; sub-spec fields (motors, engines) map each of
# their fields. Parts a vehicle lacks (None) have no key.
SPEC_KEYS = {
    "gross_mass": "gross_mass_kg",
    "radius": "rotor_radius_m",
    "solidity": "rotor_solidity",
    "tip_speed": "tip_speed_m_s",
    "n_blades": "n_blades",
    "twist": "blade_twist_rad",
    "lift_slope": "lift_slope_per_rad",
    "lock": "lock_number",
    "flap_freq": "flap_frequency_per_rev",
    "figure_of_merit": "figure_of_merit",
    "kappa": "induced_power_factor",
    "hub_spacing": "hub_spacing_per_diameter",
    "hub_height": "hub_height_per_diameter",
    "rear_rise": "rear_rise_per_diameter",
    "cg_forward": "cg_forward_m",
    "gyration": "gyration_radius_{}_per_rotor_radius",
    "drag_area": "drag_area_{}_m2",
    "eta_gear": "eta_gear",
    "eta_clutch": "eta_clutch",
    "eta_cross": "eta_cross",
    "battery_energy": "battery_energy_J",
    "battery_packs": "battery_packs",
    "profile_drag": "blade_cd0",
    "hub_inertia": "hub_inertia_kg_m2",
    "leg_length": "leg_length_m",
    "cruise_height": "cruise_height_m",
    "cruise_speed": "cruise_speed_m_s",
    "climb_speed": "climb_speed_m_s",
    "climb_rate": "climb_rate_m_s",
    "descent_rate": "descent_rate_m_s",
    "vertical_rate": "vertical_rate_m_s",
    "hover_height": "hover_height_m",
    "low_hover_height": "low_hover_height_m",
    "ground_altitude": "ground_altitude_m",
    "delta_isa": "delta_isa_K",
    "motors": {"mcp": "motor_mcp_W", "irp": "motor_irp_W", "rated_speed": "motor_rated_speed_rad_s",
               "inertia": "motor_inertia_kg_m2"},
    "engines": {"mrp": "engine_mrp_W", "count": "n_engines", "fuel_capacity": "fuel_capacity_kg"},
    "gearbox_inertia": "gearbox_inertia_kg_m2",
    "n_rotors": "n_rotors",
    "spins": "spin_{}",
    "direct_drive": "direct_drive",
    "max_speed_ratio": "max_rotor_speed_ratio",
    "min_speed_ratio": "min_rotor_speed_ratio",
    "speed_loop_bandwidth": "speed_loop_bandwidth_rad_s",
}
ROTOR_TUPLES = ("spins",)  # per-rotor tuple fields: "{}" takes the 1-based rotor number
AXES = ("x", "y", "z")
MAP_POINTS = 41  # grid points per axis of the efficiency map
MAP_SPEED_RANGE = (0.05, 1.25)  # of the base speed: the map falls off above ~1.1x (|v|^3 loss)


def spec_params(s: VehicleSpec) -> dict[str, float]:
    """The spec's numbers (SI, unit in the key), plus the derived rotor speed and gear ratio."""
    out: dict[str, float] = {}
    for f in dataclasses.fields(s):
        value = getattr(s, f.name)
        if isinstance(value, str) or value is None or (f.name == "battery_packs" and s.battery_energy is None):
            continue
        key = SPEC_KEYS[f.name]
        if isinstance(key, dict):
            out |= {key[g.name]: _number(getattr(value, g.name)) for g in dataclasses.fields(value)}
        elif isinstance(value, tuple):
            names = range(1, len(value) + 1) if f.name in ROTOR_TUPLES else AXES
            out |= {key.format(a): float(v) for a, v in zip(names, value)}
        else:
            out[key] = _number(value)
    out["rotor_speed_rad_s"] = float(s.omega_nominal)
    out["gear_ratio"] = build.gear_ratio(s)
    return out


def _number(value):
    return value if isinstance(value, int) else float(value)  # bool is an int: kept as 0/1


def manifest_entries(s: VehicleSpec, power, envelope: bool = True) -> dict:
    """Manifest entries (det.engine) of a vehicle and its powertrain params: its numbers, its
    electric drive's efficiency map where it has electric drives, and (envelope) the degraded
    flight envelope of each of its configurations."""
    drive = getattr(getattr(power, "elec", power), "drive", None)
    out: dict = {"vehicle_params": spec_params(s)}
    if drive is not None:
        out["motor_efficiency_map"] = motor_efficiency_map(drive)
    if envelope:
        out["flight_envelope"] = envelope_entries(s)
    return out


def envelope_entries(s: VehicleSpec) -> list[dict]:
    """One entry per configuration (vehicles.envelope): label, mitigation strategy, and per
    scheduled speed whether level flight has margin, the largest climb and descent rates that
    do and the margin that limits each (docs/report.md)."""
    return [
        {"configuration": d.label, "strategy": d.strategy, "speed_m_s": np.round(e.speeds, 3).tolist(),
         "level": [bool(v) for v in e.level], "climb_m_s": np.round(e.climb, 3).tolist(),
         "descent_m_s": np.round(e.descent, 3).tolist(), "level_limit": list(e.level_limit),
         "climb_limit": list(e.climb_limit), "descent_limit": list(e.descent_limit),
         "yaw_kept": [bool(k) for k in d.yaw_kept]}
        for d, e in zip(build.designs(s), build.envelopes(s))
    ]


_efficiency = jax.jit(em.efficiency)  # one compiled program, not one per operation (~1 s)


def motor_efficiency_map(drive: ed.DriveParams, n: int = MAP_POINTS) -> dict[str, list]:
    """EM + ESC efficiency (0..1, motoring) of one drive on an n x n grid: speed over
    MAP_SPEED_RANGE of the base speed [rad/s], torque up to the ESC current limit [N m];
    ``efficiency[i][j]`` is at ``torque_Nm[i]``, ``speed_rad_s[j]``."""
    base = float(drive.omega_base)
    speed = np.linspace(*MAP_SPEED_RANGE, n) * base
    t_max = float(drive.i_max) * float(ed.torque_constant(drive))
    torque = np.linspace(t_max / n, t_max, n)
    grid = np.float32(torque[:, None]), np.float32(speed[None, :])
    eta = np.asarray(_efficiency(drive.eff, *grid), np.float64)
    return {
        "speed_rad_s": np.round(speed, 3).tolist(),
        "torque_Nm": np.round(torque, 3).tolist(),
        "efficiency": np.round(eta, 5).tolist(),
    }
