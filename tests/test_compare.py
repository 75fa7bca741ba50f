"""The architecture comparison page (det compare) from several run folders."""
import base64
import re

import pandas as pd
import pytest

from reports.compare import build_comparison
from reports.run_folder import load_run
from reports.screenshot import find_browser, rendered_dom
from tests.report_fixture import write_run_folder
from tests.tree_dom import TreeDom, class_mass, leaves_matching, relative_gap

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("compare")
    a = write_run_folder(tmp / "e", vehicle="quad_electric")
    b = write_run_folder(tmp / "t", vehicle="quad_turboshaft", catalog=False)
    return a, b, build_comparison([a, b], tmp / "compare.html")


def test_comparison_puts_studies_side_by_side(compared):
    a, _, out = compared
    html = out.read_text()
    assert "quad_electric" in html and "quad_turboshaft" in html
    assert html.count("<img") == 1 and "http://" not in html and "https://" not in html
    for cls in ("minor", "major", "critical", "catastrophic"):
        assert html.count(f'class="o-{cls}"') == 2  # one row per study
    s = pd.read_parquet(a / "summary.parquet").set_index("outcome")
    assert f"{s.loc['catastrophic', 'probability_per_fh']:.3e}" in html
    assert html.count('class="det-tree"') == 2  # one tree view per study


def test_comparison_exports_its_table_and_chart(compared):
    a, _, out = compared
    csv = pd.read_csv(out.with_suffix(".csv"))
    assert len(csv) == 8 and list(csv["outcome"][:2]) == ["minor", "minor"]
    s = pd.read_parquet(a / "summary.parquet").set_index("outcome")
    electric = csv["vehicle (mission)"].str.startswith("quad_electric")
    row = csv[(csv["outcome"] == "catastrophic") & electric]
    assert row["P per FH"].iloc[0] == s.loc["catastrophic", "probability_per_fh"]  # exact
    html = out.read_text()
    for name in ("compare_table.png", "compare_chart.png"):
        data = (out.parent / name).read_bytes()
        assert data[:8] == PNG
        link = re.search(f'download="{name}" href="data:image/png;base64,([^"]+)"', html)
        assert base64.b64decode(link.group(1)) == data
    link = re.search('download="compare.csv" href="data:text/csv;base64,([^"]+)"', html)
    assert base64.b64decode(link.group(1)) == out.with_suffix(".csv").read_bytes()


@pytest.mark.skipif(
    find_browser() is None, reason="chromium not installed (apt-get install -y chromium)"
)
def test_comparison_trees_search_all_studies_in_chromium(compared):
    a, _, out = compared
    dom = rendered_dom(out, "search=rshaft")
    views = dom.split('class="det-tree"')[1:]
    assert len(views) == 2
    expected = class_mass(leaves_matching(load_run(a).leaves, "rshaft"), "catastrophic")
    for view in views:
        tree = TreeDom('<div class="det-tree"' + view)
        assert tree.view.get("data-ready") == "1"
        assert relative_gap(tree.sums["catastrophic"], expected) < 1e-12  # same fixture tree
