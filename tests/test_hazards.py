"""Load-dependent hazards (issue 11): FMECA columns, the carry's multiplier, and the tree built on it.

Engine tests fly the NumPy fake simulator (tests/fake_sim.py), whose drivers step when another
motor's no_torque starts, so every expected number has a closed form.
"""

import dataclasses
import math
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pyarrow.parquet as pq
import pytest

from det.engine import run_study
from det.progress import NoProgress
from det.study import load_study
from det.tree import hazard_channels
from det.uncertainty import constant_rate_classes, leaf_probabilities, load_tree
from fault_catalog.errors import InputError
from fault_catalog.fmeca import fault_modes, read_fmeca
from fault_catalog.hazard import Hazard
from fault_catalog.modes import FaultMode
from fault_catalog.vehicles import inventory
from sim_jax import hazard as hz
from sim_jax.faults import Component as C
from sim_jax.faults import Effect as E
from sim_jax.powertrain import PowerOut
from tests.fake_sim import FakeSim

TINY = Path(__file__).resolve().parent / "data" / "tiny_study.toml"
HOURS = 960.0 / 3600.0  # fake mission [h]
EA = 1.0  # [eV]
WINDING = Hazard(hz.Model.ARRHENIUS, hz.Driver.WINDING_TEMP, EA, 350.0)


def _g(t_k: float, t0: float = 350.0) -> float:
    return math.exp(EA / hz.BOLTZMANN_EV * (1.0 / t0 - 1.0 / t_k))


def _run(tmp_path, modes, name, drive_temp=(350.0, 370.0), load=(0.75, 1.0), **branching):
    s = load_study(TINY)
    s = dataclasses.replace(s, branching=dataclasses.replace(s.branching, **branching))
    sim = FakeSim(hazard_channels=hazard_channels(modes), drive_temp=drive_temp, load=load)
    out = run_study(s, sim, modes, tmp_path / name, progress=NoProgress())
    b = pq.read_table(out / "branches.parquet").to_pandas()
    return out, b.sort_values("branch_id").reset_index(drop=True)


def _motors(hazard=None, rate=2e-4, effect=E.NO_TORQUE):
    extra = {} if hazard is None else {"hazard": hazard}
    return [FaultMode(f"EM-{i + 1}", C.MOTOR, i, effect, rate, **extra) for i in range(4)]


def test_arrhenius_at_constant_temperature_is_lambda0_times_the_factor_times_the_time(tmp_path):
    out, b = _run(tmp_path, _motors(WINDING)[:1], "arr", drive_temp=(380.0, 380.0), max_depth=1)
    expected = 2e-4 * _g(380.0) * HOURS  # lambda0 exp(Ea/k (1/T0 - 1/T)) T
    assert -math.log(b.leaf_probability[0]) == pytest.approx(expected, rel=1e-12)
    assert b[b.depth == 1].abs_probability.sum() == pytest.approx(-math.expm1(-expected), rel=1e-12)
    exp = pq.read_table(out / "exposure.parquet").to_pandas()
    assert np.allclose(np.stack(exp.hazard_multiplier), _g(380.0), rtol=1e-12)


def test_load_mode_at_its_reference_load_gives_the_constant_rate_tree_exactly(tmp_path):
    load = Hazard(hz.Model.LOAD, hz.Driver.SHAFT_LOAD, 0.0, 0.75, 3.0)
    other = [FaultMode("BAT", C.BATTERY, 0, E.CELL_FAILURE, 3e-5)]
    _, const = _run(tmp_path, _motors(effect=E.LOW_TORQUE) + other, "const")
    _, hazard = _run(tmp_path, _motors(load, effect=E.LOW_TORQUE) + other, "load")
    assert len(const) == len(hazard) > 40
    assert np.array_equal(const.abs_probability, hazard.abs_probability)  # no fault loads a motor up
    _, shared = _run(tmp_path, _motors(load)[:2] + other, "shared")  # a no_torque loads the survivor
    _, base = _run(tmp_path, _motors()[:2] + other, "base")
    second = shared.fault_path.map(lambda p: len(p) == 2 and all(f.startswith("motor") for f in p)).to_numpy()
    assert second.sum() > 10
    assert np.allclose(shared.probability[second] / base.probability[second], (1.0 / 0.75) ** 3, rtol=1e-3)


def test_survivors_of_a_motor_loss_fail_at_the_hotter_rate_and_rate_sampling_agrees(tmp_path):
    out, b = _run(tmp_path, _motors(WINDING), "hot")
    _, base = _run(tmp_path, _motors(), "base")
    second = (b.depth == 2).to_numpy()
    ratio = b.probability[second] / base.probability[second]
    # P(child) = lambda g w / Lambda: the ratio is g(370 K) / g(350 K) up to exp(-H) terms of ~1e-4
    assert np.allclose(ratio, _g(370.0), rtol=1e-3) and _g(370.0) > 4.0
    assert math.fsum(b.leaf_probability) == pytest.approx(1.0, abs=1e-12)
    tree = load_tree(out)
    leaf, pruned, cut = leaf_probabilities(tree, np.zeros((1, len(tree.rate_ids))))
    assert np.allclose(leaf[:, 0], b.leaf_probability, rtol=1e-12, atol=0)
    # the depth limit's unflown faults, re-weighted with the hotter survivors' multipliers
    truncated = pq.read_table(out / "summary.parquet").to_pandas().set_index("outcome").probability_per_flight["truncated"]
    assert truncated > 0 and cut[0] == pytest.approx(truncated, rel=1e-9)
    z = np.random.default_rng(3).standard_normal((50, len(tree.rate_ids)))
    tree = dataclasses.replace(tree, sigma=np.full_like(tree.sigma, 0.7))
    leaf, pruned, _ = leaf_probabilities(tree, z)
    assert np.allclose(leaf.sum(axis=0) + pruned, 1.0, atol=1e-12)
    flat = constant_rate_classes(out)  # the same tree at constant rates is the constant-rate run
    by_class = base.groupby("outcome").leaf_probability.sum()
    assert all(flat[k] == pytest.approx(v, rel=1e-12) for k, v in by_class.items())
    hot = b.groupby("outcome").leaf_probability.sum()
    assert hot["critical"] > 4.0 * by_class["critical"]  # two motors out is critical (fake_sim)


def test_window_multipliers_average_the_excess_between_the_flight_knots():
    from det.tree import Window, window_multipliers

    knots, excess = np.array([0.0, 100.0, 300.0]), np.array([[0.0], [50.0], [50.0]])  # g 1.5 then 1
    ws = [Window("hover", 0.0, 200.0, 100.0), Window("hover", 50.0, 100.0, 75.0),
          Window("hover", 250.0, 400.0, 325.0), Window("hover", 350.0, 400.0, 375.0)]
    g = window_multipliers(ws, knots, excess)[:, 0]
    assert g == pytest.approx([1.25, 1.5, 1.0, 1.0], rel=1e-15)  # last two: flight over at 300 s


def test_multiplier_of_the_carry():
    hp = hz.hazard_params(
        [(hz.Driver.WINDING_TEMP, 1, hz.Model.ARRHENIUS, EA, 350.0, 0.0),
         (hz.Driver.SHAFT_LOAD, 0, hz.Model.LOAD, 0.0, 0.5, 3.0),
         (hz.Driver.BATTERY_TEMP, 0, hz.Model.CONSTANT, 0.0, 1.0, 0.0),
         (hz.Driver.BATTERY_TEMP, 2, hz.Model.ARRHENIUS, EA, 300.0, 0.0)], 2)  # pack 3 of 3
    out = PowerOut(jnp.zeros(2), jnp.array([-83e3, 0.0]), jnp.float32(1.0),
                   winding_temp=jnp.array([300.0, 370.0]), esc_temp=jnp.zeros(2), battery_temp=jnp.float32(330.0),
                   pack_temp=jnp.array([310.0, 300.0, 330.0]))
    g = np.asarray(hz.multiplier(hp, hz.drivers(out, jnp.float32(83e3))))
    assert g == pytest.approx([_g(370.0), 8.0, 1.0, _g(330.0, 300.0)], rel=1e-5)  # |P| / MCP = 1 = 2 x x0
    assert np.asarray(hz.excess_step(hp, jnp.zeros(4), out, jnp.float32(83e3), 0.5)) == pytest.approx(
        (g - 1.0) * 0.5, rel=1e-6)


HEAD = ("item_id,item_name,indenture_level,function,mission_phase,failure_mode_id,failure_mode,"
        "failure_cause,local_effect,next_higher_effect,end_effect,detection_method,"
        "compensating_provisions,severity_class,lambda_item_per_h,alpha,beta,t_op_h,component,"
        "sim_effect,magnitude,duration_s,detection_latency_s,fta_basic_event_id,data_source,"
        "hazard,hazard_driver,activation_energy_ev,reference_temp_k,load_exponent,reference_load\n")


def _row(component="motor*", effect="no_torque", hazard=""):
    return (f"ED,drive,2,f,all,FM-1,loss,cause,l,n,e,d,c,III,1e-4,1.0,1.0,1.0,{component},{effect},"
            f",,,,ESTIMATE,{hazard}\n")


def _read(tmp_path, row):
    p = tmp_path / "fmeca.csv"
    p.write_text(HEAD + row)
    return fault_modes(read_fmeca(p, inventory("quad_electric")))


def test_fmeca_hazard_columns_and_their_defaults(tmp_path):
    modes = _read(tmp_path, _row(hazard="arrhenius,esc_temp,,353,,"))
    assert modes[0].hazard == Hazard(hz.Model.ARRHENIUS, hz.Driver.ESC_TEMP, 0.7, 353.0)
    assert _read(tmp_path, _row(hazard="load,,,,,"))[3].hazard == Hazard(
        hz.Model.LOAD, hz.Driver.SHAFT_LOAD, 0.0, 1.0, 3.0)
    assert _read(tmp_path, _row(hazard=",,,,,"))[0].hazard.model == hz.Model.CONSTANT


@pytest.mark.parametrize(
    "row, column, words",
    [
        (_row(hazard="arrhenius,,,,,"), "reference_temp_k", "needs the temperature"),
        (_row(hazard="weibull,,,,,"), "hazard", "not one of"),
        (_row(hazard="load,winding_temp,,,,"), "hazard_driver", "not one of"),
        (_row(hazard="arrhenius,,0.9,353,3,"), "load_exponent", "no load parameter"),
        (_row(hazard=",,1.0,,,"), "activation_energy_ev", "only an arrhenius or load"),
        (_row("rshaft*", "shaft_break", "load,,,,,"), "hazard", "no simulated driver"),
        (_row(hazard="arrhenius,,-1,353,,"), "activation_energy_ev", "outside"),
    ],
)
def test_bad_hazard_cells_name_file_line_and_column(tmp_path, row, column, words):
    with pytest.raises(InputError) as err:
        _read(tmp_path, row)
    assert err.value.line == 2 and err.value.column == column and words in str(err.value)


def test_must_show_study_loads_with_four_hazard_groups_per_motor():
    from det.study import select_modes
    from fault_catalog.catalog import load_catalog

    s = load_study(Path(__file__).resolve().parent.parent / "studies" / "quad_electric_load_hazards.toml")
    modes = select_modes(list(load_catalog(s.faults.fmeca, s.vehicle.name).modes), s.faults)
    assert {m.effect for m in modes} == {E.NO_TORQUE} and len(modes) == 16
    assert len(hazard_channels(modes)) == 12  # winding, ESC and load channels of 4 motors


@pytest.mark.slow
def test_the_carry_integrates_the_motor_load_the_drives_report():
    """sim_jax: E = integral of (|P_shaft| / MCP - 1) dt for a linear load channel, against the
    recorded shaft power (trapezoid on the 1 s record), with and without a motor loss."""
    from det.runner import JaxSimulator
    from sim_jax.faults import FaultEvent, fault_set

    linear = Hazard(hz.Model.LOAD, hz.Driver.SHAFT_LOAD, 0.0, 1.0, 1.0)
    sim = JaxSimulator("quad_electric", "hover:60", batch_size=16, devices=1,
                       hazard_channels=[(C.MOTOR, i, linear) for i in range(4)])
    loss = FaultEvent(C.MOTOR, 0, E.NO_TORQUE, 20.0, 1.0, math.inf, 0.5)
    faults = [fault_set([], sim.cfg.n_fault_slots), fault_set([loss], sim.cfg.n_fault_slots)]
    frames, finals, _ = sim._record([sim.initial_state()] * 2, faults)
    for df, e in zip(frames, np.asarray(finals.hazard)):
        t = df["t"].to_numpy()
        for i in range(4):
            x = np.abs(df[f"motor_power_{i + 1}"].to_numpy()) / 83e3 - 1.0
            assert e[i] == pytest.approx(np.trapezoid(x, t) + x[0] * t[0], abs=0.02 * t[-1])
    assert np.asarray(finals.hazard)[1, 1] > np.asarray(finals.hazard)[0, 1] + 0.25 * 40.0  # 4/3 load
