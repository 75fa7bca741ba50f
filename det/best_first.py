"""Best-first branching to a resolution (``[branching] resolve_to = P``, per flight).

A cutoff plan flies every branch whose probability per flight passes ``probability_cutoff``
and drops the rest; how much it leaves unresolved is known only afterwards. Here the engine
(det.engine) flies the nominal flight and every single fault as before (the single-failure
rule and the time grid need all of depth 1; refinement, when on, converges it), then keeps the
unflown children of everything flown in a queue, most probable first, and flies them in
batches from their parents' saved states until

    unresolved = queued + pruned + truncated + errored <= P

(queued: planned children not flown; pruned: children below the cutoff, which is now only a
floor that keeps the queue finite; truncated: further faults below branches at ``max_depth``;
errored: branches whose numerics diverged). Flying a queued child removes its probability from
the queue and adds back only its own children's and further faults', a factor of the fault
probability smaller, so the unresolved mass falls round by round. A child is never more
probable than its parent, so past depth 1 the branches flown are the most probable of the tree:
no plan that flies depth 1 whole leaves less unresolved mass with as many branches.

Each round takes just enough of the queue's head to bring it under what the rest of the
unresolved mass leaves of P, but at least the compiled pool's slots (a smaller call leaves
slots idle) and at most ``batch_size``. It stops early at ``max_branches`` flown or at
``resolve_budget_s`` of wall time; with the queue empty and the pruned, truncated and errored
mass above P, the target is out of reach (a lower cutoff or a deeper limit would be needed).
Where those alone pass P before the queue is empty, it flies on all the same: each round
still lowers the unresolved mass. The manifest says why it stopped and what was left.
Ties are broken by branch id, so a resumed study takes the same rounds and replays them.
"""

from __future__ import annotations

import heapq
import math
from typing import Any

import numpy as np

REACHED = "resolve_to reached"
UNREACHABLE = "queue empty: pruned, truncated and errored mass exceed resolve_to"
MAX_BRANCHES = "max_branches reached"
BUDGET = "resolve_budget_s reached"


class Queue:
    """Unflown children, most probable per flight first (then lowest branch id), each with
    its start-state leaves (rows of the parent batch's saved states)."""

    def __init__(self) -> None:
        self._heap: list[tuple[float, int, Any, tuple[np.ndarray, ...]]] = []

    def __len__(self) -> int:
        return len(self._heap)

    def push(self, nodes: list, leaves: list[np.ndarray]) -> None:
        """Queue ``nodes`` (det.engine.Node) with their start-state leaves (row i: node i)."""
        for i, nd in enumerate(nodes):
            heapq.heappush(self._heap, (-nd.abs_probability, nd.branch_id, nd, tuple(x[i] for x in leaves)))

    def mass(self) -> float:
        """Probability per flight of the queued children."""
        return math.fsum(-e[0] for e in self._heap)

    def take(self, room: float, n_min: int, n_max: int) -> tuple[list, list[np.ndarray]]:
        """The head of the queue: the fewest children (at least n_min, at most n_max) after
        which the queue holds at most ``room``, and their start-state leaves stacked."""
        left, out = self.mass(), []
        while self._heap and len(out) < n_max and (len(out) < n_min or left > room):
            entry = heapq.heappop(self._heap)
            left += entry[0]
            out.append(entry)
        nodes = [e[2] for e in out]
        leaves = [np.stack(rows) for rows in zip(*(e[3] for e in out))] if out else []
        return nodes, leaves

    def nodes(self) -> list:
        """The queued children, most probable first."""
        return [e[2] for e in sorted(self._heap)]


def stop_reason(queued: float, others: float, resolve_to: float, flown: int, max_branches: int,
                elapsed_s: float, budget_s: float | None) -> str | None:
    """Why best-first stops before the next round (None: it goes on). ``queued``: the queue's
    mass, ``others``: pruned + truncated + errored mass so far, both per flight."""
    if queued + others <= resolve_to:
        return REACHED
    if queued == 0.0:  # and the rest is above the target: only a lower cutoff or a deeper limit helps
        return UNREACHABLE
    if flown >= max_branches:
        return MAX_BRANCHES
    if budget_s is not None and elapsed_s >= budget_s:
        return BUDGET
    return None
