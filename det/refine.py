"""Where the fault-time grid matters: the discretisation bound, and which windows to split.

A depth-d branch is one planned child of its parent: mode m in window [a, b), flown with its
fault at the window's onset, and its outcome class k stands for the whole window although the
class may change inside it. For one parent and one mode, order its children by window; two of
them are *neighbours* when their windows touch (b of one = a of the other). A child is
*flagged* when a neighbour ends in another class: a class boundary then lies between the two
onsets, inside the two windows. With P_c the child's probability per flight (all its window),
the discretisation bound of class k over the children considered is

    B_k = sum of P_c over flagged children c with k in K_c,
    K_c = {class of c} + {class of each neighbour of c that differs from it}

Placing the fault anywhere else in its window moves at most P_c into or out of a class of K_c,
so as long as the class changes only between neighbouring onsets and only between the classes
found there, |P_k(exact onsets) - P_k(grid)| <= B_k. A class change that no onset sees (a
narrower band than a window, or a band inside a window whose neighbours agree with it) escapes
the bound: it is a bound on the grid we have, not a proof.

Adaptive refinement (``[branching] refine``) splits the flagged children in three
(det.tree.split_child: the middle third keeps the onset flown, so a class once seen stays in the
grid) until B_k <= refine_tolerance * P_k for every class k and every probe is flown, or no
flagged child may be split again (``refine_max_splits`` splits of one parent window). Each split
of the windows next to one class boundary leaves a third of their mass flagged, so a depth
converges in about log3(B_k / (tol P_k)) rounds.

Probes (``[branching] refine_probe``, on by default) look inside the windows whose neighbours
agree. A child of the planned grid (never split) whose probability is above refine_tolerance x
P_k of a class k more severe than its own is split once, so two more onsets inside it are flown:
alone it could hide more than the tolerance of k. A piece that disagrees is flagged and
refinement goes on from there. Probes look for worse outcomes only, the error that flatters a
vehicle; a class not found at all (P_k = 0) has every window of a less severe class probed.
The hexa_vrpm study showed why: its rotor-6 loss is critical at the one onset of its 680 s
descent and at both neighbours, and catastrophic over 250 s of that descent.
"""

from __future__ import annotations

import math

import numpy as np

from det.outcomes import SEVERE_ORDER, Outcome

N_CLASSES = len(Outcome)


def grid_bound(
    parent: np.ndarray,
    mode: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    outcome: np.ndarray,
    mass: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """(B_k per Outcome code (N_CLASSES,), flagged (N,) bool) of N children (module docstring):
    their parent ids, mode indices, windows [a, b) [s], Outcome codes and probabilities per
    flight."""
    order = np.lexsort((a, mode, parent))
    o = outcome[order]
    touch = (parent[order][1:] == parent[order][:-1]) & (mode[order][1:] == mode[order][:-1])
    touch &= b[order][:-1] == a[order][1:]
    differ = touch & (o[1:] != o[:-1])
    left, right = order[:-1][differ], order[1:][differ]
    member = np.zeros((len(order), N_CLASSES), dtype=bool)  # k in K_c
    for c, other in ((left, right), (right, left)):
        member[c, outcome[c]] = True
        member[c, outcome[other]] = True
    bound = np.array([math.fsum(mass[member[:, k]].tolist()) for k in range(N_CLASSES)])
    return bound, member.any(axis=1)


def probed(
    outcome: np.ndarray, mass: np.ndarray, splits: np.ndarray, class_mass: np.ndarray, tolerance: float
) -> np.ndarray:
    """(N,) bool: which of N children a probe splits (module docstring), from their Outcome
    codes, probabilities per flight and splits so far, and the class probabilities (per
    Outcome code) they are measured against."""
    severe = np.array([int(o) for o in SEVERE_ORDER])
    worse = severe[None, :] > outcome[:, None]  # (N, classes) k more severe than the child's
    limit = np.where(worse, tolerance * class_mass[severe][None, :], np.inf).min(axis=1)
    return (splits == 0) & np.isin(outcome, severe) & (mass > limit)


def converged(bound: np.ndarray, class_mass: np.ndarray, tolerance: float) -> bool:
    """True when B_k <= tolerance * P_k for every class (both per Outcome code)."""
    return bool(np.all(bound <= tolerance * class_mass))
