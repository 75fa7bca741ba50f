"""Sampled parameters (hybrid DET): one event tree per sample, class probabilities averaged.

The fake simulator's motor loss is catastrophic in a wind of 5 m/s or more and minor below; a
Latin hypercube of N samples of U(0, 10) m/s puts exactly N/2 of them at or above 5 m/s, so the
mean class probabilities are known in closed form. The real simulator shows a rotor-shaft break
in hover whose class changes with the wind (issue 11's must-show).
"""

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from uam_det.cli import main
from det.engine import run_study
from det.progress import NoProgress
from det.study import StudyError, load_study, parse_study
from fault_catalog.catalog import load_default_catalog
from fault_catalog.modes import FaultMode
from reports.parameters import parameter_samples
from reports.run_folder import load_run
from sim_jax.faults import Component as C
from sim_jax import simulate
from sim_jax.faults import Effect as E
from tests.fake_sim import WindFakeSim

TINY = Path(__file__).resolve().parent / "data" / "tiny_study.toml"
RATE = 2e-4  # [1/FH]
MOTOR = [FaultMode("EM-NT-1", C.MOTOR, 0, E.NO_TORQUE, RATE)]
MODES = MOTOR + [FaultMode(f"EM-NT-{i + 1}", C.MOTOR, i, E.NO_TORQUE, RATE) for i in range(1, 4)] + [
    FaultMode(f"RS-SB-{i + 1}", C.RSHAFT, i, E.SHAFT_BREAK, 1e-5) for i in range(4)]
T_MISSION = 960.0  # [s] the fake simulator's mission


def sampled(text: str, path: Path, **branching):
    s = parse_study(TINY.read_text() + "\n[uncertainty.parameters]\n" + text, path)
    return dataclasses.replace(s, branching=dataclasses.replace(s.branching, **branching))


def table(out, name):
    return pq.read_table(out / name).to_pandas()


def test_mean_class_probability_over_samples_is_exact(tmp_path):
    s = sampled('samples = 4\nwind_speed_mps = {dist = "uniform", low = 0, high = 10}', tmp_path / "s.toml",
                max_depth=1)
    out = run_study(s, WindFakeSim(), MOTOR, tmp_path / "run", progress=NoProgress())
    p_fault = -math.expm1(-RATE * T_MISSION / 3600.0)
    summ = table(out, "summary.parquet").set_index("outcome").probability_per_flight
    assert summ["catastrophic"] == pytest.approx(0.5 * p_fault, rel=1e-12)
    assert summ["minor"] == pytest.approx(0.5 * p_fault, rel=1e-12)
    assert summ["none"] == pytest.approx(1.0 - p_fault, rel=1e-12)
    smp = table(out, "samples.parquet")
    windy = smp.wind_speed_mps >= WindFakeSim.WIND_LIMIT
    assert windy.sum() == 2  # one sample per quarter of [0, 10)
    assert np.allclose(smp.p_catastrophic, np.where(windy, p_fault, 0.0), rtol=1e-12, atol=0)
    spread = table(out, "parameter_uncertainty.parquet").set_index("outcome")
    assert spread.mean_per_flight["catastrophic"] == pytest.approx(summ["catastrophic"], rel=1e-12)
    assert spread.max_per_flight["catastrophic"] == pytest.approx(p_fault, rel=1e-12)
    b = table(out, "branches.parquet")
    assert sorted(b.loc[b.depth == 0, "sample"]) == [0, 1, 2, 3]
    flips = table(out, "sample_flips.parquet").set_index("outcome")
    windows = b.loc[b.depth == 1, "fault_path"].map(tuple).nunique()
    assert len(flips) == 2 * windows  # every window's motor loss: minor in calm, catastrophic in wind
    assert flips.loc["catastrophic"].wind_speed_mps_min.min() >= WindFakeSim.WIND_LIMIT
    assert flips.loc["minor"].wind_speed_mps_max.max() < WindFakeSim.WIND_LIMIT
    _, _, section = parameter_samples(load_run(out))  # the report lists them with their winds
    lo = flips.loc["catastrophic"].wind_speed_mps_min.min()
    assert "motor1.no_torque@" in section and f"wind_speed_mps {lo:.4g} to" in section


def test_calm_samples_reproduce_the_unsampled_tree_and_resume(tmp_path):
    calm = sampled('samples = 3\nmethod = "monte_carlo"\nwind_speed_mps = {dist = "normal", mean = 1, sd = 1, '
                   'high = 4}', tmp_path / "s.toml", probability_cutoff=1e-12)  # within a sample
    plain = dataclasses.replace(calm, uncertainty=dataclasses.replace(calm.uncertainty, parameters=type(
        calm.uncertainty.parameters)()))
    ref = run_study(plain, WindFakeSim(), MODES, tmp_path / "ref", progress=NoProgress())
    with pytest.raises(KeyboardInterrupt):
        run_study(calm, WindFakeSim(interrupt_on_call=3), MODES, tmp_path / "run", progress=NoProgress())
    out = run_study(calm, WindFakeSim(), MODES, tmp_path / "run", resume=True, progress=NoProgress())
    a, b = table(ref, "summary.parquet"), table(out, "summary.parquet")
    assert np.allclose(a.probability_per_flight, b.probability_per_flight, rtol=1e-12, atol=1e-300)
    smp = table(out, "samples.parquet")
    per_class = smp[[c for c in smp.columns if c.startswith("p_")]].sum(axis=1)
    assert np.allclose(per_class, 1.0, rtol=0, atol=1e-12)  # every sample's tree sums to one
    assert (smp.wind_speed_mps <= 4.0).all() and len(table(out, "sample_flips.parquet")) == 0
    assert len(table(out, "branches.parquet")) == 3 * len(table(ref, "branches.parquet"))
    assert json.loads((ref / "manifest.json").read_text())["pruned_probability"] > 0
    assert smp.p_pruned.to_numpy() == pytest.approx(a.set_index("outcome").probability_per_flight["pruned"], rel=1e-12)


@pytest.mark.parametrize("spec, key, what", [
    ('samples = 4\nwind_sped_mps = {dist = "uniform", low = 0, high = 1}', "wind_sped_mps", "unknown key"),
    ('samples = 4\nbattery_soc = {dist = "uniform", low = 0.5, high = 1.2}', "battery_soc.high", "physical range"),
    ('samples = 4\ngross_mass_kg = {dist = "normal", mean = 2900, sd = 0}', "gross_mass_kg.sd", "positive"),
    ('samples = 4\nisa_offset_k = {dist = "beta", low = 0, high = 1}', "isa_offset_k.dist", "uniform, normal"),
    ('wind_speed_mps = {dist = "uniform", low = 0, high = 1}', "samples", "missing"),
])
def test_bad_parameter_specs_name_the_file_line_and_key(tmp_path, spec, key, what):
    path = tmp_path / "bad.toml"
    text = TINY.read_text() + "\n[uncertainty.parameters]\n" + spec
    with pytest.raises(StudyError) as e:
        parse_study(text, path)
    written = spec.splitlines()[-1] if key != "samples" else "[uncertainty.parameters]"  # else: its table
    line = text.splitlines().index(written) + 1
    assert e.value.key == f"uncertainty.parameters.{key}" and what in e.value.what
    assert str(e.value).startswith(f"{path.resolve()}:{line}:")


def test_a_parameter_the_vehicle_lacks_is_refused_before_setup(tmp_path, capsys, det_cli_env):
    path = tmp_path / "turbo.toml"
    path.write_text(TINY.read_text().replace('name = "quad_electric"', 'name = "quad_turboshaft"')
                    + '\n[uncertainty.parameters]\nsamples = 2\nbattery_soc = {dist = "uniform", low = 0.5, high = 1}\n')
    assert main(["run", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "[uncertainty.parameters.battery_soc]" in err and "no battery" in err and str(path) in err


def test_rotor_shaft_break_class_depends_on_the_wind(hover_sim, tmp_path):
    """A rotor-shaft break in hover: in calm air the quadrotor cannot hold the hover on three
    rotors and crashes or lands hard; a steady wind's translational lift lets it hold on.
    Three Latin-hypercube samples of U(0, 18) m/s: one below 6, one above 12 m/s."""
    s = load_study(Path(__file__).resolve().parent / "data" / "tiny_real_study.toml")
    s = parse_study(s.path.read_text().replace("record_worst = 1", "record_worst = 0")
                    + '\n[uncertainty.parameters]\nsamples = 3\nwind_speed_mps = {dist = "uniform", low = 0, high = 18}\n',
                    tmp_path / "s.toml")
    s = dataclasses.replace(s, faults=dataclasses.replace(s.faults, include=("rshaft1.shaft_break",)))
    modes = list(load_default_catalog("quad_electric").modes)
    compiled = simulate.run_packed._cache_size(), simulate.record_batch._cache_size()
    out = run_study(s, hover_sim, modes, tmp_path / "run", progress=NoProgress())
    # one program flies every (branch, sample) row, one records: nothing compiles per sample
    assert simulate.run_packed._cache_size() - compiled[0] <= 1
    assert simulate.record_batch._cache_size() - compiled[1] <= 1
    b = table(out, "branches.parquet")
    smp = table(out, "samples.parquet").set_index("sample")
    hit = b[b.depth == 1].assign(wind=lambda d: smp.wind_speed_mps[d["sample"]].to_numpy()).sort_values("wind")
    severity = ["minor", "major", "critical", "catastrophic"]
    calm, windy = hit.iloc[0], hit.iloc[-1]
    assert calm.wind < 6.0 and windy.wind > 12.0
    assert severity.index(calm.outcome) > severity.index(windy.outcome)
    assert calm.max_attitude > windy.max_attitude
    flips = table(out, "sample_flips.parquet")
    assert set(flips.outcome) == set(hit.outcome) and flips.fault_path.map(len).eq(1).all()


def test_a_heavier_sample_is_retrimmed_and_its_integrators_hold_the_trim(hover_sim):
    """Hover power of the retrimmed heavier vehicle rises between the weight ratio (profile
    power alone) and its 1.5 power (induced power alone, momentum theory); the integrators are
    zero at the nominal trim and, at the heavy one, make the nominal gains command that trim."""
    from vehicles import build
    from vehicles.parameter_samples import _integrators, hover_trim

    spec, p = hover_sim.spec, hover_sim.params
    nominal = hover_trim(spec, spec.gross_mass, spec.cg_forward, spec.delta_isa)
    heavy = hover_trim(spec, 1.05 * spec.gross_mass, spec.cg_forward, spec.delta_isa)
    assert 1.05 < heavy.power / nominal.power < 1.05**1.5
    assert heavy.controls[0] > nominal.controls[0]  # more collective
    assert nominal.power == pytest.approx(build.trim_schedule(spec)[0].power, rel=1e-4)
    assert np.abs(_integrators(p, nominal)).max() < 0.02 * np.abs(_integrators(p, heavy)).max()
    hover = (0, 0, int(np.argmin(np.abs(np.asarray(p.control.climbs)))))  # intact, hover, level
    k = np.asarray(p.control.gain[hover], np.float64)
    n_x = heavy.x_trim.size
    u = (np.asarray(p.control.u_trim[hover]) - k[:, :n_x] @ (heavy.x_trim - np.asarray(p.control.x_trim[hover]))
         - k[:, n_x:] @ _integrators(p, heavy))
    assert np.allclose(u, heavy.controls, atol=1e-5)


@pytest.mark.slow
def test_a_heavier_sample_holds_its_hover(hover_sim):
    """Flown from its own trim with the nominal gains, a 5 % heavier vehicle holds the hover."""
    states = hover_sim.parameter_samples({"gross_mass_kg": np.array([1.05 * hover_sim.spec.gross_mass])})
    rr = hover_sim.run(states, np.zeros(1), hover_sim.empty_faults(1), np.full((1, 1), 1e9),
                       record=np.ones(1, bool), samples=np.zeros(1, int))
    alt = rr.timeseries[0]["altitude"]
    assert np.ptp(alt) < 0.5  # [m] no sink while the integrators wind up: they start wound


def test_resolved_parameters_round_trip_and_draw_the_same_samples(tmp_path):
    from det.study import dump_study

    s = load_study(Path(__file__).resolve().parents[1] / "studies" / "quad_electric_wind.toml")
    again = parse_study(dump_study(s), tmp_path / "study.toml")
    assert again.uncertainty == s.uncertainty and again.uncertainty.parameters.seed == s.study.seed
    a, b = s.uncertainty.parameters.draw(), again.uncertainty.parameters.draw()
    assert all(np.array_equal(a[k], b[k]) for k in a)
    u = np.sort(a["wind_from_deg"]) / 360.0  # a Latin hypercube: one sample per eighth of the range
    assert np.array_equal(np.floor(u * 8), np.arange(8))


def test_rate_samples_on_calm_parameter_samples_match_the_unsampled_tree(tmp_path):
    """Rate uncertainty re-weights the union of the samples' trees (a root of 1/N each): on
    samples that all fly like the unsampled tree, its bands are the unsampled tree's."""
    calm = sampled('samples = 2\nwind_speed_mps = {dist = "uniform", low = 0, high = 4}', tmp_path / "s.toml")
    calm = dataclasses.replace(calm, uncertainty=dataclasses.replace(calm.uncertainty, rate_samples=200))
    plain = dataclasses.replace(calm, uncertainty=dataclasses.replace(calm.uncertainty, parameters=type(
        calm.uncertainty.parameters)()))
    ref = run_study(plain, WindFakeSim(), MODES, tmp_path / "ref", progress=NoProgress())
    out = run_study(calm, WindFakeSim(), MODES, tmp_path / "run", progress=NoProgress())
    a, b = table(ref, "uncertainty.parquet"), table(out, "uncertainty.parquet")
    for col in ("mean_per_flight", "p05_per_flight", "p95_per_flight"):
        assert np.allclose(a[col], b[col], rtol=1e-9, atol=1e-300), col
    assert b.set_index("outcome").p95_per_flight["catastrophic"] > 0
