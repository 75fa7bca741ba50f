"""The fault-tree model: gates, basic and house events, checked and held as a networkx DAG.

A tree is built from definitions that remember where they were read (file, line), so the
structural checks (undefined inputs, cycles, gate arity, the top event) report the place in
the input that is wrong.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import networkx as nx

from fault_catalog.errors import InputError

GATE_TYPES = ("AND", "OR", "ATLEAST", "NOT", "XOR", "NAND", "NOR")


@dataclass(frozen=True)
class Origin:
    """Where a definition was read: file, 1-based line, and the column/attribute of its inputs."""

    file: str = "<memory>"
    line: int = 0
    inputs_column: str = "inputs"

    def error(self, column: str, message: str) -> InputError:
        return InputError(self.file, self.line, column, message)


@dataclass(frozen=True)
class Gate:
    gate_id: str
    type: str  # one of GATE_TYPES
    inputs: tuple[str, ...]
    k: int | None = None  # ATLEAST threshold
    label: str = ""
    origin: Origin = field(default=Origin(), compare=False)


@dataclass(frozen=True)
class BasicEvent:
    """A basic event: fixed probability, or exponential lifetime over the mission time."""

    event_id: str
    model: str  # "fixed" | "exponential"
    probability: float | None = None  # [-], model fixed
    lambda_per_h: float | None = None  # failure rate [1/h], model exponential
    label: str = ""
    failure_mode_id: str = ""
    source: str = ""
    origin: Origin = field(default=Origin(), compare=False)

    def p(self, mission_time_h: float | None) -> float:
        """Probability of the event over the mission (exponential: 1 - exp(-lambda t))."""
        if self.model == "fixed":
            return float(self.probability)
        if mission_time_h is None:
            raise self.origin.error(
                "lambda_per_h",
                f"event {self.event_id!r} is exponential: "
                "a mission time is needed (--mission-time H)",
            )
        return -math.expm1(-self.lambda_per_h * mission_time_h)


@dataclass(frozen=True)
class FaultTree:
    """A checked fault tree: ``top`` is a gate id; ``house`` maps house events to states."""

    top: str
    gates: dict[str, Gate]
    events: dict[str, BasicEvent]
    house: dict[str, bool]
    mission_time_h: float | None = None

    def probabilities(self, mission_time_h: float | None = None) -> dict[str, float]:
        """Basic-event probabilities over ``mission_time_h`` (default: the tree's own)."""
        t = self.mission_time_h if mission_time_h is None else mission_time_h
        return {e: ev.p(t) for e, ev in self.events.items()}

    def graph(self) -> nx.DiGraph:
        """Edges from each gate to its inputs."""
        g = nx.DiGraph()
        g.add_nodes_from(self.gates)
        g.add_edges_from((gid, i) for gid, gate in self.gates.items() for i in gate.inputs)
        return g

    def event_order(self) -> list[str]:
        """Basic events in depth-first order of first appearance from the top (a BDD order
        that keeps events used together close together)."""
        seen: set[str] = set()
        order: list[str] = []
        stack = [self.top]
        while stack:
            node = stack.pop()
            if node in seen:
                continue
            seen.add(node)
            if node in self.events:
                order.append(node)
            elif node in self.gates:
                stack.extend(reversed(self.gates[node].inputs))
        return order

    def with_mission_time(self, mission_time_h: float) -> FaultTree:
        return FaultTree(self.top, self.gates, self.events, self.house, mission_time_h)


def _check_gate(g: Gate) -> None:
    n = len(g.inputs)
    if g.type not in GATE_TYPES:
        raise g.origin.error(
            "type", f"gate {g.gate_id!r}: unknown type {g.type!r} (one of {'|'.join(GATE_TYPES)})"
        )
    if n == 0:
        raise g.origin.error(g.origin.inputs_column, f"gate {g.gate_id!r} has no inputs")
    if g.type == "NOT" and n != 1:
        raise g.origin.error(
            g.origin.inputs_column, f"NOT gate {g.gate_id!r} needs exactly 1 input, has {n}"
        )
    if g.type == "XOR" and n < 2:
        raise g.origin.error(
            g.origin.inputs_column, f"XOR gate {g.gate_id!r} needs 2 or more inputs"
        )
    if g.type == "ATLEAST" and (g.k is None or not 1 <= g.k <= n):
        raise g.origin.error("k", f"ATLEAST gate {g.gate_id!r}: k={g.k} is not within 1..{n}")
    if len(set(g.inputs)) != n:
        dup = next(i for i in g.inputs if g.inputs.count(i) > 1)
        raise g.origin.error(
            g.origin.inputs_column, f"gate {g.gate_id!r} lists input {dup!r} twice"
        )


def build_tree(
    gates: list[Gate],
    events: list[BasicEvent],
    house: dict[str, tuple[bool, Origin]],
    top: str | None = None,
    tops: list[str] | None = None,
    mission_time_h: float | None = None,
) -> FaultTree:
    """Check the definitions and assemble the tree.

    ``tops`` are the gates flagged as top in the input; ``top`` (the CLI's --top) overrides
    them. Raises InputError at the first definition that is wrong.
    """
    by_id: dict[str, Origin] = {}
    for ident, origin in (
        [(g.gate_id, g.origin) for g in gates]
        + [(e.event_id, e.origin) for e in events]
        + [(h, o) for h, (_, o) in house.items()]
    ):
        if ident in by_id:
            first = by_id[ident]
            raise origin.error(
                "", f"id {ident!r} is defined twice (first at {first.file}:{first.line})"
            )
        by_id[ident] = origin
    gate_map = {g.gate_id: g for g in gates}
    for g in gates:
        _check_gate(g)
        for i in g.inputs:
            if i not in by_id:
                raise g.origin.error(
                    g.origin.inputs_column, f"gate {g.gate_id!r}: input {i!r} is not defined"
                )
    _check_acyclic(gate_map)
    tree = FaultTree(
        _choose_top(gate_map, top, tops or []),
        gate_map,
        {e.event_id: e for e in events},
        {h: s for h, (s, _) in house.items()},
        mission_time_h,
    )
    return _reachable(tree)


def _gate_graph(gates: dict[str, Gate]) -> nx.DiGraph:
    """Edges from each gate to the gates among its inputs."""
    g = nx.DiGraph()
    g.add_nodes_from(gates)
    g.add_edges_from((gid, i) for gid, gate in gates.items() for i in gate.inputs if i in gates)
    return g


def _choose_top(gates: dict[str, Gate], top: str | None, tops: list[str]) -> str:
    if top is not None:
        if top not in gates:
            raise InputError("--top", 0, "", f"gate {top!r} is not defined")
        return top
    if len(tops) == 1:
        return tops[0]
    if not gates:
        raise InputError("<tree>", 0, "", "no gates defined")
    if len(tops) > 1:
        o = gates[tops[1]].origin
        raise o.error("is_top", f"more than one top gate ({', '.join(tops)}): pick one with --top")
    g = _gate_graph(gates)
    roots = [n for n in g if g.in_degree(n) == 0]
    if len(roots) != 1:
        o = next(iter(gates.values())).origin
        raise InputError(
            o.file,
            0,
            "is_top",
            f"no top gate flagged and {len(roots)} root gates "
            f"({', '.join(sorted(roots)[:5])}): flag one or give --top",
        )
    return roots[0]


def _check_acyclic(gates: dict[str, Gate]) -> None:
    """Refuse a gate that depends on itself, naming the cycle at the first gate defined on it
    (checked before the top is chosen: a cycle would otherwise leave no root gate)."""
    g = _gate_graph(gates)
    try:
        cycle = [u for u, _ in nx.find_cycle(g)]
    except nx.NetworkXNoCycle:
        return
    order = list(gates)
    k = min(range(len(cycle)), key=lambda j: order.index(cycle[j]))
    cycle = cycle[k:] + cycle[:k]
    first = gates[cycle[0]].origin
    raise first.error(first.inputs_column, f"cycle through {' -> '.join(cycle + cycle[:1])}")


def _reachable(tree: FaultTree) -> FaultTree:
    """The tree restricted to what the top event depends on."""
    keep = nx.descendants(tree.graph(), tree.top) | {tree.top}
    return FaultTree(
        tree.top,
        {k: v for k, v in tree.gates.items() if k in keep},
        {k: v for k, v in tree.events.items() if k in keep},
        {k: v for k, v in tree.house.items() if k in keep},
        tree.mission_time_h,
    )
