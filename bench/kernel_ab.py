"""A/B of model variants in the pool's compiled kernel, in one process.

    python bench/kernel_ab.py VARIANTS.py [--devices 1] [--slots 384] [--pairs 8]

VARIANTS.py defines ``VARIANTS``: {name: function that patches the model}, the first the
reference (it should undo the others' patches). Each variant is traced and compiled ahead of
time and its executable kept, so that alternating calls run the variants' own programs (a
wrapper kept across ``jax.clear_caches()`` traces again with whatever patch is current: the
harness of bench/README.md's fourth to seventh passes compared a program with itself). Prints
each variant's largest output difference from the first and its rate ratios, pair by pair.
Example: ``bench/ab_integrators.py``.
"""
from __future__ import annotations

import argparse
import os
import runpy
import statistics
import sys
import time
from functools import partial
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from det.xla_env import set_xla_flags


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("variants", type=Path)
    ap.add_argument("--devices", type=int, default=1)
    ap.add_argument("--slots", type=int, default=384)
    ap.add_argument("--chunks", type=int, default=10, help="chunks per call")
    ap.add_argument("--pairs", type=int, default=8)
    args = ap.parse_args()
    set_xla_flags()
    os.environ["XLA_FLAGS"] = os.environ["XLA_FLAGS"].replace(
        "device_count=2", f"device_count={args.devices}")
    import jax
    import numpy as np
    from bench_sim import pool_call_args

    from det import runner
    from sim_jax import simulate

    b = args.slots
    sim = runner.JaxSimulator("quad_electric", "ndarc", b, args.devices, dt=0.1)
    variants = runpy.run_path(str(args.variants))["VARIANTS"]
    call_args = pool_call_args(sim, b)
    programs, outputs = {}, {}
    for name, patch in variants.items():
        patch()
        runner._compiled.cache_clear()
        simulate.batched_step.cache_clear()
        jax.clear_caches()
        fn = sim._program(b, args.chunks)  # partial(program, ..., params)
        head, p = fn.args[:-1], fn.args[-1]
        jitted = jax.jit(lambda p, *a, _f=fn.func, _h=head, _k=dict(fn.keywords): _f(*_h, p, *a, **_k))
        t = time.perf_counter()
        programs[name] = partial(jitted.lower(p, *call_args).compile(), p)
        print(f"{name}: compiled in {time.perf_counter() - t:.1f} s", flush=True)
        outputs[name] = [np.asarray(x) for x in jax.tree.leaves(jax.block_until_ready(programs[name](*call_args)))]
    names = list(variants)
    for name in names[1:]:
        with np.errstate(invalid="ignore"):  # inf - inf where both are inf
            diff = max((float(np.nanmax(np.abs(a - r))) for a, r in zip(outputs[name], outputs[names[0]])
                        if a.dtype.kind == "f" and a.size), default=0.0)
        print(f"{name}: largest output difference from {names[0]} {diff:.3g}")
    rates: dict = {n: [] for n in names}
    steps = b * args.chunks * runner.CHUNK_STEPS
    for pair in range(args.pairs):
        for name in names if pair % 2 == 0 else names[::-1]:
            t = time.perf_counter()
            jax.block_until_ready(programs[name](*call_args))
            rates[name].append(steps / (time.perf_counter() - t))
    for name in names:
        ratios = [a / r for a, r in zip(rates[name], rates[names[0]])]
        print(f"{name}: {statistics.median(rates[name]):,.0f} branch-steps/s, vs {names[0]} median "
              f"{statistics.median(ratios):.3f} [{' '.join(f'{x:.2f}' for x in ratios)}]")


if __name__ == "__main__":
    main()
