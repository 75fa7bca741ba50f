"""Two-spool turboshaft engines of one branch: scheduled linear spool model, LQR power-turbine
governor, fuel flow, ratings, flameout and failure.

Model (paper III.D: linear models from the engine scheduled on flight condition and power
setting, an LQR governor on the power-turbine speed). Written in power units: ``q`` is the
steady shaft power the gas generator supports at its present speed Ng (the Ng-to-power map),
``u`` the power the fuel flow would sustain in steady state (fuel-to-power map). Then

    dq/dt = (u - q) / tau_g        gas-generator (HP) spool, the Ng deviation state
    dP/dt = (q - P) / tau_p        first-order power lag (gas path) to the power turbine

which at each operating point is the 2-state linear model of NASA TM-100991 (T700) with its
NG eigenvalue -1/tau_g. tau_g is scheduled on the power fraction pi = P / P_mrp(flight
condition) from the T700 table, and on flight condition by the corrected-parameter rule
(tau ~ 1/(delta/sqrt(theta))). The power turbine (LP spool) has no state here: it is geared
rigidly to the drivetrain (or to the generator), whose node speed the caller passes in; the
engine returns shaft torque P / Np. Both maps come from one table (power fraction -> Ng),
and each step is the exact solution of the two lags for a fuel command held over the step
(float32-stable at any dt).

Governor: u = S - K1 (q - P) - K3 e, e = Np - Np_ref, with the trim-power integrator
dS/dt = -K4 e - (K1 + K2) dP/dt (the LQI law u = P0 - K [q-P0, P-P0, e, int e] rewritten so
that S = P in steady state: gain scheduling is then bumpless). K comes from scipy's
continuous Riccati solver (float64) on the spool model plus the driven inertia and load,
on a grid of power fraction x density ratio; the step interpolates it bilinearly.
Fuel-flow (Ng) limits: u between flight idle (the fuel at which the gas generator gives no
shaft power at the governed Np: the schedule's zero-power point, 81 %Ng) and the rating (MRP
while the MRP allowance lasts, then MCP), and within an acceleration/deceleration margin of q.

Faults on Component.ENGINE: `failure` (power zero from onset for the rest of the flight,
whatever the spec's duration) and `flameout` (power zero while active; fuel off, the spool
runs down; afterwards it relights and spools up from where it is, through the acceleration
limit). The governor integrator is frozen while the engine is out. The overspeed protection
cuts the fuel for good when the power turbine passes `overspeed` (a lost load: broken shaft,
generator failure).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from sim_jax import faults as F
from sim_jax.interp import interp
from sim_jax.faults import Component, Effect
from sim_jax.generator import GENERATOR_ROTOR_INERTIA
from sim_jax.lqi import lqi_gain

HP = 745.699872  # [W per hp]
RPM = 2.0 * math.pi / 60.0  # [rad/s per rpm]
LB_PER_H = 0.45359237 / 3600.0  # [kg/s per lb/h]

# ISA troposphere: theta = sigma^(1/4.256), delta = sigma^(5.256/4.256). Corrected-parameter
# scaling: power ~ delta sqrt(theta) = sigma^1.352; spool time ~ sqrt(theta)/delta = sigma^-1.117.
LAPSE_EXP = 5.756 / 4.256
TAU_EXP = 4.756 / 4.256

# T700-GE-700 (NASA TM-100991): trim points of Appendix B / Table B.1 at SL standard day,
# shaft power [hp], Ng [rpm], and Table 1's 5-DOF NG eigenvalue [1/s]; 1,622 shp rating
# (UH-60A engine rating, secondary: Wikipedia); design speeds Ng 44,700 / Np 20,900 rpm and
# PT inertia 0.062 slug ft^2 (Table A.1).
T700_POWER_HP = (302.6, 552.6, 911.1)
T700_NG_RPM = (38072.0, 39768.0, 41638.0)
T700_NG_EIG = (-1.75, -2.08, -2.66)
T700_RATING_HP = 1622.0
T700_NG_DES, T700_NP_DES = 44700.0, 20900.0
T700_J_PT = 0.062 * 1.3558179  # [kg m^2]
# T700 fuel flow fit through the hover and descent trims, Wf = 164 + 0.343 P [lb/h, hp]
# (notes/sources 4a; predicts the 80-kt trim within 1 %); the intercept is scaled by rating.
T700_WF0_LBH, WF1_LB_PER_HPH = 164.0, 0.343
# Rolls-Royce M250-C20B (420 shp): N1 100 % = 50,970 rpm, N2 100 % = 33,290 rpm (memory,
# operator data); with the T700 it brackets the engine sizes here for the spool speeds.
M250_RATING_HP, M250_NG_DES, M250_NP_DES = 420.0, 50970.0, 33290.0


class TurboshaftParams(NamedTuple):
    """Engine constants shared by the n engines: float32 scalars, or (n,) to differ per engine;
    schedule tables as noted."""

    p_mrp: jnp.ndarray  # () maximum rated power, SLS [W]
    p_mcp: jnp.ndarray  # () maximum continuous power, SLS [W]
    mrp_time: jnp.ndarray  # () allowed time above MCP per flight [s]
    accel_margin: jnp.ndarray  # () |u - q| limit (acceleration schedule) / P_mrp [-]
    overspeed: jnp.ndarray  # () power-turbine overspeed trip, fraction of np_rated [-]
    share_rate: jnp.ndarray  # () load-sharing rate: trim pulled to the running engines' mean [1/s]
    sched_pi: jnp.ndarray  # (m,) power fractions P / P_mrp(flight condition) [-], from 0 to 1
    sched_ng: jnp.ndarray  # (m,) Ng / Ng_design at those fractions, steady state [-]
    sched_tau: jnp.ndarray  # (m,) gas-generator time constant at SLS [s]
    tau_p: jnp.ndarray  # () power lag [s] (kept below sched_tau)
    ng_design: jnp.ndarray  # () 100 % gas-generator speed [rpm]
    np_rated: jnp.ndarray  # () rated power-turbine speed [rad/s]
    pt_inertia: jnp.ndarray  # () power-turbine rotor inertia at its shaft [kg m^2]
    wf0: jnp.ndarray  # () fuel flow at zero power, SLS [kg/s] (scales with delta sqrt theta)
    wf1: jnp.ndarray  # () fuel flow per watt [kg/J]
    gain_sigma: jnp.ndarray  # (g,) density ratios of the gain table [-]
    gains: jnp.ndarray  # (m, g, 4) governor gains [K1, K2 (-), K3 (W s/rad), K4 (W/rad)]


class TurboshaftState(NamedTuple):
    """State of the n engines; every field has shape (n,)."""

    ng: jnp.ndarray  # (n,) gas-generator speed / design speed [-]
    power: jnp.ndarray  # (n,) power-turbine shaft power [W]
    trim: jnp.ndarray  # (n,) governor trim-power integrator S [W]
    t_above_mcp: jnp.ndarray  # (n,) time spent above MCP [s]
    tripped: jnp.ndarray  # (n,) bool overspeed trip latch (fuel cut for the rest of the flight)


class TurboOut(NamedTuple):
    """Outputs of the n engines; every field has shape (n,)."""

    torque: jnp.ndarray  # (n,) torque at the power-turbine shaft [N m] (>= 0)
    power: jnp.ndarray  # (n,) shaft power [W]
    ng: jnp.ndarray  # (n,) gas-generator speed [rpm]
    np: jnp.ndarray  # (n,) power-turbine speed [rpm]
    fuel_flow: jnp.ndarray  # (n,) [kg/s]
    power_limit: jnp.ndarray  # (n,) rating available now (MRP or MCP at the flight condition) [W]
    off: jnp.ndarray  # (n,) bool flamed out, failed or tripped


def lapse(rho_ratio) -> jnp.ndarray:
    """Power-available ratio at density ratio rho_ratio (ISA corrected-parameter rule) [-]."""
    return rho_ratio**LAPSE_EXP


def steady_fuel_flow(p: TurboshaftParams, power, rho_ratio=1.0) -> jnp.ndarray:
    """Fuel flow [kg/s] of an engine giving shaft power `power` [W] in steady state at density
    ratio rho_ratio: the zero-power flow scales with the engine's air flow (delta sqrt theta)."""
    return p.wf0 * lapse(rho_ratio) + p.wf1 * power


def _interp_gains(p: TurboshaftParams, pi, sigma):
    """(n, 4) gains at power fractions pi (n,) and density ratio sigma () (bilinear, clamped)."""
    m, g = p.sched_pi.shape[0], p.gain_sigma.shape[0]
    fi = interp(pi, p.sched_pi, jnp.arange(m, dtype=pi.dtype))
    fs = interp(sigma, p.gain_sigma, jnp.arange(g, dtype=pi.dtype))
    i0 = jnp.clip(jnp.floor(fi).astype(jnp.int32), 0, m - 2)
    j0 = jnp.clip(jnp.floor(fs).astype(jnp.int32), 0, g - 2)
    wi, wj = (fi - i0)[:, None, None], fs - j0
    row = p.gains[i0] * (1.0 - wi) + p.gains[i0 + 1] * wi  # (n, g, 4)
    return row[:, j0] * (1.0 - wj) + row[:, j0 + 1] * wj


def _lags(q0, qt, p0, tau_g, tau_p, dt):
    """Exact step of the cascade q -> P for q relaxing from q0 to qt with tau_g."""
    eg, ep = jnp.exp(-dt / tau_g), jnp.exp(-dt / tau_p)
    return qt + (p0 - qt) * ep + (q0 - qt) * tau_g / (tau_g - tau_p) * (eg - ep)


def initial_turboshaft_state(p: TurboshaftParams, n: int, power, rho_ratio=1.0) -> TurboshaftState:
    """n engines in steady state at shaft power `power` [W] each (() or (n,)), clipped to the
    MRP at density ratio rho_ratio."""
    p_av = p.p_mrp * lapse(jnp.asarray(rho_ratio, jnp.float32))
    pw = jnp.broadcast_to(jnp.minimum(jnp.asarray(power, jnp.float32), p_av), (n,))
    pi = pw / p_av
    ng = interp(pi, p.sched_pi, p.sched_ng)
    return TurboshaftState(ng, pw, pw, jnp.zeros((n,), jnp.float32), jnp.zeros((n,), bool))


def _trim_update(p, s, k, err, power, pushing, off, p_lim, dt):
    """Governor integrator S: -K4 e dt (held while the fuel command sits on a limit it would
    push past) - (K1 + K2) dP, plus load sharing, which moves trim between the running engines
    (it sums to zero, so the speed stays isochronous; the factor 1 + K1 + K2 makes share_rate
    the rate at which their steady powers converge). Frozen while an engine is out."""
    run = (~off).astype(power.dtype)
    share = (jnp.sum(power * run) / jnp.maximum(jnp.sum(run), 1.0) - power) * run
    d_trim = (
        -(k[:, 0] + k[:, 1]) * (power - s.power)
        - jnp.where(pushing, 0.0, k[:, 3] * err * dt)
        + (1.0 + k[:, 0] + k[:, 1]) * p.share_rate * share * dt
    )
    return jnp.where(off, s.trim, jnp.clip(s.trim + d_trim, 0.0, p_lim))


def turboshaft_step(
    p: TurboshaftParams, s: TurboshaftState, np_ref, n_p, rho_ratio, faults: F.FaultSet, t, dt
) -> tuple[TurboshaftState, TurboOut]:
    """Advance the n engines by dt [s] from t [s].

    np_ref () governed power-turbine speed [rad/s]; n_p (n,) power-turbine speeds now [rad/s]
    (drivetrain node speed x gear ratio); rho_ratio () air density / SLS density [-].
    """
    n = n_p.shape[0]
    p_av = p.p_mrp * lapse(rho_ratio)  # MRP at this flight condition
    p_mcp = p.p_mcp * lapse(rho_ratio)
    p_lim = jnp.where(s.t_above_mcp < p.mrp_time, p_av, p_mcp)
    tripped = s.tripped | (n_p > p.overspeed * p.np_rated)
    failed = F.since_onset(faults, Component.ENGINE, Effect.FAILURE, n, t) >= 0.0
    off = failed | F.active(faults, Component.ENGINE, Effect.FLAMEOUT, n, t) | tripped
    q0 = p_av * interp(s.ng, p.sched_ng, p.sched_pi)
    tau_g = interp(q0 / p_av, p.sched_pi, p.sched_tau) / rho_ratio**TAU_EXP
    k = _interp_gains(p, q0 / p_av, rho_ratio)
    err = n_p - np_ref
    raw = s.trim - k[:, 0] * (q0 - s.power) - k[:, 2] * err
    hi = jnp.minimum(p_lim, q0 + p.accel_margin * p_av)
    lo = jnp.minimum(jnp.maximum(0.0, q0 - p.accel_margin * p_av), hi)  # flight idle: no power
    u = jnp.where(off, 0.0, jnp.clip(raw, lo, hi))
    ng_t = jnp.where(off, 0.0, interp(u / p_av, p.sched_pi, p.sched_ng))
    ng = ng_t + (s.ng - ng_t) * jnp.exp(-dt / tau_g)
    power = jnp.where(off, 0.0, jnp.maximum(_lags(q0, u, s.power, tau_g, p.tau_p, dt), 0.0))
    pushing = ((raw > hi) & (err < 0.0)) | ((raw < lo) & (err > 0.0))
    trim = _trim_update(p, s, k, err, power, pushing, off, p_lim, dt)
    t_mcp = s.t_above_mcp + jnp.where(power > p_mcp, dt, 0.0)
    fuel = jnp.where(off, 0.0, steady_fuel_flow(p, u, rho_ratio))
    torque = power / jnp.maximum(n_p, 1e-3 * p.np_rated)
    out = TurboOut(
        torque, power, ng * p.ng_design, n_p / RPM, fuel, jnp.where(off, 0.0, p_lim), off
    )
    return TurboshaftState(ng, power, trim, t_mcp, tripped), out


# ----------------------------------------------------------------------------- parameters


def _spool_speeds(p_mrp_hp: float) -> tuple[float, float]:
    """(Ng design, Np rated) [rpm] log-log interpolated in rating between the M250-C20B and the
    T700 (estimate: small turboshafts spin faster; geometric similarity alone, speed ~ P^-1/2,
    overstates it against these two engines)."""
    x = math.log(p_mrp_hp / M250_RATING_HP) / math.log(T700_RATING_HP / M250_RATING_HP)
    ng = M250_NG_DES * (T700_NG_DES / M250_NG_DES) ** x
    npt = M250_NP_DES * (T700_NP_DES / M250_NP_DES) ** x
    return ng, npt


def pt_inertia(p_mrp_hp: float) -> float:
    """Power-turbine rotor inertia [kg m^2] of an engine of MRP p_mrp_hp [hp]: the T700's scaled
    at constant J w^2 / P^1.5 (geometric similarity; an estimate)."""
    np_des = _spool_speeds(p_mrp_hp)[1]
    return T700_J_PT * (T700_NP_DES / np_des) ** 2 * (p_mrp_hp / T700_RATING_HP) ** 1.5


def _schedule(tau_scale: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(pi, Ng fraction, tau_g) tables: the three T700 trims as fractions of its rating, with
    Ng extrapolated linearly to zero power and to the rating from the end segments."""
    pi = np.array(T700_POWER_HP) / T700_RATING_HP
    ng = np.array(T700_NG_RPM) / T700_NG_DES
    tau = -1.0 / np.array(T700_NG_EIG) * tau_scale
    ng0 = ng[0] - pi[0] * (ng[1] - ng[0]) / (pi[1] - pi[0])
    ng1 = ng[-1] + (1.0 - pi[-1]) * (ng[-1] - ng[-2]) / (pi[-1] - pi[-2])
    return (
        np.concatenate([[0.0], pi, [1.0]]),
        np.concatenate([[ng0], ng, [ng1]]),
        np.concatenate([[tau[0]], tau, [tau[-1]]]),
    )


def governor_plant(pi, tau, tau_p, p_mrp, np_rated, j_shaft, load_exponent, sigma):
    """(A, B, C) of the governor design model at power fraction pi, SLS time constant tau and
    density ratio sigma: states [q - P0, P - P0, e], input u - P0, output e (float64).

    The spool lags at tau / sigma^TAU_EXP; the driven shaft J w0 de/dt = dP - (1 + k) P0 / w0 e
    (engine torque P / w; load torque ~ w^k: k = 2 for a fixed-pitch rotor, -1 for a
    constant-power generator load), with P0 = pi P_mrp lapse(sigma), w0 = np_rated and
    J = j_shaft, the inertia each engine drives at its own shaft.
    """
    tg = tau / sigma**TAU_EXP
    p0 = pi * p_mrp * sigma**LAPSE_EXP
    jw = j_shaft * np_rated
    a = np.array(
        [
            [-1.0 / tg, 0.0, 0.0],
            [1.0 / tau_p, -1.0 / tau_p, 0.0],
            [0.0, 1.0 / jw, -(1.0 + load_exponent) * p0 / (jw * np_rated)],
        ]
    )
    return a, np.array([[1.0 / tg], [0.0], [0.0]]), np.array([[0.0, 0.0, 1.0]])


def governor_gains(
    sched_pi, sched_tau, tau_p, p_mrp, np_rated, j_shaft, load_exponent, gain_sigma, max_dev
) -> np.ndarray:
    """(m, g, 4) LQR gains [K1, K2, K3, K4] of the power-turbine governor on the grid
    sched_pi x gain_sigma (float64, scipy's continuous Riccati solver through lqi_gain); Bryson
    weights from max_dev = largest deviations of (q - P, P - P0, e, int e, u)."""
    d_qp, d_p, d_e, d_z, d_u = max_dev
    qd = 1.0 / np.square([d_qp, d_p, d_e, d_z])
    rd = 1.0 / np.square([d_u])
    out = np.zeros((len(sched_pi), len(gain_sigma), 4))
    for i, (pi, tau) in enumerate(zip(sched_pi, sched_tau)):
        for j, sig in enumerate(gain_sigma):
            a, b, c = governor_plant(pi, tau, tau_p, p_mrp, np_rated, j_shaft, load_exponent, sig)
            out[i, j] = lqi_gain(a, b, c, qd, rd)[0]
    return out


GOVERNOR_MAX_DEV = (0.05, 0.5, 0.01, 0.01, 0.3)
"""Bryson deviations of the governor design, as fractions of P_mrp (q - P, P - P0, u) and of
np_rated (e [rad/s], int e [rad] over 1 s): 1 % speed error is worth 30 % of MRP in fuel."""


def turboshaft_params(
    p_mrp_hp: float,
    j_shaft: float,
    load_exponent: float,
    *,
    mcp_fraction: float = 0.85,
    tau_scale: float = 1.0 / 0.481,
) -> TurboshaftParams:
    """Engine of maximum rated power p_mrp_hp [hp] whose governor drives inertia j_shaft
    [kg m^2] (at its own power-turbine shaft, its share of a common drivetrain) against a load
    torque ~ speed^load_exponent.

    tau_scale: gas-generator time constants are the T700's (TM-100991 Table 1, 0.38-0.57 s
    from hover to descent power) times tau_scale. The default, 1 / 0.481, calibrates the
    T700's 80-kt level-flight value to the paper's "about one second" (III.D, where the
    spool inertias are calibrated to that time constant), keeping the T700's variation with
    power: 0.78 s at high power to 1.19 s near idle. tau_scale = 1 gives the T700 itself.
    """
    p_mrp = p_mrp_hp * HP
    ng_des, np_des = _spool_speeds(p_mrp_hp)
    np_rated = np_des * RPM
    pi, ng, tau = _schedule(tau_scale)
    tau_p = 1.0 / 52.2  # T700 Table 1: P3 (compressor-discharge volume) mode -52 1/s, the
    #   fastest gas-path lag that shows at a 0.05 s step; the P41/P45 modes (-4,000 1/s) are instant
    gain_sigma = np.array([0.5, 0.75, 1.0, 1.25])
    f = GOVERNOR_MAX_DEV
    max_dev = (f[0] * p_mrp, f[1] * p_mrp, f[2] * np_rated, f[3] * np_rated, f[4] * p_mrp)
    gains = governor_gains(
        pi, tau, tau_p, p_mrp, np_rated, j_shaft, load_exponent, gain_sigma, max_dev
    )
    vals = {
        "p_mrp": p_mrp,
        "p_mcp": mcp_fraction * p_mrp,  # estimate: MCP 85 % of MRP, a typical turboshaft spread
        "mrp_time": 600.0,  # estimate: MRP as a 10-minute takeoff rating (NDARC's usual set)
        "accel_margin": 0.6,  # estimate: fuel may lead the Ng power by 60 % of MRP (10-15 %Ng/s)
        "overspeed": 1.2,  # estimate: PT overspeed protection, typically 115-120 % Np
        "share_rate": 0.5,  # estimate: twin-engine torque matching within ~2 s
        "sched_pi": pi,
        "sched_ng": ng,
        "sched_tau": tau,
        "tau_p": tau_p,
        "ng_design": ng_des,
        "np_rated": np_rated,
        "pt_inertia": pt_inertia(p_mrp_hp),
        # T700 fit, intercept scaled by rating (T700 1,622 shp); slope kept (fuel per hp)
        "wf0": T700_WF0_LBH * p_mrp_hp / T700_RATING_HP * LB_PER_H,
        "wf1": WF1_LB_PER_HPH * LB_PER_H / HP,
        "gain_sigma": gain_sigma,
        "gains": gains,
    }
    return TurboshaftParams(**{k: jnp.asarray(v, jnp.float32) for k, v in vals.items()})


FT = 0.3048
QUAD_TS_OMEGA = 550.0 * FT / 2.80  # [S18] tip speed 550 ft/s, R = 9.2 ft: 59.9 rad/s
QUAD_TS_ROTOR_INERTIA = 4 * 1.1 * 3 * 1.225 * 5.73 * (0.065 * math.pi * 2.80 / 3) * 2.80**4 / 3.66
"""Four rotors about their shafts [kg m^2] (297): the estimate of vehicles/build.py (3 blades
of flap inertia rho a c R^4 / Lock, Lock 3.66, a 5.73, plus 10 % hub) for [S18]'s R = 2.80 m,
solidity 0.065."""


def quad_turboshaft_engine_params(
    rotor_inertia: float = QUAD_TS_ROTOR_INERTIA,
    omega_rotor: float = QUAD_TS_OMEGA,
    n_engines: int = 2,
    p_mrp_hp: float = 450.0,
) -> TurboshaftParams:
    """The turboshaft quadrotor's engines: MRP 450 hp each at SLS (paper III.D; its table 2's
    240 hp is the NDARC rating). Each governor is designed on its share of the drivetrain:
    (rotor-equivalent inertia / N^2 + n PT inertias) / n at its shaft, N = Np / omega_rotor,
    against the rotors' torque ~ omega^2."""
    ratio = _spool_speeds(p_mrp_hp)[1] * RPM / omega_rotor
    j_shaft = rotor_inertia / ratio**2 / n_engines + pt_inertia(p_mrp_hp)
    return turboshaft_params(p_mrp_hp, j_shaft, 2.0)


def hybrid_engine_params(p_mrp_hp: float = 950.0) -> TurboshaftParams:
    """The series hybrid's engine: MRP about 950 hp at SLS (paper III.D), directly driving the
    generator (its governor holds Np against the generator's constant-power load, exponent -1,
    on the PT + generator rotor inertia)."""
    return turboshaft_params(p_mrp_hp, pt_inertia(p_mrp_hp) + GENERATOR_ROTOR_INERTIA, -1.0)
