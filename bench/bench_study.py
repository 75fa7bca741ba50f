"""Whole studies against their kernel, measured in the same run: what the user waits for.

Run: ``python bench/bench_study.py [STUDY.toml ...]`` (default ``studies/quad_electric.toml``;
minutes per study on 2 cores). For each study it prints:
  set-up        trim, controller design and the nominal flight (JaxSimulator), compile included
  kernel        branch-steps/s of the study's own compiled pool program (its slots, devices, dt,
                call length and save window; with slots = "auto" the largest pool it flew), every
                slot busy, after compilation
                (bench_sim.time_program); the study then finds that program compiled, as a
                second `det run` finds it in the persistent cache
  study         the engine's wall time and its rate, branch_steps / wall_time_s (manifest.json)
  ratio         study rate / kernel rate
  stages        where the engine's wall time went (manifest stage_seconds)
  pool          the pool's calls and the share of its slot-steps that flew a
                live branch (the rest: slots whose branch had ended, waiting for the call to return)
The report is not built (``det report DIR`` builds it; it is not part of the engine's time).
"""
from __future__ import annotations

import os

from det.xla_env import set_xla_flags

set_xla_flags()  # two host devices, as det run has (det.xla_env)

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import jax  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_sim import time_program  # noqa: E402

from det.engine import run_study  # noqa: E402
from det.preflight import preflight  # noqa: E402
from det.runner import CALL_CHUNKS, JaxSimulator  # noqa: E402
from det.study import load_study, select_modes  # noqa: E402
from det.tree import hazard_channels  # noqa: E402
from det.wind import parse_wind  # noqa: E402


def study_simulator(study, catalog, slots: int | str) -> JaxSimulator:
    """The simulator det run builds for ``study`` (its variant, mission, devices, dt, wind and
    the hazard channels of its selected modes of ``catalog``), with ``slots`` pool slots."""
    return JaxSimulator(study.vehicle.variant, study.mission.name, slots, study.run.devices, dt=study.run.dt,
                        wind=parse_wind(study.mission.wind),
                        hazard_channels=hazard_channels(select_modes(list(catalog.modes), study.faults)))


def bench(path: str, out: Path | None = None) -> dict:
    study = load_study(path)
    cat = preflight(study).catalog  # the catalog det run flies: a design variant's own slots
    t = time.perf_counter()
    sim = study_simulator(study, cat, study.run.slots)
    setup = time.perf_counter() - t
    # every pool the study may fly ("auto" chooses per call), compiled and timed before it flies
    kernels = {b: time_program(sim, b, CALL_CHUNKS) for b in sim.pool_sizes()}
    with tempfile.TemporaryDirectory() as tmp:
        folder = out / study.study.name if out else Path(tmp) / "run"
        run_study(study, sim, list(cat.modes), folder)  # progress lines on stderr
        manifest = json.loads((folder / "manifest.json").read_text())
    compile_s, kernel = kernels[max(sim.pool_sizes_used, default=max(kernels))]  # the largest pool it flew
    rate = manifest["branch_steps"] / manifest["wall_time_s"]
    pool = sim.pool_stats
    return {"study": study.study.name, "branches": manifest["n_branches"], "setup_s": setup,
            "kernel_compile_s": compile_s, "kernel": kernel, "wall_s": manifest["wall_time_s"],
            "branch_steps": manifest["branch_steps"], "rate": rate, "ratio": rate / kernel,
            "stages": manifest.get("stage_seconds", {}),
            "busy": pool["live_steps"] / max(pool["slot_steps"], 1.0), "pool_calls": pool["calls"],
            "pool_s": pool["seconds"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("studies", nargs="*", default=["studies/quad_electric.toml"])
    ap.add_argument("--out", type=Path, help="keep each run folder as OUT/<study name> (det report can build its report)")
    args = ap.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, jax {jax.__version__}, "
          f"{len(jax.devices())} host devices")
    for path in args.studies:
        r = bench(path, args.out)
        stages = ", ".join(f"{k} {v:.1f} s" for k, v in r["stages"].items())
        print(f"{r['study']}: {r['branches']:,} branches, {r['branch_steps'] / 1e6:.1f} M branch-steps; set-up "
              f"{r['setup_s']:.1f} s; kernel {r['kernel']:,.0f} branch-steps/s (compiled in {r['kernel_compile_s']:.1f} s); "
              f"study {r['wall_s']:.1f} s at {r['rate']:,.0f} branch-steps/s = {100 * r['ratio']:.0f} % of the kernel"
              + (f"; stages: {stages}" if stages else "")
              + f"; pool: {r['pool_calls']} calls, {r['pool_s']:.1f} s, {100 * r['busy']:.0f} % of slot-steps live")


if __name__ == "__main__":
    main()
