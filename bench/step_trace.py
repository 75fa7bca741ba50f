"""One branch flown at several vehicle steps with every step kept, printed every 0.5 s from a
time on: where flights at two dts part (bench/README.md, the hexa- and octocopters' step).

Run: ``python bench/step_trace.py octo_vrpm bearing2.bearing_fracture@1166.71 --show 1166.5 --end 1178
[--dt 0.05 0.1] [--mission ndarc]``. Prints per step kept: time, guidance mode, Euler angles
[deg], body rates [rad/s], body velocity [m/s], rotor speeds [rad/s] and thrusts [kN].
"""
from __future__ import annotations

import argparse

from det.xla_env import set_xla_flags

set_xla_flags()  # two host devices, as det run has (det.xla_env)

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from sim_jax.faults import fault_set, parse_fault_spec  # noqa: E402
from sim_jax.vehicle import step  # noqa: E402
from vehicles import build, registry  # noqa: E402


def trace(vehicle: str, mission: str, fault: str, dt: float, t_end: float) -> dict[str, np.ndarray]:
    """Every step of one branch from the mission's start to ``t_end`` [s] at step ``dt`` [s]."""
    s = registry.spec(vehicle)
    cfg = build.config(s, dt)
    p = build.vehicle_params(s, mission)
    f = fault_set([parse_fault_spec(fault)], cfg.n_fault_slots)
    rotors = jnp.array(cfg.drivetrain.rotor_nodes)

    def one(pf, st):
        new, out = step(cfg, pf[0], st, pf[1])
        b = new.mech.body
        return new, dict(t=new.t, mode=new.guid.mode, euler=b.euler, rates=b.rates, vel=b.vel,
                         omega=new.mech.omega[rotors], thrust=out.rotor_thrust)

    n = int(round(t_end / dt))
    fly = jax.jit(lambda pp, ff, st: jax.lax.scan(lambda c, _: one((pp, ff), c), st, None, length=n)[1])
    return {k: np.asarray(v) for k, v in fly(p, f, build.initial_state(s, p)).items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("vehicle")
    ap.add_argument("fault", help="COMPONENT.EFFECT@T, as det simulate --fault")
    ap.add_argument("--show", type=float, required=True, help="first time printed [s]")
    ap.add_argument("--end", type=float, required=True, help="last time flown [s]")
    ap.add_argument("--dt", type=float, nargs="+", default=[0.05, 0.1])
    ap.add_argument("--mission", default="ndarc")
    args = ap.parse_args()
    np.set_printoptions(linewidth=200)
    for dt in args.dt:
        tr = trace(args.vehicle, args.mission, args.fault, dt, args.end)
        print(f"dt {dt} s")
        for i in np.flatnonzero(tr["t"] >= args.show)[:: max(1, int(round(0.5 / dt)))]:
            print(f"{tr['t'][i]:8.2f} mode {int(tr['mode'][i])} euler {np.degrees(tr['euler'][i]).round(1)} "
                  f"rates {tr['rates'][i].round(3)} vel {tr['vel'][i].round(1)} omega {tr['omega'][i].round(1)} "
                  f"thrust {np.round(tr['thrust'][i] / 1e3, 1)}")


if __name__ == "__main__":
    main()
