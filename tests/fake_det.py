"""`det run` with the fake simulator in place of the JAX one, as a program of its own, so that
tests can kill it (``python -m tests.fake_det STUDY.toml --out DIR [--resume]``).

Every simulator call sleeps ``FAKE_DET_DELAY_S`` seconds (default 0.01) so that a run lasts
long enough to be killed in the middle of its batches.
"""

from __future__ import annotations

import os
import sys
import time

from tests.fake_sim import FakeSim


class SlowFakeSim(FakeSim):
    """The fake simulator, built like det.runner.JaxSimulator, taking a while per call."""

    def __init__(self, *args, **kwargs):
        super().__init__()
        self.delay_s = float(os.environ.get("FAKE_DET_DELAY_S", "0.01"))

    def run(self, *args, **kwargs):
        time.sleep(self.delay_s)
        return super().run(*args, **kwargs)


def main(argv: list[str]) -> int:
    import det.runner
    from det import cli

    det.runner.JaxSimulator = SlowFakeSim
    return cli.main(["run", *argv, "--no-report"])


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
