"""Branch planning of the Dynamic Event Tree (DESIGN.md 6): which fault, when, with what probability.

Fault modes compete with rates lambda_m g_m,j [1/h] inside window j (a mode applies only in the
phases it lists; g_m,j = 1 for a constant-rate mode, else the mean rate multiplier of its hazard
channel over the window, from the parent's flight: :func:`window_multipliers`). The mission
[0, T) is cut into phases (Simulator.phases()) and each phase into equal intervals (windows).
With Lambda_j = sum_m lambda_m g_m,j and H(t) the cumulative hazard, piecewise linear over
windows (the rates piecewise constant), the probability that the first fault is mode m in
window j = [a, b) is (:func:`window_probability`)

    P = lambda_m g_m,j / Lambda_j * (exp(-H(a)) - exp(-H(b))) = lambda_m g_m,j / Lambda_j * exp(-H(a)) * -expm1(-Lambda_j (b - a))

and the no-fault remainder exp(-H(T)) is the leaf, so everything sums to one by telescoping:
competing risks stay exact for any multipliers. The fault starts at ``a + onset_fraction * (b - a)``
of its window. The formula is :func:`window_probability`, the one place it is written: the
uniform planner, the adaptive refinement (:func:`split_child`, det.refine) and the
rate-uncertainty re-weighting (det.uncertainty) call it.

Refinement splits a child's window [a, b) of parent window j (onset o = a + f (b - a)) in three:
a middle third [o - f L, o + (1 - f) L), L = (b - a) / 3, whose onset at fraction f is the
child's own, and the two pieces either side of it (2 f L and 2 (1 - f) L long), each with its
onset at f of it. The onset already flown stays in the grid: a class seen there is never split
away (a bisection would put both new onsets elsewhere, and an island the old onset saw could
fall between them). Inside window j the rates are constant (multipliers included), so
H(t) = H(a_j) + Lambda_j (t - a_j) and each piece gets the same formula with its own start; the
pieces sum to the child (telescoping again).

Children of a branch (depth d+1) are planned with the same formula *conditional on the branch*,
from its last fault onset t_d to the end of its exposure (the mission end, or its landing if
earlier): the window containing t_d is clipped to [t_d, b) and the later ones are whole. Modes of
a slot that has already failed on the path (any mode of the same component slot) are excluded.
A child whose absolute probability is below the cutoff is not planned; its probability joins
``pruned``. The branch keeps ``leaf`` = P(no further fault | branch) as its own leaf.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from det.simulator import Phase
from fault_catalog.modes import FaultMode
from sim_jax.hazard import Model

SECONDS_PER_HOUR = 3600.0


@dataclass(frozen=True)
class Window:
    """An exposure interval [a, b) [s] in phase ``phase``; a fault in it starts at ``onset`` [s]."""

    phase: str
    a: float
    b: float
    onset: float


@dataclass(frozen=True)
class Child:
    """A planned fault: ``mode`` in ``window``, inside window ``index`` of the parent's windows
    (all of it, or a part of it after ``splits`` splits in three), with its probability conditional
    on the parent path."""

    mode: FaultMode
    window: Window
    index: int  # position in the parent's window list (= the parent's save-state index)
    probability: float
    splits: int = 0  # splits in three of the parent's window that gave ``window``


@dataclass(frozen=True)
class Plan:
    """Children of one branch and the conditional probabilities of everything else."""

    children: tuple[Child, ...]
    leaf: float  # P(no further fault before the end of exposure | parent)
    pruned: float  # P(a further fault whose absolute probability is below the cutoff | parent)
    windows: tuple[Window, ...] = ()  # the exposure planned over (Child.index points into it)
    hazard: np.ndarray | None = None  # (W, C) mean multiplier of each hazard channel per window


def mission_grid(
    phases: list[Phase], intervals: int, phase_intervals: dict[str, int], onset_fraction: float
) -> list[Window]:
    """The mission's windows: each phase cut into its number of equal intervals, in time order."""
    out = []
    for ph in phases:
        n = phase_intervals.get(ph.label, intervals)
        if ph.t1 <= ph.t0:
            continue
        edges = np.linspace(ph.t0, ph.t1, n + 1)
        for a, b in itertools.pairwise(edges):
            out.append(Window(ph.label, float(a), float(b), float(a + onset_fraction * (b - a))))
    return out


def windows_after(
    grid: list[Window], t: float, onset_fraction: float, t_stop: float = math.inf
) -> list[Window]:
    """Windows of ``grid`` from time ``t`` [s] on, the one containing ``t`` clipped to [t, b),
    all clipped at ``t_stop`` [s]; empty windows dropped."""
    out = []
    for w in grid:
        a, b = max(w.a, t), min(w.b, t_stop)
        if b > a:
            out.append(
                w if (a, b) == (w.a, w.b) else Window(w.phase, a, b, a + onset_fraction * (b - a))
            )
    return out


def _rate_per_s(mode: FaultMode, phase: str) -> float:
    applies = mode.phases is None or phase in mode.phases
    return mode.rate_per_h / SECONDS_PER_HOUR if applies else 0.0


def phase_rates(modes: list[FaultMode], phases: set[str]) -> dict[str, np.ndarray]:
    """{phase: (M,) constant rate [1/s] of each of ``modes`` there}: a branch's rate table is
    these rows (:func:`hazard`), computed once per study, not mode by mode for every branch."""
    return {ph: np.array([_rate_per_s(m, ph) for m in modes], dtype=float) for ph in phases}


def eligible_index(modes: list[FaultMode], path: tuple[FaultMode, ...]) -> np.ndarray:
    """Positions in ``modes`` of those that can still happen after the faults on ``path``: a
    failed slot's modes are out."""
    failed = {(m.component, m.slot) for m in path}
    return np.array([i for i, m in enumerate(modes) if (m.component, m.slot) not in failed], dtype=np.int64)


def eligible(modes: list[FaultMode], path: tuple[FaultMode, ...]) -> list[FaultMode]:
    """The modes of :func:`eligible_index`."""
    return [modes[i] for i in eligible_index(modes, path)]


BOUND_MARGIN = 1e-9  # relative slack on the rate x duration bound (its float rounding)


def may_pass(bound, cutoff: float):
    """Whether a child whose probability is at most ``bound`` (its parent's probability times
    its mode's rate [1/s] times its window's length [s]: :func:`window_probability` is at most
    rate x duration) can reach ``cutoff``, with BOUND_MARGIN for p's rounding. Arrays broadcast."""
    return bound * (1.0 + BOUND_MARGIN) >= cutoff


def window_probability(rate, total, h_a, duration) -> np.ndarray:
    """P(the first further fault is the mode of rate ``rate`` [1/s], in [a, a + duration) [s]):

        rate / total * exp(-h_a) * -expm1(-total * duration)

    with ``total`` [1/s] the summed rate of the competing modes over the interval and ``h_a``
    [-] their cumulative hazard at a; 0 where ``total`` is 0. Arrays broadcast (numpy)."""
    rate, total = np.asarray(rate, dtype=float), np.asarray(total, dtype=float)
    share = np.divide(
        rate, total, out=np.zeros(np.broadcast_shapes(rate.shape, total.shape)), where=total > 0
    )
    return share * np.exp(-np.asarray(h_a)) * -np.expm1(-total * duration)


@dataclass(frozen=True)
class Hazard:
    """The competing modes over a branch's exposure windows (W of them, M modes)."""

    windows: tuple[Window, ...]
    modes: tuple[FaultMode, ...]
    rate: np.ndarray  # (W, M) rate of each mode in each window [1/s]
    total: np.ndarray  # (W,) summed rate [1/s]
    h_start: np.ndarray  # (W,) cumulative hazard at each window's start [-]
    h_end: float  # cumulative hazard at the end of the exposure [-]

    def at(self, j: int, t: float) -> float:
        """Cumulative hazard [-] at time ``t`` [s] inside window ``j``."""
        return float(self.h_start[j] + self.total[j] * (t - self.windows[j].a))


def hazard(
    windows: list[Window], modes: list[FaultMode], multipliers: np.ndarray | None = None,
    channel: np.ndarray | None = None, rates: dict[str, np.ndarray] | None = None,
) -> Hazard:
    """Rates and cumulative hazard of ``modes`` over ``windows`` (in time order); ``multipliers``
    (W, C): hazard channel multipliers per window (:func:`window_multipliers`), ``channel`` (M,)
    the modes' channels (:func:`channel_of`, -1: constant rate); None: constant rates.
    ``rates``: :func:`phase_rates` of ``modes`` for the windows' phases (None: computed here)."""
    by_phase = rates if rates is not None else phase_rates(modes, {w.phase for w in windows})
    rate = np.stack([by_phase[w.phase] for w in windows]).reshape(len(windows), len(modes))
    if multipliers is not None and channel is not None:
        rate = rate * np.concatenate([multipliers, np.ones((len(windows), 1))], axis=1)[:, channel]
    dur = np.array([w.b - w.a for w in windows])  # (W,) [s]
    total = rate.sum(axis=1)
    h_end = np.cumsum(total * dur)  # cumulative hazard at each window's end [-]
    return Hazard(tuple(windows), tuple(modes), rate, total, h_end - total * dur, float(h_end[-1]))


def hazard_channels(modes: list[FaultMode]) -> tuple[tuple, ...]:
    """The (component, slot, hazard) channels the simulator integrates for ``modes``: one per
    slot and non-constant hazard model, in first-appearance order."""
    keys = [(m.component, m.slot, m.hazard) for m in modes if m.hazard.model != Model.CONSTANT]
    return tuple(dict.fromkeys(keys))


def channel_of(modes: list[FaultMode], channels: tuple[tuple, ...]) -> np.ndarray:
    """(M,) hazard channel of each mode, -1 for a constant rate."""
    index = {c: i for i, c in enumerate(channels)}
    return np.array([index.get((m.component, m.slot, m.hazard), -1) for m in modes], dtype=np.int64)


def window_multipliers(windows: list[Window], knot_t: np.ndarray, knot_e: np.ndarray) -> np.ndarray:
    """(W, C) mean rate multiplier of each hazard channel over each window [a, b):
    1 + (E(b') - E(a)) / (b' - a) with b' = min(b, last knot), the excess exposure E (K, C) [s]
    interpolated linearly between the knots knot_t (K,) [s] of the flight (so g is taken
    piecewise constant between saved states); 1 where the flight ended before a."""
    if knot_e.shape[-1] == 0 or not windows:
        return np.ones((len(windows), knot_e.shape[-1]))
    a = np.array([w.a for w in windows])
    b = np.minimum([w.b for w in windows], knot_t[-1])
    at = lambda x: np.stack([np.interp(x, knot_t, e) for e in knot_e.T], axis=1)  # noqa: E731
    span = (b - a)[:, None]
    return 1.0 + np.divide(at(b) - at(a), span, out=np.zeros((len(a), knot_e.shape[1])), where=span > 0)


def plan_children(
    windows: list[Window], modes: list[FaultMode], parent_abs: float, cutoff: float,
    multipliers: np.ndarray | None = None, channel: np.ndarray | None = None,
    rates: dict[str, np.ndarray] | None = None,
) -> Plan:
    """Children of a branch over its exposure ``windows`` (from :func:`windows_after`) among
    ``modes`` (already :func:`eligible`), in window order then mode order. ``multipliers`` (W, C):
    channel multipliers per window (:func:`window_multipliers`), ``channel`` (M,) the modes'
    channels (:func:`channel_of`); None: constant rates. ``rates`` as in :func:`hazard`."""
    if not windows or not modes:
        return Plan((), 1.0, 0.0, tuple(windows), multipliers)
    hz = hazard(windows, modes, multipliers, channel, rates)
    dur = np.array([w.b - w.a for w in windows])
    if not may_pass(parent_abs * float(np.max(hz.rate * dur[:, None])), cutoff):
        # no child can pass the cutoff, so every further fault is pruned: the windows' p summed,
        # which telescopes to 1 - exp(-H) (not the (W, M) table and its sum: the fine study's
        # planning 2.0 -> 1.2 s)
        return Plan((), math.exp(-hz.h_end), -math.expm1(-hz.h_end), tuple(windows), multipliers)
    p = window_probability(hz.rate, hz.total[:, None], hz.h_start[:, None], dur[:, None])
    kept = (hz.rate > 0) & (parent_abs * p >= cutoff)  # p: (W, M) conditional on the parent
    children = tuple(
        Child(modes[j], windows[i], i, float(p[i, j])) for i, j in zip(*np.nonzero(kept))
    )
    pruned = math.fsum(p[(hz.rate > 0) & ~kept].tolist())
    return Plan(children, math.exp(-hz.h_end), pruned, tuple(windows), multipliers)


def further_fault(
    windows: list[Window], modes: list[FaultMode], multipliers: np.ndarray | None = None,
    channel: np.ndarray | None = None, rates: dict[str, np.ndarray] | None = None,
) -> float:
    """P(any of ``modes`` over ``windows`` | the branch): 1 - exp(-H), H their cumulative hazard
    (arguments as for :func:`plan_children`); what a branch at the depth limit would have
    branched into, had it been allowed to."""
    if not windows or not modes:
        return 0.0
    return -math.expm1(-hazard(windows, modes, multipliers, channel, rates).h_end)


def split_child(hz: Hazard, child: Child, onset_fraction: float) -> tuple[Child, Child, Child]:
    """The three pieces of ``child``'s window (module docstring), the middle one keeping its
    onset, each with its onset at ``onset_fraction`` of it and its probability from
    :func:`window_probability`."""
    w, j, f = child.window, child.index, onset_fraction
    third = (w.b - w.a) / 3.0
    cuts = (w.a, w.onset - f * third, w.onset + (1.0 - f) * third, w.b)
    m = hz.modes.index(child.mode)
    pieces = []
    for a, b in zip(cuts[:-1], cuts[1:]):
        p = window_probability(hz.rate[j, m], hz.total[j], hz.at(j, a), b - a)
        onset = w.onset if len(pieces) == 1 else a + f * (b - a)
        pieces.append(Child(child.mode, Window(w.phase, a, b, onset), j, float(p), child.splits + 1))
    return pieces[0], pieces[1], pieces[2]
