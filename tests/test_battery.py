"""Battery pack physics: SoC, voltage sag, C-rate limits, energy balance, heat and faults."""

import math
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from sim_jax import battery as bt
from sim_jax import faults as F
from sim_jax.faults import Component, Effect, FaultEvent

P = bt.electric_quad_battery_params()
H = bt.hybrid_quad_battery_params()
I_1C = float(P.q_nom) / 3600.0  # [A]


def faults(*events):
    return F.FaultSet(*(jnp.asarray(a) for a in F.fault_set(list(events), k=2)))


NONE = faults()


@partial(jax.jit, static_argnums=(6,))
def run(p, s, p_req, f, t0, dt, n_steps):
    def body(s, k):
        return bt.battery_step(p, s, p_req, f, t0 + k * dt, dt)

    return jax.lax.scan(body, s, jnp.arange(n_steps, dtype=jnp.float32))


def test_pack_sizing_matches_its_energy():
    assert float(bt.stored_energy(P, 1.0)) == pytest.approx(552e3 * 3600.0, rel=1e-5)
    assert float(bt.stored_energy(H, 1.0)) == pytest.approx(83.4e3 * 3600.0, rel=1e-5)
    assert float(P.c_th) == pytest.approx(552e3 / 400.0 * 1000.0, rel=1e-6)  # 400 Wh/kg basis


def test_soc_falls_linearly_under_constant_power():
    _s, out = run(P, bt.initial_battery_state(P, 0.9), jnp.float32(330e3), NONE, 0.0, 0.02, 30000)
    t = 0.02 * np.arange(1, 30001)
    soc = np.asarray(out.soc, np.float64)
    drop = 0.9 - soc[-1]
    # charge balance: the SoC drop is the integrated current over the capacity
    assert drop == pytest.approx(
        float(np.sum(np.asarray(out.current, np.float64))) * 0.02 / float(P.q_nom), rel=1e-4
    )
    assert drop == pytest.approx(
        330e3 * 600.0 / (float(bt.open_circuit_voltage(P, 0.85)) * float(P.q_nom)), rel=0.02
    )
    fit = np.polyval(np.polyfit(t, soc, 1), t)
    assert np.max(np.abs(soc - fit)) < 0.01 * drop
    np.testing.assert_allclose(out.power, 330e3, rtol=1e-4)


@pytest.mark.parametrize("c_rate", [0.5, 2.0, 4.0])
def test_voltage_sags_with_current(c_rate):
    s = bt.initial_battery_state(P, 0.6)
    voc = float(bt.open_circuit_voltage(P, 0.6))
    r = float(bt.resistance(P, s.temp[0], 0.6))
    i = c_rate * I_1C
    _, out = bt.battery_step(P, s, jnp.float32((voc - r * i) * i), NONE, 0.0, 0.02)
    assert float(out.current) == pytest.approx(i, rel=1e-4)
    assert float(out.voltage) == pytest.approx(voc - r * i, rel=1e-5)
    assert float(out.p_loss) == pytest.approx(i * i * r, rel=1e-4)


def test_resistance_is_arrhenius_in_temperature():
    cold, warm = (float(bt.resistance(P, t, 1.0)) for t in (273.15, 298.15))
    assert cold / warm == pytest.approx(
        math.exp(float(P.ea) / bt.R_GAS * (1 / 273.15 - 1 / 298.15)), rel=1e-4
    )
    assert float(bt.resistance(P, 298.15, 0.0)) == pytest.approx(
        warm * (1 + float(P.k_soc)), rel=1e-5
    )


def test_c_rate_limits():
    s = bt.initial_battery_state(H, 0.7)
    voc = float(bt.open_circuit_voltage(H, 0.7))
    r = float(bt.resistance(H, s.temp[0], 0.7))
    i1 = float(H.q_nom) / 3600.0
    _, out = bt.battery_step(H, s, jnp.float32(1e8), NONE, 0.0, 0.02)
    assert float(out.current) == pytest.approx(14.0 * i1, rel=1e-4)  # emergency cap on service
    assert float(out.p_available) == pytest.approx((voc - r * 4 * i1) * 4 * i1, rel=1e-5)
    assert float(out.p_emergency) == pytest.approx((voc - r * 14 * i1) * 14 * i1, rel=1e-5)


def test_energy_balance():
    """Integrated terminal power + I^2 R losses = drop in stored chemical energy."""
    s0 = bt.initial_battery_state(H, 0.8)
    s, out = run(H, s0, jnp.float32(250e3), NONE, 0.0, 0.02, 20000)  # ~3C for 400 s
    delivered = (
        float(np.sum(np.asarray(out.power, np.float64) + np.asarray(out.p_loss, np.float64))) * 0.02
    )
    drop = float(bt.stored_energy(H, 0.8)) - float(bt.stored_energy(H, s.soc[0]))
    assert delivered == pytest.approx(drop, rel=1e-3)
    assert float(s.temp[0]) > float(s0.temp[0])  # losses heat the pack


def test_cell_failure_loses_voltage_and_capacity():
    f = faults(FaultEvent(Component.BATTERY, 0, Effect.CELL_FAILURE, 0.0, 0.8))
    s = bt.initial_battery_state(P, 0.5)
    _, ok = bt.battery_step(P, s, jnp.float32(0.0), NONE, 1.0, 1.0)
    _, bad = bt.battery_step(P, s, jnp.float32(0.0), f, 1.0, 1.0)
    assert float(bad.voltage) == pytest.approx(0.8 * float(ok.voltage), rel=1e-6)
    _, ok = bt.battery_step(P, s, jnp.float32(300e3), NONE, 1.0, 10.0)
    _, bad = bt.battery_step(P, s, jnp.float32(300e3), f, 1.0, 10.0)
    rate = lambda o: (0.5 - float(o.soc)) / float(o.current)
    assert rate(bad) == pytest.approx(rate(ok) / 0.8, rel=1e-3)  # less charge to draw from
    assert float(bad.p_available) < float(ok.p_available)


def test_cooling_failure_overheats_and_disconnects():
    f = faults(FaultEvent(Component.BATTERY, 0, Effect.COOLING_FAILURE, 10.0))
    s0 = bt.initial_battery_state(H, 1.0)
    _, ok = run(H, s0, jnp.float32(250e3), NONE, 0.0, 0.5, 2000)  # ~3C for 1000 s
    assert float(jnp.max(ok.temp)) < float(H.t_shutdown) and not bool(jnp.any(ok.disconnected))
    _, bad = run(H, s0, jnp.float32(250e3), f, 0.0, 0.5, 2000)
    k = int(jnp.argmax(bad.disconnected))
    assert k > 0 and float(bad.temp[k]) >= float(H.t_shutdown) and float(bad.soc[k]) > 0.0
    after = slice(k + 1, None)
    assert np.all(bad.p_available[after] == 0.0) and np.all(bad.power[after] == 0.0)
    assert np.all(bad.current[after] == 0.0) and np.all(bad.disconnected[after])


def test_thermal_runaway_without_bms_disconnect():
    """With the BMS limit out of the way, lost cooling lets the Arrhenius self-heating run away."""
    p = H._replace(t_shutdown=jnp.float32(2000.0))
    f = faults(FaultEvent(Component.BATTERY, 0, Effect.COOLING_FAILURE, 0.0))
    s = bt.initial_battery_state(p, 1.0)._replace(temp=jnp.full(1, 273.15 + 130.0, jnp.float32))
    _, out = run(p, s, jnp.float32(0.0), f, 0.0, 0.5, 4000)
    assert float(out.temp[-1]) == pytest.approx(float(p.t_max), rel=1e-6)
    _, cooled = run(p, s, jnp.float32(0.0), NONE, 0.0, 0.5, 4000)  # working cooling recovers
    assert float(cooled.temp[-1]) < 273.15 + 60.0


def test_vmap_over_branches_equals_one_by_one():
    sets = [
        F.fault_set([], 2),
        F.fault_set([FaultEvent(Component.BATTERY, 0, Effect.CELL_FAILURE, 0.0, 0.7)], 2),
    ]
    s = bt.initial_battery_state(P, 0.7)
    step = lambda f, pr: bt.battery_step(P, s, pr, f, 1.0, 0.02)
    pr = jnp.asarray([200e3, 400e3], jnp.float32)
    batched = jax.vmap(step)(F.FaultSet(*(jnp.asarray(a) for a in F.stack(sets))), pr)
    for b, fs in enumerate(sets):
        one = step(F.FaultSet(*(jnp.asarray(a) for a in fs)), pr[b])
        for got, want in zip(jax.tree.leaves(batched), jax.tree.leaves(one)):
            np.testing.assert_allclose(got[b], want, rtol=1e-6)


# A battery of four packs of a quarter of the flagship's energy each (pack_params(E / n)).
Q = bt.pack_params(552.0e3 / 4)


def test_equal_packs_behave_as_one_pack_of_their_energy():
    one, a = run(P, bt.initial_battery_state(P, 0.9), jnp.float32(330e3), NONE, 0.0, 0.02, 5000)
    four, b = run(Q, bt.initial_battery_state(Q, 0.9, packs=4), jnp.float32(330e3), NONE, 0.0, 0.02, 5000)
    for f in ("voltage", "current", "p_available", "p_emergency", "p_loss", "soc", "temp"):
        np.testing.assert_allclose(getattr(b, f), getattr(a, f), rtol=2e-5, err_msg=f)
    np.testing.assert_allclose(four.soc, np.full(4, float(one.soc[0])), rtol=1e-5)
    np.testing.assert_allclose(b.pack_temp[-1], np.full(4, float(one.temp[0])), rtol=1e-6)


def test_parallel_packs_share_the_bus_by_their_voltage_and_resistance():
    """A pack with lost cells (not yet detected) is back-charged by the others: I_k = (Voc_k - V) / R_k."""
    f = faults(FaultEvent(Component.BATTERY, 1, Effect.CELL_FAILURE, 0.0, 0.97, latency=math.inf))
    s = bt.initial_battery_state(Q, 0.7, packs=4)
    new, out = bt.battery_step(Q, s, jnp.float32(300e3), f, 1.0, 2.0)
    voc = np.array([1.0, 0.97, 1.0, 1.0]) * float(bt.open_circuit_voltage(Q, 0.7))
    r = float(bt.resistance(Q, s.temp[0], 0.7))
    i = (voc - float(out.voltage)) / r
    assert float(out.current) == pytest.approx(i.sum(), rel=1e-4)
    assert float(out.power) == pytest.approx(300e3, rel=1e-5)
    assert float(out.p_loss) == pytest.approx(float(np.sum(i * i * r)), rel=1e-3)
    d_soc = 0.7 - np.asarray(new.soc, np.float64)
    q = np.array([1.0, 0.97, 1.0, 1.0]) * float(Q.q_nom)
    np.testing.assert_allclose(d_soc * q / 2.0, i, rtol=2e-3)  # each pack's own charge balance
    assert i[1] < 0.0 < i[0]


def test_energy_balance_of_several_packs():
    """Terminal power + losses = the packs' chemical energy drop, with a pack cut off part-way."""
    s0 = bt.initial_battery_state(Q, 0.8, packs=4)
    f = faults(FaultEvent(Component.BATTERY, 2, Effect.CELL_FAILURE, 0.0, 0.9, latency=50.0))
    s, out = run(Q, s0, jnp.float32(250e3), f, 0.0, 0.02, 20000)
    assert np.asarray(s.disconnected).tolist() == [False, False, True, False]
    delivered = float(np.sum(np.asarray(out.power, np.float64) + np.asarray(out.p_loss, np.float64))) * 0.02
    m = (1.0, 1.0, 0.9, 1.0)  # remaining fraction of each pack's cells, from t = 0
    drop = sum(float(bt.stored_energy(Q, 0.8, m[k])) - float(bt.stored_energy(Q, s.soc[k], m[k])) for k in range(4))
    assert delivered == pytest.approx(drop, rel=1e-3)


def test_a_detected_cell_failure_takes_its_pack_off_the_bus():
    f = faults(FaultEvent(Component.BATTERY, 1, Effect.CELL_FAILURE, 10.0, 0.5, latency=0.1))
    s0 = bt.initial_battery_state(Q, 0.9, packs=4)
    _, ok = run(Q, s0, jnp.float32(330e3), NONE, 0.0, 0.02, 1000)
    _, bad = run(Q, s0, jnp.float32(330e3), f, 0.0, 0.02, 1000)
    t = 0.02 * np.arange(1000)
    late = t > 10.2
    assert not bool(np.any(np.asarray(bad.disconnected)))  # the bus keeps three packs
    np.testing.assert_allclose(bad.p_available[late], 0.75 * np.asarray(ok.p_available)[late], rtol=0.01)
    np.testing.assert_allclose(bad.p_emergency[late], 0.75 * np.asarray(ok.p_emergency)[late], rtol=0.01)
    np.testing.assert_allclose(bad.power[late], 330e3, rtol=1e-5)  # the other three carry the load
    soc = np.asarray(bad.pack_soc)
    assert np.all(np.diff(soc[late, 1]) == 0.0) and np.all(np.diff(soc[late, 0]) < 0.0)
    # usable charge: the isolated pack's is lost to the bus
    np.testing.assert_allclose(bad.soc[late], soc[late][:, [0, 2, 3]].sum(axis=1) / 4, rtol=1e-6)


def test_the_last_pack_is_not_isolated_for_a_cell_failure():
    both = faults(*(FaultEvent(Component.BATTERY, k, Effect.CELL_FAILURE, 0.0, 0.8) for k in range(2)))
    two = bt.pack_params(552.0e3 / 2)
    new, out = run(two, bt.initial_battery_state(two, 0.9, packs=2), jnp.float32(200e3), both, 0.0, 0.02, 100)
    assert not bool(np.any(np.asarray(new.disconnected))) and float(out.power[-1]) == pytest.approx(200e3, rel=1e-5)
    one = faults(FaultEvent(Component.BATTERY, 0, Effect.CELL_FAILURE, 0.0, 0.8))
    new, _ = run(P, bt.initial_battery_state(P, 0.9), jnp.float32(200e3), one, 0.0, 0.02, 100)
    assert not bool(new.disconnected[0])


def test_a_cooling_failure_shuts_down_its_own_pack_only():
    """4 packs at 3C: pack 1 overheats and shuts down, the other three carry the load at 4C,
    which their cooling holds below the shutdown temperature."""
    f = faults(FaultEvent(Component.BATTERY, 0, Effect.COOLING_FAILURE, 10.0))
    four = bt.pack_params(83.4e3 / 4)
    new, bad = run(four, bt.initial_battery_state(four, 1.0, packs=4), jnp.float32(250e3), f, 0.0, 0.5, 1200)
    temp = np.asarray(bad.pack_temp)
    assert np.asarray(new.disconnected).tolist() == [True, False, False, False]
    off = int(np.argmax(temp[:, 0] >= float(four.t_shutdown)))
    assert off > 0 and np.all(temp[:, 1:] < float(four.t_shutdown))
    np.testing.assert_allclose(bad.power[off + 1:], 250e3, rtol=1e-5)
    assert float(bad.p_available[off + 1]) == pytest.approx(0.75 * float(bad.p_available[off - 1]), rel=0.02)
