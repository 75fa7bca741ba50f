"""The HTML report (issue 6) built from the synthetic run folder of tests/report_fixture.py."""

from __future__ import annotations

import base64
import json
import math
import re
import subprocess
import sys
import time
import zlib
from html.parser import HTMLParser
from pathlib import Path

import matplotlib.figure
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from det.schema import SUMMARY
import reports.build
from reports import analysis, sections
from reports import single_failures as sf
from reports.build import build_report
from reports.cli import report_main
from reports.run_folder import load_run
from reports.screenshot import find_browser, is_blank, picture_stats, rendered_dom, screenshot
from reports.tree_data import tree_payload
from tests.big_run import write_big_run
from tests.report_fixture import MISSION_S, write_run_folder
from tests.tree_dom import TreeDom, class_mass, leaves_matching, relative_gap

ROOT = Path(__file__).resolve().parents[1]
SEVERITY_WORDS = (
    "none",
    "minor",
    "major",
    "critical",
    "hazardous",
    "catastrophic",
    "sim_error",
    "frequent",
    "reasonably probable",
    "remote",
    "extremely remote",
    "extremely improbable",
)


class Tables(HTMLParser):
    """Every <table> as (last <h3>, header texts, rows of (text, data-v or None))."""

    def __init__(self):
        super().__init__()
        self.tables, self._cell, self._h3, self._in_h3 = [], None, "", False

    def handle_starttag(self, tag, attrs):
        if tag == "table":
            self.tables.append({"h3": self._h3, "head": [], "rows": []})
        elif tag == "tr" and self.tables:
            self.tables[-1]["rows"].append([])
        elif tag in ("td", "th"):
            self._cell = [tag, "", dict(attrs).get("data-v")]
        elif tag == "h3":
            self._in_h3, self._h3 = True, ""

    def handle_data(self, data):
        if self._cell is not None:
            self._cell[1] += data
        elif self._in_h3:
            self._h3 += data

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell:
            kind, text, v = self._cell
            (
                self.tables[-1]["head"].append(text)
                if kind == "th"
                else self.tables[-1]["rows"][-1].append((text, v))
            )
            self._cell = None
        if tag == "h3":
            self._in_h3 = False


AXES: list[
    tuple[str, str, str, int]
] = []  # (title, xlabel, ylabel, n yticks) of every plotted axes


def _record_axes(fig, *args, savefig=matplotlib.figure.Figure.savefig, **kw):
    for ax in fig.axes:
        twin = len(ax.get_shared_x_axes().get_siblings(ax)) > 1 and not ax.get_title()
        if ax.axison and ax.get_label() != "<colorbar>" and not twin:
            AXES.append((ax.get_title(), ax.get_xlabel(), ax.get_ylabel(), len(ax.get_yticks())))
    return savefig(fig, *args, **kw)


@pytest.fixture(scope="module")
def electric(tmp_path_factory) -> Path:
    """The fixture run folder with its report, built once while recording every plotted axes."""
    run = write_run_folder(tmp_path_factory.mktemp("quad_electric"))
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(matplotlib.figure.Figure, "savefig", _record_axes)
        mp.setattr(reports.build, "SIDE_MIN_SERIES", math.inf)  # every axes drawn in this process
        build_report(run)
    return run


def _tables(html: str) -> list[dict]:
    parser = Tables()
    parser.feed(html)
    for t in parser.tables:
        t["rows"] = [r for r in t["rows"] if r]
    return parser.tables


def test_report_is_self_contained(electric):
    html = (electric / "report.html").read_text()
    assert "http://" not in html and "https://" not in html
    sources = re.findall(r'\bsrc\s*=\s*"([^"]*)"', html)
    assert sources and all(s.startswith("data:image/png;base64,") for s in sources)
    assert not re.search(r"<link\b|@import|url\(", html)


def test_report_has_every_word_of_the_severity_scheme(electric):
    html = (electric / "report.html").read_text()
    missing = [w for w in SEVERITY_WORDS if w not in html]
    assert not missing


def test_report_has_at_least_six_decodable_figures(electric):
    html = (electric / "report.html").read_text()
    pngs = re.findall(r'src="data:image/png;base64,([^"]+)"', html)
    assert len(pngs) >= 6
    assert all(base64.b64decode(p)[:8] == b"\x89PNG\r\n\x1a\n" for p in pngs)
    # tree, 2 Paretos, fault-time map, static-vs-dynamic, 5 nominal (fig 16-19), single-failure
    # matrix, 8 transients
    assert len(pngs) == 19
    assert "MCP/IRP lines not drawn" not in html and "Efficiency map not available" not in html


def test_rebuild_in_a_fresh_process_is_byte_identical(electric):
    # the fixture's page was drawn in one process; this rebuild draws the transients in a second
    assert len(load_run(electric).branch_ts) >= reports.build.SIDE_MIN_SERIES
    first = (electric / "report.html").read_bytes()
    proc = subprocess.run(
        [sys.executable, "-m", "reports.cli", str(electric)],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    assert (electric / "report.html").read_bytes() == first
    assert not list(electric.glob(".report.*"))  # no temp file left behind


def test_a_section_drawn_by_a_second_process_is_the_one_drawn_here(electric, monkeypatch):
    """reports.build._sections: a section the second process draws is the one this process
    draws; one it fails to give, or does not give in time, is drawn here. (The transients go
    there in test_rebuild_in_a_fresh_process_is_byte_identical, whose run has 8 trajectories.)"""
    run = load_run(electric)
    monkeypatch.setattr(sections, "ALL", (sections.headline, sections.details))  # quick ones
    monkeypatch.setattr(reports.build, "SIDE_SECTIONS", (sections.details,))
    monkeypatch.setattr(reports.build, "SIDE_MIN_SERIES", 1)
    alone = [s(run) for s in sections.ALL]
    started, real = [], subprocess.Popen

    def popen(*args, **kw):
        started.append(real(*args, **kw))
        return started[-1]

    monkeypatch.setattr(reports.build.subprocess, "Popen", popen)
    assert reports.build._sections(run) == alone  # drawn there
    monkeypatch.setattr(reports.build, "SIDE_TIMEOUT_S", 1e-3)
    assert reports.build._sections(run) == alone  # no answer in time: stopped, drawn here
    # time enough for /bin/false to exit by itself (at 1 ms, a loaded machine killed it first: -9)
    monkeypatch.setattr(reports.build, "SIDE_TIMEOUT_S", 60.0)
    monkeypatch.setattr(reports.build.sys, "executable", "/bin/false")
    assert reports.build._sections(run) == alone  # failed: drawn here
    ok, stopped, failed = (p.returncode for p in started)
    assert ok == 0 and stopped < 0 and failed == 1


def test_headline_matches_summary_and_targets(electric):
    run = load_run(electric)
    rows = {h.outcome: h for h in analysis.headline(run)}
    assert set(rows) == set(analysis.CLASSES)
    hours = MISSION_S / 3600
    for r in run.summary.itertuples():
        h = rows[r.outcome]
        assert h.per_flight == pytest.approx(r.probability_per_flight, rel=1e-12)
        assert h.per_fh == pytest.approx(r.probability_per_flight / hours, rel=1e-12)
    assert rows["catastrophic"].target_fh == 1e-9 and rows["minor"].target_fh == 1e-3
    assert (
        rows["minor"].meets and not rows["catastrophic"].meets
    )  # fixture: 1.9e-4 and 6.9e-6 per FH
    mass = analysis.mass_accounting(run)
    assert abs(mass["residual"]) < 1e-12 and mass["errored"] > 0 and mass["pruned"] > 0


def test_headline_table_colours_pass_and_fail(electric):
    html = (electric / "report.html").read_text()
    head = _tables(html)[0]
    verdicts = {row[0][0]: row[5][0] for row in head["rows"]}
    assert verdicts == {
        "none": "—",
        "minor": "PASS",
        "major": "FAIL",
        "critical": "FAIL",
        "catastrophic": "FAIL",
        "sim_error": "—",
    }
    assert '<td class="pass">PASS</td>' in html and '<td class="fail">FAIL</td>' in html


def test_probability_tables_are_ordered_by_probability(electric):
    tables = _tables((electric / "report.html").read_text())
    checked = 0
    for t in tables[1:]:  # tables[0] is the headline, in severity-class order by design
        col = next(
            (k for k, h in enumerate(t["head"]) if h in ("P per flight", "probability per flight")),
            None,
        )
        if col is None or t["h3"].startswith("Fault tree"):
            continue
        values = [float(r[col][1]) for r in t["rows"]]
        assert values == sorted(values, reverse=True), t["h3"]
        checked += 1
    assert checked == 5  # four "most probable paths" tables and the cut sets
    contrib = [t for t in tables if t["head"][:1] == ["fault modes"]][0]
    severe = [sum(float(v) for _, v in r[1:5]) for r in contrib["rows"]]
    assert severe == sorted(severe, reverse=True)


def test_most_probable_paths_come_from_the_class(electric):
    run = load_run(electric)
    for cls in analysis.SEVERE:
        paths = analysis.most_probable_paths(run, cls, n=5)
        mine = run.leaves[run.leaves["outcome"] == cls]["abs_probability"]
        assert (paths["outcome"] == cls).all() and paths["abs_probability"].iloc[0] == mine.max()


def test_turboshaft_without_catalog_degrades_with_notes(tmp_path):
    run = write_run_folder(tmp_path / "turbo", vehicle="quad_turboshaft", catalog=False)
    html = build_report(run).read_text()
    assert "battery profile (paper fig. 19, right)</b>: not available for this vehicle" in html
    assert (
        "motor operating points on the efficiency map (paper fig. 19, left)</b>: "
        "time series has no motor_speed_i" in html
    )
    assert "Fault-tree comparison not available for this study" in html
    assert "FMECA beta comparison not available for this study" in html
    assert (
        "turboshaft power and spool speeds (paper fig. 23)." in html
    )  # the engine figure is drawn
    assert len(re.findall(r'src="data:image/png', html)) >= 6


def test_bad_run_folders_exit_2_naming_file_and_field(tmp_path, electric, capsys):
    assert report_main(tmp_path / "nowhere") == 2
    assert "not a folder" in capsys.readouterr().err
    run = write_run_folder(tmp_path / "broken", catalog=False)
    manifest = json.loads((run / "manifest.json").read_text())
    del manifest["mission_time_s"]
    (run / "manifest.json").write_text(json.dumps(manifest))
    assert report_main(run) == 2
    err = capsys.readouterr().err
    assert "manifest.json" in err and "mission_time_s" in err
    (run / "manifest.json").write_text('{\n  "vehicle": \n}')
    assert report_main(run) == 2
    assert "manifest.json: line 3: invalid JSON" in capsys.readouterr().err
    (run / "manifest.json").write_text(json.dumps(manifest | {"mission_time_s": MISSION_S}))
    table = pq.read_table(run / "branches.parquet")
    outcomes = table.column("outcome").to_pylist()
    pq.write_table(
        table.set_column(8, "outcome", [["fatal"] + outcomes[1:]]), run / "branches.parquet"
    )
    assert report_main(run) == 2
    assert "branches.parquet: branch 0: outcome 'fatal' not in" in capsys.readouterr().err
    pq.write_table(table.drop_columns(["abs_probability"]), run / "branches.parquet")
    assert report_main(run) == 2
    assert "branches.parquet: missing column(s) abs_probability" in capsys.readouterr().err
    (run / "branches.parquet").unlink()
    assert report_main(run) == 2
    assert "branches.parquet: missing" in capsys.readouterr().err
    assert not (run / "report.html").exists()


def test_single_failure_matrix_of_the_fixture(electric):
    """The fixture's rules (report_fixture.outcome_of), read back from its depth-1 branches: the
    rotor-shaft breaks are catastrophic in every phase, a motor's no-torque minor in the cruise and
    descent and major elsewhere; the single faults ending catastrophic carry their windows' mass."""
    run = load_run(electric)
    singles = sf.single_faults(run.branches)
    cells = sf.matrix(singles).set_index(["mode", "phase"])
    assert set(cells.loc["rshaft2.shaft_break", "worst"]) == {"catastrophic"}
    assert cells.loc[("motor1.no_torque", "cruise"), "worst"] == "minor"
    assert cells.loc[("motor1.no_torque", "takeoff"), "worst"] == "major"
    assert cells.loc[("motor1.no_torque", "cruise"), "n"] == 8  # the fixture's cruise windows, both legs
    assert "battery.cell_failure" not in cells.index.get_level_values("mode")  # not a unit's loss
    assert "gearbox1.gear_tooth_fracture" not in cells.index.get_level_values("mode")  # every rotor's
    assert cells.loc[("motor2.short_circuit_1", "takeoff"), "worst"] == "catastrophic"  # its drive off
    cat = sf.catastrophic_singles(singles, run.mission_hours).set_index("mode")
    assert set(cat.index) == {f"rshaft{i}.shaft_break" for i in range(1, 5)} | {
        "gearbox1.gear_tooth_fracture", *(f"motor{i}.short_circuit_1" for i in range(1, 5))}
    assert cat.loc["motor2.short_circuit_1", "phases"] == "takeoff, landing"
    one = run.branches[(run.branches["depth"] == 1) & (run.branches["outcome"] == "catastrophic")]
    assert cat["per_flight"].sum() == pytest.approx(one["abs_probability"].sum(), rel=1e-12)
    assert not sf.continued_flight(sf.matrix(singles))["holds"].any()  # a shaft break anywhere
    html = (electric / "report.html").read_text()
    assert "Single-failure matrix" in html and "continued safe flight and landing" in html


def test_the_bound_adds_the_mass_the_depth_limit_left_unflown(tmp_path):
    run = write_run_folder(tmp_path / "deep", catalog=False)
    before = {h.outcome: h.bound_fh for h in analysis.headline(load_run(run))}
    manifest = json.loads((run / "manifest.json").read_text())
    (run / "manifest.json").write_text(json.dumps({**manifest, "truncated_probability": 1e-4}))
    data = load_run(run)
    after = {h.outcome: h.bound_fh for h in analysis.headline(data)}
    assert after["catastrophic"] - before["catastrophic"] == pytest.approx(1e-4 / (MISSION_S / 3600), rel=1e-9)
    assert after["none"] == before["none"]  # only the severe classes get the slack
    assert analysis.mass_accounting(data)["truncated"] == 1e-4
    page = sections.headline(data)[2]
    cat = next(h for h in analysis.headline(data) if h.outcome == "catastrophic")
    assert f"{cat.bound_fh:.3e} per flight hour</b>, which does not meet the target of 1e-09" in page
    assert "truncated 1.000e-04" in page


def test_mass_that_does_not_add_up_is_flagged(tmp_path):
    run = write_run_folder(tmp_path / "leaky", catalog=False)
    manifest = json.loads((run / "manifest.json").read_text())
    manifest["pruned_probability"] = 1e-4
    (run / "manifest.json").write_text(json.dumps(manifest))
    summary = pq.read_table(run / "summary.parquet").to_pandas()
    summary.loc[summary["outcome"] == "major", "probability_per_flight"] *= 1.01
    pq.write_table(
        pa.Table.from_pandas(summary, schema=SUMMARY, preserve_index=False), run / "summary.parquet"
    )
    html = sections.headline(load_run(run))[2]
    assert "Probability mass does not add up: residual -1.000e-04" in html
    assert (
        html.count('class="warn"') == 2
        and "summary.parquet says 6.2" in html
        and "for major" in html
    )


def test_tree_shows_most_probable_branches_of_every_severe_class(electric):
    from reports.tree_plot import _selected

    run = load_run(electric)
    chosen = _selected(run.branches, n_top=5)
    b = run.branches.set_index("branch_id")
    for cls in analysis.SEVERE:
        mine = b[b["outcome"] == cls]
        assert mine["abs_probability"].idxmax() in chosen
    assert all(
        b.at[c, "parent_id"] in chosen for c in chosen if b.at[c, "parent_id"] >= 0
    )  # ancestors kept
    assert (b.loc[list(chosen), "depth"] == 2).any()  # a depth-2 sequence is drawn


def test_every_plot_has_titled_axes_with_units(electric):
    assert len(AXES) > 30
    for title, xlabel, ylabel, yticks in AXES:
        assert title and xlabel, (title, xlabel)
        assert ylabel or yticks == 0, title  # the tree drawing has no y axis
        assert "[" in xlabel + ylabel, (title, xlabel, ylabel)  # a unit in brackets


@pytest.mark.skipif(
    find_browser() is None, reason="chromium not installed (apt-get install -y chromium)"
)
def test_report_renders_in_headless_chromium(electric, tmp_path):
    stats = picture_stats(
        screenshot(electric / "report.html", tmp_path / "report.png", height=3000)
    )
    assert (stats["width"], stats["height"]) == (1400, 3000)
    assert not is_blank(stats), stats
    blank = tmp_path / "blank.html"
    blank.write_text("<!DOCTYPE html><html><body></body></html>")
    assert is_blank(picture_stats(screenshot(blank, tmp_path / "blank.png", height=600)))


@pytest.mark.skipif(
    find_browser() is None, reason="chromium not installed (apt-get install -y chromium)"
)
def test_inline_sort_script_sorts_numbers_in_chromium(tmp_path):
    from reports.tables import html_table, num
    from reports.template import page

    table = html_table(
        ["name", "p"], [["b", num(2e-9)], ["a", num(1e-3)], ["c", num(float("nan"))]]
    )
    doc = page("sort", "", [("s", "s", table)])
    click = "<script>document.querySelectorAll('th')[1].click();</script></body>"
    (tmp_path / "sort.html").write_text(doc.replace("</body>", click))
    dom = rendered_dom(tmp_path / "sort.html")
    names = re.findall(r"<tr><td>(\w)</td>", dom)
    assert names == ["c", "b", "a"]  # ascending: NaN (em dash) first, then 2e-9, then 1e-3


CHROMIUM = pytest.mark.skipif(
    find_browser() is None, reason="chromium not installed (apt-get install -y chromium)"
)


def test_tree_data_holds_every_leaf_with_its_mass(electric):
    run = load_run(electric)
    payload = tree_payload(run)
    idx = json.loads(zlib.decompress(base64.b64decode(payload["index"])))
    leaves = run.leaves
    assert sorted(idx["id"]) == sorted(leaves["branch_id"]) and payload["n_leaves"] == len(leaves)
    assert idx["m"] == sorted(idx["m"], reverse=True)  # most probable first
    by_id = leaves.set_index("branch_id")
    assert idx["depth"] == [len(by_id.at[b, "fault_path"]) for b in idx["id"]]
    assert sum(idx["depth"]) == len(idx["steps"]["window"])
    catastrophic = analysis.CLASSES.index("catastrophic")
    mass = math.fsum(m for m, c in zip(idx["m"], idx["cls"]) if c == catastrophic)
    assert relative_gap(mass, class_mass(leaves, "catastrophic")) < 1e-12
    first = json.loads(zlib.decompress(base64.b64decode(payload["details"][0])))
    top = by_id.loc[idx["id"][0]]
    assert first["decided_by"][0] == top["decided_by"]
    assert first["mitigation"][0] == top["mitigation"]
    assert first["metrics"]["max_attitude"][0] == pytest.approx(top["max_attitude"], rel=1e-5)


@CHROMIUM
def test_tree_view_draws_one_element_per_visible_node(electric):
    dom = TreeDom(rendered_dom(electric / "report.html"))
    assert dom.view.get("data-ready") == "1", dom.view
    leaves = load_run(electric).leaves
    first = {p[0].split(".")[0] for p in leaves["fault_path"] if len(p)}
    ended = (leaves["depth"] == 0).any()
    # folded: the root is open, so its children are shown: one per first-fault component
    assert len(dom.nodes) == 1 + len(first) + ended == int(dom.tree.get("data-visible", -1))
    labels = {n["data-key"] for n in dom.nodes}
    assert len(labels) == len(dom.nodes)
    root = dom.nodes[0]
    assert float(root["data-mass"]) == pytest.approx(math.fsum(leaves["abs_probability"]))


@CHROMIUM
def test_tree_groups_by_phase_first_and_filters_by_class_and_probability(electric):
    leaves = load_run(electric).leaves
    fragment = "group=phase,component&class=catastrophic,critical&minp=1e-8"
    dom = TreeDom(rendered_dom(electric / "report.html", fragment))
    kept = leaves[leaves["outcome"].isin(["catastrophic", "critical"])]
    kept = kept[kept["abs_probability"] >= 1e-8]
    assert (kept["depth"] == 1).all()  # so a leaf's phase is the phase of its one fault
    per_phase = kept.groupby("phase")["abs_probability"].sum().sort_values(ascending=False)
    shown = dom.nodes[1:]  # the root's children: one per phase, most probable first
    assert [n["data-key"].split("/")[1].startswith("phase") for n in shown] == [True] * len(shown)
    assert [float(n["data-mass"]) for n in shown] == pytest.approx(list(per_phase), rel=1e-12)
    for cls in ("catastrophic", "critical"):
        assert relative_gap(dom.sums[cls], class_mass(kept, cls)) < 1e-12
    assert dom.sums["minor"] == dom.sums["major"] == 0


@CHROMIUM
def test_tree_search_rshaft_shows_rotor_shaft_paths_and_their_mass(electric):
    dom = TreeDom(rendered_dom(electric / "report.html", "search=rshaft&expand=all"))
    expected = leaves_matching(load_run(electric).leaves, "rshaft")
    shown = [n for n in dom.nodes if n["kind"] == "leaf"]
    assert shown and all("rshaft" in n["data-path"] for n in shown)
    assert sorted(int(n["data-branch"]) for n in shown) == sorted(expected["branch_id"])
    for cls in analysis.CLASSES:
        assert relative_gap(dom.sums[cls], class_mass(expected, cls)) < 1e-12 or (
            dom.sums[cls] == 0 == class_mass(expected, cls)
        ), cls
    assert dom.sums["catastrophic"] > 0


@CHROMIUM
def test_tree_detail_panel_shows_a_recorded_branch(electric):
    run = load_run(electric)
    bid = analysis.shown_branches(run, "catastrophic", n=1)[0]
    row = run.branches.set_index("branch_id").loc[bid]
    dom = TreeDom(rendered_dom(electric / "report.html", f"show={bid}"))
    assert dom.panel.get("data-branch") == str(bid)
    for text in (row["decided_by"], row["mitigation"], "catastrophic", "max_attitude [rad]"):
        assert text in dom.panel_text, text
    assert dom.panel_images == 1  # its transient, cloned from the transients section


@pytest.mark.slow
@CHROMIUM
def test_tree_view_of_100k_branches_is_small_and_quick(tmp_path):
    run = write_big_run(tmp_path / "big")
    report = build_report(run)
    size_mb = report.stat().st_size / 1e6
    assert size_mb < 20, size_mb
    start = time.perf_counter()
    dom = TreeDom(rendered_dom(report, "search=rshaft", timeout_s=120))
    wall = time.perf_counter() - start
    assert dom.view.get("data-ready") == "1", dom.view
    assert len(dom.nodes) >= 2 and dom.nodes[1]["hit"]  # "fault 1: rshaft1" has the most mass
    expected = leaves_matching(load_run(run).leaves, "rshaft")
    gap = relative_gap(dom.sums["catastrophic"], class_mass(expected, "catastrophic"))
    assert gap < 1e-12
    print(f"100k branches: {size_mb:.1f} MB, Chromium dump {wall:.1f} s")
    assert wall < 30.0  # measured: 2.9 to 4.8 s on 2 shared cores, browser start included
