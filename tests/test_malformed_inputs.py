"""Malformed inputs of every kind through the command line: each ends in exit code 2 and a
message naming the file (and line where there is one), never in a traceback."""

from __future__ import annotations

from pathlib import Path

import pytest

from uam_det import cli as det_cli
from det.study import load_study
from fault_catalog import cli as fc_cli
from tests.test_catalog import HEADER, row
from tests.test_fta_errors import HEAD_G, OK_E

STUDY = (Path(__file__).resolve().parent / "data" / "tiny_study.toml").read_text()
GATES = HEAD_G + "top,,AND,,a;h,true\n"
HOUSE = "event_id,state\nh,true\n"
MEF = (
    '<?xml version="1.0" encoding="UTF-8"?>\n<opsa-mef>\n<define-gate name="t">\n'
    '<or><basic-event name="a"/></or>\n</define-gate>\n'
    '<define-basic-event name="a"><float value="0.1"/></define-basic-event>\n</opsa-mef>\n'
)


def _files(tmp_path: Path) -> dict[str, Path]:
    files = {
        "fmeca": (tmp_path / "fmeca.csv", HEADER + row()),
        "gates": (tmp_path / "gates.csv", GATES),
        "events": (tmp_path / "events.csv", OK_E),
        "house": (tmp_path / "house.csv", HOUSE),
        "mef": (tmp_path / "model.xml", MEF),
        "study": (tmp_path / "study.toml", STUDY),
    }
    for path, text in files.values():
        path.write_text(text, encoding="utf-8")
    return {k: p for k, (p, _) in files.items()}


def _cli(kind: str, f: dict[str, Path]) -> int:
    """Run the command that reads the file of this kind."""
    if kind == "fmeca":
        return fc_cli.main(["catalog", str(f["fmeca"])])
    if kind == "mef":
        return fc_cli.main(["fta", str(f["mef"])])
    if kind == "study":
        return det_cli.main(["run", str(f["study"]), "--out", str(f["study"].parent / "out")])
    args = ["fta", str(f["gates"]), "--events", str(f["events"]), "--house", str(f["house"])]
    return fc_cli.main(args)


KINDS = ("fmeca", "gates", "events", "house", "mef", "study")
ENCODINGS = {  # name -> (bytes of the file from its text, words in the message)
    "utf-16": (lambda t: t.encode("utf-16"), "UTF-16"),
    "utf-16-le without BOM": (lambda t: t.encode("utf-16-le"), "UTF-16"),
    "utf-32": (lambda t: t.encode("utf-32"), "UTF-32"),
    "latin-1": (lambda t: ("\u00e9" + t).encode("latin-1"), "not UTF-8"),
    "binary": (lambda t: b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR" + bytes(range(256)), "binary"),
}


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("encoding", ENCODINGS)
def test_only_utf8_is_read(tmp_path, capsys, det_cli_env, kind, encoding):
    f = _files(tmp_path)
    to_bytes, words = ENCODINGS[encoding]
    f[kind].write_bytes(to_bytes(f[kind].read_text(encoding="utf-8")))
    assert _cli(kind, f) == 2
    err = capsys.readouterr().err
    assert str(f[kind]) in err and words in err and "save it as UTF-8" in err, err
    assert "Traceback" not in err


@pytest.mark.parametrize("kind", KINDS)
def test_utf8_with_or_without_bom_is_read(tmp_path, capsys, kind):
    f = _files(tmp_path)
    if kind == "study":
        plain = load_study(f["study"])
        f["study"].write_bytes(b"\xef\xbb\xbf" + f["study"].read_bytes())
        assert load_study(f["study"]).study == plain.study
        return
    assert _cli(kind, f) == 0
    plain = capsys.readouterr().out
    f[kind].write_bytes(b"\xef\xbb\xbf" + f[kind].read_bytes())
    assert _cli(kind, f) == 0
    assert capsys.readouterr().out == plain


def test_bad_byte_is_placed_by_line_and_column(tmp_path, capsys):
    f = _files(tmp_path)
    f["gates"].write_bytes(GATES.encode() + b"g2,caf\xe9,OR,,a,\n")
    assert _cli("gates", f) == 2
    assert f"{f['gates']}:3: is not UTF-8 text (byte 0xe9 at column 7)" in capsys.readouterr().err


@pytest.mark.parametrize(
    "fmeca,words",
    [
        ((HEADER + row(sim_effect="low_torque", magnitude="7")).encode(), "outside (0, 1)"),
        ((HEADER + row(lambda_item_per_h="inf")).encode(), "'inf' is not a finite number"),
        ((HEADER + row()).encode("utf-16"), "UTF-16"),
    ],
)
def test_det_run_refuses_a_bad_catalog_of_its_study(tmp_path, capsys, det_cli_env, fmeca, words):
    (tmp_path / "fmeca.csv").write_bytes(fmeca)
    study = tmp_path / "study.toml"
    study.write_text(STUDY.replace('catalog = "default"', 'fmeca = "fmeca.csv"'))
    assert det_cli.main(["run", str(study), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert str(tmp_path / "fmeca.csv") in err and words in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()  # refused before anything is written
