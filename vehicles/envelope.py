"""The degraded flight envelope of each rotor-out configuration: at which speeds and climb or
descent rates it flies steadily with margin.

At every scheduled speed, the configuration's level trim (its design point) and trims climbing
and descending at fractions of the mission's rates, searched outwards from level flight until
the first one that fails, are each judged by its margins:

1. ``trim``: the trim converges (force and moment residual below the design's tolerance), and
   the design found one it could fly there (vehicles.configurations.Design.trimmed);
2. ``command``: every running rotor's command inside the middle 90 % of its range (the issue's
   margin; Vahana's allocation also keeps rotor thrust within ~1.4 x the hover average);
3. ``torque``: every running rotor's shaft torque within 90 % of its drive's limit, both ways
   (a variable-RPM rotor in a descent is braked by its motor: past the limit it runs away);
4. ``attitude``: the trim's roll and pitch within MAX_TRIM_ATTITUDE;
5. ``moment``: from the trim, the running rotors can still give ROLL_PITCH_MARGIN of roll and
   pitch acceleration both ways (and YAW_MARGIN of yaw where the configuration keeps yaw),
   inside the command range;
6. ``stability``: the gains the controller flies there (blended along the schedule's climb
   axis, vehicles.configurations; its end cells' beyond it) stabilise the linearisation.

What is recorded per speed: whether level flight has margin, the largest climb and descent
rate that do, and the first failing margin each way (the report's figure). The divert and the
land-now fly inside it (sim_jax.guidance); the nominal mission is flown as planned.
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from sim_jax.controller import hat_weights
from sim_jax.lqi import closed_loop_poles
from sim_jax.trim import TrimPoint, converged, TrimSetup, guess_from, trim_level

RANGE_MARGIN = 0.9  # share of the command range and of the torque limit a trim may use [-]
# EST: the LQI's largest acceptable attitude deviation (0.1 rad, Bryson's rule in
# vehicles.configurations) corrected within ~1 s needs 2 x 0.1 / 1^2 = 0.2 rad/s^2; heading,
# last in the allocator's priorities, the same 0.1 rad within ~4.5 s: 0.01 rad/s^2 (rotor torque
# reaction is a weak yaw control: the intact octocopter has 0.07-0.13 rad/s^2)
ROLL_PITCH_MARGIN = 0.2  # [rad/s^2]
YAW_MARGIN = 0.01  # [rad/s^2]
STABLE = 1e-3  # [1/s] largest real part of a closed-loop pole taken as stable (neutral modes: unregulated position, a stopped rotor's speed integrator)
BEYOND = 0.5  # of the mission's climb (descent) rate: how far past the design's last climb cell
#   the envelope searches (search_rates)
AXIS_ROWS = (2, 3, 4, 5)  # heave, roll, pitch, yaw accelerations (w, p, q, r dot) in the regulated state
MAX_TRIM_ATTITUDE = np.radians(20.0)  # [rad] steepest steady roll or pitch with margin: the
# classifier's critical attitude (det.classify.Thresholds.critical_attitude), so that a divert
# flown inside the envelope is not judged critical for its trim (octo_vrpm descends at 50 m/s
# pitched 22 deg nose down)
WINDMILL_SPEED = 1.0  # [rad/s] an undriven rotor slower than this in trim is taken as stopped
FLAP = 10  # index of the first rotor's flapping in the regulated state (controller.regulated_state)
MARGINS = ("ok", "trim", "command", "torque", "attitude", "moment", "stability", "no strategy")


class Envelope(NamedTuple):
    """One configuration's envelope at the scheduled speeds."""

    speeds: np.ndarray  # (n,) [m/s]
    level: np.ndarray  # (n,) bool: level flight with margin
    climb: np.ndarray  # (n,) largest climb rate with margin [m/s] (0 where only level flight, or none)
    descent: np.ndarray  # (n,) largest descent rate with margin [m/s]
    climb_limit: tuple[str, ...]  # (n,) the margin that stopped the climb search (MARGINS; "ok": none did)
    descent_limit: tuple[str, ...]  # (n,) likewise for the descent
    level_limit: tuple[str, ...]  # (n,) the margin level flight fails ("ok" where it has margin)


def acting_rotors(st: TrimSetup) -> np.ndarray:
    """(n_r,) bool: rotors driven and commanded by the configuration."""
    acting = np.asarray(st.on) > 0
    if np.shape(st.mixer)[1] == len(st.on):
        acting &= np.asarray(st.free) > 0
    return acting


def rotor_effectiveness(tp: TrimPoint, st: TrimSetup, omega_nominal: float) -> np.ndarray:
    """(4, n_r) heave [m/s^2], roll, pitch, yaw [rad/s^2] accelerations per unit rotor command at
    the trim (collective [rad]: B through the mixer; rpm [speed over nominal]: the rotor-speed
    columns of A times the nominal speed); zero columns for rotors not driven."""
    n_r = len(st.on)
    acting = acting_rotors(st)
    rows = list(AXIS_ROWS)
    if st.rpm is None:
        e = tp.b[rows] @ np.linalg.pinv(np.asarray(st.mixer))
    else:
        base = tp.a.shape[0] - 2 * n_r
        e = tp.a[np.ix_(rows, base + np.arange(n_r))] * omega_nominal
    return e * acting[None, :]


def still_flapping(tp: TrimPoint, st: TrimSetup) -> np.ndarray:
    """(n_x,) bool: the flapping states (controller.regulated_state) of rotors not driven and
    stopped in the trim (slower than WINDMILL_SPEED). A stopped rotor's tip-path plane moves no
    load (its rows of A into the body are zero) and its flapping model, made for a turning
    rotor, has a spurious pole there (+0.59 1/s for hexa_vp's rotor 1 at 10 m/s): the design
    neither regulates it nor counts it (vehicles.configurations)."""
    n_r = len(st.on)
    still = (np.asarray(st.on) == 0) & (np.asarray(tp.mech.omega)[:n_r] <= WINDMILL_SPEED)
    mask = np.zeros(tp.a.shape[0], bool)
    for i in np.flatnonzero(still):
        mask[FLAP + 2 * i: FLAP + 2 * i + 2] = True
    return mask


def _moment_room(e: np.ndarray, c: np.ndarray, lo: float, hi: float, axis: int) -> float:
    """Smallest of the + and - accelerations about `axis` [rad/s^2] the acting rotors give from
    commands c inside [lo, hi], along the minimum-norm command direction of that axis alone."""
    p = np.linalg.pinv(e, rcond=1e-6)[:, axis]
    moving = np.abs(p) > 1e-12
    if not np.any(moving):
        return 0.0
    up = np.where(p > 0, (hi - c) / np.where(moving, p, 1.0), (lo - c) / np.where(moving, p, 1.0))
    down = np.where(p > 0, (c - lo) / np.where(moving, p, 1.0), (c - hi) / np.where(moving, p, 1.0))
    return float(max(0.0, min(np.min(up[moving]), np.min(down[moving]))))


def judge(tp: TrimPoint, st: TrimSetup, gain: np.ndarray, yaw: bool, cmd_range: tuple[float, float],
          torque_limit, omega_nominal: float) -> str:
    """The first margin (MARGINS) a trim fails, "ok" where it has them all."""
    if not converged(tp):
        return "trim"
    n_r = len(st.on)
    running = np.asarray(st.on) > 0
    lo, hi = cmd_range
    pad = 0.5 * (1.0 - RANGE_MARGIN) * (hi - lo)
    c = np.asarray(st.mixer) @ tp.controls
    if np.any((c[running] < lo + pad) | (c[running] > hi - pad)):
        return "command"
    limit = np.asarray(torque_limit(np.asarray(tp.mech.omega)[:n_r]), float)
    if np.any(np.abs(tp.rotor_torque[running]) > RANGE_MARGIN * limit[running]):
        return "torque"
    if np.max(np.abs(np.asarray(tp.mech.body.euler[:2]))) > MAX_TRIM_ATTITUDE:
        return "attitude"
    e = rotor_effectiveness(tp, st, omega_nominal)
    if not yaw:
        e = e[:3]
    need = (ROLL_PITCH_MARGIN, ROLL_PITCH_MARGIN) + ((YAW_MARGIN,) if yaw else ())
    if any(_moment_room(e, c, lo, hi, 1 + k) < m for k, m in enumerate(need)):
        return "moment"
    moving = ~still_flapping(tp, st)
    a, b, c = tp.a[np.ix_(moving, moving)], tp.b[moving], tp.c[:, moving]
    if np.max(closed_loop_poles(a, b, c, gain[:, np.concatenate([moving, np.ones(4, bool)])]).real) > STABLE:
        return "stability"
    return "ok"


def _search(trim, judge_at, tp0: TrimPoint, rates: tuple[float, ...]) -> tuple[float, str]:
    """Largest of `rates` (increasing magnitude, one sign) whose trim has margin, continuing
    from tp0; and the margin that stopped the search ("ok": none did)."""
    best, guess = 0.0, guess_from(tp0)
    for rate in rates:
        tp = trim(rate, guess)
        verdict = judge_at(tp)
        if verdict != "ok":
            return best, verdict
        best, guess = abs(rate), guess_from(tp)
    return best, "ok"


def search_rates(climbs: tuple[float, ...], rate: float, sign: float) -> tuple[float, ...]:
    """The climb (sign +1) or descent (-1) rates [m/s] the envelope searches, outwards: the
    design's own climb cells on that side (Design.climbs), whose trims are judged as they are,
    then one BEYOND x the mission's rate past the last."""
    own = sorted((c for c in climbs if sign * c > 0.0), key=abs)
    return tuple(own) + ((own[-1] if own else 0.0) + sign * BEYOND * rate,)


def flown_gain(climbs: tuple[float, ...], gains: tuple[np.ndarray, ...], rate: float) -> np.ndarray:
    """The gain the controller flies at climb rate `rate` [m/s]: the climb axis's gains
    blended with the kernel's own weights (sim_jax.controller.hat_weights), the end ones beyond
    it; in float64."""
    with jax.enable_x64(True):
        weights = np.asarray(hat_weights(jnp.asarray(climbs, jnp.float64), jnp.float64(rate)))
    return np.tensordot(weights, np.stack(gains), axes=1)


def envelope(design, setups: tuple[TrimSetup, ...], cfg, pp, rho: float, cmd_range: tuple[float, float],
             torque_limit, omega_nominal: float, climb_rate: float, descent_rate: float) -> Envelope:
    """The envelope of one configuration (vehicles.configurations.Design, flown with `setups`
    at its scheduled speeds; none for a configuration no strategy trims)."""
    speeds = np.array([tp.speed for tp in design.points])
    n = speeds.size
    if not setups:
        none = ("no strategy",) * n
        return Envelope(speeds, np.zeros(n, bool), np.zeros(n), np.zeros(n), none, none, none)
    level, climb, descent, c_lim, d_lim, l_lim = [], [], [], [], [], []
    for tp0, st, row, cells, yaw, own in zip(design.points, setups, design.climb_gains, design.climb_points,
                                             design.yaw_kept, design.trimmed):
        def judge_at(tp, st=st, row=row, yaw=yaw):
            return judge(tp, st, flown_gain(design.climbs, row, tp.climb), yaw, cmd_range, torque_limit, omega_nominal)

        def trim(rate, guess, st=st, v=tp0.speed, cells=cells):
            """The design's trim at `rate` where it has its own (not one nearer level flown
            there), else one with the design's allocation."""
            own = [tp for tp in cells if tp.climb == rate]
            return own[0] if own else trim_level(cfg, pp, st, rho, v, guess, climb=rate)

        verdict = judge_at(tp0) if own else "trim"  # a borrowed trim is a slower speed's
        l_lim.append(verdict)
        level.append(verdict == "ok")
        if verdict != "ok":
            climb.append(0.0), descent.append(0.0), c_lim.append(verdict), d_lim.append(verdict)
            continue
        up, why_up = _search(trim, judge_at, tp0, search_rates(design.climbs, climb_rate, 1.0))
        down, why_down = _search(trim, judge_at, tp0, search_rates(design.climbs, descent_rate, -1.0))
        climb.append(up), descent.append(down), c_lim.append(why_up), d_lim.append(why_down)
    return Envelope(speeds, np.array(level), np.array(climb), np.array(descent), tuple(c_lim), tuple(d_lim),
                    tuple(l_lim))
