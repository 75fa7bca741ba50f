"""The rotor-loss flights of the fault-tolerant-flight issue, flown on the current models: each
vehicle on the one-leg NDARC mission (dt 0.05 s) with a rotor lost in cruise at 700 s.

Run: ``python bench/rotor_loss_flights.py [--out docs/rotor_loss_flights.png]`` (about 4 min on
2 cores). Prints, per flight, how it ends (phase, time, ground and vertical speed at the end) and
its largest attitude after the fault, and draws attitude and height against time.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from det.runner import JaxSimulator  # noqa: E402
from fault_catalog.vehicles import inventory  # noqa: E402
from sim_jax.faults import fault_set, parse_fault_spec  # noqa: E402

FLIGHTS = (
    ("octo_vrpm", "motor1.no_torque@700"),
    ("hexa_vrpm_ppnnpn", "motor1.no_torque@700"),
    ("hexa_vrpm", "motor1.no_torque@700"),
    ("hexa_vp", "motor1.no_torque@700"),
    ("hexa_vp", "motor2.no_torque@700"),
    ("quad_electric", "rshaft1.shaft_break@700"),
    ("quad_electric", "rshaft2.shaft_break@700"),
)
FAULT_T = 700.0


def fly(vehicle: str, fault: str):
    """The recorded flight (DataFrame) of one vehicle with one fault, as det simulate flies it."""
    sim = JaxSimulator(vehicle, "ndarc:leg2", batch_size=1, devices=1, dt=0.05)
    event = parse_fault_spec(fault, inventory(vehicle))
    return sim.record([sim.initial_state()], [fault_set([event], 3, np.float32)])[0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/rotor_loss_flights.png")
    args = ap.parse_args()
    fig, axes = plt.subplots(2, 1, figsize=(11, 7), sharex=True)
    print(f"{'vehicle':18s} {'fault':26s} {'ends':>18s} {'t [s]':>7s} {'max att [deg]':>14s} {'ground [m/s]':>13s} {'sink [m/s]':>11s}")
    for vehicle, fault in FLIGHTS:
        df = fly(vehicle, fault)
        after = df[df["t"] >= FAULT_T]
        att = np.degrees(np.maximum(after["phi"].abs(), after["theta"].abs()))
        end = df.iloc[-1]
        print(f"{vehicle:18s} {fault:26s} {end['phase']:>18s} {end['t']:7.0f} {att.max():14.1f} "
              f"{end['ground_speed']:13.1f} {-end['climb_rate']:11.1f}")
        label = f"{vehicle} {fault.split('@')[0]}"
        axes[0].plot(after["t"], att, lw=1, label=label)
        axes[1].plot(after["t"], after["altitude"], lw=1, label=label)
    axes[0].axhline(20.0, color="0.5", ls="--", lw=0.8)
    axes[0].axhline(60.0, color="0.3", ls=":", lw=0.8)
    axes[0].set_ylabel("max(|roll|, |pitch|) [deg]")
    axes[0].set_ylim(0, 95)
    axes[1].set_ylabel("height [m]")
    axes[1].set_xlabel("mission time [s] (rotor lost at 700 s)")
    axes[0].legend(fontsize=7, ncol=2)
    axes[0].set_title("Rotor lost in cruise: attitude (critical 20 deg, catastrophic 60 deg) and height")
    fig.tight_layout()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=90)
    print(f"figure: {args.out}")


if __name__ == "__main__":
    main()
