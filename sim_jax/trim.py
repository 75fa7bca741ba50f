"""Trim and linearisation of the plant with JAX itself, in float64.

Trim: Newton's method on the continuous dynamics (jax.jacfwd of the residual) for steady level
flight at a forward speed. Unknowns z = [controls (n_u), roll, pitch, rotor flapping (n_r x 2)];
residuals: body accelerations, angular accelerations and flapping rates. Each Newton step is the
minimum-norm least-squares step (SVD, damped to MAX_STEP), so the same solver trims a quadrotor
(square system) and a hexa- or octocopter with per-rotor controls (more controls than
equations). With redundant per-rotor controls the trim is then moved along the trim manifold
to the allocation that keeps every running rotor's command nearest mid-range (_allocate: a
smooth cost whose 8th-power term keeps commands off the range's ends), as a control allocator
would, not just the trim nearest the starting guess; a configuration that only trims with a
command out of range is found out by its commands (vehicles.configurations). A
:class:`TrimSetup` fixes some controls (a failed or switched-off rotor) and may drop the yaw
equation (a vehicle that has given up yaw control).

Thrust control, as the vehicle flies it (sim_jax.vehicle.THRUST_CONTROLS):
- collective pitch: the controls are rotor collectives (through the mixer), rotor speed is held
  at nominal by the drives' speed loop (the governor's job);
- variable RPM (``setup.rpm`` given): blades at a fixed pitch, the controls are the rotor speed
  references over nominal; in trim each rotor turns at its reference, and the linear model keeps
  the rotor speeds and the motors' speed-loop integrators as states, so the LQI is designed with
  the rotor-speed dynamics (rotor inertia, speed PI) inside the loop.
"""
from __future__ import annotations

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from sim_jax.airframe import RigidBody, body_to_ned
from sim_jax.controller import regulated_state, tracked_outputs
from sim_jax.plant import Mech, PlantInputs, PlantParams, loads, plant_derivative
from sim_jax.transmission import DrivetrainConfig, groups

YAW_RESIDUAL = 5  # index of the yaw acceleration in the residual vector
MAX_STEP = 1.0  # largest change of any unknown in one Newton step [rad or -]
EDGE_WEIGHT = 4.0  # weight of the allocation's q^8 term: it matches the q^2 term's slope at |q| = 0.79 [-]
ALLOCATION_ITERATIONS = 60  # most Newton-KKT steps of the redundant rotors' allocation
ALLOCATION_STEP = 0.05  # largest change of a rotor command in one of them [rad or -]
KKT_TOLERANCE = 1e-9  # the allocation stops once its step and trim residual are below this [rad or -]
POLISH_ITERATIONS = 4  # plain Newton steps after the allocation
RESTORE_ITERATIONS = 1  # minimum-norm Newton steps back onto the trim after each
TRIM_TOLERANCE = 1e-6  # accepted force and moment residual of a trim [-]
YAW_PULL = 10.0  # weight of the yaw acceleration left by a trim that gave up yaw [s^2/rad], against the commands' offsets


class RpmLoop(NamedTuple):
    """Variable-RPM thrust control: the fixed blade pitch and each motor's speed PI, as the
    vehicle's electric drives run it (sim_jax.speed_control). Scalars unless noted."""

    fixed_pitch: jnp.ndarray  # (n_r,) blade root pitch [rad]
    kp: jnp.ndarray  # speed-loop proportional gain [A s/rad] (motor-shaft speed)
    ki: jnp.ndarray  # speed-loop integral gain [A/rad]
    kt: jnp.ndarray  # motor torque constant [N m/A]


class TrimSetup(NamedTuple):
    """How the controls act and which of them, and which equations, the trim may use."""

    mixer: jnp.ndarray  # (n_r, n_u) rotor command per control
    free: jnp.ndarray  # (n_u,) 1: the trim moves this control; 0: held at u_fixed
    u_fixed: jnp.ndarray  # (n_u,) value of the held controls
    on: jnp.ndarray  # (n_r,) 1: rotor driven; 0: failed or switched off (stopped, unless it freewheels)
    weight: jnp.ndarray  # (6 + 2 n_r,) 1: equation kept; 0: dropped (yaw given up)
    rpm: RpmLoop | None = None  # variable-RPM thrust control, None: collective pitch
    cmd_range: tuple | None = None  # (lo, hi) rotor command range the redundant controls are centred in
    wheel: jnp.ndarray | None = None  # (n_r,) 1: an undriven rotor that turns freely (rpm only): its
    #   speed is a trim unknown (its "control" is free) with the equation "no shaft torque" added


class TrimPoint(NamedTuple):
    speed: float  # forward speed [m/s]
    controls: np.ndarray  # (n_u,) collective [rad] or rotor speed over nominal [-]
    mech: Mech  # trimmed state (float64)
    force_residual: float  # |m dv/dt| / weight [-]
    moment_residual: float  # |J dw/dt| / (weight x rotor radius) [-] (kept equations)
    a: np.ndarray  # (n_x, n_x)
    b: np.ndarray  # (n_x, n_u)
    c: np.ndarray  # (4, n_x) tracked outputs
    power: float  # total rotor shaft power [W]
    rotor_torque: np.ndarray  # (n_r,) aerodynamic shaft torque of each rotor [N m]
    x_trim: np.ndarray  # (n_x,) the regulated state (controller.regulated_state, + rpm states)
    climb: float  # climb rate [m/s] (negative: descent)
    torque_slope: np.ndarray  # (n_r,) d rotor_torque / d own rotor command [N m per rad or -]


def nominal_setup(mixer, n_r: int, rpm: RpmLoop | None = None, cmd_range: tuple | None = None) -> TrimSetup:
    """Every control free, every rotor on, every equation kept."""
    n_u = np.shape(mixer)[1]
    return TrimSetup(np.asarray(mixer, float), np.ones(n_u), np.zeros(n_u), np.ones(n_r),
                     np.ones(6 + 2 * n_r), rpm, cmd_range)


def _f64(tree):
    return jax.tree.map(lambda a: jnp.asarray(a, jnp.float64), tree)


def _rotor_speeds(p: PlantParams, st: TrimSetup, u):
    """(n_r,) rotor speeds [rad/s]: nominal (collective) or the speed references (rpm); 0 off."""
    om = p.drivetrain.omega_nominal
    speed = om * jnp.ones_like(st.on) if st.rpm is None else om * (st.mixer @ u)
    return speed * jnp.maximum(st.on, _wheel(st))


def _wheel(st: TrimSetup):
    return jnp.zeros_like(st.on) if st.wheel is None else st.wheel


def _node_speeds(cfg: DrivetrainConfig, rotor_speed, omega_nominal):
    """(n_nodes,) rotor-equivalent node speeds: each drive node turns with its rotor on an
    independent drivetrain, every node at nominal on a shafted one (one rigid group)."""
    if cfg.per_rotor:
        return jnp.concatenate([rotor_speed, rotor_speed])
    return jnp.full(cfg.n_nodes, 1.0) * omega_nominal


def _inputs(cfg: DrivetrainConfig, p: PlantParams, st: TrimSetup, u, rho, drive_torque=None):
    collective = st.mixer @ u if st.rpm is None else st.rpm.fixed_pitch
    return PlantInputs(
        collective=collective,
        drive_torque=jnp.zeros(len(cfg.drive_nodes)) if drive_torque is None else drive_torque,
        wind=jnp.zeros(3),
        rho=rho,
        reach=groups(cfg, jnp.ones(len(cfg.links), bool)),
        rotor_eta=p.drivetrain.eta_rotor,
        drive_eta=p.drivetrain.eta_drive,
    )


def trim_level(cfg: DrivetrainConfig, p: PlantParams, setup: TrimSetup, rho: float, speed: float,
               guess: np.ndarray | None = None, iterations: int = 25, climb: float = 0.0,
               tolerance: float = KKT_TOLERANCE) -> TrimPoint:
    """Trim for steady straight flight at `speed` [m/s] north and `climb` [m/s] up (0: level),
    heading north, no wind; redundant rotors allocated until the allocation's step is below
    `tolerance` [rad or -] (a looser one only follows the allocation along a continuation)."""
    with jax.enable_x64(True):
        p64, st = _f64(p), _f64(setup)
        n_r, n_u = len(cfg.rotor_nodes), np.shape(setup.mixer)[1]
        if guess is None:
            u0 = jnp.ones(n_u) if setup.rpm is not None else jnp.linalg.pinv(st.mixer) @ jnp.full(n_r, 0.3)
            z = jnp.concatenate([u0, jnp.zeros(2 + 2 * n_r)])
        else:
            z = jnp.asarray(guess, jnp.float64)
        z = z.at[:n_u].set(jnp.where(st.free > 0, z[:n_u], st.u_fixed))
        args = (p64, st, jnp.float64(rho), jnp.array([speed, climb], jnp.float64))
        z = _newton(cfg, iterations, z, *args)
        if n_u > 4 and setup.cmd_range is not None:  # redundant per-rotor controls: allocate for margin
            yaw_free = float(np.asarray(setup.weight)[YAW_RESIDUAL]) == 0.0 and setup.rpm is not None
            z, _ = _allocate(cfg, ALLOCATION_ITERATIONS, yaw_free, jnp.float64(tolerance), z, *args)
            z = _newton(cfg, POLISH_ITERATIONS, z, *args)  # the trim's residual to rounding (its steps are minimum-norm)
        r, m, a, b, c, power, torque, x_trim, slope = _trim_report(cfg, z, *args)
        weight = float(p64.airframe.mass) * 9.80665
        f_res = float(jnp.linalg.norm(r[:3]) * p64.airframe.mass / weight)
        m_res = float(jnp.linalg.norm(jnp.concatenate([r[3:6] * p64.airframe.inertia / (weight * p64.rotor.radius[0]),
                                                       r[6 + 2 * n_r:]])))
        return TrimPoint(speed, np.asarray(z[:n_u]), jax.tree.map(np.asarray, m), f_res, m_res,
                         np.asarray(a), np.asarray(b), np.asarray(c), float(power), np.asarray(torque),
                         np.asarray(x_trim), climb, np.asarray(slope))


def converged(tp: TrimPoint) -> bool:
    """The trim's force and moment residuals are both below TRIM_TOLERANCE."""
    return bool(tp.force_residual < TRIM_TOLERANCE and tp.moment_residual < TRIM_TOLERANCE)


def guess_from(tp: TrimPoint) -> np.ndarray:
    """The unknowns z of a trim point, to start the next trim from."""
    return np.concatenate([tp.controls, np.asarray(tp.mech.body.euler[:2]), np.asarray(tp.mech.flap).ravel()])


def _trim_mech(cfg: DrivetrainConfig, p: PlantParams, st: TrimSetup, z, flight) -> Mech:
    """The state of trim unknowns z in the flight (2,) = (speed north, climb rate) [m/s]."""
    n_u = st.mixer.shape[1]
    euler = jnp.stack([z[n_u], z[n_u + 1], 0.0])
    vel = body_to_ned(euler).T @ jnp.stack([flight[0], 0.0, -flight[1]])
    body = RigidBody(jnp.zeros(3), vel, euler, jnp.zeros(3))
    omega = _node_speeds(cfg, _rotor_speeds(p, st, z[:n_u]), p.drivetrain.omega_nominal)
    return Mech(body, z[n_u + 2:].reshape(-1, 2), omega)


def _residual(cfg: DrivetrainConfig, z, p, st: TrimSetup, rho, flight):
    """Body and flapping accelerations; and for freewheeling rotors their shaft torque over
    (weight x rotor radius / n_r), which an undriven rotor in equilibrium does not have."""
    n_u = st.mixer.shape[1]
    m, u = _trim_mech(cfg, p, st, z, flight), _inputs(cfg, p, st, z[:n_u], rho)
    d = plant_derivative(cfg, p, m, u, governed=True)
    scale = p.airframe.mass * 9.80665 * p.rotor.radius / st.on.shape[0]
    wheel = _wheel(st) * loads(cfg, p, m, u).torque / scale
    return jnp.concatenate([jnp.concatenate([d.body.vel, d.body.rates, d.flap.reshape(-1)]) * st.weight, wheel])


def _jacobian(cfg: DrivetrainConfig, z, p, st: TrimSetup, rho, flight):
    """d residual / dz with the held controls' columns zeroed."""
    n_u = st.mixer.shape[1]
    jac = jax.jacfwd(_residual, argnums=1)(cfg, z, p, st, rho, flight)
    return jac * jnp.concatenate([st.free, jnp.ones(z.shape[0] - n_u)])[None, :]


@partial(jax.jit, static_argnums=0)
def _newton(cfg: DrivetrainConfig, iterations, z, p, st: TrimSetup, rho, flight):
    """`iterations` minimum-norm Newton steps, each at most MAX_STEP long (damped far from the
    solution), in one compiled loop (a call per step cost more than the step; the count is
    traced, so the trim and its polish share one program)."""
    def one(_, z):
        r = _residual(cfg, z, p, st, rho, flight)
        dz = jnp.linalg.lstsq(_jacobian(cfg, z, p, st, rho, flight), r)[0]
        return z - dz * jnp.minimum(1.0, MAX_STEP / jnp.max(jnp.abs(dz)))

    return jax.lax.fori_loop(0, iterations, one, z)


def _allocation_cost(z, st: TrimSetup):
    """What the trim of redundant rotors minimises [-]: each driven rotor's command offset from
    mid-range q (in half-ranges) as q^2/2 + EDGE_WEIGHT q^8/8, convex and smooth, so the load is
    shared (the quadratic term: weighted least squares about mid-range, as Vahana's allocation)
    and kept off the range's ends (the 8th power approaches the largest |q|: the smallest
    margin). Where yaw is given up (variable RPM) _allocate adds (YAW_PULL x the yaw
    acceleration)^2/2: the vehicle then turns as slowly as it can."""
    n_u = st.mixer.shape[1]
    lo, hi = st.cmd_range
    q = (z[:n_u] - 0.5 * (lo + hi)) / (0.5 * (hi - lo))
    pulled = st.free * (1.0 - _wheel(st))
    return jnp.sum(pulled * (0.5 * q ** 2 + EDGE_WEIGHT * q ** 8 / 8.0))


@partial(jax.jit, static_argnums=(0, 2))
def _allocate(cfg: DrivetrainConfig, iterations, yaw_free: bool, tolerance, z, p, st: TrimSetup, rho, flight):
    """The trim of redundant per-rotor controls that minimises _allocation_cost, from a trim z:
    projected Newton steps, each the solution of the optimality (KKT) system with the cost's
    curvature (Gauss-Newton for the yaw term; the trim equations' own curvature is left out: it
    costs a Hessian of the plant, a minute of compiling per vehicle, for steps that converge
    anyway, if linearly) and the trim equations linearised (least squares: dropped equations
    leave zero rows), at most ALLOCATION_STEP long, then RESTORE_ITERATIONS minimum-norm Newton
    steps back onto the trim. The step vanishes where the cost's gradient is normal to the trim
    manifold: the allocation the cost defines nearest the start, unique where its curvature on
    the manifold is positive and smooth along a continued family. Returns (z, its last step's
    largest change [rad or -] plus the residual's norm), once that is below `tolerance` or after
    `iterations` steps."""
    n_u, n_z = st.mixer.shape[1], z.shape[0]
    move = jnp.concatenate([st.free, jnp.ones(n_z - n_u)])
    every = st._replace(weight=jnp.ones_like(st.weight))

    def restore(_, z):
        dz = jnp.linalg.lstsq(_jacobian(cfg, z, p, st, rho, flight), _residual(cfg, z, p, st, rho, flight))[0]
        return z - dz * jnp.minimum(1.0, MAX_STEP / jnp.max(jnp.abs(dz)))

    def step(carry):
        k, z, _ = carry
        r, jac = _residual(cfg, z, p, st, rho, flight), _jacobian(cfg, z, p, st, rho, flight)
        g = jax.grad(_allocation_cost)(z, st)
        h = jax.hessian(_allocation_cost)(z, st)
        if yaw_free:  # the yaw acceleration left, in the cost: its gradient and Gauss-Newton curvature
            yaw_acc = _residual(cfg, z, p, every, rho, flight)[YAW_RESIDUAL]
            row = _jacobian(cfg, z, p, every, rho, flight)[YAW_RESIDUAL]
            g, h = g + YAW_PULL ** 2 * yaw_acc * row, h + YAW_PULL ** 2 * jnp.outer(row, row)
        g, h = g * move, h * move[:, None] * move[None, :] + jnp.diag(1.0 - move)
        n_r = jac.shape[0]
        kkt = jnp.block([[h, jac.T], [jac, jnp.zeros((n_r, n_r))]])
        dz = jnp.linalg.lstsq(kkt, -jnp.concatenate([g, r]))[0][:n_z]
        size = jnp.max(jnp.abs(dz[:n_u]))
        z = jax.lax.fori_loop(0, RESTORE_ITERATIONS, restore, z + dz * jnp.minimum(1.0, ALLOCATION_STEP / size))
        return k + 1, z, size + jnp.linalg.norm(_residual(cfg, z, p, st, rho, flight))

    _, z, err = jax.lax.while_loop(lambda c: (c[0] < iterations) & (c[2] > tolerance), step, (0, z, jnp.inf))
    return z, err


@partial(jax.jit, static_argnums=0)
def _trim_report(cfg: DrivetrainConfig, z, p, st: TrimSetup, rho, flight):
    n_u = st.mixer.shape[1]
    m = _trim_mech(cfg, p, st, z, flight)
    u = _inputs(cfg, p, st, z[:n_u], rho)
    rl = loads(cfg, p, m, u)
    torque = jnp.where(jnp.maximum(st.on, _wheel(st)) > 0, rl.torque, 0.0)
    x_trim = jnp.concatenate([regulated_state(m), _rpm_trim_states(cfg, p, st, m, torque)])
    a, b, c = linearize(cfg, p, st, m, z[:n_u], x_trim, rho)
    power = jnp.sum(torque * m.omega[jnp.array(cfg.rotor_nodes)])

    def torque_of(controls):
        mm = _trim_mech(cfg, p, st, z.at[:n_u].set(controls), flight)
        return loads(cfg, p, mm, _inputs(cfg, p, st, controls, rho)).torque

    per_command = jax.jacfwd(torque_of)(z[:n_u]) @ jnp.linalg.pinv(st.mixer)  # (n_r, n_r)
    return _residual(cfg, z, p, st, rho, flight), m, a, b, c, power, torque, x_trim, jnp.diag(per_command)


def _rpm_trim_states(cfg: DrivetrainConfig, p: PlantParams, st: TrimSetup, m: Mech, torque):
    """Variable RPM: rotor speeds [rad/s] and speed-loop integrators [A] at trim (the integrator
    holds the current whose motor torque balances the rotor's); nothing for collective pitch."""
    if st.rpm is None:
        return jnp.zeros(0)
    dp = p.drivetrain
    iq = torque / (dp.eta_rotor * dp.eta_drive * dp.gear_ratio * st.rpm.kt)
    return jnp.concatenate([m.omega[jnp.array(cfg.rotor_nodes)], iq])


def linearize(cfg: DrivetrainConfig, p: PlantParams, st: TrimSetup, m: Mech, u, x0, rho):
    """(A, B, C) of the regulated state about (m, u); C maps it to the tracked outputs. With rpm
    control the state also holds the rotor speeds and the speed integrators (see module doc)."""
    n_r = len(cfg.rotor_nodes)
    n_base = 10 + 2 * n_r
    om = p.drivetrain.omega_nominal

    def mech_of(x):
        body = RigidBody(jnp.stack([jnp.zeros_like(x[9]), x[9], jnp.zeros_like(x[9])]), x[0:3], x[6:9], x[3:6])
        speeds = m.omega[jnp.array(cfg.rotor_nodes)] if st.rpm is None else x[n_base:n_base + n_r]
        omega = m.omega if st.rpm is None else _node_speeds(cfg, speeds, om)
        return Mech(body, x[10:n_base].reshape(-1, 2), omega)

    def f(x, u):
        mm = mech_of(x)
        base = lambda d: jnp.concatenate([d.body.vel, d.body.rates, d.body.euler, d.body.pos[1:2],  # noqa: E731
                                          d.flap.reshape(-1)])
        if st.rpm is None:
            return base(plant_derivative(cfg, p, mm, _inputs(cfg, p, st, u, rho), governed=True))
        gear = p.drivetrain.gear_ratio
        err = gear * (om * (st.mixer @ u) - x[n_base:n_base + n_r]) * st.on  # motor-shaft speed error
        torque = st.rpm.kt * (st.rpm.kp * err + x[n_base + n_r:])
        d = plant_derivative(cfg, p, mm, _inputs(cfg, p, st, u, rho, torque * st.on))
        return jnp.concatenate([base(d), d.omega[jnp.array(cfg.rotor_nodes)], st.rpm.ki * err])

    def h(x):
        return tracked_outputs(mech_of(x))

    return jax.jacfwd(f, argnums=0)(x0, u), jax.jacfwd(f, argnums=1)(x0, u), jax.jacfwd(h)(x0)
