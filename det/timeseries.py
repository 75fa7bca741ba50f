"""Recorded trajectories to the time-series table of DESIGN.md 13 (SI units, 1-based names)."""
from __future__ import annotations

import jax
import numpy as np
import pandas as pd

from sim_jax.airframe import body_to_ned
from sim_jax.mission import PHASES

UNITS = {
    "t": "s", "x": "m", "y": "m", "z": "m", "altitude": "m", "u": "m/s", "v": "m/s", "w": "m/s",
    "ground_speed": "m/s", "climb_rate": "m/s", "phi": "rad", "theta": "rad", "psi": "rad",
    "p": "rad/s", "q": "rad/s", "r": "rad/s", "rotor_speed": "rad/s", "collective": "rad",
    "rotor_thrust": "N", "rotor_torque": "N m", "flap_long": "rad", "flap_lat": "rad", "motor_speed": "rad/s", "motor_torque": "N m",
    "motor_power": "W", "motor_iq": "A", "motor_temp": "K", "battery_soc": "-", "battery_voltage": "V",
    "battery_current": "A", "battery_power": "W", "battery_temp": "K", "pack_soc": "-", "pack_temp": "K",
    "engine_ng": "rpm", "engine_np": "rpm", "engine_power": "W", "fuel_flow": "kg/s", "generator_power": "W",
}

_rotations = jax.jit(jax.vmap(body_to_ned))  # (T, 3) Euler angles -> (T, 3, 3), one call


def unit_of(column: str) -> str:
    base = column.rstrip("0123456789").rstrip("_")
    return UNITS.get(base, UNITS.get(column, "-"))


def frame(states, outputs, gear_ratio: np.ndarray, rotor_nodes, drive_nodes) -> pd.DataFrame:
    """One branch: states/outputs leaves with a leading time axis -> DataFrame up to its end."""
    b = states.mech.body
    t = np.asarray(states.t, np.float64)
    end = np.asarray(states.done)
    n = int(np.argmax(end)) + 1 if end.any() else len(t)
    euler, vel, pos = (np.asarray(a)[:n] for a in (b.euler, b.vel, b.pos))
    # rotated at the recording's full length, the same for every branch of a recording call:
    # one compile of _rotations for them all, not one per trajectory length (~50 ms each)
    v_ned = np.einsum("tij,tj->ti", np.asarray(_rotations(np.asarray(b.euler)))[:n], vel)
    cols: dict[str, np.ndarray] = {
        "t": t[:n],
        "phase": np.array(PHASES, dtype=object)[np.asarray(outputs.phase)[:n]],
        "x": pos[:, 0], "y": pos[:, 1], "z": pos[:, 2], "altitude": -pos[:, 2],
        "u": vel[:, 0], "v": vel[:, 1], "w": vel[:, 2],
        "ground_speed": np.hypot(v_ned[:, 0], v_ned[:, 1]), "climb_rate": -v_ned[:, 2],
        "phi": euler[:, 0], "theta": euler[:, 1], "psi": euler[:, 2],
    }
    rates = np.asarray(b.rates)[:n]
    cols.update(p=rates[:, 0], q=rates[:, 1], r=rates[:, 2])
    omega = np.asarray(states.mech.omega)[:n]
    flap = np.asarray(states.mech.flap)[:n]  # tip-path-plane tilt towards body +x (aft flapping < 0), +y
    for i, node in enumerate(rotor_nodes):
        cols[f"rotor_speed_{i + 1}"] = omega[:, node]
        cols[f"collective_{i + 1}"] = np.asarray(outputs.collective)[:n, i]
        cols[f"rotor_thrust_{i + 1}"] = np.asarray(outputs.rotor_thrust)[:n, i]
        cols[f"rotor_torque_{i + 1}"] = np.asarray(outputs.rotor_torque)[:n, i]
        cols[f"flap_long_{i + 1}"], cols[f"flap_lat_{i + 1}"] = flap[:, i, 0], flap[:, i, 1]
    cols.update(_power_columns(outputs.power, omega, gear_ratio, drive_nodes, n))
    return pd.DataFrame({k: np.asarray(v, dtype=object if k == "phase" else np.float64) for k, v in cols.items()})


def _power_columns(pw, omega, gear_ratio, drive_nodes, n: int) -> dict[str, np.ndarray]:
    """Columns of the powertrain parts the vehicle has (PowerOut fields that are not None)."""
    cols: dict[str, np.ndarray] = {}
    if pw.iq is not None:  # electric drives on the drive nodes
        for i, node in enumerate(drive_nodes):
            cols[f"motor_speed_{i + 1}"] = omega[:, node] * gear_ratio[i]
            cols[f"motor_torque_{i + 1}"] = np.asarray(pw.torque)[:n, i]
            cols[f"motor_power_{i + 1}"] = np.asarray(pw.p_shaft)[:n, i]
            cols[f"motor_iq_{i + 1}"] = np.asarray(pw.iq)[:n, i]
            cols[f"motor_temp_{i + 1}"] = np.asarray(pw.motor_temp)[:n, i]
    if pw.battery_voltage is not None:
        for name in ("soc", "voltage", "current", "power", "temp"):
            cols[f"battery_{name}"] = np.asarray(getattr(pw, f"battery_{name}"))[:n]
        packs = np.asarray(pw.pack_soc).shape[1]
        for k in range(packs if packs > 1 else 0):  # one pack: battery_soc and battery_temp are its own
            cols[f"pack_soc_{k + 1}"] = np.asarray(pw.pack_soc)[:n, k]
            cols[f"pack_temp_{k + 1}"] = np.asarray(pw.pack_temp)[:n, k]
    if pw.engine is not None:
        eng = pw.engine
        for k in range(np.asarray(eng.ng).shape[1]):
            cols[f"engine_ng_{k + 1}"] = np.asarray(eng.ng)[:n, k]
            cols[f"engine_np_{k + 1}"] = np.asarray(eng.np)[:n, k]
            cols[f"engine_power_{k + 1}"] = np.asarray(eng.power)[:n, k]
            cols[f"fuel_flow_{k + 1}"] = np.asarray(eng.fuel_flow)[:n, k]
    if pw.generator_power is not None:
        cols["generator_power"] = np.asarray(pw.generator_power)[:n]
    return cols
