"""Study files: parsing, defaults, path resolution, clear errors, and write-back round trip."""

import math
from pathlib import Path

import pytest

from det.study import StudyError, dump_study, load_study, parse_study, select_modes
from fault_catalog.modes import FaultMode
from sim_jax.faults import Component as C
from sim_jax.faults import Effect as E

ROOT = Path(__file__).resolve().parent.parent
TINY = ROOT / "tests" / "data" / "tiny_study.toml"
HEAD = '[study]\nname = "s"\n[vehicle]\nname = "quad_electric"\n[mission]\nname = "ndarc"\n'


def test_tiny_study_values_and_defaults():
    s = load_study(TINY)
    assert (s.study.name, s.study.seed, s.vehicle.name, s.mission.name) == (
        "tiny",
        7,
        "quad_electric",
        "ndarc",
    )
    assert (s.branching.intervals, s.branching.phase_intervals, s.branching.max_depth) == (
        2,
        {"cruise": 4},
        2,
    )
    assert s.branching.onset_fraction == 0.5 and s.run.batch_size == 64
    assert s.outcomes.crash_attitude == pytest.approx(math.radians(60))
    assert s.faults.catalog == "default" and s.faults.fmeca is None


def test_flagship_study_loads():
    s = load_study(ROOT / "studies" / "quad_electric.toml")
    assert (
        s.vehicle.name,
        s.mission.name,
        s.branching.max_depth,
        s.run.batch_size,
        s.run.slots,
        s.run.devices,
        s.run.dt,
    ) == ("quad_electric", "ndarc", 2, 8192, "auto", 2, 0.1)


def test_paths_resolve_against_the_study_file(tmp_path):
    (tmp_path / "cat").mkdir()
    (tmp_path / "cat" / "f.csv").write_text("x\n")
    (tmp_path / "t.csv").write_text("x\n")
    p = tmp_path / "s.toml"
    p.write_text(HEAD + '[faults]\nfmeca = "cat/f.csv"\nfta = ["t.csv"]\n[run]\nout_dir = "out"\n')
    s = load_study(p)
    assert s.faults.fmeca == tmp_path / "cat" / "f.csv" and s.faults.catalog is None
    assert s.faults.fta == (tmp_path / "t.csv",) and s.run.out_dir == tmp_path / "out"


def test_round_trip_of_the_resolved_study(tmp_path):
    (tmp_path / "f.csv").write_text("x\n")
    p = tmp_path / "s.toml"
    p.write_text(
        HEAD.replace('"ndarc"', '"hover:30"') + 'wind = "5@270"\n[faults]\nfmeca = "f.csv"\n'
        'include = ["motor*", "RS-1"]\nexclude = ["motor4.*"]\n[branching]\nintervals = 3\n'
        "probability_cutoff = 1e-14\n[branching.phase_intervals]\nhover = 6\n"
        '[outcomes]\ncritical_attitude_deg = 25\nreserve_min = 0.15\n[run]\nout_dir = "o"\nrecord_worst = 0\n'
    )
    s = load_study(p)
    text = dump_study(s)
    assert parse_study(text, p) == s
    assert dump_study(parse_study(text, p)) == text
    assert s.outcomes.critical_attitude == pytest.approx(math.radians(25))


MALFORMED = [  # (text, key, line, words in the message)
    (HEAD + "[branching]\nintervals = \n", "branching.intervals", 8, "not valid TOML"),
    (HEAD + "[branching]\nintervals = 3\nmax_dept = 2\n", "branching.max_dept", 9, "unknown key"),
    (HEAD + "[branching]\nintervals = 0\n", "branching.intervals", 8, "out of range"),
    (HEAD + '[branching]\nintervals = "3"\n', "branching.intervals", 8, "expected an integer"),
    (
        HEAD + "[branching.phase_intervals]\ncruise = 2.5\n",
        "branching.phase_intervals.cruise",
        8,
        "expected an integer",
    ),
    (HEAD + "[brnaching]\nintervals = 3\n", "brnaching", 7, "unknown section"),
    (
        HEAD.replace('"ndarc"', '"ndarc:leg3"'),
        "mission.name",
        6,
        "ndarc | ndarc:leg2 | hover:SECONDS",
    ),
    (HEAD + '[faults]\nfmeca = "missing.csv"\n', "faults.fmeca", 8, "No such file or directory"),
    (HEAD + '[faults]\ncatalog = "big"\n', "faults.catalog", 8, "default"),
    (
        HEAD + "[outcomes]\nrotor_speed_floor = 0.95\n",
        "outcomes.critical_rotor_speed_ratio",
        7,
        "rotor_speed_floor",
    ),
    (
        HEAD.replace('[vehicle]\nname = "quad_electric"\n', "[vehicle]\n"),
        "vehicle",
        3,
        "missing required key 'name'",
    ),
    (HEAD.replace('[mission]\nname = "ndarc"\n', ""), "mission", None, "missing required section"),
    (HEAD + "[run]\nbatch_size = true\n", "run.batch_size", 8, "expected an integer"),
    (HEAD + '[run]\nslots = "lots"\n', "run.slots", 8, 'expected an integer, got \'lots\' (or "auto")'),
    (HEAD + "[run]\nslots = 4\n", "run.slots", 8, "4 is out of range [8, 65536]"),
]


@pytest.mark.parametrize("text,key,line,words", MALFORMED)
def test_malformed_files_name_file_line_and_key(tmp_path, text, key, line, words):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(StudyError) as e:
        load_study(p)
    msg = str(e.value)
    assert (e.value.key, e.value.line) == (key, line)
    assert str(p) in msg and f"[{key}]" in msg and words in msg
    if line:
        assert f"bad.toml:{line}:" in msg


def test_unreadable_file_is_a_study_error(tmp_path):
    with pytest.raises(StudyError, match="cannot open"):
        load_study(tmp_path / "nope.toml")


def test_select_modes_by_id_and_label_patterns():
    modes = [FaultMode(f"EM-{i}", C.MOTOR, i, E.NO_TORQUE, 1e-5) for i in range(4)]
    modes.append(FaultMode("RS-1", C.RSHAFT, 0, E.SHAFT_BREAK, 1e-6))
    s = parse_study(
        HEAD + '[faults]\ninclude = ["motor*", "RS-1"]\nexclude = ["motor4.*", "EM-0"]\n', "x.toml"
    )
    assert [m.mode_id for m in select_modes(modes, s.faults)] == ["EM-1", "EM-2", "RS-1"]


def test_every_key_is_documented():
    from det.study import _KEYS

    doc = (ROOT / "docs" / "study_format.md").read_text()
    for section, keys in _KEYS.items():
        assert f"## `[{section}]`" in doc
        for key in keys:
            assert f"| `{key}` |" in doc, f"{section}.{key}"


def test_slots_are_auto_unless_set(tmp_path):
    """``[run] slots`` defaults to "auto" (det.pool_size), takes a count, and round-trips."""
    p = tmp_path / "s.toml"
    p.write_text(HEAD)
    assert load_study(p).run.slots == "auto"
    for value, parsed in (('"auto"', "auto"), ("768", 768)):
        p.write_text(HEAD + f"[run]\nslots = {value}\n")
        s = load_study(p)
        assert s.run.slots == parsed
        p.write_text(dump_study(s))
        assert load_study(p).run.slots == parsed
