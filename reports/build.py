"""Build ``run_dir/report.html`` from a finished run folder (Parquet files and manifest only).

Same folder, same bytes: figures are PNGs without metadata, nothing reads the clock, and the
only dates shown come from the manifest. With many recorded trajectories the transients (their
figures, about 0.3 s each, are the report's largest section) are drawn by a second Python
process (``python -m reports.build RUN_DIR SECTION``, which prints the section as JSON) while
this one draws the rest: the same bytes, on two cores.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from det.results import write_text
from reports import sections
from reports.run_folder import RunData, load_run
from reports.template import page

SIDE_SECTIONS = (sections.transients,)  # drawn by the second process
SIDE_MIN_SERIES = 8  # recorded trajectories from which it pays: that process takes ~1.5 s to
# start (its imports and the run folder), the fine study's 12 transients ~3.6 s to draw
SIDE_TIMEOUT_S = 600.0  # a second process that has not answered by then is stopped


def render(run_dir: str | Path) -> str:
    """The report page of ``run_dir`` as a string."""
    run = load_run(run_dir)
    m = run.manifest
    subtitle = (
        f"Study {run.study_name}: vehicle {m['vehicle']}, mission {m['mission']}, "
        f"{int(m['n_branches'])} "
        f"branches, seed {m.get('seed', 'n/a')}. Built from the run folder by uam-det reports."
    )
    return page(f"uam-det reliability report: {run.study_name}", subtitle, _sections(run))


def _sections(run: RunData) -> list[sections.Section]:
    """Every section of sections.ALL, in order: SIDE_SECTIONS by a second process when the
    run has SIDE_MIN_SERIES recorded trajectories or more and the machine more than one core.
    A section that process fails to give (an error, or no answer in SIDE_TIMEOUT_S) is drawn
    here, so its error, if any, is raised here."""
    if len(run.branch_ts) < SIDE_MIN_SERIES or (os.cpu_count() or 1) < 2:
        return [s(run) for s in sections.ALL]
    # a fresh interpreter, not a fork of this one (which may run JAX's threads), that imports
    # the modules this one does (the same sys.path)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
    side = {
        s: subprocess.Popen(
            [sys.executable, "-m", "reports.build", str(run.run_dir), s.__name__],
            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, env=env,
        )
        for s in SIDE_SECTIONS
    }
    here = {s: s(run) for s in sections.ALL if s not in side}
    for s, proc in side.items():
        try:
            out, _ = proc.communicate(timeout=SIDE_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, _ = proc.communicate()
        here[s] = tuple(json.loads(out)) if proc.returncode == 0 else s(run)
    return [here[s] for s in sections.ALL]


def build_report(run_dir: str | Path) -> Path:
    """Write ``run_dir/report.html`` atomically (temp file in the same folder, then rename)."""
    run_dir = Path(run_dir)
    text = render(run_dir)
    out = run_dir / "report.html"
    write_text(out, text)
    return out


if __name__ == "__main__":  # the second process of _sections: one section of a run folder
    sys.stdout.write(json.dumps(getattr(sections, sys.argv[2])(load_run(sys.argv[1]))))
