"""Continuous dynamics of the mechanical plant: airframe, rotors and drivetrain.

``plant_derivative`` is the one function the time integrator, the trim solver and the
linearisation all differentiate or integrate, so the controller is designed on exactly the model
that is flown.
"""
from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from sim_jax.airframe import AirframeParams, RigidBody, body_to_ned, fuselage_drag, rigid_body_derivative
from sim_jax.rotor import RotorLoads, RotorParams, rotor_loads
from sim_jax.transmission import DrivetrainConfig, DrivetrainParams, node_acceleration, node_torque


class Mech(NamedTuple):
    """Integrated mechanical state."""

    body: RigidBody
    flap: jnp.ndarray  # (n_rotors, 2) tip-path-plane tilt towards body +x, +y [rad]
    omega: jnp.ndarray  # (n_nodes,) rotor-equivalent drivetrain node speeds [rad/s]


class PlantParams(NamedTuple):
    airframe: AirframeParams
    rotor: RotorParams
    drivetrain: DrivetrainParams


class PlantInputs(NamedTuple):
    """Held constant over one integration step."""

    collective: jnp.ndarray  # (n_rotors,) blade root pitch [rad]
    drive_torque: jnp.ndarray  # (n_drives,) torque of each power unit at its own shaft [N m]
    wind: jnp.ndarray  # (3,) air velocity NED [m/s]
    rho: jnp.ndarray  # () air density [kg/m^3]
    reach: jnp.ndarray  # (n_nodes, n_nodes) drivetrain groups (transmission.groups)
    rotor_eta: jnp.ndarray  # (n_rotors,) node -> rotor efficiency now (faults included) [-]
    drive_eta: jnp.ndarray  # (n_drives,) power unit -> node efficiency now (faults included) [-]


def hub_air_velocity(p: PlantParams, body: RigidBody, wind_ned) -> jnp.ndarray:
    """(n_rotors, 3) air-relative hub velocities in body axes [m/s]."""
    v_air = body.vel - body_to_ned(body.euler).T @ wind_ned
    return v_air[None, :] + jnp.cross(body.rates[None, :], p.rotor.hub)


def loads(cfg: DrivetrainConfig, p: PlantParams, m: Mech, u: PlantInputs) -> RotorLoads:
    omega_rotor = m.omega[jnp.array(cfg.rotor_nodes)]
    v_hub = hub_air_velocity(p, m.body, u.wind)
    return rotor_loads(p.rotor, omega_rotor, u.collective, v_hub, m.body.rates, m.flap, u.rho)


def plant_derivative(cfg: DrivetrainConfig, p: PlantParams, m: Mech, u: PlantInputs, governed: bool = False) -> Mech:
    """dMech/dt. governed: the rotor speeds are held by ideal drives whatever u.drive_torque says
    (trim and the collective-pitch design model: the governor's job), so each rotor passes its
    aerodynamic torque to the airframe."""
    rl = loads(cfg, p, m, u)
    v_air = m.body.vel - body_to_ned(m.body.euler).T @ u.wind
    force = jnp.sum(rl.force, axis=0) + fuselage_drag(p.airframe, v_air, u.rho)
    dp = p.drivetrain
    torque = node_torque(cfg, -rl.torque / u.rotor_eta, u.drive_torque * dp.gear_ratio * u.drive_eta)
    omega_dot = node_acceleration(u.reach, dp.inertia, torque)
    # the airframe feels each rotor's shaft torque, which is its aerodynamic torque plus what
    # accelerates the rotor (I dw/dt): a freed rotor spinning down passes none, a rotor sped up
    # by its motor passes more than its drag while it speeds up
    moment = jnp.sum(rl.moment, axis=0)
    if not governed:
        rotor = jnp.array(cfg.rotor_nodes)
        spin_up = jnp.sum(p.rotor.spin * dp.inertia[rotor] * omega_dot[rotor])
        moment = moment + jnp.stack([0.0 * spin_up, 0.0 * spin_up, spin_up])
    body_dot = rigid_body_derivative(p.airframe, m.body, force, moment)
    return Mech(body_dot, rl.flap_dot, omega_dot)


def rk4(cfg: DrivetrainConfig, p: PlantParams, m: Mech, u: PlantInputs, dt) -> Mech:
    """One classical Runge-Kutta step of dt [s] with inputs held (zero-order hold)."""

    def f(x):
        return plant_derivative(cfg, p, x, u)

    def add(x, k, h):
        return type(x)(*(add(a, b, h) if isinstance(a, tuple) else a + h * b for a, b in zip(x, k)))

    k1 = f(m)
    k2 = f(add(m, k1, 0.5 * dt))
    k3 = f(add(m, k2, 0.5 * dt))
    k4 = f(add(m, k3, dt))
    k = add(add(add(k1, k2, 2.0), k3, 2.0), k4, 1.0)
    return add(m, k, dt / 6.0)
