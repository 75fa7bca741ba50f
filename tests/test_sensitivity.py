"""Design sensitivities (det.sensitivity, sim_jax.adjoint): the class boundaries of a tree, the
boundary's movement from its margin's derivatives, probability kept when a boundary moves, and
the reverse-mode derivatives of a real flight against central differences of it."""
import math

import jax
import numpy as np
import pandas as pd
import pytest

from det import sensitivity as sn
from det.classify import Thresholds
from fault_catalog.vehicles import inventory
from sim_jax import adjoint
from sim_jax.faults import fault_set, parse_fault_spec, stack
from vehicles import build, design, registry


def _tree(rows):
    """branches and events frames of children of branch 0: (id, mode, window, outcome, decided_by, P)."""
    br = pd.DataFrame([dict(branch_id=i, parent_id=0, outcome=o, decided_by=d, abs_probability=p, t_end=100.0)
                       for i, _, _, o, d, p in rows])
    ev = pd.DataFrame([dict(branch_id=i, mode_id=m, time=float(w[0]), window_start=float(w[0]), window_end=float(w[1]))
                       for i, m, w, _, _, _ in rows])
    return br, ev


def test_boundaries_are_neighbouring_windows_of_another_class():
    br, ev = _tree([
        (1, "A", (0, 10), "minor", "no threshold crossed", 1e-6),
        (2, "A", (10, 20), "critical", "max_attitude=25 > 20 deg", 2e-6),
        (3, "A", (20, 30), "critical", "max_attitude=31 > 20 deg", 2e-6),
        (4, "B", (0, 10), "major", "mitigation=divert", 1e-6),
        (5, "B", (10, 20), "critical", "mitigation=land_now", 1e-6),
        (6, "C", (0, 10), "minor", "no threshold crossed", 1e-6),
        (7, "C", (15, 20), "catastrophic", "max_attitude=80 > 60 deg", 1e-6),  # not touching: no boundary
    ])
    b = sn.boundaries(br, ev, Thresholds())
    assert len(b) == 2
    a = b[b.mode_id == "A"].iloc[0]
    assert (a.left_id, a.right_id, a.severe_class, a.mild_class, a.severe_left) == (1, 2, "critical", "minor", False)
    assert a.metric == "max_attitude" and a.op == ">" and a.threshold == pytest.approx(math.radians(20.0))
    assert a.density_left == pytest.approx(1e-7) and a.density_right == pytest.approx(2e-7) and a.reason == ""
    assert b[b.mode_id == "B"].iloc[0].reason.startswith("decided by a discrete rule")


def _linear(alpha, beta, t0, severe_left):
    """Two sides of a boundary at 0 and 10 s of a margin m = +-alpha (t - t0) + beta theta (severe
    where m > 0), its design derivative beta, its onset derivative +-alpha."""
    s = -1.0 if severe_left else 1.0
    b = pd.DataFrame([dict(t_left=0.0, t_right=10.0, severe_left=severe_left, window_split=10.0,
                           density_left=1e-7, density_right=3e-7)])
    m = [s * alpha * (t - t0) for t in (0.0, 10.0)]
    return b, m, s * alpha


@pytest.mark.parametrize("severe_left", [True, False])
def test_a_continuous_boundary_moves_by_minus_the_ratio_of_its_derivatives(severe_left):
    alpha, beta, t0 = 0.02, 0.5, 4.0
    b, (m_l, m_r), slope = _linear(alpha, beta, t0, severe_left)
    cols, g_star, dts, dp = sn.boundary_derivatives(b, [m_l], [m_r], [[beta]], [[beta]], [slope], [slope])
    assert cols.reason[0] == "" and cols.t_star[0] == pytest.approx(t0)
    assert dts[0, 0] == pytest.approx(-beta / slope)
    # a larger theta raises the margin, so the severe side grows: by the density at t* (left window)
    assert dp[0, 0] == pytest.approx(1e-7 * beta / alpha) and dp[0, 0] > 0


def test_a_jump_or_an_unreproduced_boundary_gets_no_derivative():
    b, (m_l, m_r), slope = _linear(0.02, 0.5, 4.0, True)
    jump, _, dts, _ = sn.boundary_derivatives(b, [m_l], [m_r], [[0.5]], [[0.5]], [slope * 1e-3], [slope * 1e-3])
    assert jump.reason[0].startswith("not continuous") and np.isnan(dts[0, 0])
    lost, _, dts, _ = sn.boundary_derivatives(b, [-abs(m_l)], [m_r], [[0.5]], [[0.5]], [slope], [slope])
    assert lost.reason[0].startswith("not reproduced") and np.isnan(dts[0, 0])


def test_a_moving_boundary_keeps_the_total_probability():
    rows = []
    for j, (sev, mild, dp) in enumerate([("critical", "major", 2e-9), ("catastrophic", "critical", -5e-10)]):
        rows.append(dict(parameter="gross_mass_kg", value=3000.0, unit="kg", severe_class=sev, mild_class=mild,
                         dp_severe_dtheta=dp, mass_per_unit=1.0, mission_time_s=3600.0, reason="",
                         left_id=j, right_id=j + 10, rule="r"))
    c = sn.class_derivatives(pd.DataFrame(rows)).set_index("outcome")
    assert c.dp_dtheta.sum() == pytest.approx(0.0, abs=1e-24)
    assert c.dp_dtheta["critical"] == pytest.approx(2e-9 + 5e-10)
    assert c.dp_per_percent_per_fh["major"] == pytest.approx(-2e-9 * 30.0)


def test_margin_derivatives_of_a_flight_match_central_differences():
    """A motor loss of the electric quadrotor in the two-leg mission's first hover: the rotor
    speed droops while the three motors left on the cross-shafting take its load. The
    reverse-mode derivative of the droop's margin to the critical floor with respect to two
    design numbers (the controller held) and to the fault's onset matches central differences
    of the same flight."""
    s = registry.spec("quad_electric")
    cfg, p = build.config(s, 0.1), build.vehicle_params(s, "ndarc:leg2")
    ev = parse_fault_spec("motor1.no_torque@60", inventory("quad_electric", s.battery_packs))
    paths_t = (60.0, 59.8, 60.2)  # the onset, and two steps either side
    f = stack([fault_set([ev._replace(onset=t)], 3) for t in paths_t])
    f0 = stack([fault_set([], 3)] * 3)
    s0 = jax.tree.map(lambda a: np.repeat(np.asarray(a)[None], 3, 0), build.initial_state(s, p))
    x0 = adjoint.fly_to_onset(cfg, 620, p, s0, f, np.array(paths_t, np.float32))
    mg = sn.margins_of([("min_rotor_speed_ratio", "<", 0.9)] * 3)
    each = [jax.tree.map(lambda a: np.asarray(a)[i], (x0, f, mg)) for i in range(3)]
    m = np.array([float(adjoint.margin_gradients(cfg, 100, p, *e)[0]) for e in each])
    _, gp, gx, _ = adjoint.margin_gradients(cfg, 100, p, *each[0])
    gp, gx = jax.tree.map(lambda a: np.asarray(a)[None], (gp, gx))
    assert np.all(np.asarray(m) < 0.0) and np.ptp(np.asarray(m)) > 1e-6  # a droop that depends on the onset
    keys = ["gross_mass_kg", "motor_peak_ratio", "battery_energy_kwh"]
    tangents, _ = sn.design_tangents(s, p, keys)
    # steps from the step study in docs/sensitivities.md: smaller ones are float32 rounding, 0.1
    # already crosses a limiter of the motor-loss transient
    for key, rel in zip(keys, (1e-2, 3e-2, 1e-2)):
        ad = sn.contract(gp, tangents[key])[0]
        value = design.PARAMETERS[key].get(s)
        h = rel * value
        hi, lo = (adjoint.margin_gradients(cfg, 100, build.to_f32(build.held_controller_params(
            design.variant(s, {key: value + sg * h}), p)), *each[0])[0] for sg in (1.0, -1.0))
        fd = (float(hi) - float(lo)) / (2.0 * h)
        assert abs(ad) > 1e-9 and ad == pytest.approx(fd, rel=0.01), key
    rate = adjoint.nominal_rate(cfg, p, each[0][0], jax.tree.map(lambda a: np.asarray(a)[0], f0))
    onset = sn.contract_state(gx, jax.tree.map(lambda a: np.asarray(a)[None], rate))[0]
    t = np.asarray(x0.t, np.float64)
    fd = (float(m[2]) - float(m[1])) / (t[2] - t[1])
    assert onset == pytest.approx(fd, rel=0.05)


def test_the_report_ranks_the_design_numbers_per_class():
    from reports.sensitivity import what_buys_safety

    rows = [dict(parameter=k, value=v, unit="-", severe_class="critical", mild_class="major", dp_severe_dtheta=dp,
                 mass_per_unit=0.0, mission_time_s=3600.0, reason="", left_id=1, right_id=2, rule="r")
            for k, v, dp in (("motor_peak_ratio", 1.5, -1e-9), ("battery_energy_kwh", 552.0, -1e-10))]
    rows.append({**rows[0], "reason": "not continuous: a jump", "left_id": 5, "dp_severe_dtheta": float("nan")})
    _, _, text = what_buys_safety(pd.DataFrame(rows))
    assert "2 class boundaries, 1 with derivatives; 1 not continuous" in text  # one boundary, two numbers
    # per 1 %: battery 552 x 1e-10 / 100 = 5.5e-10 ranks above the peak ratio's 1.5e-11
    assert text.index("battery_energy_kwh") < text.index("motor_peak_ratio")
    assert "No design sensitivities" in what_buys_safety(None)[2]


def test_a_cap_on_boundaries_keeps_those_with_the_most_probability_at_stake():
    b = pd.DataFrame(dict(reason=["", "", "decided by a discrete rule (x)", ""], density_left=[1e-9, 1e-7, 1e-6, 1e-8],
                          density_right=[1e-9, 1e-7, 1e-6, 3e-8], t_left=[0.0, 0.0, 0.0, 0.0],
                          t_right=[10.0, 1.0, 10.0, 10.0]))
    capped = sn.at_most(b, 1)
    assert list(capped.reason == "") == [False, False, False, True]  # 3e-7 at stake beats 1e-7 and 1e-8
    assert capped.reason[0].startswith("not flown") and capped.reason[2].startswith("decided by")
    assert sn.at_most(b, None).equals(b) and sn.at_most(b, 5).equals(b)


def test_a_branch_is_re_flown_from_where_the_study_started_it(hover_sim):
    """The nominal flight's last chunk start before the first fault, its metrics afresh: a
    child of the root keeps no extrema of the flight before it (the re-flown margins of the
    octocopter's matrix carried the nominal's 22.6 deg climb attitude before this)."""
    ev = parse_fault_spec("motor1.no_torque@30", inventory("quad_electric", 1))
    f = stack([fault_set([ev], 3), fault_set([ev._replace(onset=12.34)], 3)])
    s = hover_sim.start_before(f)
    t = np.asarray(s.t)
    assert np.all((t < [30.0, 12.34]) & (t >= np.array([30.0, 12.34]) - 20 * hover_sim.cfg.dt - 1e-3))
    assert np.all(np.asarray(s.metrics.max_attitude) == 0.0) and np.all(np.isinf(s.metrics.min_rotor_speed_ratio))
    nominal = hover_sim.nominal
    assert np.asarray(s.mech.body.pos)[:, 2] == pytest.approx(-np.interp(t, nominal.t, nominal.altitude), abs=0.05)
