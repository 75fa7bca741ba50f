"""`det run --backend ray` on a local 2-worker Ray cluster against `--backend local`, same study,
same run, and a projection of a 1,000,000-branch study on N nodes.

Run: ``python bench/bench_ray.py [--study STUDY.toml] [--actors 2]`` (default: a small study of
the second NDARC leg, about 5-10 minutes on 2 cores). Prints, per backend, the set-up time
(trim, controller design, nominal flight; for Ray also the cluster and its actors) and the
study's wall time, flown twice: first compiling the pool programs, then with them compiled;
the overhead ratio ray / local of the study's wall time; the Ray
backend's cost per call and the actors' balance; whether the two runs' tables are identical;
and the projection (its model is printed with it, and described in bench/README.md).
"""
from __future__ import annotations

import os

from det.xla_env import set_xla_flags

set_xla_flags()  # two host devices, as det run has (det.xla_env)

import argparse  # noqa: E402
import math  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from functools import partial  # noqa: E402
from pathlib import Path  # noqa: E402

import jax  # noqa: E402
import numpy as np  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402
import ray  # noqa: E402

from uam_det import cli  # noqa: E402
from det.engine import run_study  # noqa: E402
from det.progress import NoProgress  # noqa: E402
from det.schema import METRICS  # noqa: E402
from det.ray_backend import RaySimulator  # noqa: E402
from det.runner import JaxSimulator  # noqa: E402
from det.study import load_study  # noqa: E402
from fault_catalog.catalog import load_default_catalog  # noqa: E402

STUDY = Path(__file__).resolve().parent / "ray_study.toml"  # the default study
TABLES = ("branches.parquet", "events.parquet", "summary.parquet")
TARGET = 1_000_000  # branches of the projected study


def _fly(study, sim, modes, out: Path) -> float:
    t = time.perf_counter()
    run_study(study, sim, modes, out, progress=NoProgress())
    return time.perf_counter() - t


def _differences(a: Path, b: Path) -> str:
    same = [pq.read_table(a / n).equals(pq.read_table(b / n)) for n in TABLES]
    if all(same):
        return "identical (bit for bit)"
    x = pq.read_table(a / "branches.parquet").to_pandas()
    y = pq.read_table(b / "branches.parquet").to_pandas()
    if len(x) != len(y):
        return f"NOT identical: {len(x)} vs {len(y)} branches"
    outcomes = int((x["outcome"] != y["outcome"]).sum())
    probs = bool((x["abs_probability"] == y["abs_probability"]).all())
    rel = max(float(np.nanmax(np.abs(x[m] - y[m]) / np.maximum(np.abs(x[m]), 1e-30)))
              for m, _, _ in METRICS)
    return (f"not bit for bit: {outcomes} of {len(x)} outcomes differ, probabilities "
            f"{'identical' if probs else 'differ'}, metrics within {rel:.1e} relative")


def _flown(pool: RaySimulator) -> np.ndarray:
    """The pool's running totals: calls, actor busy time, wait time, critical time [s]."""
    return np.array([pool.calls, pool.busy_s.sum(), pool.wait_s, pool.critical_s])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--study", type=Path, help="study file (default: a small ndarc:leg2 study)")
    ap.add_argument("--actors", type=int, default=2,
                    help="Ray actors (= CPUs of the local cluster)")
    ap.add_argument("--cores-per-node", type=int, default=2, help="actors per node, projection")
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="bench_ray_"))
    study = load_study(args.study or STUDY)
    modes = list(load_default_catalog(study.vehicle.name).modes)
    jax.config.update("jax_compilation_cache_dir", str(work / "jax_cache"))  # cold for both
    make = partial(JaxSimulator, study.vehicle.name, study.mission.name, dt=study.run.dt)

    t = time.perf_counter()
    local = make(study.run.slots, study.run.devices)
    local_setup = time.perf_counter() - t
    local_cold = _fly(study, local, modes, work / "local_cold")
    local_warm = _fly(study, local, modes, work / "local")  # its programs compiled

    t = time.perf_counter()
    ray.init(num_cpus=args.actors, include_dashboard=False, log_to_driver=False)
    cluster_s = time.perf_counter() - t
    t = time.perf_counter()
    pool = RaySimulator(partial(cli._one_device, make), study.run.slots, args.actors)
    actors_s = time.perf_counter() - t
    ray_cold = _fly(study, pool, modes, work / "ray_cold")
    before = _flown(pool)
    ray_warm = _fly(study, pool, modes, work / "ray")
    calls, busy, wait, critical = _flown(pool) - before
    rows = pool.rows_per_actor.tolist()
    pool.close()
    ray.shutdown()

    n = pq.read_metadata(work / "ray" / "branches.parquet").num_rows
    per_call = (wait - critical) / calls  # transport, scheduling, merging
    balance = busy / (args.actors * critical)
    print(f"study: {Path(args.study).name if args.study else STUDY.name}, {n} branches, "
          f"batch {study.run.batch_size}, slots {study.run.slots}; {os.cpu_count()} cores, "
          f"jax {jax.__version__}, ray {ray.__version__}; shared machine: timings are noisy")
    print(f"{'backend':32s} {'set-up s':>9s} {'1st study s':>12s} {'2nd study s':>12s}")
    print(f"{'local (' + str(study.run.devices) + ' host devices)':32s} {local_setup:9.1f} "
          f"{local_cold:12.1f} {local_warm:12.1f}")
    print(f"{'ray (' + str(args.actors) + ' actors, local cluster)':32s} "
          f"{cluster_s + actors_s:9.1f} {ray_cold:12.1f} {ray_warm:12.1f}"
          f"   (set-up: cluster {cluster_s:.1f} s, actors {actors_s:.1f} s)")
    print("  1st study: compiles its pool programs; 2nd: the same study again, programs compiled")
    print(f"overhead ratio ray / local, study wall time: {ray_cold / local_cold:.2f} (1st), "
          f"{ray_warm / local_warm:.2f} (2nd)")
    print(f"ray, 2nd study: {calls:.0f} calls, {per_call * 1e3:.0f} ms per call beyond the busiest "
          f"actor, actor balance {balance:.2f}; live rows per actor, both studies {rows}")
    print(f"tables ray vs local: {_differences(work / 'local', work / 'ray')}")
    _project(n, busy, ray_warm - wait, per_call, balance,
             study.run.batch_size / args.actors, cluster_s + actors_s, args.cores_per_node)


def _project(n: int, busy: float, driver: float, per_call: float, balance: float, share: float,
             setup: float, cores: int) -> None:
    """Print T(N) for a TARGET-branch study on N nodes of ``cores`` actors (model in README)."""
    w, d = busy / n, driver / n  # actor-seconds and driver seconds per branch
    print(f"projection, {TARGET:,} branches of this study's mix: T(N) = set-up + {TARGET:,} d "
          f"+ {TARGET:,} / (N c) (w / e + o / s)")
    print(f"  w = {w * 1e3:.2f} ms actor time per branch, d = {d * 1e3:.2f} ms driver time per "
          f"branch, e = {balance:.2f} balance, o = {per_call * 1e3:.0f} ms per call, "
          f"s = {share:.0f} rows per actor per call, c = {cores}, set-up {setup:.0f} s")
    print(f"{'nodes':>6s} {'actors':>7s} {'hours':>7s} {'speed-up':>9s} {'driver share':>13s}")
    t1 = None
    for nodes in (1, 2, 4, 8, 16, 32, 64, 128):
        fly = TARGET / (nodes * cores) * (w / balance + per_call / share)
        total = setup + TARGET * d + fly
        t1 = t1 or total
        print(f"{nodes:6d} {nodes * cores:7d} {total / 3600:7.2f} {t1 / total:9.1f} "
              f"{TARGET * d / total:13.0%}")
    print(f"  bound as N grows: the driver's {TARGET * d / 3600:.2f} h (engine bookkeeping in one "
          f"process); from N = {math.ceil(w / balance / d / cores)} nodes on it is the larger part")


if __name__ == "__main__":
    main()
