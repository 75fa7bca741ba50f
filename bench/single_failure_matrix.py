"""The single-failure matrix of the fault-tolerant-flight issue: every rotor-loss mode (motor
no_torque and low_torque, rotor-shaft break, bearing fracture, the quadrotors' cross-shaft
breaks) flown alone, in every phase of the two-leg NDARC mission, at 4 onsets per phase (dt
0.05 s unless ``--dt`` says otherwise, depth 1, the vehicle's default catalog restricted to those
modes).

Run: ``python bench/single_failure_matrix.py octo_vrpm [hexa_vrpm_ppnnpn ...] [--out docs] [--dt 0.1]``.
Writes, per vehicle, the study's run folder under ``--runs`` and the matrix figure
``docs/single_failures_<vehicle>.png``; prints per vehicle the cells per worst class, the
catastrophic cells with their deciding metric and envelope excess, the continued-safe-flight
verdict per phase, and the study's wall time and rate (branch steps / s). The octocopter's
2,048 branches take about 6 min on 2 cores.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from uam_det import cli
from reports import single_failures as sf
from reports.figures import uri_bytes
from reports.run_folder import load_run

STUDY = """[study]
name = "single_failures_{vehicle}"
description = "Single-failure matrix: rotor-loss modes alone, 4 onsets per phase (bench/single_failure_matrix.py)"
seed = 1

[vehicle]
name = "{vehicle}"

[mission]
name = "ndarc"

[faults]
catalog = "default"
include = ["motor*.no_torque", "motor*.low_torque", "rshaft*.shaft_break", "bearing*.bearing_fracture",
           "xshaft*.shaft_break"]

[branching]
intervals = 4
max_depth = 1
probability_cutoff = 0.0

[run]
batch_size = 8192
slots = 256
devices = 2
record_worst = 0
dt = {dt}
"""


def run(vehicle: str, runs: Path, dt: float = 0.05) -> Path:
    """Fly the matrix study of one vehicle at a vehicle step of ``dt`` [s]; its run folder."""
    runs.mkdir(parents=True, exist_ok=True)
    study = runs / f"single_failures_{vehicle}.toml"
    study.write_text(STUDY.format(vehicle=vehicle, dt=dt))
    out = runs / vehicle
    code = cli.main(["run", str(study), "--out", str(out), "--resume"])
    if code != 0:
        raise SystemExit(f"det run {study} exited {code}")
    return out


def report(vehicle: str, folder: Path, docs: Path, wall: float) -> None:
    data = load_run(folder)
    cells = sf.matrix(sf.single_faults(data.branches))
    fig = sf.matrix_figure(cells, f"{vehicle}: single rotor-loss faults by phase")
    docs.mkdir(parents=True, exist_ok=True)
    (docs / f"single_failures_{vehicle}.png").write_bytes(uri_bytes(fig.uri))
    manifest = json.loads((folder / "manifest.json").read_text())
    counts = cells["worst"].value_counts().to_dict()
    print(f"\n## {vehicle}: {len(data.branches) - 1} branches, {len(cells)} cells, worst class per cell {counts}")
    print(f"wall {wall:.0f} s, engine rate {manifest.get('branch_steps', 0) / max(manifest.get('wall_time_s', 1), 1e-9):.3g} "
          "branch steps/s")
    bad = cells[cells["worst"].isin(("catastrophic", "sim_error"))]
    for c in bad.itertuples():
        print(f"  {c.mode:24s} {str(c.phase):9s} {c.worst} {c.n_worst}/{c.n} {c.decided_by:22s} "
              f"envelope excess {c.max_excess:5.1f} m/s")
    for r in sf.continued_flight(cells).itertuples():
        print(f"  CSFL {r.phase:9s} {'holds' if r.holds else 'fails: ' + r.lost_modes}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("vehicles", nargs="+")
    ap.add_argument("--runs", type=Path, default=Path("bench_runs/single_failures"))
    ap.add_argument("--out", type=Path, default=Path("docs"))
    ap.add_argument("--dt", type=float, default=0.05, help="vehicle step [s]")
    args = ap.parse_args()
    for vehicle in args.vehicles:
        t0 = time.perf_counter()
        folder = run(vehicle, args.runs, args.dt)
        report(vehicle, folder, args.out, time.perf_counter() - t0)


if __name__ == "__main__":
    main()
