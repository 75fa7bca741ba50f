"""Pool size against a whole study's engine time, measured in one process: how many slots a
study's compiled pool should fly, and whether ``slots = "auto"`` picks well.

Run: ``python bench/bench_slots.py [STUDY.toml] [--slots auto,256,768] [--repeats 2]`` (default
the flagship; minutes per value on 2 cores). One simulator is set up once; for each repeat,
each slot count in turn (alternating, as this machine's speed drifts) has its pool program
compiled first and then flies the study's engine (det.engine.run_study). Prints each run's
engine wall time, the pool's calls and live share, and each value's best time over the best
value's.
"""
from __future__ import annotations

from det.xla_env import set_xla_flags

set_xla_flags()  # two host devices, as det run has (det.xla_env)

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import json  # noqa: E402
import os  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

import jax  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_sim import time_program  # noqa: E402
from bench_study import study_simulator  # noqa: E402

from det.engine import run_study  # noqa: E402
from det.preflight import preflight  # noqa: E402
from det.runner import CALL_CHUNKS  # noqa: E402
from det.study import load_study  # noqa: E402


def _slots(text: str) -> int | str:
    return text if text == "auto" else int(text)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("study", nargs="?", default="studies/quad_electric.toml")
    ap.add_argument("--slots", default="auto,256,768", help="comma-separated slot counts or 'auto'")
    ap.add_argument("--repeats", type=int, default=2)
    args = ap.parse_args()
    values = [_slots(v) for v in args.slots.split(",")]
    study = load_study(args.study)
    cat = preflight(study).catalog
    sim = study_simulator(study, cat, "auto")
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, jax {jax.__version__}, "
          f"{sim.devices} devices; {args.study}")
    best: dict = {}
    for rep in range(args.repeats):
        for v in values:
            sim.set_slots(v)
            for b in sim.pool_sizes():  # compile outside the timing
                time_program(sim, b, CALL_CHUNKS)
            run = dataclasses.replace(study, run=dataclasses.replace(study.run, slots=v))
            before, sim.pool_sizes_used = dict(sim.pool_stats), set()
            with tempfile.TemporaryDirectory() as tmp:
                run_study(run, sim, list(cat.modes), Path(tmp) / "run")
                m = json.loads((Path(tmp) / "run" / "manifest.json").read_text())
            calls = sim.pool_stats["calls"] - before["calls"]
            live = (sim.pool_stats["live_steps"] - before["live_steps"]) / max(
                sim.pool_stats["slot_steps"] - before["slot_steps"], 1.0)
            best[v] = min(best.get(v, float("inf")), m["wall_time_s"])
            print(f"repeat {rep + 1} slots {v!s:>5}: engine {m['wall_time_s']:6.1f} s, {m['n_branches']:,} branches, "
                  f"{calls} pool calls, {100 * live:.0f} % of slot-steps live, pools {sim.pool_sizes_used}", flush=True)
    top = min(best.values())
    print("best of each: " + ", ".join(f"{v}: {t:.1f} s ({t / top:.2f}x)" for v, t in best.items()))


if __name__ == "__main__":
    main()
