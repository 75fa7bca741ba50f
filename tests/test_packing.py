"""sim_jax.packing: a tree of per-branch leaves as one matrix per dtype, the same bits back.

The pool's calls send and receive packed states (det.runner); a packing that mixed up two
leaves' columns, dropped an empty leaf or rounded an integer would change every branch."""
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from sim_jax import packing
from sim_jax.faults import fault_set, stack


class Inner(NamedTuple):
    seg: np.ndarray
    q: np.ndarray


class State(NamedTuple):
    pos: np.ndarray
    inner: Inner
    t: np.ndarray
    done: np.ndarray
    hazard: np.ndarray


def _branch() -> State:
    return State(np.zeros((2, 3), np.float32), Inner(np.int32(0), np.zeros(4, np.float32)), np.float32(0),
                 np.bool_(False), np.zeros(0, np.float32))


def _batch(b: int, lead: tuple = ()) -> State:
    rng = np.random.default_rng(0)
    shape = lead + (b,)
    return State(rng.standard_normal(shape + (2, 3)).astype(np.float32),
                 Inner(rng.integers(-2**31, 2**31 - 1, shape, dtype=np.int32),
                       rng.standard_normal(shape + (4,)).astype(np.float32)),
                 rng.standard_normal(shape).astype(np.float32), rng.random(shape) < 0.5,
                 np.zeros(shape + (0,), np.float32))


def test_a_tree_packs_into_one_matrix_per_dtype_and_back_bit_for_bit():
    pk = packing.packing(_branch())
    assert pk.dtypes == ("float32", "int32", "bool")
    tree = _batch(5)
    m = packing.pack(pk, tree)
    assert [a.shape for a in m] == [(5, 6 + 4 + 1), (5, 1), (5, 1)]
    for a, b in zip(jax.tree.leaves(packing.unpack(pk, m)), jax.tree.leaves(tree)):
        assert a.dtype == b.dtype and a.shape == b.shape
        np.testing.assert_array_equal(a, b)


def test_saves_pack_with_two_batch_axes_and_inside_a_program():
    pk = packing.packing(_branch())
    tree = jax.tree.map(lambda a: np.moveaxis(a, 0, 1), _batch(3, (4,)))  # (B=3, S=4, ...)
    m = packing.pack(pk, tree, lead=2)
    assert m[0].shape == (3, 4, 11)
    traced = jax.jit(lambda m: packing.pack(pk, packing.unpack(pk, m, jnp), 2, jnp))(m)
    for a, b in zip(traced, m):
        np.testing.assert_array_equal(np.asarray(a), b)


def test_a_field_is_a_view_the_host_can_write():
    pk = packing.packing(_branch())
    m = packing.pack(pk, _batch(6))
    packing.field(pk, m, "done")[:] = True
    packing.field(pk, m, "inner.seg")[2] = 7
    back = packing.unpack(pk, m)
    assert back.done.all() and back.inner.seg[2] == 7
    np.testing.assert_array_equal(packing.field(pk, m, "pos"), back.pos)


def test_fault_sets_pack_as_their_int_and_float_fields():
    one = fault_set([], 3)
    pk = packing.packing(one)
    faults = stack([one] * 4)
    m = packing.pack(pk, faults)
    assert sorted(pk.dtypes) == ["float32", "int32"]
    assert sum(a.shape[1] for a in m) == 3 * len(faults)
    for a, b in zip(jax.tree.leaves(packing.unpack(pk, m)), jax.tree.leaves(faults)):
        np.testing.assert_array_equal(a, b)
