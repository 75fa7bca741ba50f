"""Guidance: a land-now begun low in forward flight stops before it reaches the ground."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from det.classify import Thresholds
from sim_jax import guidance
from sim_jax.mission import Kind
from vehicles import build, registry


def _params() -> guidance.GuidanceParams:
    mission = build.mission_arrays(registry.spec("quad_electric"), "ndarc")
    return guidance.GuidanceParams(
        mission, accel=jnp.float32(0.5), vert_accel=jnp.float32(0.5), k_pos=jnp.float32(0.3),
        k_alt=jnp.float32(0.3), emergency_rate=jnp.float32(2.54), touchdown_rate=jnp.float32(0.76),
        mitigation=build.mitigation_table(flown=False), mitigation_of_config=jnp.zeros(1, jnp.int32),
        envelope=guidance.unlimited(jnp.array([0.0, 50.0]), 1))


@pytest.mark.parametrize("h0,v0", [(60.0, 40.0), (150.0, 50.0), (20.0, 15.0)])
def test_a_land_now_in_the_descent_touches_down_slow(h0, v0):
    """A vehicle that follows the references exactly, told to land now in the descent at h0 [m]
    and v0 [m/s], reaches the ground below the pad's ground-speed limit and never sinks faster
    than the emergency rate (it used to touch down at ~25 m/s: sink at the emergency rate while
    braking at 0.05 g)."""
    gp, dt = _params(), 0.1
    seg = int(np.flatnonzero(np.asarray(gp.mission.kind) == Kind.DESCENT)[0])
    gs0 = guidance.initial_guidance(h0)._replace(seg=jnp.int32(seg), vx_cmd=jnp.float32(v0))

    def step(carry, k):
        gs, x, h, vx, climb = carry
        gs, ref = guidance.guidance_step(gp, gs, x, h, vx, climb, k * dt, dt, jnp.int32(guidance.LAND_NOW), False)
        return (gs, x + ref.vx * dt, h + ref.climb * dt, ref.vx, ref.climb), (h, ref.vx, ref.climb)

    init = (gs0, jnp.float32(0.0), jnp.float32(h0), jnp.float32(v0), jnp.float32(0.0))
    _, (h, vx, climb) = jax.jit(lambda c: jax.lax.scan(step, c, jnp.arange(3000, dtype=jnp.float32)))(init)
    h, vx, climb = map(np.asarray, (h, vx, climb))
    down = int(np.argmax(h <= 0.0))
    assert down > 0, "never reached the ground"
    assert abs(vx[down]) < Thresholds().gear_touchdown_ground_speed
    assert np.all(-climb[:down] <= 2.54 + 1e-4)


@pytest.mark.parametrize("config,decel", [(0, 0.5), (1, guidance.BRAKE_FRACTION * 0.5)])
def test_a_land_now_with_a_rotor_lost_slows_at_the_planned_deceleration(config, decel):
    """Intact, a land-now slows at the limit (0.5 m/s^2); flying a rotor-out configuration, at the
    planned share of it (octo_vrpm lost control slowing from 50 m/s at the limit)."""
    gp = _params()._replace(mitigation_of_config=jnp.zeros(2, jnp.int32),
                            envelope=guidance.unlimited(jnp.array([0.0, 50.0]), 2))
    seg = int(np.flatnonzero(np.asarray(gp.mission.kind) == Kind.CRUISE)[0])
    gs = guidance.initial_guidance(1000.0)._replace(seg=jnp.int32(seg), vx_cmd=jnp.float32(50.0))
    step = jax.jit(lambda gs, t: guidance.guidance_step(gp, gs, 0.0, 1000.0, 50.0, 0.0, t, 0.1,
                                                        jnp.int32(guidance.LAND_NOW), False, config))
    for k in range(100):
        gs, ref = step(gs, 0.1 * k)
    assert float(ref.vx) == pytest.approx(50.0 - decel * 10.0, abs=1e-3)


def test_a_rotor_out_land_now_crosses_a_gap_in_its_envelope_at_the_limit():
    """Where its configuration has no level margin (here 25 m/s, and the speeds nearer it than 0
    or 50 m/s) a rotor-out land-now slows at the limit, elsewhere at the planned share of it:
    hexa_vp without rotor 1, slowing at the share through its gap at 10 m/s (a directional pole
    at +0.11 1/s there), turned away and touched down at 10.8 m/s; crossing it at the limit, it
    lands."""
    speeds = jnp.array([0.0, 25.0, 50.0])
    lo, hi = guidance.level_cells(speeds, np.array([[True, True, True], [True, False, True]]))
    env = guidance.unlimited(speeds, 2)._replace(cell_lo=jnp.asarray(lo), cell_hi=jnp.asarray(hi))
    gp = _params()._replace(mitigation_of_config=jnp.zeros(2, jnp.int32), envelope=env)
    seg = int(np.flatnonzero(np.asarray(gp.mission.kind) == Kind.CRUISE)[0])
    step = jax.jit(lambda gs, t, h: guidance.guidance_step(gp, gs, 0.0, h, gs.vx_cmd, 0.0, t, 0.1,
                                                           jnp.int32(guidance.LAND_NOW), False, 1))
    for v0, decel in ((45.0, guidance.BRAKE_FRACTION * 0.5), (30.0, 0.5)):
        gs = guidance.initial_guidance(1000.0)._replace(seg=jnp.int32(seg), vx_cmd=jnp.float32(v0))
        for k in range(10):
            gs, ref = step(gs, 0.1 * k, 1000.0)
        assert float(ref.vx) == pytest.approx(v0 - decel * 1.0, abs=1e-3)
    # 14 m up in the gap, it sinks as if it slowed at the share all the way: it reaches the ground
    # as it stops (hexa_vrpm, sinking on the limit from its gap at 20 m/s, touched down at 13.6 m/s)
    gs = guidance.initial_guidance(14.0)._replace(seg=jnp.int32(seg), vx_cmd=jnp.float32(30.0))
    for k in range(10):
        gs, ref = step(gs, 0.1 * k, 14.0)
    assert float(ref.climb) == pytest.approx(-14.0 * guidance.BRAKE_FRACTION * 0.5 / 30.0, rel=0.02)


@pytest.mark.parametrize("config", [0, 1])
def test_a_land_now_with_a_rotor_lost_descends_only_once_slow(config):
    """Flying a rotor-out configuration, a land-now from cruise holds its height until it is as
    slow as its envelope's descent speed (here 10 m/s), then descends; intact, it descends at
    once (hexa_vrpm without rotor 1, slowing in the descent its envelope allows at 50 m/s, was
    lost; slowing level first, it lands)."""
    env = guidance.unlimited(jnp.array([0.0, 50.0]), 2)._replace(descent_speed=jnp.array([jnp.inf, 10.0]))
    gp = _params()._replace(mitigation_of_config=jnp.zeros(2, jnp.int32), envelope=env)
    seg = int(np.flatnonzero(np.asarray(gp.mission.kind) == Kind.CRUISE)[0])
    gs = guidance.initial_guidance(1000.0)._replace(seg=jnp.int32(seg), vx_cmd=jnp.float32(50.0))
    step = jax.jit(lambda gs, t: guidance.guidance_step(gp, gs, 0.0, 1000.0, gs.vx_cmd, 0.0, t, 0.1,
                                                        jnp.int32(guidance.LAND_NOW), False, config))
    fast, slow = [], []
    for k in range(4000):
        gs, ref = step(gs, 0.1 * k)
        (fast if float(gs.vx_cmd) > 10.0 else slow).append(float(ref.climb))
    assert fast and slow
    if config == 0:
        assert min(fast) < -1.0
    else:
        assert max(abs(c) for c in fast) == 0.0 and min(slow) < -1.0


def test_every_mission_has_one_shape_and_its_padding_is_never_flown():
    """Hover, one leg and two legs: the same array shapes (one compiled program for all three),
    the rows past the mission's own segments DONE, padded vertiports copies of the farthest, and
    the final destination that of the last segment (a leg's touchdown)."""
    from sim_jax import mission as ms

    spec = registry.spec("quad_electric")
    tables = {name: build.mission_arrays(spec, name) for name in ("hover:60", "ndarc:leg2", "ndarc")}
    shapes = {name: [np.shape(a) for a in m] for name, m in tables.items()}
    assert len({tuple(s) for s in shapes.values()}) == 1, shapes
    for name, m in tables.items():
        kind, ports = np.asarray(m.kind), np.asarray(m.vertiports)
        first_done = int(np.argmax(kind == Kind.DONE))
        assert first_done == len(ms.mission_segments(name, ms.MissionProfile(*[1.0] * 9))[0])
        assert np.all(kind[first_done:] == Kind.DONE) and np.all(np.diff(ports) >= 0)
        assert ms.last_destination(m) == float(np.asarray(m.x_dest)[first_done - 1])
        assert kind[first_done - 1] == (Kind.HOVER if name.startswith("hover") else Kind.TOUCHDOWN)
    two = tables["ndarc"]
    assert np.asarray(two.kind).size == ms.SEGMENT_ROWS and np.asarray(two.vertiports).size == ms.VERTIPORT_ROWS
    assert ms.last_destination(two) == pytest.approx(2 * spec.leg_length)
