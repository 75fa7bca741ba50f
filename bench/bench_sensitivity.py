"""What `det sensitivity` costs beside the study it differentiates (issue 29's must-show): the
flagship study, then its sensitivity pass, each a fresh process with an empty JAX program cache
(the user's first run; designs cached, as after any first run), on this machine.

    python bench/bench_sensitivity.py [studies/quad_electric.toml] [--out DIR]

Prints each command's wall time and peak resident memory, and their ratio.
"""
from __future__ import annotations

import argparse
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def timed(cmd: list[str], env: dict) -> tuple[float, float]:
    """(wall time [s], peak resident memory [GB]) of one command in a child process."""
    t0 = time.perf_counter()
    subprocess.run(cmd, env=env, check=True, stdout=subprocess.DEVNULL)
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1e6  # the largest child so far
    return time.perf_counter() - t0, peak


def main() -> None:
    import os

    ap = argparse.ArgumentParser()
    ap.add_argument("study", nargs="?", default="studies/quad_electric.toml")
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    out = Path(a.out or tempfile.mkdtemp(prefix="bench_sens_")) / "run"
    det = str(Path(sys.executable).with_name("det"))
    env = {**os.environ, "JAX_COMPILATION_CACHE_DIR": tempfile.mkdtemp(prefix="jax_cold_")}
    study_s, study_gb = timed([det, "run", a.study, "--out", str(out), "--no-report"], env)
    sens_s, sens_gb = timed([det, "sensitivity", str(out)], env)
    print(f"{a.study}: study {study_s:.0f} s (peak {study_gb:.2f} GB), sensitivity pass {sens_s:.0f} s "
          f"(peak of both {sens_gb:.2f} GB): pass / study = {sens_s / study_s:.2f}")


if __name__ == "__main__":
    main()
