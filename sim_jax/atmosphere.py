"""ISA atmosphere and wind: steady wind, discrete 1-cosine gust, Dryden turbulence.

Sources: ISA troposphere (ICAO Doc 7488 / U.S. Standard Atmosphere 1976); 1-cosine gust and
Dryden turbulence forms and scale lengths of MIL-F-8785C section 3.7 (low altitude,
below 1,000 ft; used here at all altitudes of the short UAM mission).
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

G0 = 9.80665  # standard gravity [m/s^2]
R_AIR = 287.053  # specific gas constant of air [J/(kg K)]
T0 = 288.15  # ISA sea-level temperature [K]
P0 = 101325.0  # ISA sea-level pressure [Pa]
LAPSE = 0.0065  # ISA tropospheric lapse rate [K/m]
RHO0 = P0 / (R_AIR * T0)  # ISA sea-level density, 1.225 [kg/m^3]


class WindParams(NamedTuple):
    """Wind field; all vectors in the inertial north-east-down frame."""

    steady: jnp.ndarray  # (3,) steady wind velocity (air motion) NED [m/s]
    gust_amp: jnp.ndarray  # (3,) peak 1-cosine gust velocity NED [m/s]
    gust_t0: jnp.ndarray  # () gust start time [s]
    gust_len: jnp.ndarray  # () gust duration [s]
    turb_sigma: jnp.ndarray  # (3,) Dryden turbulence intensities u, v, w [m/s] (0 = off)
    turb_seed: jnp.ndarray  # () int32 seed of the turbulence noise


def calm_wind() -> WindParams:
    z3 = jnp.zeros(3, jnp.float32)
    return WindParams(z3, z3, jnp.float32(jnp.inf), jnp.float32(1.0), z3, jnp.int32(0))


def isa(altitude_m, delta_t_k=0.0):
    """(density [kg/m^3], temperature [K], speed of sound [m/s]) at pressure altitude [m]
    with an ISA temperature offset [K] (e.g. ISA+20 C: 20)."""
    t_isa = T0 - LAPSE * altitude_m
    p = P0 * (t_isa / T0) ** (G0 / (R_AIR * LAPSE))
    t = t_isa + delta_t_k
    rho = p / (R_AIR * t)
    return rho, t, jnp.sqrt(1.4 * R_AIR * t)


def gust(w: WindParams, t):
    """(3,) 1-cosine discrete gust velocity NED at time t [s] (MIL-F-8785C 3.7.3)."""
    real = jnp.isfinite(w.gust_t0) & (w.gust_len > 0.0)  # no gust: t0 inf; its tau kept finite
    tau = jnp.where(real, (t - jnp.where(real, w.gust_t0, 0.0)) / jnp.where(real, w.gust_len, 1.0), -1.0)
    shape = jnp.where((tau >= 0.0) & (tau <= 1.0), 0.5 * (1.0 - jnp.cos(2.0 * jnp.pi * tau)), 0.0)
    return w.gust_amp * shape


def dryden_scales(altitude_m):
    """(3,) Dryden scale lengths L_u, L_v, L_w [m] (MIL-F-8785C low-altitude form, h in ft)."""
    h_ft = jnp.clip(altitude_m / 0.3048, 10.0, 1000.0)
    lu = h_ft / (0.177 + 0.000823 * h_ft) ** 1.2
    return jnp.stack([lu, lu, h_ft]) * 0.3048


def dryden_step(w: WindParams, turb, airspeed, altitude_m, step_index, dt):
    """Advance the (3,) Dryden turbulence velocity [m/s] by dt [s].

    Each axis is the first-order Markov (shaping-filter) process with the Dryden
    longitudinal spectrum, exactly discretised: x+ = a x + sigma sqrt(1 - a^2) n,
    a = exp(-V dt / L). The second-order lateral/vertical forms are approximated by the
    first-order one (same variance and scale length); an estimate adequate for gust loads on a
    slow multicopter. Noise is counter-based (seed, step), so a branch restarted from a saved
    state sees the same turbulence as its parent.
    """
    key = jax.random.fold_in(jax.random.PRNGKey(w.turb_seed), step_index)
    n = jax.random.normal(key, (3,), dtype=turb.dtype)
    a = jnp.exp(-jnp.maximum(airspeed, 1.0) * dt / dryden_scales(altitude_m))
    return a * turb + w.turb_sigma * jnp.sqrt(1.0 - a * a) * n
