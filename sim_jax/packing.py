"""A pytree of per-branch leaves as one matrix per dtype, and back.

The pool's state crosses between host and program every call: as its ~50 leaves (and as many
saves) each crossing costs a transfer per leaf and device, and every host refill, save and
write-back a NumPy operation per leaf. Packed, a tree is two or three matrices whose last axis
holds the leaves' elements side by side (float32, int32, bool), so each crossing and each
host operation is one per dtype. Unpacking is slicing and reshaping: the numbers are the same
bits. The same functions run on NumPy arrays (host) and inside a traced program (``xp=jnp``).
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import numpy as np


class Leaf(NamedTuple):
    """Where one leaf lives in the packed matrices."""

    group: int  # index into Packing.dtypes
    start: int  # first column
    shape: tuple[int, ...]  # the leaf's shape for one branch


class Packing(NamedTuple):
    """How a tree of one branch's leaves packs (hashable: a compiled program's static)."""

    treedef: object
    dtypes: tuple[str, ...]
    leaves: tuple[Leaf, ...]
    paths: tuple[str, ...]  # dotted field names ("guid.seg"), for field()


def packing(tree) -> Packing:
    """The packing of ``tree``, a branch's leaves (no batch axis)."""
    flat, treedef = jax.tree_util.tree_flatten_with_path(tree)
    dtypes: list[str] = []
    width: list[int] = []
    leaves, paths = [], []
    for path, a in flat:
        a = np.asarray(a)
        name = str(a.dtype)
        if name not in dtypes:
            dtypes.append(name)
            width.append(0)
        g = dtypes.index(name)
        leaves.append(Leaf(g, width[g], a.shape))
        width[g] += a.size
        paths.append(".".join(str(getattr(k, "name", getattr(k, "idx", k))) for k in path))
    return Packing(treedef, tuple(dtypes), tuple(leaves), tuple(paths))


def pack(pk: Packing, tree, lead: int = 1, xp=np) -> tuple:
    """``tree``'s leaves (lead batch axes, then the branch's shape) as one matrix per dtype,
    (batch axes..., columns) each."""
    parts: list[list] = [[] for _ in pk.dtypes]
    for leaf, a in zip(pk.leaves, jax.tree.leaves(tree)):
        parts[leaf.group].append(xp.reshape(a, a.shape[:lead] + (_size(leaf),)))
    return tuple(xp.concatenate(p, axis=-1) for p in parts)


def unpack(pk: Packing, packed: tuple, xp=np):
    """The tree of ``packed`` (pack's matrices, any batch axes): views on the host."""
    return jax.tree.unflatten(pk.treedef, [_leaf(leaf, packed, xp) for leaf in pk.leaves])


def field(pk: Packing, packed: tuple, path: str, xp=np):
    """One leaf of ``packed`` by its dotted name ("t", "guid.seg"); a view on the host."""
    return _leaf(pk.leaves[pk.paths.index(path)], packed, xp)


def _leaf(leaf: Leaf, packed: tuple, xp):
    """A leaf's columns with their last axis split into its shape: on the host always a view
    (splitting one axis never needs a copy), so writes through it reach ``packed``."""
    m = packed[leaf.group]
    return xp.reshape(m[..., leaf.start : leaf.start + _size(leaf)], m.shape[:-1] + leaf.shape)


def _size(leaf: Leaf) -> int:
    return int(np.prod(leaf.shape, dtype=np.int64))
