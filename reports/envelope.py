"""The degraded flight envelope of each configuration (vehicles.envelope, the manifest's
flight_envelope): speed against climb rate, where each configuration flies steadily with margin."""

from __future__ import annotations

import numpy as np

from reports.figures import Figure, Skipped, labelled, new_figure, to_data_uri

COLUMNS = 3  # small multiples per row
MARK = {"command": "s", "torque": "^", "attitude": "o", "moment": "D", "stability": "x", "trim": "v", "no strategy": "."}


def envelope_figure(manifest: dict) -> Figure | Skipped:
    """One panel per configuration: the band of climb (up) and descent (down) rates with margin
    at each scheduled speed, and at its edge the margin that stopped it."""
    title = "Degraded flight envelope of each configuration"
    configs = manifest.get("flight_envelope")
    if not configs:
        return Skipped(title, "manifest has no flight_envelope (a hover mission flies no divert)")
    rows = -(-len(configs) // COLUMNS)
    fig, ax = new_figure(rows, COLUMNS, width=12.0, height=2.6 * rows, sharex=True, sharey=True)
    for k, c in enumerate(configs):
        a = ax[k // COLUMNS, k % COLUMNS]
        v = np.asarray(c["speed_m_s"])
        ok = np.asarray(c["level"], bool)
        up, down = np.where(ok, c["climb_m_s"], np.nan), np.where(ok, -np.asarray(c["descent_m_s"]), np.nan)
        a.fill_between(v, down, up, where=ok, color="#9ecae1", step=None, alpha=0.8, lw=0)
        a.plot(v, up, "-o", color="#3182bd", ms=3, lw=1)
        a.plot(v, down, "-o", color="#3182bd", ms=3, lw=1)
        a.axhline(0.0, color="0.6", lw=0.6)
        for x, lim_up, lim_dn, lim_lv, y_up, y_dn in zip(v, c["climb_limit"], c["descent_limit"], c["level_limit"],
                                                         c["climb_m_s"], c["descent_m_s"]):
            if lim_lv != "ok":
                a.plot(x, 0.0, MARK.get(lim_lv, "o"), color="#de2d26", ms=6)
                continue
            for lim, y in ((lim_up, y_up), (lim_dn, -y_dn)):
                if lim != "ok":
                    a.plot(x, y, MARK.get(lim, "o"), color="#e6550d", ms=5, mfc="none")
        labelled(a, f"{c['configuration']}", "speed [m/s]" if k // COLUMNS == rows - 1 else "",
                 "climb rate [m/s]" if k % COLUMNS == 0 else "")
        a.title.set_fontsize(8)
    for k in range(len(configs), rows * COLUMNS):
        ax[k // COLUMNS, k % COLUMNS].set_visible(False)
    marks = ", ".join(f"{m} {name}" for name, m in MARK.items())
    caption = (
        "Blue: steady climb and descent rates at which the configuration trims with margin (every running "
        "rotor within 90 % of its command range and torque limit, roll/pitch and yaw acceleration left, the "
        "level-flight gains stable), searched outwards from level flight at 25, 50, 100 and 150 % of the "
        f"mission's rates. Orange open marks: the margin that stopped the search ({marks}); red: no level "
        "flight with margin at that speed. The divert and the land-now fly inside the band (sim_jax.guidance)."
    )
    return Figure(title, to_data_uri(fig), caption)
