"""The series-hybrid quadrotor end to end: the energy management in the vehicle (battery in
takeoff and hovers, not in cruise: paper V.B, DESIGN.md 9), bus balance, generator loss and
engine flameout in hover, fuel, time-series columns, and its best-range cruise speed."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from sim_jax import atmosphere
from sim_jax.energy_management import ems_split
from sim_jax.faults import fault_set, parse_fault_spec
from vehicles import build, quad_electric, quad_hybrid

KT = 0.514444
SPEEDS = tuple(float(v * KT) for v in range(0, 155, 10))
SPEC = quad_hybrid.SPEC


@pytest.fixture(scope="module")
def sim():
    from det.runner import JaxSimulator

    return JaxSimulator("quad_hybrid", "hover:40", batch_size=16, devices=1)


def _fly(sim, spec):
    return sim.record([sim.initial_state()], [fault_set([parse_fault_spec(spec)], 3)])[0]


def _bus_demand(df):
    return df[[f"motor_power_{i}" for i in range(1, 5)]].sum(axis=1)


def _steady_split(pm, demand):
    """Battery power [W] of the law once the generator ramp has settled (SoC full, pack healthy)."""
    p_gen, split = jnp.float32(0.0), jax.jit(ems_split)
    for _ in range(200):
        out = split(pm, jnp.float32(demand), jnp.float32(1.0), jnp.float32(528.83e3), jnp.float32(3e5), p_gen, 0.05)
        p_gen = out.p_gen
    return float(out.p_batt)


def test_energy_management_assists_in_takeoff_and_hover_not_in_cruise():
    pm = build.ems_params(SPEC)
    hover, cruise = build.trim_sweep(SPEC, (0.0, SPEC.cruise_speed))
    takeoff = hover.power + SPEC.gross_mass * atmosphere.G0 * SPEC.vertical_rate  # vertical climb
    for rotor_power in (hover.power, takeoff):
        demand = build.electric_demand(SPEC, rotor_power)
        assert _steady_split(pm, demand) > 0.05 * demand
    assert _steady_split(pm, build.electric_demand(SPEC, cruise.power)) == 0.0


def test_nominal_hover_battery_assists_the_generator(sim):
    df = sim.nominal
    assert {"generator_power", "engine_ng_1", "engine_np_1", "fuel_flow_1", "battery_soc"} <= set(df)
    assert "engine_ng_2" not in df
    steady = df[df["t"] > 5]
    p_base = float(sim.params.power.ems.p_gen_base)
    np.testing.assert_allclose(steady["generator_power"], p_base, rtol=1e-3)
    assert steady["battery_power"].min() > 0.05 * _bus_demand(steady).mean()
    # the bus balances: motors' electric draw (shaft power + losses) = generator + battery
    draw = steady["generator_power"] + steady["battery_power"]
    assert ((draw - _bus_demand(steady)) / draw).between(0.0, 0.08).all()  # drive losses, < 8 %


def test_generator_failure_in_hover_the_battery_carries_the_bus(sim):
    df = _fly(sim, "generator1.failure@10")
    late = df[df["t"] > 20]
    assert late["generator_power"].abs().max() == 0.0
    assert late["battery_power"].mean() == pytest.approx(df[df["t"] < 9]["battery_power"].mean()
                                                         + df[df["t"] < 9]["generator_power"].mean(), rel=0.03)
    assert (df["rotor_speed_1"] / df["rotor_speed_1"].iloc[0] - 1).abs().max() < 0.01
    assert (df["altitude"] - df["altitude"].iloc[0]).abs().max() < 3.0


def test_engine_flameout_sheds_the_generator_and_relight_restores_it(sim):
    df = _fly(sim, "engine1.flameout@10+10")
    out = df[(df["t"] > 12) & (df["t"] < 19)]
    back = df[df["t"] > 35]
    assert out["generator_power"].max() < 1e3 and out["engine_power_1"].max() == 0.0
    assert back["generator_power"].mean() == pytest.approx(float(sim.params.power.ems.p_gen_base), rel=0.01)
    assert (df["altitude"] - df["altitude"].iloc[0]).abs().max() < 3.0


def test_cruises_faster_than_the_electric_quad_at_its_best_range_speed():
    v_hy = build.best_range_speed(SPEC, SPEEDS)
    v_el = build.best_range_speed(quad_electric.SPEC, SPEEDS)
    assert SPEC.cruise_speed == pytest.approx(v_hy, abs=2 * KT)
    assert v_hy > v_el + 15 * KT
    assert SPEC.cruise_speed > quad_electric.SPEC.cruise_speed


def test_sizing_estimates():
    disk_loading = SPEC.gross_mass / 0.45359237 / (4 * np.pi * (SPEC.radius / 0.3048) ** 2)
    assert 3.0 <= disk_loading <= 3.5  # [lb/ft^2] DESIGN.md 8
    assert SPEC.engines.fuel_capacity == pytest.approx(build.mission_fuel(SPEC), rel=0.01)


@pytest.mark.slow
def test_ndarc_leg2_battery_gives_power_in_takeoff_and_hovers_not_in_cruise():
    """Paper V.B / Fig. 22 on the nominal NDARC leg (about 35 s of CPU)."""
    from det.runner import JaxSimulator

    df = JaxSimulator("quad_hybrid", "ndarc:leg2", batch_size=16, devices=1).nominal
    for phase in ("takeoff", "hover_2", "hover_5", "hover_6"):
        seg = df[df["phase"] == phase]
        assert seg["battery_power"].min() > 0.04 * _bus_demand(seg).mean(), phase  # measured >= 15 kW
    cruise = df[df["phase"] == "cruise"]
    steady = cruise[cruise["t"] > cruise["t"].min() + 60]  # after the acceleration to cruise speed
    assert steady["battery_power"].abs().max() < 0.002 * _bus_demand(steady).mean()  # measured 22 W


def test_manifest_describes_motors_engine_and_battery(sim):
    from vehicles import describe

    out = describe.manifest_entries(SPEC, sim.params.power)
    vp = out["vehicle_params"]
    assert (vp["motor_mcp_W"], vp["n_engines"], vp["fuel_capacity_kg"]) == (SPEC.motors.mcp, 1, SPEC.engines.fuel_capacity)
    assert "motor_efficiency_map" in out
