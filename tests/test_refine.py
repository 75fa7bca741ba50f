"""Discretisation bound and adaptive refinement (det.refine), on the fake simulator whose
rotor-shaft break is decided by the height it happens at (take-off and landing)."""

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from det.engine import run_study
from det.outcomes import Outcome
from det.progress import NoProgress
from det.refine import grid_bound
from det.simulator import Phase
from det.study import StudyError, load_study, parse_study
from det.tree import hazard, mission_grid, plan_children, split_child
from det.uncertainty import leaf_probabilities, load_tree
from fault_catalog.modes import FaultMode
from reports import sections
from reports.run_folder import load_run
from sim_jax.faults import Component as C
from sim_jax.faults import Effect as E
from tests.fake_sim import FALL_ACCEL, HEIGHT_PHASES, FakeSim

TINY = Path(__file__).resolve().parent / "data" / "tiny_study.toml"
TL = frozenset({"takeoff", "landing"})
RS, EM = 1e-5, 2e-4  # [1/h] rotor-shaft break, motor no_torque
MODES = [FaultMode(f"RS-SB-{i + 1}", C.RSHAFT, i, E.SHAFT_BREAK, RS, phases=TL) for i in (0, 1)] + [
    FaultMode("EM-NT-1", C.MOTOR, 0, E.NO_TORQUE, EM, phases=TL)
]
# classes of a rotor-shaft break by onset [s] (fake_sim: touchdown sqrt(2 a h) against the 2 and
# 3 m/s limits, i.e. 4 m and 9 m): take-off climbs 1 m/s from 0 m, landing sinks 0.5 m/s from 30 m
BANDS = {
    "minor": [(0.0, 4.0), (952.0, 960.0)],
    "critical": [(4.0, 9.0), (942.0, 952.0)],
    "catastrophic": [(9.0, 30.0), (900.0, 942.0)],
}
LAMBDA = (2 * RS + EM) / 3600  # [1/s] summed rate in take-off and landing


def exposed(t: float) -> float:
    """Take-off and landing seconds flown before mission time ``t`` [s]."""
    return min(t, 30.0) + min(max(t - 900.0, 0.0), 60.0)


def exact(cls: str, bands: dict = BANDS) -> float:
    """P(class) per flight with the fault at its exact time: shaft breaks in the class's bands
    of onsets [s], plus every motor failure for minor."""
    def mass(a: float, b: float) -> float:
        return math.exp(-LAMBDA * exposed(a)) - math.exp(-LAMBDA * exposed(b))

    p = sum(2 * RS / 3600 / LAMBDA * mass(a, b) for a, b in bands.get(cls, []))
    return p + (EM / 3600 / LAMBDA * (mass(0, 30) + mass(900, 960)) if cls == "minor" else 0.0)


def study(n: int, **branching):
    s = load_study(TINY)
    b = dataclasses.replace(
        s.branching,
        intervals=1,
        phase_intervals={"takeoff": n, "landing": n},
        max_depth=1,
        **branching,
    )
    return dataclasses.replace(s, branching=b, run=dataclasses.replace(s.run, batch_size=256))


def run(tmp_path, name, s, sim=None, **kw):
    sim = sim or FakeSim(phases=HEIGHT_PHASES, fall_accel=FALL_ACCEL)
    out = run_study(s, sim, MODES, tmp_path / name, progress=NoProgress(), **kw)
    summary = pq.read_table(out / "summary.parquet").to_pandas().set_index("outcome")
    return out, summary, json.loads((out / "manifest.json").read_text())


def test_thirds_of_a_window_sum_to_it_keep_its_onset_and_follow_the_onset_rule():
    grid = mission_grid([Phase("takeoff", 0.0, 30.0), Phase("cruise", 30.0, 90.0)], 2, {}, 0.3)
    modes = [
        FaultMode("A", C.MOTOR, 0, E.NO_TORQUE, 3e-2),
        FaultMode("B", C.MOTOR, 1, E.NO_TORQUE, 1e-2),
    ]
    plan = plan_children(grid, modes, 1.0, 0.0)
    hz = hazard(grid, modes)
    child = plan.children[5]  # mode B in [30, 60), onset 39
    left, mid, right = split_child(hz, child, 0.3)
    assert left.probability + mid.probability + right.probability == pytest.approx(child.probability, rel=1e-13)
    assert (left.window.a, left.window.b, mid.window.b, right.window.b) == pytest.approx((30.0, 36.0, 46.0, 60.0))
    assert mid.window.onset == child.window.onset == pytest.approx(39.0)  # 0.3 of [36, 46)
    assert left.window.onset == pytest.approx(31.8) and right.window.onset == pytest.approx(50.2)
    lam = (3e-2 + 1e-2) / 3600  # both modes everywhere: B's share of the hazard in [46, 60)
    assert right.probability == pytest.approx(
        0.25 * (math.exp(-lam * 46) - math.exp(-lam * 60)), rel=1e-12
    )
    first, _, _ = split_child(hz, left, 0.3)
    assert first.splits == 2 and first.window.b == pytest.approx(31.2) and first.index == child.index


def test_bound_is_the_mass_of_windows_next_to_another_class():
    # one parent, mode 0 in four touching windows (minor, minor, catastrophic, catastrophic),
    # mode 1 critical in one window next to them; a fifth mode-0 window after a gap
    a = np.array([0.0, 1.0, 2.0, 3.0, 1.0, 5.0])
    mass = np.array([1.0, 2.0, 4.0, 8.0, 16.0, 32.0])
    o = np.array([1, 1, 4, 4, 3, 1])
    bound, flagged = grid_bound(np.zeros(6), np.array([0, 0, 0, 0, 1, 0]), a, a + 1, o, mass)
    assert flagged.tolist() == [False, True, True, False, False, False]
    assert bound[int(Outcome.MINOR)] == bound[int(Outcome.CATASTROPHIC)] == 6.0
    assert bound[int(Outcome.CRITICAL)] == 0.0


def test_bound_covers_the_exact_class_probabilities(tmp_path):
    _, summary, man = run(tmp_path, "coarse", study(8, probability_cutoff=0.0))
    for cls in BANDS:
        p, bound = summary.loc[cls, ["probability_per_flight", "discretisation_bound"]]
        assert abs(p - exact(cls)) <= bound, cls
    assert summary.loc["catastrophic", "discretisation_bound"] > 0  # the grid does matter here
    assert man["discretisation_bound"]["critical"] == summary.at["critical", "discretisation_bound"]
    # the limit of any such bound: 4 windows per phase put no onset in the 4-9 m band
    _, summary, _ = run(tmp_path, "coarser", study(4, probability_cutoff=0.0))
    assert summary.loc["critical", ["probability_per_flight", "discretisation_bound"]].sum() == 0


def test_refined_run_gives_the_fine_grid_answer_with_fewer_branches(tmp_path):
    tol = 0.25
    _, fine, fine_man = run(tmp_path, "fine", study(128, probability_cutoff=0.0))
    sim = FakeSim(phases=HEIGHT_PHASES, fall_accel=FALL_ACCEL)
    out, ref, man = run(
        tmp_path,
        "refined",
        study(2, probability_cutoff=0.0, refine=True, refine_tolerance=tol, refine_max_splits=6),
        sim=sim,
    )
    recorded = len(list((out / "timeseries").glob("*.parquet")))  # the worst ones, flown again
    assert sum(sim.batch_sizes) == man["n_flown"] + recorded
    print(f"branches flown: refined {man['n_flown']}, uniform fine {fine_man['n_flown']}")
    assert man["n_flown"] < fine_man["n_flown"] / 3
    for cls in BANDS:
        p = ref.loc[cls, "probability_per_flight"]
        assert abs(p - fine.loc[cls, "probability_per_flight"]) <= tol * p, cls
        assert abs(p - exact(cls)) <= ref.loc[cls, "discretisation_bound"], cls
        assert ref.loc[cls, "discretisation_bound"] <= tol * p, cls
    b = pq.read_table(out / "branches.parquet").to_pandas()
    total = math.fsum(b.leaf_probability) + man["pruned_probability"]
    assert total == pytest.approx(1.0, abs=1e-14)
    motor = b.fault_path.map(lambda p: p[0].startswith("motor1") if len(p) else False)
    assert motor.sum() == 12  # a mode whose class never changes is probed once, not refined
    assert man["refine"]["probed"] == 4
    # every middle third keeps the flight of the window it splits (max_depth 1: no children)
    assert man["refine"]["reused"] == man["refine"]["replaced"] > 0
    assert man["n_flown"] + man["refine"]["reused"] == man["n_branches"] + man["refine"]["replaced"]
    assert man["refine"]["replaced"] > 0 and man["n_branches"] == len(b)
    assert man["refine"]["stopped_by"] == {"1": "refine_tolerance reached"}
    # the refined windows of each mode still tile take-off and landing exactly
    ev = pq.read_table(out / "events.parquet").to_pandas()
    for _, g in ev.groupby("mode_id"):
        g = g.sort_values("window_start")
        assert np.sum(g.window_end - g.window_start) == pytest.approx(90.0, rel=1e-14)
        gaps = g.window_start.to_numpy()[1:] != g.window_end.to_numpy()[:-1]
        assert gaps.sum() == 1  # only between take-off and landing
    html = sections.headline(load_run(out))[2]
    assert f"{ref.at['critical', 'discretisation_bound']:.3e}" in html
    assert f"refined: {man['refine']['replaced']} windows split in three" in html
    # rate uncertainty rebuilds every refined branch's probability from the run folder
    leaf, pruned, _ = leaf_probabilities(load_tree(out), np.zeros((1, 3)))
    assert leaf[:, 0] == pytest.approx(b.sort_values("branch_id").leaf_probability, rel=1e-12)


# a hop in the take-off: hover at 2 m, up to 20 m between 3 and 7 s, back down; landing at 2 m.
# Its one take-off onset (15 s) and the landing's (930 s) see 2 m: minor, like every neighbour.
HOP = ((0.0, 2.0), (3.0, 2.0), (4.0, 20.0), (6.0, 20.0), (7.0, 2.0), (30.0, 2.0), (120.0, 300.0),
       (800.0, 300.0), (900.0, 2.0), (960.0, 2.0))
HOP_BANDS = {  # onsets [s] by class: above 9 m catastrophic, 4-9 m critical (ramps of 18 m/s)
    "minor": [(0.0, 3 + 2 / 18), (6 + 16 / 18, 30.0), (900.0, 960.0)],
    "critical": [(3 + 2 / 18, 3 + 7 / 18), (6 + 11 / 18, 6 + 16 / 18)],
    "catastrophic": [(3 + 7 / 18, 6 + 11 / 18)],
}


def test_a_probe_finds_a_worse_class_inside_a_window_whose_neighbours_agree(tmp_path):
    """A shaft break is catastrophic for 3.2 s inside the take-off's one window, which ends minor
    like its onset: the bound cannot see it (0 catastrophic, bound 0). Probing splits every
    window that could hide a worse class, the piece with its onset at 5 s sees the hop, and
    refinement brackets the exact class probabilities."""
    sim = lambda: FakeSim(phases=HEIGHT_PHASES, fall_accel=FALL_ACCEL, altitude=HOP)
    kw = dict(probability_cutoff=0.0, refine=True, refine_tolerance=0.05, refine_max_splits=8)
    _, blind, man = run(tmp_path, "blind", study(1, refine_probe=False, **kw), sim=sim())
    assert blind.at["catastrophic", "probability_per_flight"] == 0.0 < exact("catastrophic", HOP_BANDS)
    assert blind["discretisation_bound"].sum() == 0 and man["refine"]["probed"] == 0
    out, summary, man = run(tmp_path, "probed", study(1, **kw), sim=sim())
    assert man["refine"]["probed"] == 6  # every window of three modes in two phases: all minor
    for cls in HOP_BANDS:
        p, bound = summary.loc[cls, ["probability_per_flight", "discretisation_bound"]]
        assert abs(p - exact(cls, HOP_BANDS)) <= bound, cls
    p, bound = summary.loc["catastrophic", ["probability_per_flight", "discretisation_bound"]]
    assert p > 0.9 * exact("catastrophic", HOP_BANDS) and bound <= 0.05 * p
    b = pq.read_table(out / "branches.parquet").to_pandas()
    assert math.fsum(b.leaf_probability) == pytest.approx(1.0, abs=1e-14)


def test_refined_depth2_resume_equals_a_clean_run(tmp_path):
    s = study(2, probability_cutoff=0.0, refine=True, refine_tolerance=1e-6, refine_max_splits=3)
    s = dataclasses.replace(s, branching=dataclasses.replace(s.branching, max_depth=2))
    height = dict(phases=HEIGHT_PHASES, fall_accel=FALL_ACCEL)
    clean_sim = FakeSim(**height)
    clean, _, man = run(tmp_path, "clean", s, sim=clean_sim)
    assert man["refine"]["rounds_per_depth"]["2"] > 0  # depth 2 refined too (motor, then shaft)
    assert man["refine"]["stopped_by"]["2"] == "refine_max_splits reached"  # 1e-6 is out of reach
    with pytest.raises(KeyboardInterrupt):
        run(tmp_path, "resumed", s, sim=FakeSim(interrupt_on_call=4, **height))
    sim = FakeSim(**height)
    out, _, _ = run(tmp_path, "resumed", s, sim=sim, resume=True)
    assert sim.calls == clean_sim.calls - 3
    for name in ("branches.parquet", "events.parquet", "summary.parquet"):
        a, b = (pq.read_table(d / name).to_pandas() for d in (out, clean))
        assert a.equals(b), name


@pytest.mark.parametrize(
    "line, key",
    [
        ("refine = 1", "branching.refine"),
        ("refine_tolerance = 0.0", "branching.refine_tolerance"),
        ("refine_max_splits = 0", "branching.refine_max_splits"),
    ],
)
def test_bad_refine_settings_name_the_file_line_and_key(line, key):
    text = TINY.read_text().replace("max_depth = 2", f"max_depth = 2\n{line}")
    with pytest.raises(StudyError) as err:
        parse_study(text, TINY)
    assert err.value.key == key and err.value.line == 19
    assert str(err.value).startswith(f"{TINY}:19: [{key}]")


@pytest.mark.slow
def test_refined_takeoff_on_the_real_quadrotor_matches_the_fine_grid(leg2, tmp_path):
    """quad_electric on ndarc:leg2, a rotor-shaft break in the 35 s vertical take-off: the higher
    it breaks, the harder the touchdown (divert, then gear limit, then crash). Pieces restarted
    from earlier states of the nominal flight end exactly like the uniform grid's branches with
    the same onsets (4 windows split twice in three: the 36-window grid's) (measured: 5 min on 2 shared cores, most of it the nominal flights)."""
    takeoff = frozenset({"takeoff"})
    modes = [FaultMode("RS-SB-1", C.RSHAFT, 0, E.SHAFT_BREAK, 1e-5, phases=takeoff)]

    def fly(name, n, **refine):
        s = study(n, probability_cutoff=0.0, **refine)
        s = dataclasses.replace(
            s,
            branching=dataclasses.replace(s.branching, phase_intervals={"takeoff": n}),
            run=dataclasses.replace(s.run, batch_size=8, record_worst=0),
        )
        out = run_study(s, leg2, modes, tmp_path / name, progress=NoProgress())
        b = pq.read_table(out / "branches.parquet").to_pandas()
        man = json.loads((out / "manifest.json").read_text())
        return b[b.depth == 1].sort_values("t_branch"), man

    fine, fine_man = fly("fine", 36)
    ref, man = fly("refined", 4, refine=True, refine_tolerance=0.05, refine_max_splits=2)
    severity = fine.outcome.map({o.name.lower(): int(o) for o in Outcome}).to_numpy()
    assert np.all(np.diff(severity) >= 0) and len(set(severity)) == 3  # height decides
    assert man["n_branches"] < fine_man["n_branches"] and man["refine"]["replaced"] > 0
    f, r = (d.set_index(d.t_branch.round(9)) for d in (fine, ref))
    common = r.index.intersection(f.index)  # thirds of thirds: the fine grid's windows
    assert len(common) >= 5 and (f.loc[common].outcome == r.loc[common].outcome).all()
    assert np.allclose(f.loc[common].touchdown_speed, r.loc[common].touchdown_speed, rtol=1e-6)
    for cls in ("major", "critical", "catastrophic"):
        p_fine, p_ref = (d.leaf_probability[d.outcome == cls].sum() for d in (fine, ref))
        assert p_ref == pytest.approx(p_fine, rel=0.05), cls
        bound = man["discretisation_bound"][cls]
        assert bound == pytest.approx(fine_man["discretisation_bound"][cls], rel=1e-9), cls


def test_pieces_below_the_cutoff_are_pruned_and_still_accounted_for(tmp_path):
    s = study(2, probability_cutoff=2e-9, refine=True, refine_tolerance=0.01, refine_max_splits=6)
    out, summary, man = run(tmp_path, "cut", s)
    b = pq.read_table(out / "branches.parquet").to_pandas()
    assert (b.abs_probability[b.depth > 0] >= 2e-9).all() and man["pruned_probability"] > 0
    total = math.fsum(b.leaf_probability) + man["pruned_probability"]
    assert total == pytest.approx(1.0, abs=1e-14)
    _, pruned, _ = leaf_probabilities(load_tree(out), np.zeros((1, 3)))
    assert pruned[0] == pytest.approx(man["pruned_probability"], rel=1e-9)
    assert summary.at["pruned", "probability_per_flight"] == man["pruned_probability"]


def test_refined_pieces_keep_the_parents_hazard_multipliers(tmp_path):
    """A hot motor (winding Arrhenius mode, 380 K against its 350 K reference) competes with the
    shaft breaks: the pieces are planned with its multiplier, the leaves still sum to one, and
    the rate re-weighting of det.uncertainty rebuilds every refined probability."""
    from fault_catalog.hazard import Hazard
    from sim_jax import hazard as hz

    winding = Hazard(hz.Model.ARRHENIUS, hz.Driver.WINDING_TEMP, 1.0, 350.0)
    modes = MODES[:2] + [dataclasses.replace(MODES[2], hazard=winding)]
    from det.tree import hazard_channels

    sim = FakeSim(phases=HEIGHT_PHASES, fall_accel=FALL_ACCEL, hazard_channels=hazard_channels(modes),
                  drive_temp=(380.0, 400.0))
    s = study(2, refine=True, refine_tolerance=0.05, refine_max_splits=4)
    out = run_study(s, sim, modes, tmp_path / "hot", progress=NoProgress())
    man = json.loads((out / "manifest.json").read_text())
    b = pq.read_table(out / "branches.parquet").to_pandas().sort_values("branch_id")
    assert man["n_flown"] > man["n_branches"]  # windows were split
    assert man["refine"]["reused"] == 0  # the hot motor's multipliers need the middle thirds' own flights
    g = math.exp(1.0 / hz.BOLTZMANN_EV * (1.0 / 350.0 - 1.0 / 380.0))
    exp = pq.read_table(out / "exposure.parquet").to_pandas()
    assert np.allclose(np.stack(exp.hazard_multiplier[exp.branch_id == 0]), g, rtol=1e-9)
    assert math.fsum(b.leaf_probability) + man["pruned_probability"] == pytest.approx(1.0, abs=1e-12)
    leaf, _, _ = leaf_probabilities(load_tree(out), np.zeros((1, 3)))
    assert leaf[:, 0] == pytest.approx(b.leaf_probability, rel=1e-12)


def test_refinement_with_sampled_parameters_refines_each_samples_tree(tmp_path):
    """Refinement in a hybrid DET: four wind samples (Latin hypercube of U(0, 10) m/s, two of them
    at or above the fake simulator's 5 m/s, where its motor loss turns catastrophic), each with
    its own tree of height-decided shaft breaks. The pieces fly their parent's sample, every
    sample's refined windows still tile take-off and landing, the leaves sum to one, and the mean
    class probabilities converge to the exact ones (half the motor losses moved from minor to
    catastrophic) within their bound."""
    from tests.fake_sim import WindFakeSim

    tol = 0.02  # tight enough to find the critical band (4-9 m), narrower than a coarse window
    s = study(2, probability_cutoff=0.0, refine=True, refine_tolerance=tol, refine_max_splits=6)
    text = TINY.read_text() + '\n[uncertainty.parameters]\nsamples = 4\nwind_speed_mps = {dist = "uniform", low = 0, high = 10}\n'
    s = dataclasses.replace(s, uncertainty=parse_study(text, tmp_path / "s.toml").uncertainty)
    out, summary, man = run(tmp_path, "sampled", s, sim=WindFakeSim(phases=HEIGHT_PHASES, fall_accel=FALL_ACCEL))
    b = pq.read_table(out / "branches.parquet").to_pandas().set_index("branch_id")
    assert man["refine"]["replaced"] > 0
    roots = b[b.depth == 0]
    assert sorted(roots["sample"]) == [0, 1, 2, 3]
    kids = b[b.depth == 1]
    assert (kids["sample"].to_numpy() == roots.loc[kids.parent_id, "sample"].to_numpy()).all()
    assert math.fsum(b.leaf_probability) + man["pruned_probability"] == pytest.approx(1.0, abs=1e-14)
    ev = pq.read_table(out / "events.parquet").to_pandas()
    ev = ev.merge(b[["sample"]], left_on="branch_id", right_index=True)
    for _, g in ev.groupby(["sample", "mode_id"]):
        assert np.sum(g.window_end - g.window_start) == pytest.approx(90.0, rel=1e-14)
    lam = LAMBDA
    motor = EM / 3600 / lam * (
        math.exp(-lam * exposed(0.0)) - math.exp(-lam * exposed(960.0)))  # every motor loss
    moved = {"minor": -0.5 * motor, "catastrophic": 0.5 * motor, "critical": 0.0}
    for cls in BANDS:
        p, bound = summary.loc[cls, ["probability_per_flight", "discretisation_bound"]]
        assert abs(p - (exact(cls) + moved[cls])) <= bound, cls
    # the wind changes nothing of a shaft break: each sample's tree refines as the unsampled one
    _, plain, plain_man = run(tmp_path, "plain", dataclasses.replace(s, uncertainty=study(2).uncertainty))
    assert summary.at["critical", "probability_per_flight"] == pytest.approx(
        plain.at["critical", "probability_per_flight"], rel=1e-12)
    # probes are measured against the whole tree's classes: the windy samples' catastrophic
    # motor losses leave fewer shaft-break windows that could hide it
    assert man["n_flown"] < 4 * plain_man["n_flown"], (man["n_flown"], plain_man["n_flown"])
