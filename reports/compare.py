"""Architectures side by side: one page from several finished run folders (issue: how the
powertrain architecture changes the safety picture). Per outcome class, each study's
probability per flight and per flight hour against the severity-band targets, as a table and a
log-scale bar chart (both exported as CSV / PNG), then the studies' interactive event trees
side by side. Built from the run folders alone (reports.run_folder)."""
from __future__ import annotations

import html
from pathlib import Path

import numpy as np
import pandas as pd

from det.results import write_text
from det.sweep import SWEEP_FILE
from reports.analysis import SEVERE
from reports.compare_exports import table_png_uri, write_exports
from reports.figures import OUTCOME_COLOURS, Figure, labelled, new_figure, to_data_uri
from reports.run_folder import RunData, load_run
from reports.tables import Cell, html_table, num
from reports.template import figure_html, page
from reports.tree_view import explorer_html


DOMINANT = 2  # fault sequences named per class and study


def _name(run: RunData) -> str:
    return f"{run.manifest['vehicle']} ({run.manifest['mission']})"


def comparison_table(runs: list[RunData]) -> pd.DataFrame:
    """One row per severe class and study: probabilities, target, verdict, mission hours."""
    rows = []
    targets = runs[0].summary.set_index("outcome")["target_per_fh"]
    for cls in SEVERE:
        for run in runs:
            s = run.summary.set_index("outcome").reindex([cls]).fillna(0.0)
            target, per_fh = float(targets[cls]), float(s.at[cls, "probability_per_fh"])
            rows.append({
                "outcome": cls,
                "vehicle (mission)": _name(run),
                "P per flight": float(s.at[cls, "probability_per_flight"]),
                "P per FH": per_fh,
                "target per FH": target,
                "meets target": "PASS" if per_fh <= target else "FAIL",
                "mission [h]": run.mission_hours,
                "dominant contributors": _dominant(run, cls),
            })
    return pd.DataFrame(rows)


def _dominant(run: RunData, cls: str) -> str:
    """The class's DOMINANT most probable fault sequences with their shares (summary.parquet)."""
    rows = run.summary[run.summary["outcome"] == cls]["top_contributors"]
    return "; ".join(list(rows.iloc[0])[:DOMINANT]) if len(rows) and rows.iloc[0] is not None else ""


def _table_html(table: pd.DataFrame) -> str:
    rows = [
        [Cell(r["outcome"], css=f"o-{r['outcome']}"), r["vehicle (mission)"],
         num(r["P per flight"]), num(r["P per FH"]), num(r["target per FH"], "{:.0e}"),
         Cell(r["meets target"], css="pass" if r["meets target"] == "PASS" else "fail"),
         num(r["mission [h]"], "{:.2f}"), r["dominant contributors"]]
        for _, r in table.iterrows()
    ]
    return html_table(list(table.columns), rows)


def _chart(table: pd.DataFrame) -> Figure:
    names = list(dict.fromkeys(table["vehicle (mission)"]))
    fig, axes = new_figure(width=11.0, height=4.6)
    ax = axes[0, 0]
    width = 0.8 / len(SEVERE)
    x = np.arange(len(names))
    for k, cls in enumerate(SEVERE):
        mine = table[table["outcome"] == cls]
        vals = np.where(mine["P per FH"] > 0, mine["P per FH"], np.nan)
        ax.bar(x + (k - (len(SEVERE) - 1) / 2) * width, vals, width, color=OUTCOME_COLOURS[cls],
               label=cls)
        ax.axhline(mine["target per FH"].iloc[0], color=OUTCOME_COLOURS[cls], lw=1, ls="--")
    ax.set_yscale("log")
    ax.set_xticks(x, [n.replace(" (", "\n(", 1) for n in names])  # the mission under the name: long names fit
    ax.legend(ncol=4, fontsize=9)
    labelled(ax, "Probability per flight hour by outcome class (dashed: targets)",
             "vehicle (mission)", "probability per flight hour [1/FH]")
    return Figure("Architectures side by side", to_data_uri(fig),
                  "bars: each study's probability per flight hour per class; dashed lines: the "
                  "severity-band targets of that class")


def _trees(runs: list[RunData]) -> str:
    cells = "".join(
        f"<div><h3>{html.escape(_name(run))}</h3>{explorer_html(run, f'tree-data-{k}')}</div>"
        for k, run in enumerate(runs)
    )
    return ("<p>Each study's whole event tree; a search or filter in the page's address "
            "(e.g. <code>compare.html#search=rshaft</code>) applies to all of them.</p>"
            f'<div class="det-trees">{cells}</div>')


def expand_sweeps(run_dirs: list[str | Path]) -> list[Path]:
    """The run folders named: a design sweep's folder (det.sweep: its sweep.parquet) stands for
    the runs of its values, in the sweep's order."""
    out: list[Path] = []
    for d in map(Path, run_dirs):
        table = d / SWEEP_FILE
        if table.exists() and not (d / "manifest.json").exists():
            runs = pd.read_parquet(table, columns=["run", "flies_mission"])
            out += [Path(r) for r in dict.fromkeys(runs.loc[runs["flies_mission"], "run"])]
        else:
            out.append(d)
    return out


def build_comparison(run_dirs: list[str | Path], out: str | Path) -> Path:
    """Write the comparison page of `run_dirs` to `out` (atomically), with its exports beside;
    a design sweep's folder compares its values (expand_sweeps)."""
    runs = [load_run(d) for d in expand_sweeps(run_dirs)]
    out = Path(out)
    table = comparison_table(runs)
    chart = _chart(table)
    exports = write_exports(out, table, chart.uri, table_png_uri(table))
    names = [_name(run) for run in runs]
    text = page("uam-det: architectures compared", f"{len(runs)} studies: " + ", ".join(names),
                [("table", "Per outcome class", _table_html(table) + exports),
                 ("chart", "Chart", figure_html(chart)),
                 ("trees", "Event trees side by side", _trees(runs))])
    write_text(out, text)
    return out
