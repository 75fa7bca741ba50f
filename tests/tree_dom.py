"""Read the interactive tree view back from a DOM that headless Chromium dumped."""

from __future__ import annotations

import math
from html.parser import HTMLParser

import pandas as pd


class TreeDom(HTMLParser):
    """Attributes of the view's container, of its tree list, of every tree node row (div.tn),
    of the sums cells (td[data-class]) and of the detail panel; the panel's text."""

    def __init__(self, dom: str):
        super().__init__()
        self.view, self.nodes, self.sums, self.panel, self.panel_text = {}, [], {}, None, ""
        self.panel_images, self.tree = 0, {}
        self._depth = None  # open-tag depth inside the detail panel
        self.feed(dom)

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        css = (a.get("class") or "").split()
        if self._depth is not None:
            self._depth += tag not in ("img", "br", "input")
            self.panel_images += tag == "img"
        if "det-tree" in css:
            self.view = a
        elif "tn" in css:
            self.nodes.append(a | {"kind": css[1][2:], "hit": "hit" in css})
        elif tag == "td" and "data-class" in a:
            self.sums[a["data-class"]] = float(a["data-mass"])
        elif "tv-tree" in css:
            self.tree = a
        elif "tv-detail" in css:
            self.panel, self._depth = a, 1

    def handle_endtag(self, tag):
        if self._depth is not None:
            self._depth -= 1
            if self._depth == 0:
                self._depth = None

    def handle_data(self, data):
        if self._depth is not None:
            self.panel_text += data


def leaves_matching(leaves: pd.DataFrame, word: str) -> pd.DataFrame:
    """Leaves (RunData.leaves) with ``word`` in a fault of their path."""
    return leaves[leaves["fault_path"].map(lambda p: any(word in f for f in p))]


def relative_gap(a: float, b: float) -> float:
    return abs(a - b) / max(abs(b), 1e-300)


def class_mass(leaves: pd.DataFrame, cls: str) -> float:
    return math.fsum(leaves.loc[leaves["outcome"] == cls, "abs_probability"])
