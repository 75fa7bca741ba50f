"""Exact fault-tree quantification with binary decision diagrams (CUDD through ``dd.cudd``).

The tree is compiled gate by gate (inputs first) into one BDD over its basic events, declared
in depth-first order of first appearance from the top (events used together stay close).
CUDD's dynamic reordering is off by default: on the CEA9601 benchmark the static order builds
in seconds while sifting during construction ran for minutes. The top-event
probability is then a single bottom-up pass (Shannon decomposition), and the Birnbaum
importance of every event one top-down pass more (the derivative of that polynomial).

CUDD uses complement edges: a ``Function`` may be ``negated``, and then its ``low``/``high``
are those of the regular node it complements; :func:`cofactors` hides this.
"""

from __future__ import annotations

import sys

from dd import cudd
import networkx as nx

from fault_catalog.tree import FaultTree

Function = cudd.Function


def cofactors(u: Function) -> tuple[Function, Function]:
    """(u with its top variable false, u with it true)."""
    if u.negated:
        return ~u.low, ~u.high
    return u.low, u.high


def regular(u: Function) -> Function:
    """The non-complemented node of u."""
    return ~u if u.negated else u


def _atleast(bdd: cudd.BDD, xs: list[Function], k: int) -> Function:
    """At least ``k`` of ``xs`` true, by the counting recurrence f[j] |= x & f[j-1]."""
    f = [bdd.true] + [bdd.false] * k
    for x in xs:
        for j in range(k, 0, -1):
            f[j] = f[j] | (x & f[j - 1])
    return f[k]


def _gate(bdd: cudd.BDD, kind: str, xs: list[Function], k: int | None) -> Function:
    if kind in ("AND", "NAND"):
        f = bdd.true
        for x in xs:
            f = f & x
        return ~f if kind == "NAND" else f
    if kind in ("OR", "NOR"):
        f = bdd.false
        for x in xs:
            f = f | x
        return ~f if kind == "NOR" else f
    if kind == "NOT":
        return ~xs[0]
    if kind == "XOR":  # odd number of inputs true (for two inputs: exactly one)
        f = bdd.false
        for x in xs:
            f = bdd.apply("xor", f, x)
        return f
    return _atleast(bdd, xs, k)


class TreeBDD:
    """The BDD of a fault tree's top event; ``events`` in their initial variable order."""

    def __init__(self, tree: FaultTree, reorder: bool = False):
        self.tree = tree
        self.bdd = cudd.BDD()
        self.bdd.configure(reordering=reorder)
        self.events = tree.event_order()
        if self.events:
            self.bdd.declare(*self.events)
        needed = 10 * len(self.events) + 500  # the cut-set recursions go one frame per level
        if needed > sys.getrecursionlimit():
            sys.setrecursionlimit(needed)
        self.top = self._compile()
        self._order: list[Function] | None = None
        self._memo: tuple[tuple[float, ...], dict[Function, float]] | None = None

    def _compile(self) -> Function:
        tree, bdd = self.tree, self.bdd
        value: dict[str, Function] = {e: bdd.var(e) for e in self.events}
        value.update({h: bdd.true if s else bdd.false for h, s in tree.house.items()})
        graph = tree.graph()
        pending = {g: graph.in_degree(g) for g in tree.gates}  # parents still to be built
        for node in reversed(list(nx.topological_sort(graph))):
            gate = tree.gates.get(node)
            if gate is None:
                continue
            value[node] = _gate(bdd, gate.type, [value[i] for i in gate.inputs], gate.k)
            for i in gate.inputs:  # free children no other gate still needs
                if i in pending:
                    pending[i] -= 1
                    if pending[i] == 0:
                        del value[i]
        return value[tree.top]

    def level(self, u: Function) -> int:
        """Level of u's top variable; the terminals sit below every variable."""
        return len(self.events) if u.var is None else u.level

    def _nodes(self) -> list[Function]:
        """The regular nodes under the top, each after all of its descendants (post-order)."""
        if self._order is None:
            order: list[Function] = []
            seen: set[Function] = set()
            stack: list[tuple[Function, bool]] = [(regular(self.top), False)]
            while stack:
                r, children_done = stack.pop()
                if children_done:
                    order.append(r)
                elif r.var is not None and r not in seen:
                    seen.add(r)
                    stack += ((r, True), (regular(r.low), False), (regular(r.high), False))
            self._order = order
        return self._order

    def _node_probabilities(self, p: dict[str, float]) -> dict[Function, float]:
        """P(r) of every regular node, one bottom-up pass (cached for the last ``p``)."""
        key = tuple(p[e] for e in self.events)
        if self._memo is None or self._memo[0] != key:
            prob: dict[Function, float] = {}
            value = self._value
            for r in self._nodes():
                q = p[r.var]
                prob[r] = q * value(r.high, prob) + (1.0 - q) * value(r.low, prob)
            self._memo = (key, prob)
        return self._memo[1]

    def _value(self, u: Function, prob: dict[Function, float]) -> float:
        """P(u) from the regular nodes' probabilities (u may be negated or a terminal)."""
        if u.var is None:
            return 1.0 if u == self.bdd.true else 0.0
        return 1.0 - prob[~u] if u.negated else prob[u]

    def probability(self, p: dict[str, float]) -> float:
        """Exact probability that the top event occurs, given independent event probabilities."""
        return self._value(self.top, self._node_probabilities(p))

    def birnbaum(self, p: dict[str, float]) -> dict[str, float]:
        """dP(top)/dp_i for every basic event: P(top | i) - P(top | not i)."""
        top = self.top
        out = {e: 0.0 for e in self.events}
        if top.var is None:
            return out
        prob = self._node_probabilities(p)
        coef = dict.fromkeys(reversed(self._nodes()), 0.0)  # dP(top) / dP(regular node)
        coef[regular(top)] = -1.0 if top.negated else 1.0
        for r, c in coef.items():  # top-down: a node's parents are all done before it
            hi, lo = r.high, r.low
            q = p[r.var]
            out[r.var] += c * (self._value(hi, prob) - self._value(lo, prob))
            for child, w in ((hi, q), (lo, 1.0 - q)):
                if child.var is not None:
                    coef[regular(child)] += -c * w if child.negated else c * w
        return out
