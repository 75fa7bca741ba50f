"""The DET may fly at dt = 0.1 s: it classifies the same fault branches as dt = 0.05 s."""
import jax
import numpy as np
import pytest

from det.classify import Thresholds, classify
from det.runner import JaxSimulator
from sim_jax.faults import fault_set, parse_fault_spec, stack

SPECS = ["motor1.no_torque@10", "rshaft2.shaft_break@10", "xshaft3.shaft_break@10", "motor4.short_circuit_2@10",
         "motor1.high_torque@10", "gearbox1.gear_tooth_fracture@10", "clutch2.clutch_fracture@10",
         "battery.cell_failure@10"]


def _outcomes(sim):
    b = len(SPECS)
    s0 = jax.tree.map(lambda a: np.broadcast_to(a, (b,) + np.shape(a)).copy(), sim.initial_state())
    faults = stack([fault_set([parse_fault_spec(s)], 3) for s in SPECS])
    rr = sim.run(s0, np.zeros(b), faults, np.full((b, 1), 1e9))
    c = classify(rr.metrics, rr.finite, rr.landed, rr.mitigation, Thresholds())
    return c.outcome, rr.metrics


def test_same_outcomes_at_half_the_cost(hover_sim):
    assert hover_sim.dt_s == 0.05  # the session's hover:60 simulator is the fine one
    out_fine, m_fine = _outcomes(hover_sim)
    out_coarse, m_coarse = _outcomes(JaxSimulator("quad_electric", "hover:60", batch_size=16, devices=1, dt=0.1))
    np.testing.assert_array_equal(out_fine, out_coarse)
    assert m_coarse["min_rotor_speed_ratio"] == pytest.approx(m_fine["min_rotor_speed_ratio"], abs=0.01)
