"""A generated fault tree of CEA9601-like size (thousands of gates and basic events), with its
exact top-event probability computed independently of the BDD.

The top is an OR of modules (AND of 3 trains, 2-out-of-4 trains, or AND of 8 trains); a train
is an OR of two events, an AND of two events and, in every other train, one of four shared
support events. Given the support events' states every other event occurs once in the tree, so
each gate's inputs are independent and the probability follows gate by gate; summing over the
16 support states gives the exact answer. Minimal cut sets run from order 2 to order 16,
so the cut-set list of the default ``det fta`` is bounded while the probability is exact.
"""

from __future__ import annotations

import itertools
import math

from fault_catalog.tree import BasicEvent, FaultTree, Gate, build_tree

SHARED = 4
KINDS = (("AND", 3, None), ("ATLEAST", 4, 2), ("AND", 8, None))


def _p(i: int) -> float:
    """Deterministic event probabilities spread over 1e-4 .. 1e-2."""
    return 10.0 ** (-2.0 - 2.0 * ((i * 7919) % 1000) / 1000.0)


def generated_tree(modules: int = 300) -> FaultTree:
    """The tree with ``modules`` modules (300: 4801 gates, 6004 basic events)."""
    gates: list[Gate] = []
    probs: dict[str, float] = {f"s{j}": 1e-3 * (j + 1) for j in range(SHARED)}
    counter = itertools.count()

    def event() -> str:
        name = f"e{next(counter)}"
        probs[name] = _p(len(probs))
        return name

    tops = []
    for m in range(modules):
        kind, n_trains, k = KINDS[m % len(KINDS)]
        trains = []
        for t in range(n_trains):
            name = f"m{m}t{t}"
            pair = (f"{name}a", f"{name}b")
            gates.append(Gate(pair[0], "OR", (event(), event())))
            gates.append(Gate(pair[1], "AND", (event(), event())))
            shared = (f"s{(m + t) % SHARED}",) if t % 2 else ()
            gates.append(Gate(name, "OR", pair + shared))
            trains.append(name)
        gates.append(Gate(f"m{m}", kind, tuple(trains), k))
        tops.append(f"m{m}")
    gates.append(Gate("top", "OR", tuple(tops)))
    events = [BasicEvent(e, "fixed", probability=q) for e, q in probs.items()]
    return build_tree(gates, events, {}, top="top")


def _gate_probability(kind: str, k: int | None, ps: list[float]) -> float:
    if kind == "AND":
        return math.prod(ps)
    if kind == "OR":
        return 1.0 - math.prod(1.0 - q for q in ps)
    dist = [1.0] + [0.0] * len(ps)  # ATLEAST: distribution of the number of inputs true
    for q in ps:
        dist = [dist[0] * (1 - q)] + [
            dist[i] * (1 - q) + dist[i - 1] * q for i in range(1, len(dist))
        ]
    return math.fsum(dist[k:])


def exact_probability(tree: FaultTree) -> float:
    """P(top) by conditioning on the shared events (see the module docstring)."""
    shared = [f"s{j}" for j in range(SHARED)]
    p = tree.probabilities()
    total = []
    for states in itertools.product((False, True), repeat=SHARED):
        given = dict(p, **{s: float(on) for s, on in zip(shared, states)})
        weight = math.prod(p[s] if on else 1 - p[s] for s, on in zip(shared, states))
        memo: dict[str, float] = {}
        for gid in tree.gates:  # each gate is defined after its inputs
            g = tree.gates[gid]
            inputs = [memo[i] if i in memo else given[i] for i in g.inputs]
            memo[gid] = _gate_probability(g.type, g.k, inputs)
        total.append(weight * memo["top"])
    return math.fsum(total)
