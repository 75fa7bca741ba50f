"""The single-failure matrix: how each fault, alone, ends in each mission phase (SC-VTOL.2510:
no single failure may be catastrophic; continued safe flight and landing after a lift or thrust
unit's loss, SC-VTOL.2135).

Read from the branches with one fault on their path (depth 1): their window's onset, phase,
class, the metric that decided it and how far the flight went beyond the flying configuration's
envelope (``max_envelope_excess``). Probabilities are the depth-1 branches' ``abs_probability``,
the chance per flight of that fault in that window, whatever followed it.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.colors import ListedColormap

from reports.analysis import CLASSES, mode_label
from reports.figures import OUTCOME_COLOURS, Figure, Skipped, labelled, new_figure, to_data_uri

ROTOR_LOSS = (("motor", "no_torque"), ("motor", "low_torque"), ("rshaft", "shaft_break"),
              ("bearing", "bearing_fracture"), ("xshaft", "shaft_break"))
"""Faults that take a rotor, or part of its power, away (component kind, effect)."""
LIFT_THRUST_LOSS = ROTOR_LOSS + (("motor", "short_circuit_1"), ("engine", "flameout"), ("engine", "failure"),
                                 ("generator", "failure"), ("clutch", "clutch_fracture"))
"""The matrix's rows: the rotor losses and the other losses of a lift or thrust unit's power
(SC-VTOL.2135): a drive switched off after a short circuit, an engine's flameout or failure, the
hybrid's generator, an engine's clutch. A central gearbox's fracture takes every rotor's power,
not one unit's: it is in the table of catastrophic single faults, not here."""
ENVELOPE_TOLERANCE = 0.5  # [m/s] EST: an excess this small is the tracking loops' overshoot, not a
# flight outside the envelope (the guidance's references keep inside it; speed and climb-rate
# transients of the LQI after a fault reach a few tenths of a m/s)
RANK = {c: k for k, c in enumerate(CLASSES)}  # none < ... < catastrophic < sim_error


def _metric(decided_by: str) -> str:
    """The deciding metric and its value of a det.classify `decided_by` text
    ('max_attitude=90.18 > 60 deg' -> 'max_attitude=90.18', 'mitigation=divert' as it is)."""
    return decided_by.split(" ", 1)[0]


def single_faults(branches: pd.DataFrame) -> pd.DataFrame:
    """One row per depth-1 branch: mode (`motor1.no_torque`), kind and effect, slot number, phase,
    onset, class, deciding metric, envelope excess, probability per flight. A depth-1 branch that
    a second fault branched from has a continuation leaf with its path (no further fault): that
    leaf is not a fault of its own and is left out."""
    depth_of = branches.set_index("branch_id")["depth"]
    parent_depth = branches["parent_id"].map(depth_of)
    one = branches[(branches["depth"] == 1) & (parent_depth == 0)]
    mode = one["fault_path"].map(lambda p: mode_label(p[0]))
    part = mode.str.extract(r"^(?P<kind>\D+?)(?P<slot>\d*)\.(?P<effect>.+)$")  # `motor12.no_torque`; `battery.x`: no slot
    return pd.DataFrame({
        "mode": mode, "kind": part["kind"], "effect": part["effect"],
        "slot": pd.to_numeric(part["slot"], errors="coerce").fillna(0).astype(int),
        "phase": one["phase"], "onset": one["t_branch"], "outcome": one["outcome"],
        "decided_by": one["decided_by"].fillna(""),
        "excess": one["max_envelope_excess"] if "max_envelope_excess" in one else 0.0,
        "probability": one["abs_probability"],
    }).reset_index(drop=True)


def matrix(singles: pd.DataFrame) -> pd.DataFrame:
    """Lift and thrust unit losses (LIFT_THRUST_LOSS: rows, by kind and slot) against phases (columns, in flight order): per
    cell the worst class of its windows, how many windows ended in it of how many, the metric
    (with its value) that decided the worst (its first window), and whether any window of the worst class flew
    beyond its configuration's envelope (by more than ENVELOPE_TOLERANCE)."""
    rows = singles[pd.MultiIndex.from_frame(singles[["kind", "effect"]]).isin(LIFT_THRUST_LOSS)]
    if rows.empty:
        return pd.DataFrame()
    phases = list(singles.sort_values("onset").drop_duplicates("phase")["phase"])
    kinds = {k: i for i, k in enumerate(LIFT_THRUST_LOSS)}
    cells = []
    for (mode, phase), g in rows.groupby(["mode", "phase"], sort=False):
        rank = g["outcome"].map(RANK)
        worst = g[rank == rank.max()].sort_values("onset")
        cells.append({
            "mode": mode, "phase": phase, "order": (kinds[(worst["kind"].iat[0], worst["effect"].iat[0])],
                                                    worst["slot"].iat[0]),
            "worst": worst["outcome"].iat[0], "n_worst": len(worst), "n": len(g),
            "decided_by": _metric(worst["decided_by"].iat[0]),
            "outside": bool((worst["excess"] > ENVELOPE_TOLERANCE).any()),
            "max_excess": float(worst["excess"].max()),
        })
    table = pd.DataFrame(cells)
    table["phase"] = pd.Categorical(table["phase"], categories=phases, ordered=True)
    return table.sort_values(["order", "phase"]).reset_index(drop=True)


def catastrophic_singles(singles: pd.DataFrame, mission_hours: float) -> pd.DataFrame:
    """Every single fault that ends catastrophic in some window: its phases, how many windows of
    how many, and the probability they carry per flight and per flight hour; most probable first."""
    cat = singles[singles["outcome"] == "catastrophic"]
    if cat.empty:
        return pd.DataFrame(columns=["mode", "phases", "windows", "of", "per_flight", "per_fh"])
    total = singles.groupby("mode").size()
    out = cat.sort_values("onset").groupby("mode", sort=False).agg(
        phases=("phase", lambda p: ", ".join(dict.fromkeys(p))), windows=("phase", "size"),
        per_flight=("probability", "sum"))
    out["of"] = total.reindex(out.index).to_numpy()
    out["per_fh"] = out["per_flight"] / mission_hours
    return out.reset_index().sort_values("per_flight", ascending=False, kind="stable")[
        ["mode", "phases", "windows", "of", "per_flight", "per_fh"]].reset_index(drop=True)


def continued_flight(cells: pd.DataFrame) -> pd.DataFrame:
    """Per phase: does every single lift or thrust unit loss end short of catastrophic in every window
    (continued safe flight and landing), and which modes do not."""
    if cells.empty:
        return pd.DataFrame(columns=["phase", "holds", "lost_modes"])
    rows = []
    for phase, g in cells.groupby("phase", observed=True, sort=True):
        lost = g.loc[g["worst"].isin(("catastrophic", "sim_error")), "mode"]
        rows.append({"phase": str(phase), "holds": lost.empty, "lost_modes": ", ".join(lost)})
    return pd.DataFrame(rows)


def matrix_figure(cells: pd.DataFrame, title: str = "Single-failure matrix: lift and thrust unit losses by phase"
                  ) -> Figure | Skipped:
    """Heat map of the worst class per mode and phase; each cell reads `worst/windows`, the
    deciding metric, and `env` where that class's flight left its configuration's envelope."""
    if cells.empty:
        return Skipped(title, "no branch has a single lift or thrust unit loss (depth 1) in this run")
    modes = list(dict.fromkeys(cells["mode"]))
    phases = list(cells["phase"].cat.categories[cells["phase"].cat.categories.isin(cells["phase"])])
    grid = np.full((len(modes), len(phases)), np.nan)
    fig, ax = new_figure(1, 1, width=max(8.0, 1.45 * len(phases) + 2.5), height=0.42 * len(modes) + 1.6)
    a = ax[0, 0]
    for _, c in cells.iterrows():
        i, j = modes.index(c["mode"]), phases.index(c["phase"])
        grid[i, j] = RANK[c["worst"]]
        text = f"{c['n_worst']}/{c['n']} {c['decided_by']}" + ("\nenv" if c["outside"] else "")
        a.text(j, i, text, ha="center", va="center", fontsize=6.5,
               color="white" if c["worst"] in ("catastrophic", "sim_error", "none") else "black")
    cmap = ListedColormap([OUTCOME_COLOURS[c] for c in CLASSES])
    a.imshow(grid, cmap=cmap, vmin=-0.5, vmax=len(CLASSES) - 0.5, aspect="auto")
    a.set_xticks(range(len(phases)), phases, rotation=30, ha="right")
    a.set_yticks(range(len(modes)), modes, fontsize=8)
    a.grid(False)
    labelled(a, title, "mission phase of the onset [-]", "single fault [-]")
    caption = (
        "Each cell: the most severe class any onset window of that phase ended in (colour), how many of "
        "the phase's windows ended in it, the metric that decided the first of them, and 'env' where one of "
        f"them flew more than {ENVELOPE_TOLERANCE:g} m/s beyond the flying configuration's envelope "
        "(max_envelope_excess: a fault met faster than the new configuration has margin for starts outside it). "
        "Colours: " + ", ".join(f"{c} {OUTCOME_COLOURS[c]}" for c in CLASSES[1:5]) + "."
    )
    return Figure(title, to_data_uri(fig), caption)
