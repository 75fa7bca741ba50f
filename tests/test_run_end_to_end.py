"""`det run` end to end on the JAX simulator: a 30 s hover of the electric quadrotor with five
single faults (tests/data/tiny_real_study.toml), then `det report` on its folder."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from uam_det.cli import main
from det.engine import run_study
from det.progress import NoProgress
from det.study import load_study, select_modes
from fault_catalog.catalog import load_default_catalog
from reports.run_folder import load_run
from reports.screenshot import find_browser, rendered_dom
from tests.fake_sim import FakeSim
from tests.tree_dom import TreeDom, class_mass, leaves_matching, relative_gap
from vehicles import describe, registry

STUDY = Path(__file__).resolve().parent / "data" / "tiny_real_study.toml"
FILES = ("branches.parquet", "events.parquet", "summary.parquet", "manifest.json", "study.toml",
         "report.html", "static_dynamic.parquet", "fta.json", "timeseries/nominal.parquet")


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("e2e") / "run"
    assert main(["run", str(STUDY), "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def study_modes():
    s = load_study(STUDY)
    return select_modes(list(load_default_catalog(s.vehicle.name).modes), s.faults)


def table(out, name):
    return pq.read_table(out / name).to_pandas()


def manifest(out):
    return json.loads((out / "manifest.json").read_text())


def test_run_writes_the_folder_the_report_reads(run_dir):
    for name in FILES:
        assert (run_dir / name).is_file(), name
    man = manifest(run_dir)
    names = (man["study"], man["vehicle"], man["mission"])
    assert names == ("tiny_real", "quad_electric", "hover:30")
    assert man["n_branches"] == len(table(run_dir, "branches.parquet")) == 1 + 5
    # what the user waits for: the simulator's set-up (trim, nominal flight) before the engine's wall
    assert 0.0 < man["simulator_set_up_s"] and 0.0 < man["wall_time_s"]


def test_manifest_carries_the_vehicle_and_its_efficiency_map(run_dir):
    spec, man = registry.spec("quad_electric"), manifest(run_dir)
    vp = man["vehicle_params"]
    assert vp["gross_mass_kg"] == pytest.approx(spec.gross_mass, rel=1e-12)
    assert (vp["motor_mcp_W"], vp["motor_irp_W"]) == (spec.motors.mcp, spec.motors.irp)
    assert vp["battery_energy_J"] == pytest.approx(spec.battery_energy, rel=1e-12)
    tip_speed = vp["rotor_speed_rad_s"] * vp["rotor_radius_m"]
    assert tip_speed == pytest.approx(spec.tip_speed, rel=1e-12)
    emap = man["motor_efficiency_map"]
    eta = np.array(emap["efficiency"])
    assert eta.shape == (len(emap["torque_Nm"]), len(emap["speed_rad_s"]))
    assert 0.0 <= eta.min() and 0.95 < eta.max() < 0.965  # sim_jax/efficiency_map.py: peak ~95.8 %
    _, j = np.unravel_index(eta.argmax(), eta.shape)  # peak near rated speed (838 rad/s)
    assert 0.9 < emap["speed_rad_s"][j] / spec.motors.rated_speed < 1.2


def test_every_numeric_spec_field_has_a_manifest_key():
    spec = registry.spec("quad_electric")
    fields = [f.name for f in dataclasses.fields(spec)]
    numeric = [n for n in fields if not isinstance(getattr(spec, n), str)]
    assert sorted(numeric) == sorted(describe.SPEC_KEYS)


def test_probabilities_add_up_and_match_the_rates(run_dir, study_modes):
    b, man = table(run_dir, "branches.parquet"), manifest(run_dir)
    assert abs(math.fsum(b.leaf_probability) + man["pruned_probability"] - 1.0) <= 1e-6
    hazard = sum(m.rate_per_h for m in study_modes) * man["mission_time_s"] / 3600.0
    assert b[b.depth == 1].abs_probability.sum() == pytest.approx(-math.expm1(-hazard), rel=1e-9)


def test_rotor_shaft_break_is_severe_and_one_motor_out_is_not(run_dir):
    """A rotor-shaft break unpowers a rotor: the paper calls it catastrophic for a quadrotor
    (section III.C, loss of control). With roll and pitch kept first by the allocator
    (sim_jax.allocation) the quadrotor may hold its attitude for a while on three rotors,
    turning about its thrust (Mueller and D'Andrea 2014), and whether it then turns over or
    sinks to a hard landing is on a knife edge: catastrophic or critical, never less, and it
    always turns past the directional-control limit. One motor out is carried by the cross-shafts."""
    b = table(run_dir, "branches.parquet")
    label = b.fault_path.map(lambda p: p[0].split("@")[0] if len(p) else "")
    shafts, motors = b[label.str.startswith("rshaft")], b[label.str.endswith("no_torque")]
    assert len(shafts) == 2 and len(motors) == 2
    assert shafts.outcome.isin(["critical", "catastrophic"]).all()
    assert (shafts.max_rate > np.radians(30.0)).all()  # it turns: no rotor pair left to hold the heading
    assert (motors.outcome == "minor").all()
    assert (motors.min_rotor_speed_ratio > 0.9).all()  # the cross-shafts drive the rotor on


def test_static_answers_beside_the_dynamic_ones(run_dir, study_modes):
    """The FMECA and the fault tree call a rotor-shaft break catastrophic; flown, it is
    catastrophic or critical (test above): the same mass, in those two classes."""
    sd = table(run_dir, "static_dynamic.parquet").set_index("mode_id")
    assert sorted(sd.index) == sorted(m.mode_id for m in study_modes)
    shafts = sd[sd.label.str.startswith("rshaft")]
    assert (shafts.end_effect == "catastrophic").all()
    assert ((shafts.fraction_critical + shafts.fraction_catastrophic) == 1.0).all()
    assert (sd[sd.label.str.endswith("no_torque")].fraction_catastrophic == 0.0).all()
    fta = json.loads((run_dir / "fta.json").read_text())
    s = table(run_dir, "summary.parquet").set_index("outcome")
    assert s.at["catastrophic", "fta_probability_per_flight"] == fta["probability"]
    # Restricted to the study's modes the tree's top is the two shaft breaks (plus both motors
    # out, ~1e-15): the DET's critical and catastrophic classes up to competing-risk terms ~ lambda t.
    det_p = s.at["critical", "probability_per_flight"] + s.at["catastrophic", "probability_per_flight"]
    assert fta["probability"] == pytest.approx(det_p, rel=1e-5)
    assert {tuple(c["events"]) for c in fta["cut_sets"]} >= {("BE-RSH-1",), ("BE-RSH-3",)}
    assert s.at["catastrophic", "fmeca_probability_per_flight"] == pytest.approx(det_p, rel=1e-12)


def test_report_rebuilds_byte_identically_and_without_warnings(run_dir):
    html = (run_dir / "report.html").read_bytes()
    assert b'class="warn"' not in html  # mass accounting and summary agree with the leaves
    assert main(["report", str(run_dir)]) == 0
    assert (run_dir / "report.html").read_bytes() == html


@pytest.mark.skipif(
    find_browser() is None, reason="chromium not installed (apt-get install -y chromium)"
)
def test_tree_view_of_the_real_run_in_chromium(run_dir):
    leaves = load_run(run_dir).leaves
    folded = TreeDom(rendered_dom(run_dir / "report.html"))
    first = {p[0].split(".")[0] for p in leaves["fault_path"] if len(p)}
    assert len(folded.nodes) == 1 + len(first) + 1 == int(folded.tree["data-visible"])
    dom = TreeDom(rendered_dom(run_dir / "report.html", "search=rshaft&expand=all"))
    shown = [n for n in dom.nodes if n["kind"] == "leaf"]
    expected = leaves_matching(leaves, "rshaft")
    assert len(shown) == len(expected) == 2 and all("rshaft" in n["data-path"] for n in shown)
    for cls in ("critical", "catastrophic"):  # a shaft break ends in one or the other (test above)
        parquet = class_mass(expected, cls)
        assert relative_gap(dom.sums.get(cls, 0.0), parquet) < 1e-12
    assert class_mass(expected, "critical") + class_mass(expected, "catastrophic") > 0


def test_engine_merges_the_simulators_description(tmp_path):
    class Described(FakeSim):
        def describe(self):
            return {"vehicle_params": {"gross_mass_kg": 1.0}, "n_modes": -1}

    s = load_study(Path(__file__).resolve().parent / "data" / "tiny_study.toml")
    s = dataclasses.replace(s, branching=dataclasses.replace(s.branching, max_depth=1))
    out = run_study(s, Described(), [], tmp_path / "run", progress=NoProgress())
    man = manifest(out)
    assert man["vehicle_params"] == {"gross_mass_kg": 1.0}
    assert man["n_modes"] == 0  # the engine's own keys win


@pytest.mark.slow
def test_sensitivity_pass_writes_its_table_and_the_report_shows_it(run_dir):
    """`det sensitivity` on the real run: its table has every column, each boundary row is the
    same boundary for every design number, a flown boundary changes sign across it, and the
    rebuilt report has the section."""
    from det.sensitivity import COLUMNS

    assert main(["sensitivity", str(run_dir)]) == 0
    t = table(run_dir, "sensitivities.parquet")
    assert list(t.columns) == COLUMNS
    per = t.groupby("parameter").size()
    assert per.nunique() <= 1  # every design number has the same boundaries
    crossed = t[(t.reason == "") | t.reason.str.startswith("not continuous")]  # reproduced: m changes sign
    assert np.all(np.sign(crossed.margin_left) != np.sign(crossed.margin_right))
    assert np.all(np.isfinite(t[t.reason == ""].dp_severe_dtheta))
    assert main(["report", str(run_dir)]) == 0
    assert "What buys safety" in (run_dir / "report.html").read_text()
