"""The twin-turboshaft quadrotor end to end: the paper's one-engine-inoperative case in hover
(section V.F, DESIGN.md 9), the overrunning clutch, fuel, time-series columns, and its
best-range cruise speed against the electric quadrotor's."""
import jax
import numpy as np
import pytest

from det.timeseries import frame
from sim_jax import simulate
from sim_jax.faults import fault_set, parse_fault_spec
from vehicles import build, quad_electric, quad_turboshaft

KT = 0.514444
SPEEDS = tuple(float(v * KT) for v in range(0, 155, 10))  # trim grid of the best-range checks


@pytest.fixture(scope="module")
def sim():
    from det.runner import JaxSimulator

    return JaxSimulator("quad_turboshaft", "hover:40", batch_size=16, devices=1)


def _fly_fine(sim, spec, seconds=30.0, every=2):
    """(DataFrame sampled every `every` steps, final state) of one faulted branch."""
    n = round(seconds / sim.dt_s / every)
    s0 = jax.tree.map(lambda a: np.asarray(a)[None], sim.initial_state())
    f = jax.tree.map(lambda a: np.asarray(a)[None], fault_set([parse_fault_spec(spec)], sim.cfg.n_fault_slots))
    last, (states, outs) = simulate.record_batch(sim.cfg, n, every, sim.params, s0, f)
    one = lambda tree: jax.tree.map(lambda a: np.asarray(a)[0], tree)  # noqa: E731
    dc = sim.cfg.drivetrain
    df = frame(one(states), one(outs), np.asarray(sim.params.plant.drivetrain.gear_ratio), dc.rotor_nodes, dc.drive_nodes)
    return df, one(last)


@pytest.fixture(scope="module")
def engine_out(sim):
    return _fly_fine(sim, "engine1.failure@10")


def test_nominal_hover_columns_are_the_engines_not_motors_or_battery(sim):
    df = sim.nominal
    for k in (1, 2):
        for c in ("engine_ng", "engine_np", "engine_power", "fuel_flow"):
            assert f"{c}_{k}" in df
    assert not [c for c in df if c.startswith(("motor_", "battery_", "generator_"))]
    # the two engines share the hover power equally, the power turbines run at rated speed
    np.testing.assert_allclose(df["engine_power_1"], df["engine_power_2"], rtol=1e-3)
    np_rated = float(build.engine_params(quad_turboshaft.SPEC).np_rated) * 60 / (2 * np.pi)
    np.testing.assert_allclose(df["engine_np_1"], np_rated, rtol=2e-3)


def test_one_engine_failure_in_hover_is_carried_by_the_other(engine_out):
    df, _ = engine_out
    before = df[(df["t"] > 5) & (df["t"] < 10)].mean(numeric_only=True)
    after = df[df["t"] > 25].mean(numeric_only=True)
    assert df[df["t"] > 10.5]["engine_power_1"].abs().max() == 0.0
    # the other engine takes the whole hover power (within 5 %: speed recovered, same rotor load)
    assert after["engine_power_2"] == pytest.approx(2 * before["engine_power_2"], rel=0.05)
    # paper: the LP (power turbine) spool dips, by less than 5 % (2,550 rpm); it recovers
    dip = 1 - df["engine_np_2"].min() / before["engine_np_2"]
    assert 0.005 < dip < 0.05
    assert after["engine_np_2"] == pytest.approx(before["engine_np_2"], rel=0.005)
    # the remaining gas generator (HP spool) speeds up to give the extra power
    assert after["engine_ng_2"] > 1.03 * before["engine_ng_2"]
    assert (df["altitude"] - df["altitude"].iloc[0]).abs().max() < 3.0


def test_fuel_burned_is_the_integrated_fuel_flow(sim, engine_out):
    df, last = engine_out
    p = sim.params.power
    burned = float(p.fuel_capacity - last.power.fuel)
    dt = df["t"].diff().median()
    integral = float((df["fuel_flow_1"] + df["fuel_flow_2"]).sum() * dt)
    assert burned == pytest.approx(integral, rel=0.02)
    assert float(last.metrics.min_energy_reserve) == pytest.approx(1 - burned / float(p.fuel_capacity), abs=1e-4)


def test_clutch_fracture_frees_an_engine_which_trips_on_overspeed(sim):
    df = sim.record([sim.initial_state()], [fault_set([parse_fault_spec("clutch1.clutch_fracture@10")], 3)])[0]
    late = df[df["t"] > 25]
    assert late["engine_power_1"].max() == 0.0  # lost its load: the overspeed trip cut its fuel
    assert late["engine_power_2"].mean() == pytest.approx(2 * df[df["t"] < 9]["engine_power_2"].mean(), rel=0.05)
    assert (late["rotor_speed_1"] / df["rotor_speed_1"].iloc[0] - 1).abs().max() < 0.005
    assert (df["altitude"] - df["altitude"].iloc[0]).abs().max() < 3.0


def test_cruises_faster_than_the_electric_quad_at_its_best_range_speed():
    v_ts = build.best_range_speed(quad_turboshaft.SPEC, SPEEDS)
    v_el = build.best_range_speed(quad_electric.SPEC, SPEEDS)
    assert quad_turboshaft.SPEC.cruise_speed == pytest.approx(v_ts, abs=2 * KT)  # the spec's figure
    assert v_ts > v_el + 15 * KT  # on the same trim model
    assert quad_turboshaft.SPEC.cruise_speed > quad_electric.SPEC.cruise_speed  # than NASA's 98 kt


def test_fuel_capacity_is_the_sized_mission_fuel():
    s = quad_turboshaft.SPEC
    assert s.engines.fuel_capacity == pytest.approx(build.mission_fuel(s), rel=0.01)


@pytest.mark.slow
def test_ndarc_leg2_power_turbine_constant_gas_generator_follows_demand():
    """Paper Fig. 23 on the nominal NDARC leg (about 30 s of CPU)."""
    from det.runner import JaxSimulator

    df = JaxSimulator("quad_turboshaft", "ndarc:leg2", batch_size=16, devices=1).nominal
    assert df["phase"].iloc[-1] == "landed"
    for k in (1, 2):
        lp, hp = df[f"engine_np_{k}"], df[f"engine_ng_{k}"]
        assert (lp.max() - lp.min()) / lp.mean() < 0.015  # measured 1.1 %
        assert (hp.max() - hp.min()) / hp.mean() > 0.05  # measured 8.2 %
        assert np.corrcoef(hp, df[f"engine_power_{k}"])[0, 1] > 0.9


def test_manifest_describes_the_engines_and_no_motor_map(sim):
    from vehicles import describe

    out = describe.manifest_entries(quad_turboshaft.SPEC, sim.params.power)
    vp = out["vehicle_params"]
    assert (vp["n_engines"], vp["engine_mrp_W"]) == (2, quad_turboshaft.SPEC.engines.mrp)
    assert vp["gear_ratio"] == pytest.approx(float(sim.params.plant.drivetrain.gear_ratio[0]), rel=1e-6)
    assert "motor_mcp_W" not in vp and "battery_energy_J" not in vp and "motor_efficiency_map" not in out
