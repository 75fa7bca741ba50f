"""Contractions whose result for a branch does not depend on the batch it is flown in.

Under ``vmap`` a product of a per-branch array with a shared one (gain schedule, trims, mixer,
drivetrain inertias) becomes one matrix product over the whole batch, whose CPU kernel picks its
blocking, and so the order of the sums, from the batch size: a branch's float bits then followed
the number of branches flying with it (measured 2026-12-15: 16 vs 32 pool slots changed six
metrics of the same branches). Written as a multiply and a sum over one axis, each branch's sum
runs in the same order whatever the batch: 8-, 16- and 32-slot programs now give the same bits
(det.ray_backend relies on it). Programs of 64, 128, 256 and 512 slots, and two-device
programs, still differ from each other in the last bits (after two steps of the compiled scan;
one step compiled alone is identical at 16 and 64 slots): XLA's code for the loop, not these
contractions.
"""
from __future__ import annotations

import jax.numpy as jnp


def matvec(a, x):
    """(..., n) @ (n,) -> (...): a @ x as a multiply and a sum over the last axis."""
    return jnp.sum(a * x, axis=-1)

