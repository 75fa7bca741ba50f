"""HTML tables of the report. Cells are escaped; numeric cells carry a ``data-v`` sort key so the
page's tiny inline script can sort by any column; rows are already ordered by probability.
"""

from __future__ import annotations

import html
import math
from typing import Iterable, NamedTuple

import pandas as pd

from reports.analysis import BANDS, CLASSES, SEVERE, SEVERITY_WORDS, TARGETS, Headline, band


class Cell(NamedTuple):
    text: str
    sort: float | None = None  # numeric sort key (None: sort by text)
    css: str = ""


def num(x: float, fmt: str = "{:.3e}") -> Cell:
    """A numeric cell; NaN shows as an em dash and sorts last (sort keys must parse in JS)."""
    x = float(x)
    key = -1e308 if math.isnan(x) else max(-1e308, min(1e308, x))
    return Cell("—" if math.isnan(x) else fmt.format(x), key)


def html_table(
    headers: Iterable[str], rows: Iterable[Iterable[Cell | str]], caption: str = ""
) -> str:
    """A sortable table (click a header); strings become text cells."""
    head = "".join(f"<th>{html.escape(h)}</th>" for h in headers)
    body = []
    for row in rows:
        cells = []
        for c in row:
            c = c if isinstance(c, Cell) else Cell(str(c))
            attrs = (f' data-v="{c.sort!r}"' if c.sort is not None else "") + (
                f' class="{c.css}"' if c.css else ""
            )
            cells.append(f"<td{attrs}>{html.escape(c.text)}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    cap = f"<caption>{html.escape(caption)}</caption>" if caption else ""
    rows_html = "".join(body)
    return (
        f'<table class="sortable">{cap}<thead><tr>{head}</tr></thead>'
        f"<tbody>{rows_html}</tbody></table>"
    )


def _verdict(ok: bool | None) -> Cell:
    return Cell("—") if ok is None else Cell("PASS" if ok else "FAIL", css="pass" if ok else "fail")


def headline_table(rows: list[Headline]) -> str:
    """Per class: per flight, per FH, target, band, pass/fail, and the pruned+errored bound."""
    body = [
        [
            Cell(h.outcome, css=f"o-{h.outcome}"),
            num(h.per_flight),
            num(h.per_fh)
            if h.outcome != "none"
            else Cell("—"),  # a no-fault rate per hour means nothing
            num(math.nan if h.target_fh is None else h.target_fh, "{:.0e}"),
            band(h.per_fh) if h.target_fh is not None else "—",
            _verdict(h.meets),
            num(h.bound_fh) if h.target_fh is not None else Cell("—"),
            _verdict(None if h.target_fh is None else h.bound_fh <= h.target_fh),
            num(h.n_leaves, "{:.0f}"),
        ]
        for h in rows
    ]
    return html_table(
        [
            "outcome",
            "P per flight",
            "P per flight hour",
            "target per FH",
            "probability band",
            "meets target",
            "bound per FH (pruned + truncated + errored added)",
            "bound meets target",
            "leaves",
        ],
        body,
    )


MASS_MEANING = {
    "covered": "leaves classified none, minor, major, critical or catastrophic",
    "truncated": "of the covered: further faults of surviving branches at max_depth, not flown (each "
    "left in its branch's class, where any class may hold it)",
    "errored": "sim_error leaves (numerics diverged), never folded into a class",
    "pruned": "branches below the probability cutoff, or left in the best-first queue (not flown)",
    "residual": "1 - (covered + errored + pruned): zero when every bit is accounted for",
}


def mass_table(mass: dict[str, float]) -> str:
    rows = [[name, num(mass[name], "{:.12g}"), MASS_MEANING[name]] for name in MASS_MEANING]
    return html_table(["probability mass", "per flight", "meaning"], rows)


def grid_bound_table(summary: pd.DataFrame, manifest: dict) -> str:
    """Per severe class: probability, discretisation bound (det.refine) and their ratio."""
    by = summary.set_index("outcome")
    rows = []
    for c in SEVERE:
        p = float(by.at[c, "probability_per_flight"]) if c in by.index else 0.0
        bound = float(by.at[c, "discretisation_bound"]) if c in by.index else 0.0
        ratio = num(bound / p if p > 0 else math.nan, "{:.2%}")
        rows.append([Cell(c, css=f"o-{c}"), num(p), num(bound), ratio])
    ref = manifest.get("refine", {})
    how = (
        f"refined: {ref.get('replaced', 0)} windows split in three ({ref.get('probed', 0)} of them probes of "
        f"windows that could hide a worse class; {ref.get('reused', 0)} middle thirds kept the flight of the "
        f"window they split), rounds per depth "
        f"{ref.get('rounds_per_depth', {})}, {manifest.get('n_flown', manifest['n_branches'])} "
        f"branches flown for {manifest['n_branches']} kept; stopped by depth: {ref.get('stopped_by', {})}"
        if ref.get("on")
        else "uniform grid (refine off)"
    )
    res = manifest.get("resolve")
    if res:
        how += (f"; best-first to resolve_to = {res['resolve_to']:.3g} per flight: {res['rounds']} rounds, "
                f"stopped by {res['stopped_by']}, {res['unresolved_probability']:.3g} unresolved, of it "
                f"{res['queued_probability']:.3g} in {res['queued_branches']:,} queued branches")
    caption = (
        "Time-grid (discretisation) bound: the probability of fault windows next to a window of "
        "the same parent and mode that ends in another class; moving each fault within its "
        f"window changes a class by at most this much. {how}."
    )
    heads = ["outcome", "class probability per flight", "time-grid bound per flight", "bound / P"]
    return html_table(heads, rows, caption)


def severity_scheme_table() -> str:
    """The severity classes, their per-FH targets and the qualitative probability bands."""
    rows = [
        [Cell(SEVERITY_WORDS[c], css=f"o-{c}"), num(TARGETS[c], "{:.0e}"), band(TARGETS[c])]
        for c in SEVERE
    ]
    bands = ", ".join(
        f"{name} (≤ {upper:.0e}/FH)" if upper != math.inf else f"{name} (> 1e-03/FH)"
        for upper, name in BANDS
    )
    return html_table(
        ["severity class", "target per flight hour", "required probability band"],
        rows,
        f"Probability bands per flight hour: {bands}.",
    )


def paths_table(df: pd.DataFrame, hours: float) -> str:
    """Most probable leaves of one class (already sorted by probability)."""
    rows = [
        [
            num(r.branch_id, "{:.0f}"),
            " → ".join(r.fault_path) or "(no fault)",
            r.phase,
            num(r.abs_probability),
            num(r.abs_probability / hours),
            r.decided_by,
            r.mitigation,
        ]
        for r in df.itertuples()
    ]
    return html_table(
        [
            "branch",
            "fault path (component.effect@t [s])",
            "phase",
            "P per flight",
            "P per FH",
            "decided by",
            "mitigation",
        ],
        rows,
    )


def contributors_table(table: pd.DataFrame, what: str, n: int = 15) -> str:
    """Contributions per ``what`` and class [1/flight], rows by severe total (descending)."""
    rows = [[str(idx)] + [num(table.at[idx, c]) for c in CLASSES[1:]] for idx in table.index[:n]]
    return html_table(
        [what] + [f"{c} [1/flight]" for c in CLASSES[1:]],
        rows,
        f"Top {min(n, len(table))} of {len(table)} by probability of the severe classes.",
    )
