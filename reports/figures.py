"""Figure plumbing shared by the report's plots: a fixed style, outcome colours, mission-phase
shading, and PNG export to a ``data:`` URI with stable bytes (no timestamps, no software tag).
"""

from __future__ import annotations

import base64
import io
from dataclasses import dataclass

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.layout_engine import TightLayoutEngine  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

OUTCOME_COLOURS = {
    "none": "#9e9e9e",
    "minor": "#2e7d32",
    "major": "#f9a825",
    "critical": "#ef6c00",
    "catastrophic": "#c62828",
    "sim_error": "#6a1b9a",
}
STYLE = {
    "font.size": 11,
    "axes.titlesize": 12,
    "axes.labelsize": 11,
    "legend.fontsize": 9,
    "xtick.labelsize": 10,
    "ytick.labelsize": 10,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "figure.dpi": 90,
    "savefig.dpi": 90,
    "svg.hashsalt": "uam-det",
    "font.family": "DejaVu Sans",
    "axes.prop_cycle": matplotlib.cycler(
        color=[
            "#1f77b4",
            "#d62728",
            "#2ca02c",
            "#9467bd",
            "#ff7f0e",
            "#17becf",
            "#8c564b",
            "#e377c2",
        ]
    ),
}


def new_figure(nrows: int = 1, ncols: int = 1, width: float = 12.0, height: float = 4.2, **kw):
    """A figure with the report style (sizes in inches at 90 dpi)."""
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(nrows, ncols, figsize=(width, height), squeeze=False, **kw)
    return fig, axes


def to_data_uri(fig) -> str:
    """PNG of ``fig`` as a base64 data URI; the figure is closed. Same figure, same bytes.
    The tight layout is applied without leaving a layout engine on the figure
    (``Figure.tight_layout`` leaves a placeholder, for which savefig draws the figure once more,
    unrendered, before drawing it: about 5 % of a report's time)."""
    buf = io.BytesIO()
    with plt.rc_context(STYLE):
        TightLayoutEngine().execute(fig)
        fig.savefig(buf, format="png", metadata={"Software": None})
    plt.close(fig)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def uri_bytes(uri: str) -> bytes:
    """The PNG bytes of a ``data:`` URI from to_data_uri (for a file beside the page)."""
    return base64.b64decode(uri.split(",", 1)[1])


def phase_segments(t: np.ndarray, phase: np.ndarray) -> list[tuple[str, float, float]]:
    """Contiguous (phase, t_start, t_end) runs of a phase column [s]."""
    if len(t) == 0:
        return []
    cuts = np.flatnonzero(phase[1:] != phase[:-1]) + 1
    starts, ends = np.r_[0, cuts], np.r_[cuts, len(t)]
    return [
        (str(phase[a]), float(t[a]), float(t[min(b, len(t) - 1)])) for a, b in zip(starts, ends)
    ]


# Light band colour per mission phase label (DESIGN.md 13); cruise and landed stay white.
PHASE_COLOURS = {
    "takeoff": "#90caf9",
    "hover_2": "#ce93d8",
    "climb": "#a5d6a7",
    "descent": "#ffcc80",
    "hover_5": "#ce93d8",
    "hover_6": "#f48fb1",
    "landing": "#90caf9",
    "hover": "#ce93d8",
    "divert": "#fff59d",
    "emergency_landing": "#ef9a9a",
}


def shade_phases(ax, ts: pd.DataFrame, label: bool = False) -> None:
    """A light band per mission phase (one colour per phase); names on top when ``label``."""
    if "phase" not in ts.columns:
        return
    for name, a, b in phase_segments(ts["t"].to_numpy(), ts["phase"].to_numpy()):
        if name in PHASE_COLOURS:
            ax.axvspan(a, b, color=PHASE_COLOURS[name], alpha=0.25, lw=0)
        if label and b - a > 0.03 * (ts["t"].iloc[-1] - ts["t"].iloc[0]):
            ax.text(
                0.5 * (a + b),
                1.0,
                name,
                transform=ax.get_xaxis_transform(),
                ha="center",
                va="bottom",
                fontsize=8,
                rotation=30,
            )


def labelled(ax, title: str, xlabel: str, ylabel: str) -> None:
    ax.set_title(title, pad=22 if any(t.get_text() for t in ax.texts) else 6)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)


@dataclass(frozen=True)
class Figure:
    """One report figure: title, PNG data URI, caption."""

    title: str
    uri: str
    caption: str = ""


@dataclass(frozen=True)
class Skipped:
    """A figure the run folder cannot support, with the reason shown in its place."""

    title: str
    reason: str


def indexed(ts: pd.DataFrame, prefix: str) -> list[str]:
    """Columns ``prefix_1 .. prefix_n`` of a time series, in index order."""
    cols = [c for c in ts.columns if c.startswith(prefix + "_") and c[len(prefix) + 1 :].isdigit()]
    return sorted(cols, key=lambda c: int(c.rsplit("_", 1)[1]))


def missing(ts: pd.DataFrame | None, *cols: str) -> list[str]:
    return list(cols) if ts is None else [c for c in cols if c not in ts.columns]
