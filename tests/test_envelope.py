"""The degraded flight envelope (vehicles.envelope) and how the divert flies inside it
(sim_jax.guidance): the variable-RPM octocopter with rotor 1 lost trims level at every speed;
its level-flight gains do not hold a descent at cruise speed (a pole at +0.09 1/s), the climb
axis's do."""

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from det.classify import classify, outcome_names
from det.runner import JaxSimulator
from fault_catalog.vehicles import inventory
from sim_jax import guidance
from sim_jax.faults import fault_set, parse_fault_spec, stack
from sim_jax.lqi import closed_loop_poles
from sim_jax.mission import Kind
from sim_jax.trim import guess_from, trim_level
from vehicles import build, envelope, registry


@pytest.fixture(scope="module")
def octo():
    s = registry.spec("octo_vrpm")
    return s, build.designs(s), build.envelopes(s)


def test_the_intact_octocopter_flies_level_with_margin_at_every_speed(octo):
    """...and climbs at the mission's rate at every one; it descends at half the mission's rate
    up to cruise speed, but past it the descent pitches it beyond the 20 deg attitude margin."""
    s, _, env = octo
    e = env[0]
    assert e.level.all() and np.all(e.climb >= s.climb_rate)
    upto = e.speeds <= s.cruise_speed + 1e-9
    assert np.all(e.descent[upto] >= 0.5 * s.descent_rate) and e.descent_limit[-1] == "attitude"


def test_rotor_one_lost_descends_at_cruise_speed_on_its_climb_axis_gains(octo):
    """Why the schedule has a climb axis: the trim of a 2 m/s descent at cruise speed converges
    with every command in range, but the level-flight gains leave a right-half-plane pole
    there; the gains the controller flies at that climb rate (the climb axis's, blended) hold
    it, and the envelope lets the divert descend at cruise speed."""
    s, ds, env = octo
    d, e = ds[1], env[1]
    cruise = int(np.argmin(np.abs(e.speeds - s.cruise_speed)))
    assert e.level.all() and d.strategy == "rotor out"
    tp = trim_level(build.drivetrain_config(s), build.plant_params(s), d.setups[cruise],
                    build._rho(s), e.speeds[cruise], guess_from(d.points[cruise]), climb=-2.0)
    assert tp.force_residual < 1e-6 and tp.moment_residual < 1e-6
    assert np.max(closed_loop_poles(tp.a, tp.b, tp.c, d.gains[cruise]).real) > 0.05
    flown = envelope.flown_gain(d.climbs, d.climb_gains[cruise], -2.0)
    assert np.max(closed_loop_poles(tp.a, tp.b, tp.c, flown).real) < envelope.STABLE  # its neutral modes (envelope.STABLE)
    assert e.descent[cruise] >= 2.0


def test_envelope_excess():
    """How far beyond a configuration's envelope a flight is: 0 inside, the speed or rate beyond
    the limit outside, inf for a configuration with margin nowhere; a speed inside the schedule
    without level margin (configuration 2 at 25 m/s) is a gap, measured from the nearest speed
    judged by a scheduled one that has margin."""
    speeds = jnp.array([0.0, 25.0, 50.0])
    level = np.array([[True, True, True], [False, False, False], [True, False, True]])
    lo, hi = guidance.level_cells(speeds, level)
    np.testing.assert_array_equal(lo[2], [-np.inf, np.inf, 37.5])
    np.testing.assert_array_equal(hi[2], [12.5, -np.inf, np.inf])
    env = guidance.EnvelopeLimits(speeds, jnp.array([[3.0, 4.0, 2.0]] * 3), jnp.array([[2.0, 4.0, 1.0]] * 3),
                                  jnp.array([50.0, 50.0, 50.0]), jnp.array([25.0, 25.0, 25.0]),
                                  jnp.array([4.0, 4.0, 4.0]), jnp.array([True, False, True]),
                                  jnp.asarray(lo), jnp.asarray(hi))
    excess = jax.jit(guidance.envelope_excess)
    assert float(excess(env, 0, 20.0, -1.5)) == 0.0
    assert float(excess(env, 0, 30.0, -4.0)) == pytest.approx(3.0)  # 1 m/s allowed between 25 and 50
    assert float(excess(env, 0, 55.0, 0.0)) == pytest.approx(5.0)
    assert float(excess(env, 0, 10.0, 3.5)) == pytest.approx(0.5)
    assert float(excess(env, 1, 0.0, 0.0)) == np.inf
    assert float(excess(env, 2, 10.0, 0.0)) == 0.0  # nearer 0 m/s, which has margin
    assert float(excess(env, 2, 25.0, 0.0)) == pytest.approx(12.5)  # the gap's middle
    assert float(excess(env, 2, -30.0, 0.0)) == pytest.approx(7.5)  # backwards is judged by |speed|
    assert float(excess(env, 2, 45.0, 0.0)) == 0.0


def test_a_trim_past_the_command_margin_is_judged_so(octo):
    """The margins are checked in their order: the intact hover has them all; the same trim
    judged against a range whose top is 2 % above its largest command fails 'command'."""
    s, ds, _ = octo
    d = ds[0]
    tp, st = d.points[0], d.setups[0]
    limit = partial(build.rotor_torque_limit, s)
    lo, hi = build.command_range(s)
    assert envelope.judge(tp, st, d.gains[0], True, (lo, hi), limit, s.omega_nominal) == "ok"
    top = float(np.max(np.asarray(st.mixer) @ tp.controls)) + 0.02 * (hi - lo)
    assert envelope.judge(tp, st, d.gains[0], True, (lo, top), limit, s.omega_nominal) == "command"


def test_the_divert_slows_to_the_envelope_descent_speed_before_descending():
    """A reference follower: an envelope allowing the descent only at 30 m/s or slower; the
    divert from cruise at 50 m/s reaches 30 m/s before its height falls, never descends faster
    than the envelope allows at its speed, and stops over the vertiport."""
    s = registry.spec("quad_electric")
    mission = build.mission_arrays(s, "ndarc")
    speeds = jnp.array([0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 56.0])
    down = jnp.array([[2.5, 4.6, 4.6, 4.6, 1.1, 0.0, 0.0]])
    env = guidance.EnvelopeLimits(speeds, jnp.full((1, 7), 4.6), down, jnp.array([56.0]), jnp.array([30.0]),
                                  jnp.array([4.6]), jnp.array([True]),
                                  *guidance.level_cells(speeds, np.ones((1, 7), bool)))
    gp = guidance.GuidanceParams(
        mission, accel=jnp.float32(0.5), vert_accel=jnp.float32(0.5), k_pos=jnp.float32(0.3),
        k_alt=jnp.float32(0.3), emergency_rate=jnp.float32(2.54), touchdown_rate=jnp.float32(0.76),
        mitigation=build.mitigation_table(flown=False), mitigation_of_config=jnp.zeros(1, jnp.int32),
        envelope=env)
    seg = int(np.flatnonzero(np.asarray(mission.kind) == Kind.CRUISE)[0])
    x0, h0, dt = 30000.0, float(mission.h[seg]), 0.5
    gs0 = guidance.initial_guidance(h0)._replace(seg=jnp.int32(seg), vx_cmd=jnp.float32(50.0))

    def step(carry, k):
        gs, x, h = carry
        gs, ref = guidance.guidance_step(gp, gs, x, h, gs.vx_cmd, gs.climb_cmd, k * dt, dt,
                                         jnp.int32(guidance.DIVERT), False, 0)
        return (gs, x + ref.vx * dt, h + ref.climb * dt), (x, h, ref.vx, ref.climb)

    init = (gs0, jnp.float32(x0), jnp.float32(h0))
    _, (x, h, vx, climb) = jax.jit(lambda c: jax.lax.scan(step, c, jnp.arange(8000, dtype=jnp.float32)))(init)
    x, h, vx, climb = map(np.asarray, (x, h, vx, climb))
    sinking = climb < -0.05
    assert sinking.any()
    assert np.all(vx[sinking] <= 30.0 + 1e-3), "descended faster than the envelope's descent speed"
    lim = np.interp(vx, np.asarray(speeds), np.asarray(down[0]))
    assert np.all(-climb[sinking & (h > 20.0)] <= np.maximum(lim[sinking & (h > 20.0)], 0.76) + 1e-3)
    ports = np.asarray(mission.vertiports)
    assert np.min(np.abs(ports - x[-1])) < 5.0 and abs(vx[-1]) < 0.5


def _fly(vehicle: str, fault: str):
    """The branch's metrics and class: `fault` on the one-leg NDARC mission at dt 0.05 s."""
    sim = JaxSimulator(vehicle, "ndarc:leg2", batch_size=1, devices=1, dt=0.05)
    event = parse_fault_spec(fault, inventory(vehicle))
    start = jax.tree.map(lambda a: np.asarray(a)[None], sim.initial_state())
    rr = sim.run(start, np.zeros(1), stack([fault_set([event], sim.cfg.n_fault_slots)]), np.full((1, 1), sim.horizon_s))
    return rr, outcome_names(classify(rr.metrics, rr.finite, rr.landed, rr.mitigation).outcome)[0]


@pytest.mark.slow
def test_a_rotor_lost_where_the_descent_has_no_margin_is_lost_beyond_its_envelope():
    """hexa_vrpm_ppnnpn without rotor 2 has no descent margin at 50 m/s, where the mission's
    descent (pitched 22 deg nose down) meets the fault: lost, and the envelope says so (the
    excess, gated on 20 deg from level, said 0 on main 8ff1a6a)."""
    rr, outcome = _fly("hexa_vrpm_ppnnpn", "motor2.no_torque@1166.71")
    assert outcome == "catastrophic"
    assert rr.metrics["max_envelope_excess"][0] > 4.0


@pytest.mark.slow
def test_a_land_now_that_crosses_its_envelope_gap_at_the_limit_lands():
    """hexa_vp without rotor 1 has no level margin at 10 m/s (yaw given up there, a directional
    pole at +0.11 1/s). Its land-now begun low in the descent crossed that gap at 0.125 m/s^2,
    turned away and touched down at 10.8 m/s (catastrophic); crossing it at the limit, it lands
    turning, within the critical attitude. The excess records the gap it crossed."""
    rr, outcome = _fly("hexa_vp", "motor1.no_torque@1331.75")
    assert outcome == "critical"  # a land-now
    assert rr.landed[0] and rr.metrics["touchdown_speed"][0] < 1.0
    assert np.degrees(rr.metrics["max_attitude"][0]) < 20.0
    assert rr.metrics["max_envelope_excess"][0] > 2.0
