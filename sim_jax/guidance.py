"""Guidance and navigation: where the vehicle is on the mission -> desired forward speed and
climb rate (the LQI's tracked references), mission phase, and the mitigation after a detected
fault (continue, divert to the nearest vertiport ahead, or land now), as the paper's safety
process describes (section I: "mitigation actions ... such as diversion to nearby alternate
vertiports"). All logic is integer state changed with jnp.where, so it vectorises.
"""
from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from sim_jax import safe_math
from sim_jax.mission import PHASE_CODE, Kind, MissionArrays
from sim_jax.mitigation import CONTINUE, DIVERT, LAND_NOW, MITIGATIONS  # noqa: F401  (re-exported)

BRAKE_FRACTION = 0.25  # planned decelerations (approach, descent profile) use this share of the limit, for margin
LAND_BACK_DISTANCE = 150.0  # [m] EST: a divert this close to a vertiport, and low, lands back on it
LAND_BACK_HEIGHT = 60.0  # [m] EST: ~200 ft, the height a rejected takeoff still lands back from
LOW_SPEED_HEIGHT = 2.0  # [s] EST: a divert's floor above the low hover is 2 s of its speed (60 m at
# 30 m/s): a rotor-out vehicle's climb-rate loop, holding a descent on its integrator, overshot
# a capture at the low hover height by 15-20 m at 30 m/s and touched down at 25 m/s


class GuidanceParams(NamedTuple):
    mission: MissionArrays
    accel: jnp.ndarray  # () horizontal acceleration limit of the speed reference [m/s^2]
    vert_accel: jnp.ndarray  # () rate-of-change limit of the climb-rate reference [m/s^2]
    k_pos: jnp.ndarray  # () position-hold gain [1/s]
    k_alt: jnp.ndarray  # () altitude-hold gain [1/s]
    emergency_rate: jnp.ndarray  # () descent rate of a land-now [m/s]
    touchdown_rate: jnp.ndarray  # () final descent rate to the ground off the nominal plan [m/s]
    mitigation: jnp.ndarray  # (n_components, n_effects, 1 + n_mitigations) int32 after a detected fault whose
    # catalog asks for code m - 1 (m = 0: names none, the vehicle's default; vehicles.build.mitigation_table)
    mitigation_of_config: jnp.ndarray  # (n_cfg,) int32 mitigation while flying each rotor-out gain set
    envelope: "EnvelopeLimits"  # where each gain set flies with margin (vehicles.envelope)


class EnvelopeLimits(NamedTuple):
    """The degraded flight envelope of each configuration, as a divert and a land-now fly it
    (vehicles.envelope; where a configuration has no trim with margin at a speed, the values of
    the nearest speed that has one; where it has none at all, the mission's)."""

    speeds: jnp.ndarray  # (n_sched,) [m/s]
    climb: jnp.ndarray  # (n_cfg, n_sched) largest climb rate [m/s]
    descent: jnp.ndarray  # (n_cfg, n_sched) largest descent rate [m/s]
    speed_max: jnp.ndarray  # (n_cfg,) fastest speed with margin [m/s]
    descent_speed: jnp.ndarray  # (n_cfg,) speed a divert descends at [m/s]
    descent_rate: jnp.ndarray  # (n_cfg,) rate it descends at there [m/s]
    margin: jnp.ndarray  # (n_cfg,) bool: the configuration flies level with margin at some speed
    cell_lo: jnp.ndarray  # (n_cfg, n_sched) [m/s] the speeds nearer each scheduled one than its
    cell_hi: jnp.ndarray  # neighbours, where it flies level with margin there (level_cells)


class GuidanceState(NamedTuple):
    seg: jnp.ndarray  # () int32 current mission segment
    seg_t0: jnp.ndarray  # () time the segment began [s]
    vx_cmd: jnp.ndarray  # () rate-limited forward speed reference [m/s]
    climb_cmd: jnp.ndarray  # () rate-limited climb-rate reference [m/s]
    mode: jnp.ndarray  # () int32 CONTINUE / DIVERT / LAND_NOW (latched, escalates)
    x_goal: jnp.ndarray  # () divert vertiport [m]
    h_hold: jnp.ndarray  # () altitude held en route by a divert [m]


class Reference(NamedTuple):
    vx: jnp.ndarray  # () forward (north) speed [m/s]
    climb: jnp.ndarray  # () climb rate [m/s]
    phase: jnp.ndarray  # () int32 PHASE_CODE label


def approach(d, v_max, accel, k_pos):
    """Speed [m/s] towards a point d [m] ahead: v_max, braking at `accel`, then linear capture."""
    mag = jnp.minimum(jnp.minimum(v_max, safe_math.sqrt(2.0 * accel * jnp.abs(d))), k_pos * jnp.abs(d))
    return jnp.sign(d) * mag


def descent_distance(v, dh, rate, accel):
    """Distance [m] before the goal at which a descent of dh [m] at `rate` must start: infinite
    where a mission without descents (rate 0, a hover) is above it. Divided only where the rate
    is positive, so that its derivative (sim_jax.adjoint) has no 0/0 in it."""
    down = rate > 0.0
    dh = jnp.maximum(dh, 0.0)
    steady = jnp.where(down, v * dh / jnp.where(down, rate, 1.0), jnp.where(dh > 0.0, jnp.inf, 0.0))
    return steady + v * v / (2.0 * accel)


def _nominal(gp: GuidanceParams, gs: GuidanceState, x, h, vx, climb, t, contact):
    m = gp.mission
    i = gs.seg
    kind, h_t, rate, speed, x_d = m.kind[i], m.h[i], m.rate[i], m.speed[i], m.x_dest[i]
    d = x_d - x
    hold_v = approach(d, 3.0, gp.accel, gp.k_pos)
    alt_hold = jnp.clip(gp.k_alt * (h_t - h), -rate - 1.0, rate + 1.0)
    brake = BRAKE_FRACTION * gp.accel
    v_cruise_end = descent_distance(speed, h - m.h[i + 1], rate, brake)
    vx_t = jnp.select(
        [kind == Kind.CLIMB, kind == Kind.CRUISE, kind == Kind.DESCENT, kind == Kind.DONE],
        [speed, speed, approach(d, speed, brake, gp.k_pos), 0.0],
        hold_v,
    )
    v_brake = BRAKE_FRACTION * gp.vert_accel  # gentle vertical capture: no undershoot while braking
    capture = approach(h_t - h, rate, v_brake, gp.k_alt)
    climb_t = jnp.select(
        [kind == Kind.VERTICAL, kind == Kind.CLIMB, kind == Kind.DESCENT, kind == Kind.TOUCHDOWN, kind == Kind.DONE],
        [capture, jnp.where(h < h_t - 2.0, rate, alt_hold), jnp.minimum(capture, 0.0), -rate, 0.0],
        approach(h_t - h, 2.0, v_brake, gp.k_alt),
    )
    done = jnp.select(
        [kind == Kind.VERTICAL, kind == Kind.HOVER, kind == Kind.CLIMB, kind == Kind.CRUISE,
         kind == Kind.DESCENT, kind == Kind.TOUCHDOWN],
        [(jnp.abs(h - h_t) < 0.5) & (jnp.abs(climb) < 0.3), t - gs.seg_t0 >= m.duration[i], h >= h_t - 2.0,
         d <= v_cruise_end, (h <= h_t + 1.0) & (jnp.abs(d) < 3.0) & (jnp.abs(vx) < 0.5), contact],
        False,
    )
    return vx_t, climb_t, done, m.phase[i]


def divert_goal(gp: GuidanceParams, gs: GuidanceState, x, h):
    """Vertiport [m] a divert flies to: the one it is still over, low, after takeoff (a rejected
    takeoff lands back); else the nearest one ahead that can be reached on a normal descent
    profile (so no steep low-speed descent, where a rotor meets its vortex ring state); the
    leg's destination if the nominal plan is already descending to it; else the farthest."""
    m = gp.mission
    need = descent_distance(jnp.max(m.speed), h - m.h[0], jnp.max(m.rate), BRAKE_FRACTION * gp.accel)
    ports = m.vertiports
    ok = ports >= x + need
    goal = jnp.where(jnp.any(ok), jnp.min(jnp.where(ok, ports, jnp.inf)), jnp.max(ports))
    # still over the pad just left (takeoff, first hover, start of the climb): land back on it
    gap = jnp.abs(ports - x)
    back = (jnp.min(gap) < LAND_BACK_DISTANCE) & (h < LAND_BACK_HEIGHT)
    goal = jnp.where(back, ports[jnp.argmin(gap)], goal)
    return jnp.where(m.kind[gs.seg] >= Kind.DESCENT, m.x_dest[gs.seg], goal)


def _low_speed_rate(gp: GuidanceParams, rate, vx):
    """Descent-rate limit [m/s]: `rate` in forward flight, the emergency rate (about a third of
    the hover induced velocity, clear of the vortex ring state) below 15 m/s."""
    w = jnp.clip(jnp.abs(vx) / 15.0, 0.0, 1.0)
    return gp.emergency_rate + (rate - gp.emergency_rate) * w


def _stop_first(h, vx, decel):
    """Sink rate [m/s] of a land-now that reaches the ground no sooner than it stops: the height
    (at least 1 m) over the time the speed reference takes to reach 0 at `decel` [m/s^2]. A
    land-now begun in forward flight low down (the descent) otherwise touched down at 25 m/s
    ground speed; once slow, the land-now's own rates take over."""
    return jnp.maximum(h, 1.0) * decel / jnp.maximum(jnp.abs(vx), 1e-3)


def unlimited(speeds, n_cfg: int) -> EnvelopeLimits:
    """No envelope limits: the mission's speeds and rates everywhere (a hover mission, a test)."""
    inf = jnp.full((n_cfg, jnp.shape(speeds)[0]), jnp.inf)
    lo, hi = level_cells(speeds, np.ones(inf.shape, bool))
    return EnvelopeLimits(jnp.asarray(speeds), inf, inf, inf[:, 0], inf[:, 0], inf[:, 0], jnp.ones(n_cfg, bool),
                          jnp.asarray(lo), jnp.asarray(hi))


def level_cells(speeds, level) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) (n_cfg, n_sched) [m/s]: around each scheduled speed the speeds nearer it than
    its neighbours (the first open below, the last above), where configuration c flies level
    with margin there (``level`` (n_cfg, n_sched) bool); empty (inf, -inf) where it does not.
    A speed between two scheduled ones is judged by the nearer: a speed inside the schedule
    with no margin is a gap that envelope_excess measures (a deceleration to land must cross
    it), as it measures the speeds past the fastest."""
    speeds, level = np.asarray(speeds, np.float64), np.asarray(level, bool)
    mid = 0.5 * (speeds[1:] + speeds[:-1])
    lo = np.broadcast_to(np.concatenate([[-np.inf], mid]), level.shape)
    hi = np.broadcast_to(np.concatenate([mid, [np.inf]]), level.shape)
    return np.where(level, lo, np.inf), np.where(level, hi, -np.inf)


def envelope_at(env: EnvelopeLimits, config, v):
    """(largest climb, largest descent) [m/s] of configuration `config` at speed v [m/s]: the
    smaller of the two scheduled speeds around it (the envelope is known only there)."""
    n = env.speeds.shape[0]
    v = jnp.abs(v)
    i = jnp.clip(jnp.searchsorted(env.speeds, v, side="right", method="compare_all") - 1, 0, n - 1)
    j = jnp.where(v > env.speeds[i], jnp.minimum(i + 1, n - 1), i)
    return (jnp.minimum(env.climb[config, i], env.climb[config, j]),
            jnp.minimum(env.descent[config, i], env.descent[config, j]))


def speed_gap(env: EnvelopeLimits, config, vx):
    """() [m/s]: how far forward speed vx is from the nearest speed configuration `config` flies
    level with margin at (level_cells); 0 where it has margin, and for a configuration with
    margin nowhere (which has no envelope to be in a gap of)."""
    v = jnp.abs(vx)
    gap = jnp.min(jnp.maximum(jnp.maximum(env.cell_lo[config] - v, v - env.cell_hi[config]), 0.0))
    return jnp.where(env.margin[config], gap, 0.0)


def envelope_excess(env: EnvelopeLimits, config, vx, climb):
    """() [m/s]: how far beyond configuration `config`'s envelope a flight at forward speed vx
    and climb rate `climb` [m/s] is: its speed over the fastest with margin, or its speed's
    distance from the nearest with margin inside a gap (level_cells), or its climb or descent
    rate over the largest at that speed (envelope_at); 0 inside; inf for a configuration with
    margin nowhere (its limits are the mission's, EnvelopeLimits)."""
    up, down = envelope_at(env, config, vx)
    speed = jnp.maximum(jnp.maximum(jnp.abs(vx) - env.speed_max[config], 0.0), speed_gap(env, config, vx))
    excess = jnp.maximum(speed, jnp.maximum(climb - up, -climb - down))
    return jnp.where(env.margin[config], excess, jnp.inf)


def _divert(gp: GuidanceParams, gs: GuidanceState, x, h, vx, config):
    """En route at the fastest speed the configuration has margin at; before the descent, slow
    to the speed it descends at with margin, then descend there at its rate."""
    m, env = gp.mission, gp.envelope
    speed = jnp.minimum(jnp.max(m.speed), env.speed_max[config])
    v_down = jnp.minimum(speed, env.descent_speed[config])
    d = gs.x_goal - x
    h_low = m.h[0]
    rate = jnp.minimum(jnp.max(m.rate), env.descent_rate[config])
    brake = BRAKE_FRACTION * gp.accel
    start = descent_distance(v_down, h - h_low, rate, brake)
    descend = jnp.abs(d) <= start
    # slowing to the descent speed at `brake` over the distance left before the descent
    v_route = jnp.minimum(speed, safe_math.sqrt(v_down * v_down + 2.0 * brake * jnp.maximum(jnp.abs(d) - start, 0.0)))
    # not low and fast: the descent levels off LOW_SPEED_HEIGHT s of the speed commanded above
    # the low hover height, which it reaches as it stops
    h_goal = jnp.where(descend, h_low + LOW_SPEED_HEIGHT * jnp.abs(gs.vx_cmd), gs.h_hold)
    final = (jnp.abs(d) < 3.0) & (jnp.abs(vx) < 0.5) & (h <= h_low + 1.0)
    sink = approach(h_goal - h, rate, BRAKE_FRACTION * gp.vert_accel, gp.k_alt)  # the nominal descent's capture
    climb_t = jnp.where(final, -gp.touchdown_rate, jnp.maximum(sink, -_low_speed_rate(gp, rate, vx)))
    return approach(d, v_route, brake, gp.k_pos), climb_t


def guidance_step(gp: GuidanceParams, gs: GuidanceState, x, h, vx, climb, t, dt, new_mode, contact, config=0):
    """One guidance update.

    x [m] along-track position, h [m] height, vx [m/s] forward speed, climb [m/s]; new_mode:
    the mitigation asked by the faults detected so far; contact: ground contact this step;
    config: the gain set flying (sim_jax.controller.configuration), whose envelope a divert and
    a land-now keep to. Returns (GuidanceState, Reference).
    """
    m = gp.mission
    mode = jnp.maximum(gs.mode, new_mode)
    entering = (mode == DIVERT) & (gs.mode != DIVERT)
    x_goal = jnp.where(entering, divert_goal(gp, gs, x, h), gs.x_goal)
    h_hold = jnp.where(entering, h, gs.h_hold)
    gs = gs._replace(mode=mode, x_goal=x_goal, h_hold=h_hold)

    vx_n, climb_n, seg_done, phase_n = _nominal(gp, gs, x, h, vx, climb, t, contact)
    vx_d, climb_d = _divert(gp, gs, x, h, vx, config)
    up, down = envelope_at(gp.envelope, config, gs.vx_cmd)
    # a land-now slows at the limit, but with a rotor lost at the planned deceleration: octo_vrpm
    # losing a rotor in cruise (50 m/s) lost control slowing at 0.5 m/s^2. A gap in the envelope
    # (no level margin at the speed commanded) it crosses at the limit: hexa_vp without rotor 1,
    # slowing at 0.125 m/s^2 through its gap at 10 m/s (a directional pole at +0.11 1/s there),
    # turned away and touched down at 10.8 m/s. Its sink is still planned on the share (the gap
    # ends before the speed does): hexa_vrpm, sinking as if it slowed at the limit all the way
    # from a gap at 20 m/s, 14 m up, touched down at 13.6 m/s
    planned = jnp.where((mode == LAND_NOW) & (config != 0), BRAKE_FRACTION * gp.accel, gp.accel)
    decel = jnp.where(speed_gap(gp.envelope, config, gs.vx_cmd) > 0.0, gp.accel, planned)
    land_rate = jnp.minimum(jnp.where(h > 10.0, gp.emergency_rate, gp.touchdown_rate), _stop_first(h, vx, planned))
    land_rate = jnp.minimum(land_rate, jnp.maximum(down, gp.touchdown_rate))
    # with a rotor lost, a land-now descends only once it is as slow as the divert descends
    # (EnvelopeLimits.descent_speed): hexa_vrpm without rotor 1, slowing from 50 m/s in the
    # 2.3 m/s descent its envelope allows there, ran rotor 3 into its windmill brake within 20 s
    # and was lost; slowing level first, it lands
    level_first = (config != 0) & (jnp.abs(gs.vx_cmd) > gp.envelope.descent_speed[config])
    land_rate = jnp.where(level_first, 0.0, land_rate)
    vx_t = jnp.select([mode == DIVERT, mode == LAND_NOW], [vx_d, 0.0], vx_n)
    # off the plan, the climb reference keeps inside the envelope at the speed commanded
    # (a touchdown's last metres excepted: the ground is reached at the touchdown rate)
    off_plan = jnp.clip(jnp.where(mode == DIVERT, climb_d, -land_rate), -jnp.maximum(down, gp.touchdown_rate), up)
    climb_t = jnp.where(mode == CONTINUE, climb_n, off_plan)
    phase = jnp.select(
        [mode == DIVERT, mode == LAND_NOW], [PHASE_CODE["divert"], PHASE_CODE["emergency_landing"]], phase_n
    )
    last = m.kind.shape[0] - 1
    seg = jnp.where(mode == CONTINUE, jnp.where(seg_done, jnp.minimum(gs.seg + 1, last), gs.seg), gs.seg)
    seg = jnp.where((mode != CONTINUE) & contact, last, seg)
    seg_t0 = jnp.where(seg != gs.seg, t, gs.seg_t0)
    phase = jnp.where(m.kind[seg] == Kind.DONE, PHASE_CODE["landed"], phase)
    phase = jnp.where((m.kind[seg] == Kind.DONE) & (m.kind[0] == Kind.HOVER), PHASE_CODE["hover"], phase)
    vx_cmd = gs.vx_cmd + jnp.clip(vx_t - gs.vx_cmd, -decel * dt, decel * dt)
    climb_cmd = gs.climb_cmd + jnp.clip(climb_t - gs.climb_cmd, -gp.vert_accel * dt, gp.vert_accel * dt)
    gs = gs._replace(seg=seg, seg_t0=seg_t0, vx_cmd=vx_cmd, climb_cmd=climb_cmd)
    return gs, Reference(vx_cmd, climb_cmd, phase)


def initial_guidance(h0: float = 0.0, dtype=jnp.float32) -> GuidanceState:
    z = jnp.zeros((), dtype)
    return GuidanceState(jnp.int32(0), z, z, z, jnp.int32(CONTINUE), z, z + h0)
