"""`det run` with the fake simulator in place of the JAX one, as a program of its own, so that
tests can kill it (``python -m tests.fake_det STUDY.toml --out DIR [--resume]``).

Every simulator call sleeps ``FAKE_DET_DELAY_S`` seconds (default 0.01) so that a run lasts
long enough to be killed in the middle of its batches.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

from tests.fake_sim import FakeSim


class SlowFakeSim(FakeSim):
    """The fake simulator, built like det.runner.JaxSimulator, taking a while per call."""

    def __init__(self, *args, **kwargs):
        super().__init__()
        self.delay_s = float(os.environ.get("FAKE_DET_DELAY_S", "0.01"))

    def run(self, *args, **kwargs):
        time.sleep(self.delay_s)
        return super().run(*args, **kwargs)


class ReportingFakeSim(FakeSim):
    """A Ray actor's fake simulator (tests/test_ray_backend.py), importable by the workers:
    reports its live rows ended, then takes ``delay_s`` [s] (slots: unused). While the file
    ``flags/arm`` exists, a call writes ``flags/<its pid>`` as it starts flying."""

    def __init__(self, delay_s: float, flags: Path, slots: int):
        super().__init__()
        self.delay_s, self.flags = delay_s, flags

    def run(self, states, t0, faults, save_times, record=None, on_progress=None):
        if on_progress is not None:
            on_progress(int((t0 < self.horizon_s).sum()))
        if (self.flags / "arm").exists():
            (self.flags / str(os.getpid())).touch()
        time.sleep(self.delay_s)
        return super().run(states, t0, faults, save_times, record)


def prebuilt(sim, slots: int):
    """A Ray actor's simulator shipped from the test process, built once (slots: unused)."""
    return sim


def main(argv: list[str]) -> int:
    import det.runner
    from uam_det import cli

    det.runner.JaxSimulator = SlowFakeSim
    return cli.main(["run", *argv, "--no-report"])


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
