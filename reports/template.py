"""The HTML page: inline CSS, a table of contents, sections; one tiny inline script makes the
tables sortable and the tree view's script (assets/tree.js) draws the interactive event trees
(both work offline, the page reads fine without them). No external resources.
"""

from __future__ import annotations

import html

from reports.figures import OUTCOME_COLOURS, Figure, Skipped
from reports.tree_view import TREE_CSS, TREE_JS

CSS = """
body{font-family:"DejaVu Sans",Arial,sans-serif;margin:0 auto;max-width:1400px;
  padding:0 24px 48px;color:#212121;line-height:1.45}
h1{border-bottom:3px solid #37474f;padding-bottom:6px}
h2{margin-top:36px;border-bottom:1px solid #b0bec5}
nav ol{columns:2;font-size:14px}
table{border-collapse:collapse;margin:10px 0 18px;font-size:13px}
th,td{border:1px solid #cfd8dc;padding:4px 8px;text-align:left;vertical-align:top}
th{background:#eceff1;cursor:pointer;user-select:none}
tbody tr:nth-child(even){background:#fafafa}
caption{caption-side:bottom;text-align:left;font-size:12px;color:#546e7a;padding-top:4px}
td.pass{background:#c8e6c9;color:#1b5e20;font-weight:bold}
td.fail{background:#ffcdd2;color:#b71c1c;font-weight:bold}
figure{margin:14px 0 26px}
figure img{max-width:100%;border:1px solid #eceff1}
figcaption{font-size:13px;color:#455a64}
.na{background:#fff8e1;border-left:4px solid #ffb300;padding:6px 10px}
.warn{background:#ffebee;border-left:4px solid #c62828;padding:6px 10px}
pre{background:#f5f5f5;padding:10px;overflow-x:auto;font-size:12px}
"""
CSS += TREE_CSS + "".join(
    f"td.o-{k}{{border-left:6px solid {c};font-weight:bold}}\n" for k, c in OUTCOME_COLOURS.items()
)

# Click a header to sort by that column (numbers by their data-v key, text otherwise).
SORT_JS = """
document.querySelectorAll('table.sortable th').forEach(function (th, i) {
  th.addEventListener('click', function () {
    var tb = th.closest('table').tBodies[0], rows = Array.from(tb.rows);
    var asc = th.dataset.asc !== '1';
    th.dataset.asc = asc ? '1' : '0';
    rows.sort(function (a, b) {
      var x = a.cells[i], y = b.cells[i], u = x.dataset.v, v = y.dataset.v;
      var c = (u !== undefined && v !== undefined) ? (parseFloat(u) - parseFloat(v))
        : x.textContent.localeCompare(y.textContent);
      return asc ? c : -c;
    });
    rows.forEach(function (r) { tb.appendChild(r); });
  });
});
"""


def figure_html(fig: Figure | Skipped, anchor: str = "") -> str:
    """A figure with caption (element id ``anchor`` if given), or the note saying why it is not
    shown."""
    if isinstance(fig, Skipped):
        return f'<p class="na"><b>{html.escape(fig.title)}</b>: {html.escape(fig.reason)}.</p>'
    title = html.escape(fig.title)
    ident = f' id="{html.escape(anchor)}"' if anchor else ""
    return (
        f'<figure{ident}><img alt="{title}" src="{fig.uri}">'
        f"<figcaption><b>{title}.</b> {html.escape(fig.caption)}</figcaption></figure>"
    )


def page(title: str, subtitle: str, sections: list[tuple[str, str, str]]) -> str:
    """The whole document; ``sections`` are (anchor id, heading, inner HTML)."""
    toc = "".join(f'<li><a href="#{sid}">{html.escape(head)}</a></li>' for sid, head, _ in sections)
    body = "".join(
        f'<section id="{sid}"><h2>{html.escape(head)}</h2>{inner}</section>'
        for sid, head, inner in sections
    )
    title = html.escape(title)
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>{title}</title><style>{CSS}</style></head><body><h1>{title}</h1>"
        f"<p>{html.escape(subtitle)}</p><nav><ol>{toc}</ol></nav>{body}"
        f"<script>{SORT_JS}</script><script>{TREE_JS}</script></body></html>\n"
    )
