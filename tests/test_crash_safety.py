"""Crash safety of `det run` (with the fake simulator): SIGKILL at any moment then --resume
gives the clean run's results; a damaged part is flown again; a folder in use is refused; a
full disk ends in a clear error and leaves the finished parts readable."""

from __future__ import annotations

import errno
import hashlib
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

import det.runner
from det import results
from uam_det import cli
from det.results import RunStore
from tests.fake_det import SlowFakeSim

ROOT = Path(__file__).resolve().parent.parent
STUDY = ROOT / "tests" / "data" / "crash_study.toml"
TABLES = ("branches.parquet", "events.parquet", "summary.parquet")


@pytest.fixture
def study(tmp_path) -> Path:
    path = tmp_path / "crash.toml"
    shutil.copy(STUDY, path)
    return path


def _argv(study: Path, out: Path, *more: str) -> list[str]:
    return [sys.executable, "-m", "tests.fake_det", str(study), "--out", str(out), *more]


def _env() -> dict[str, str]:
    return dict(os.environ, FAKE_DET_DELAY_S="0.05", PYTHONPATH=str(ROOT))


def _same_results(a: Path, b: Path) -> None:
    for name in TABLES:
        assert pq.read_table(a / name).equals(pq.read_table(b / name)), name


def _start(study: Path, out: Path) -> subprocess.Popen:
    """A fake `det run` in a process of its own, once it holds its folder (imports done)."""
    proc = subprocess.Popen(
        _argv(study, out), env=_env(), cwd=ROOT, stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    while not (out / results.LOCK_NAME).exists() and proc.poll() is None:
        time.sleep(0.01)
    return proc


def _committed(out: Path) -> int:
    ledger = out / "parts" / "ledger.json"
    return len(json.loads(ledger.read_text())["parts"]) if ledger.exists() else 0


def test_sigkill_at_random_moments_then_resume_gives_the_clean_results(tmp_path, study):
    clean = tmp_path / "clean"
    proc = _start(study, clean)
    t0 = time.perf_counter()
    assert proc.wait() == 0
    wall, total = time.perf_counter() - t0, _committed(clean)
    assert total > 20  # many batches to land in
    rng, landed = random.Random(13), []
    for i in range(3):
        out = tmp_path / f"killed{i}"
        proc = _start(study, out)
        time.sleep(rng.uniform(0.0, wall))
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        landed.append(_committed(out))
        resumed = subprocess.run(
            _argv(study, out, "--resume"), env=_env(), cwd=ROOT, capture_output=True, text=True
        )
        assert resumed.returncode == 0, resumed.stderr
        _same_results(clean, out)
    assert any(0 < n < total for n in landed), landed  # at least one kill amid the batches


def _run(study: Path, out: Path, *more: str) -> int:
    return cli.main(["run", str(study), "--out", str(out), "--no-report", *more])


@pytest.fixture
def fake(monkeypatch, det_cli_env):
    """`det run` in this process flies the fake simulator (no delay)."""
    monkeypatch.setenv("FAKE_DET_DELAY_S", "0")
    monkeypatch.setattr(det.runner, "JaxSimulator", SlowFakeSim)


def test_a_damaged_part_is_detected_and_its_batch_flown_again(tmp_path, study, fake, capsys):
    clean, out = tmp_path / "clean", tmp_path / "run"
    assert _run(study, clean) == 0 and _run(study, out) == 0
    parts = sorted((out / "parts").glob("d1_*.parquet"))
    truncated, flipped = parts[0], parts[1].with_suffix(".npz")
    truncated.write_bytes(truncated.read_bytes()[:100])
    data = bytearray(flipped.read_bytes())
    data[len(data) // 2] ^= 0xFF  # same size, one byte changed
    flipped.write_bytes(bytes(data))
    for name in TABLES:
        (out / name).unlink()
    capsys.readouterr()
    assert _run(study, out, "--resume") == 0
    err = capsys.readouterr().err
    for part in (truncated, flipped):
        assert f"{part.with_suffix('')}: truncated or corrupted" in err
    _same_results(clean, out)


def test_a_folder_in_use_is_refused(tmp_path, study, fake, capsys):
    out = tmp_path / "run"
    with RunStore(out, "another run", resume=False):
        assert _run(study, out) == 2
        assert _run(study, out, "--resume") == 2
    err = capsys.readouterr().err
    assert f"{out} is in use by another det run (pid {os.getpid()})" in err
    assert "Traceback" not in err
    assert _run(study, out) == 0  # released on exit


def test_a_full_disk_is_a_clear_error_and_keeps_the_finished_parts(
    tmp_path, study, fake, capsys, monkeypatch
):
    clean, out = tmp_path / "clean", tmp_path / "run"
    assert _run(study, clean) == 0
    real, calls = results.atomic_write, [0]

    def filling(path, write):
        calls[0] += 1
        if calls[0] > 15:  # the disk is full from the 16th file on

            def half(tmp):
                tmp.write_bytes(b"half")
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

            return real(path, half)
        return real(path, write)

    monkeypatch.setattr(results, "atomic_write", filling)
    capsys.readouterr()
    assert _run(study, out) == 1
    err = capsys.readouterr().err
    assert f"cannot write the results to {out}: No space left on device" in err
    assert "--resume" in err and "Traceback" not in err
    monkeypatch.setattr(results, "atomic_write", real)
    assert not list(out.rglob(".*.tmp"))  # no half-written file left behind
    ledger = json.loads((out / "parts" / "ledger.json").read_text())
    assert len(ledger["parts"]) >= 5
    for name, sums in ledger["parts"].items():
        for suffix, sha in sums.items():
            part = out / "parts" / f"{name}{suffix}"
            assert hashlib.sha256(part.read_bytes()).hexdigest() == sha
        assert pq.read_table(out / "parts" / f"{name}.parquet").num_rows > 0
    # the committed batches load, pass their checksums and make the resumed run the clean one
    assert _run(study, out, "--resume") == 0
    assert "corrupted" not in capsys.readouterr().err
    _same_results(clean, out)
