"""Saturation-aware control allocation: rotor commands that keep roll and pitch first, then
heave, then yaw, inside each rotor's command range and its drive's torque limit.

The LQI (sim_jax.controller) asks for rotor commands c_d. Where they are all inside their
bounds they are flown as they are. Where one is not, clipping it alone would change every
axis at once, roll and pitch included, and the vehicle loses attitude control exactly when it
needs it (a rotor lost in cruise, a derated drive in the climb). Instead the demand is split,
through the effectiveness E of the rotors on the heave, roll, pitch and yaw accelerations at
the scheduled trim and its pseudo-inverse P, into one command direction per axis (the
"redistributed" or cascaded pseudo-inverse, Bordignon and Durham 1995; the priorities of
Beyer et al., EuroGNC 2022, and of PX4's multicopter mixer):

1. roll and pitch, scaled by the largest a <= 1 for which some change of heave (along the
   heave direction P[:, heave]) brings every rotor inside its bounds: heave gives way to
   attitude;
2. heave, as close to its demand as the room left allows;
3. yaw, scaled by the largest factor that fits;
4. what the LQI asked beyond the four axes (rotor-speed regulation of redundant rotors, the
   null space of E), scaled likewise.

Each axis's delivered share is returned so that the LQI's integrators stop growing in a
direction the allocator could not deliver (conditional integration, the anti-windup of
Astrom and Hagglund). All closed form: vectorises.
"""
from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from sim_jax.linalg import matvec

HEAVE, ROLL, PITCH, YAW = 0, 1, 2, 3
AXES = ("heave", "roll", "pitch", "yaw")
SATURATED = 1.0 - 1e-4  # an axis delivered less than this share of its demand is saturated [-]
NEGLIGIBLE = 1e-5  # a command change below this moves nothing (float32 rounding of ~1) [rad or -]


UNBOUNDED = 1.0e6
"""[rad or -] The bounds of a rotor the configuration does not allocate: no ratio of the
allocation ever reaches them (commands are O(1), so room / change is at least 1e5, and every
ratio is clipped to 1), as infinite bounds did, but the derivative of room / change stays finite
(with infinite ones it was 0 x inf, NaN in every derivative through a rotor-out flight)."""
FAR = 1.0e12  # [-] a heave shift bound beyond any: UNBOUNDED over the smallest heave share (1e-5)


class AllocationParams(NamedTuple):
    """Per configuration and scheduled speed, as the LQI gains (sim_jax.controller)."""

    effect: jnp.ndarray  # (n_cfg, n_sched, 4, n_r) heave, roll, pitch, yaw acceleration per unit rotor command, rows of unit norm; 0 for rotors not allocated and for yaw once given up [-]
    inverse: jnp.ndarray  # (n_cfg, n_sched, n_r, 4) pseudo-inverse of effect [-]
    command: jnp.ndarray  # (n_cfg, n_sched, n_r) trim rotor commands [rad or -]
    torque: jnp.ndarray  # (n_cfg, n_sched, n_r) trim rotor shaft torque [N m]
    torque_slope: jnp.ndarray  # (n_cfg, n_sched, n_r) d torque / d command at trim [N m per rad or -]
    torque_limit: jnp.ndarray  # (n_cfg, n_sched, n_r) torque the drives give the rotor at trim speed [N m]
    acting: jnp.ndarray  # (n_cfg, n_r) bool: rotors the configuration allocates (turning, driven)


class Allocation(NamedTuple):
    command: jnp.ndarray  # (n_r,) allocated rotor commands
    delivered: jnp.ndarray  # (4,) bool: heave, roll, pitch, yaw each delivered in full


def command_bounds(c0, torque, slope, limit, capacity, cmd_min, cmd_max):
    """(lo, hi) (n_r,) rotor command bounds: the command range, narrowed where the drive's
    torque, linear in the command about the trim (torque + slope (c - c0)), would pass
    +/- capacity x limit (capacity: remaining torque fraction of each drive, 1 when healthy)."""
    room = capacity * limit
    step = jnp.where(slope > 0.0, slope, 1.0)
    up = jnp.where(slope > 0.0, c0 + (room - torque) / step, cmd_max)
    down = jnp.where(slope > 0.0, c0 + (-room - torque) / step, cmd_min)
    return jnp.maximum(down, cmd_min), jnp.minimum(up, cmd_max)


def _ratio(base, d, lo, hi):
    """Largest factor in [0, 1] for which base + factor d stays in [lo, hi] (0 where base is
    out); components below NEGLIGIBLE do not limit it."""
    moves = jnp.abs(d) > NEGLIGIBLE
    room = jnp.where(d > 0.0, hi - base, lo - base)
    safe = jnp.where(moves, d, 1.0)
    return jnp.clip(jnp.min(jnp.where(moves, room / safe, 1.0)), 0.0, 1.0)


def _heave_room(base, h, lo, hi):
    """(s_lo, s_hi, ok): the heave shifts s for which base + s h is inside [lo, hi], and
    whether the rotors that heave does not move are inside already."""
    pos, neg = h > NEGLIGIBLE, h < -NEGLIGIBLE
    safe = jnp.where(pos | neg, h, 1.0)
    a, b = (lo - base) / safe, (hi - base) / safe
    s_lo = jnp.max(jnp.where(pos, a, jnp.where(neg, b, -jnp.inf)))
    s_hi = jnp.min(jnp.where(pos, b, jnp.where(neg, a, jnp.inf)))
    still = ~(pos | neg)
    ok = jnp.all(jnp.where(still, (base >= lo) & (base <= hi), True))
    return s_lo, s_hi, ok & (s_lo <= s_hi)


def _tilt_share(c0, d, h, lo, hi):
    """Largest a in [0, 1] for which some s puts c0 + a d + s h inside [lo, hi] (0 where the
    trim is out already). Rotor i bounds s to [l_i - a g_i, u_i - a g_i] (g = d / h; l, u its
    bounds over h, ordered by h's sign); the intervals meet for every pair i, j where
    a (g_j - g_i) <= u_j - l_i. Rotors heave does not move bound a directly."""
    moves = jnp.abs(h) > NEGLIGIBLE
    safe = jnp.where(moves, h, 1.0)
    # a rotor heave does not move bounds no s: +-FAR, finite so that room / coef below has a
    # finite derivative (an infinite room gave 0 x inf)
    l = jnp.where(moves, jnp.minimum(lo - c0, hi - c0) / safe, -FAR)
    u = jnp.where(moves, jnp.maximum(lo - c0, hi - c0) / safe, FAR)
    g = jnp.where(moves, d / safe, 0.0)
    coef = g[None, :] - g[:, None]  # [i, j]: g_j - g_i
    room = u[None, :] - l[:, None]
    binding = coef > NEGLIGIBLE
    pairs = jnp.min(jnp.where(binding, room / jnp.where(binding, coef, 1.0), jnp.inf))
    alone = _ratio(c0, jnp.where(moves, 0.0, d), lo, hi)
    return jnp.clip(jnp.minimum(pairs, alone), 0.0, 1.0)


def allocate(effect, inverse, c0, c_d, lo, hi, acting) -> Allocation:
    """Rotor commands for the demand c_d (n_r,) about the trim c0 (n_r,), inside [lo, hi]
    (n_r,) for the acting rotors (others pass c_d through, clipped). effect (4, n_r) and
    inverse (n_r, 4) at the flight condition (AllocationParams)."""
    lo = jnp.where(acting, lo, -UNBOUNDED)
    hi = jnp.where(acting, hi, UNBOUNDED)
    dc = jnp.where(acting, c_d - c0, 0.0)
    v = matvec(effect, dc)
    d_heave = inverse[:, HEAVE] * v[HEAVE]
    d_tilt = inverse[:, ROLL] * v[ROLL] + inverse[:, PITCH] * v[PITCH]
    d_yaw = inverse[:, YAW] * v[YAW]
    d_rest = dc - d_heave - d_tilt - d_yaw
    h = inverse[:, HEAVE]

    # 1. roll and pitch: the largest share a for which some heave shift fits
    a_tilt = _tilt_share(c0, d_tilt, h, lo, hi)
    base = c0 + a_tilt * d_tilt
    # 2. heave: its demand, moved into the room the tilt left
    s_lo, s_hi, ok = _heave_room(base, h, lo, hi)
    s = jnp.where(ok, jnp.clip(v[HEAVE], s_lo, s_hi), v[HEAVE])
    base = base + s * h
    # 3. yaw, 4. the rest, each scaled to fit
    a_yaw = _ratio(base, d_yaw, lo, hi)
    base = base + a_yaw * d_yaw
    base = base + _ratio(base, d_rest, lo, hi) * d_rest
    command = jnp.clip(jnp.where(acting, base, c_d), lo, hi)
    heave_ok = jnp.abs(s - v[HEAVE]) <= (1.0 - SATURATED) * jnp.maximum(jnp.abs(v[HEAVE]), 1e-6)
    inside = jnp.all((c_d >= lo) & (c_d <= hi))
    delivered = jnp.stack([heave_ok, a_tilt >= SATURATED, a_tilt >= SATURATED, a_yaw >= SATURATED])
    return Allocation(jnp.where(inside, c_d, command), delivered | inside)
