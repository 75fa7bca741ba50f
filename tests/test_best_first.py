"""Best-first branching to a resolution (det.best_first) against an exact reference.

Only the four motors' no_torque modes fly, on the fake simulator (tests.fake_sim), where the
class is set by how many motors are lost: none (0), minor (1), critical (2 or more: land now).
The exact class probabilities are binomial: each motor fails within the mission with
p = 1 - exp(-lambda T), independently. Every branch flies to the mission's end or beyond, so
that is the DET's model too, up to where in its window each fault is flown (the mid-point):
the chance of a further fault after it is exp(-k lambda (T - t)) at the mid-point instead of
its average over the window, a second-order difference below DISCRETISATION here.
"""

import dataclasses
import json
import math
from pathlib import Path

import pytest
from scipy.stats import binom

from det import best_first
from tests.fake_sim import FakeSim
from tests.test_engine import C, E, FaultMode, run, study, table

RATE = 2e-4  # [1/h] each motor's no_torque
MOTORS = [FaultMode(f"EM-NT-{i + 1}", C.MOTOR, i, E.NO_TORQUE, RATE) for i in range(4)]
T = 960.0  # [s] the fake mission
# the mid-point's error, per fault flown: with c <= 4 lambda the rate of a further fault and the
# fault's time t spread over a window of D (<= 390 s) with density ~ exp(-4 lambda t),
# |E exp(-c (T - t)) - its value at the mid-point| <= c^2 D^2 / 24 + 4 lambda c D^2 / 12
# <= (4 lambda D)^2 / 8; times the probability of any fault (4 lambda T): 2e-13, where the
# difference flown is 1.3e-14 (minor over, critical under)
DISCRETISATION = (4 * RATE / 3600 * 390.0) ** 2 / 8 * 4 * RATE * T / 3600


def exact() -> dict[str, float]:
    p = -math.expm1(-RATE * T / 3600)
    return {"none": binom.pmf(0, 4, p), "minor": binom.pmf(1, 4, p), "critical": binom.sf(1, 4, p)}


def resolved(tmp_path, name, **branching):
    s = study(max_depth=4, probability_cutoff=1e-18, **branching)
    out = run(tmp_path, name, s=s, sim=FakeSim(k=4), catalog=MOTORS)
    return out, table(out, "branches.parquet"), json.loads((out / "manifest.json").read_text())


def unresolved(man: dict) -> float:
    return man["pruned_probability"] + man["truncated_probability"] + man["errored_probability"]


def test_flown_plus_unresolved_brackets_the_binomial_and_narrows(tmp_path):
    ref, widths = exact(), []
    for target in (1e-8, 1e-10, 1e-12):
        _, b, man = resolved(tmp_path, f"to{target:g}", resolve_to=target)
        assert man["resolve"]["stopped_by"] == best_first.REACHED
        left = unresolved(man)
        assert left <= target and left == pytest.approx(man["resolve"]["unresolved_probability"], rel=1e-12)
        for cls, p in ref.items():
            flown = math.fsum(b.leaf_probability[b.outcome == cls])
            assert flown - DISCRETISATION <= p <= flown + left + DISCRETISATION, (target, cls)
        widths.append(left)
    assert widths[0] > widths[1] > widths[2]


def test_best_first_leaves_no_more_unresolved_mass_than_the_cutoff_plan(tmp_path):
    """The cutoff plan's branches at 1e-12 are the most probable ones of the tree; best-first,
    stopped by max_branches after as many, leaves as little (to rounding) and says why it stopped."""
    out = run(tmp_path, "cut", s=study(max_depth=4, probability_cutoff=1e-12), sim=FakeSim(k=4), catalog=MOTORS)
    cut = json.loads((out / "manifest.json").read_text())
    n = cut["n_flown"]
    _, b, man = resolved(tmp_path, "bf", resolve_to=1e-30, max_branches=n)
    assert man["n_flown"] == n and man["resolve"]["stopped_by"] == best_first.MAX_BRANCHES
    assert man["resolve"]["queued_branches"] > 0
    assert unresolved(man) <= unresolved(cut) * (1 + 1e-9)
    assert math.fsum(b.leaf_probability) + man["pruned_probability"] == pytest.approx(1.0, abs=1e-12)


def test_a_resumed_best_first_study_replays_its_rounds(tmp_path):
    s = dataclasses.replace(study(max_depth=4, probability_cutoff=1e-18, resolve_to=1e-12),
                            run=dataclasses.replace(study().run, slots=16))
    clean_sim = FakeSim(k=4)
    clean = run(tmp_path, "clean", s=s, sim=clean_sim, catalog=MOTORS)
    with pytest.raises(KeyboardInterrupt):
        run(tmp_path, "resumed", s=s, sim=FakeSim(k=4, interrupt_on_call=6), catalog=MOTORS)
    sim = FakeSim(k=4)
    out = run(tmp_path, "resumed", s=s, sim=sim, catalog=MOTORS, resume=True)
    assert sim.calls == clean_sim.calls - 5
    for name in ("branches.parquet", "summary.parquet"):
        assert table(out, name).equals(table(clean, name)), name
    assert json.loads((clean / "manifest.json").read_text())["resolve"]["rounds"] > 2


def test_stop_reasons():
    assert best_first.stop_reason(1e-9, 1e-12, 1e-8, 10, 100, 0.0, None) == best_first.REACHED
    assert best_first.stop_reason(1e-7, 2e-8, 1e-8, 10, 100, 0.0, None) is None  # flying still lowers it
    assert best_first.stop_reason(0.0, 2e-8, 1e-8, 10, 100, 0.0, None) == best_first.UNREACHABLE
    assert best_first.stop_reason(1e-7, 0.0, 1e-8, 100, 100, 0.0, None) == best_first.MAX_BRANCHES
    assert best_first.stop_reason(1e-7, 0.0, 1e-8, 10, 100, 5.0, 4.0) == best_first.BUDGET
    assert best_first.stop_reason(1e-7, 0.0, 1e-8, 10, 100, 5.0, None) is None


def test_best_first_with_hazards_parameter_samples_and_rate_samples(tmp_path):
    """Load-dependent motor rates (a no_torque heats the others: det.tree.hazard), three sampled
    winds (one DET each) and rate samples all run best-first: every sample's tree sums to one,
    and the rate samples' pruned mass at the catalog's rates is the manifest's, queued children
    included."""
    from det.uncertainty import leaf_probabilities, load_tree
    from fault_catalog.hazard import Hazard
    from sim_jax import hazard as hz
    from det.tree import hazard_channels
    from tests.fake_sim import WindFakeSim
    from tests.test_hdet import sampled

    winding = Hazard(hz.Model.ARRHENIUS, hz.Driver.WINDING_TEMP, 1.0, 350.0)
    modes = [dataclasses.replace(m, hazard=winding) for m in MOTORS]
    s = sampled('samples = 3\nwind_speed_mps = {dist = "uniform", low = 0, high = 10}', tmp_path / "s.toml",
                max_depth=3, probability_cutoff=1e-18, resolve_to=1e-11)
    s = dataclasses.replace(s, uncertainty=dataclasses.replace(s.uncertainty, rate_samples=20))
    sim = WindFakeSim(hazard_channels=hazard_channels(modes))
    out = run(tmp_path, "mixed", s=s, sim=sim, catalog=modes)
    man = json.loads((out / "manifest.json").read_text())
    assert man["resolve"]["stopped_by"] == best_first.REACHED and unresolved(man) <= 1e-11
    assert man["resolve"]["queued_probability"] > 1e-14  # the queue's mass matters below
    smp = table(out, "samples.parquet")
    per_class = smp[[c for c in smp.columns if c.startswith("p_")]].sum(axis=1)
    assert per_class.to_numpy() == pytest.approx(1.0, abs=1e-12)
    tree = load_tree(out)
    leaf, pruned, _ = leaf_probabilities(tree, tree.sigma[None, :] * 0.0)
    # (the re-weighting takes the pruned mass as windows minus children: ~1e-3 less ~1e-3, to 1e-17)
    assert pruned[0] == pytest.approx(man["pruned_probability"], abs=1e-17)
    assert (out / "uncertainty.parquet").exists()


def test_the_planned_work_of_a_best_first_study_is_capped_by_max_branches():
    from det import workload

    plain = workload.planned(study(max_depth=4, probability_cutoff=1e-18), FakeSim(k=4), MOTORS)
    capped = workload.planned(study(max_depth=4, probability_cutoff=1e-18, resolve_to=1e-12, max_branches=100),
                              FakeSim(k=4), MOTORS)
    assert plain.total > 300 and capped.branches[0] == plain.branches[0]
    assert 90 <= capped.total <= 100  # max_branches counts depth 1 too
    assert capped.branch_steps < plain.branch_steps


def test_det_run_says_how_best_first_ended(tmp_path, monkeypatch, det_cli_env, capsys):
    """`det run` (on the fake simulator) prints why best-first stopped and what it left."""
    import det.runner
    from uam_det import cli
    from tests.fake_det import SlowFakeSim

    monkeypatch.setenv("FAKE_DET_DELAY_S", "0")
    monkeypatch.setattr(det.runner, "JaxSimulator", SlowFakeSim)
    text = (Path(__file__).parent / "data" / "crash_study.toml").read_text()
    study_file = tmp_path / "bf.toml"
    study_file.write_text(text.replace("probability_cutoff = 1e-13", "probability_cutoff = 1e-16\nresolve_to = 1e-9"))
    assert cli.main(["run", str(study_file), "--out", str(tmp_path / "out"), "--no-report"]) == 0
    out = capsys.readouterr().out
    man = json.loads((tmp_path / "out" / "manifest.json").read_text())
    line = next(x for x in out.splitlines() if x.startswith("best-first to 1e-09 per flight"))
    assert man["resolve"]["stopped_by"] in line and f"{man['n_flown']:,} flown" in line
