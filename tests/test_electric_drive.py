"""Electric drive physics: current loop, limits, losses, heat and the fault signatures."""

import math
from functools import partial
from itertools import permutations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from sim_jax import efficiency_map as em
from sim_jax import electric_drive as ed
from sim_jax import faults as F
from sim_jax.faults import Component, Effect, FaultEvent

P = ed.electric_quad_drive_params()
KT = float(ed.torque_constant(P))
W0 = float(P.omega_base)  # 8,000 rpm [rad/s]
T_RATED = float(P.eff.t_rated)
N = 4
V_BUS = 900.0  # [V], above the 672 V that 8 krpm needs at the IRP current


def faults(*events):
    return F.FaultSet(*(jnp.asarray(a) for a in F.fault_set(list(events), k=5)))


NO_FAULTS = faults()


@partial(jax.jit, static_argnums=(8,))
def run(p, s, iq_req, omega, v_bus, f, t0, dt, n_steps):
    """n_steps of drive_step at constant inputs; outputs stacked along a leading time axis."""

    def body(s, k):
        return ed.drive_step(p, s, iq_req, omega, v_bus, f, t0 + k * dt, dt)

    return jax.lax.scan(body, s, jnp.arange(n_steps, dtype=jnp.float32))


def const(x):
    return jnp.full((N,), x, jnp.float32)


def s0(p=P):
    return ed.initial_drive_state(p, N)


def test_torque_is_one_and_a_half_p_lambda_iq():
    assert KT == pytest.approx(1.5 * 5 * 0.09, rel=1e-6)
    assert float(ed.torque_for_iq(P, 100.0)) == pytest.approx(67.5, rel=1e-6)
    assert float(ed.iq_for_torque(P, ed.torque_for_iq(P, 123.0))) == pytest.approx(123.0, rel=1e-6)
    _, out = run(P, s0(), const(100.0), const(W0), V_BUS, NO_FAULTS, 0.0, 0.02, 50)
    np.testing.assert_allclose(out.torque[-1], 1.5 * 5 * 0.09 * np.asarray(out.iq[-1]), rtol=1e-6)


def test_current_step_has_the_loop_time_constant():
    """A reference step is a ramp over one step (rate limiter output); after it the response is
    1 - (e^(h/tau) - 1)(tau/h) e^(-t/tau) with tau = 1/wc."""
    p = P._replace(di_max=jnp.float32(1e9))
    tau = 1.0 / float(P.wc)
    h = tau / 20.0
    _, out = run(p, s0(p), const(100.0), const(W0), V_BUS, NO_FAULTS, 0.0, h, 60)
    for k in (19, 59):  # t = tau, 3 tau
        want = 100.0 * (1.0 - (math.exp(h / tau) - 1.0) * (tau / h) * math.exp(-(k + 1) * h / tau))
        assert float(out.iq[k, 0]) == pytest.approx(want, rel=1e-4)


def test_closed_form_equals_pi_controller_with_the_motor_plant():
    """Simulate the PI (Kp = L wc, Ki = R wc, EMF feed-forward) and L diq/dt = vq - R iq - EMF at a
    fine step and compare with the drive's exact step of wc/(s + wc) under a ramping reference."""
    kp, ki = (float(g) for g in ed.current_pi_gains(P))
    L, R, emf = float(P.lq), float(P.rs), 5 * 0.09 * W0
    ramp = float(P.di_max)  # the rate limiter's ramp [A/s]
    h, t_end = 1e-7, 2e-3
    iq = x = 0.0
    for k in range(round(t_end / h)):
        e = ramp * k * h - iq
        vq = kp * e + ki * x + emf
        x += e * h
        iq += h * (vq - R * iq - emf) / L
    _, out = run(P, s0(), const(200.0), const(W0), V_BUS, NO_FAULTS, 0.0, t_end, 1)
    assert float(out.iq[0, 0]) == pytest.approx(iq, rel=2e-3)
    assert iq == pytest.approx(ramp * t_end - ramp / float(P.wc), rel=2e-3)  # lag a / wc


def test_float32_stable_at_vehicle_step():
    req = jnp.asarray([150.0, -80.0, 400.0, 0.0], jnp.float32)
    _s, out = run(P, s0(), req, const(W0), V_BUS, NO_FAULTS, 0.0, 0.02, 500)
    assert out.torque.dtype == jnp.float32
    assert bool(jnp.all(jnp.isfinite(out.torque))) and bool(jnp.all(jnp.isfinite(out.t_em)))
    lim = float(P.p_irp) / W0 / KT
    np.testing.assert_allclose(out.iq[-1], [150.0, -80.0, lim, 0.0], rtol=1e-5, atol=1e-4)
    assert float(jnp.max(jnp.abs(jnp.diff(out.iq[:, 0])))) <= float(P.di_max) * 0.02 + 1e-3


@pytest.mark.parametrize("ratio", [0.25, 0.6, 1.0, 1.15])
def test_irp_then_mcp_torque_limit_over_speed(ratio):
    omega = ratio * W0
    p = P._replace(di_max=jnp.float32(1e9))
    s, out = run(p, s0(p), const(1e4), const(omega), 2000.0, NO_FAULTS, 0.0, 0.02, 5)
    t_irp = float(P.p_irp) / max(omega, W0)  # constant torque below base speed, power above
    np.testing.assert_allclose(out.torque[-1], t_irp, rtol=1e-5)
    np.testing.assert_allclose(s.t_above_mcp, 5 * 0.02, rtol=1e-5)
    spent = s._replace(t_above_mcp=const(float(P.irp_time)))
    _, out = run(p, spent, const(1e4), const(omega), 2000.0, NO_FAULTS, 0.0, 0.02, 5)
    np.testing.assert_allclose(out.torque[-1], float(P.p_mcp) / max(omega, W0), rtol=1e-5)


def test_voltage_limit_caps_current():
    v_bus = math.sqrt(3.0) * (5 * 0.09 * W0 + float(P.rs) * 50.0)  # room for 50 A over the EMF
    _, out = run(P, s0(), const(200.0), const(W0), v_bus, NO_FAULTS, 0.0, 0.02, 20)
    np.testing.assert_allclose(out.iq[-1], 50.0, rtol=1e-3)


def test_battery_power_share_caps_electrical_power():
    f = jax.jit(
        lambda s, pmax: ed.drive_step(
            P, s, const(1e4), const(W0), V_BUS, NO_FAULTS, 0.0, 0.02, pmax
        )
    )
    s = s0()
    for _ in range(10):
        s, out = f(s, jnp.float32(60e3))
    np.testing.assert_allclose(out.p_elec, 60e3, rtol=1e-4)
    np.testing.assert_allclose(out.p_elec, out.p_shaft + em.loss(P.eff, out.torque, W0), rtol=1e-6)


def test_thermal_steady_state_is_loss_times_resistance():
    torque = 0.9 * T_RATED
    _s, out = run(P, s0(), const(torque / KT), const(W0), V_BUS, NO_FAULTS, 0.0, 2.0, 3000)
    loss_em = float(em.em_loss(P.eff, torque, W0))
    loss_esc = float(em.esc_loss(P.eff, torque))
    assert float(out.t_em[-1, 0]) == pytest.approx(
        float(P.t_coolant) + loss_em * float(P.r_em), abs=0.05
    )
    assert float(out.t_esc[-1, 0]) == pytest.approx(
        float(P.t_coolant) + loss_esc * float(P.r_esc), abs=0.05
    )
    # calibration: continuous IRP at base speed settles at the warning temperatures
    t_irp = float(P.p_irp) / W0
    assert float(P.t_coolant + em.em_loss(P.eff, t_irp, W0) * P.r_em) == pytest.approx(
        float(P.t_warn_em), abs=0.01
    )
    assert float(P.t_coolant + em.esc_loss(P.eff, t_irp) * P.r_esc) == pytest.approx(
        float(P.t_warn_esc), abs=0.01
    )


def hover(f, t0=0.0, dt=0.02, n=200, iq=140.0):
    """Drive 1..4 at a steady hover current, started at the steady state, with fault set f."""
    s, _ = run(P, s0(), const(iq), const(W0), V_BUS, NO_FAULTS, -1.0, 0.02, 50)
    return run(P, s, const(iq), const(W0), V_BUS, f, t0, dt, n)[1]


def times(t0, dt, n):
    return t0 + dt * np.arange(n)


def test_no_torque_after_onset():
    out = hover(faults(FaultEvent(Component.MOTOR, 0, Effect.NO_TORQUE, 1.0)))
    t = times(0.0, 0.02, 200)
    assert np.allclose(out.torque[t < 1.0, 0], 140.0 * KT, rtol=1e-5)
    assert np.all(out.torque[t >= 1.0, 0] == 0.0) and np.all(out.iq[t >= 1.0, 0] == 0.0)
    assert np.all(out.p_elec[t >= 1.0, 0] == 0.0) and np.all(out.off[t >= 1.0, 0])
    np.testing.assert_allclose(out.torque[:, 1:], 140.0 * KT, rtol=1e-5)  # others untouched


def test_low_torque_scales_capacity():
    out = hover(faults(FaultEvent(Component.MOTOR, 1, Effect.LOW_TORQUE, 0.0, 0.4)), iq=1e4)
    np.testing.assert_allclose(out.torque[-1, 1], 0.4 * float(P.p_irp) / W0, rtol=1e-5)
    np.testing.assert_allclose(out.torque_limit[-1, 1], 0.4 * float(P.p_irp) / W0, rtol=1e-5)


def test_torque_ripple_keeps_the_mean():
    out = hover(faults(FaultEvent(Component.MOTOR, 0, Effect.TORQUE_RIPPLE, 0.0, 0.2)), n=150)
    tq = np.asarray(out.torque[:, 0], np.float64)  # 3 s = 15 whole periods at 5 Hz
    assert tq.mean() == pytest.approx(140.0 * KT, rel=0.01)
    assert tq.std() == pytest.approx(0.2 * T_RATED / math.sqrt(2.0), rel=0.01)


def test_high_torque_offsets_beyond_the_limit():
    out = hover(faults(FaultEvent(Component.MOTOR, 2, Effect.HIGH_TORQUE, 0.0, 0.3)), iq=1e4)
    np.testing.assert_allclose(out.torque[-1, 2], float(P.p_irp) / W0 + 0.3 * T_RATED, rtol=1e-5)
    np.testing.assert_allclose(out.iq[-1, 2], out.torque[-1, 2] / KT, rtol=1e-6)


def test_short_circuit_1_transient_then_off():
    out = hover(
        faults(FaultEvent(Component.MOTOR, 0, Effect.SHORT_CIRCUIT_1, 0.5, 1.5)), dt=0.01, n=100
    )
    t = times(0.0, 0.01, 100)
    base = 140.0 * KT
    pulse = np.asarray(out.torque[(t >= 0.5) & (t < 0.5 + float(P.sc1_trip_time) - 1e-6), 0])
    assert pulse[0] == pytest.approx(base + 1.5 * T_RATED, rel=1e-4)
    assert np.all(np.diff(pulse) < 0.0)  # decaying transient
    after = t >= 0.5 + float(P.sc1_trip_time) + 1e-6
    assert np.all(out.torque[after, 0] == 0.0) and np.all(out.iq[after, 0] == 0.0)


def rms_osc(x):
    return np.asarray(x, np.float64).std()


def test_short_circuit_2_sustained_oscillation():
    out = hover(
        faults(FaultEvent(Component.MOTOR, 0, Effect.SHORT_CIRCUIT_2, 0.0, 0.8)), dt=0.01, n=600
    )
    tq = out.torque[:, 0]
    early, late = tq[:100], tq[500:]  # 1 s windows = 10 whole periods at 10 Hz
    assert rms_osc(early) == pytest.approx(0.8 * T_RATED / math.sqrt(2.0), rel=0.01)
    assert rms_osc(late) == pytest.approx(rms_osc(early), rel=0.01)
    assert float(np.mean(late)) == pytest.approx(140.0 * KT - float(P.sc2_drag) * T_RATED, rel=0.01)


def test_short_circuit_3_decaying_envelope():
    out = hover(
        faults(FaultEvent(Component.MOTOR, 0, Effect.SHORT_CIRCUIT_3, 0.0, 1.0)), dt=0.01, n=400
    )
    tq = np.asarray(out.torque[:, 0], np.float64) - 140.0 * KT
    ratio = np.sqrt(np.mean(tq[100:150] ** 2) / np.mean(tq[:50] ** 2))
    assert ratio == pytest.approx(math.exp(-1.0 / float(P.sc3_decay)), rel=0.01)
    assert abs(tq[-1]) < 1e-3 * T_RATED  # back to the healthy torque


def test_cooling_failure_heats_derates_then_shuts_down():
    f = faults(FaultEvent(Component.MOTOR, 0, Effect.COOLING_FAILURE, 0.0))
    s, _ = run(
        P, s0(), const(140.0), const(W0), V_BUS, NO_FAULTS, 0.0, 5.0, 400
    )  # warm steady state
    t_nominal = float(s.t_em[0])
    assert t_nominal < float(P.t_warn_em)
    _, out = run(P, s, const(140.0), const(W0), V_BUS, f, 0.0, 0.5, 4000)
    t = times(0.0, 0.5, 4000)
    t_em, lim, tq = (np.asarray(a[:, 0]) for a in (out.t_em, out.torque_limit, out.torque))
    warn = t[np.argmax(t_em >= float(P.t_warn_em))]
    shut = t[np.argmax(out.off[:, 0])]
    assert 0.0 < warn < shut < t[-1]
    assert np.all(np.diff(t_em[t < warn]) > 0.0)  # heat rejection lost: monotonic rise
    assert np.all(lim[(t > warn + 1.0) & (t < shut)] < float(P.p_irp) / W0)  # derated
    assert np.all(tq[t > shut] == 0.0)  # "no torque due to over-temperature"
    np.testing.assert_allclose(out.t_em[:, 1], t_nominal, atol=0.1)  # healthy drives unchanged


def test_simultaneous_faults_combine_regardless_of_order():
    events = [
        FaultEvent(Component.MOTOR, 0, Effect.LOW_TORQUE, 0.0, 0.5),
        FaultEvent(Component.MOTOR, 0, Effect.LOW_TORQUE, 0.1, 0.8),
        FaultEvent(Component.MOTOR, 0, Effect.TORQUE_RIPPLE, 0.2, 0.1),
        FaultEvent(Component.MOTOR, 1, Effect.HIGH_TORQUE, 0.0, 0.3),
        FaultEvent(Component.MOTOR, 1, Effect.NO_TORQUE, 0.3),
    ]
    ref = None
    for perm in permutations(events):
        out = hover(faults(*perm), iq=1e4, n=30)
        if ref is None:
            ref = out
        np.testing.assert_array_equal(out.torque, ref.torque)
    np.testing.assert_allclose(ref.torque[25, 1], 0.0)  # no_torque wins over the offset
    t25 = 25 * 0.02
    want = 0.4 * float(P.p_irp) / W0 + 0.1 * T_RATED * math.sin(2 * math.pi * 5.0 * (t25 - 0.2))
    np.testing.assert_allclose(ref.torque[25, 0], want, rtol=1e-4)


def test_transients_on_one_drive_add_in_any_order():
    """Each event's torque profile is its own (its onset, its magnitude); on one drive they
    add, and the bits do not depend on the events' order (fault_torque sums them sorted)."""
    events = [
        FaultEvent(Component.MOTOR, 0, Effect.TORQUE_RIPPLE, 0.1, 0.2),
        FaultEvent(Component.MOTOR, 0, Effect.TORQUE_RIPPLE, 0.25, 0.1),
        FaultEvent(Component.MOTOR, 0, Effect.HIGH_TORQUE, 0.3, 0.05),
        FaultEvent(Component.MOTOR, 2, Effect.SHORT_CIRCUIT_3, 0.0, 0.5),
    ]
    ref = None
    for perm in permutations(events):
        extra, tripped = ed.fault_torque(P, faults(*perm), N, jnp.float32(0.43))
        if ref is None:
            ref = extra
        np.testing.assert_array_equal(extra, ref)
        assert not np.any(tripped)
    ripple = lambda m, t0: m * math.sin(2 * math.pi * float(P.ripple_freq) * (0.43 - t0))
    want = (ripple(0.2, 0.1) + ripple(0.1, 0.25) + 0.05) * T_RATED
    np.testing.assert_allclose(ref[0], want, rtol=1e-5)
    sc3 = 0.5 * math.exp(-0.43 / float(P.sc3_decay)) * math.sin(2 * math.pi * float(P.sc_freq) * 0.43) * T_RATED
    np.testing.assert_allclose(ref[2], sc3, rtol=1e-5)
    assert ref[1] == 0.0 and ref[3] == 0.0


def test_vmap_over_branches_equals_one_by_one():
    sets = [
        F.fault_set([], 4),
        F.fault_set([FaultEvent(Component.MOTOR, 0, Effect.SHORT_CIRCUIT_2, 0.1, 0.8)], 4),
        F.fault_set([FaultEvent(Component.MOTOR, 3, Effect.LOW_TORQUE, 0.0, 0.3)], 4),
    ]
    s = s0()
    step = lambda f: ed.drive_step(P, s, const(200.0), const(W0), V_BUS, f, 0.3, 0.02)
    batched = jax.vmap(step)(F.FaultSet(*(jnp.asarray(a) for a in F.stack(sets))))
    for b, fs in enumerate(sets):
        one = step(F.FaultSet(*(jnp.asarray(a) for a in fs)))
        for got, want in zip(jax.tree.leaves(batched), jax.tree.leaves(one)):
            np.testing.assert_allclose(got[b], want, rtol=1e-6)


def test_hybrid_drive_uses_figure_11_ratings():
    h = ed.hybrid_quad_drive_params()
    assert float(h.p_mcp) == 50e3 and float(h.p_irp) == 75e3
    # same voltage constant, same copper-loss fraction as the 83 kW drive: same map shape
    assert float(h.eff.c_cu) == pytest.approx(float(P.eff.c_cu), rel=1e-5)


def test_efficiency_map_peak_and_its_location():
    """Peak 95-96 % (DESIGN.md 8) inside the IRP envelope, near rated speed and rated torque; at
    rated speed the best torque is where copper loss equals the torque-independent losses."""
    torque = jnp.linspace(1.0, 160.0, 320)[:, None]
    omega = jnp.linspace(50.0, 1.3 * W0, 320)[None, :]
    inside = torque <= float(P.p_irp) / jnp.maximum(omega, W0)
    eta = jnp.where(inside, em.efficiency(P.eff, torque, omega), 0.0)
    i, j = np.unravel_index(int(jnp.argmax(eta)), eta.shape)
    assert 0.95 <= float(eta[i, j]) <= 0.96
    assert 0.9 <= float(torque[i, 0]) / T_RATED <= 1.2 and 0.95 <= float(omega[0, j]) / W0 <= 1.25
    e = P.eff
    fixed = e.c_esc0 + e.c_fric + e.c_eddy + e.c_wind  # at rated speed, fractions of p_rated
    tau_best = float(jnp.sqrt(fixed / e.c_cu))
    at_w0 = em.efficiency(e, jnp.linspace(0.5, 1.5, 1001) * T_RATED, W0)
    assert float(jnp.linspace(0.5, 1.5, 1001)[jnp.argmax(at_w0)]) == pytest.approx(
        tau_best, abs=2e-3
    )
    # low load is inefficient (fixed losses dominate), generating efficiency below one too
    assert float(em.efficiency(e, 0.05 * T_RATED, W0)) < 0.8
    assert 0.9 < float(em.efficiency(e, -T_RATED, W0)) < 1.0


def test_map_scales_with_drive_size_and_inverts_exactly():
    small = em.scaled_map(20e3, W0, 0.05 * 83 / 20, KT)
    for frac in (0.3, 1.0):
        assert float(em.efficiency(small, frac * small.t_rated, W0)) == pytest.approx(
            float(em.efficiency(P.eff, frac * T_RATED, W0)), rel=1e-5
        )
    tq = em.torque_for_power(P.eff, jnp.float32(70e3), 0.9 * W0)
    assert float(tq * 0.9 * W0 + em.loss(P.eff, tq, 0.9 * W0)) == pytest.approx(70e3, rel=1e-5)
