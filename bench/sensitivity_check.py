"""Margin derivatives by reverse mode (det.sensitivity) against central finite differences of the
same flights, on the boundary branches of a finished study (issue 29's must-show).

    python bench/sensitivity_check.py RUN_DIR [--branches 6] [--keys a,b]

For each branch side of a class boundary (up to --branches of them), each design number and the
fault onset: the reverse-mode derivative of its margin, and central differences at several
steps (relative steps of the design number; whole vehicle steps of the onset, both flights
started from their own onset states), with the relative difference at each step. Prints a
table; the steps show where float32 rounding or a discrete decision takes over.
"""
from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import jax
import numpy as np
import pandas as pd

from det import sensitivity as sn
from sim_jax import adjoint
from vehicles import build, design

THETA_STEPS = (1e-2, 1e-3, 1e-4)  # relative
ONSET_STEPS = (1, 2, 4, 8)  # vehicle steps


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("run_dir")
    ap.add_argument("--branches", type=int, default=6)
    ap.add_argument("--keys", default="")
    a = ap.parse_args()
    study, sim, modes = sn.set_up(Path(a.run_dir))
    keys = a.keys.split(",") if a.keys else list(sn.parameters_of(sim.spec))
    br, ev = pd.read_parquet(f"{a.run_dir}/branches.parquet"), pd.read_parquet(f"{a.run_dir}/events.parquet")
    b = sn.boundaries(br, ev, study.outcomes)
    b = b[b.reason == ""]
    sides = sn.sides_of(b)[: a.branches]
    paths = sn._paths(br, ev, {s[0] for s in sides})
    t_end = dict(zip(br.branch_id, br.t_end))
    cfg, p = sim.cfg, sim.params
    post = max(t_end[s[0]] - paths[s[0]][-1][1] for s in sides) + max(ONSET_STEPS) * cfg.dt
    n_steps = int(math.ceil(post / cfg.dt)) + 4
    mg = sn.margins_of([s[1:] for s in sides])
    t0 = time.perf_counter()
    f, f_before, x0 = sn.onset_inputs(sim, modes, [paths[s[0]] for s in sides])
    each = [jax.tree.map(lambda a: np.asarray(a)[i], (x0, f, mg, f_before)) for i in range(len(sides))]
    grads = [adjoint.margin_gradients(cfg, n_steps, p, *e[:3]) for e in each]
    m = np.array([float(g[0]) for g in grads])
    stacked = lambda trees: jax.tree.map(lambda *a: np.stack([np.asarray(x) for x in a]), *trees)
    gp, gx = stacked([g[1] for g in grads]), stacked([g[2] for g in grads])
    ad_onset = sn.contract_state(gx, stacked([adjoint.nominal_rate(cfg, p, e[0], e[3]) for e in each]))
    tangents, _ = sn.design_tangents(sim.spec, p, keys)
    print(f"{len(sides)} branches, {n_steps} steps after the onset: reverse pass {time.perf_counter() - t0:.0f} s")
    rows = []
    for key in keys:
        ad = sn.contract(gp, tangents[key])
        value = design.PARAMETERS[key].get(sim.spec)
        for rel in THETA_STEPS:
            h = rel * abs(value)
            pm = [build.to_f32(build.held_controller_params(design.variant(sim.spec, {key: value + s * h}), p))
                  for s in (1.0, -1.0)]
            hi, lo = (np.array([float(adjoint.margin_gradients(cfg, n_steps, q, *e[:3])[0]) for e in each]) for q in pm)
            fd = (np.asarray(hi, np.float64) - np.asarray(lo, np.float64)) / (2.0 * h)
            rows += [_row(s, key, rel, ad[i], fd[i], m[i]) for i, s in enumerate(sides)]
    for k in ONSET_STEPS:
        shifted = [[(mm, t + s * k * cfg.dt) if j == len(path) - 1 else (mm, t) for j, (mm, t) in enumerate(path)]
                   for path in (paths[s[0]] for s in sides) for s in (1.0, -1.0)]
        fs, _, xs = sn.onset_inputs(sim, modes, shifted)
        both = jax.tree.map(lambda a: np.asarray(a), xs)
        mgs = sn.margins_of([s[1:] for s in sides for _ in (0, 1)])
        ms = np.array([float(adjoint.margin_gradients(cfg, n_steps, p, *jax.tree.map(
            lambda a: np.asarray(a)[i], (xs, fs, mgs)))[0]) for i in range(2 * len(sides))])
        t = np.asarray(both.t, np.float64)
        fd = (ms[0::2] - ms[1::2]) / (t[0::2] - t[1::2])
        rows += [_row(s, "onset", k, ad_onset[i], fd[i], m[i]) for i, s in enumerate(sides)]
    out = pd.DataFrame(rows)
    pd.set_option("display.width", 200)
    print(out.to_string(index=False, float_format=lambda x: f"{x:.5g}"))


def _row(side, key, step, ad, fd, m) -> dict:
    return dict(branch=side[0], rule=f"{side[1]} {side[2]} {side[3]:.4g}", margin=float(m), derivative=key,
                step=step, autodiff=float(ad), central_difference=float(fd),
                relative_difference=abs(float(ad) - float(fd)) / max(abs(float(fd)), 1e-30))


if __name__ == "__main__":
    main()
