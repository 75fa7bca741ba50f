"""State-dependent hazards: each channel's rate multiplier g, integrated along the branch.

A hazard channel c is one (model, driver quantity) pair of a fault slot. Its rate is
lambda_0 g_c(x_c(t)), with x_c the simulated driver (a temperature [K] or a load ratio [-]):

    constant:   g = 1
    arrhenius:  g = exp(Ea / k_B (1 / T_0 - 1 / T))      (T, T_0 [K]; Ea / k_B [K])
    load:       g = (x / x_0) ^ n                          (x, x_0 [-]; n [-])

The vehicle step carries the excess exposure E_c = integral of (g_c - 1) dt [s] (``excess``): a
channel at g = 1 keeps E_c = 0 exactly, so float32 rounding only enters where g departs from 1.
The hazard over [a, b) is lambda_0 ((b - a) + E_c(b) - E_c(a)).

Drivers, one vector per step (``drivers``), laid out by ``driver_index`` for n power units:
shaft load |P_shaft| / MCP (n), EM winding temperature (n), ESC temperature (n), battery cell
temperature (one per pack). Parts a powertrain lacks read 0 (the simulator refuses channels on them).
"""
from __future__ import annotations

from enum import IntEnum
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from sim_jax.powertrain import PowerOut

BOLTZMANN_EV = 8.617333262e-5  # Boltzmann constant [eV/K] (CODATA 2018, exact SI)


class Model(IntEnum):
    CONSTANT = 0
    ARRHENIUS = 1
    LOAD = 2


class Driver(IntEnum):
    SHAFT_LOAD = 0  # |shaft power| / MCP of power unit i [-]
    WINDING_TEMP = 1  # EM winding temperature of drive i [K]
    ESC_TEMP = 2  # ESC temperature of drive i [K]
    BATTERY_TEMP = 3  # cell temperature of battery pack i [K]


class HazardParams(NamedTuple):
    """C channels (C may be 0)."""

    driver: jnp.ndarray  # (C,) int32 index into drivers()
    model: jnp.ndarray  # (C,) int32 Model
    ea_over_k: jnp.ndarray  # (C,) activation energy / k_B [K] (arrhenius)
    reference: jnp.ndarray  # (C,) T_0 [K] (arrhenius) or x_0 [-] (load)
    exponent: jnp.ndarray  # (C,) n [-] (load)


def driver_index(driver: Driver, slot: int, n_units: int) -> int:
    """Position of ``driver`` of 0-based ``slot`` in the ``drivers`` vector."""
    return int(driver) * n_units + slot  # the packs' temperatures follow the 3 n drive quantities


def hazard_params(channels: list[tuple[Driver, int, Model, float, float, float]], n_units: int) -> HazardParams:
    """Params of channels (driver, slot, model, Ea [eV], reference, exponent), float32."""
    col = list(zip(*channels)) if channels else [()] * 6
    return HazardParams(
        np.array([driver_index(d, s, n_units) for d, s in zip(col[0], col[1])], np.int32),
        np.array(col[2], np.int32),
        np.array(col[3], np.float32) / np.float32(BOLTZMANN_EV),
        np.array(col[4], np.float32),
        np.array(col[5], np.float32),
    )


def drivers(dout: PowerOut, p_mcp) -> jnp.ndarray:
    """(3 n + packs,) driver vector of one step (module docstring); absent parts read 0 (a
    powertrain without a battery reads one 0)."""
    load = jnp.abs(dout.p_shaft) / p_mcp
    zero = jnp.zeros_like(load)
    parts = [load] + [zero if x is None else x for x in (dout.winding_temp, dout.esc_temp)]
    batt = jnp.zeros(1, load.dtype) if dout.pack_temp is None else dout.pack_temp
    return jnp.concatenate(parts + [batt])


def multiplier(hp: HazardParams, x: jnp.ndarray) -> jnp.ndarray:
    """(C,) rate multiplier g of each channel for the driver vector x."""
    v = x[hp.driver]
    arr = jnp.exp(hp.ea_over_k * (1.0 / hp.reference - 1.0 / jnp.maximum(v, 1.0)))
    load = jnp.power(v / hp.reference, hp.exponent)
    return jnp.where(hp.model == Model.ARRHENIUS, arr, jnp.where(hp.model == Model.LOAD, load, 1.0))


def excess_step(hp: HazardParams, excess: jnp.ndarray, dout: PowerOut, p_mcp, dt) -> jnp.ndarray:
    """E + (g - 1) dt: the carry's excess exposure [s] after one step of dt [s]."""
    return excess + (multiplier(hp, drivers(dout, p_mcp)) - 1.0) * dt


EMPTY = hazard_params([], 1)
