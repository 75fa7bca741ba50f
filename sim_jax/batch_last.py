"""Batching with the branch axis last, inside the program as well as at its edges.

``jax.vmap`` moves the batch axis of most intermediate arrays to the front: its rule for an
elementwise operation between a batched and an unbatched operand (a state times a parameter)
puts the batch first, so inside a vmapped step nearly every array is (B, n) in row-major
order, with the few rotors or vector components innermost. XLA's CPU loops then reduce over the
rotors, slice a component or broadcast a per-branch scalar with strided, scalar code; the
branch-last layout that ``in_axes=-1`` gives holds only at the program's edges. Here the
function is traced once for one branch and its jaxpr replayed with a trailing batch axis on
every batched value, so every array is (..., B) and the branches are the contiguous, vectorised
axis of every loop: the struct-of-arrays layout DESIGN.md 10 measured 1.7x faster on a toy.
On the vehicle step (256 slots over two host devices) the pool's program ran 1.2-1.3x faster
than under vmap and compiled 1-2 s sooner (bench/README.md).

Each primitive keeps its per-branch meaning: elementwise ones get their operands broadcast to
the trailing axis; shape, slicing, reduction and concatenation ones keep their axis numbers and
gain the trailing axis; a small dot_general becomes a product and a sum; anything else (gather,
scatter, dynamic slices with per-branch indices, loops) is handed to ``jax.vmap`` for that one
primitive, with its result moved to the trailing axis. The results are those of ``jax.vmap``
to float rounding (a reduction may add in another order).

Primitives are bound directly, as the jaxpr has them, so under ``jax.shard_map`` the program
needs ``check_vma=False``: a per-branch value split over the devices and a shared parameter meet
in one primitive without the ``pcast`` that jax.numpy would insert.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax
from jax.extend import core

ELEMENTWISE = frozenset("""
    add sub mul div rem pow max min atan2 nextafter and or xor not neg sign floor ceil round
    is_finite exp exp2 log log1p expm1 tanh logistic sin cos tan asin acos atan sinh cosh asinh
    acosh atanh sqrt rsqrt cbrt abs square integer_pow eq ne lt le gt ge select_n clamp
    convert_element_type erf erfc erf_inv lgamma digamma copy copy_p shift_left
    shift_right_logical shift_right_arithmetic population_count reduce_precision imag real conj
""".split())
"""Primitives applied element by element (operands of one shape, or rank-0 ones broadcast)."""

SAME_AXES = frozenset("""
    reduce_sum reduce_max reduce_min reduce_prod reduce_and reduce_or reduce_xor argmax argmin
    squeeze cumsum cumprod cummax cummin cumlogsumexp
""".split())
"""Primitives of one batched operand whose axis numbers keep their meaning with a trailing axis."""

INLINE = frozenset(("jit", "pjit", "closed_call", "core_call", "custom_jvp_call", "custom_vjp_call",
                    "remat", "checkpoint"))
"""Call primitives: their inner jaxpr is replayed in place."""


def batch_last(fun: Callable, batched: Sequence[bool]) -> Callable:
    """fun(*args) for a batch: each leaf of an argument flagged in `batched` has a trailing
    batch axis (the others are shared by the batch); every leaf of the result gets one. fun is
    traced once per argument signature (one branch's shapes): programs of other batch sizes
    (the pool's and the recording's) replay the same jaxpr."""
    traced: dict = {}  # (tree, one branch's shapes and dtypes) -> (closed jaxpr, result shape)

    def batched_fun(*args):
        if len(args) != len(batched):
            raise TypeError(f"batch_last: {len(args)} arguments for {len(batched)} batched flags")
        leaves, tree = jax.tree.flatten(args)
        flags = [f for a, f in zip(args, batched) for _ in jax.tree.leaves(a)]
        sizes = {np.shape(x)[-1] for x, f in zip(leaves, flags) if f}
        if len(sizes) != 1:
            raise ValueError("batch_last: the batched leaves need one trailing batch axis size, "
                             f"got {sorted(sizes)}")
        size = sizes.pop()
        one = [jax.ShapeDtypeStruct(np.shape(x)[:-1] if f else np.shape(x), x.dtype)
               for x, f in zip(leaves, flags)]
        key = (tree, tuple((x.shape, x.dtype) for x in one))
        if key not in traced:
            closed = jax.make_jaxpr(lambda *ls: fun(*jax.tree.unflatten(tree, ls)), return_shape=True)(*one)
            if any(isinstance(c, jax.core.Tracer) for c in closed[0].consts):
                return _apply(closed, leaves, flags, size)  # closes over an outer trace: not kept
            traced[key] = closed
        return _apply(traced[key], leaves, flags, size)

    return batched_fun


def _apply(closed, leaves, flags, size: int):
    """The traced (jaxpr, result shape) of one branch replayed on the batch's leaves."""
    jaxpr, shape = closed
    outs = _replay(jaxpr.jaxpr, jaxpr.consts, leaves, flags, size)
    outs = [x if f else _with_axis(x, size) for x, f in outs]
    return jax.tree.unflatten(jax.tree.structure(shape), outs)


def _with_axis(x, size: int):
    """An unbatched value broadcast along a new trailing batch axis of `size`."""
    return lax.broadcast_in_dim(x, (*x.shape, size), tuple(range(x.ndim)))


def _to_shape(x, batched: bool, shape: tuple, size: int):
    """x broadcast to shape + (size,): an elementwise operand (of that shape, or rank 0)."""
    if batched and x.ndim - 1 == len(shape):
        return x
    if batched:  # a per-branch scalar against arrays
        return lax.broadcast_in_dim(x, (*shape, size), (len(shape),))
    return lax.broadcast_in_dim(x, (*shape, size), tuple(range(x.ndim)) if x.ndim else ())


def _replay(jaxpr: core.Jaxpr, consts, args, flags, size: int) -> list[tuple[Any, bool]]:
    """jaxpr evaluated on args (batched where flagged): its outputs as (value, batched)."""
    env: dict = {}

    def read(v):
        return (np.asarray(v.val, v.aval.dtype), False) if isinstance(v, core.Literal) else env[v]

    for v, c in zip(jaxpr.constvars, consts):
        env[v] = (c, False)
    for v, a, f in zip(jaxpr.invars, args, flags):
        env[v] = (a, f)
    for eqn in jaxpr.eqns:
        ins = [read(v) for v in eqn.invars]
        vals, bs = [x for x, _ in ins], [b for _, b in ins]
        prim = eqn.primitive
        if prim.name in INLINE:
            inner = eqn.params.get("jaxpr") or eqn.params.get("call_jaxpr")
            closed = inner if hasattr(inner, "consts") else core.ClosedJaxpr(inner, ())
            outs = _replay(closed.jaxpr, closed.consts, vals, bs, size)
        elif not any(bs):
            res = prim.bind(*vals, **eqn.params)
            outs = [(r, False) for r in (res if prim.multiple_results else [res])]
        else:
            res = _rule(eqn, vals, bs, size)
            outs = [(r, True) for r in (res if prim.multiple_results else [res])]
        for v, o in zip(eqn.outvars, outs):
            if not isinstance(v, core.DropVar):
                env[v] = o
    return [read(v) for v in jaxpr.outvars]


def _rule(eqn, vals, bs, size: int):
    """One primitive with at least one batched operand; the result has a trailing batch axis."""
    name, params = eqn.primitive.name, eqn.params
    if name in ELEMENTWISE:
        shape = tuple(eqn.outvars[0].aval.shape)
        return eqn.primitive.bind(*(_to_shape(x, b, shape, size) for x, b in zip(vals, bs)), **params)
    if name in SAME_AXES:
        return eqn.primitive.bind(vals[0], **params)
    if name in ("concatenate", "stack"):
        return eqn.primitive.bind(*(x if b else _with_axis(x, size) for x, b in zip(vals, bs)), **params)
    x = vals[0]
    if name == "broadcast_in_dim" and len(vals) == 1:
        shape = tuple(params["shape"])
        return lax.broadcast_in_dim(x, (*shape, size), (*params["broadcast_dimensions"], len(shape)))
    if name == "reshape" and len(vals) == 1 and params.get("dimensions") is None:
        return lax.reshape(x, (*params["new_sizes"], size))
    if name == "transpose":
        return lax.transpose(x, (*params["permutation"], x.ndim - 1))
    if name == "slice":
        strides = params["strides"]
        return lax.slice(x, (*params["start_indices"], 0), (*params["limit_indices"], size),
                         None if strides is None else (*strides, 1))
    if name == "pad" and not bs[1]:
        return lax.pad(x, vals[1], (*params["padding_config"], (0, 0, 0)))
    if name == "dynamic_slice" and not any(bs[1:]):
        return lax.dynamic_slice(x, (*vals[1:], 0), (*params["slice_sizes"], size))
    if name == "dot_general":
        return _dot(eqn, vals, bs, size)
    return _by_vmap(eqn, vals, bs)


def _dot(eqn, vals, bs, size: int):
    """dot_general as a broadcast product summed over the contracting axes (the model's are 3x3
    rotations and gain rows: small enough that a loop beats a library call, and it keeps the
    batch innermost)."""
    (lc, rc), (lb, rb) = eqn.params["dimension_numbers"]
    ls, rs = (tuple(v.aval.shape) for v in eqn.invars)
    lhs, rhs = (x if b else _with_axis(x, size) for x, b in zip(vals, bs))
    lf = [d for d in range(len(ls)) if d not in lc and d not in lb]
    rf = [d for d in range(len(rs)) if d not in rc and d not in rb]
    # both as (batch dims, lhs free, rhs free, contracting, branch)
    nb, nl, nr, nc = len(lb), len(lf), len(rf), len(lc)
    out = (*(ls[d] for d in lb), *(ls[d] for d in lf), *(rs[d] for d in rf), *(ls[d] for d in lc), size)
    lt = lax.transpose(lhs, (*lb, *lf, *lc, len(ls)))
    rt = lax.transpose(rhs, (*rb, *rf, *rc, len(rs)))
    lhs = lax.broadcast_in_dim(lt, out, (*range(nb + nl), *range(nb + nl + nr, nb + nl + nr + nc + 1)))
    rhs = lax.broadcast_in_dim(rt, out, (*range(nb), *range(nb + nl, nb + nl + nr + nc + 1)))
    dtype = eqn.params.get("preferred_element_type") or eqn.outvars[0].aval.dtype
    prod = lax.convert_element_type(lhs, dtype) * lax.convert_element_type(rhs, dtype)
    return jnp.sum(prod, axis=tuple(range(nb + nl + nr, nb + nl + nr + nc))) if nc else prod


def _by_vmap(eqn, vals, bs):
    """Any other primitive through jax.vmap's own batching rule, branch axis last on both sides."""
    prim, params = eqn.primitive, eqn.params
    return jax.vmap(lambda *a: prim.bind(*a, **params), in_axes=tuple(-1 if b else None for b in bs),
                    out_axes=-1)(*vals)
