"""Throughput of the full electric-quadrotor model: branch-steps per second.

Run: ``python bench/bench_sim.py [--steps N] [--batch B]`` (about 2-3 minutes on 2 cores).
Prints one table; all ratios are measured in the same run on the same machine:
  scan B=1                 one branch, the compiled lax.scan program
  scan B per device        the batched program on one host device
  scan B x 2 devices       the same, batch split over two host devices with shard_map
  python loop, jitted step one branch, a Python loop calling the jitted step (a per-branch
                           interpreter loop, what a MATLAB-style simulator amounts to)
  eager, op by op          one branch, the same step without compilation (jax.disable_jit)
"""
from __future__ import annotations

import os

from det.xla_env import set_xla_flags

set_xla_flags()  # two host devices, as det run has (det.xla_env)

import argparse  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402

import jax  # noqa: E402
import numpy as np  # noqa: E402

from det.runner import CHUNK_STEPS, SAVE_WINDOW, JaxSimulator  # noqa: E402
from sim_jax import packing, simulate, vehicle  # noqa: E402


def _batched(tree, b):
    return jax.tree.map(lambda a: np.broadcast_to(np.asarray(a), (b,) + np.shape(a)).copy(), tree)


def pool_call_args(sim: JaxSimulator, b: int) -> tuple:
    """The pool program's call arguments (after the params) for b nominal branches at the start,
    packed as the pool sends them (sim_jax.packing), with no save due and no early return."""
    pk_s, pk_f = sim._packings()
    s0 = packing.pack(pk_s, _batched(sim.initial_state(), b))
    f = packing.pack(pk_f, sim.empty_faults(b))
    save_t = np.full((b, SAVE_WINDOW), 1e9, np.float32)
    saved = tuple(np.repeat(m[:, None], SAVE_WINDOW, axis=1) for m in s0)
    return s0, f, save_t, saved, np.zeros(b, np.int32), np.float32(1e9), np.int32(b + 1), ()


def time_program(sim: JaxSimulator, b: int, n_chunks: int) -> tuple[float, float]:
    """(compile seconds, branch-steps per second) of the batched chunk program: the pool's own
    (its save window), so that a study run after it in the same process finds it compiled."""
    fn = sim._program(b, n_chunks)
    args = pool_call_args(sim, b)
    t = time.perf_counter()
    jax.block_until_ready(fn(*args))  # compiles, then one call
    t_compile = time.perf_counter() - t
    t = time.perf_counter()
    jax.block_until_ready(fn(*args))
    return t_compile, b * n_chunks * CHUNK_STEPS / (time.perf_counter() - t)


def flops_per_step(sim: JaxSimulator, b: int) -> float:
    """XLA's cost analysis of one batched step at batch b (the pool's: branch axis last), per
    branch [flop/branch-step]."""
    last = lambda tree: jax.tree.map(lambda a: np.moveaxis(a, 0, -1), tree)  # noqa: E731
    s0, f = last(_batched(sim.initial_state(), b)), last(sim.empty_faults(b))
    stepped = simulate.batched_step(sim.cfg)
    cost = jax.jit(lambda s, ff: stepped(sim.params, s, ff, ())[0]).lower(s0, f).compile().cost_analysis()
    cost = cost[0] if isinstance(cost, list) else cost
    return float(cost["flops"]) / b


def sgemm_peak(n: int = 2048, repeats: int = 5) -> float:
    """Measured float32 matrix-multiply rate of this machine (NumPy's BLAS, all cores) [flop/s]."""
    a = np.random.default_rng(0).standard_normal((n, n)).astype(np.float32)
    a @ a
    t = time.perf_counter()
    for _ in range(repeats):
        a @ a
    return repeats * 2.0 * n**3 / (time.perf_counter() - t)


def time_loop(sim: JaxSimulator, n_steps: int, jit: bool) -> float:
    step = jax.jit(vehicle.step, static_argnums=0) if jit else vehicle.step
    s = sim.initial_state()
    f = jax.tree.map(lambda a: a[0], sim.empty_faults(1))
    s, _ = step(sim.cfg, sim.params, s, f)  # warm up / compile
    t = time.perf_counter()
    with jax.disable_jit(not jit):
        for _ in range(n_steps):
            s, _ = step(sim.cfg, sim.params, s, f)
    jax.block_until_ready(s)
    return n_steps / (time.perf_counter() - t)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=1024, help="branches per device")
    ap.add_argument("--chunks", type=int, default=10, help="chunks of 20 steps per timed call")
    args = ap.parse_args()
    one = JaxSimulator("quad_electric", "ndarc", batch_size=1, devices=1)
    two = JaxSimulator("quad_electric", "ndarc", batch_size=2 * args.batch, devices=2)
    rows = []
    c1, r1 = time_program(one, 1, args.chunks)
    rows.append(("scan B=1", 1, c1, r1))
    cb, rb = time_program(one, args.batch, args.chunks)
    rows.append((f"scan B={args.batch}, 1 device", args.batch, cb, rb))
    c2, r2 = time_program(two, 2 * args.batch, args.chunks)
    rows.append((f"scan B={args.batch} x 2 devices", 2 * args.batch, c2, r2))
    rows.append(("python loop, jitted step", 1, float("nan"), time_loop(one, 200, jit=True)))
    rows.append(("eager, op by op", 1, float("nan"), time_loop(one, 3, jit=False)))
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, jax {jax.__version__}, "
          f"dt {one.dt_s} s, model: electric quadrotor (rotors, flapping, airframe, drivetrain, PMSM drives, "
          f"battery, speed control, LQI, guidance)")
    print(f"{'program':34s} {'batch':>6s} {'compile s':>10s} {'branch-steps/s':>15s} {'vs B=1':>8s} {'vs loop':>9s} {'vs eager':>9s}")
    loop, eager = rows[3][3], rows[4][3]
    for name, b, c, r in rows:
        print(f"{name:34s} {b:6d} {c:10.1f} {r:15.1f} {r / r1:8.1f} {r / loop:9.1f} {r / eager:9.0f}")
    flops, peak = flops_per_step(one, args.batch), sgemm_peak()
    print(f"XLA cost analysis: {flops:,.0f} flop per branch-step; measured SGEMM peak {peak / 1e9:.1f} GFLOP/s, "
          f"so the arithmetic limit is {peak / flops:,.0f} branch-steps/s and the 2-device kernel reaches "
          f"{100 * r2 * flops / peak:.1f} % of it")


if __name__ == "__main__":
    main()
