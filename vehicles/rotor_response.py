"""Rotor-speed response of one rotor and its motor in hover: the speed loop the vehicle flies
(sim_jax.speed_control, sim_jax.electric_drive) on the rotor's own inertia and aerodynamic
torque (sim_jax.rotor), stepped at the vehicle's dt. Used to check a variable-RPM rotor against
the published 10-90 % rise times (0.4-0.8 s, NASA) and motor time constant (<= 0.122 s, RPI).
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from sim_jax import battery as bt
from sim_jax import electric_drive as ed
from sim_jax import speed_control as sc
from sim_jax.faults import fault_set
from sim_jax.rotor import rotor_loads
from vehicles import build
from vehicles.common import VehicleSpec


def speed_step(s: VehicleSpec, step: float = 0.02, dt: float = 0.05, t_end: float = 3.0) -> tuple[np.ndarray, np.ndarray]:
    """(t [s], rotor speed [rad/s]) after the speed reference of rotor 1 steps from its hover
    trim speed by `step` (fraction of nominal), at the vehicle step dt [s], fixed-pitch or
    collective held at the hover trim, air at rest (hover out of ground effect)."""
    hover = build.trim_schedule(s)[0]
    pp, ep = build.plant_params(s), build.electric_params(s)
    rp = jax.tree.map(lambda a: jnp.asarray(np.asarray(a)[:1], jnp.float32), pp.rotor)
    dp = pp.drivetrain
    gear, j = float(dp.gear_ratio[0]), float(dp.inertia[0] + dp.inertia[len(build.drivetrain_config(s).rotor_nodes)])
    eta = float(dp.eta_rotor[0] * dp.eta_drive[0])
    pitch = jnp.full(1, build.fixed_pitch(s) if s.thrust_control == "rpm" else np.asarray(build.mixer(s) @ hover.controls)[0])
    omega0 = float(hover.mech.omega[0])
    ref = (omega0 + step * s.omega_nominal) * gear
    torque0 = float(hover.rotor_torque[0]) / (gear * eta)
    speed_ctl = sc.initial_speed_ctl_state(1, torque0 / float(ed.torque_constant(ep.drive)))
    drive = ed.initial_drive_state(ep.drive, 1)._replace(iq=speed_ctl.integ, iq_ref=speed_ctl.integ)
    faults = fault_set([], 1)
    rho = jnp.float32(build._rho(s))
    v_bus = bt.open_circuit_voltage(ep.battery, jnp.float32(0.9))  # [V] a charged pack

    def aero(om):
        return rotor_loads(rp, om, pitch, jnp.zeros((1, 3)), jnp.zeros(3), jnp.zeros((1, 2)), rho).torque

    @jax.jit
    def one(carry, _):
        om, spd, drv = carry
        spd, iq_req = sc.speed_control(ep.speed, spd, jnp.full(1, ref), om * gear, jnp.zeros(1, jnp.int32),
                                       jnp.zeros(1, bool), dt)
        drv, out = ed.drive_step(ep.drive, drv, iq_req, om * gear, v_bus, faults, 0.0, dt)
        acc = lambda w: (out.torque * gear * eta - aero(w)) / j  # noqa: E731
        k1 = acc(om)
        k2 = acc(om + 0.5 * dt * k1)
        k3 = acc(om + 0.5 * dt * k2)
        k4 = acc(om + dt * k3)
        om = om + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        return (om, spd, drv), om[0]

    n = int(round(t_end / dt))
    _, omega = jax.lax.scan(one, (jnp.full(1, omega0, jnp.float32), speed_ctl, drive), None, length=n)
    return dt * np.arange(1, n + 1), np.concatenate([[omega0], np.asarray(omega)])[1:]


def rise_time(t: np.ndarray, y: np.ndarray, y0: float, final: float) -> float:
    """10-90 % rise time [s] of a step response y(t) from y0 to `final` (linear interpolation
    between samples)."""
    frac = (y - y0) / (final - y0)
    t10, t90 = (float(np.interp(level, np.maximum.accumulate(frac), t)) for level in (0.1, 0.9))
    return t90 - t10
