"""Battery pack of one branch: zero-order model, C-rate limits, lumped heat, faults.

V = Voc(SoC) - R(T, SoC) I (paper III.E: zero-order model with current and temperature
effects, after NDARC). Voc is a pack open-circuit-voltage table over SoC (linear
interpolation); R follows an Arrhenius law in temperature and rises toward empty:
R = r_ref exp(ea / Rg (1/T - 1/t_ref)) (1 + k_soc (1 - SoC)^2).
The current for a power request P solves R I^2 - Voc I + P = 0 (the smaller root); the served
power is capped at the emergency C-rate (14C) and the matched-load maximum; `p_available` is
the mission limit (4C) the vehicle uses to scale the drives' current limits, `p_emergency` the
limit it may use after a detected fault. Heat: C dT/dt = I^2 R + Q_self(T) - G (T - T_cool),
with Q_self an Arrhenius self-heating term (SEI decomposition) negligible at normal
temperatures: when cooling fails it is what turns overheating into thermal runaway. The BMS
disconnects the pack (latched) at t_shutdown or when SoC reaches 0: available power 0.
SoC and temperature are summed with Kahan compensation: at dt = 0.02 s their per-step changes
(~1e-6 of SoC, ~1e-4 K) are near float32 resolution and would otherwise drift.

Faults (Component.BATTERY slot 0): cell_failure (magnitude = remaining fraction m: Voc and
charge capacity scale by m; R is kept, series cells lost times parallel capacity lost),
cooling_failure (heat conductance cut to g_residual at magnitude 1). Simultaneous cell
failures multiply.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from sim_jax import faults as F
from sim_jax.interp import interp
from sim_jax.faults import Component, Effect

R_GAS = 8.314462618  # molar gas constant [J/(mol K)]
CELSIUS = 273.15  # [K at 0 degC]

# Cell open-circuit voltage of an NMC/graphite cell at SoC = 0, 0.1, ..., 1 [V] (estimate: a
# typical published NMC OCV curve, 3.0 V cut-off to 4.18 V full).
NMC_CELL_OCV = (3.00, 3.45, 3.55, 3.62, 3.67, 3.73, 3.80, 3.88, 3.96, 4.06, 4.18)


class BatteryParams(NamedTuple):
    """Pack constants; float32 scalars (shape ()) except ocv."""

    ocv: jnp.ndarray  # (m,) pack open-circuit voltage at SoC = linspace(0, 1, m) [V]
    q_nom: jnp.ndarray  # () charge capacity [C] (A s)
    r_ref: jnp.ndarray  # () pack resistance at t_ref and SoC 1 [ohm]
    t_ref: jnp.ndarray  # () reference temperature of r_ref [K]
    ea: jnp.ndarray  # () activation energy of the resistance [J/mol]
    k_soc: jnp.ndarray  # () resistance rise at SoC 0 [-]
    c_mission: jnp.ndarray  # () max mission discharge C-rate [1/h]
    c_emergency: jnp.ndarray  # () max emergency discharge C-rate [1/h]
    c_th: jnp.ndarray  # () pack heat capacity [J/K]
    r_th: jnp.ndarray  # () pack thermal resistance to coolant [K/W]
    t_coolant: jnp.ndarray  # () coolant temperature [K]
    g_residual: jnp.ndarray  # () heat conductance left after a full cooling failure [-]
    t_shutdown: jnp.ndarray  # () BMS disconnect temperature [K]
    q_self_ref: jnp.ndarray  # () self-heating power at t_self_ref [W]
    t_self_ref: jnp.ndarray  # () reference temperature of q_self_ref [K]
    ea_self: jnp.ndarray  # () activation energy of the self-heating [J/mol]
    t_max: jnp.ndarray  # () temperature ceiling of the runaway (reactants spent) [K]


class BatteryState(NamedTuple):
    """Pack state; every field has shape ()."""

    soc: jnp.ndarray  # () state of charge [-]
    soc_c: jnp.ndarray  # () Kahan compensation of soc [-]
    temp: jnp.ndarray  # () pack temperature [K]
    temp_c: jnp.ndarray  # () Kahan compensation of temp [K]
    disconnected: jnp.ndarray  # () bool BMS disconnect latch


class BatteryOut(NamedTuple):
    """Pack outputs; every field has shape ()."""

    voltage: jnp.ndarray  # () terminal (DC bus) voltage [V]
    current: jnp.ndarray  # () discharge current [A]
    power: jnp.ndarray  # () terminal power delivered [W]
    p_available: jnp.ndarray  # () mission (4C) power limit now [W]
    p_emergency: jnp.ndarray  # () emergency (14C) power limit now [W]
    p_loss: jnp.ndarray  # () resistive loss I^2 R [W]
    soc: jnp.ndarray  # () state of charge after the step [-]
    temp: jnp.ndarray  # () pack temperature after the step [K]
    disconnected: jnp.ndarray  # () bool


def initial_battery_state(p: BatteryParams, soc0: float = 1.0) -> BatteryState:
    """Pack at SoC soc0, at coolant temperature, connected."""
    z = jnp.float32(0.0)
    return BatteryState(
        jnp.float32(soc0), z, jnp.asarray(p.t_coolant, jnp.float32), z, jnp.bool_(False)
    )


def open_circuit_voltage(p: BatteryParams, soc) -> jnp.ndarray:
    """Healthy pack Voc [V] at SoC (clipped to [0, 1])."""
    grid = jnp.linspace(0.0, 1.0, p.ocv.shape[0], dtype=p.ocv.dtype)
    return interp(jnp.clip(soc, 0.0, 1.0), grid, p.ocv)


def resistance(p: BatteryParams, temp, soc) -> jnp.ndarray:
    """Pack resistance [ohm] at temperature [K] and SoC."""
    arr = jnp.exp(p.ea / R_GAS * (1.0 / temp - 1.0 / p.t_ref))
    return p.r_ref * arr * (1.0 + p.k_soc * (1.0 - jnp.clip(soc, 0.0, 1.0)) ** 2)


def stored_energy(p: BatteryParams, soc, remaining=1.0) -> jnp.ndarray:
    """Chemical energy above SoC 0 [J]: q remaining * integral of Voc remaining dSoC (exact for the
    piecewise-linear table); `remaining` is the cell_failure fraction."""
    m = p.ocv.shape[0]
    h = 1.0 / (m - 1)
    cum = jnp.concatenate(
        [jnp.zeros((1,), p.ocv.dtype), jnp.cumsum(0.5 * h * (p.ocv[:-1] + p.ocv[1:]))]
    )
    s = jnp.clip(soc, 0.0, 1.0)
    k = jnp.clip(jnp.floor(s / h).astype(jnp.int32), 0, m - 2)
    x = s - k.astype(p.ocv.dtype) * h
    slope = (p.ocv[k + 1] - p.ocv[k]) / h
    return remaining**2 * p.q_nom * (cum[k] + p.ocv[k] * x + 0.5 * slope * x * x)


def _power_at(voc, r, i):
    return (voc - r * i) * i


def kahan_add(x, c, dx):
    """Compensated x + dx: returns (sum, new compensation)."""
    y = dx - c
    s = x + y
    return s, (s - x) - y


def battery_step(
    p: BatteryParams, s: BatteryState, p_request, faults: F.FaultSet, t, dt
) -> tuple[BatteryState, BatteryOut]:
    """Advance the pack by dt [s] from t [s] while the drives request p_request [W] (() total)."""
    remaining = F.scale(faults, Component.BATTERY, Effect.CELL_FAILURE, 1, t)[0]
    m_cool = F.magnitude(faults, Component.BATTERY, Effect.COOLING_FAILURE, 1, t)[0]
    voc = remaining * open_circuit_voltage(p, s.soc)
    r = resistance(p, s.temp, s.soc)
    q = remaining * p.q_nom
    i_peak = voc / (2.0 * r)  # matched-load current: the most power the pack can give
    alive = ~s.disconnected & (s.soc > 0.0)

    def limit(c_rate):
        return jnp.where(alive, _power_at(voc, r, jnp.minimum(c_rate * q / 3600.0, i_peak)), 0.0)

    p_avail, p_emerg = limit(p.c_mission), limit(p.c_emergency)
    p_served = jnp.clip(p_request, -p_emerg, p_emerg)
    i = jnp.where(
        alive,
        2.0 * p_served / (voc + jnp.sqrt(jnp.maximum(voc * voc - 4.0 * r * p_served, 0.0))),
        0.0,
    )
    v = jnp.where(alive, voc - r * i, 0.0)
    p_loss = i * i * r
    q_self = p.q_self_ref * jnp.exp(p.ea_self / R_GAS * (1.0 / p.t_self_ref - 1.0 / s.temp))
    g = (1.0 - m_cool * (1.0 - p.g_residual)) / p.r_th
    d_temp = dt * (p_loss + q_self - g * (s.temp - p.t_coolant)) / p.c_th
    temp, temp_c = kahan_add(s.temp, s.temp_c, d_temp)
    temp = jnp.minimum(temp, p.t_max)
    soc, soc_c = kahan_add(s.soc, s.soc_c, -i * dt / q)
    soc = jnp.minimum(soc, 1.0)
    disconnected = s.disconnected | (temp >= p.t_shutdown) | (soc <= 0.0)
    new = BatteryState(soc, soc_c, temp, temp_c, disconnected)
    return new, BatteryOut(v, i, v * i, p_avail, p_emerg, p_loss, soc, temp, disconnected)


def pack_params(energy_wh: float, n_series: int = 240) -> BatteryParams:
    """Pack of energy_wh [Wh] on the NASA 400 Wh/kg basis (DESIGN.md 8), n_series NMC cells."""
    ocv = jnp.asarray(NMC_CELL_OCV, jnp.float32) * n_series
    mean_ocv = float(jnp.mean(0.5 * (ocv[:-1] + ocv[1:])))  # = integral of Voc over SoC
    q_nom = energy_wh * 3600.0 / mean_ocv  # so that stored_energy(1) = energy_wh
    i_1c = q_nom / 3600.0
    mass = energy_wh / 400.0  # [kg]
    r_ref = 0.03 * mean_ocv / i_1c  # estimate: 3 % voltage sag at 1C, full, 25 degC (energy cells)
    vals = {
        "ocv": ocv,
        "q_nom": q_nom,
        "r_ref": r_ref,
        "t_ref": 25.0 + CELSIUS,
        "ea": 30.0e3,  # estimate: Li-ion impedance activation energies are 20-50 kJ/mol
        "k_soc": 0.5,  # estimate: DC resistance ~50 % higher near empty
        "c_mission": 4.0,
        "c_emergency": 14.0,  # NASA RVLT basis (DESIGN.md 8)
        "c_th": mass * 1000.0,  # estimate: cell specific heat ~1 kJ/(kg K)
        "r_th": 25.0 / ((4.0 * i_1c) ** 2 * r_ref),  # estimate: cooling holds 25 K at continuous 4C
        "t_coolant": 25.0 + CELSIUS,
        "g_residual": 0.05,  # estimate: natural convection left when the liquid loop fails
        "t_shutdown": 60.0 + CELSIUS,  # typical Li-ion discharge temperature limit
        "q_self_ref": mass * 1.0,  # estimate: 1 W/kg of exothermic self-heating at 90 degC
        "t_self_ref": 90.0 + CELSIUS,
        "ea_self": 1.35e5,  # SEI decomposition activation energy (Hatchard et al. 2001)
        "t_max": 800.0 + CELSIUS,  # estimate: peak cell temperature in a runaway
    }
    return BatteryParams(**{f: jnp.asarray(vals[f], jnp.float32) for f in BatteryParams._fields})


def electric_quad_battery_params() -> BatteryParams:
    """Electric quadrotor pack: 552 kWh (paper Figure 11 table, NDARC row). NASA's report on its
    six-passenger electric quadrotor gives 369 kWh; the paper's figure is kept (pass 369e3 to
    pack_params to study NASA's sizing)."""
    return pack_params(552.0e3)


def hybrid_quad_battery_params() -> BatteryParams:
    """Series-hybrid quadrotor pack: 83.4 kWh (paper Figure 11 table)."""
    return pack_params(83.4e3)
