"""Kernel cost of a split battery: the pool program of the flagship vehicle with its battery in
1, 2 and 4 packs, timed alternately in one process (the machine drifts within the hour).

Run: ``python bench/bench_packs.py`` (a few minutes on 2 cores: three vehicles' set-up and
programs). Prints branch-steps/s per pack count and round, and the ratio to one pack.
"""
from __future__ import annotations

from det.xla_env import set_xla_flags

set_xla_flags()  # two host devices, as det run has (det.xla_env)

import sys  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_sim import time_program  # noqa: E402

from det.runner import CALL_CHUNKS, JaxSimulator  # noqa: E402

PACKS = (1, 2, 4)
ROUNDS = 3


def main() -> None:
    sims = {n: JaxSimulator("quad_electric" if n == 1 else f"quad_electric[battery_packs={float(n)!r}]",
                            "ndarc", 256, 2, dt=0.1) for n in PACKS}
    rates: dict[int, list[float]] = {n: [] for n in PACKS}
    for n, sim in sims.items():
        time_program(sim, sim.batch_size, CALL_CHUNKS)  # compiled before any round is timed
    for r in range(ROUNDS):
        for n, sim in sims.items():
            rates[n].append(time_program(sim, sim.batch_size, CALL_CHUNKS)[1])
            print(f"round {r + 1}  {n} pack(s): {rates[n][-1]:,.0f} branch-steps/s", flush=True)
    base = sorted(rates[1])[ROUNDS // 2]
    for n in PACKS:
        med = sorted(rates[n])[ROUNDS // 2]
        print(f"{n} pack(s): median {med:,.0f} branch-steps/s, {med / base:.3f} x one pack's")


if __name__ == "__main__":
    main()
