"""LQI flight controller (paper section III.B.2, Fig. 5), gain-scheduled on the commanded forward
speed and climb rate, with one gain set per rotor-out configuration.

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

The LQI's rotor commands go through sim_jax.allocation, which keeps roll and pitch first, then
heave, then yaw, inside each rotor's command range and its drive's torque limit; an integrator
whose axis the allocator could not deliver stops growing.
"""
from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from sim_jax import allocation as al
from sim_jax.airframe import body_to_ned
from sim_jax.linalg import matvec
from sim_jax.plant import Mech

N_TRACKED = 4  # forward speed, climb rate, lateral position, heading
INTEGRATOR_AXES = (al.PITCH, al.HEAVE, al.ROLL, al.YAW)  # the axis each tracked output's integrator acts through


class ControlParams(NamedTuple):
    speeds: jnp.ndarray  # (n_sched,) forward speeds of the schedule [m/s]
    climbs: jnp.ndarray  # (n_climb,) climb rates of the schedule [m/s] (negative: descent)
    u_trim: jnp.ndarray  # (n_cfg, n_sched, n_climb, n_u) trim controls [rad or -]
    x_trim: jnp.ndarray  # (n_cfg, n_sched, n_climb, n_x) trim of the regulated state vector (regulated_state + extra)
    gain: jnp.ndarray  # (n_cfg, n_sched, n_climb, n_u, n_x + 4) LQI gain [control per state unit]
    mixer: jnp.ndarray  # (n_rotors, n_u) rotor command per control [-]
    cmd_min: jnp.ndarray  # () lowest rotor command: collective [rad] or speed over nominal [-]
    cmd_max: jnp.ndarray  # () highest rotor command
    integ_limit: jnp.ndarray  # (4,) anti-windup bound of each integrator [m, m, m s, rad s]
    rotor_off: jnp.ndarray  # (n_cfg, n_rotors) bool: rotor each configuration does without: a variable-RPM one commanded to rest (speed 0), a collective-pitch one to no thrust (sim_jax.vehicle)
    fixed_pitch: jnp.ndarray  # (n_rotors,) blade pitch of variable-RPM rotors [rad] (unused otherwise)
    allocation: al.AllocationParams  # rotor effectiveness and torque bounds of each configuration
    heading_linear: jnp.ndarray  # (n_cfg, n_sched) heading error each configuration's gains act on at each speed [rad] (heading_frame; 0 where yaw is given up)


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


def hat_weights(speeds, v):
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


def _around(grid, v):
    """(indices (2,) or (1,), weights) of the one or two grid points whose hats cover v."""
    w = hat_weights(grid, v)
    n = grid.shape[0]
    i = jnp.clip(jnp.searchsorted(grid, v, side="right", method="compare_all") - 1, 0, max(n - 2, 0))
    pair = jnp.stack([i, jnp.minimum(i + 1, n - 1)]) if n > 1 else jnp.zeros(1, jnp.int32)
    return pair, w[pair]


U, V, PHI, THETA, PSI, Y = 0, 1, 6, 7, 8, 9  # indices in regulated_state


def heading_frame(x, x_trim, integ, linear):
    """The LQI's horizontal errors seen from the vehicle's heading (Brescianini and D'Andrea's
    tilt-prioritised control, ArduPilot's accel_to_lean_angles). The schedule is trimmed flying
    north at heading 0 and its design model already knows, to first order, what a small heading
    error does; a heading error beyond `linear` [rad] (the design's, 0 for a configuration that
    gave up yaw) it does not know. By that excess, the trim's body velocity and its thrust tilt
    (towards the flight path) are rotated, and the path-frame position error (along-track: the
    speed integrator, cross-track: y) is turned into forward and lateral, while the gains see
    the heading error clipped to `linear`. A vehicle that turns (yaw given up, a quadrotor
    spinning after a rotor loss) then tilts towards its path; with |heading| <= linear nothing
    changes. The cross-track integrator has no along-track twin: only its lateral part
    (cos of the excess) acts. Returns (x, x_trim, integ) for the gains."""
    psi = jnp.arctan2(jnp.sin(x[PSI]), jnp.cos(x[PSI]))
    kept = jnp.clip(psi, -linear, linear)
    c, s = jnp.cos(psi - kept), jnp.sin(psi - kept)

    def turn(a, b):  # a path-frame (north, east) pair in heading axes
        return c * a + s * b, c * b - s * a

    u_t, v_t = turn(x_trim[U], x_trim[V])
    fwd, right = turn(-x_trim[THETA], x_trim[PHI])  # thrust tilt: nose-down pitch is forward
    x_trim = x_trim.at[U].set(u_t).at[V].set(v_t).at[THETA].set(-fwd).at[PHI].set(right)
    along, lateral = turn(integ[0], x[Y])
    return x.at[Y].set(lateral).at[PSI].set(kept), x_trim, jnp.stack([along, integ[1], c * integ[2], integ[3]])


def control_law(cp: ControlParams, integ, m: Mech, extra, ref_vx, ref_climb, dt, config, capacity):
    """One LQI update. extra: the regulated states beyond regulated_state(m) (variable RPM: rotor
    speeds and speed integrators; empty otherwise); config: the gain set (configuration());
    capacity (n_rotors,): the torque fraction each rotor's drives are known to have left (1
    healthy). Returns (new integrator state (4,), rotor commands (n_rotors,) [rad or -], the
    trim's roll and pitch (2,) [rad] the gains fly towards, in the heading frame)."""
    x = jnp.concatenate([regulated_state(m), extra])
    y = tracked_outputs(m)
    # schedule on the reference speed and climb rate: the trim of the commanded flight
    # condition is the operating point, so the proportional path drives the vehicle towards it
    # (scheduled on the measured climb rate, the trims' slope with it is a feedback the design
    # does not see). Only the two schedule points around each have weight, so only they are
    # blended (the same sum as over all points up to rounding: the compiler may fuse the
    # two-term sum into an FMA); the allocator's tables are level flight's
    pair, w2 = _around(cp.speeds, ref_vx)
    c_pair, wc = _around(cp.climbs, ref_climb)
    k, x_trim, u_trim = (_blend(w2, jnp.stack([_blend(wc, table[config, j][c_pair]) for j in pair]))
                         for table in (cp.gain, cp.x_trim, cp.u_trim))
    ap = cp.allocation
    effect, inverse, c0, torque, slope, limit = (_blend(w2, table[config, pair]) for table in (
        ap.effect, ap.inverse, ap.command, ap.torque, ap.torque_slope, ap.torque_limit))
    n_x = x.shape[0]
    x, x_trim, integ_h = heading_frame(x, x_trim, integ, _blend(w2, cp.heading_linear[config, pair]))
    u = u_trim - matvec(k[:, :n_x], x - x_trim) - matvec(k[:, n_x:], integ_h)
    lo, hi = al.command_bounds(c0, torque, slope, limit, capacity, cp.cmd_min, cp.cmd_max)
    alloc = al.allocate(effect, inverse, c0, matvec(cp.mixer, u), lo, hi, ap.acting[config])
    err = y - jnp.stack([ref_vx, ref_climb, 0.0 * ref_vx, 0.0 * ref_vx])
    grown = jnp.clip(integ + err * dt, -cp.integ_limit, cp.integ_limit)
    # anti-windup: an integrator whose axis the allocator cut may shrink but not grow
    free = alloc.delivered[jnp.array(INTEGRATOR_AXES)] | (jnp.abs(grown) <= jnp.abs(integ))
    integ = jnp.where(free, grown, integ)
    command = jnp.clip(alloc.command, cp.cmd_min, cp.cmd_max)
    trim_tilt = jnp.stack([x_trim[PHI], x_trim[THETA]])
    # a variable-RPM rotor off: stopped (collective pitch: sim_jax.vehicle)
    return integ, jnp.where(cp.rotor_off[config], 0.0, command), trim_tilt
