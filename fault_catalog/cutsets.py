"""Minimal cut sets from the top event's BDD (Rauzy's minimal-solutions algorithm).

A cut set is a set S of basic events such that the top event occurs when exactly the events
of S occur (all others do not); the minimal ones have no proper subset that is a cut set.
For coherent trees these are the classical minimal cut sets; for trees with NOT/XOR/NAND/NOR
they are the minimal positive "event sets" (negative literals are not part of a cut set).

The family of minimal cut sets is itself held as a BDD ``R`` whose satisfying assignments
are exactly the minimal cut sets, built by the recurrences (x the top variable of F)

    Up(F)  = ite(x, Up(F1) | Up(F0), Up(F0))                 upward closure
    Min(F) = ite(x, Min(F1) & ~Up(F0), Min(F0))              minimal solutions

with every variable a node skips fixed to false (a minimal set contains no don't-care event).
Counting is exact (integers on the BDD's paths); enumeration prunes by order and probability.
"""

from __future__ import annotations

import heapq
import itertools
import math
import time
from collections.abc import Iterator
from dataclasses import dataclass

from fault_catalog.bdd import Function, TreeBDD, cofactors


@dataclass(frozen=True)
class CutSet:
    events: tuple[str, ...]  # in variable order
    probability: float  # product of the events' probabilities [-]

    @property
    def order(self) -> int:
        return len(self.events)


class OutOfTime(Exception):
    """The cut-set search ran past its deadline (what it had memoised stays valid)."""


class MinimalCutSets:
    """The minimal cut sets of a compiled tree with at most ``max_order`` events (all when
    None); the variable order is frozen from here on.

    With a bound b the recurrences keep only sets of at most b events: Up_b(F) = ite(x,
    Up_{b-1}(F1) | Up_b(F0), Up_b(F0)) and Min_b(F) = ite(x, Min_{b-1}(F1) & ~Up_{b-1}(F0),
    Min_b(F0)), with Up_0(F) and Min_0(F) decided by F(empty set) alone, so a low order
    bound also bounds the work on large trees. ``deadline`` (a time.perf_counter() value)
    makes any step past it raise :class:`OutOfTime`; :meth:`extend` raises the bound
    reusing the work done for lower ones."""

    def __init__(
        self, tb: TreeBDD, max_order: int | None = None, deadline: float | None = None
    ):
        self.tb = tb
        bdd = tb.bdd
        bdd.configure(reordering=False)
        self.n = len(tb.events)
        self.deadline = deadline
        self._names = [bdd.var_at_level(i) for i in range(self.n)]
        self._up: dict[tuple[Function, int], Function] = {}
        self._min: dict[tuple[Function, int], Function] = {}
        self._empty: dict[Function, bool] = {}
        self._cubes: dict[tuple[int, int], Function] = {}
        self.extend(max_order)

    def extend(self, max_order: int | None) -> None:
        """Make ``family`` the minimal cut sets of at most ``max_order`` events (None: all)."""
        top = self.tb.top
        budget = self.n if max_order is None else max(0, min(max_order, self.n))
        self.family = self._cube(0, self.tb.level(top)) & self._minsol(top, budget)
        self.max_order = max_order

    def complete(self) -> bool:
        """Whether ``family`` holds every minimal cut set: every set on which the top event
        occurs contains one of at most max_order events on which it occurs."""
        if self.max_order is None or self.max_order >= self.n:
            return True
        top = self.tb.top
        return top <= self._upward(top, self.max_order)  # CUDD's implication test

    def _tick(self) -> None:
        if self.deadline is not None and time.perf_counter() > self.deadline:
            raise OutOfTime

    def _cube(self, a: int, b: int) -> Function:
        """All events at levels a..b-1 false."""
        key = (a, b)
        f = self._cubes.get(key)
        if f is None:
            f = self.tb.bdd.cube(dict.fromkeys(self._names[a:b], False))
            self._cubes[key] = f
        return f

    def _at_empty(self, u: Function) -> bool:
        """u with every event false (follow the low edges)."""
        if u.var is None:
            return u == self.tb.bdd.true
        v = self._empty.get(u)
        if v is None:
            v = self._at_empty(cofactors(u)[0])
            self._empty[u] = v
        return v

    def _upward(self, u: Function, b: int) -> Function:
        """Sets containing a set of at most b events on which u is true."""
        bdd = self.tb.bdd
        if u.var is None or b == 0:
            return bdd.true if self._at_empty(u) else bdd.false
        b = min(b, self.n - self.tb.level(u))
        f = self._up.get((u, b))
        if f is None:
            self._tick()
            lo, hi = cofactors(u)
            up_lo = self._upward(lo, b)
            f = bdd.ite(bdd.var(u.var), self._upward(hi, b - 1) | up_lo, up_lo)
            self._up[(u, b)] = f
        return f

    def _minsol(self, u: Function, b: int) -> Function:
        """Minimal sets (of at most b events) on which u is true, over the levels from u's."""
        bdd, lev = self.tb.bdd, self.tb.level(u)
        if u.var is None or b == 0:
            return self._cube(lev, self.n) if self._at_empty(u) else bdd.false
        b = min(b, self.n - lev)
        f = self._min.get((u, b))
        if f is None:
            self._tick()
            lo, hi = cofactors(u)
            with_x = (
                self._cube(lev + 1, self.tb.level(hi))
                & self._minsol(hi, b - 1)
                & ~self._upward(lo, b - 1)
            )
            without_x = self._cube(lev + 1, self.tb.level(lo)) & self._minsol(lo, b)
            f = bdd.ite(bdd.var(u.var), with_x, without_x)
            self._min[(u, b)] = f
        return f

    def count_by_order(self) -> list[int]:
        """Exact number of minimal cut sets (of at most max_order events) of each order:
        index = order."""
        return self._dist(self.family, {})

    def _dist(self, u: Function, memo: dict[Function, list[int]]) -> list[int]:
        if u.var is None:
            return [1] if u == self.tb.bdd.true else []
        d = memo.get(u)
        if d is None:
            lo, hi = cofactors(u)
            a, b = self._dist(lo, memo), [0] + self._dist(hi, memo)
            d = [
                (a[i] if i < len(a) else 0) + (b[i] if i < len(b) else 0)
                for i in range(max(len(a), len(b)))
            ]
            memo[u] = d
        return d

    def count(self) -> int:
        """Exact number of minimal cut sets (of at most max_order events)."""
        return sum(self.count_by_order())

    def enumerate(
        self, p: dict[str, float], max_order: int | None = None, cutoff: float = 0.0
    ) -> Iterator[CutSet]:
        """Minimal cut sets of order <= max_order and probability >= cutoff."""
        limit = math.inf if max_order is None else max_order
        true = self.tb.bdd.true
        stack: list[tuple[Function, tuple[str, ...], float]] = [(self.family, (), 1.0)]
        while stack:
            u, events, prob = stack.pop()
            if u.var is None:
                if u == true:
                    yield CutSet(events, prob)
                continue
            lo, hi = cofactors(u)
            stack.append((lo, events, prob))
            q = prob * p[u.var]
            if len(events) < limit and q >= cutoff and hi != self.tb.bdd.false:
                stack.append((hi, events + (u.var,), q))


    def most_probable(self, p: dict[str, float], n: int, cutoff: float = 0.0) -> list[CutSet]:
        """The ``n`` most probable minimal cut sets of probability >= cutoff, most probable
        first: a branch and bound over the family (adding an event never raises a set's
        probability), so it visits little more than the sets it keeps."""
        heap: list[tuple[float, int, CutSet]] = []  # the best so far, least probable on top
        tie = itertools.count()
        true, false = self.tb.bdd.true, self.tb.bdd.false
        stack: list[tuple[Function, tuple[str, ...], float]] = [(self.family, (), 1.0)]
        while stack and n > 0:
            u, events, prob = stack.pop()
            if len(heap) == n and prob <= heap[0][0]:
                continue
            if u.var is None:
                if u == true:
                    item = (prob, next(tie), CutSet(events, prob))
                    (heapq.heappush if len(heap) < n else heapq.heapreplace)(heap, item)
                continue
            lo, hi = cofactors(u)
            stack.append((lo, events, prob))
            q = prob * p[u.var]
            if q >= cutoff and hi != false:
                stack.append((hi, events + (u.var,), q))
        return sorted((c for _, _, c in heap), key=lambda c: (-c.probability, c.events))


@dataclass(frozen=True)
class Search:
    """Outcome of a bounded cut-set search: ``mcs.family`` holds every minimal cut set of at
    most ``mcs.max_order`` events; ``complete`` when no larger one exists; ``timed_out`` when
    the time budget stopped the search before its order limit."""

    mcs: MinimalCutSets
    complete: bool
    timed_out: bool


def bounded_search(tb: TreeBDD, max_order: int | None, seconds: float | None) -> Search:
    """Minimal cut sets order by order (1, 2, ... up to ``max_order``) until ``seconds`` have
    passed; the exact probability needs none of this. Completeness is tested once at the end
    (on a large tree each test costs seconds), or after every order when there is no
    ``max_order``, to know when to stop."""
    limit = len(tb.events) if max_order is None else min(max_order, len(tb.events))
    mcs = MinimalCutSets(tb, 0)
    mcs.deadline = None if seconds is None else time.perf_counter() + seconds
    try:
        while mcs.max_order < limit and not (max_order is None and mcs.complete()):
            mcs.extend(mcs.max_order + 1)  # leaves family as it was if it runs out of time
        return Search(mcs, mcs.complete(), False)
    except OutOfTime:
        return Search(mcs, False, True)


def rare_event(cut_sets: list[CutSet]) -> float:
    """Rare-event approximation: the sum of the cut sets' probabilities (an upper bound for
    coherent trees when all cut sets are included)."""
    return math.fsum(c.probability for c in cut_sets)


def mcub(cut_sets: list[CutSet]) -> float:
    """Min-cut upper bound 1 - prod(1 - P(C)) (computed in log space for accuracy)."""
    return -math.expm1(math.fsum(math.log1p(-c.probability) for c in cut_sets))
