"""Contractions whose result for a branch does not depend on the batch it is flown in.

Under ``vmap`` a product of a per-branch array with a shared one (gain schedule, trims, mixer,
drivetrain inertias) becomes one matrix product over the whole batch, whose CPU kernel picks its
blocking, and so the order of the sums, from the batch size: a branch's float bits then followed
the number of branches flying with it (measured 2026-12-15: 16 vs 32 pool slots changed six
metrics of the same branches). Written as a multiply and a sum over one axis, each branch's sum
runs in the same order whatever the batch: one-device pool programs of 16, 48, 128 and 256 slots
give the same bits (2026-12-18, 60 s hovers with faults; det.ray_backend relies on it). Programs
of 4, 8 or 12 slots fly their last slot with other bits, and two-device programs differ from
one-device ones in the last bits: XLA's code for the loop, not these contractions (the runner
compiles multiples of det.runner.LANES slots per device).
"""
from __future__ import annotations

import jax.numpy as jnp


def matvec(a, x):
    """(..., n) @ (n,) -> (...): a @ x as a multiply and a sum over the last axis."""
    return jnp.sum(a * x, axis=-1)

