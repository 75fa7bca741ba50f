"""Electric drives (PMSM + ESC) of one branch: q-axis current loop, limits, losses, heat, faults.

Model (paper III.E, Figure 10): the d-axis is neglected (surface PMSM, id = 0), so torque is
T = 1.5 p lambda iq. The ESC's PI current loop is tuned by pole-zero cancellation (Kp = Lq wc,
Ki = Rs wc) with back-EMF feed-forward; the closed loop from the reference to iq is then exactly
wc / (s + wc) (the cancelled pole -Rs/Lq is not excited from the reference), and it is stepped
with its exact solution for a reference that ramps linearly over the step (the output of the
rate limiter), so any vehicle step dt is stable in float32 (DESIGN.md 3). Voltage saturation is
handled by limiting the reference to the steady-state current the bus can drive,
(±v_max - p omega lambda) / Rs with v_max = mod_index v_bus / sqrt(3), which is also the PI's
anti-windup.

Request chain: iq_request -> clip to the torque limit (IRP power while the IRP allowance lasts,
then MCP; constant torque below the base speed, constant power above), the ESC current limit,
the voltage limit and the battery's power share -> current rate limiter -> current loop.
IRP: the paper allows it 30 min; here the time spent above MCP accumulates over the flight
(no recovery, conservative) and once `irp_time` is used up the limit is MCP.

Faults on Component.MOTOR (DESIGN.md 4), combined by fixed rules (never event order):
capacity scales multiply (low_torque magnitude x thermal derating); additive torques sum
(ripple, high_torque offset, short-circuit profiles, all in units of the rated torque and
not subject to the limits); the drive is off (torque, iq, power, losses 0) if any of
no_torque, over-temperature shutdown (latched), or short_circuit_1 after its trip time holds.
Oscillation frequencies are low equivalent frequencies (keep them under 1/(4 dt)): the vehicle
step cannot resolve the electrical frequency, and at system level the mean and amplitude
acting on the drivetrain are what matter.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax.numpy as jnp

from sim_jax import efficiency_map as em
from sim_jax import faults as F
from sim_jax.faults import Component, Effect

_SQRT3 = math.sqrt(3.0)


class DriveParams(NamedTuple):
    """One drive's constants, shared by the n drives: float32 scalars (shape ()), or (n,) to
    differ per drive."""

    pole_pairs: jnp.ndarray  # () pole pairs [-]
    flux_linkage: jnp.ndarray  # () permanent-magnet flux linkage [Wb]
    rs: jnp.ndarray  # () stator phase resistance [ohm]
    lq: jnp.ndarray  # () q-axis inductance [H]
    wc: jnp.ndarray  # () current-loop bandwidth [rad/s]
    mod_index: jnp.ndarray  # () max phase-voltage amplitude / (v_bus / sqrt 3) [-]
    omega_base: jnp.ndarray  # () rated (base) speed, where MCP/IRP are quoted [rad/s]
    p_mcp: jnp.ndarray  # () maximum continuous power at and above base speed [W]
    p_irp: jnp.ndarray  # () intermediate rated power at and above base speed [W]
    irp_time: jnp.ndarray  # () allowed time above MCP per flight [s]
    i_max: jnp.ndarray  # () ESC current limit (q-axis amplitude) [A]
    di_max: jnp.ndarray  # () current-reference rate limit [A/s]
    eff: em.EffMapParams  # loss model / efficiency map of EM + ESC
    c_em: jnp.ndarray  # () EM heat capacity [J/K]
    c_esc: jnp.ndarray  # () ESC heat capacity [J/K]
    r_em: jnp.ndarray  # () EM thermal resistance to coolant [K/W]
    r_esc: jnp.ndarray  # () ESC thermal resistance to coolant [K/W]
    t_coolant: jnp.ndarray  # () coolant temperature [K]
    g_residual: jnp.ndarray  # () heat conductance left after a full cooling failure [-]
    t_warn_em: jnp.ndarray  # () EM warning temperature, derating starts [K]
    t_shut_em: jnp.ndarray  # () EM shutdown temperature [K]
    t_warn_esc: jnp.ndarray  # () ESC warning temperature [K]
    t_shut_esc: jnp.ndarray  # () ESC shutdown temperature [K]
    derate_min: jnp.ndarray  # () capacity left at the shutdown temperature (linear derating) [-]
    ripple_freq: jnp.ndarray  # () torque_ripple frequency [Hz]
    sc_freq: jnp.ndarray  # () short_circuit_2/3 oscillation frequency [Hz]
    sc1_trip_time: jnp.ndarray  # () short_circuit_1: time until the ESC switches the drive off [s]
    sc1_tau: jnp.ndarray  # () short_circuit_1: decay time of the torque transient [s]
    sc2_drag: jnp.ndarray  # () short_circuit_2: mean braking torque / rated torque [-]
    sc3_decay: jnp.ndarray  # () short_circuit_3: envelope decay time [s]


class DriveState(NamedTuple):
    """State of the n drives; every field has shape (n,)."""

    iq: jnp.ndarray  # (n,) q-axis current of the healthy loop [A]
    iq_ref: jnp.ndarray  # (n,) rate-limited current reference [A]
    t_em: jnp.ndarray  # (n,) EM temperature [K]
    t_esc: jnp.ndarray  # (n,) ESC temperature [K]
    shutdown: jnp.ndarray  # (n,) bool over-temperature shutdown latch
    t_above_mcp: jnp.ndarray  # (n,) time spent above MCP [s]


class DriveOut(NamedTuple):
    """Outputs of the n drives; every field has shape (n,)."""

    torque: jnp.ndarray  # (n,) shaft torque to the gearbox [N m]
    iq: jnp.ndarray  # (n,) q-axis current, faults included [A]
    p_shaft: jnp.ndarray  # (n,) shaft power [W]
    p_elec: jnp.ndarray  # (n,) power drawn from the DC bus (shaft + EM + ESC losses) [W]
    p_loss: jnp.ndarray  # (n,) EM + ESC losses [W]
    torque_limit: jnp.ndarray  # (n,) torque available to the controller now [N m]
    t_em: jnp.ndarray  # (n,) EM temperature [K]
    t_esc: jnp.ndarray  # (n,) ESC temperature [K]
    off: jnp.ndarray  # (n,) bool drive switched off (no_torque, shutdown, sc1 trip)


def torque_constant(p: DriveParams) -> jnp.ndarray:
    """kt = 1.5 p lambda [N m/A] (amplitude-invariant dq transform)."""
    return 1.5 * p.pole_pairs * p.flux_linkage


def torque_for_iq(p: DriveParams, iq) -> jnp.ndarray:
    """Electromagnetic torque [N m] of q-axis current iq [A]."""
    return torque_constant(p) * iq


def iq_for_torque(p: DriveParams, torque) -> jnp.ndarray:
    """q-axis current [A] for torque [N m]."""
    return torque / torque_constant(p)


def current_pi_gains(p: DriveParams) -> tuple[jnp.ndarray, jnp.ndarray]:
    """Pole-zero-cancellation PI gains of the current loop: (Kp = Lq wc [ohm], Ki = Rs wc
    [ohm/s])."""
    return p.lq * p.wc, p.rs * p.wc


def initial_drive_state(p: DriveParams, n: int) -> DriveState:
    """n drives at rest, at coolant temperature."""
    z = jnp.zeros((n,), jnp.float32)
    tc = jnp.full((n,), p.t_coolant, jnp.float32)
    return DriveState(z, z, tc, tc, jnp.zeros((n,), bool), z)


def thermal_capacity(p: DriveParams, t_em, t_esc) -> jnp.ndarray:
    """Capacity factor [-]: 1 below the warning temperatures, linear to derate_min at shutdown."""

    def f(t, warn, shut):
        return 1.0 - (1.0 - p.derate_min) * jnp.clip((t - warn) / (shut - warn), 0.0, 1.0)

    return jnp.minimum(f(t_em, p.t_warn_em, p.t_shut_em), f(t_esc, p.t_warn_esc, p.t_shut_esc))


def _iq_bounds(p, s, omega_m, v_bus, cap, p_elec_max):
    """(lo, hi, torque limit): the current window of the request and the available torque."""
    kt = torque_constant(p)
    w = jnp.abs(omega_m)
    p_lim = jnp.where(s.t_above_mcp < p.irp_time, p.p_irp, p.p_mcp)
    t_lim = p_lim / jnp.maximum(w, p.omega_base) * cap
    t_motor = jnp.minimum(t_lim, em.torque_for_power(p.eff, p_elec_max, w))
    v_max = p.mod_index * v_bus / _SQRT3
    emf = p.pole_pairs * p.flux_linkage * omega_m
    hi = jnp.minimum(jnp.minimum(t_motor / kt, p.i_max), (v_max - emf) / p.rs)
    lo = jnp.maximum(jnp.maximum(-t_lim / kt, -p.i_max), (-v_max - emf) / p.rs)
    return jnp.minimum(lo, hi), hi, t_motor


def _current_loop(p, s, target, dt):
    """Rate limiter, then the exact step of diq/dt = wc (ref - iq) for a ramping reference."""
    step = jnp.clip(target - s.iq_ref, -p.di_max * dt, p.di_max * dt)
    ref = s.iq_ref + step
    lag = step / (p.wc * dt)  # slope / wc: the steady lag behind a ramp [A]
    iq = ref - lag + (s.iq - s.iq_ref + lag) * jnp.exp(-p.wc * dt)
    return ref, iq


def _sum_sorted(x) -> jnp.ndarray:
    """Sum over the first axis of x (K, n), its K rows sorted first by a compare-exchange
    network (odd-even transposition, static K): a sum independent of the rows' order."""
    rows = list(x)
    for sweep in range(len(rows)):
        for i in range(sweep % 2, len(rows) - 1, 2):
            rows[i], rows[i + 1] = jnp.minimum(rows[i], rows[i + 1]), jnp.maximum(rows[i], rows[i + 1])
    return sum(rows[1:], rows[0])


def fault_torque(p: DriveParams, f: F.FaultSet, n: int, t) -> tuple[jnp.ndarray, jnp.ndarray]:
    """(additive fault torque (n,) [N m], short_circuit_1 tripped (n,) bool) at time t [s].

    Each of the K events is shaped once, by its own effect, and added onto its drive: one sine
    and one exponential per event, where one per effect and drive cost a sixth of the vehicle's
    step (bench/README.md, eighth pass). Two transients on one drive add, summed in sorted order
    so that the events' order never changes the bits (the DET puts at most one event on a slot:
    det.tree.eligible_index)."""
    two_pi = 2.0 * math.pi
    e, m = f.effect, f.magnitude
    started = (f.component == Component.MOTOR) & (t >= f.onset)
    tau = jnp.where(started, t - f.onset, 0.0)  # time since onset [s]; 0 before it (an unused
    #   event's onset is inf: its sine would be NaN, and so would its gradient through the where)
    freq = jnp.where(e == Effect.TORQUE_RIPPLE, p.ripple_freq, p.sc_freq)
    wave = jnp.sin(two_pi * freq * tau)
    decay = jnp.exp(-jnp.maximum(tau, 0.0) / jnp.where(e == Effect.SHORT_CIRCUIT_1, p.sc1_tau, p.sc3_decay))
    profile = jnp.select(
        [e == Effect.TORQUE_RIPPLE, e == Effect.HIGH_TORQUE, e == Effect.SHORT_CIRCUIT_1,
         e == Effect.SHORT_CIRCUIT_2, e == Effect.SHORT_CIRCUIT_3],
        [m * wave, m, m * decay, m * wave - p.sc2_drag, m * decay * wave], 0.0)
    on_slot = F.on_slots(f, n)
    acting = F.acting(f, Component.MOTOR, t) & (m > 0.0)
    extra = _sum_sorted(jnp.where(on_slot & acting[:, None], profile[:, None], 0.0))
    trips = started & (e == Effect.SHORT_CIRCUIT_1) & (tau >= p.sc1_trip_time)
    return extra * p.eff.t_rated, jnp.any(on_slot & trips[:, None], axis=0)


def _thermal(p, s, loss_em, loss_esc, f, n, t, dt):
    """Exact step of C dT/dt = P - G (T - T_coolant) for EM and ESC; cooling_failure cuts G."""
    m_cf = F.magnitude(f, Component.MOTOR, Effect.COOLING_FAILURE, n, t)
    g_frac = 1.0 - m_cf * (1.0 - p.g_residual)

    def step(temp, power, c, r):
        g = g_frac / r
        t_ss = p.t_coolant + power / g
        return t_ss + (temp - t_ss) * jnp.exp(-dt * g / c)

    return step(s.t_em, loss_em, p.c_em, p.r_em), step(s.t_esc, loss_esc, p.c_esc, p.r_esc)


def drive_step(
    p: DriveParams,
    s: DriveState,
    iq_request,
    omega_m,
    v_bus,
    faults: F.FaultSet,
    t,
    dt,
    p_elec_max=jnp.inf,
) -> tuple[DriveState, DriveOut]:
    """Advance the n drives by dt [s] from time t [s].

    iq_request (n,) [A] from the speed control; omega_m (n,) motor shaft speed [rad/s]; v_bus ()
    DC bus voltage [V]; p_elec_max () or (n,) each drive's share of the battery's available
    power [W] (inf: no battery limit).
    """
    n = iq_request.shape[0]
    kt = torque_constant(p)
    cap = F.scale(faults, Component.MOTOR, Effect.LOW_TORQUE, n, t) * thermal_capacity(
        p, s.t_em, s.t_esc
    )
    lo, hi, t_limit = _iq_bounds(p, s, omega_m, v_bus, cap, p_elec_max)
    ref, iq_h = _current_loop(p, s, jnp.clip(iq_request, lo, hi), dt)
    extra, tripped = fault_torque(p, faults, n, t)
    off = F.active(faults, Component.MOTOR, Effect.NO_TORQUE, n, t) | s.shutdown | tripped
    torque = jnp.where(off, 0.0, kt * iq_h + extra)
    loss_em = jnp.where(off, 0.0, em.em_loss(p.eff, torque, omega_m))
    loss_esc = jnp.where(off, 0.0, em.esc_loss(p.eff, torque))
    t_em, t_esc = _thermal(p, s, loss_em, loss_esc, faults, n, t, dt)
    shutdown = s.shutdown | (t_em >= p.t_shut_em) | (t_esc >= p.t_shut_esc)
    above_mcp = torque * jnp.abs(omega_m) > p.p_mcp * jnp.minimum(
        jnp.abs(omega_m) / p.omega_base, 1.0
    )
    p_shaft = torque * omega_m
    p_loss = loss_em + loss_esc
    new = DriveState(
        iq=jnp.where(off, 0.0, iq_h),
        iq_ref=jnp.where(off, 0.0, ref),
        t_em=t_em,
        t_esc=t_esc,
        shutdown=shutdown,
        t_above_mcp=s.t_above_mcp + jnp.where(above_mcp, dt, 0.0),
    )
    out = DriveOut(
        torque=torque,
        iq=torque / kt,
        p_shaft=p_shaft,
        p_elec=p_shaft + p_loss,
        p_loss=p_loss,
        torque_limit=jnp.where(off, 0.0, t_limit),
        t_em=t_em,
        t_esc=t_esc,
        off=off,
    )
    return new, out


RPM = 2.0 * math.pi / 60.0  # [rad/s per rpm]
KW = 1000.0  # [W per kW]
CELSIUS = 273.15  # [K at 0 degC]


def drive_params(p_mcp: float, p_irp: float, size_ratio: float = 1.0, rated_speed: float = 8000.0 * RPM) -> DriveParams:
    """Drive of MCP p_mcp / IRP p_irp [W] at its rated (base) speed [rad/s], 8,000 rpm for the
    geared NDARC motors; electrical and thermal constants scaled from the electric quad's 83 kW
    drive by size_ratio = p_mcp / 83 kW (same voltage constant, same copper-loss fraction: Rs,
    Lq ~ 1/size; heat capacities ~ size). A slower motor (direct drive) keeps the back-EMF at its
    rated speed: flux linkage ~ 1 / rated speed, so the same power needs the same current. EM and ESC thermal
    resistances are calibrated so that continuous IRP at base speed settles exactly at the
    warning temperature (the one-motor-inoperative case, 4/3 of hover power, lies between MCP and
    IRP and so runs without derating; the paper calibrates on that case, III.E)."""
    k = 1.0 / size_ratio
    omega_base = rated_speed  # paper Figure 11: MCP and IRP quoted at 8 krpm (NDARC motors)
    pole_pairs, flux = 5.0, 0.09 * (8000.0 * RPM) / rated_speed  # DESIGN.md 8 estimates (back-EMF 377 V peak at rated speed)
    rs, lq = 0.05 * k, 0.2e-3 * k  # DESIGN.md 8 estimates for the 83 kW drive; L/R = 4 ms
    kt = 1.5 * pole_pairs * flux
    eff = em.scaled_map(p_mcp, omega_base, rs, kt)
    t_irp = p_irp / omega_base
    t_cool, warn_em, warn_esc = 40.0 + CELSIUS, 150.0 + CELSIUS, 100.0 + CELSIUS
    loss_em_irp = float(em.em_loss(eff, t_irp, omega_base))
    loss_esc_irp = float(em.esc_loss(eff, t_irp))
    vals = {
        "pole_pairs": pole_pairs,
        "flux_linkage": flux,
        "rs": rs,
        "lq": lq,
        "wc": 2.0
        * math.pi
        * 1000.0,  # 1 kHz current loop (DESIGN.md 8; typical FOC at 10-20 kHz PWM)
        "mod_index": 1.0,  # linear SVPWM limit: phase amplitude v_bus / sqrt 3
        "omega_base": omega_base,
        "p_mcp": p_mcp,
        "p_irp": p_irp,
        "irp_time": 30.0 * 60.0,  # paper III.E: IRP "maximum application 30 minutes"
        "i_max": 1.1 * t_irp / kt,  # estimate: ESC rated 10 % above the IRP current at base speed
        "di_max": 2500.0 * size_ratio,  # estimate: 0 to IRP current in ~0.1 s (gearbox shock limit)
        "eff": eff,
        # estimates: EM 5 kW/kg at IRP, mixed Cu/steel/Al cp ~500 J/kg/K; ESC 20 kW/kg, Al ~900
        "c_em": (p_irp / 5000.0) * 500.0,
        "c_esc": (p_irp / 20000.0) * 900.0,
        "r_em": (warn_em - t_cool) / loss_em_irp,
        "r_esc": (warn_esc - t_cool) / loss_esc_irp,
        "t_coolant": t_cool,  # estimate: water-glycol loop on a hot day
        "g_residual": 0.05,  # estimate: natural convection left when the liquid loop fails
        "t_warn_em": warn_em,
        "t_shut_em": 180.0 + CELSIUS,  # class H insulation limit 180 degC
        "t_warn_esc": warn_esc,
        "t_shut_esc": 125.0 + CELSIUS,  # estimate: SiC module baseplate
        "derate_min": 0.3,  # estimate: ESC derating to 30 % just before shutdown
        "ripple_freq": 5.0,  # estimate: equivalent frequency resolvable at dt <= 0.05 s
        "sc_freq": 10.0,  # estimate: idem, for the short-circuit oscillations
        "sc1_trip_time": 0.1,  # estimate: ESC protection + supervisory turn-off (paper IV.C)
        "sc1_tau": 0.05,  # estimate: transient decay of the order of 10 Lq/Rs
        "sc2_drag": 0.1,  # estimate: braking torque of a shorted winding, 10 % of rated
        "sc3_decay": 0.5,  # estimate: oscillation damped within ~2 s
    }
    return DriveParams(
        **{f: (vals[f] if f == "eff" else jnp.float32(vals[f])) for f in DriveParams._fields}
    )


def electric_quad_drive_params() -> DriveParams:
    """NDARC electric quadrotor drive: MCP 83 kW (112 hp), IRP 125.3 kW (168 hp) at 8 krpm
    (paper Figure 11 table, NDARC row)."""
    return drive_params(83.0 * KW, 125.3 * KW)


def hybrid_quad_drive_params() -> DriveParams:
    """NDARC series-hybrid quadrotor drive: MCP 50 kW (66.6 hp), IRP 75 kW (100 hp) at 8 krpm.

    The paper's table 2 says 107 hp per motor; its Figure 11 table gives the NDARC sizing as
    66.6 hp MCP / 100 hp IRP (GT-OSU: 64 / 99 kW). Figure 11 is the table of drive design
    parameters the dynamic model uses, and 107 hp is within 7 % of its IRP, so table 2 most
    likely quotes a peak rating: Figure 11's NDARC figures are used.
    """
    return drive_params(50.0 * KW, 75.0 * KW, size_ratio=50.0 / 83.0)
