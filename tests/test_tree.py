"""Branch planning: probabilities of first and later faults from rates and exposure."""

import math

import pytest

from det.simulator import Phase
from det.tree import eligible, mission_grid, plan_children, windows_after
from fault_catalog.modes import FaultMode
from sim_jax.faults import Component as C
from sim_jax.faults import Effect as E

PHASES = [Phase("takeoff", 0.0, 30.0), Phase("cruise", 30.0, 630.0), Phase("landing", 630.0, 660.0)]
T_H = 660.0 / 3600.0  # mission [h]


def mode(i, rate, comp=C.MOTOR, eff=E.NO_TORQUE, phases=None):
    return FaultMode(f"M{i}", comp, i, eff, rate, phases=phases)


def test_one_mode_total_and_per_interval_split():
    lam = 3e-3  # [1/h]
    grid = mission_grid(PHASES, 3, {"cruise": 5}, 0.5)
    assert len(grid) == 3 + 5 + 3
    plan = plan_children(grid, [mode(0, lam)], 1.0, 0.0)
    total = math.fsum(c.probability for c in plan.children)
    assert total == pytest.approx(-math.expm1(-lam * T_H), rel=1e-12)
    assert plan.leaf == pytest.approx(math.exp(-lam * T_H), rel=1e-14)
    for c in plan.children:  # exp(-lam a) - exp(-lam b) per interval
        a, b = c.window.a / 3600, c.window.b / 3600
        assert c.probability == pytest.approx(math.exp(-lam * a) - math.exp(-lam * b), rel=1e-12)
        assert c.window.onset == pytest.approx(0.5 * (c.window.a + c.window.b))
    assert total + plan.leaf == pytest.approx(1.0, abs=1e-15)


def test_tiny_rates_keep_relative_precision():
    """1e-9/h over a 10 s window: 1 - exp(-x) computed naively would lose most digits."""
    grid = mission_grid([Phase("hover", 0.0, 10.0)], 1, {}, 0.5)
    (c,) = plan_children(grid, [mode(0, 1e-9)], 1.0, 0.0).children
    x = 1e-9 * 10 / 3600
    assert c.probability == pytest.approx(x - x * x / 2, rel=1e-13)


def test_phase_dependent_rates_integrate_piecewise():
    a_cruise = mode(0, 2e-2, phases=frozenset({"cruise"}))
    b_all = mode(1, 5e-3)
    grid = mission_grid(PHASES, 2, {}, 0.5)
    plan = plan_children(grid, [a_cruise, b_all], 1.0, 0.0)
    assert not [c for c in plan.children if c.mode is a_cruise and c.window.phase != "cruise"]
    la, lb = 2e-2 / 3600, 5e-3 / 3600
    # second cruise window [330, 630): hazard before it = lb*30 + (la+lb)*300
    (c,) = [c for c in plan.children if c.mode is a_cruise and c.window.a == 330.0]
    h = lb * 30 + (la + lb) * 300
    expect = la / (la + lb) * (math.exp(-h) - math.exp(-h - (la + lb) * 300))
    assert c.probability == pytest.approx(expect, rel=1e-12)
    h_total = lb * 60 + (la + lb) * 600
    assert plan.leaf == pytest.approx(math.exp(-h_total), rel=1e-14)
    assert math.fsum(c.probability for c in plan.children) + plan.leaf == pytest.approx(
        1.0, abs=1e-15
    )


def test_children_start_at_the_parent_fault_and_clip_its_window():
    grid = mission_grid(PHASES, 2, {}, 0.5)  # cruise windows [30, 330), [330, 630)
    ws = windows_after(grid, 400.0, 0.5)
    assert (ws[0].phase, ws[0].a, ws[0].b, ws[0].onset) == ("cruise", 400.0, 630.0, 515.0)
    assert [w.a for w in ws[1:]] == [630.0, 645.0]
    assert windows_after(grid, 0.0, 0.5) == grid


def test_depth2_conditional_probabilities():
    m1, m2 = mode(0, 1e-2), mode(1, 4e-3)
    grid = mission_grid(PHASES, 2, {}, 0.5)
    first = plan_children(grid, [m1, m2], 1.0, 0.0).children[0]  # m1 in takeoff [0, 15)
    ws = windows_after(grid, first.window.onset, 0.5)
    plan = plan_children(ws, eligible([m1, m2], (m1,)), first.probability, 0.0)
    assert {c.mode for c in plan.children} == {m2}  # m1's slot has failed
    l2 = 4e-3 / 3600
    for c in plan.children:  # conditional: hazard counted from the parent's onset 7.5 s
        t0 = first.window.onset
        expect = math.exp(-l2 * (c.window.a - t0)) - math.exp(-l2 * (c.window.b - t0))
        assert c.probability == pytest.approx(expect, rel=1e-12)
    assert plan.leaf == pytest.approx(math.exp(-l2 * (660.0 - 7.5)), rel=1e-14)


def test_eligible_excludes_every_mode_of_a_failed_slot():
    a, b, c = mode(0, 1.0), mode(0, 1.0, eff=E.LOW_TORQUE), mode(1, 1.0)
    assert eligible([a, b, c], (a,)) == [c]


def test_cutoff_moves_mass_to_pruned():
    modes = [mode(0, 1e-2), mode(1, 1e-4)]
    grid = mission_grid(PHASES, 4, {}, 0.5)
    full = plan_children(grid, modes, 1e-3, 0.0)
    cut = 1e-3 * 1e-6  # prunes the rare mode in the short windows only
    plan = plan_children(grid, modes, 1e-3, cut)
    small = [c.probability for c in full.children if 1e-3 * c.probability < cut]
    assert small and len(plan.children) == len(full.children) - len(small)
    assert all(1e-3 * c.probability >= cut for c in plan.children)
    assert plan.pruned == pytest.approx(math.fsum(small), rel=1e-12)
    kept = math.fsum(c.probability for c in plan.children)
    assert kept + plan.pruned + plan.leaf == pytest.approx(1.0, abs=1e-15)


def test_a_cutoff_above_every_child_prunes_the_whole_further_fault_probability():
    """Where no child can pass (rate x window length below the cutoff: the planner does not
    build the table), the pruned mass is 1 - exp(-H): the sum of every child's probability."""
    modes = [mode(0, 1e-2), mode(1, 1e-4, phases=("cruise",))]
    grid = mission_grid(PHASES, 4, {"cruise": 6}, 0.5)
    full = plan_children(grid, modes, 1e-3, 0.0)
    bound = max(m.rate_per_h / 3600.0 * (w.b - w.a) for m in modes for w in grid)
    plan = plan_children(grid, modes, 1e-3, 1e-3 * bound * 1.01)
    assert plan.children == () and plan.leaf == full.leaf
    assert plan.pruned == pytest.approx(math.fsum(c.probability for c in full.children), rel=1e-13)
    assert plan.pruned + plan.leaf == pytest.approx(1.0, abs=1e-15)
    near = plan_children(grid, modes, 1e-3, 1e-3 * bound * 0.99)  # just under the bound: the table
    assert near.children and near.pruned + near.leaf + math.fsum(c.probability for c in near.children) == (
        pytest.approx(1.0, abs=1e-15))


def test_same_inputs_same_plan():
    modes = [mode(i, 1e-3 * (i + 1)) for i in range(3)]
    grid = mission_grid(PHASES, 3, {"cruise": 4}, 0.3)
    assert plan_children(grid, modes, 1.0, 1e-9) == plan_children(grid, modes, 1.0, 1e-9)
