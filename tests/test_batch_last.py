"""sim_jax.batch_last: a function batched with the branch axis last gives jax.vmap's results
(every primitive rule against vmap on small functions; the vehicle step against vmap over a
faulted hover), keeps the branch axis innermost inside the program, and gives a branch the same
bits whatever the slot it flies in (det.ray_backend relies on that, and on the same bits in pools
of any multiple of det.runner.LANES slots: tests/test_runner.py flies that with the pool's own
programs)."""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from det.runner import LANES
from sim_jax import vehicle
from sim_jax.batch_last import batch_last
from sim_jax.faults import fault_set, parse_fault_spec, stack

B = LANES  # slots: every program the runner compiles has a multiple of them per device
RNG = np.random.default_rng(7)
SHARED = jnp.asarray(RNG.normal(size=(3, 3)), jnp.float32)  # a parameter shared by the batch
TABLE = jnp.asarray(RNG.normal(size=9), jnp.float32)


def _cases():
    """Per-branch functions of a (3,) vector x and a scalar k, each covering some primitives."""
    def rot(x, k):  # dot_general: shared matrix times per-branch vector, per-branch outer products
        m = jnp.outer(x, x) + SHARED
        return SHARED @ x, m @ x, x @ m, m @ m, jnp.einsum("ij,jk->ik", SHARED, m)

    def shapes(x, k):  # broadcast, reshape, transpose, slice, pad, concatenate, stack, squeeze
        a = jnp.broadcast_to(x[:, None], (3, 4)) * jnp.arange(4.0)
        return (a.reshape(2, 6).T, a[1:, ::2], jnp.pad(x, (1, 2)), jnp.concatenate([x, SHARED[0]]),
                jnp.stack([x[0], k, 2.0]), jnp.cross(x, SHARED[1]), a[None][0])

    def reductions(x, k):
        return (jnp.sum(x), jnp.max(x), jnp.min(x), jnp.prod(x), jnp.argmax(x), jnp.any(x > k),
                jnp.all(x < 2.0), jnp.cumsum(x), jnp.linalg.norm(x))

    def elementwise(x, k):
        return (jnp.where(x > 0, x, k), jnp.clip(x, -k, k), x ** 3, jnp.sqrt(jnp.abs(x)) * k,
                jnp.sin(x) + jnp.cos(k), jnp.exp(-x * x), (x * 4).astype(jnp.int32), jnp.arctan2(x, k),
                jnp.isfinite(x / k))

    def indexing(x, k):  # per-branch indices: dynamic slices and gathers (vmap's own rule)
        i = jnp.clip((jnp.abs(k) * 4).astype(jnp.int32), 0, 7)
        return (TABLE[i], jax.lax.dynamic_slice(TABLE, (i,), (2,)), x[jnp.argmin(x)], x.at[1].set(k),
                jax.lax.dynamic_slice(x, (1,), (2,)), x.at[i % 3].add(1.0))

    def calls(x, k):  # jit-wrapped calls are inlined; a loop goes to vmap
        inner = jax.jit(lambda v: v * 2.0 + k)
        n = jax.lax.while_loop(lambda c: c[0] < 3.0 + k, lambda c: (c[0] + 1.0, c[1] * 1.5), (0.0, x))
        return inner(x), n[1], jax.lax.fori_loop(0, 3, lambda j, v: v + j, x)

    return [rot, shapes, reductions, elementwise, indexing, calls]


@pytest.mark.parametrize("fun", _cases(), ids=lambda f: f.__name__)
def test_each_rule_gives_vmaps_result(fun):
    x = jnp.asarray(RNG.normal(size=(3, B)), jnp.float32)
    k = jnp.asarray(RNG.uniform(0.2, 1.5, size=B), jnp.float32)
    want = jax.jit(jax.vmap(fun, in_axes=-1, out_axes=-1))(x, k)
    got = jax.jit(batch_last(fun, (True, True)))(x, k)
    assert jax.tree.structure(got) == jax.tree.structure(want)
    for g, w in zip(jax.tree.leaves(got), jax.tree.leaves(want)):
        assert g.shape == w.shape and g.dtype == w.dtype
        np.testing.assert_allclose(np.asarray(g, np.float64), np.asarray(w, np.float64), rtol=2e-6, atol=1e-6)


def test_unbatched_arguments_are_shared_and_unbatched_results_get_the_axis():
    fun = batch_last(lambda m, x: (m @ x, m.sum()), (False, True))
    x = jnp.asarray(RNG.normal(size=(3, B)), jnp.float32)
    mx, total = fun(SHARED, x)
    np.testing.assert_allclose(mx, np.asarray(SHARED) @ np.asarray(x), rtol=1e-6)
    assert total.shape == (B,) and np.allclose(total, float(SHARED.sum()))


def test_the_branch_axis_stays_innermost_inside_the_program():
    """vmap's program holds its per-rotor arrays as (B, n); batch_last's as (n, B)."""
    fun = lambda x, k: jnp.sum(jnp.outer(x, x) * k + SHARED, axis=0) * TABLE[:3]  # noqa: E731
    x, k = jnp.ones((3, 64), jnp.float32), jnp.ones(64, jnp.float32)
    text = {name: jax.jit(f).lower(x, k).as_text() for name, f in
            (("vmap", jax.vmap(fun, in_axes=-1, out_axes=-1)), ("last", batch_last(fun, (True, True))))}
    assert "tensor<64x3x3xf32>" in text["vmap"] or "tensor<64x3xf32>" in text["vmap"]
    assert "tensor<64x3" not in text["last"] and "tensor<3x3x64xf32>" in text["last"]


def _faulted_hover(sim, b):
    specs = ["motor1.no_torque@0.5", "rshaft3.shaft_break@0.4", "", "motor2.low_torque@1.0",
             "motor3.short_circuit_1@0.2", "battery.cell_failure@1.1", "motor4.high_torque@0.3", ""]
    s0 = jax.tree.map(lambda a: np.broadcast_to(np.asarray(a)[..., None], np.shape(a) + (b,)).copy(),
                      sim.initial_state())
    faults = stack([fault_set([parse_fault_spec(x)] if x else [], sim.cfg.n_fault_slots) for x in specs * (b // 8)])
    return s0, jax.tree.map(lambda a: np.moveaxis(np.asarray(a), 0, -1).copy(), faults)


def _flown(sim, batched, b, n=30):
    s0, f = _faulted_hover(sim, b)
    run = jax.jit(lambda p, s, ff: jax.lax.scan(lambda c, _: (batched(p, c, ff)[0], None), s, None, length=n)[0])
    return [np.asarray(a) for a in jax.tree.leaves(run(sim.params, s0, f))]


def test_the_vehicle_step_flies_as_under_vmap_and_with_the_same_bits_in_any_slot(hover_sim):
    """3 s of a hover with a motor, shaft, battery or drive fault in most branches, the same
    branches four times over: each copy flies vmap's flight, and every copy the same bits
    whatever its slot. (The same bits in pools of another size, with the runner's programs:
    tests/test_runner.py, test_a_pool_drains_into_a_smaller_one_with_the_same_flights.)"""
    def step(p, s, f):
        return vehicle.step(hover_sim.cfg, p, s, f)

    by_vmap = _flown(hover_sim, jax.vmap(step, in_axes=(None, -1, -1), out_axes=-1), B)
    wider = _flown(hover_sim, batch_last(step, (False, True, True)), 4 * B)
    for g, w in zip(wider, by_vmap):
        copies = np.split(g, 4, axis=-1)
        if g.dtype.kind == "f":
            np.testing.assert_allclose(copies[0], w, rtol=1e-4, atol=1e-5)
        else:
            np.testing.assert_array_equal(copies[0], w)
        for c in copies[1:]:
            np.testing.assert_array_equal(c, copies[0])
    assert not np.array_equal(wider[0], _faulted_hover(hover_sim, 4 * B)[0].mech.body.pos)  # it flew


def test_a_batch_needs_one_size_and_a_flag_per_argument():
    x = jnp.ones((3, B), jnp.float32)
    with pytest.raises(ValueError, match="one trailing batch axis size"):
        batch_last(lambda a, b: a + b[0], (True, True))(x, jnp.ones(B + 1))
    with pytest.raises(ValueError, match="got \\[\\]"):
        batch_last(lambda a: a, (False,))(x)
    with pytest.raises(TypeError, match="2 arguments for 1"):
        batch_last(lambda a, b: a, (True,))(x, x)


def test_one_branch_is_traced_once_for_every_batch_size_but_an_outer_trace_is_not_kept():
    calls = []

    def fun(x, k):
        calls.append(1)
        return jnp.sin(x) * k

    f = batch_last(fun, (True, True))
    for b in (B, 2 * B, B):
        x, k = RNG.normal(size=(3, b)).astype(np.float32), RNG.normal(size=b).astype(np.float32)
        np.testing.assert_allclose(f(x, k), np.sin(x) * k, rtol=1e-6, atol=1e-7)
    assert len(calls) == 1  # the pool's and the recording's programs share the vehicle's trace
    f(np.ones((2, B), np.float32), np.ones(B, np.float32))
    assert len(calls) == 2  # another branch shape is another trace

    # a function closing over a value of an enclosing trace is traced afresh every time
    outer = jax.jit(lambda c, x: batch_last(lambda y: y * c, (True,))(x))
    np.testing.assert_allclose(outer(2.0, np.ones((3, B), np.float32)), 2.0)
    np.testing.assert_allclose(outer(3.0, np.ones((3, B), np.float32)), 3.0)
