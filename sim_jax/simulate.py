"""Batched simulation: ``lax.scan`` over time of a step batched over branches, one compiled program.

``run_chunks`` flies B branches for up to a static number of chunks of steps, saving each
branch's state before its S requested times (for the DET's children), and returns early once a
given number of them has ended, so that the caller can refill their slots; ``record_batch``
also returns outputs decimated to one sample every `every` steps (nested scan, so recording
costs one sample per `every` steps). The step is batched with the branch axis last, in memory
and inside the program (``sim_jax.batch_last``): DESIGN.md 10 measured that struct-of-arrays
layout 1.7x faster than batch-first on a toy of the same shape; ``vmap(in_axes=-1)`` had it only
at the program's edges, and keeping it inside made the pool's program 1.2-1.3x faster again
(bench/README.md).

Parameters shared by the batch may have per-row leaves (sampled parameters, hybrid DET):
``rows`` holds them with a leading branch axis and the static ``row_leaves`` names their
positions in ``jax.tree.leaves(p)``; each branch flies ``p`` with its own values there. With no
rows (the default) the program is the one without them.
"""
from __future__ import annotations

from functools import cache, partial

import jax
import jax.numpy as jnp

from sim_jax import packing
from sim_jax.batch_last import batch_last
from sim_jax.faults import FaultSet
from sim_jax.vehicle import VehicleConfig, VehicleParams, VehicleState, step


def with_rows(p: VehicleParams, row_leaves: tuple[int, ...], rows) -> VehicleParams:
    """p with its leaves at positions row_leaves replaced by one branch's rows."""
    leaves, tdef = jax.tree.flatten(p)
    for i, r in zip(row_leaves, rows):
        leaves[i] = r
    return jax.tree.unflatten(tdef, leaves)


def _last(tree):
    """Every leaf's leading branch axis moved last (the batched step's layout)."""
    return jax.tree.map(lambda a: jnp.moveaxis(a, 0, -1), tree)


def _first(tree):
    """Every leaf's trailing branch axis moved back to the front (the callers' layout)."""
    return jax.tree.map(lambda a: jnp.moveaxis(a, -1, 0), tree)


def _due(cfg: VehicleConfig, chunk: int, s: VehicleState, save_t, ptr):
    """One branch before a chunk: (its next save's index in the window, whether that save time
    falls inside the chunk). An ended branch saves nothing more (no child starts after its
    end), whenever its call returns."""
    n_save = save_t.shape[0]
    idx = jnp.minimum(ptr, n_save - 1)
    return idx, (ptr < n_save) & ~s.done & (save_t[idx] < s.t + chunk * cfg.dt - 0.25 * cfg.dt)


def _save(cfg: VehicleConfig, chunk: int, s: VehicleState, save_t, saved, ptr):
    """One branch before a chunk: its state saved for the next save time falling inside the
    chunk, if any (called twice: up to two per chunk), so that a child restarted from it reaches
    its fault onset within the chunk with nothing skipped."""
    idx, hit = _due(cfg, chunk, s, save_t, ptr)
    saved = jax.tree.map(lambda sv, a: sv.at[idx].set(jnp.where(hit, a, sv[idx])), saved, s)
    return saved, ptr + hit.astype(jnp.int32)


@cache
def batched_step(cfg: VehicleConfig, row_leaves: tuple[int, ...] = ()):
    """step for a batch with the branch axis last: (p, states, faults, rows) -> (states,
    outputs), p shared but for its row_leaves (sim_jax.batch_last); one per configuration, so
    that the pool's and the recording's programs trace the vehicle's step once."""
    return batch_last(lambda p, s, f, rows: step(cfg, with_rows(p, row_leaves, rows), s, f),
                      (False, True, True, True))


def _chunk(cfg: VehicleConfig, chunk: int, row_leaves, p: VehicleParams, s0: VehicleState, f: FaultSet,
           save_t, saved, ptr, rows):
    """The batch (branch axis last) over one chunk of steps, its saves taken before it."""
    save = jax.vmap(partial(_save, cfg, chunk), in_axes=-1, out_axes=-1)
    due = jax.vmap(lambda s, st, pt: _due(cfg, chunk, s, st, pt)[1], in_axes=-1)(s0, save_t, ptr)

    def both(sv, pt):
        return save(s0, save_t, *save(s0, save_t, sv, pt))

    # a branch of the whole batch, not of each row: most chunks save nothing, and the saves'
    # scatters into every state leaf cost ~5 % of a chunk's steps (bench/README.md, eighth pass)
    saved, ptr = jax.lax.cond(jnp.any(due), both, lambda sv, pt: (sv, pt), saved, ptr)
    flown = batched_step(cfg, row_leaves)
    s, _ = jax.lax.scan(lambda s, _: (flown(p, s, f, rows)[0], None), s0, None, length=chunk)
    return s, saved, ptr


@partial(jax.jit, static_argnums=(0, 1, 2, 3), static_argnames=("row_leaves",))
def run_chunks(cfg: VehicleConfig, n_chunks: int, chunk: int, axis: str | None, p: VehicleParams,
               s0: VehicleState, f: FaultSet, save_t, saved, ptr, t_end, stop, rows=(),
               row_leaves: tuple[int, ...] = ()):
    """Leaves of s0, f, save_t (B, S), saved (B, S, ...), ptr (B,) and rows carry a leading
    branch axis; p is shared but for its row_leaves. Flies up to n_chunks chunks, fewer once
    ``stop`` () more branches have ended (absorbed, or at t_end () [s]) than had at the call's
    start; counted over every shard of the mesh axis ``axis`` when the call is split across
    devices (None: one device), or once a branch has fewer than two of its S saves left (the
    caller passes a window of each branch's next save times). Returns (states, saved, ptr)."""
    def ended(s):
        n = jnp.sum((s.done | (s.t >= t_end)).astype(jnp.int32))
        return n if axis is None else jax.lax.psum(n, axis)

    s0, f, save_t, saved, ptr, rows = _last((s0, f, save_t, saved, ptr, tuple(rows)))
    base = ended(s0)

    def fullest(ptr):
        n = jnp.max(ptr)
        return n if axis is None else jax.lax.pmax(n, axis)

    room = save_t.shape[0] - 2  # (S, B) here: a chunk takes up to two saves

    def more(carry):
        i, s, _, pt = carry
        go = (i < n_chunks) & (ended(s) - base < stop)
        return go if room < 0 else go & (fullest(pt) <= room)  # return before a save is missed

    def chunk_of(carry):
        i, s, sv, pt = carry
        return (i + 1, *_chunk(cfg, chunk, row_leaves, p, s, f, save_t, sv, pt, rows))

    _, s, saved, ptr = jax.lax.while_loop(more, chunk_of, (jnp.int32(0), s0, saved, ptr))
    return _first((s, saved, ptr))


@partial(jax.jit, static_argnums=(0, 1, 2, 3, 4, 5), static_argnames=("row_leaves",))
def run_packed(cfg: VehicleConfig, n_chunks: int, chunk: int, axis: str | None, pk_s: packing.Packing,
               pk_f: packing.Packing, p: VehicleParams, s0: tuple, f: tuple, save_t, saved: tuple, ptr, t_end,
               stop, rows=(), row_leaves: tuple[int, ...] = ()):
    """run_chunks with the states packed (sim_jax.packing): s0 (B, ...) and saved (B, S, ...) as
    pk_s's matrices, f as pk_f's; returns (states, saved, ptr), the first two packed. What a pool
    call sends and receives: two or three arrays per tree, not one per leaf."""
    s, saved, ptr = run_chunks(cfg, n_chunks, chunk, axis, p, packing.unpack(pk_s, s0, jnp),
                               packing.unpack(pk_f, f, jnp), save_t, packing.unpack(pk_s, saved, jnp), ptr,
                               t_end, stop, rows, row_leaves=row_leaves)
    return packing.pack(pk_s, s, 1, jnp), packing.pack(pk_s, saved, 2, jnp), ptr


@partial(jax.jit, static_argnums=(0, 1, 2), static_argnames=("row_leaves",))
def record_batch(cfg: VehicleConfig, n_records: int, every: int, p: VehicleParams, s0: VehicleState, f: FaultSet,
                 rows=(), row_leaves: tuple[int, ...] = ()):
    """(final states, (states, outputs) with leaves (B, n_records, ...)) sampled every `every`
    steps; leaves of s0, f and rows carry a leading branch axis; rows and row_leaves as in
    run_chunks."""
    s0, f, rows = _last((s0, f, tuple(rows)))
    flown = batched_step(cfg, row_leaves)

    def outer(s, _):
        s2, outs = jax.lax.scan(lambda c, _: flown(p, c, f, rows), s, None, length=every)
        return s2, (s2, jax.tree.map(lambda a: a[-1], outs))

    s, (states, outs) = jax.lax.scan(outer, s0, None, length=n_records)
    return _first((s, (states, outs)))  # leaves (n_records, ..., B) -> (B, n_records, ...)
