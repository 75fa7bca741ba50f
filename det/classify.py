"""Outcome class of every branch from its metrics (DESIGN.md 5), vectorized over branches.

Rules are data: each is (class, test, text). The most severe class with a matching rule wins;
within it the first matching rule (in the order below) is the one recorded in ``decided_by``.
Default thresholds (all overridable in the study's ``[outcomes]`` table, documented in
docs/study_format.md):

- sim_error: ``RunResult.finite`` is False or any metric is NaN.
- catastrophic: min_rotor_speed_ratio < 0.80 (controllable floor), max_attitude > 60 deg or
  max_rate > 200 deg/s (loss of control; the simulator stops a branch past 90 deg or 200 deg/s,
  sim_jax.vehicle), touchdown_speed > 3.0 m/s (crash), touchdown_ground_speed > 10 m/s (a
  run-on landing that leaves the pad), or not landed by the horizon after losing more than 30 m
  (uncontrolled descent / ground impact).
- critical: mitigation land_now (emergency landing off-plan), not landed by the horizon,
  max_attitude > 20 deg, max_altitude_loss > 30 m, min_rotor_speed_ratio < 0.90,
  touchdown_speed > 2.0 m/s (landing-gear limit), touchdown_ground_speed > 5 m/s (an unplanned
  run-on landing on a pad sized for vertical ones).
- major: mitigation divert, min_energy_reserve < 0.10, time_above_irp > 0 s,
  max_motor_temp > 423.15 K (warning), dest_distance > 100 m.
- minor: anything else (the no-fault leaf is ``none`` and never goes through these rules).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from det.outcomes import Outcome
from sim_jax.mitigation import MITIGATIONS  # RunResult.mitigation codes 0, 1, 2


@dataclass(frozen=True)
class Thresholds:
    """Outcome thresholds, SI units (the study file gives angles in degrees)."""

    rotor_speed_floor: float = 0.80  # [-] below: catastrophic (controllable floor, estimate)
    crash_attitude: float = math.radians(60.0)  # [rad] above: loss of control
    crash_rate: float = math.radians(200.0)  # [rad/s] body rate above: loss of control (tumbling)
    crash_touchdown_speed: float = 3.0  # [m/s] above: crash
    # Ground speed at touchdown. A run-on landing is flown at or just above effective
    # translational lift (16-24 kt) onto a runway-like surface (FAA-H-8083-21B, Helicopter Flying
    # Handbook, ch. 10 "Running/Roll-On Landing"; AOPA, McAdams 2012: 20-40 kt on prepared
    # surfaces, where a skid catching an edge still rolled a Schweizer 269C over). A vertiport's
    # FATO is sized for vertical landings: 1.5 D (EASA PTS-VPT-DSN, 2022), D ~ 20 m for the
    # six-passenger quadrotor. Sliding on skids (friction ~0.3, estimate) stops in v^2 / (0.6 g).
    crash_touchdown_ground_speed: float = 10.0  # [m/s] above: crash. Estimate: a 17 m slide, past
    # the 15 m from the FATO's centre to its edge, at about ETL speed (19 kt)
    gear_touchdown_ground_speed: float = 5.0  # [m/s] above: critical. Estimate: 10 kt, a 4 m slide
    # on the pad; more is a run-on landing the pad and the gear are not meant for
    impact_altitude_loss: float = 30.0  # [m] not landed and lost more: ground impact
    critical_attitude: float = math.radians(20.0)  # [rad] above: critical excursion
    # Body rate above: critical, loss of directional control. Estimate: a vehicle that has given
    # up yaw, or a quadrotor on three rotors, turns about its thrust at 0.3-1 rad/s; 30 deg/s is
    # ten standard-rate turns (3 deg/s) and within ADS-33E-PRF's aggressive-agility yaw rates,
    # beyond anything a passenger flight commands
    critical_rate: float = math.radians(30.0)  # [rad/s]
    critical_altitude_loss: float = 30.0  # [m] above: critical excursion
    critical_rotor_speed_ratio: float = 0.90  # [-] below: critical rotor droop
    gear_touchdown_speed: float = 2.0  # [m/s] above: landing-gear limit exceeded
    reserve_min: float = 0.10  # [-] energy reserve fraction below: major
    irp_time_max: float = 0.0  # [s] time above IRP beyond: major
    motor_temp_warning: float = (
        423.15  # [K] 150 C winding warning (estimate: class H insulation 180 C minus margin)
    )
    dest_distance_max: float = 100.0  # [m] landed farther from the destination: major


@dataclass(frozen=True)
class Classification:
    """Per-branch outcome codes, the rule text that decided, and how far past it (>= 0)."""

    outcome: np.ndarray  # (B,) int8 Outcome
    decided_by: np.ndarray  # (B,) object str
    exceedance: np.ndarray  # (B,) float64 relative distance past the deciding threshold


def rules(th: Thresholds):
    """(class, metric or None, op, threshold, text) in decision order."""
    deg = math.degrees
    return (
        (Outcome.CATASTROPHIC, "min_rotor_speed_ratio", "<", th.rotor_speed_floor, None),
        (
            Outcome.CATASTROPHIC,
            "max_attitude",
            ">",
            th.crash_attitude,
            f"{deg(th.crash_attitude):g} deg",
        ),
        (Outcome.CATASTROPHIC, "max_rate", ">", th.crash_rate, f"{deg(th.crash_rate):g} deg/s"),
        (Outcome.CATASTROPHIC, "touchdown_speed", ">", th.crash_touchdown_speed, None),
        (Outcome.CATASTROPHIC, "touchdown_ground_speed", ">", th.crash_touchdown_ground_speed, None),
        (Outcome.CATASTROPHIC, "airborne_altitude_loss", ">", th.impact_altitude_loss, None),
        (Outcome.CRITICAL, "mitigation", "==", 2, "land_now"),
        (Outcome.CRITICAL, "not_landed", "==", 1, "not landed by the horizon"),
        (
            Outcome.CRITICAL,
            "max_attitude",
            ">",
            th.critical_attitude,
            f"{deg(th.critical_attitude):g} deg",
        ),
        (Outcome.CRITICAL, "max_rate", ">", th.critical_rate, f"{deg(th.critical_rate):g} deg/s"),
        (Outcome.CRITICAL, "max_altitude_loss", ">", th.critical_altitude_loss, None),
        (Outcome.CRITICAL, "min_rotor_speed_ratio", "<", th.critical_rotor_speed_ratio, None),
        (Outcome.CRITICAL, "touchdown_speed", ">", th.gear_touchdown_speed, None),
        (Outcome.CRITICAL, "touchdown_ground_speed", ">", th.gear_touchdown_ground_speed, None),
        (Outcome.MAJOR, "mitigation", "==", 1, "divert"),
        (Outcome.MAJOR, "min_energy_reserve", "<", th.reserve_min, None),
        (Outcome.MAJOR, "time_above_irp", ">", th.irp_time_max, None),
        (Outcome.MAJOR, "max_motor_temp", ">", th.motor_temp_warning, None),
        (Outcome.MAJOR, "dest_distance", ">", th.dest_distance_max, None),
    )


def _columns(metrics: dict[str, np.ndarray], landed: np.ndarray, mitigation: np.ndarray) -> dict:
    cols = {k: np.asarray(v, dtype=np.float64) for k, v in metrics.items()}
    cols["mitigation"] = np.asarray(mitigation, dtype=np.float64)
    cols["not_landed"] = (~np.asarray(landed, dtype=bool)).astype(np.float64)
    cols["airborne_altitude_loss"] = np.where(
        cols["not_landed"] > 0, cols["max_altitude_loss"], -np.inf
    )
    return cols


def _exceedance(value: np.ndarray, op: str, thr: float) -> np.ndarray:
    scale = max(abs(thr), 1e-12)
    if op == "<":
        return (thr - value) / scale
    if op == ">":
        return (value - thr) / scale
    return np.ones_like(value)


def classify(
    metrics: dict[str, np.ndarray],
    finite: np.ndarray,
    landed: np.ndarray,
    mitigation: np.ndarray,
    th: Thresholds = Thresholds(),
) -> Classification:
    """Outcome of B branches that had at least one fault (the no-fault leaf is ``none``)."""
    cols = _columns(metrics, landed, mitigation)
    n = len(np.asarray(finite))
    nan = np.zeros(n, dtype=bool)
    for v in metrics.values():
        nan |= np.isnan(np.asarray(v, dtype=np.float64))
    outcome = np.full(n, int(Outcome.MINOR), dtype=np.int8)
    decided = np.full(n, "no threshold crossed", dtype=object)
    exceed = np.zeros(n)
    open_ = np.ones(n, dtype=bool)  # not yet decided by a more severe (earlier) rule
    err = ~np.asarray(finite, dtype=bool) | nan
    outcome[err], decided[err], open_[err] = (
        int(Outcome.SIM_ERROR),
        "numerics diverged (non-finite state or metric)",
        False,
    )
    for cls, name, op, thr, text in rules(th):
        v = cols[name]
        hit = open_ & {"<": v < thr, ">": v > thr, "==": v == thr}[op]
        if not hit.any():
            continue
        outcome[hit] = int(cls)
        exceed[hit] = _exceedance(v[hit], op, thr)
        if op == "==":
            decided[hit] = f"{name}={text}" if name == "mitigation" else text
        else:
            unit = text if text is not None else f"{thr:g}"
            shown = np.degrees(v[hit]) if text and text.endswith("deg") else v[hit]
            decided[hit] = [f"{name}={x:.4g} {op} {unit}" for x in shown]
        open_ &= ~hit
    return Classification(outcome, decided, exceed)


def outcome_names(codes: np.ndarray) -> list[str]:
    """Outcome codes -> lower-case class names as written in Parquet."""
    return [Outcome(int(c)).name.lower() for c in codes]


def mitigation_names(codes: np.ndarray) -> list[str]:
    """RunResult.mitigation codes -> continue|divert|land_now."""
    return [MITIGATIONS[int(c)] for c in codes]
