"""Square root and vector norm with a finite gradient at zero, for reverse-mode sensitivities.

``jnp.sqrt`` has an infinite derivative at 0, and ``jnp.where`` does not stop it: the cotangent
of the branch not taken is multiplied by zero, and 0 x inf is NaN. A branch resting on the pad
(zero rates, zero airspeed) or a guidance law at its target (zero distance) would make the whole
flight's gradient NaN. These give the same values as ``jnp.sqrt`` / ``jnp.linalg.norm`` for
x >= 0 (bit for bit) and a zero gradient where x = 0.
"""
from __future__ import annotations

import jax.numpy as jnp


def sqrt(x):
    """sqrt(x) for x >= 0; 0 (and a zero gradient) at x <= 0."""
    pos = x > 0.0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, x, 1.0)), 0.0)


def norm(v, axis: int = -1):
    """Euclidean norm of v over ``axis``; a zero gradient at v = 0."""
    return sqrt(jnp.sum(v * v, axis=axis))
