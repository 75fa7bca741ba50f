"""Branch planning of the Dynamic Event Tree (DESIGN.md 6): which fault, when, with what probability.

Fault modes compete with constant rates lambda_m [1/h] inside a phase (a mode applies only in the
phases it lists). The mission [0, T) is cut into phases (Simulator.phases()) and each phase into
equal intervals (windows). With H(t) the cumulative hazard of the applicable modes, piecewise
linear over windows, the probability that the first fault is mode m in window [a, b) of phase p is

    P = lambda_m / Lambda_p * (exp(-H(a)) - exp(-H(b))) = lambda_m / Lambda_p * exp(-H(a)) * -expm1(-Lambda_p (b - a))

and the no-fault remainder exp(-H(T)) is the leaf, so everything sums to one by telescoping.
The fault starts at ``a + onset_fraction * (b - a)`` of its window.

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
    """A planned fault: ``mode`` in window ``index`` of the parent's windows, with its
    probability conditional on the parent path."""

    mode: FaultMode
    window: Window
    index: int  # position in the parent's window list (= the parent's save-state index)
    probability: float


@dataclass(frozen=True)
class Plan:
    """Children of one branch and the conditional probabilities of everything else."""

    children: tuple[Child, ...]
    leaf: float  # P(no further fault before the end of exposure | parent)
    pruned: float  # P(a further fault whose absolute probability is below the cutoff | parent)
    windows: tuple[Window, ...] = ()  # the exposure planned over (Child.index points into it)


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


def eligible(modes: list[FaultMode], path: tuple[FaultMode, ...]) -> list[FaultMode]:
    """Modes that can still happen after the faults on ``path``: a failed slot's modes are out."""
    failed = {(m.component, m.slot) for m in path}
    return [m for m in modes if (m.component, m.slot) not in failed]


def plan_children(
    windows: list[Window], modes: list[FaultMode], parent_abs: float, cutoff: float
) -> Plan:
    """Children of a branch over its exposure ``windows`` (from :func:`windows_after`) among
    ``modes`` (already :func:`eligible`), in window order then mode order."""
    if not windows or not modes:
        return Plan((), 1.0, 0.0, tuple(windows))
    by_phase = {
        ph: np.array([_rate_per_s(m, ph) for m in modes]) for ph in {w.phase for w in windows}
    }
    rate = np.stack([by_phase[w.phase] for w in windows])  # (W, M) [1/s]
    dur = np.array([w.b - w.a for w in windows])  # (W,) [s]
    total = rate.sum(axis=1)  # (W,) [1/s]
    h_end = np.cumsum(total * dur)  # cumulative hazard at each window's end [-]
    h_start = h_end - total * dur
    p_window = np.exp(-h_start) * -np.expm1(-total * dur)
    p = np.divide(rate, total[:, None], out=np.zeros_like(rate), where=total[:, None] > 0)
    p *= p_window[:, None]  # (W, M) conditional probabilities of first-next fault
    kept = (rate > 0) & (parent_abs * p >= cutoff)
    children = tuple(
        Child(modes[j], windows[i], i, float(p[i, j])) for i, j in zip(*np.nonzero(kept))
    )
    pruned = math.fsum(p[(rate > 0) & ~kept].tolist())
    return Plan(children, math.exp(-h_end[-1]), pruned, tuple(windows))
