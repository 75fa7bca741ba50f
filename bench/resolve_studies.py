"""The default studies resolved best-first (``[branching] resolve_to``), with their kernels measured
in the same run: how far each gets towards the certification target and what stops it.

Run: ``python bench/resolve_studies.py [STUDY.toml ...] [--resolve-to 1e-10] [--budget-s 300]``
(default: the six default studies). Each study is flown as written, refined, but with
``resolve_to``, ``max_depth = 3``, a floor ``probability_cutoff = 1e-14`` and
``resolve_budget_s``; its run folder is kept under ``bench_runs/resolve/``. Printed per study:
branches, unresolved mass (of it queued), why best-first stopped, catastrophic per flight hour
with its bound (flown + unresolved + time-grid bound), the single faults that end catastrophic
somewhere, set-up, kernel and study rate (bench_study.bench), wall time. The six at 300 s each
take about 45 min on 2 cores.
"""
from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_study import bench  # noqa: E402  (sets the XLA flags before jax loads)

from reports import single_failures as sf  # noqa: E402
from reports.run_folder import load_run  # noqa: E402

DEFAULTS = ["quad_electric", "quad_hybrid", "quad_turboshaft", "hexa_vp", "hexa_vrpm", "octo_vrpm"]
FLOOR = 1e-14  # probability_cutoff: only a floor under best-first (det.best_first)


def variant(path: Path, runs: Path, resolve_to: float, budget_s: float) -> Path:
    """The study at ``path`` with the best-first keys set (the rest as written)."""
    text = path.read_text()
    text = re.sub(r"(?m)^max_depth\s*=.*$", "max_depth = 3", text)
    text = re.sub(r"(?m)^probability_cutoff\s*=.*$",
                  f"probability_cutoff = {FLOOR:g}\nresolve_to = {resolve_to:g}\nresolve_budget_s = {budget_s:g}",
                  text)
    runs.mkdir(parents=True, exist_ok=True)
    out = runs / path.name
    out.write_text(text)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("studies", nargs="*", default=[f"studies/{n}.toml" for n in DEFAULTS])
    ap.add_argument("--resolve-to", type=float, default=1e-10)
    ap.add_argument("--budget-s", type=float, default=300.0)
    ap.add_argument("--runs", type=Path, default=Path("bench_runs/resolve"))
    args = ap.parse_args()
    print("| study | branches | unresolved / flight (queued) | stopped by | catastrophic / FH (bound) "
          "| catastrophic single faults | set-up s | kernel / study branch-steps/s | wall s |")
    print("|---|---|---|---|---|---|---|---|---|")
    for path in args.studies:
        r = bench(str(variant(Path(path), args.runs, args.resolve_to, args.budget_s)), args.runs)
        run = load_run(args.runs / r["study"])
        m, hours = run.manifest, run.mission_hours
        res = m["resolve"]
        by = run.summary.set_index("outcome")
        cat = float(by.at["catastrophic", "probability_per_flight"])
        bound = cat + res["unresolved_probability"] + float(by.at["catastrophic", "discretisation_bound"])
        singles = sf.catastrophic_singles(sf.single_faults(run.branches), hours)
        print(f"| {r['study']} | {r['branches']:,} | {res['unresolved_probability']:.3g} "
              f"({res['queued_probability']:.3g}) | {res['stopped_by']} | {cat / hours:.3g} ({bound / hours:.3g}) "
              f"| {len(singles)} | {r['setup_s']:.0f} | {r['kernel']:,.0f} / {r['rate']:,.0f} | {r['wall_s']:.0f} |",
              flush=True)


if __name__ == "__main__":
    main()
