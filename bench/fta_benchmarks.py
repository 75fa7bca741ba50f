"""Time `det fta` with its default options on published benchmark fault trees (e.g. the Aralia
set: chinese, baobab1, cea9601) given on the command line, and on a generated tree of
CEA9601-like size (tests/fta_generated.py), which needs no download.

The published models are third-party and not shipped: download them yourself (for example from
the SCRAM repository's input/ folder) and run

    python bench/fta_benchmarks.py /tmp/aralia/cea9601.xml /tmp/aralia/baobab1.xml \\
        /tmp/scram/chinese.xml,/tmp/scram/chinese-basic-events.xml

(a model made of several files is given as one comma-separated argument; a model that is not
there is reported as skipped). Prints per model: size, wall time of the whole command, the
exact top-event probability, and what the bounded cut-set search covered.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # for tests.fta_generated

from fault_catalog.cli import main as fc_main  # noqa: E402
from fault_catalog.mef import load_mef, write_mef  # noqa: E402
from tests.fta_generated import generated_tree  # noqa: E402


def bench(files: list[str], mission_time_h: float | None) -> str:
    """One line: the model's size and what default `det fta --json` gave, and how fast."""
    tree = load_mef(files, mission_time_h=mission_time_h)
    args = ["fta", *files, "--json"]
    if mission_time_h is not None:
        args += ["--mission-time", str(mission_time_h)]
    out = io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(out):
        rc = fc_main(args)
    wall = time.perf_counter() - t0
    if rc != 0:
        return f"{','.join(files)}: det fta failed (exit {rc})"
    res = json.loads(out.getvalue())
    s = res["search"]
    return (
        f"{','.join(files)}: {len(tree.gates)} gates, {len(tree.events)} events; "
        f"{wall:.1f} s; P = {res['probability']:.6e}; {s['count']} cut sets of order <= "
        f"{s['max_order']} {s['count_by_order']}, listed {s['listed']}"
        + ("" if s["complete"] else " (not complete)")
        + (" (time budget ran out)" if s["timed_out"] else "")
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("models", nargs="*", metavar="MODEL.xml[,MORE.xml]")
    parser.add_argument(
        "--mission-time", type=float, default=None, help="[h], for exponential events"
    )
    parser.add_argument(
        "--generated", type=int, default=300, metavar="N", help="modules of the generated tree"
    )
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        generated = Path(tmp) / f"generated_{args.generated}.xml"
        write_mef(generated_tree(args.generated), generated)
        print(bench([str(generated)], None), flush=True)
    for model in args.models:
        files = model.split(",")
        missing = [f for f in files if not Path(f).is_file()]
        if missing:
            print(f"{model}: skipped ({', '.join(missing)} not found)")
            continue
        print(bench(files, args.mission_time), flush=True)


if __name__ == "__main__":
    main()
