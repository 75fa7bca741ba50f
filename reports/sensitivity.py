"""The report's "What buys safety" section: d P(class) / d(design number) from det sensitivity's
table (det.sensitivity), ranked per class, and what the derivatives do not cover."""
from __future__ import annotations

import pandas as pd

from det.sensitivity import class_derivatives, coverage
from reports.tables import html_table, num

ORDER = ("catastrophic", "critical", "major", "minor")


def what_buys_safety(sens: pd.DataFrame | None) -> tuple[str, str, str]:
    """Section (anchor, heading, HTML)."""
    title = "What buys safety: design sensitivities"
    if sens is None:
        return "sensitivity", title, ('<p class="na">No design sensitivities in this run folder: '
                                      "<code>det sensitivity DIR</code> computes them (docs/sensitivities.md).</p>")
    intro = (
        "<p>How each class's probability moves with a design number, from the class boundaries of the tree: "
        "the rule that decided the more severe side is flown again on both sides with its derivative by "
        "reverse-mode automatic differentiation (the controller held at the design point, the flight before "
        "the fault as flown), the boundary's onset moves by -(dm/d&theta;)/(dm/dt), and the fault density "
        "there turns that into probability. A boundary set by a discrete decision (loss of control on one "
        f"side, a recovery on the other) has no such derivative and is counted apart. {coverage(sens)}.</p>")
    classes = class_derivatives(sens)
    if classes.empty:
        return "sensitivity", title, intro + "<p>No boundary of this run has a derivative.</p>"
    parts = [intro]
    for cls in ORDER:
        c = classes[classes.outcome == cls]
        if c.empty:
            continue
        c = c.reindex(c.dp_per_percent_per_fh.abs().sort_values(ascending=False).index)
        parts.append(f"<h3>{cls}</h3>")
        parts.append(html_table(
            ["design number", "value", "dP/d&theta; [1/FH per unit]", "per 1 % [1/FH]", "per kg [1/FH]", "boundaries"],
            [[r.parameter, f"{r.value:.4g} {r.unit}", num(r.dp_dtheta_per_fh), num(r.dp_per_percent_per_fh),
              num(r.dp_per_kg_per_fh), num(r.boundaries, "{:.0f}")] for r in c.itertuples()],
            "Ranked by the change for a 1 % change of the number; negative: the class becomes less likely as "
            "the number grows. Per kg: over the gross mass the number re-sizes (none where it re-sizes no mass)."))
    return "sensitivity", title, "".join(parts)
