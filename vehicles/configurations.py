"""Rotor-out configurations of a multicopter and the LQI gain set designed for each.

Configuration 0 is the intact vehicle. A vehicle with one motor per rotor (hexa- and
octocopters) also gets configuration 1 + i, "rotor i lost", designed the same way as the intact
one: trimmed at every scheduled speed with rotor i stopped, linearised, and an LQI computed on
the rotors still turning. Where the layout cannot be trimmed that way, the literature's remedies
are tried in order (McKay, Niemiec, Gandhi 2018; Du, Quan, Cai 2015; Mueller, D'Andrea 2014):

1. ``rotor out``: the other rotors carry the vehicle, every axis controlled;
2. ``opposite off``: the opposite rotor is switched off as well, every axis controlled;
3. ``yaw given up``: the yaw equation dropped from the trim and the heading and yaw rate from
   the design model (the vehicle may turn slowly about its thrust), first with the other rotors
   all running, then with the opposite one switched off too. Only where it must be: at each
   scheduled speed the trim with every axis is tried first and kept where it is flyable
   (Design.yaw_kept). McKay, Niemiec and Gandhi's PNPNPN hexacopter trims in forward flight
   after a rotor loss although it cannot in hover, and so do ours: hexa_vrpm without rotor 1
   keeps yaw from 30 m/s; given up there, its gains without heading feedback left a
   directional mode unstable in forward flight (the envelope's "stability" margin);
4. ``untrimmable``: none of these trims with every command in range: the intact gains fly on.

The first strategy that trims at every scheduled speed is taken. Where none does, the first
that trims in hover is, for the speeds it can fly (Design.trimmed): a speed it cannot borrows
the trim and gains of the fastest flyable speed below it, which the envelope marks as without
level margin (vehicles.envelope), so the divert and land-now keep below it. McKay, Niemiec and Gandhi find configurations that hold in hover and
not at every forward speed; hexa_vrpm_ppnnpn without rotor 6 trims up to 40 m/s and at 50 m/s
only by braking rotor 4 with 1.35 x its drive's torque.

A lost variable-RPM rotor is not stopped in the design: undriven, it freewheels, windmilling in
forward flight with real thrust (about the others' at cruise), so its trim speed is found from
"no shaft torque" and its speed stays a state of the design model (sim_jax.trim).

Each configuration is scheduled on speed and climb rate: at every scheduled speed, trims
climbing and descending at fractions of the mission's rates (CLIMB_FRACTIONS), continued outwards
from level flight, each with its own LQI. Level-flight gains do not hold in a descent: the intact
octocopter's at 40 m/s leave a pole at +0.09 1/s in the mission's 4.6 m/s descent, one with a
rotor lost +2.6 1/s at 50 m/s. A climb cell whose trim or LQI fails flies the cell nearer level.

Each configuration's trims are continued from speed to speed in CONTINUATION_STEPS sub-steps:
the redundant rotors' allocation (sim_jax.trim) has more than one optimum, and a whole schedule
step lets it jump to another. On a mirror-symmetric vehicle (mirror_partners) a lost rotor whose
partner was designed already is designed from the mirror image of the partner's trims, each
checked to be that image (MIRROR_TOLERANCE): the octocopter designs 4 of its 8 rotor-out
configurations in 2.5 s each instead of 5-7 s.

A strategy is accepted when its trim converges at every scheduled speed with every running rotor's
command in range and its torque within its drive's limit (IRP, or the peak torque), the rotors
still running command heave, roll, pitch (and yaw) independently (authority()), and its closed
loop is stable at every one. The mitigation of each
configuration (divert, or land now once yaw is lost) joins the fault's own in the vehicle step.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from sim_jax import guidance
from sim_jax.allocation import YAW
from sim_jax.lqi import closed_loop_poles, lqi_gain
from sim_jax.trim import YAW_RESIDUAL, converged, TrimPoint, TrimSetup, guess_from, trim_level
from vehicles.envelope import WINDMILL_SPEED, acting_rotors, rotor_effectiveness, still_flapping

# LQI weights by Bryson's rule: largest acceptable deviation of each regulated quantity.
MAX_DEV_STATE = (1.0, 1.0, 0.5, 0.3, 0.3, 0.3, 0.1, 0.1, 0.1, 3.0)  # u v w [m/s] p q r [rad/s] phi theta psi [rad] y [m]
MAX_DEV_INTEG = (5.0, 2.0, 10.0, 1.0)  # integral of: speed error [m], climb error [m], y [m s], psi [rad s]
MAX_CONTROL = (0.02, 0.01, 0.01, 0.02)  # quadrotor mixer: collective, longitudinal, lateral, pedal [rad]
MAX_ROTOR_COMMAND = {"collective": 0.02, "rpm": 0.03}  # per-rotor: collective [rad], speed over nominal [-]
MIN_AUTHORITY = 0.005  # smallest accepted authority() [-]: below it the LQI needs gains >200x larger on the weak combination
PSI, R_RATE = 8, 5  # indices of heading and yaw rate in the regulated state
RCOND = 1e-3  # pseudo-inverse cut of the allocation's effectiveness (rows of unit norm) [-]

CLIMB_FRACTIONS = (-1.0, -0.5, 0.0, 0.5, 1.0)  # the climb axis: of the mission's descent (<0) and climb rates
CONTINUATION_STEPS = 4  # trims per schedule step that carry a configuration's allocation from one speed to the next
MIRROR_TOLERANCE = 1e-3  # largest change of any trim unknown [rad or -] from the mirror image of its partner's
#   trim for a configuration to be taken as that trim's mirror image (design_all): the allocation stops
#   on its step (sim_jax.trim.KKT_TOLERANCE), which leaves its point ~1e-5 off where the cost is flat
#   along the trim manifold (octo_vrpm rotor 5 lost, 50 m/s: 9.4e-6); another optimum is ~0.1 away
CONTINUATION_TOLERANCE = 1e-4  # allocation tolerance of the trims between scheduled speeds [rad or -]: they
#   only carry the allocation along its branch (the scheduled speed's own trim converges fully)


def climb_axis(climb_rate: float, descent_rate: float) -> tuple[float, ...]:
    """The schedule's climb rates [m/s], descents negative, level flight in the middle."""
    return tuple(f * (descent_rate if f < 0 else climb_rate) for f in CLIMB_FRACTIONS)


MITIGATION = {"nominal": guidance.CONTINUE, "rotor out": guidance.DIVERT, "opposite off": guidance.DIVERT,
              "yaw given up": guidance.LAND_NOW, "untrimmable": guidance.LAND_NOW}


@dataclass(frozen=True)
class Design:
    """One configuration's gain schedule."""

    lost: int | None  # 0-based rotor lost (None: intact)
    strategy: str  # key of MITIGATION
    off: tuple[int, ...]  # rotors without thrust: the lost one, and the opposite one if switched off
    points: tuple[TrimPoint, ...]  # trim at each scheduled speed
    gains: tuple[np.ndarray, ...]  # (n_u, n_x + 4) at each scheduled speed
    poles: tuple[np.ndarray, ...]  # closed-loop poles of the design model at each speed [1/s]
    allocation: tuple["AllocationPoint", ...]  # the allocator's tables at each speed
    setups: tuple[TrimSetup, ...]  # how the trim at each speed was set up (none: no strategy trims)
    climbs: tuple[float, ...] = (0.0,)  # climb rates of the schedule's climb axis [m/s] (negative: descent)
    climb_points: tuple[tuple[TrimPoint, ...], ...] = ()  # (speed, climb) trims flown by the gains below
    climb_gains: tuple[tuple[np.ndarray, ...], ...] = ()  # (speed, climb) LQI gains (n_u, n_x + 4)
    yaw_kept: tuple[bool, ...] = ()  # at each scheduled speed: heading and yaw rate regulated (every axis)
    trimmed: tuple[bool, ...] = ()  # at each scheduled speed: trimmed there (else a slower speed's)

    @property
    def label(self) -> str:
        if self.lost is None:
            return "intact"
        flown = [tp.speed for tp, ok in zip(self.points, self.trimmed) if ok]
        given_up = [f"{tp.speed:.0f}" for tp, kept, ok in zip(self.points, self.yaw_kept, self.trimmed)
                    if ok and not kept]
        where = f" at {', '.join(given_up)} m/s" if 0 < len(given_up) < len(flown) else ""
        up_to = f", trimmed up to {flown[-1]:.0f} m/s" if len(flown) < len(self.points) else ""
        return f"rotor {self.lost + 1} lost: {self.strategy}{where}{up_to}"


class AllocationPoint(NamedTuple):
    """What sim_jax.allocation needs at one trim (sim_jax.allocation.AllocationParams)."""

    effect: np.ndarray  # (4, n_r)
    inverse: np.ndarray  # (n_r, 4)
    command: np.ndarray  # (n_r,) trim rotor commands
    torque: np.ndarray  # (n_r,) [N m]
    torque_slope: np.ndarray  # (n_r,) [N m per command unit]
    torque_limit: np.ndarray  # (n_r,) [N m]
    acting: np.ndarray  # (n_r,) bool


def allocation_point(tp: TrimPoint, st: TrimSetup, yaw: bool, torque_limit) -> AllocationPoint:
    """The rotors' effectiveness on heave, roll, pitch and yaw per unit rotor command at the trim
    (rows scaled to unit norm; yaw zero once given up; zero columns for rotors not driven) and
    its pseudo-inverse, the trim commands and the torque bounds' terms."""
    e = rotor_effectiveness(tp, st, 1.0)  # each row is scaled to unit norm: its units cancel
    acting = acting_rotors(st)
    if not yaw:
        e[YAW] = 0.0
    norm = np.linalg.norm(e, axis=1, keepdims=True)
    e = np.where(norm > 0.0, e / np.where(norm > 0.0, norm, 1.0), 0.0)
    speed = np.asarray(tp.mech.omega)[: len(st.on)]
    return AllocationPoint(e, np.linalg.pinv(e, rcond=RCOND), np.asarray(st.mixer) @ tp.controls,
                           np.asarray(tp.rotor_torque), np.asarray(tp.torque_slope),
                           np.asarray(torque_limit(speed), float), acting)


def opposite(i: int, n: int) -> int:
    """0-based index of the rotor across the hub from rotor i."""
    return (i + n // 2) % n


def _setup(base: TrimSetup, n_r: int, off: tuple[int, ...], yaw: bool, u_nominal: np.ndarray,
           lost: int | None = None) -> TrimSetup:
    """Rotors `off` undriven; a lost variable-RPM rotor freewheels (its speed found by the trim:
    windmilling in forward flight, stopped in hover), one switched off is braked to rest."""
    on = np.ones(n_r)
    on[list(off)] = 0.0
    per_rotor = np.shape(base.mixer)[1] == n_r
    free = on.copy() if per_rotor else np.ones(np.shape(base.mixer)[1])
    wheel = np.zeros(n_r)
    if base.rpm is not None and lost is not None:
        wheel[lost] = free[lost] = 1.0
    held = np.zeros(n_r) if base.rpm is not None else u_nominal  # a stopped rpm rotor is commanded 0
    weight = np.ones(6 + 2 * n_r)
    if not yaw:
        weight[YAW_RESIDUAL] = 0.0
    return base._replace(free=free, u_fixed=held * (1.0 - free), on=on, weight=weight, wheel=wheel)


def _in_range(tp: TrimPoint, st: TrimSetup, cmd_range: tuple[float, float], torque_limit) -> bool:
    """The trim converged, every running rotor's command is in range and no rotor asks more
    torque than its drive can give, driving or braking (torque_limit(rotor speed) [N m] at the
    rotor): a variable-RPM rotor in a descent may be held back by its motor (hexa_vrpm's
    rotor-1-out trim at 40 m/s in a 4.6 m/s descent braked rotor 3 with 5.7 kN m, its limit 4.9)."""
    cmd = np.asarray(st.mixer) @ tp.controls
    running = np.asarray(st.on) > 0
    ok_cmd = np.all((cmd[running] >= cmd_range[0]) & (cmd[running] <= cmd_range[1]))
    speed = np.asarray(tp.mech.omega)[: len(running)]
    ok_torque = np.all(np.abs(tp.rotor_torque) <= torque_limit(speed))
    return bool(ok_cmd and ok_torque and converged(tp))


def _weights(n_x: int, n_u: int, per_rotor: bool, control: str) -> tuple[np.ndarray, np.ndarray]:
    q = np.concatenate([1.0 / np.square(MAX_DEV_STATE), np.zeros(n_x - len(MAX_DEV_STATE)),
                        1.0 / np.square(MAX_DEV_INTEG)])
    r = np.full(n_u, 1.0 / MAX_ROTOR_COMMAND[control] ** 2) if per_rotor else 1.0 / np.square(MAX_CONTROL)
    return q, r


def authority(tp: TrimPoint, st: TrimSetup, yaw: bool) -> float:
    """How independently the running rotors move heave, roll, pitch (and yaw) [-]: the smallest
    over the largest singular value of their effectiveness on those accelerations, each row
    scaled to unit norm (0: some combination cannot be commanded, e.g. roll and yaw tied)."""
    rows = [2, 3, 4, 5] if yaw else [2, 3, 4]
    running = np.flatnonzero(np.asarray(st.on) > 0)
    if st.rpm is None:
        e = tp.b[np.ix_(rows, np.flatnonzero(np.asarray(st.free) > 0))]
    else:  # rotor speeds are states: their columns of A
        base = tp.a.shape[0] - 2 * len(st.on)
        e = tp.a[np.ix_(rows, base + running)]
    e = e / np.linalg.norm(e, axis=1, keepdims=True)
    sv = np.linalg.svd(e, compute_uv=False)
    return float(sv[-1] / sv[0])


def _design_gain(tp: TrimPoint, st: TrimSetup, yaw: bool, control: str) -> tuple[np.ndarray, np.ndarray]:
    """LQI gain (n_u, n_x + 4) on the states and controls that still act, embedded with zeros for
    the rest, and the closed-loop poles of that design model."""
    n_x, n_u = tp.a.shape[0], tp.b.shape[1]
    n_r = len(st.on)
    per_rotor = n_u == n_r
    # a stopped rotor's flapping (envelope.still_flapping) is not regulated: the LQI stabilised
    # its spurious pole through the body, and hexa_vp's rotor-1-out gains had 2.7 rad of rotor 2
    # collective per rad of it, which the rotor in flight (spinning down) does not follow
    keep_x = ~still_flapping(tp, st)
    turning = np.asarray(tp.mech.omega)[:n_r] > WINDMILL_SPEED
    if st.rpm is not None:  # an undriven rotor has no speed integrator; a stopped one no speed either
        base = n_x - 2 * n_r
        for i in np.flatnonzero(np.asarray(st.on) == 0):
            keep_x[base + n_r + i] = False
            keep_x[base + i] = bool(turning[i] and np.asarray(st.wheel)[i] > 0)
    keep_y = np.ones(4, bool)
    if not yaw:
        keep_x[[PSI, R_RATE]] = False
        keep_y[3] = False
    keep_u = (np.asarray(st.free) > 0) & (np.asarray(st.on) > 0 if per_rotor else True)
    q, r = _weights(n_x, n_u, per_rotor, control)
    a, b, c = tp.a[np.ix_(keep_x, keep_x)], tp.b[np.ix_(keep_x, keep_u)], tp.c[np.ix_(keep_y, keep_x)]
    qz = np.concatenate([q[:n_x][keep_x], q[n_x:][keep_y]])
    k = lqi_gain(a, b, c, qz, r[keep_u])
    full = np.zeros((n_u, n_x + 4))
    full[np.ix_(keep_u, np.concatenate([keep_x, keep_y]))] = k
    return full, closed_loop_poles(a, b, c, k)


def mirror_partners(hub: np.ndarray, spin: np.ndarray) -> np.ndarray | None:
    """(n_r,) the rotor each rotor is the mirror image of across the vehicle's x-z plane (hub
    at the same x and z and the opposite y, spinning the other way), or None where some rotor
    has no such partner. A mirror-symmetric vehicle that loses rotor j flies as the mirror
    image of the one that loses its partner: same commands, opposite roll and lateral flapping."""
    hub, spin = np.asarray(hub, float), np.asarray(spin, float)
    image = hub * np.array([1.0, -1.0, 1.0])
    partner = [np.flatnonzero((np.linalg.norm(image[i] - hub, axis=1) < 1e-9) & (spin == -spin[i])) for i in range(len(hub))]
    return np.array([p[0] for p in partner]) if all(p.size == 1 for p in partner) else None


def _mirrored(tp: TrimPoint, partner: np.ndarray) -> np.ndarray:
    """The trim unknowns (guess_from) of tp's mirror image: per-rotor commands and flapping
    exchanged between partners, roll and lateral flapping of the opposite sign."""
    n_r, n_u = partner.size, tp.controls.size
    z = guess_from(tp)
    flap = z[n_u + 2:].reshape(n_r, 2)[partner] * np.array([1.0, -1.0])
    return np.concatenate([z[:n_u][partner], [-z[n_u], z[n_u + 1]], flap.ravel()])


class _Problem(NamedTuple):
    """What every configuration of one vehicle is designed for (design_all's arguments)."""

    cfg: object  # sim_jax.transmission.DrivetrainConfig
    pp: object  # sim_jax.plant.PlantParams
    base: TrimSetup  # the intact vehicle's controls
    rho: float  # air density [kg/m^3]
    speeds: tuple[float, ...]  # scheduled forward speeds [m/s]
    cmd_range: tuple[float, float]  # a running rotor's command range [rad or -]
    control: str  # "collective" or "rpm"
    torque_limit: object  # rotor speed (n,) [rad/s] -> most torque the drives give [N m]
    climbs: tuple[float, ...]  # the climb axis [m/s]


def _flyable(ctx: _Problem, tp: TrimPoint, st: TrimSetup, yaw: bool) -> tuple[np.ndarray, np.ndarray] | None:
    """The LQI gain and closed-loop poles of a trim that is in range (_in_range) and that its
    gain stabilises; None for any other."""
    if not _in_range(tp, st, ctx.cmd_range, ctx.torque_limit):
        return None
    try:
        k, poles = _design_gain(tp, st, yaw, ctx.control)
    except (np.linalg.LinAlgError, ValueError):
        return None
    return (k, poles) if np.all(poles.real < 0.0) else None


def _climbing(ctx: _Problem, tp0: TrimPoint, st: TrimSetup, k0: np.ndarray, yaw: bool,
              starts: dict[int, np.ndarray] | None = None) -> tuple[list, list]:
    """The trims and LQI gains along the climb axis at tp0's speed, each climb trim continued
    outwards from level flight (tp0, its gain k0), or started from `starts` (climb cell: trim
    unknowns) where given. A climb where the trim fails (not converged, a command or torque out
    of range) or its LQI does not stabilise it flies the cell nearer level flight (the level
    gains hold there, or the envelope says they do not)."""
    cfg, pp, rho, climbs = ctx.cfg, ctx.pp, ctx.rho, ctx.climbs
    mid = climbs.index(0.0)
    points, gains = {mid: tp0}, {mid: k0}
    for side in (range(mid + 1, len(climbs)), range(mid - 1, -1, -1)):
        inner = mid
        for c in side:
            guess = (starts or {}).get(c, guess_from(points[inner]))
            tp = trim_level(cfg, pp, st, rho, tp0.speed, guess, climb=climbs[c])
            flyable = _flyable(ctx, tp, st, yaw)
            if flyable is None:
                points[c], gains[c] = points[inner], gains[inner]
            else:
                points[c], gains[c], inner = tp, flyable[0], c
    return [points[c] for c in range(len(climbs))], [gains[c] for c in range(len(climbs))]


def _attempt(ctx: _Problem, lost: int | None, strategy: str, off: tuple[int, ...], yaw: bool, nominal,
             image: tuple["Design", np.ndarray] | None = None) -> Design | None:
    """The design of one strategy at every scheduled speed (_level_design, then its climb axis:
    _with_climbs), or None."""
    level = _level_design(ctx, lost, strategy, off, yaw, nominal, image)
    return None if level is None else _with_climbs(ctx, level, image)


def _level_design(ctx: _Problem, lost: int | None, strategy: str, off: tuple[int, ...], yaw: bool, nominal,
                  image: tuple["Design", np.ndarray] | None = None, partial: bool = False) -> Design | None:
    """The level-flight schedule of one strategy (its climb axis left out), or None where a trim
    or its closed loop fails. yaw False: yaw
    given up where the trim with every axis is not flyable, speed by speed. With `image` (a
    design, the rotors' mirror partners) every trim starts from the mirror image of that
    design's, yaw kept where the image keeps it, and the attempt fails unless each level trim
    is that image (MIRROR_TOLERANCE). With `partial`, only hover must trim: a speed that does
    not borrows the last flyable one's trim and gains (module docstring)."""
    cfg, pp, base, rho, speeds = ctx.cfg, ctx.pp, ctx.base, ctx.rho, ctx.speeds
    n_r = len(base.on)
    points, gains, poles, alloc, setups, kept, trimmed = [], [], [], [], [], [], []
    for j, v in enumerate(speeds):
        ref = nominal[j] if nominal is not None else None
        held = ref.controls if ref is not None else np.zeros(np.shape(base.mixer)[1])
        st = setups[-1] if setups else _setup(base, n_r, off, yaw, held, lost)
        # continuation: from this configuration's trim at the previous speed, the first one
        # from the intact hover trim with the stopped rotors' speeds zeroed; a freewheeling
        # rotor restarts from its intact speed (a stopped rotor's loads have no gradient)
        if image is not None:
            guess = _mirrored(image[0].points[j], image[1])
        elif points:
            guess = guess_from(points[-1])
            if st.rpm is not None and lost is not None and v > 0.0:
                guess[lost] = ref.controls[lost]
            # the allocation continued in small speed steps: from a trim a whole schedule step
            # away, the first Newton steps may carry the redundant rotors to another optimum
            for w in np.linspace(flown_speed, v, CONTINUATION_STEPS * (j - flown_j) + 1)[1:-1]:
                guess = guess_from(trim_level(cfg, pp, st, rho, float(w), guess, tolerance=CONTINUATION_TOLERANCE))
        elif ref is not None:
            guess = guess_from(ref)
            if st.rpm is not None:
                guess[:n_r] *= np.asarray(st.on)
        else:
            guess = None
        every_axis = True if image is None else image[0].yaw_kept[j]
        found = _trim_and_gain(ctx, every_axis, _setup(base, n_r, off, every_axis, held, lost), v, guess)
        if found is None and not yaw and image is None:  # yaw given up here
            every_axis, found = False, _trim_and_gain(ctx, False, _setup(base, n_r, off, False, held, lost), v, guess)
        if found is None and partial and points:  # fly the last flyable speed's trim and gains
            tp, flyable, every_axis, st = points[-1]._replace(speed=v), (gains[-1], poles[-1]), kept[-1], setups[-1]
        elif found is None:
            return None
        else:
            tp, st, flyable = found
            flown_speed, flown_j = v, j
        trimmed.append(found is not None)
        if image is not None and np.max(np.abs(guess_from(tp) - guess)) > MIRROR_TOLERANCE:
            return None
        points.append(tp)
        gains.append(flyable[0])
        poles.append(flyable[1])
        alloc.append(allocation_point(tp, st, every_axis, ctx.torque_limit))
        setups.append(st)
        kept.append(every_axis)
    return Design(lost, strategy, off, tuple(points), tuple(gains), tuple(poles), tuple(alloc), tuple(setups),
                  ctx.climbs, (), (), tuple(kept), tuple(trimmed))


def _with_climbs(ctx: _Problem, d: Design, image: tuple["Design", np.ndarray] | None = None) -> Design:
    """``d`` with its climb axis (_climbing) at every speed it trims at, a borrowed speed's
    cells those of the speed it borrows from; with ``image``, each climb trim started from the
    mirror image of that design's."""
    c_points, c_gains = [], []
    for j, (tp, st, k) in enumerate(zip(d.points, d.setups, d.gains)):
        if not d.trimmed[j]:
            c_points.append(c_points[-1]), c_gains.append(c_gains[-1])
            continue
        starts = None if image is None else {c: _mirrored(cell, image[1]) for c, cell in
                                             enumerate(image[0].climb_points[j]) if cell.climb == ctx.climbs[c]}
        cp, cg = _climbing(ctx, tp, st, k, d.yaw_kept[j], starts)
        c_points.append(tuple(cp))
        c_gains.append(tuple(cg))
    return dataclasses.replace(d, climb_points=tuple(c_points), climb_gains=tuple(c_gains))


def _trim_and_gain(ctx: _Problem, yaw: bool, st: TrimSetup, v: float, guess) -> tuple | None:
    """(trim, setup, (gain, poles)) of level flight at `v` [m/s] with setup `st`, or None where
    it is not flyable (_flyable) or its rotors lack authority (MIN_AUTHORITY)."""
    tp = trim_level(ctx.cfg, ctx.pp, st, ctx.rho, v, guess)
    flyable = _flyable(ctx, tp, st, yaw)
    if flyable is None or authority(tp, st, yaw) < MIN_AUTHORITY:
        return None
    return tp, st, flyable


def _untrimmable(intact: Design, i: int) -> Design:
    """Rotor i lost where no strategy trims: the intact gains fly on, the allocator without it."""
    gone = [a._replace(effect=a.effect * (np.arange(a.acting.size) != i)[None, :],
                       acting=a.acting & (np.arange(a.acting.size) != i)) for a in intact.allocation]
    gone = [a._replace(inverse=np.linalg.pinv(a.effect, rcond=RCOND)) for a in gone]
    return Design(i, "untrimmable", (i,), intact.points, intact.gains, intact.poles, tuple(gone), (),
                  intact.climbs, intact.climb_points, intact.climb_gains, intact.yaw_kept, intact.trimmed)


def design_all(cfg, pp, base: TrimSetup, rho: float, speeds: tuple[float, ...], cmd_range: tuple[float, float],
               control: str, rotor_out: bool, torque_limit, climbs: tuple[float, ...] = (0.0,)) -> tuple[Design, ...]:
    """The intact design and, with ``rotor_out``, one per lost rotor (module docstring).
    torque_limit(rotor speed (n,) [rad/s]) -> (n,) most torque the drives give at the rotors [N m].
    climbs: the climb axis [m/s] (climb_axis), level flight (0) among them."""
    ctx = _Problem(cfg, pp, base, rho, speeds, cmd_range, control, torque_limit, tuple(climbs))
    intact = _attempt(ctx, None, "nominal", (), True, None)
    if intact is None:
        raise ValueError("the intact vehicle cannot be trimmed and stabilised at every scheduled speed")
    out = [intact]
    n_r = len(base.on)
    partner = mirror_partners(pp.rotor.hub, pp.rotor.spin) if np.shape(base.mixer)[1] == n_r else None
    for i in range(n_r if rotor_out else 0):
        found = None
        if partner is not None and partner[i] < i and out[1 + partner[i]].setups:
            # the mirror image of the partner's design: the same strategy (the ones before it
            # fail for both), every trim from the image of the partner's, in 1-2 Newton steps
            # instead of a continuation; where the vehicle is not quite symmetric, the search
            d = out[1 + partner[i]]
            found = _attempt(ctx, i, d.strategy, tuple(int(partner[k]) for k in d.off), all(d.yaw_kept),
                             intact.points, (d, partner))
        out.append(found or _search(ctx, intact, i))
    return tuple(out)


def _search(ctx: _Problem, intact: Design, i: int) -> Design:
    """Rotor i lost: the first strategy (module docstring) that trims and stabilises at every
    scheduled speed, else the first at the speeds it can fly, hover among them. Each is tried
    once: a strategy that fails at some speed goes on to the faster ones."""
    n_r = len(ctx.base.on)
    pair = (i, opposite(i, n_r))
    tries = (("rotor out", (i,), True), ("opposite off", pair, True), ("yaw given up", (i,), False),
             ("yaw given up", pair, False))
    if ctx.base.rpm is None:  # a collective-pitch rotor has no speed command to switch it off with
        tries = tuple(t for t in tries if len(t[1]) == 1)
    fallback = None
    for strategy, off, yaw in tries:
        level = _level_design(ctx, i, strategy, off, yaw, intact.points, partial=True)
        if level is not None and all(level.trimmed):
            return _with_climbs(ctx, level)
        fallback = fallback or level
    return _untrimmable(intact, i) if fallback is None else _with_climbs(ctx, fallback)

