"""FMECA import, criticality, expansion to fault modes, the default catalogs, the catalog's
link to its fault tree, static-vs-dynamic tables and the ``catalog`` / ``fta`` commands."""

import json
import math

import pandas as pd
import pyarrow.parquet as pq
import pytest

from fault_catalog.catalog import default_paths, load_catalog, load_default_catalog
from fault_catalog.cli import main
from fault_catalog.errors import InputError
from fault_catalog.fmeca import COLUMNS
from fault_catalog.static_dynamic import mode_outcomes, top_event_comparison
from fault_catalog.vehicles import INVENTORIES
from fault_catalog.modes import merge_equivalent
from sim_jax import guidance
from sim_jax.faults import ALLOWED, VEHICLE_MITIGATION, Component, Effect, fault_set
from tests.fta_helpers import write

HEADER = ",".join(COLUMNS) + "\n"


def row(**cells) -> str:
    base = dict(
        item_id="ED",
        item_name="drive",
        indenture_level="2",
        function="f",
        mission_phase="all",
        failure_mode_id="M1",
        failure_mode="m",
        failure_cause="c",
        local_effect="l",
        next_higher_effect="n",
        end_effect="e",
        detection_method="d",
        compensating_provisions="p",
        severity_class="III",
        lambda_item_per_h="1e-4",
        alpha="1",
        beta="0.5",
        t_op_h="2",
        component="motor*",
        sim_effect="no_torque",
        magnitude="",
        duration_s="",
        detection_latency_s="",
        fta_basic_event_id="",
        data_source="test",
    )
    base.update(cells)
    return ",".join(str(base[c]) for c in COLUMNS) + "\n"


def test_criticality_and_expansion(tmp_path):
    text = (
        HEADER
        + row(failure_mode_id="M1", alpha="0.25", beta="0.5")
        + row(
            failure_mode_id="M2",
            alpha="0.75",
            beta="0.1",
            sim_effect="low_torque",
            severity_class="IV",
            mission_phase="takeoff;hover_2",
            component="motor3",
            magnitude="0.4",
            detection_latency_s="0.2",
        )
    )
    cat = load_catalog(write(tmp_path / "f.csv", text), "quad_electric")
    crit = cat.criticality.set_index("failure_mode_id")
    assert crit.loc["M1", "Cm"] == pytest.approx(0.5 * 0.25 * 1e-4 * 2, rel=1e-12)
    assert crit.loc["M2", "Cr"] == pytest.approx(
        0.1 * 0.75 * 1e-4 * 2, rel=1e-12
    )  # its own severity class
    assert [m.mode_id for m in cat.modes] == [
        "M1/motor1",
        "M1/motor2",
        "M1/motor3",
        "M1/motor4",
        "M2",
    ]
    m2 = cat.mode("M2")
    assert (m2.component, m2.slot, m2.effect) == (Component.MOTOR, 2, Effect.LOW_TORQUE)
    assert m2.rate_per_h == pytest.approx(0.75e-4) and m2.magnitude == 0.4 and m2.latency_s == 0.2
    assert m2.phases == frozenset({"takeoff", "hover_2"}) and cat.mode("M1/motor2").phases is None
    assert cat.rates_per_h.sum() == pytest.approx(4 * 0.25e-4 + 0.75e-4, rel=1e-12)
    assert cat.mission_time_h == 2.0
    fs = cat.fault_set([("M2", 12.5), ("M1/motor4", 30.0)], k=3)
    assert list(fs.slot) == [2, 3, 0] and list(fs.effect[:2]) == [
        Effect.LOW_TORQUE,
        Effect.NO_TORQUE,
    ]
    assert (
        fs.onset[0] == 12.5
        and fs.magnitude[0] == pytest.approx(0.4)
        and fs.component[2] == Component.NONE
    )


FMECA_CASES = [  # (rows, line, column, words)
    (row(alpha="0.5"), 2, "alpha", "sum to 0.5"),
    (row(lambda_item_per_h="-1"), 2, "lambda_item_per_h", "outside"),
    (row(beta="1.2"), 2, "beta", "outside"),
    (row() + row(), 3, "failure_mode_id", "used twice"),
    (row(component="engine*"), 2, "component", "matches no slot"),
    (row(component="*"), 2, "component", "several kinds"),
    (row(sim_effect="shaft_break"), 2, "sim_effect", "not an effect of motor"),
    (row(severity_class="V"), 2, "severity_class", "not one of"),
    (row(mission_phase="orbit"), 2, "mission_phase", "unknown phase"),
    (row(failure_mode_id=""), 2, "failure_mode_id", "is empty"),
    (row(t_op_h="x"), 2, "t_op_h", "not a number"),
    (row(lambda_item_per_h="inf"), 2, "lambda_item_per_h", "'inf' is not a finite number"),
    (row(t_op_h="nan"), 2, "t_op_h", "'nan' is not a finite number"),
    (row(sim_effect="low_torque", magnitude="7"), 2, "magnitude", "outside (0, 1) for low_torque"),
    (row(sim_effect="low_torque", magnitude="1"), 2, "magnitude", "outside (0, 1)"),
    (row(sim_effect="low_torque", magnitude="0"), 2, "magnitude", "outside (0, 1)"),
    (row(sim_effect="torque_ripple", magnitude="0"), 2, "magnitude", "outside (0, inf)"),
    (row(sim_effect="short_circuit_1", magnitude="-1"), 2, "magnitude", "outside (0, inf)"),
    (row(sim_effect="high_torque", magnitude="inf"), 2, "magnitude", "not a finite number"),
    (row(sim_effect="no_torque", magnitude="0.5"), 2, "magnitude", "takes no magnitude"),
    (
        row(component="battery", sim_effect="cell_failure", magnitude="1"),
        2,
        "magnitude",
        "outside (0, 1) for cell_failure (the remaining capacity fraction)",
    ),
    (
        row(component="gearbox1", sim_effect="gear_surface", magnitude="1.2"),
        2,
        "magnitude",
        "outside (0, 1] for gear_surface (the remaining efficiency fraction)",
    ),
    (
        row(item_id="A", alpha="0.5")
        + row(item_id="A", failure_mode_id="M2", alpha="0.5", lambda_item_per_h="2e-4"),
        3,
        "lambda_item_per_h",
        "several item failure rates",
    ),
]


EXTRA = ("error_factor", "rate_basis", "mitigation")
EXTRA_HEADER = ",".join(COLUMNS + EXTRA) + "\n"


def extra_row(error_factor: str = "", rate_basis: str = "", mitigation: str = "", **cells) -> str:
    return row(**cells).rstrip("\n") + f",{error_factor},{rate_basis},{mitigation}\n"


def test_error_factor_defaults_and_operating_hour_rates(tmp_path):
    text = EXTRA_HEADER + "".join(
        [
            extra_row(failure_mode_id="EST", data_source="ESTIMATE: guess", component="motor1"),
            extra_row(item_id="B", failure_mode_id="SRC", data_source="handbook", component="motor2"),
            extra_row(item_id="C", failure_mode_id="SET", error_factor="5", component="motor3"),
            extra_row(
                item_id="D", failure_mode_id="OP", rate_basis="operating_hour", t_op_h="0.5",
                component="motor4",
            ),
        ]
    )
    cat = load_catalog(write(tmp_path / "f.csv", text), "quad_electric")
    ef = {m.mode_id: m.error_factor for m in cat.modes}
    assert ef == {"EST": 10.0, "SRC": 3.0, "SET": 5.0, "OP": 3.0}
    # flight 2 h (the longest t_op_h); the part runs 0.5 h of it: 1e-4 /op-h -> 2.5e-5 /FH
    assert cat.mode("OP").rate_per_h == pytest.approx(1e-4 * 0.5 / 2.0, rel=1e-12)
    assert cat.mode("SRC").rate_per_h == 1e-4 and cat.mode("SRC").rate_key == "SRC"
    crit = cat.criticality.set_index("failure_mode_id")
    assert crit.loc["OP", "Cm"] == pytest.approx(0.5 * 1e-4 * 0.5)  # beta alpha lambda_op t_op


def test_mitigation_column_reaches_the_fault_event(tmp_path):
    """A row's mitigation rides on its modes' events as the guidance code; an empty cell leaves
    the vehicle's default (VEHICLE_MITIGATION); two causes of one effect with different
    mitigations are not merged into one mode (the simulator can tell them apart)."""
    text = EXTRA_HEADER + "".join([
        extra_row(failure_mode_id="LAND", alpha="0.5", component="motor1", mitigation="land_now"),
        extra_row(failure_mode_id="DFLT", alpha="0.5", component="motor1"),
        extra_row(item_id="B", failure_mode_id="GO", component="motor2", mitigation="Continue"),
    ])
    cat = load_catalog(write(tmp_path / "f.csv", text), "quad_electric")
    codes = {m.mode_id: m.event(5.0).mitigation for m in cat.modes}
    assert codes == {"LAND": guidance.LAND_NOW, "DFLT": VEHICLE_MITIGATION, "GO": guidance.CONTINUE}
    assert len(merge_equivalent(cat.modes)) == 3
    assert fault_set([cat.mode("LAND").event(5.0)], 3).mitigation.tolist() == [guidance.LAND_NOW, -1, -1]


@pytest.mark.parametrize(
    "cells,column,words",
    [
        (dict(error_factor="0.5"), "error_factor", "outside [1, inf]"),
        (dict(error_factor="x"), "error_factor", "not a number"),
        (dict(rate_basis="per_day"), "rate_basis", "not one of flight_hour|operating_hour"),
        (dict(mitigation="abort"), "mitigation", "not one of continue|divert|land_now"),
    ],
)
def test_bad_optional_columns(tmp_path, capsys, cells, column, words):
    path = write(tmp_path / "f.csv", EXTRA_HEADER + extra_row(**cells))
    with pytest.raises(InputError) as err:
        load_catalog(path, "quad_electric")
    assert (err.value.line, err.value.column) == (2, column) and words in err.value.message
    assert main(["catalog", path]) == 2


def test_catalog_lists_rates_with_sources_and_error_factors(capsys):
    fmeca, _ = default_paths("quad_electric")
    assert main(["catalog", str(fmeca)]) == 0
    out = capsys.readouterr().out
    assert "ED-NT-ESC: 2.036e-05 /h (flight hour), EF 10: Motor controller (ESC) 47.5e-6 /h" in out
    assert "BAT-COOL: 2.793e-05 /h (flight hour), EF 10: Darmstadt et al." in out
    assert "RSH-BRK: 1e-06 /h (flight hour), EF 10: ESTIMATE" in out


def test_default_drive_rate_is_motor_plus_esc_plus_contactor():
    """README: the electric drive item is motor (92.4e-6) + ESC (47.5e-6) + contactor (13.2e-6)."""
    crit = load_default_catalog("quad_electric").criticality
    drive = crit[crit.item_id == "ED"]
    rate = drive.lambda_item_per_h * drive.alpha
    part = drive.data_source.str.split(":").str[0].str[:10]
    by_part = rate.groupby(part).sum()
    assert by_part["Darmstadt "] == pytest.approx(92.4e-6, rel=1e-9)
    assert by_part["Motor cont"] == pytest.approx(47.5e-6, rel=1e-9)
    assert by_part["MIL-HDBK-2"] == pytest.approx(22e-6 * 0.6, rel=1e-9)


@pytest.mark.parametrize("rows,line,column,words", FMECA_CASES)
def test_fmeca_errors(tmp_path, capsys, rows, line, column, words):
    path = write(tmp_path / "f.csv", HEADER + rows)
    with pytest.raises(InputError) as err:
        load_catalog(path, "quad_electric")
    assert (err.value.file, err.value.line, err.value.column) == (path, line, column)
    assert words in err.value.message
    assert main(["catalog", path]) == 2
    assert f"{path}:{line}" in capsys.readouterr().err


def test_flameout_needs_duration_and_vehicle_check(tmp_path):
    text = HEADER + row(component="engine*", sim_effect="flameout")
    path = write(tmp_path / "f.csv", text)
    with pytest.raises(InputError) as err:
        load_catalog(path, "quad_turboshaft")
    assert err.value.column == "duration_s"
    with pytest.raises(InputError, match="unknown vehicle"):
        load_catalog(path, "zeppelin")


@pytest.mark.parametrize("vehicle", sorted(INVENTORIES))
def test_default_catalogs_cover_every_effect(vehicle):
    cat = load_default_catalog(vehicle)
    have = {(m.component, m.effect) for m in cat.modes}
    for comp in INVENTORIES[vehicle]:
        for eff in ALLOWED[comp]:
            assert (comp, eff) in have, (
                f"{vehicle}: no mode for {comp.name.lower()}.{eff.name.lower()}"
            )
    assert all(m.source for m in cat.modes)
    assert (cat.criticality["Cm"] >= 0).all()


@pytest.mark.parametrize("vehicle", ["quad_electric", "quad_turboshaft"])
def test_default_trees_match_fmeca_rates(vehicle):
    cat = load_default_catalog(vehicle)
    tree = cat.fault_tree
    assert tree is not None and tree.top == "TOP"
    for ev in tree.events.values():  # each basic event is a catalog mode at the same rate
        assert ev.lambda_per_h == pytest.approx(cat.mode(ev.failure_mode_id).rate_per_h, rel=1e-12)


def test_default_electric_tree_bounds():
    cat = load_default_catalog("quad_electric")
    tree = cat.fault_tree
    # TOP >= its single-event cut sets: rotor shafts and rotor bearing fractures, battery cooling
    p = tree.probabilities()
    singles = sum(p[e] for e in p if e.startswith(("BE-RSH", "BE-BRF", "BE-BCOOL")))
    comp = top_event_comparison(cat, pd.DataFrame({"outcome": [], "abs_probability": []}))
    assert singles <= comp.loc[0, "fta_probability"] <= 1.01 * singles + 1e-6


def test_tree_links_checked(tmp_path):
    fmeca, (gates, events) = default_paths("quad_electric")
    bad = write(
        tmp_path / "e.csv", events.read_text().replace("RSH-BRK/rshaft2", "RSH-BRK/rshaft9")
    )
    with pytest.raises(InputError) as err:
        load_catalog(fmeca, "quad_electric", (gates, bad))
    assert err.value.file == bad and err.value.column == "failure_mode_id"
    text = fmeca.read_text().replace("BE-XSH-*", "BE-XSHAFT-*")
    with pytest.raises(InputError) as err:
        load_catalog(write(tmp_path / "f.csv", text), "quad_electric", (gates, events))
    assert err.value.column == "fta_basic_event_id"


def test_static_vs_dynamic_tables(tmp_path):
    text = (
        HEADER
        + row(failure_mode_id="NT", alpha="1", beta="0.8", component="motor1")
        + row(
            failure_mode_id="SB",
            item_id="RS",
            component="rshaft1",
            sim_effect="shaft_break",
            severity_class="I",
            beta="1",
        )
    )
    cat = load_catalog(write(tmp_path / "f.csv", text), "quad_electric")
    branches = pd.DataFrame(
        {
            "fault_path": [
                [],
                ["motor1.no_torque@10"],
                ["motor1.no_torque@20"],
                ["motor1.no_torque@20", "rshaft1.shaft_break@30"],
                ["rshaft1.shaft_break@5"],
            ],
            "abs_probability": [0.9, 0.06, 0.02, 0.001, 0.01],
            "outcome": ["none", "major", "minor", "catastrophic", "catastrophic"],
            "depth": [0, 1, 1, 2, 1],
            "is_leaf": [True, True, False, True, True],
        }
    )
    table = mode_outcomes(cat, branches).set_index("mode_id")
    assert table.loc["NT", "beta"] == 0.8 and table.loc["NT", "beta_outcome"] == "major"
    assert table.loc["NT", "measured_beta"] == pytest.approx(0.06 / 0.08)
    assert table.loc["NT", "frac_minor"] == pytest.approx(0.02 / 0.08)
    assert table.loc["SB", "frac_catastrophic"] == 1.0 and table.loc["SB", "mass"] == pytest.approx(
        0.01
    )
    fmeca, fta = default_paths("quad_electric")
    full = load_catalog(fmeca, "quad_electric", fta)
    comp = top_event_comparison(full, branches)
    assert comp.loc[0, "det_probability"] == pytest.approx(0.011)
    assert comp.loc[0, "ratio"] == pytest.approx(0.011 / comp.loc[0, "fta_probability"])


def test_cli_json_and_parquet(tmp_path, capsys):
    _, (gates, events) = default_paths("quad_electric")
    out = tmp_path / "out"

    def fta(*more: str) -> int:
        return main(["fta", str(gates), "--events", str(events), "--mission-time", "1", "--json", *more])

    assert fta("--out", str(out)) == 0
    res = json.loads(capsys.readouterr().out)
    assert set(res) == {"top", "probability", "cut_sets", "rare_event", "mcub", "search"}
    assert res["search"]["complete"] and not res["search"]["truncated"]  # the defaults hold all
    assert res["search"]["count"] == len(res["cut_sets"])
    assert res["probability"] <= res["mcub"] <= res["rare_event"]  # coherent tree, all cut sets
    cs = pq.read_table(out / "cut_sets.parquet").to_pandas()
    assert len(cs) == len(res["cut_sets"]) and list(cs["probability"]) == sorted(
        cs["probability"], reverse=True
    )
    imp = pq.read_table(out / "importance.parquet").to_pandas()
    assert set(imp["event_id"]) == {e for c in res["cut_sets"] for e in c["events"]}
    assert sorted(p.name for p in out.iterdir()) == [
        "cut_sets.parquet",
        "importance.parquet",
    ]  # no temp files left
    assert fta("--max-order", "1") == 0
    singles = json.loads(capsys.readouterr().out)[
        "cut_sets"
    ]  # 4 rotor shafts, 4 rotor bearings, battery cooling
    assert len(singles) == 9 and all(len(c["events"]) == 1 for c in singles)
    fmeca, _ = default_paths("quad_electric")
    assert main(["catalog", str(fmeca), "--fta", str(gates), "--events", str(events)]) == 0
    assert "criticality" in capsys.readouterr().out
    assert main(["catalog", str(fmeca), "--fta", str(gates)]) == 2
    assert not math.isnan(res["probability"])


@pytest.mark.parametrize(
    "effect,component,magnitude",
    [
        ("gear_surface", "gearbox1", "1"),
        ("high_torque", "motor1", "-0.3"),
        ("low_torque", "motor1", "0.99"),
    ],
)
def test_magnitudes_at_the_edge_of_their_range_are_accepted(tmp_path, effect, component, magnitude):
    cells = row(sim_effect=effect, component=component, magnitude=magnitude)
    path = write(tmp_path / "f.csv", HEADER + cells)
    assert load_catalog(path, "quad_electric").modes[0].magnitude == float(magnitude)


def test_a_split_battery_has_a_slot_per_pack_sharing_the_battery_rate(tmp_path):
    """`battery` is the whole battery: one mode per pack at 1/n of the row's rate; `battery2` is
    one pack at the row's rate; a one-pack vehicle's `battery` is `battery1`."""
    path = tmp_path / "f.csv"
    path.write_text(HEADER
                    + row(item_id="BAT", failure_mode_id="B1", component="battery", sim_effect="cell_failure",
                          magnitude="0.5", lambda_item_per_h="8e-5")
                    + row(item_id="BAT2", failure_mode_id="B2", component="battery2", sim_effect="cooling_failure",
                          lambda_item_per_h="4e-5"))
    cat = load_catalog(path, "quad_electric", battery_packs=4)
    b1 = [m for m in cat.modes if m.mode_id.startswith("B1")]
    assert [m.mode_id for m in b1] == [f"B1/battery{k}" for k in range(1, 5)]
    assert [m.slot for m in b1] == [0, 1, 2, 3]
    assert sum(m.rate_per_h for m in b1) == pytest.approx(8e-5) and b1[0].rate_per_h == pytest.approx(2e-5)
    assert {m.rate_id for m in b1} == {"B1"}  # one uncertain rate for the battery
    (b2,) = [m for m in cat.modes if m.mode_id == "B2"]
    assert (b2.slot, b2.rate_per_h, b2.label) == (1, pytest.approx(4e-5), "battery2.cooling_failure")
    one = load_catalog(tmp_path / "f.csv", "quad_electric", battery_packs=2)
    assert [m.mode_id for m in one.modes if m.mode_id.startswith("B1")] == ["B1/battery1", "B1/battery2"]
    with pytest.raises(InputError, match="battery2"):
        load_catalog(path, "quad_electric")  # one pack: there is no battery2
    single = load_default_catalog("quad_electric")
    assert {m.label.split(".")[0] for m in single.modes if m.component == Component.BATTERY} == {"battery1"}
    assert single.fault_tree is not None
    split = load_default_catalog("quad_electric", battery_packs=2)
    assert split.fault_tree is None  # the shipped tree's battery event is the whole battery's loss
    bat = [m for m in split.modes if m.component == Component.BATTERY]
    assert sum(m.rate_per_h for m in bat) == pytest.approx(
        sum(m.rate_per_h for m in single.modes if m.component == Component.BATTERY))


def test_a_fault_spec_names_the_pack():
    from fault_catalog.vehicles import inventory
    from sim_jax.faults import parse_fault_spec

    assert parse_fault_spec("battery.cell_failure@5", inventory("quad_electric")).slot == 0
    assert parse_fault_spec("battery3.cell_failure@5", inventory("quad_electric", 4)).slot == 2
    with pytest.raises(ValueError, match="needs a 1-based index"):
        parse_fault_spec("battery.cell_failure@5", inventory("quad_electric", 4))
    with pytest.raises(ValueError, match="has 4 battery slot"):
        parse_fault_spec("battery5.cell_failure@5", inventory("quad_electric", 4))
    with pytest.raises(KeyError, match="no battery"):
        inventory("quad_turboshaft", 2)
