"""The DET engine end to end on the fake simulator: probabilities, outcomes, resume, sim_error."""

import dataclasses
import io
import json
import math
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from det.engine import run_study
from det.progress import LogProgress, NoProgress
from det.study import StudyError, load_study, parse_study
from fault_catalog.modes import FaultMode
from sim_jax.faults import Component as C
from sim_jax.faults import Effect as E
from tests.fake_sim import FakeSim

TINY = Path(__file__).resolve().parent / "data" / "tiny_study.toml"
MODES = (
    [FaultMode(f"EM-NT-{i + 1}", C.MOTOR, i, E.NO_TORQUE, 2e-4) for i in range(4)]
    + [FaultMode(f"RS-SB-{i + 1}", C.RSHAFT, i, E.SHAFT_BREAK, 1e-5) for i in range(4)]
    + [FaultMode("BAT-CF", C.BATTERY, 0, E.CELL_FAILURE, 3e-5, phases=frozenset({"cruise"}))]
)


def study(**branching):
    s = load_study(TINY)
    return dataclasses.replace(s, branching=dataclasses.replace(s.branching, **branching))


def run(tmp_path, name="run", s=None, sim=None, catalog=MODES, **kw):
    return run_study(
        s or study(), sim or FakeSim(), catalog, tmp_path / name, progress=NoProgress(), **kw
    )


def table(out, name):
    return pq.read_table(out / name).to_pandas()


def test_leaves_plus_pruned_is_one_and_depth1_mass_matches_the_rates(tmp_path):
    out = run(tmp_path, s=study(probability_cutoff=1e-12))
    b, man = table(out, "branches.parquet"), json.loads((out / "manifest.json").read_text())
    assert math.fsum(b.leaf_probability) + man["pruned_probability"] == pytest.approx(
        1.0, abs=1e-12
    )
    assert man["probability_total"] == pytest.approx(1.0, abs=1e-12)
    hazard = (4 * 2e-4 + 4 * 1e-5) * 960 / 3600 + 3e-5 * 780 / 3600  # battery mode only in cruise
    assert b[b.depth == 1].abs_probability.sum() == pytest.approx(-math.expm1(-hazard), rel=1e-10)
    assert b.leaf_probability[0] == pytest.approx(math.exp(-hazard), rel=1e-12)
    assert b.outcome[0] == "none" and b.depth[0] == 0 and not b.is_leaf[0]


def test_depth2_probability_is_parent_times_conditional(tmp_path):
    b = table(run(tmp_path), "branches.parquet")
    path = b.fault_path.map(list)
    (i,) = np.flatnonzero(path.map(lambda p: p == ["motor1.no_torque@7.5", "motor2.no_torque@915"]))
    child = b.iloc[i]
    parent = b[b.branch_id == child.parent_id].iloc[0]
    assert list(parent.fault_path) == ["motor1.no_torque@7.5"]
    # given motor1 failed at 7.5 s: 3 motors + 4 shafts everywhere, the battery mode in cruise;
    # the child's window is the first landing window [900, 930)
    others = (3 * 2e-4 + 4 * 1e-5) / 3600  # [1/s]
    h_a = others * (900 - 7.5) + 3e-5 / 3600 * 780
    expect = 2e-4 / 3600 / others * (math.exp(-h_a) - math.exp(-h_a - others * 30))
    assert child.probability == pytest.approx(expect, rel=1e-12)
    assert child.abs_probability == pytest.approx(
        parent.abs_probability * child.probability, rel=1e-14
    )
    assert parent.abs_probability == pytest.approx(
        2e-4 / 3600 / ((4 * 2e-4 + 4e-5) / 3600) * -math.expm1(-(4 * 2e-4 + 4e-5) * 15 / 3600),
        rel=1e-12,
    )


def test_outcomes_follow_the_faults(tmp_path):
    b = table(run(tmp_path), "branches.parquet")
    shaft = b.fault_path.map(lambda p: any(f.startswith("rshaft") for f in p))
    assert (b.outcome[shaft] == "catastrophic").all() and shaft.sum() > 0
    single_motor = b.fault_path.map(lambda p: len(p) == 1 and "no_torque" in p[0])
    assert (b.outcome[single_motor] == "minor").all()
    two_motors = (b.depth == 2) & b.fault_path.map(lambda p: all("motor" in f for f in p))
    assert (b.outcome[two_motors] == "critical").all() and (
        b.mitigation[two_motors] == "land_now"
    ).all()
    assert not b[(b.depth == 2)].parent_id.isin(b[b.outcome == "catastrophic"].branch_id).any()


def test_summary_per_class(tmp_path):
    out = run(tmp_path)
    b, s = table(out, "branches.parquet"), table(out, "summary.parquet").set_index("outcome")
    for cls in ("minor", "major", "critical", "catastrophic"):
        p = b.leaf_probability[b.outcome == cls].sum()
        assert s.loc[cls, "probability_per_flight"] == pytest.approx(p, rel=1e-12)
        assert s.loc[cls, "probability_per_fh"] == pytest.approx(p / (960 / 3600), rel=1e-12)
    assert (
        s.loc["catastrophic", "target_per_fh"] == 1e-9 and not s.loc["catastrophic", "meets_target"]
    )
    assert s.loc["catastrophic", "top_contributors"][0].startswith("rshaft")


def test_cutoff_mass_is_reported_as_pruned(tmp_path):
    full = table(run(tmp_path, "full", s=study(probability_cutoff=0.0)), "branches.parquet")
    cut = 3e-10
    out = run(tmp_path, "cut", s=study(probability_cutoff=cut))
    b, man = table(out, "branches.parquet"), json.loads((out / "manifest.json").read_text())
    small = full[(full.depth == 2) & (full.abs_probability < cut)]
    assert len(small) > 0 and (b.abs_probability[b.depth > 0] >= cut).all()
    assert len(b) == len(full) - len(small)
    assert man["pruned_probability"] == pytest.approx(small.abs_probability.sum(), rel=1e-9)
    assert (
        table(out, "summary.parquet").set_index("outcome").loc["pruned", "probability_per_flight"]
        == man["pruned_probability"]
    )


def test_resume_after_interrupt_equals_clean_run(tmp_path):
    clean_sim = FakeSim()
    clean = run(tmp_path, "clean", sim=clean_sim)
    with pytest.raises(KeyboardInterrupt):
        run(tmp_path, "resumed", sim=FakeSim(interrupt_on_call=5))
    assert not (tmp_path / "resumed" / "branches.parquet").exists()
    sim = FakeSim()
    out = run(tmp_path, "resumed", sim=sim, resume=True)
    assert sim.calls == clean_sim.calls - 4  # the four committed batches are not flown again
    for name in ("branches.parquet", "events.parquet", "summary.parquet"):
        assert table(out, name).equals(table(clean, name)), name
    assert json.loads((out / "manifest.json").read_text())["resumed"]


def test_resume_refuses_a_changed_study(tmp_path):
    with pytest.raises(KeyboardInterrupt):
        run(tmp_path, sim=FakeSim(interrupt_on_call=3))
    with pytest.raises(ValueError, match="study changed"):
        run(tmp_path, s=study(intervals=3), resume=True)


def test_diverged_branch_is_sim_error_and_the_study_completes(tmp_path):
    out = run(tmp_path, sim=FakeSim(nan_modes={(C.MOTOR, 2, E.NO_TORQUE)}))
    b, man = table(out, "branches.parquet"), json.loads((out / "manifest.json").read_text())
    bad = b.fault_path.map(lambda p: any(f.startswith("motor3.no_torque") for f in p))
    assert (b.outcome[bad] == "sim_error").all() and bad.sum() > 0
    assert (
        man["errored_probability"] == pytest.approx(b.leaf_probability[bad].sum(), rel=1e-12)
        and man["errored_probability"] > 0
    )
    assert (
        man["complete"]
        and table(out, "summary.parquet").set_index("outcome").loc["sim_error", "n_leaves"]
        == bad.sum()
    )


def test_same_seed_same_results_and_batches_of_batch_size(tmp_path):
    sim = FakeSim()
    a, b = run(tmp_path, "a", sim=sim), run(tmp_path, "b")
    for name in ("branches.parquet", "events.parquet", "summary.parquet"):
        assert table(a, name).equals(table(b, name))
    # calls: the root, each depth in batches of batch_size (64) and a last smaller one, the
    # recorded branches; no padding rows (the runner's slots keep the compiled shape)
    n = table(a, "branches.parquet").depth.value_counts().sort_index().tolist()
    batches = [k for d in n[1:] for k in [64] * (d // 64) + [d % 64] * (d % 64 > 0)]
    assert sim.batch_sizes[:-1] == [1, *batches] and 1 <= sim.batch_sizes[-1] <= 64


def test_events_timeseries_and_manifest(tmp_path):
    sim = FakeSim()
    out = run(tmp_path, sim=sim)
    b, ev = table(out, "branches.parquet"), table(out, "events.parquet")
    assert list(ev.branch_id) == list(b.branch_id[1:])
    row = ev.iloc[0]
    assert (row.component, row.effect, row.mode_id, row.time) == (
        "motor1",
        "no_torque",
        "EM-NT-1",
        7.5,
    )
    files = sorted(p.name for p in (out / "timeseries").iterdir())
    assert "nominal.parquet" in files and len(files) == 1 + 4  # nominal + 1 per class present
    man = json.loads((out / "manifest.json").read_text())
    batches = sum(math.ceil(n / 64) for n in man["branches_per_depth"].values())
    assert sim.calls == batches + 1  # one padded rerun records all depths' worst branches
    assert man["n_branches"] == len(b) and man["branch_steps"] == round(man["branch_seconds"] / 0.01)
    assert parse_study((out / "study.toml").read_text(), TINY) == load_study(TINY)
    assert not list(out.glob("**/.*tmp*"))  # no temporary file left behind


def test_unknown_phase_in_phase_intervals_names_key(tmp_path):
    with pytest.raises(
        StudyError, match=r"tiny_study.toml:22: \[branching.phase_intervals.cruise\]"
    ):
        run(tmp_path, sim=FakeSim(phases=FakeSim().phases()[:2]))


def test_log_progress_lines_when_not_a_terminal(tmp_path):
    buf = io.StringIO()
    run_study(
        study(max_depth=1),
        FakeSim(),
        MODES,
        tmp_path / "p",
        progress=LogProgress(every_s=0.0, stream=buf),
    )
    last = buf.getvalue().strip().splitlines()[-1]
    assert (
        last.startswith("det: ") and "branches/s" in last and "85/85" in last
    )  # nominal + 8 modes x 10 windows + the battery in 4 cruise windows


def test_resume_may_change_devices(tmp_path):
    with pytest.raises(KeyboardInterrupt):
        run(tmp_path, sim=FakeSim(interrupt_on_call=3))
    s = load_study(TINY)
    s = dataclasses.replace(s, run=dataclasses.replace(s.run, devices=2))
    sim = FakeSim()
    run(tmp_path, s=s, sim=sim, resume=True)
    assert json.loads((tmp_path / "run" / "manifest.json").read_text())["devices"] == 2


class SaveSpy(FakeSim):
    """FakeSim that keeps every call's save times and checks each second fault's branch
    starts at that fault's onset (the parent saved its state there, not at its end)."""

    def __init__(self):
        super().__init__()
        self.save_times = []

    def run(self, states, t0, faults, save_times, record=None):
        self.save_times.append(np.asarray(save_times))
        onset = np.asarray(faults.onset)
        second = np.asarray(faults.component)[:, 1] != 0
        assert np.array_equal(np.asarray(states["t"])[second], onset[second, 1])
        return super().run(states, t0, faults, save_times, record)


def test_branches_save_their_state_only_where_a_child_can_pass_the_cutoff(tmp_path, monkeypatch):
    """det.engine._save_times: where a window's bound (the parent's probability times the largest
    rate times the window's length) is under the cutoff, no state is saved; the tree is the one
    flown with a save at every window, and a cutoff no second fault passes saves none."""
    import det.engine as engine

    s = study(probability_cutoff=3e-11)
    bounded = SaveSpy()
    out = run(tmp_path, "bounded", s, bounded)
    every = SaveSpy()
    with monkeypatch.context() as mp:
        mp.setattr(engine, "_save_times", lambda ctx, nd, horizon: np.array([w.onset for w in ctx.windows(nd)]))
        ref = run(tmp_path, "every", s, every)
    for name in ("branches.parquet", "events.parquet", "summary.parquet"):
        assert table(out, name).equals(table(ref, name)), name
    b = table(out, "branches.parquet")
    assert (b.depth == 2).sum() > 0  # some second faults kept ...
    saved = lambda sim: sum(int((t < sim.horizon_s).sum()) for t in sim.save_times[1:])  # noqa: E731
    assert 0 < saved(bounded) < saved(every) / 2  # ... where few of the windows could have them
    none = SaveSpy()
    b = table(run(tmp_path, "none", study(probability_cutoff=1e-9), none), "branches.parquet")
    # calls: the root, the depth-1 batches, the recorded branches (the root among them)
    assert b.depth.max() == 1 and [t.shape[1] for t in none.save_times[1:-1]] == [0, 0]


def test_depth_limit_mass_is_counted_as_truncated(tmp_path):
    """At max_depth 1 a surviving depth-1 branch keeps its further faults' mass in its leaf, and
    that mass is reported as truncated: per branch exactly what the same branch hands on to its
    children and pruned mass at max_depth 2 (abs - leaf), and for motor1.no_torque@7.5 the
    closed form 1 - exp(-H) of the 3 other motors, 4 shafts and the cruise battery mode."""
    shallow = run(tmp_path, "d1", s=study(max_depth=1, probability_cutoff=1e-12))
    deep = run(tmp_path, "d2", s=study(max_depth=2, probability_cutoff=1e-12))
    man1 = json.loads((shallow / "manifest.json").read_text())
    b1, b2 = table(shallow, "branches.parquet"), table(deep, "branches.parquet")
    first = b2[(b2.depth == 1) & ~b2.outcome.isin(["catastrophic", "sim_error"])]
    first = first[first.branch_id.isin(b2.parent_id)]  # the ones the deep run branched from
    handed_on = math.fsum(first.abs_probability - first.leaf_probability)
    assert man1["truncated_probability"] == pytest.approx(handed_on, rel=1e-9)
    assert man1["truncated_probability"] > 0.0
    summary = table(shallow, "summary.parquet").set_index("outcome")
    assert summary.at["truncated", "probability_per_flight"] == man1["truncated_probability"]
    # one more fault deep, what is left unflown is a third fault: orders of magnitude smaller
    deep_cut = json.loads((deep / "manifest.json").read_text())["truncated_probability"]
    assert 0.0 < deep_cut < 1e-2 * man1["truncated_probability"]
    (i,) = np.flatnonzero(b1.fault_path.map(list).map(lambda p: p == ["motor1.no_torque@7.5"]))
    others = (3 * 2e-4 + 4 * 1e-5) / 3600  # [1/s]
    h = others * (960 - 7.5) + 3e-5 / 3600 * 780
    one = b1.iloc[i]
    assert one.outcome in ("minor", "major", "critical") and one.leaf_probability == one.abs_probability
    row = b2[b2.fault_path.map(list).map(lambda p: p == ["motor1.no_torque@7.5"]) & (b2.depth == 1)]
    parent = row[row.branch_id.isin(b2.parent_id)].iloc[0]
    assert parent.abs_probability - parent.leaf_probability == pytest.approx(one.abs_probability * -math.expm1(-h),
                                                                             rel=1e-9)


class LostWithoutFault(FakeSim):
    """A vehicle that loses control on its own (every branch rolls past 90 deg): a design variant
    whose nominal flight cannot fly the mission."""

    def run(self, states, t0, faults, save_times, record=None):
        r = super().run(states, t0, faults, save_times, record)
        r.metrics["max_attitude"][:] = 1.6
        return r


def test_a_vehicle_that_cannot_fly_the_mission_without_a_fault_builds_no_tree(tmp_path):
    """Its no-fault flight would be 'none' by definition, and every fault's outcome would be
    measured against a crash: the study stops after the nominal flight and says why."""
    from det.engine import NominalFlightError

    with pytest.raises(NominalFlightError, match=r"nominal flight \(no fault\).*ends catastrophic \(max_attitude"):
        run(tmp_path, sim=LostWithoutFault())
    assert not (tmp_path / "run" / "summary.parquet").exists()
