"""Malformed fault-tree inputs: each gives an InputError naming file, line and column, and
exit code 2 from the CLI with the message on stderr."""

import pytest

from fault_catalog.cli import main
from fault_catalog.errors import InputError
from fault_catalog.fta_csv import load_fta_csv
from fault_catalog.mef import load_mef
from tests.fta_helpers import write

HEAD_G = "gate_id,label,type,k,inputs,is_top\n"
HEAD_E = "event_id,label,model,probability,lambda_per_h,failure_mode_id,source\n"
OK_E = HEAD_E + "a,,fixed,0.1,,,x\nb,,fixed,0.2,,,x\n"

CSV_CASES = [  # (gates, events, line, column, words in the message)
    (HEAD_G + "top,,AND,,a;b,true\ntop,,OR,,a,\n", OK_E, 3, "", "defined twice"),
    (HEAD_G + "top,,AND,,a;zz,true\n", OK_E, 2, "inputs", "'zz' is not defined"),
    (
        HEAD_G + "top,,AND,,a;g,true\ng,,OR,,h;b,\nh,,OR,,g,\n",
        OK_E,
        3,
        "inputs",
        "cycle through g -> h -> g",
    ),
    (
        HEAD_G + "top,,AND,,a;g,\ng,,OR,,top;b,\n",
        OK_E,
        2,
        "inputs",
        "cycle through top -> g -> top",
    ),
    (HEAD_G + "top,,ATLEAST,3,a;b,true\n", OK_E, 2, "k", "not within 1..2"),
    (HEAD_G + "top,,ATLEAST,,a;b,true\n", OK_E, 2, "k", "is empty"),
    (HEAD_G + "top,,AND,2,a;b,true\n", OK_E, 2, "k", "only for ATLEAST"),
    (HEAD_G + "top,,MAYBE,,a;b,true\n", OK_E, 2, "type", "unknown gate type"),
    (HEAD_G + "top,,NOT,,a;b,true\n", OK_E, 2, "inputs", "exactly 1 input"),
    (HEAD_G + "top,,AND,,a;b,true\ng,,OR,,a;b,true\n", OK_E, 3, "is_top", "more than one top"),
    (HEAD_G + "top,,AND,,a;b,perhaps\n", OK_E, 2, "is_top", "not a boolean"),
    (HEAD_G + "top,,AND,,,true\n", OK_E, 2, "inputs", "is empty"),
    (
        HEAD_G + "top,,AND,,a;b,true\n",
        HEAD_E + "a,,fixed,1.5,,,x\nb,,fixed,0.2,,,x\n",
        2,
        "probability",
        "outside",
    ),
    (
        HEAD_G + "top,,AND,,a;b,true\n",
        HEAD_E + "a,,fixed,0.1,,,x\nb,,exponential,,-1,,x\n",
        3,
        "lambda_per_h",
        "outside",
    ),
    (
        HEAD_G + "top,,AND,,a;b,true\n",
        HEAD_E + "a,,weibull,0.1,,,x\nb,,fixed,0.2,,,x\n",
        2,
        "model",
        "unknown model",
    ),
    (
        HEAD_G + "top,,AND,,a;b,true\n",
        HEAD_E + "a,,fixed,abc,,,x\nb,,fixed,0.2,,,x\n",
        2,
        "probability",
        "not a number",
    ),
    (
        HEAD_G + "top,,AND,,a;b,true\n",
        HEAD_E + "a,,fixed,0.1,,,x\nb,,fixed,0.2,,x\n",
        3,
        "",
        "cells",
    ),
    ("gate_id,label,type,inputs,is_top\ntop,,AND,a;b,true\n", OK_E, 1, "k", "missing column"),
    (HEAD_G.replace("label", "lable"), OK_E, 1, "label", "missing column"),
]


@pytest.mark.parametrize("gates,events,line,column,words", CSV_CASES)
def test_csv_errors(tmp_path, capsys, gates, events, line, column, words):
    g, e = write(tmp_path / "gates.csv", gates), write(tmp_path / "events.csv", events)
    with pytest.raises(InputError) as err:
        load_fta_csv(g, e)
    assert (err.value.line, err.value.column) == (line, column)
    assert words in err.value.message
    assert err.value.file in (g, e)
    assert main(["fta", g, "--events", e]) == 2
    stderr = capsys.readouterr().err
    assert f"{err.value.file}:{line}" in stderr and words in stderr


def test_house_event_errors(tmp_path):
    g = write(tmp_path / "g.csv", HEAD_G + "top,,AND,,a;h,true\n")
    e = write(tmp_path / "e.csv", OK_E)
    h = write(tmp_path / "h.csv", "event_id,state\nh,maybe\n")
    with pytest.raises(InputError) as err:
        load_fta_csv(g, e, h)
    assert (err.value.file, err.value.line, err.value.column) == (h, 2, "state")


def test_exponential_needs_mission_time(tmp_path, capsys):
    g = write(tmp_path / "g.csv", HEAD_G + "top,,OR,,a,true\n")
    e = write(tmp_path / "e.csv", HEAD_E + "a,,exponential,,1e-3,,x\n")
    assert main(["fta", g, "--events", e]) == 2
    assert "mission time" in capsys.readouterr().err
    assert main(["fta", g, "--events", e, "--mission-time", "2", "--json"]) == 0


def test_unknown_top_and_missing_file(tmp_path, capsys):
    g = write(tmp_path / "g.csv", HEAD_G + "top,,OR,,a,true\n")
    e = write(tmp_path / "e.csv", OK_E)
    assert main(["fta", g, "--events", e, "--top", "nope"]) == 2
    assert main(["fta", str(tmp_path / "none.csv"), "--events", e]) == 2
    assert "cannot open" in capsys.readouterr().err


MEF_CASES = [  # (xml, line, column, words)
    (
        '<opsa-mef>\n<define-gate name="t">\n<or><basic-event name="a"/>\n</define-gate>\n</opsa-mef>',
        4,
        "",
        "malformed XML",
    ),
    (
        '<opsa-mef>\n<define-gate name="t">\n<imply><basic-event name="a"/><basic-event name="a"/></imply>\n</define-gate>\n'
        '<define-basic-event name="a"><float value="0.1"/></define-basic-event>\n</opsa-mef>',
        3,
        "imply",
        "not supported",
    ),
    (
        '<opsa-mef>\n<define-gate name="t">\n<or><basic-event name="a"/></or>\n</define-gate>\n'
        '<define-basic-event name="a">\n<float value="2"/></define-basic-event>\n</opsa-mef>',
        6,
        "value",
        "not in [0, 1]",
    ),
    (
        '<opsa-mef>\n<define-gate name="t">\n<atleast min="x"><basic-event name="a"/></atleast>\n</define-gate>\n</opsa-mef>',
        3,
        "min",
        "integer min",
    ),
    (
        '<opsa-mef>\n<define-gate name="t">\n<or><basic-event name="a"/><gate name="q"/></or>\n</define-gate>\n'
        '<define-basic-event name="a"><float value="0.1"/></define-basic-event>\n</opsa-mef>',
        3,
        "or",
        "'q' is not defined",
    ),
    (
        '<opsa-mef>\n<define-gate name="t">\n<or><basic-event name="a"/></or>\n</define-gate>\n'
        '<define-basic-event name="a">\n<parameter name="nope"/></define-basic-event>\n</opsa-mef>',
        6,
        "name",
        "not defined",
    ),
    ("<model>\n</model>", 1, "model", "expected <opsa-mef>"),
    (
        '<?xml version="1.0"?>\n<opsa-mef>\n<define-fault-tree name="x">\n'
        '<define-gate name="G1">\n<and>\n<gate name="G2"/>\n<basic-event name="a"/>\n</and>\n'
        '</define-gate>\n<define-gate name="G2">\n<or>\n<gate name="G1"/>\n</or>\n'
        '</define-gate>\n</define-fault-tree>\n'
        '<define-basic-event name="a"><float value="0.1"/></define-basic-event>\n</opsa-mef>',
        5,
        "and",
        "cycle through G1 -> G2 -> G1",
    ),
    (  # far beyond expat's first buffer: the line is still the element's own
        '<opsa-mef>\n<define-gate name="t">\n<or><basic-event name="e0"/></or>\n</define-gate>\n'
        + "".join(
            f'<define-basic-event name="e{i}">\n<float value="0.1"/>\n</define-basic-event>\n'
            for i in range(3000)
        )
        + '<define-basic-event name="bad">\n<float value="1.5"/>\n</define-basic-event>\n'
        "</opsa-mef>",
        4 + 3 * 3000 + 2,
        "value",
        "not in [0, 1]",
    ),
]


@pytest.mark.parametrize("xml,line,column,words", MEF_CASES)
def test_mef_errors(tmp_path, capsys, xml, line, column, words):
    path = write(tmp_path / "m.xml", xml)
    with pytest.raises(InputError) as err:
        load_mef([path])
    assert (err.value.file, err.value.line, err.value.column) == (path, line, column)
    assert words in err.value.message
    assert main(["fta", path]) == 2
    assert words in capsys.readouterr().err
