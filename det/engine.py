"""Run a study: the Dynamic Event Tree flown depth by depth through a Simulator (DESIGN.md 6, 10).

Depth 0 is the nominal flight (one branch, no fault), which saves its state at every window
onset of the mission. Each depth-d branch starts from its parent's saved state at its fault
onset; branches run in batches of up to ``batch_size``, one simulator call each (whose rows
queue for the compiled program's slots: det.runner); after a batch, its branches are classified
and the children of the survivors (outcome minor, major or critical, depth < max_depth) are
planned with their start states taken from the batch's saved states (saved only where a child
can pass the cutoff: _save_times). Every batch is committed to ``parts/`` before the
next one starts, so a resumed study replays finished batches from disk and redoes nothing.

After a depth is flown, its discretisation bound is taken (det.refine); with ``[branching]
refine`` the flagged and probed children are replaced by the three pieces of their window
(det.tree.split_child), all pieces of a round flown as one group of batches, until the bound
meets the tolerance. The middle piece keeps the onset of the branch it splits, and where it
plans no children (and no hazard channel needs its own trace) that branch's flight too: it is
not flown again (:func:`_copy_group`). A piece flies from the latest state of
its parent's trajectory at or before its onset (the parent's start, or a sibling's start state),
so it needs no new saves from the parent; at depth 1 its metrics then also cover the nominal
flight from that state to the onset, as a whole window's child covers the chunk (up to 1 s)
before its own. Replaced branches leave the tree (their ids are not reused); the depth's
children are planned once it is final.

With ``[branching] resolve_to`` the depths past 1 are not flown depth by depth: depth 1's
children wait in a queue, most probable first, flown in rounds until the unresolved mass is at
most the target (det.best_first, :func:`_resolve`).

With sampled parameters (``[uncertainty.parameters]``, det.hdet) depth 0 holds one root per
sample, of weight 1/N: each sample is its own DET with the same fault plan, its rows fly in the
same batches, and the cutoff applies to probabilities within a sample.
"""

from __future__ import annotations

import bisect
import dataclasses
import functools
import inspect
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jax
import numpy as np

from det import best_first, hdet, refine, results, tables
from det.classify import classify
from det.outcomes import Outcome
from det.pool_size import least_batch
from det.preflight import check_depth, check_phases, selected
from det.progress import Progress, make_progress
from det.schema import METRICS
from det.simulator import RunResult, Simulator
from det.study import Study, StudyError, dump_study
from det.tree import (
    Child,
    Plan,
    Window,
    channel_of,
    eligible_index,
    further_fault,
    hazard,
    hazard_channels,
    may_pass,
    mission_grid,
    phase_rates,
    plan_children,
    split_child,
    window_multipliers,
    windows_after,
)
from fault_catalog.modes import FaultMode, equivalence_groups, merged
from sim_jax.faults import fault_set, stack

SURVIVORS = (Outcome.MINOR, Outcome.MAJOR, Outcome.CRITICAL)
BEST_FIRST_DEPTH = 2  # with resolve_to, the depths from here on are flown best-first (depth 1 whole)


@dataclass(frozen=True)
class Node:
    """A planned branch: the fault path from the root and its probabilities."""

    branch_id: int
    parent_id: int
    path: tuple[FaultMode, ...]
    onsets: tuple[float, ...]  # [s], one per fault on the path
    phase: str  # phase of the last fault's window ("" for the root)
    probability: float  # conditional on the parent path
    abs_probability: float  # per flight (times the sample's weight where parameters are sampled)
    child: Child | None = None  # the parent's planned child it flies (None for the root)
    t_start: float | None = None  # [s] its flight starts here, before t_branch (refined pieces)
    sample: int = 0  # parameter sample whose DET it belongs to

    @property
    def depth(self) -> int:
        return len(self.path)

    @property
    def t_branch(self) -> float:
        return self.onsets[-1] if self.onsets else 0.0

    @property
    def t0(self) -> float:
        """Mission time [s] of its start state."""
        return self.t_branch if self.t_start is None else self.t_start


@dataclass
class Context:
    """What every batch needs: the study, the simulator and the mission's window grid."""

    study: Study
    sim: Simulator
    modes: list[FaultMode]  # flown: equivalent catalog modes merged
    groups: list[list[FaultMode]]  # the catalog modes behind each flown mode
    grid: list[Window]
    treedef: Any
    k: int  # fault events per branch (the simulator's K)
    n_saves: int  # save times per branch (S)
    fault_dtype: Any
    channels: tuple[tuple, ...] = ()  # hazard channels of the simulator (det.tree.hazard_channels)
    channel: dict[str, int] | None = None  # flown mode id -> its channel (-1: constant rate)
    draws: dict[str, np.ndarray] | None = None  # sampled parameters {quantity: (N,)}, or None
    after: dict[float, tuple[Window, ...]] = dataclasses.field(default_factory=dict)  # windows()
    rates: dict[str, np.ndarray] = dataclasses.field(default_factory=dict)  # phase: (M,) rates of modes [1/s]

    @property
    def weight(self) -> float:
        """Weight of one parameter sample (1 without sampling)."""
        return 1.0 if self.draws is None else 1.0 / len(next(iter(self.draws.values())))

    @functools.cached_property
    def peak_rate(self) -> dict[str, float]:
        """{phase: the largest constant rate [1/s] among the modes there} (0 with none)."""
        return {ph: float(r.max(initial=0.0)) for ph, r in self.rates.items()}

    def windows(self, node: Node) -> tuple[Window, ...]:
        """The exposure windows after ``node``'s branch time; computed once per time (the
        branches of one window, all its modes, share them: 154 times for 10,319 branches)."""
        t = node.t_branch
        if t not in self.after:
            b = self.study.branching
            self.after[t] = tuple(windows_after(self.grid, t, b.onset_fraction, self.sim.mission_time_s))
        return self.after[t]


@dataclass
class _Done:
    """Finished branches of the whole run, in the order flown."""

    nodes: list[Node]
    res: list[dict[str, np.ndarray]]  # per batch: result_arrays of the part
    plans: list[Plan | None]  # per branch: its children plan (None: none planned)
    truncated: list[Cut | None]  # per branch: the further faults the depth limit leaves unflown
    starts: list[list[np.ndarray]]  # per group flown: start-state leaves, row = position in it
    outcome: list[np.ndarray]  # per batch: Outcome codes
    decided_by: list[np.ndarray]  # per batch: rule texts
    exceedance: list[np.ndarray]  # per batch: relative exceedance of the deciding threshold
    start_at: dict[int, tuple[int, int]] = dataclasses.field(default_factory=dict)  # id: group, row
    replaced: set[int] = dataclasses.field(default_factory=set)  # ids split into three pieces
    refine_pruned: list[float] = dataclasses.field(default_factory=list)  # pieces below cutoff
    bound: dict[int, np.ndarray] = dataclasses.field(default_factory=dict)  # depth: B_k
    rounds: dict[int, int] = dataclasses.field(default_factory=dict)  # depth: refinement rounds
    stopped: dict[int, str] = dataclasses.field(default_factory=dict)  # depth: why refinement stopped
    probed: int = 0  # windows split by a probe (det.refine.probed), not for a flag
    reused: int = 0  # middle pieces that kept the flight of the branch they split (not flown again)
    n_flown: int = 0  # branches flown, replaced ones included
    flown_s: list[float] = dataclasses.field(default_factory=list)  # per batch: flight time [s]
    unflown: list[Node] = dataclasses.field(default_factory=list)  # planned children best-first left queued
    resolve: dict = dataclasses.field(default_factory=dict)  # the manifest's best-first entry


def context(study: Study, sim: Simulator, catalog_modes: list[FaultMode]) -> Context:
    b = study.branching
    phases = sim.phases()
    check_phases(study, tuple(dict.fromkeys(p.label for p in phases)))
    grid = mission_grid(phases, b.intervals, b.phase_intervals, b.onset_fraction)
    empty = sim.empty_faults(1)
    k = int(np.shape(empty.component)[-1])
    check_depth(study, k)
    groups = equivalence_groups(selected(study, catalog_modes))
    flown = [merged(g) for g in groups]
    channels = tuple(getattr(sim, "hazard_channels", ()))
    missing = set(hazard_channels(flown)) - set(channels)
    if missing:
        raise ValueError(f"the simulator integrates no hazard channel for {len(missing)} hazard model(s) "
                         "of the catalog: build it with det.tree.hazard_channels(modes)")
    return Context(
        study,
        sim,
        flown,
        groups,
        grid,
        jax.tree_util.tree_structure(sim.initial_state()),
        k,
        max(len(grid), 1),
        np.asarray(empty.onset).dtype,
        channels,
        dict(zip((m.mode_id for m in flown), channel_of(flown, channels).tolist())),
        study.uncertainty.parameters.draw() if study.uncertainty.parameters.samples else None,
        rates=phase_rates(flown, {w.phase for w in grid}),
    )


def _simulate(
    ctx: Context, nodes: list[Node], start: list[np.ndarray], record: np.ndarray | None = None,
    on_progress=None,
) -> RunResult:
    """Run ``nodes`` from start-state leaves (rows aligned with nodes): one simulator call."""
    n, horizon = len(nodes), ctx.sim.horizon_s
    t0 = np.array([nd.t0 for nd in nodes], dtype=np.float64)
    faults = stack([fault_set([m.event(t) for m, t in zip(nd.path, nd.onsets)], ctx.k, dtype=ctx.fault_dtype)
                    for nd in nodes])
    save = np.full((n, ctx.n_saves), horizon, dtype=np.float64)
    if record is None:  # a recording call plans no children (Simulator.run): it saves nothing
        for i, nd in enumerate(nodes):
            on = _save_times(ctx, nd, horizon)
            save[i, : len(on)] = on
    used = np.flatnonzero((save < horizon).any(axis=0))
    save = save[:, : used[-1] + 1 if used.size else 0]  # column j: window j of each branch
    rec = np.zeros(n, dtype=bool) if record is None else np.asarray(record, dtype=bool)
    states = jax.tree_util.tree_unflatten(ctx.treedef, list(start))
    extra = {} if ctx.draws is None else {"samples": np.array([nd.sample for nd in nodes])}
    if on_progress is not None and "on_progress" in inspect.signature(ctx.sim.run).parameters:
        extra["on_progress"] = on_progress
    return ctx.sim.run(states, t0, faults, save, rec, **extra)


def _save_times(ctx: Context, node: Node, horizon: float) -> np.ndarray:
    """Onsets [s] of ``node``'s windows, at which its flight saves its state for the children
    there to start from; ``horizon`` (never reached: nothing saved) at windows where no child
    can pass the cutoff, which plan() would not keep. Exact: a child's probability given its
    parent is at most its mode's rate times the window's length (det.tree.window_probability),
    so a window whose largest rate gives less, with the parent's probability, has no child.
    With load-dependent hazards every window is saved at (the saves are also the knots of the
    hazard multipliers, known only after the flight). The fine study keeps no second fault:
    its 10,318 branches had been flown with 154 save columns each (26 save times on average),
    1 GB of saved states in its one part."""
    ws = ctx.windows(node)
    on = np.array([w.onset for w in ws])
    if ctx.channels:
        return on
    if node.depth >= ctx.study.branching.max_depth:
        return np.full(len(ws), horizon)
    bound = node.abs_probability * np.array([ctx.peak_rate[w.phase] * (w.b - w.a) for w in ws])
    cutoff = ctx.study.branching.probability_cutoff * ctx.weight
    return np.where(may_pass(bound, cutoff), on, horizon)


class NominalFlightError(StudyError):
    """The vehicle cannot fly the study's mission without a fault: no tree is built on it."""


def _classify(nodes: list[Node], res: dict[str, np.ndarray], ctx: Context):
    c = classify(
        {n: res[n] for n, _, _ in METRICS},
        res["finite"],
        res["landed"],
        res["mitigation"],
        ctx.study.outcomes,
    )
    root = np.array([nd.depth == 0 for nd in nodes])
    lost = np.flatnonzero(root & np.isin(c.outcome, (int(Outcome.CATASTROPHIC), int(Outcome.SIM_ERROR))))
    if lost.size:  # e.g. a design variant whose rotor-speed ceiling leaves no margin in the descent
        i = int(lost[0])
        raise NominalFlightError(
            ctx.study.path, None, "vehicle",
            f"the nominal flight (no fault) of {ctx.study.vehicle.variant} on the {ctx.study.mission.name} mission "
            f"ends {Outcome(int(c.outcome[i])).name.lower()} ({c.decided_by[i]}, t = {float(res['t_end'][i]):.0f} s): "
            "a vehicle that cannot fly the mission has no fault tree to build")
    c.outcome[root], c.decided_by[root], c.exceedance[root] = int(Outcome.NONE), "no fault", 0.0
    return c


def _further_windows(ctx: Context, node: Node, t_end: float, hazard: np.ndarray) -> tuple[list[Window], np.ndarray]:
    """The windows a further fault of a finished branch may fall in (none after it landed) and
    their (W x C) hazard channel multipliers; ``hazard`` flat, from :func:`_multipliers`."""
    ws = ctx.windows(node)
    mult = np.asarray(hazard, np.float64).reshape(len(ws), len(ctx.channels))
    if node.depth > 0:
        ws = [w for w in ws if w.onset < t_end]  # no fault after the branch has landed
    return ws, mult[: len(ws)]


def plan(ctx: Context, node: Node, outcome: int, t_end: float, hazard: np.ndarray) -> Plan | None:
    """Children of a finished branch; None if it does not branch (absorbed, or at max depth).
    ``hazard``: flat (W x C) channel multipliers of its windows (:func:`_multipliers`)."""
    if node.depth >= ctx.study.branching.max_depth or (
        node.depth > 0 and Outcome(outcome) not in SURVIVORS
    ):
        return None
    ws, mult = _further_windows(ctx, node, t_end, hazard)
    modes, channel, rates = _eligible(ctx, node.path)
    return plan_children(ws, modes, node.abs_probability, ctx.study.branching.probability_cutoff * ctx.weight,
                         mult, channel, rates)


@dataclass(frozen=True)
class Cut:
    """The further faults of a surviving branch at ``max_depth``, which the depth limit keeps
    from being flown: P(any of them | branch) over the windows its children would have had,
    kept with those windows so that rate samples re-weight it (det.uncertainty)."""

    probability: float
    windows: tuple[Window, ...]
    hazard: np.ndarray  # (W, C) mean multiplier of each hazard channel per window


def truncated(ctx: Context, node: Node, outcome: int, t_end: float, hazard: np.ndarray) -> Cut | None:
    """The depth limit's :class:`Cut` of a finished branch (None below ``max_depth``, at the
    root, or for an absorbed branch). Its mass stays in the branch's leaf (and class), where any
    class may hold it: it is unresolved, as pruned mass is."""
    if node.depth < ctx.study.branching.max_depth or node.depth == 0 or Outcome(outcome) not in SURVIVORS:
        return None
    ws, mult = _further_windows(ctx, node, t_end, hazard)
    modes, channel, rates = _eligible(ctx, node.path)
    return Cut(further_fault(ws, modes, mult, channel, rates), tuple(ws), mult)


def _eligible(ctx: Context, path: tuple[FaultMode, ...]) -> tuple[list[FaultMode], np.ndarray, dict[str, np.ndarray]]:
    """The modes that can still happen after the faults on ``path`` (det.tree.eligible_index),
    their hazard channels (M,) and their per-phase rate rows (det.tree.phase_rates)."""
    keep = eligible_index(ctx.modes, path)
    modes = [ctx.modes[i] for i in keep]
    channel = np.array([ctx.channel[m.mode_id] for m in modes], dtype=np.int64)
    return modes, channel, {ph: r[keep] for ph, r in ctx.rates.items()}


def child_node(node: Node, c: Child, branch_id: int, t_start: float | None = None) -> Node:
    """The branch flying planned child ``c`` of ``node``."""
    return Node(
        branch_id,
        node.branch_id,
        node.path + (c.mode,),
        node.onsets + (c.window.onset,),
        c.window.phase,
        c.probability,
        node.abs_probability * c.probability,
        c,
        t_start,
        node.sample,
    )


def _multipliers(ctx: Context, nodes: list[Node], rr: RunResult) -> list[np.ndarray]:
    """Per node: its windows' hazard channel multipliers from its flight, flat (W x C)."""
    if not ctx.channels:
        return [np.zeros(0)] * len(nodes)
    return [
        window_multipliers(ctx.windows(nd), rr.hazard_t[i], rr.hazard[i]).ravel()
        for i, nd in enumerate(nodes)
    ]


def _batch(
    ctx: Context, store: results.RunStore, name: str, nodes: list[Node], start: list[np.ndarray],
    on_progress=None,
):
    """Results of one batch (flown, or loaded from its committed part), its classification,
    the children plans, the probabilities the depth limit leaves unflown (:func:`truncated`),
    and the children's start-state leaves."""
    ids = np.array([nd.branch_id for nd in nodes], dtype=np.int64)
    if store.has(name):
        table, child_leaves = store.load(name)
        res = results.result_arrays(table)
        if not np.array_equal(res["branch_id"], ids):
            raise results.RunFolderError(
                f"{store.parts / name}: branch ids differ from the plan; rerun without --resume"
            )
    else:
        rr, n = _simulate(ctx, nodes, start, on_progress=on_progress), len(nodes)
        metrics = {m: np.asarray(rr.metrics[m])[:n] for m, _, _ in METRICS}
        table = results.result_table(
            ids,
            metrics,
            np.asarray(rr.finite)[:n],
            np.asarray(rr.landed)[:n],
            np.asarray(rr.mitigation)[:n],
            _multipliers(ctx, nodes, rr),
        )
        res = results.result_arrays(table)
    cls = _classify(nodes, res, ctx)
    finished = list(zip(nodes, cls.outcome, res["t_end"], res["hazard_multiplier"]))
    plans = [plan(ctx, *f) for f in finished]
    cut = [truncated(ctx, *f) for f in finished]
    if not store.has(name):
        rows = np.array(
            [(i, c.index) for i, p in enumerate(plans) if p for c in p.children], dtype=np.int64
        )
        rows = rows.reshape(-1, 2)
        child_leaves = [
            np.asarray(x)[rows[:, 0], rows[:, 1]] for x in jax.tree_util.tree_leaves(rr.saved)
        ]
        store.commit(name, table, child_leaves)
    return res, cls, plans, cut, child_leaves


# per batch flown: its nodes, their plans, and their children's start-state leaves
_Flown = list[tuple[list[Node], list[Plan | None], list[np.ndarray]]]


def _fly_group(
    ctx: Context,
    store: results.RunStore,
    name: str,
    nodes: list[Node],
    start: list[np.ndarray],
    done: _Done,
    prog: Progress,
    label: str | None = None,
) -> _Flown:
    """Fly ``nodes`` (start-state leaves aligned) in batches ``{name}_bNNNNN``; ``label`` names
    them in the progress line (default: the first node's depth)."""
    # batches of branches that start close in time end close in time, so a batch stops
    # costing work soon after its branches land (the runner flies a batch to its last end)
    order = sorted(range(len(nodes)), key=lambda i: (nodes[i].t_branch, nodes[i].branch_id))
    nodes, start = [nodes[i] for i in order], [x[np.array(order)] for x in start]
    group = len(done.starts)
    done.starts.append(start)
    done.start_at.update({nd.branch_id: (group, i) for i, nd in enumerate(nodes)})
    bsz, out = ctx.study.run.batch_size, []
    label = label or f"depth {nodes[0].depth}"
    for k in range(0, len(nodes), bsz):
        batch = nodes[k : k + bsz]
        flown = [0]  # branches the simulator reported finished during the call

        def report(n: int, flown=flown) -> None:
            flown[0] += n
            prog.advance(n, label)

        res, cls, plans, cut, child_leaves = _batch(
            ctx, store, f"{name}_b{k // bsz:05d}", batch, [x[k : k + bsz] for x in start], report
        )
        out.append((batch, plans, child_leaves))
        t0 = np.array([nd.t0 for nd in batch])
        done.flown_s.append(float(np.nansum(np.clip(res["t_end"] - t0, 0.0, None))))
        done.nodes += batch
        done.res.append(res)
        done.plans += plans
        done.truncated += cut
        done.outcome.append(cls.outcome)
        done.decided_by.append(cls.decided_by)
        done.exceedance.append(cls.exceedance)
        prog.advance(len(batch) - flown[0], label)
    done.n_flown += len(nodes)
    return out


def _run_level(
    ctx: Context,
    store: results.RunStore,
    level: list[Node],
    start: list[np.ndarray],
    done: _Done,
    prog: Progress,
) -> tuple[list[Node], list[np.ndarray]]:
    """Run one depth (and its refinement rounds); returns the next depth's nodes and their
    start-state leaves, planned from the branches the depth keeps."""
    depth = level[0].depth
    flown = _fly_group(ctx, store, f"d{depth}", level, start, done, prog)
    if depth > 0:
        flown += _refine(ctx, store, depth, done, prog)
    return _children(done, flown)


def _children(done: _Done, flown: _Flown, next_id: int | None = None) -> tuple[list[Node], list[np.ndarray]]:
    """The planned children of the ``flown`` branches that the tree keeps (refinement's
    replaced ones have none), numbered from ``next_id`` (default: on from the largest id
    flown), with their start-state leaves."""
    nxt, nxt_start = [], []
    if next_id is None:
        next_id = max(nd.branch_id for nd in done.nodes) + 1
    for nodes, plans, child_leaves in flown:
        rows, first = [], 0
        for nd, p in zip(nodes, plans):
            n = len(p.children) if p else 0
            if n and nd.branch_id not in done.replaced:
                nxt += [child_node(nd, c, next_id + len(nxt) + j) for j, c in enumerate(p.children)]
                rows += range(first, first + n)
            first += n
        nxt_start.append([x[np.array(rows, dtype=np.int64)] for x in child_leaves])
    leaves = [np.concatenate(parts) for parts in zip(*nxt_start)] if nxt else []
    return nxt, leaves


def _class_mass(done: _Done, depth: int) -> np.ndarray:
    """Probability per flight of each class (per Outcome code) in the tree flown so far, the
    branches of ``depth`` counting whole (their children are not flown yet)."""
    outcome = np.concatenate(done.outcome)
    mass = np.zeros(refine.N_CLASSES)
    for nd, p, o in zip(done.nodes, done.plans, outcome):
        if nd.branch_id not in done.replaced:
            whole = nd.depth == depth or p is None
            mass[o] += nd.abs_probability * (1.0 if whole else p.leaf)
    return mass


def _refine(
    ctx: Context, store: results.RunStore, depth: int, done: _Done, prog: Progress
) -> _Flown:
    """Bound of ``depth`` (kept in ``done.bound``) and, with ``refine``, its rounds of pieces."""
    b, out, rnd = ctx.study.branching, [], 0
    while True:
        nodes, bound, flagged, outcome = _depth_bound(ctx, done, depth)
        done.bound[depth], done.rounds[depth] = bound, rnd
        mass = _class_mass(done, depth)
        met = refine.converged(bound, mass, b.refine_tolerance)
        probe = [nd for nd, p, f in zip(nodes, _probed(ctx, nodes, outcome, mass), flagged) if p and not f]
        split = [] if met else [nd for nd, f in zip(nodes, flagged) if f and nd.child.splits < b.refine_max_splits]
        stop = ("off" if not b.refine
                else None if probe
                else "refine_tolerance reached" if met
                else "refine_max_splits reached" if not split else None)
        if stop:
            done.stopped[depth] = stop
            return out
        rnd += 1
        done.probed += len(probe)
        flown = _all_results(done)
        pieces, start, same = _pieces(ctx, done, split + probe, flown)
        _copy_group(ctx, done, same, flown)
        if pieces:  # else every piece fell below the cutoff
            prog.add_total(len(pieces))
            out += _fly_group(ctx, store, f"d{depth}_r{rnd:02d}", pieces, start, done, prog)


def _probed(ctx: Context, nodes: list[Node], outcome: np.ndarray, class_mass: np.ndarray) -> np.ndarray:
    """Which of ``nodes`` (a depth's kept branches, their Outcome codes ``outcome``) a probe
    splits (det.refine.probed; none without ``refine`` and ``refine_probe``)."""
    b = ctx.study.branching
    if not (b.refine and b.refine_probe):
        return np.zeros(len(nodes), dtype=bool)
    return refine.probed(
        outcome,
        np.array([nd.abs_probability for nd in nodes]),
        np.array([nd.child.splits for nd in nodes]),
        class_mass,
        ctx.study.branching.refine_tolerance,
    )


def _depth_bound(ctx: Context, done: _Done, depth: int) -> tuple[list[Node], np.ndarray, np.ndarray, np.ndarray]:
    """The branches of ``depth`` the tree keeps, its discretisation bound per Outcome code,
    which of them are flagged (det.refine.grid_bound) and their Outcome codes."""
    mode_index = {m.mode_id: i for i, m in enumerate(ctx.modes)}
    outcome = np.concatenate(done.outcome)
    rows = [i for i, nd in enumerate(done.nodes) if nd.depth == depth and nd.branch_id not in done.replaced]
    nodes = [done.nodes[i] for i in rows]
    codes = outcome[rows].astype(np.int64)
    bound, flagged = refine.grid_bound(
        np.array([nd.parent_id for nd in nodes]),
        np.array([mode_index[nd.path[-1].mode_id] for nd in nodes]),
        np.array([nd.child.window.a for nd in nodes]),
        np.array([nd.child.window.b for nd in nodes]),
        codes,
        np.array([nd.abs_probability for nd in nodes]),
    )
    return nodes, bound, flagged, codes


def _resolve(
    ctx: Context, store: results.RunStore, level: list[Node], start: list[np.ndarray], done: _Done,
    prog: Progress, wall0: float,
) -> None:
    """Best-first from the children of depth 1 (``level``, start-state leaves aligned) until the
    study's ``resolve_to`` (det.best_first); what it left queued goes to ``done.unflown``, and
    the depths it flew get their discretisation bound (not refined: their windows are flown in
    probability order, not depth by depth)."""
    b, run = ctx.study.branching, ctx.study.run
    queue, rnd = best_first.Queue(), 0
    queue.push(level, start)
    next_id = max(nd.branch_id for nd in done.nodes + level) + 1  # ids of queued children are taken too
    while True:
        others = tables.unresolved_mass(done)
        why = best_first.stop_reason(queue.mass(), others, b.resolve_to, done.n_flown, b.max_branches,
                                     time.perf_counter() - wall0, b.resolve_budget_s)
        if why:
            break
        n_max = min(run.batch_size, b.max_branches - done.n_flown)
        nodes, leaves = queue.take(b.resolve_to - others, min(least_batch(run.slots, run.devices), n_max), n_max)
        rnd += 1
        prog.add_total(len(nodes))
        flown = _fly_group(ctx, store, f"q{rnd:05d}", nodes, leaves, done, prog, "best-first")
        children, leaves = _children(done, flown, next_id)
        next_id += len(children)
        queue.push(children, leaves)
    done.unflown = queue.nodes()
    for depth in sorted({nd.depth for nd in done.nodes if nd.depth > 1}):
        done.bound[depth], done.rounds[depth] = _depth_bound(ctx, done, depth)[1], 0
        done.stopped[depth] = "best-first (not refined)"
    done.resolve = {"resolve_to": b.resolve_to, "stopped_by": why, "rounds": rnd,
                    "queued_probability": math.fsum(nd.abs_probability for nd in done.unflown),
                    "queued_branches": len(done.unflown), "budget_s": b.resolve_budget_s}
    done.resolve["unresolved_probability"] = tables.unresolved_mass(done)


def _pieces(ctx: Context, done: _Done, split: list[Node], flown: dict[str, np.ndarray]
            ) -> tuple[list[Node], list[np.ndarray], list[tuple[Node, int]]]:
    """Branches flying the three pieces of each of ``split`` (which leave the tree), and their
    start-state leaves: the latest state of the parent's trajectory at or before the piece's
    onset (the parent's own start, or the start of a branch of the same parent). A middle
    piece whose flight is the split branch's own (:func:`_same_flight`) is not among them: it
    comes back as (branch, id of the split branch) in the third list. ``flown``: the results
    of ``done.nodes`` (:func:`_all_results`)."""
    f, cutoff = ctx.study.branching.onset_fraction, ctx.study.branching.probability_cutoff * ctx.weight
    row = {nd.branch_id: i for i, nd in enumerate(done.nodes)}
    points: dict[int, list[tuple[float, int]]] = {}  # parent id: sorted (t0 [s], branch id)
    for nd in done.nodes:
        if nd.depth == split[0].depth:
            points.setdefault(nd.parent_id, []).append((nd.t0, nd.branch_id))
    for pid, pts in points.items():
        pts.append((done.nodes[row[pid]].t0, pid))
        pts.sort()
    hazards, nodes, refs, same = {}, [], [], []
    outcome = np.concatenate(done.outcome)
    next_id = max(row) + 1
    for nd in split:
        parent = done.nodes[row[nd.parent_id]]
        if parent.branch_id not in hazards:
            parent_plan, (modes, channel, rates) = done.plans[row[parent.branch_id]], _eligible(ctx, parent.path)
            hazards[parent.branch_id] = hazard(list(parent_plan.windows), modes, parent_plan.hazard, channel, rates)
        pts = points[parent.branch_id]
        for k, piece in enumerate(split_child(hazards[parent.branch_id], nd.child, f)):
            if parent.abs_probability * piece.probability < cutoff:
                done.refine_pruned.append(parent.abs_probability * piece.probability)
                continue
            branch_id = next_id + len(nodes) + len(same)
            middle = child_node(parent, piece, branch_id, nd.t0) if k == 1 else None
            if middle is not None and _same_flight(ctx, flown, outcome, row[nd.branch_id], middle):
                same.append((middle, nd.branch_id))
                continue
            t0, source = pts[bisect.bisect_right(pts, (piece.window.onset, math.inf)) - 1]
            nodes.append(child_node(parent, piece, branch_id, t0))
            refs.append(done.start_at[source])
        done.replaced.add(nd.branch_id)
    return nodes, _gather(done, refs), same


def _all_results(done: _Done) -> dict[str, np.ndarray]:
    """The simulator results (det.results.result_arrays) of every branch flown, rows aligned
    with ``done.nodes``."""
    return {k: np.concatenate([r[k] for r in done.res]) for k in done.res[0]}


def _same_flight(ctx: Context, res: dict[str, np.ndarray], outcome: np.ndarray, row: int, middle: Node) -> bool:
    """Whether ``middle``, the middle third of the branch in row ``row`` of ``res`` and
    ``outcome`` (:func:`_all_results`; its onset and start state), needs no flight of its own:
    it flies as that branch did, and plans no children whose start states that flight did not
    save. Only without hazard channels, whose window multipliers the flight's hazard trace
    would have to give again for the middle's windows."""
    if ctx.channels:
        return False
    p = plan(ctx, middle, int(outcome[row]), float(res["t_end"][row]), res["hazard_multiplier"][row])
    return p is None or not p.children


def _copy_group(ctx: Context, done: _Done, same: list[tuple[Node, int]], flown: dict[str, np.ndarray]) -> None:
    """Add the middle pieces ``same`` (branch, id of the branch whose flight it is) to ``done``
    with that flight's results (from ``flown``: :func:`_all_results`, taken before the split),
    classified and planned as any branch; nothing is flown."""
    if not same:
        return
    row = {int(i): r for r, i in enumerate(flown["branch_id"])}
    nodes = [nd for nd, _ in same]
    rows = np.array([row[source] for _, source in same], dtype=np.int64)
    res = {k: v[rows] for k, v in flown.items()}
    res["branch_id"] = np.array([nd.branch_id for nd in nodes], dtype=np.int64)
    cls = _classify(nodes, res, ctx)
    finished = list(zip(nodes, cls.outcome, res["t_end"], res["hazard_multiplier"]))
    done.nodes += nodes
    done.res.append(res)
    done.plans += [plan(ctx, *f) for f in finished]
    done.truncated += [truncated(ctx, *f) for f in finished]
    done.outcome.append(cls.outcome)
    done.decided_by.append(cls.decided_by)
    done.exceedance.append(cls.exceedance)
    done.flown_s.append(0.0)
    done.start_at.update({nd.branch_id: done.start_at[source] for nd, source in same})
    done.reused += len(nodes)


def _gather(done: _Done, refs: list[tuple[int, int]]) -> list[np.ndarray]:
    """Start-state leaves (len(refs), ...) of the (group, row) references ``refs``."""
    if not refs:
        return []
    n_leaves = len(done.starts[0])
    return [np.stack([done.starts[g][leaf][r] for g, r in refs]) for leaf in range(n_leaves)]


def _resume_key(study: Study) -> str:
    """What must not change between an interrupted run and its resume: the study, except
    where the results go, how many devices fly the batches and in how many slots (a branch's
    bits are the same in any pool: det.runner.LANES)."""
    run = dataclasses.replace(study.run, devices=1, out_dir=None, slots="auto")
    branching = dataclasses.replace(study.branching, resolve_budget_s=None)  # a resume may extend it
    fixed = dataclasses.replace(study, run=run, branching=branching,
                                uncertainty=dataclasses.replace(study.uncertainty, rate_samples=0))
    return dump_study(fixed).split("\n", 1)[1]


def run_study(
    study: Study,
    simulator: Simulator,
    catalog_modes: list[FaultMode],
    out_dir: Path | str,
    resume: bool = False,
    progress: Progress | None = None,
    then: Callable[[Path], None] | None = None,
) -> Path:
    """Run the whole study into ``out_dir`` (see det.results for the layout); returns ``out_dir``.

    ``resume``: continue an interrupted run in ``out_dir`` (same study), redoing nothing, except
    batches whose parts fail their checksums. ``then(out_dir)`` runs while the folder is still
    locked (the CLI adds its own files). Raises results.RunFolderError if another run holds
    the folder, OSError if it cannot be written (what was committed stays readable).
    """
    wall0 = time.perf_counter()
    out, text = Path(out_dir), dump_study(study)
    ctx = context(study, simulator, catalog_modes)
    with results.RunStore(out, _resume_key(study), resume) as store:
        _fly(ctx, store, progress or make_progress(), out, text, wall0)
        if then is not None:
            then(out)
    return out


def _fly(
    ctx: Context, store: results.RunStore, prog: Progress, out: Path, text: str, wall0: float
) -> None:
    """The study's batches depth by depth, the recorded trajectories and the final tables."""
    study = ctx.study
    done = _Done([], [], [], [], [], [], [], [])
    level, start = _roots(ctx)
    prog.add_total(len(level))
    stages = {"flights": time.perf_counter()}
    queued_from = BEST_FIRST_DEPTH if study.branching.resolve_to else math.inf  # det.best_first
    try:
        while level and level[0].depth < queued_from:
            limit = study.branching.max_branches
            if len(level) > limit:
                raise study.error(
                    "branching.probability_cutoff",
                    f"{len(level)} branches at depth {level[0].depth} "
                    f"exceed max_branches = {limit}: raise the cutoff or max_branches",
                )
            level, start = _run_level(ctx, store, level, start, done, prog)
            if level and level[0].depth < queued_from:
                prog.add_total(len(level))
        if study.branching.resolve_to:
            _resolve(ctx, store, level, start, done, prog, wall0)
        tree = _kept(done)
        stages["recorded_trajectories"] = time.perf_counter()
        _record(ctx, out, tree)
    finally:
        prog.close()
    stages["tables"] = time.perf_counter()
    tables.write(ctx, out, text, tree, store.resumed, wall0, stages)


def _kept(done: _Done) -> _Done:
    """The tree: ``done`` without the branches that refinement replaced by their pieces."""
    keep = np.array([nd.branch_id not in done.replaced for nd in done.nodes])
    cat = lambda parts: [np.concatenate(parts)[keep]]  # noqa: E731
    res = {k: v[keep] for k, v in _all_results(done).items()}
    return dataclasses.replace(
        done,
        nodes=[nd for nd, k in zip(done.nodes, keep) if k],
        res=[res],
        plans=[p for p, k in zip(done.plans, keep) if k],
        truncated=[c for c, k in zip(done.truncated, keep) if k],
        outcome=cat(done.outcome),
        decided_by=cat(done.decided_by),
        exceedance=cat(done.exceedance),
    )


def _roots(ctx: Context) -> tuple[list[Node], list[np.ndarray]]:
    """Depth 0: the nominal flight, or one per parameter sample (weight 1/N each)."""
    phase = ctx.sim.phases()[0].label
    if ctx.draws is None:
        start = [np.asarray(x)[None] for x in jax.tree_util.tree_leaves(ctx.sim.initial_state())]
        return [Node(0, -1, (), (), phase, 1.0, 1.0)], start
    states = hdet.sample_states(ctx.study, ctx.sim, ctx.draws)
    n = len(next(iter(ctx.draws.values())))
    nodes = [Node(i, -1, (), (), phase, 1.0, ctx.weight, sample=i) for i in range(n)]
    return nodes, [np.asarray(x) for x in jax.tree_util.tree_leaves(states)]


def _worst(ctx: Context, done: _Done) -> list[int]:
    """Rows of the nominal flight and of the ``record_worst`` worst branches of each class:
    largest exceedance of the deciding threshold, then most probable, then lowest id."""
    outcome, exceed = np.concatenate(done.outcome), np.concatenate(done.exceedance)
    ab = np.array([nd.abs_probability for nd in done.nodes])
    chosen = [0]
    for cls in (*SURVIVORS, Outcome.CATASTROPHIC, Outcome.SIM_ERROR):
        idx = np.flatnonzero(outcome == int(cls))
        order = np.lexsort((idx, -ab[idx], -exceed[idx]))
        chosen += idx[order[: ctx.study.run.record_worst]].tolist()
    return chosen


def _record(ctx: Context, out: Path, done: _Done) -> None:
    """Rerun the chosen branches (all depths in one batch) with trajectories recorded."""
    chosen, bsz = _worst(ctx, done), ctx.study.run.batch_size
    for k in range(0, len(chosen), bsz):
        nodes = [done.nodes[i] for i in chosen[k : k + bsz]]
        start = _gather(done, [done.start_at[nd.branch_id] for nd in nodes])
        rr = _simulate(ctx, nodes, start, record=np.ones(len(nodes), dtype=bool))
        for nd, series in zip(nodes, rr.timeseries or []):
            results.write_timeseries(out, nd.branch_id, series)

