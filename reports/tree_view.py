"""The interactive event-tree view: a container the inline script (assets/tree.js) fills from
the packed data of reports/tree_data.py. Script and style are package data, inlined in the page.
"""

from __future__ import annotations

import json
from importlib.resources import files

from reports.run_folder import RunData
from reports.tree_data import tree_payload

ASSETS = files("reports") / "assets"
TREE_JS = (ASSETS / "tree.js").read_text(encoding="utf-8")
TREE_CSS = (ASSETS / "tree.css").read_text(encoding="utf-8")


def explorer_html(run: RunData, key: str = "tree-data") -> str:
    """The view of ``run``: its data as inline JSON (id ``key``) and the container it fills."""
    data = json.dumps(tree_payload(run), separators=(",", ":")).replace("</", "<\\/")
    return (
        f'<script type="application/json" id="{key}">{data}</script>'
        f'<div class="det-tree" data-payload="{key}"><noscript>The interactive tree needs '
        "JavaScript; the static figure below shows the top of the tree.</noscript></div>"
    )
