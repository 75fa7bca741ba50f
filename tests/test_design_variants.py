"""Design variants (vehicles.design), their study keys ([vehicle.design], [design] sweep) and a
sweep flown end to end (det.sweep, reports.sweep)."""

import importlib
import json

import jax
import numpy as np
import pandas as pd
import pytest

from uam_det.cli import main
from det.study import StudyError, dump_study, parse_study
from vehicles import build, design, registry

BASE = """[study]
name = "v"

[vehicle]
name = "{vehicle}"
{extra}
[mission]
name = "hover:20"

[faults]
include = ["motor1.no_torque"]

[branching]
intervals = 1
max_depth = 1
"""


def test_a_smaller_battery_takes_its_pack_mass_off_at_400_wh_per_kg():
    base = registry.spec("quad_electric")
    assert base is importlib.import_module("vehicles.quad_electric").SPEC  # no overrides: the vehicle itself
    v = registry.spec("quad_electric[battery_energy_kwh=400.0]")
    assert v.name == "quad_electric[battery_energy_kwh=400.0]" and v is registry.spec(v.name)
    assert v.battery_energy == pytest.approx(400 * 3.6e6)
    assert base.gross_mass - v.gross_mass == pytest.approx(152e3 / 400.0)  # 152 kWh at 400 Wh/kg
    assert v.motors == base.motors and v.radius == base.radius


def test_det_vehicles_lists_each_vehicles_design_parameters(capsys):
    assert main(["vehicles"]) == 0
    out = capsys.readouterr().out
    assert "[vehicle.design] battery_energy_kwh = 552, battery_packs = 1, motor_continuous_torque_nm = 99.07" in out
    assert "max_speed_ratio = 1.4" in out  # the variable-RPM vehicles
    assert design.values(registry.spec("quad_turboshaft")).keys() == {"rotor_radius_m", "gross_mass_kg"}


def test_motor_overrides_resize_every_drive_and_the_gross_mass():
    base = registry.spec("octo_vrpm")
    torque = base.motors.mcp / base.motors.rated_speed
    v = design.variant(base, {"motor_continuous_torque_nm": 1.5 * torque, "motor_peak_ratio": 2.0})
    assert v.motors.mcp == pytest.approx(1.5 * base.motors.mcp)
    assert v.motors.irp == pytest.approx(2.0 * v.motors.mcp)
    assert v.gross_mass - base.gross_mass == pytest.approx(8 * (v.motors.irp - base.motors.irp) / 10e3)
    assert design.parse_variant(v.name) == ("octo_vrpm", {"motor_continuous_torque_nm": 1.5 * torque,
                                                          "motor_peak_ratio": 2.0})
    # the gross mass, given, replaces the re-sized one
    w = design.variant(base, {"motor_peak_ratio": 2.0, "gross_mass_kg": base.gross_mass})
    assert w.gross_mass == base.gross_mass


def test_an_override_the_vehicle_lacks_or_out_of_range_is_refused():
    quad = registry.spec("quad_electric")
    with pytest.raises(design.DesignError, match="has no variable RPM"):
        design.variant(quad, {"max_speed_ratio": 1.3})
    with pytest.raises(design.DesignError, match="outside 0.25-4 x"):
        design.variant(quad, {"battery_energy_kwh": 5000.0})
    with pytest.raises(design.DesignError, match="not a design parameter"):
        design.variant(quad, {"battery_kwh": 500.0})
    with pytest.raises(design.DesignError, match="outside 1-2"):
        design.variant(registry.spec("octo_vrpm"), {"max_speed_ratio": 0.9})
    with pytest.raises(ValueError, match="malformed"):
        registry.spec("quad_electric[battery_energy_kwh=400")


def test_a_heavier_variant_is_retrimmed_at_the_power_momentum_theory_gives():
    """Hover power is induced, kappa x the ideal T^1.5 / sqrt(2 rho A) (momentum theory), plus
    profile, constant at the same tip speed and blades: with the base's figure of merit
    FM = P_ideal / P, 10 % more weight asks kappa FM x 1.1^1.5 + (1 - kappa FM) of the power
    (the blades keep their drag: the variant does not recalibrate it to hold FM)."""
    base = registry.spec("quad_electric")
    heavy = design.variant(base, {"gross_mass_kg": 1.1 * base.gross_mass})
    assert heavy.profile_drag == pytest.approx(build.calibrated_profile_drag(base))
    p0, p1 = build.trim_schedule(base)[0].power, build.trim_schedule(heavy)[0].power
    share = base.kappa * base.figure_of_merit
    assert p1 / p0 == pytest.approx(share * 1.1 ** 1.5 + (1 - share), rel=0.005)
    assert p1 / p0 < 1.1 ** 1.5 - 0.02


def test_design_keys_are_read_checked_and_written_back(tmp_path):
    path = tmp_path / "s.toml"
    text = BASE.format(vehicle="quad_electric", extra="\n[vehicle.design]\nbattery_energy_kwh = 400\n")
    s = parse_study(text, path)
    assert s.vehicle.design == {"battery_energy_kwh": 400.0}
    assert s.vehicle.variant == "quad_electric[battery_energy_kwh=400.0]"
    assert "[vehicle.design]\nbattery_energy_kwh = 400.0" in dump_study(s)
    plain = parse_study(BASE.format(vehicle="quad_electric", extra=""), path)
    assert "design" not in dump_study(plain).split("\n", 1)[1]  # without variants it reads (and resumes) as before
    bad = BASE.format(vehicle="quad_electric", extra="\n[vehicle.design]\nbattery_energy_kwh = \"big\"\n")
    with pytest.raises(StudyError, match=r"s.toml:8: \[vehicle.design.battery_energy_kwh\] expected a finite number"):
        parse_study(bad, path)
    for sweep, what in (("{ battery_energy_kwh = [400] }", "at least two"),
                        ("{ battery_energy_kwh = [400, 400] }", "distinct"),
                        ("{ battery_energy_kwh = [400, 500], gross_mass_kg = [1, 2] }", "one parameter")):
        with pytest.raises(StudyError, match=what):
            parse_study(BASE.format(vehicle="quad_electric", extra="") + f"\n[design]\nsweep = {sweep}\n", path)


def test_a_sweep_value_the_vehicle_cannot_take_stops_before_any_flight(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text(BASE.format(vehicle="quad_electric", extra="") + "\n[design]\nsweep = { max_speed_ratio = [1.1, 1.2] }\n")
    assert main(["run", str(path), "--out", str(tmp_path / "out"), "--no-report"]) == 2
    err = capsys.readouterr().err
    assert "s.toml:18: [design.sweep.max_speed_ratio] vehicle 'quad_electric' has no variable RPM" in err
    assert not (tmp_path / "out").exists()


def test_a_sweep_flies_one_variant_per_value_and_tabulates_them(tmp_path, capsys):
    """One and two battery packs on a short hover with a severe cell failure: each value its own
    run folder (manifest naming the variant, its re-sized numbers), the sweep table with every
    class per value and its bound, the split by first-fault component, the figure. One pack's
    cell failure halves the bus voltage; of two, the BMS takes the failed one off the bus."""
    base = registry.spec("quad_electric")
    path = tmp_path / "s.toml"
    path.write_text(BASE.format(vehicle="quad_electric", extra="").replace('"motor1.no_torque"', '"BAT-INT-SEV*"')
                    + "\n[design]\nsweep = { battery_packs = [1, 2] }\n"
                    + "\n[run]\nbatch_size = 16\ndevices = 1\n")  # the one pack flies the other tests' 16-slot program
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--no-report"]) == 0
    printed = capsys.readouterr().out
    assert "battery_packs" in printed and "catastrophic by first fault:" in printed
    frame = pd.read_parquet(out / "sweep.parquet")
    assert sorted(frame["value"].unique()) == [1, 2]
    assert set(frame["outcome"]) == {"minor", "major", "critical", "catastrophic"}
    assert np.all(frame["bound_per_fh"] >= frame["probability_per_fh"])
    for n, mass in ((1, base.gross_mass), (2, base.gross_mass + design.PACK_OVERHEAD_KG)):
        run = out / f"battery_packs={n}"
        manifest = json.loads((run / "manifest.json").read_text())
        assert manifest["vehicle"] == f"quad_electric[battery_packs={float(n)!r}]"
        assert manifest["vehicle_params"]["battery_packs"] == n
        assert manifest["design"] == {"battery_packs": n}
        assert f"--out {run}" in manifest["command"] and "study.toml" in manifest["command"]
        assert frame[frame["value"] == n]["gross_mass_kg"].iloc[0] == pytest.approx(mass)
        events = pd.read_parquet(run / "events.parquet")
        assert set(events["component"]) == {f"battery{k + 1}" for k in range(n)}
    shares = pd.read_parquet(out / "sweep_components.parquet")
    assert set(shares["component"]) <= {"battery", "none"}
    np.testing.assert_allclose(shares.groupby(["value", "outcome"])["share"].sum(), 1.0)
    # the change from the vehicle's own value (one pack), its mass and per kg
    two = frame[frame["value"] == 2].set_index("outcome")
    assert frame[frame["value"] == 1]["reference"].all() and not two["reference"].any()
    assert (frame[frame["value"] == 1]["change_per_fh"] == 0.0).all()
    assert two["mass_change_kg"].tolist() == pytest.approx([design.PACK_OVERHEAD_KG] * 4)
    np.testing.assert_allclose(two["change_per_fh_per_kg"], two["change_per_fh"] / design.PACK_OVERHEAD_KG)
    assert "catastrophic per FH against battery_packs = 1:" in printed
    wide = frame.pivot(index="value", columns="outcome", values="probability_per_flight")
    sev = wide.loc[1.0]  # the one pack's severe failure ends worse than either of two packs'
    assert sev["catastrophic"] + sev["critical"] > wide.loc[2.0, "catastrophic"] + wide.loc[2.0, "critical"]
    assert (out / "sweep.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # a value whose nominal flight cannot fly the mission is a row of its own, drawn as such
    from det import sweep
    from reports.sweep import sweep_figure

    runs = [(float(n), out / f"battery_packs={n}") for n in (1, 2)]
    frame = sweep.table("battery_packs", runs, {3.0: "the nominal flight ends catastrophic"})
    lost = frame[frame["value"] == 3.0]
    assert len(lost) == 4 and not lost["flies_mission"].any() and lost["probability_per_fh"].isna().all()
    assert frame["flies_mission"].sum() == 8 and list(frame["value"]) == sorted(frame["value"])
    assert sweep.lines(frame)[-1].endswith("cannot fly the mission without a fault")
    assert sweep_figure(frame, tmp_path).exists()
    # det compare takes the sweep's folder for its values' runs (those written to sweep.parquet)
    from reports.compare import expand_sweeps

    assert expand_sweeps([out, runs[0][1]]) == [r for _, r in runs] + [runs[0][1]]


def test_overrides_equal_to_the_vehicles_own_values_are_the_vehicle_itself():
    base = registry.spec("quad_electric")
    assert design.variant(base, {"battery_packs": 1.0}) is base  # its design is the base's
    assert design.variant(base, {"battery_packs": 1.0, "gross_mass_kg": base.gross_mass}) is base
    assert design.variant(base, {"battery_packs": 2.0}).name == "quad_electric[battery_packs=2.0]"
    with pytest.raises(design.DesignError, match="outside"):
        design.variant(base, {"battery_packs": 0.0})


def test_a_split_battery_adds_its_pack_overheads_and_keeps_the_energy():
    base = registry.spec("quad_electric")
    v = registry.spec("quad_electric[battery_packs=4.0]")
    assert (v.battery_packs, v.battery_energy) == (4, base.battery_energy)
    assert v.gross_mass == pytest.approx(base.gross_mass + 3 * design.PACK_OVERHEAD_KG)
    assert "552.0 kWh in 4 packs" in v.powertrain_summary()
    p = build.electric_params(v)
    assert float(p.battery.q_nom) == pytest.approx(float(build.electric_params(base).battery.q_nom) / 4, rel=1e-6)
    with pytest.raises(design.DesignError, match="not a whole number"):
        design.variant(base, {"battery_packs": 2.5})
    with pytest.raises(design.DesignError, match="outside 1-8"):
        design.variant(base, {"battery_packs": 9})
    with pytest.raises(design.DesignError, match="has no battery packs"):
        design.variant(registry.spec("quad_turboshaft"), {"battery_packs": 2})


def test_a_parameter_sample_starts_every_pack_at_its_state_of_charge():
    from types import SimpleNamespace
    from typing import NamedTuple

    from sim_jax import battery as bt
    from sim_jax.electric_powertrain import initial_electric_state
    from vehicles.parameter_samples import _battery

    class State(NamedTuple):
        power: object

    v = registry.spec("quad_electric[battery_packs=3.0]")
    elec = build.electric_params(v)
    s = State(jax.tree.map(np.asarray, initial_electric_state(elec, 4, 100.0, packs=3)))
    out = _battery(v, SimpleNamespace(power=elec), s, {"battery_soc": 0.8, "battery_temp_k": 305.0})
    pack = out.power.battery
    np.testing.assert_allclose(pack.soc, [0.8] * 3, rtol=1e-7)
    np.testing.assert_allclose(pack.temp, [305.0] * 3, rtol=1e-7)
    assert float(out.power.v_bus) == pytest.approx(float(bt.open_circuit_voltage(elec.battery, 0.8)), rel=1e-6)
