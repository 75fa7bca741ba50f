"""Rotors by blade-element/momentum theory with uniform inflow and first-order flapping.

Inflow is taken through the tip-path plane (its normal sets the climb inflow and the thrust
direction), so a disk flapped back in forward flight pays for its angle of attack. Thrust and torque from collective, rotor speed and the hub's air-relative velocity (forward
flight terms in advance ratio mu), Glauert uniform inflow solved by a fixed number of Newton
iterations, profile power with the (1 + 4.65 mu^2) forward-flight factor, and tip-path-plane
(TPP) flapping as a first-order lag (time constant 16/(gamma Omega)) towards its quasi-steady
value. Formulas: W. Johnson, *Rotorcraft Aeromechanics* (2013), ch. 5-6; G. Padfield,
*Helicopter Flight Dynamics* (2007), ch. 3.

Frames: body axes x forward, y right, z down. A rotor's shaft points along -z. The TPP tilt
``flap = (bx, by)`` [rad] is the tilt of the thrust vector towards body +x and +y.
"""
from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

NEWTON_ITERATIONS = 4  # fixed count (static): residual < 1.3e-3 C_T in float32 over mu 0-0.35 (tested)
ADVANCE_LIMIT = 1.0  # [-] hub airspeed over tip speed up to which BEMT loads are used (rotor_loads)
FLAP_STOP = 1.0  # [rad] TPP tilt bound: past it the small-angle flapping model is meaningless; a numerical guard for a tumbling or spun-down rotor (a windmilling lost rotor trims at more than 0.35 rad in cruise)
VRS_FLOOR = 0.5  # [-] floor of the disk-normal velocity ratio, in hover inflows (solve_inflow): lam_i <= ~2 lam_h
DG_FLOOR = 0.25  # [-] least Newton slope of the inflow iteration: steps of at most 4x the residual (solve_inflow)


class RotorParams(NamedTuple):
    """Per-rotor constants; every field has shape (n_rotors,) unless noted."""

    radius: jnp.ndarray  # blade radius R [m]
    solidity: jnp.ndarray  # thrust-weighted solidity sigma [-]
    lift_slope: jnp.ndarray  # blade section lift-curve slope a [1/rad]
    twist: jnp.ndarray  # linear blade twist theta_tw, root to tip [rad]
    cd0: jnp.ndarray  # mean profile drag coefficient [-]
    kappa: jnp.ndarray  # induced power factor [-]
    lock: jnp.ndarray  # Lock number gamma [-]
    flap_freq: jnp.ndarray  # rotating flap frequency nu_beta [per rev]
    n_blades: jnp.ndarray  # number of blades [-]
    blade_inertia: jnp.ndarray  # blade flap inertia about the hinge I_b [kg m^2]
    hub: jnp.ndarray  # (n_rotors, 3) hub position from the CG, body axes [m]
    spin: jnp.ndarray  # +1 counter-clockwise seen from above, -1 clockwise [-]


class RotorLoads(NamedTuple):
    thrust: jnp.ndarray  # (n,) thrust along the TPP normal [N]
    torque: jnp.ndarray  # (n,) aerodynamic shaft torque [N m] (positive resists rotation)
    force: jnp.ndarray  # (n, 3) force on the airframe, body axes [N]
    moment: jnp.ndarray  # (n, 3) moment about the CG, body axes [N m]
    flap_dot: jnp.ndarray  # (n, 2) TPP tilt rate [rad/s]
    inflow: jnp.ndarray  # (n,) induced inflow ratio lambda_i [-]


def thrust_coefficient(p: RotorParams, theta0, mu, lam):
    """C_T of a linearly twisted blade in uniform inflow lam (positive down through the disk)."""
    return 0.5 * p.solidity * p.lift_slope * (
        theta0 * (1.0 / 3.0 + 0.5 * mu**2) + 0.25 * p.twist * (1.0 + mu**2) - 0.5 * lam
    )


def solve_inflow(p: RotorParams, theta0, mu, lam_c):
    """Total inflow ratio lam = lam_c + lam_i with lam_i = C_T / (2 max(sqrt(mu^2 + lam^2), s_vrs)).

    Momentum theory has no solution, or a spurious one, in the vortex-ring and windmill-brake
    states (descent near the induced velocity, -2 < V_c / v_h < 0), and its lam_i grows without
    bound as the total inflow through the disk goes to zero. The velocity through the disk is
    therefore floored at s_vrs = VRS_FLOOR * lam_h (lam_h the hover inflow at this collective),
    which caps lam_i near the 1.5-2 v_h that vortex-ring-state measurements peak at (W. Johnson,
    *Model for Vortex Ring State Influence on Rotorcraft Flight Dynamics*, NASA/TP-2005-213477,
    2005). Outside that region (hover, climb, forward flight) the floor is not reached and the
    solution is Glauert's. Newton steps are at most 4x the residual (dg >= DG_FLOOR): in the windmill
    state the exact derivative can vanish.
    """
    half_slope = 0.25 * p.solidity * p.lift_slope  # -dC_T/dlam
    ct_c = jnp.maximum(thrust_coefficient(p, theta0, mu, lam_c), 1e-5)
    s_vrs = VRS_FLOOR * jnp.sqrt(0.5 * jnp.maximum(thrust_coefficient(p, theta0, mu, 0.0), 1e-5))
    lam = lam_c + jnp.sqrt(0.5 * ct_c) / (1.0 + mu / jnp.sqrt(0.5 * ct_c))
    for _ in range(NEWTON_ITERATIONS):
        s_free = jnp.sqrt(mu**2 + lam**2 + 1e-8)
        floored = s_free < s_vrs
        s = jnp.where(floored, s_vrs, s_free)
        ct = thrust_coefficient(p, theta0, mu, lam)
        g = lam - lam_c - ct / (2.0 * s)
        dg = 1.0 + half_slope / (2.0 * s) + jnp.where(floored, 0.0, ct * lam / (2.0 * s**3))
        lam = lam - g / jnp.maximum(dg, DG_FLOOR)
    return lam


def rotor_loads(p: RotorParams, omega, theta0, v_hub, rates, flap, rho) -> RotorLoads:
    """Loads of all rotors.

    omega (n,) rotor speed [rad/s]; theta0 (n,) root collective [rad]; v_hub (n, 3) hub
    velocity relative to the air, body axes [m/s]; rates (3,) body rates p, q, r [rad/s];
    flap (n, 2) TPP tilt [rad]; rho air density [kg/m^3].
    """
    # Past an airspeed of the tip speed (a rotor spun down, stopped or reversing) uniform-inflow
    # BEMT no longer holds (reverse flow over the whole retreating side; its C_Q lam_c term is
    # power over a vanishing speed): loads are taken at that limit, at the tip speed
    # |v_hub| / ADVANCE_LIMIT, and scaled down with (Omega R / tip)^2, so they fall continuously
    # to zero with the rotor speed and stay bounded at any speed or sign.
    tip, mux, muy, mu, direction, lam_c = _disk_flow(p, omega, v_hub, flap)
    slow = (jnp.maximum(omega * p.radius, 0.0) / tip) ** 2  # 1 inside BEMT's range [-]
    lam = solve_inflow(p, theta0, mu, lam_c)
    ct = thrust_coefficient(p, theta0, mu, lam)
    lam_i = lam - lam_c
    cq = p.kappa * ct * lam_i + ct * lam_c + p.solidity * p.cd0 / 8.0 * (1.0 + 4.65 * mu**2)
    area_q = rho * jnp.pi * p.radius**2 * tip**2
    omega_ok = omega * p.radius >= 1.0
    thrust = jnp.where(omega_ok, ct * area_q * slow, 0.0)
    torque = jnp.where(omega_ok, cq * area_q * p.radius * slow, 0.0)
    flap_dot = _flap_rate(p, omega, theta0, mux, muy, mu, lam, rates, flap)
    force = thrust[:, None] * direction
    k_beta = 0.5 * p.n_blades * (p.flap_freq**2 - 1.0) * p.blade_inertia * omega**2
    hub_moment = jnp.stack([k_beta * flap[:, 1], -k_beta * flap[:, 0], p.spin * torque], axis=1)
    moment = jnp.cross(p.hub, force) + hub_moment
    return RotorLoads(thrust, torque, force, moment, flap_dot, lam_i)


def _disk_flow(p: RotorParams, omega, v_hub, flap):
    """(tip speed [m/s], mu_x, mu_y, mu, TPP normal (n, 3) "up", climb inflow ratio lam_c) of
    each rotor: the tip speed is at least the hub airspeed over ADVANCE_LIMIT (rotor_loads)."""
    tip = jnp.maximum(jnp.maximum(omega * p.radius, jnp.sqrt(jnp.sum(v_hub**2, axis=1) + 1e-12) / ADVANCE_LIMIT), 1.0)
    mux, muy = v_hub[:, 0] / tip, v_hub[:, 1] / tip
    mu = jnp.sqrt(mux**2 + muy**2 + 1e-12)
    direction = jnp.stack([flap[:, 0], flap[:, 1], -jnp.ones_like(omega)], axis=1)
    direction = direction / jnp.linalg.norm(direction, axis=1, keepdims=True)  # TPP normal, "up"
    lam_c = jnp.sum(v_hub * direction, axis=1) / tip  # hub moving along the TPP normal sends air down the disk
    return tip, mux, muy, mu, direction, lam_c


def zero_thrust_pitch(p: RotorParams, omega, v_hub, flap):
    """(n,) root collective [rad] at which each rotor gives no thrust: thrust_coefficient = 0,
    with no induced inflow (lam = lam_c). Arguments as rotor_loads'. In hover it is -0.75 x the
    twist (the 3/4-radius section at zero pitch: +9 deg for -12 deg of twist); at a high advance
    ratio (a rotor spinning down in forward flight) it tends to -twist / 2. In hover the floored
    inflow of solve_inflow has no zero-thrust solution near that pitch (C_T jumps across zero
    between 9 and 11 deg for hexa_vp): there the rotor still pushes down, up to 3.5 kN at full
    speed on hexa_vp, falling with the speed squared as it spins down."""
    _, _, _, mu, _, lam_c = _disk_flow(p, omega, v_hub, flap)
    return (0.5 * lam_c - 0.25 * p.twist * (1.0 + mu**2)) / (1.0 / 3.0 + 0.5 * mu**2)


def _flap_rate(p: RotorParams, omega, theta0, mux, muy, mu, lam, rates, flap):
    """First-order TPP dynamics towards the quasi-steady tilt (Johnson 2013, eq. 6.xx forms).

    Quasi-steady tilt: back-flap away from the in-plane wind by mu (8/3 theta0 + 2 theta_tw -
    2 lam)/(1 - mu^2/2); coning-induced lateral flap 4/3 mu beta0/(1 + mu^2/2) (side set by the
    spin); aerodynamic lag behind body rates 16/gamma (q, -p)/Omega (damping) and gyroscopic
    cross terms (p, q)/Omega.
    """
    om = jnp.maximum(omega, 1.0)
    long_gain = (8.0 / 3.0 * theta0 + 2.0 * p.twist - 2.0 * lam) / (1.0 - 0.5 * mu**2)
    coning = p.lock / (8.0 * p.flap_freq**2) * (theta0 * (1.0 + mu**2) + 0.8 * p.twist - 4.0 / 3.0 * lam)
    lat_gain = p.spin * (4.0 / 3.0) * coning / (1.0 + 0.5 * mu**2)
    damp = 16.0 / p.lock
    pb, qb = rates[0] / om, rates[1] / om
    bx_ss = -long_gain * mux - lat_gain * muy + damp * qb - p.spin * pb
    by_ss = -long_gain * muy + lat_gain * mux - damp * pb - p.spin * qb
    # bounded tilt for a spun-down or tumbling rotor (FLAP_STOP)
    bx_ss, by_ss = jnp.clip(bx_ss, -FLAP_STOP, FLAP_STOP), jnp.clip(by_ss, -FLAP_STOP, FLAP_STOP)
    tau = 16.0 / (p.lock * om)
    return (jnp.stack([bx_ss, by_ss], axis=1) - flap) / tau[:, None]
