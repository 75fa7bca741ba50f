"""Battery of one branch: n packs in parallel on the DC bus, each a zero-order model with
C-rate limits, lumped heat and faults of its own.

Each pack: V = Voc(SoC) - R(T, SoC) I (paper III.E: zero-order model with current and
temperature effects, after NDARC). Voc is a pack open-circuit-voltage table over SoC (linear
interpolation); R follows an Arrhenius law in temperature and rises toward empty:
R = r_ref exp(ea / Rg (1/T - 1/t_ref)) (1 + k_soc (1 - SoC)^2).

The packs share the bus voltage V, so pack k carries I_k = (Voc_k - V) / R_k: together they are
one Thevenin source of Voc_bus = sum w_k Voc_k and R_bus = 1 / sum G_k (G_k = 1 / R_k, w_k =
G_k / sum G), and the bus current for a power request P solves R_bus I^2 - Voc_bus I + P = 0
(the smaller root). One pack is exactly the single-pack model; n equal packs of 1/n the energy
(pack_params(E / n): 1/n the charge, n times the resistance) behave as one pack of E. The
served power is capped at the emergency C-rate (14C) and the matched-load maximum of each pack,
summed; `p_available` is the mission limit (4C) the vehicle uses to scale the drives' current
limits, `p_emergency` the limit it may use after a detected fault.

Heat, per pack: C dT/dt = I^2 R + Q_self(T) - G (T - T_cool), with Q_self an Arrhenius
self-heating term (SEI decomposition) negligible at normal temperatures: when cooling fails it is
what turns overheating into thermal runaway. The packs exchange no heat (estimate: each in its
own enclosure behind propagation barriers, which is why a battery is split). The BMS
disconnects a pack (latched) at t_shutdown or when its SoC reaches 0, and isolates a pack whose
cell failure it has detected while another healthy pack stays on the bus (a string with lost
cells would be back-charged by the others); the last pack is never isolated for a cell
failure. SoC and temperature are summed with Kahan compensation: at dt = 0.02 s their per-step
changes (~1e-6 of SoC, ~1e-4 K) are near float32 resolution and would otherwise drift.

Faults (Component.BATTERY, slot k = pack k): cell_failure (magnitude = remaining fraction m:
Voc and charge capacity scale by m; R is kept, series cells lost times parallel capacity lost),
cooling_failure (heat conductance cut to g_residual at magnitude 1). Simultaneous cell failures
of one pack multiply.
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
    """State of the n packs; every field has shape (n,)."""

    soc: jnp.ndarray  # (n,) state of charge [-]
    soc_c: jnp.ndarray  # (n,) Kahan compensation of soc [-]
    temp: jnp.ndarray  # (n,) pack temperature [K]
    temp_c: jnp.ndarray  # (n,) Kahan compensation of temp [K]
    disconnected: jnp.ndarray  # (n,) bool BMS disconnect latch


class BatteryOut(NamedTuple):
    """Bus outputs (shape ()) and the packs' own (shape (n,))."""

    voltage: jnp.ndarray  # () terminal (DC bus) voltage [V]
    current: jnp.ndarray  # () discharge current, all packs [A]
    power: jnp.ndarray  # () terminal power delivered [W]
    p_available: jnp.ndarray  # () mission (4C) power limit now [W]
    p_emergency: jnp.ndarray  # () emergency (14C) power limit now [W]
    p_loss: jnp.ndarray  # () resistive loss sum I_k^2 R_k [W]
    soc: jnp.ndarray  # () usable state of charge: the connected packs' SoC over n (the packs'
    #   mean once none is connected) [-]
    temp: jnp.ndarray  # () hottest pack's temperature [K]
    disconnected: jnp.ndarray  # () bool: no pack on the bus
    pack_soc: jnp.ndarray  # (n,) each pack's state of charge after the step [-]
    pack_temp: jnp.ndarray  # (n,) each pack's temperature after the step [K]


def initial_battery_state(p: BatteryParams, soc0: float = 1.0, packs: int = 1) -> BatteryState:
    """`packs` packs at SoC soc0, at coolant temperature, connected."""
    z = jnp.zeros(packs, jnp.float32)
    return BatteryState(
        jnp.full(packs, soc0, jnp.float32), z, jnp.full(packs, p.t_coolant, jnp.float32), z,
        jnp.zeros(packs, jnp.bool_),
    )


def usable_soc(s: BatteryState) -> jnp.ndarray:
    """() the connected packs' state of charge over the pack count [-] (their mean once none is
    connected): the fraction of the battery's charge the bus can still draw on."""
    connected = ~s.disconnected
    return jnp.sum(jnp.where(connected | ~jnp.any(connected), s.soc, 0.0)) / s.soc.shape[0]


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


def _isolated(faults: F.FaultSet, connected, t) -> jnp.ndarray:
    """(n,) bool: packs the BMS takes off the bus now for a detected cell failure, while at
    least one connected pack without one stays on."""
    failed = F.detected_effect(faults, Component.BATTERY, Effect.CELL_FAILURE, connected.shape[0], t)
    return connected & failed & jnp.any(connected & ~failed)


def battery_step(
    p: BatteryParams, s: BatteryState, p_request, faults: F.FaultSet, t, dt
) -> tuple[BatteryState, BatteryOut]:
    """Advance the packs by dt [s] from t [s] while the drives request p_request [W] (() total)."""
    n = s.soc.shape[0]
    remaining = F.scale(faults, Component.BATTERY, Effect.CELL_FAILURE, n, t)
    m_cool = F.magnitude(faults, Component.BATTERY, Effect.COOLING_FAILURE, n, t)
    voc = remaining * open_circuit_voltage(p, s.soc)
    r = resistance(p, s.temp, s.soc)
    q = remaining * p.q_nom
    i_peak = voc / (2.0 * r)  # matched-load current: the most power a pack can give
    alive = ~s.disconnected & (s.soc > 0.0)
    on_bus = jnp.any(alive)

    def limit(c_rate):
        return jnp.sum(jnp.where(alive, _power_at(voc, r, jnp.minimum(c_rate * q / 3600.0, i_peak)), 0.0))

    p_avail, p_emerg = limit(p.c_mission), limit(p.c_emergency)
    g = jnp.where(alive, 1.0 / r, 0.0)
    w = g / jnp.maximum(jnp.sum(g), jnp.finfo(g.dtype).tiny)  # one pack: exactly 1
    voc_bus = jnp.sum(w * voc)
    r_bus = jnp.sum(w * w * r)  # = 1 / sum G, since w_k R_k = 1 / sum G; one pack: exactly R
    p_served = jnp.clip(p_request, -p_emerg, p_emerg)
    i_bus = jnp.where(
        on_bus,
        2.0 * p_served / (voc_bus + jnp.sqrt(jnp.maximum(voc_bus * voc_bus - 4.0 * r_bus * p_served, 0.0))),
        0.0,
    )
    v = jnp.where(on_bus, voc_bus - r_bus * i_bus, 0.0)
    i = jnp.where(alive, w * i_bus + g * (voc - voc_bus), 0.0)  # = G_k (Voc_k - V)
    p_loss = i * i * r
    q_self = p.q_self_ref * jnp.exp(p.ea_self / R_GAS * (1.0 / p.t_self_ref - 1.0 / s.temp))
    g_th = (1.0 - m_cool * (1.0 - p.g_residual)) / p.r_th
    d_temp = dt * (p_loss + q_self - g_th * (s.temp - p.t_coolant)) / p.c_th
    temp, temp_c = kahan_add(s.temp, s.temp_c, d_temp)
    temp = jnp.minimum(temp, p.t_max)
    soc, soc_c = kahan_add(s.soc, s.soc_c, -i * dt / q)
    soc = jnp.minimum(soc, 1.0)
    isolated = _isolated(faults, ~s.disconnected, t)
    disconnected = s.disconnected | (temp >= p.t_shutdown) | (soc <= 0.0) | isolated
    new = BatteryState(soc, soc_c, temp, temp_c, disconnected)
    return new, BatteryOut(v, i_bus, v * i_bus, p_avail, p_emerg, jnp.sum(p_loss), usable_soc(new), jnp.max(temp),
                           jnp.all(disconnected), soc, temp)


def pack_params(energy_wh: float, n_series: int = 240) -> BatteryParams:
    """Pack of energy_wh [Wh] on the NASA 400 Wh/kg basis (DESIGN.md 8), n_series NMC cells; a
    battery of n packs has pack_params(E / n) each (the same cells, n strings in parallel)."""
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
