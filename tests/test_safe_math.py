"""Finite gradients where the flight sits at a singular point of sqrt: the sensitivities by
reverse mode differentiate through these (sim_jax.safe_math)."""

import jax
import jax.numpy as jnp
import numpy as np

from sim_jax import atmosphere, safe_math
from sim_jax import electric_drive as ed
from sim_jax import faults as F
from sim_jax.faults import Component, Effect, FaultEvent


def test_sqrt_and_norm_are_jnps_with_a_zero_gradient_at_zero():
    x = jnp.asarray(np.r_[0.0, np.logspace(-30, 30, 61)], jnp.float32)
    assert np.array_equal(safe_math.sqrt(x), jnp.sqrt(x))
    v = jnp.asarray(np.random.default_rng(0).normal(size=(50, 3)), jnp.float32)
    # the same operations (multiply, sum, sqrt): the same bits once compiled, as in the step
    assert np.array_equal(jax.jit(safe_math.norm)(v), jax.jit(lambda v: jnp.linalg.norm(v, axis=-1))(v))
    assert float(jax.grad(safe_math.sqrt)(0.0)) == 0.0
    assert float(jax.grad(safe_math.sqrt)(4.0)) == 0.25
    np.testing.assert_array_equal(jax.grad(safe_math.norm)(jnp.zeros(3)), np.zeros(3))
    assert np.isnan(np.asarray(jax.grad(lambda v: jnp.linalg.norm(v))(jnp.zeros(3)))).all()  # what it replaces


def test_no_gust_and_unused_fault_events_have_finite_time_gradients():
    calm = jax.tree.map(jnp.asarray, atmosphere.calm_wind())
    g = jax.jacobian(lambda t: atmosphere.gust(calm, t))(jnp.float32(12.0))
    assert np.all(np.isfinite(g)) and np.all(np.asarray(atmosphere.gust(calm, 12.0)) == 0.0)
    p = ed.drive_params(83.0e3, 125.0e3)
    f = F.FaultSet(*(jnp.asarray(a) for a in F.fault_set(
        [FaultEvent(Component.MOTOR, 1, Effect.TORQUE_RIPPLE, 5.0, 0.2)], 3)))  # two events unused
    torque = lambda t: ed.fault_torque(p, f, 4, t)[0]
    assert np.all(np.isfinite(jax.jacobian(torque)(jnp.float32(3.0))))
    dq = np.asarray(jax.jacobian(torque)(jnp.float32(7.3)))
    assert np.all(np.isfinite(dq)) and dq[1] != 0.0 and np.all(dq[[0, 2, 3]] == 0.0)
