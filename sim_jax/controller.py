"""LQI flight controller (paper section III.B.2, Fig. 5), gain-scheduled on the commanded forward
speed, with one gain set per rotor-out configuration.

Controls: the quadrotors keep the helicopter-style controls of SIMPLI-FLYD (collective,
longitudinal, lateral, pedal) mapped to rotor collectives by a mixer; the hexa- and octocopters
command each rotor directly (collective pitch, or the rotor speed reference over nominal for
variable-RPM rotors), so the LQI itself allocates the load over the rotors, and a rotor-out gain
set simply has no column for the rotors it lost. Tracked with integral action: forward inertial
speed and climb rate (from guidance), lateral position and heading (regulated to zero). All other
states (body velocities, rates, attitudes, flapping, and for variable RPM the rotor speeds and the
motors' speed-loop integrators) are regulated about the trim point of the scheduled speed. Gains
come from sim_jax.lqi (SciPy's CARE solver, float64), designed in vehicles.configurations.

Configuration 0 is the intact vehicle; configuration 1 + i is "rotor i lost". The vehicle step
selects it from the detected faults (sim_jax.vehicle), so it is one compiled program.
"""
from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from sim_jax.airframe import body_to_ned
from sim_jax.linalg import matvec
from sim_jax.plant import Mech

N_TRACKED = 4  # forward speed, climb rate, lateral position, heading


class ControlParams(NamedTuple):
    speeds: jnp.ndarray  # (n_sched,) forward speeds of the schedule [m/s]
    u_trim: jnp.ndarray  # (n_cfg, n_sched, n_u) trim controls [rad or -]
    x_trim: jnp.ndarray  # (n_cfg, n_sched, n_x) trim of the regulated state vector (regulated_state + extra)
    gain: jnp.ndarray  # (n_cfg, n_sched, n_u, n_x + 4) LQI gain [control per state unit]
    mixer: jnp.ndarray  # (n_rotors, n_u) rotor command per control [-]
    cmd_min: jnp.ndarray  # () lowest rotor command: collective [rad] or speed over nominal [-]
    cmd_max: jnp.ndarray  # () highest rotor command
    integ_limit: jnp.ndarray  # (4,) anti-windup bound of each integrator [m, m, m s, rad s]
    rotor_off: jnp.ndarray  # (n_cfg, n_rotors) bool: rotor commanded to rest (speed 0) in each configuration
    fixed_pitch: jnp.ndarray  # (n_rotors,) blade pitch of variable-RPM rotors [rad] (unused otherwise)


def regulated_state(m: Mech) -> jnp.ndarray:
    """(10 + 2 n_rotors,) = u, v, w, p, q, r, phi, theta, psi, y (east), flap (n_rotors x 2)."""
    b = m.body
    return jnp.concatenate([b.vel, b.rates, b.euler, b.pos[1:2], m.flap.reshape(-1)])


def tracked_outputs(m: Mech) -> jnp.ndarray:
    """(4,) forward inertial speed [m/s], climb rate [m/s], east position [m], heading [rad]."""
    v_ned = body_to_ned(m.body.euler) @ m.body.vel
    return jnp.stack([v_ned[0], -v_ned[2], m.body.pos[1], m.body.euler[2]])


def configuration(cp: ControlParams, lost) -> jnp.ndarray:
    """() int32 gain set for the rotors lost so far (lost (n_rotors,) bool): 0 intact, 1 + i for
    rotor i; with several lost, the lowest one's (there are no sets for double failures)."""
    if cp.gain.shape[0] == 1:
        return jnp.int32(0)
    return jnp.where(jnp.any(lost), 1 + jnp.argmax(lost), 0).astype(jnp.int32)


def _hat_weights(speeds, v):
    """(n_sched,) linear-interpolation weights of v over the schedule (v clipped to its range)."""
    v = jnp.clip(v, speeds[0], speeds[-1])
    left = jnp.concatenate([speeds[:1] - 1.0, speeds[:-1]])
    right = jnp.concatenate([speeds[1:], speeds[-1:] + 1.0])
    up = jnp.clip((v - left) / (speeds - left), 0.0, 1.0)
    down = jnp.clip((right - v) / (right - speeds), 0.0, 1.0)
    return jnp.minimum(up, down)


def _blend(w, rows):
    """w[0] rows[0] + w[1] rows[1] (one row: w[0] rows[0]), written out: a two-term weighted sum
    as a reduction is slower on the CPU than the add."""
    return w[0] * rows[0] if w.shape[0] == 1 else w[0] * rows[0] + w[1] * rows[1]


def control_law(cp: ControlParams, integ, m: Mech, extra, ref_vx, ref_climb, dt, config):
    """One LQI update. extra: the regulated states beyond regulated_state(m) (variable RPM: rotor
    speeds and speed integrators; empty otherwise); config: the gain set (configuration()).
    Returns (new integrator state (4,), rotor commands (n_rotors,) [rad or -], controls (n_u,))."""
    x = jnp.concatenate([regulated_state(m), extra])
    y = tracked_outputs(m)
    # schedule on the reference speed: the trim of the commanded flight condition is the
    # operating point, so the proportional path drives the vehicle towards it. Only the two
    # schedule points around the speed have weight, so only they are blended (the same sum as
    # over all points up to rounding: the compiler may fuse the two-term sum into an FMA)
    w = _hat_weights(cp.speeds, ref_vx)
    n_s = cp.speeds.shape[0]
    i = jnp.clip(jnp.searchsorted(cp.speeds, ref_vx, side="right", method="compare_all") - 1, 0, max(n_s - 2, 0))
    pair = jnp.stack([i, jnp.minimum(i + 1, n_s - 1)]) if n_s > 1 else jnp.zeros(1, jnp.int32)
    w2 = w[pair]
    k, x_trim, u_trim = (_blend(w2, table[config, pair]) for table in (cp.gain, cp.x_trim, cp.u_trim))
    n_x = x.shape[0]
    u = u_trim - matvec(k[:, :n_x], x - x_trim) - matvec(k[:, n_x:], integ)
    err = y - jnp.stack([ref_vx, ref_climb, 0.0 * ref_vx, 0.0 * ref_vx])
    integ = jnp.clip(integ + err * dt, -cp.integ_limit, cp.integ_limit)
    command = jnp.clip(matvec(cp.mixer, u), cp.cmd_min, cp.cmd_max)
    return integ, jnp.where(cp.rotor_off[config], 0.0, command), u  # a variable-RPM rotor off: stopped
