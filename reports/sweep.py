"""The figure of a design sweep (det.sweep): each class's probability per flight hour against
the swept parameter, with its bound (flown + time-grid bound + unresolved mass), its
rate-uncertainty band (5-95 %) where the runs sampled rates, and its certification target; a
value whose nominal flight does not fly the mission is a grey bar."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from det.results import write_bytes
from det.sweep import CLASSES
from reports.figures import OUTCOME_COLOURS, new_figure, to_data_uri, uri_bytes

FIGURE_FILE = "sweep.png"


def sweep_figure(frame: pd.DataFrame, out: Path) -> Path:
    """``sweep.png`` in ``out`` from the sweep table (det.sweep.table); its path."""
    fig, axes = new_figure(1, len(CLASSES), width=14.0, height=3.8)
    parameter = str(frame["parameter"].iloc[0])
    for ax, cls in zip(axes[0], CLASSES):
        rows = frame[frame["outcome"] == cls].sort_values("value")
        x, colour = rows["value"].to_numpy(), OUTCOME_COLOURS[cls]
        y = rows["probability_per_fh"].to_numpy()
        ax.plot(x, np.where(y > 0, y, np.nan), "o-", color=colour, label="flown")
        ax.plot(x, rows["bound_per_fh"], "v--", color=colour, alpha=0.6, label="bound")
        if rows["p05_per_fh"].notna().all():
            ax.fill_between(x, rows["p05_per_fh"], rows["p95_per_fh"], color=colour, alpha=0.2, label="rates 5-95 %")
        ax.axhline(float(frame["target_per_fh"][frame["outcome"] == cls].max()), color="k", lw=0.8, ls=":",
                   label="target")
        for v in rows.loc[~rows["flies_mission"].astype(bool), "value"]:
            ax.axvline(v, color="#9e9e9e", lw=6, alpha=0.4, label="cannot fly the mission")
        ax.set_yscale("log")
        ax.set_title(cls)
        ax.set_xlabel(parameter)
    axes[0][0].set_ylabel("probability per flight hour [1/FH]")
    axes[0][0].legend(loc="best")
    path = Path(out) / FIGURE_FILE
    write_bytes(path, uri_bytes(to_data_uri(fig)))
    return path
