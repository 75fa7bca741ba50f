"""How many slots a call's pool flies when a study leaves ``[run] slots = "auto"`` (the default).

A pool of S slots flies a call's N rows at the kernel's rate while every slot is busy, then
drains: its last branches fly with slots idle, a tail that costs the longest branches' steps at
S slots' step cost. The batch-last kernel is fastest at 384 slots a device (bench/README.md);
a smaller pool drains a small call's tail sooner. So "auto" flies a call in the largest pool of
:data:`AUTO_SLOTS` (per device) that its rows fill :data:`AUTO_ROWS_PER_SLOT` times over, and in
the smallest where none is. Measured by ``bench/bench_slots.py`` (bench/README.md).
"""
from __future__ import annotations

AUTO_SLOTS = (64, 128, 384)  # the pools "auto" chooses from [slots per device]
AUTO_ROWS_PER_SLOT = 4  # a pool is chosen where a call's rows fill it this many times over [-]


def auto_sizes(devices: int) -> list[int]:
    """Every pool "auto" may fly on ``devices`` devices [slots], smallest first."""
    return [n * devices for n in AUTO_SLOTS]


def auto_slots(rows: int, devices: int) -> int:
    """The pool [slots] "auto" flies a call of ``rows`` rows in."""
    sizes = auto_sizes(devices)
    return max([b for b in sizes if rows >= AUTO_ROWS_PER_SLOT * b], default=sizes[0])


def least_batch(slots: int | str, devices: int) -> int:
    """The fewest rows a best-first round flies (det.best_first): the set pool's slots (a
    smaller call leaves slots idle), or with "auto" enough to fill its smallest pool
    AUTO_ROWS_PER_SLOT times over."""
    return slots if isinstance(slots, int) else AUTO_ROWS_PER_SLOT * auto_sizes(devices)[0]
