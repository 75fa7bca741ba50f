"""Exports of the comparison page: its table as CSV and as a PNG picture, its chart as PNG;
written next to the page and offered in it as download links (``data:`` URIs, no server)."""

from __future__ import annotations

import base64
import html
from pathlib import Path

import pandas as pd

from det.results import atomic_write
from reports.figures import OUTCOME_COLOURS, new_figure, to_data_uri, uri_bytes


def table_png_uri(table: pd.DataFrame) -> str:
    """The comparison table drawn as a picture (PNG data URI), class cells in class colours."""
    text = table.map(lambda v: f"{v:.4g}" if isinstance(v, float) else str(v)).to_numpy().tolist()
    fig, axes = new_figure(width=11.0, height=0.3 * (len(text) + 1))
    ax = axes[0, 0]
    ax.axis("off")
    drawn = ax.table(cellText=text, colLabels=list(table.columns), loc="center", cellLoc="left")
    drawn.auto_set_font_size(False)
    drawn.set_fontsize(9)
    drawn.auto_set_column_width(list(range(len(table.columns))))
    for k, cls in enumerate(table["outcome"], start=1):
        drawn[k, 0].set_facecolor(OUTCOME_COLOURS.get(cls, "#ffffff"))
    return to_data_uri(fig)


def write_exports(out: Path, table: pd.DataFrame, chart_uri: str, table_uri: str) -> str:
    """Write OUT.csv, OUT_table.png and OUT_chart.png next to ``out``; the download links."""
    csv = table.to_csv(index=False, lineterminator="\n")
    files = {
        out.with_suffix(".csv"): ("text/csv", csv.encode()),
        out.with_name(out.stem + "_table.png"): ("image/png", uri_bytes(table_uri)),
        out.with_name(out.stem + "_chart.png"): ("image/png", uri_bytes(chart_uri)),
    }
    links = []
    for path, (mime, data) in files.items():
        atomic_write(path, lambda p, data=data: p.write_bytes(data))
        href = f"data:{mime};base64,{base64.b64encode(data).decode('ascii')}"
        name = html.escape(path.name)
        links.append(f'<a class="export" download="{name}" href="{href}">{name}</a>')
    return "<p>Download: " + " · ".join(links) + " (also written next to this page).</p>"
