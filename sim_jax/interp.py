"""Piecewise-linear table lookup without a loop: ``jnp.interp``'s formula and end values, its
interval found by comparing x with every knot (``searchsorted(method="compare_all")``).

``jnp.interp`` searches with a ``while`` loop, one per lookup in the compiled step (the battery's
open-circuit voltage, the turboshaft's schedules); on the CPU each loop costs a few microseconds
of fixed overhead per step however few its knots. The tables here have tens of knots, for which
comparing with all of them is cheaper; the result is the same, bit for bit.
"""
from __future__ import annotations

import jax.numpy as jnp


def interp(x, xp, fp):
    """f(x) of the table (xp increasing, fp); constant beyond the ends, as jnp.interp."""
    n = xp.shape[0]
    i = jnp.clip(jnp.searchsorted(xp, x, side="right", method="compare_all"), 1, n - 1)
    df = fp[i] - fp[i - 1]
    dx = xp[i] - xp[i - 1]
    delta = x - xp[i - 1]
    f = fp[i - 1] + (delta / dx) * df
    return jnp.where(x < xp[0], fp[0], jnp.where(x > xp[-1], fp[-1], f))
