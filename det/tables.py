"""The run's tables and manifest, from its finished tree (det.engine): branches, events,
summary, modes and exposure as Parquet, the study as resolved, and manifest.json last, which
marks the run complete (docs/parquet.md); and the probability accounting they rest on: leaves,
pruned, truncated and errored mass."""

from __future__ import annotations

import math
import platform
import time
from pathlib import Path
from typing import TYPE_CHECKING

import jax
import numpy as np
import pyarrow as pa

from det import hdet, refine, results
from det.classify import mitigation_names, outcome_names
from det.outcomes import Outcome
from det.schema import METRICS
from det.simulator import Simulator
from det.summary import summary_table
from det.uncertainty import rate_uncertainty

if TYPE_CHECKING:
    from det.engine import Context, _Done

SUM_TOLERANCE = 1e-6  # |sum of leaves + pruned - 1| allowed


def write(
    ctx: Context, out: Path, text: str, done: _Done, resumed: bool, wall0: float, marks: dict[str, float]
) -> None:
    """Final tables from the finished branches; the manifest last (it marks the run complete),
    with the engine's wall time since ``wall0`` and the stages' durations (``marks``: their
    perf_counter starts)."""
    res = _concat(done)
    leaf, pruned, total = _leaves(done)
    outcome = np.concatenate(done.outcome)
    labels = [" > ".join(m.label for m in nd.path) or "no fault" for nd in done.nodes]
    summary = summary_table(outcome, leaf, labels, pruned, ctx.sim.mission_time_s, _bound(done), truncated_mass(done))
    branches = _branches(ctx, done, res, leaf)
    results.write_parquet(out / "branches.parquet", branches)
    results.write_parquet(out / "events.parquet", _events(done))
    results.write_parquet(out / "summary.parquet", summary)
    results.write_parquet(out / "modes.parquet", _modes(ctx))
    results.write_parquet(out / "exposure.parquet", _exposure(done))
    results.write_text(out / "study.toml", text)
    manifest = {**_described(ctx.sim), **_manifest(ctx, done, res, leaf, pruned, total)}
    manifest.update(_uncertainty(ctx, out))
    if ctx.draws is not None:
        pruned_by = np.zeros(len(next(iter(ctx.draws.values()))))
        for nd, branch_plan in zip(done.nodes, done.plans):
            pruned_by[nd.sample] += nd.abs_probability * branch_plan.pruned if branch_plan else 0.0
        for nd in done.unflown:
            pruned_by[nd.sample] += nd.abs_probability
        manifest.update(hdet.write_tables(out, ctx.study, ctx.draws, branches, pruned_by, ctx.sim.mission_time_s))
    results.write_json(
        out / "manifest.json",
        {**manifest, "resumed": resumed, "wall_time_s": time.perf_counter() - wall0,
         "stage_seconds": _durations(marks, wall0)},
    )


def _manifest(
    ctx: Context, done: _Done, res: dict, leaf: np.ndarray, pruned: float, total: float
) -> dict:
    sim, outcome = ctx.sim, np.concatenate(done.outcome)
    depths = np.array([nd.depth for nd in done.nodes])
    branch_s = math.fsum(done.flown_s)  # all branches flown; diverged ones: unknown
    dt = getattr(sim, "dt_s", None)
    err = outcome == int(Outcome.SIM_ERROR)
    return {
        "study": ctx.study.study.name,
        "vehicle": ctx.study.vehicle.variant,
        "design": dict(ctx.study.vehicle.design),
        "mission": ctx.study.mission.name,
        "seed": ctx.study.study.seed,
        "complete": True,
        "n_modes": len(ctx.modes),
        "n_windows": len(ctx.grid),
        "mission_time_s": sim.mission_time_s,
        "horizon_s": sim.horizon_s,
        "batch_size": ctx.study.run.batch_size,
        "devices": ctx.study.run.devices,
        "n_branches": len(done.nodes),
        "n_flown": done.n_flown,
        "discretisation_bound": {
            Outcome(k).name.lower(): float(v) for k, v in enumerate(_bound(done))
        },
        "resolve": done.resolve or None,
        "refine": {
            "on": ctx.study.branching.refine,
            "rounds_per_depth": {int(d): r for d, r in done.rounds.items()},
            "stopped_by": {int(d): r for d, r in done.stopped.items()},
            "replaced": len(done.replaced),
            "probed": done.probed,
            "reused": done.reused,
        },
        "branches_per_depth": {int(d): int(np.sum(depths == d)) for d in np.unique(depths)},
        "leaves_per_outcome": {
            Outcome(c).name.lower(): int(np.sum((outcome == c) & (leaf > 0)))
            for c in np.unique(outcome)
        },
        "probability_total": total,
        "pruned_probability": pruned,
        "truncated_probability": truncated_mass(done),
        "covered_probability": math.fsum(leaf[~err]),
        "errored_probability": math.fsum(leaf[err]),
        "branch_seconds": branch_s,
        "branch_steps": None if dt is None else round(branch_s / dt),
        "versions": _versions(),
    }


def _leaves(done: _Done) -> tuple[np.ndarray, float, float]:
    """Leaf probability of every branch, the pruned mass, and their checked total."""
    ab = np.array([nd.abs_probability for nd in done.nodes])
    leaf = ab * np.array([1.0 if p is None else p.leaf for p in done.plans])
    pruned = pruned_mass(done)
    total = math.fsum(leaf) + pruned
    if abs(total - 1.0) > SUM_TOLERANCE:
        raise RuntimeError(f"leaf probabilities plus pruned mass sum to {total!r}, not 1")
    return leaf, pruned, total


def pruned_mass(done: _Done) -> float:
    """Probability per flight of the children not flown: below the cutoff (planned children and
    refined pieces) and, best-first, those left queued."""
    return math.fsum([nd.abs_probability * p.pruned for nd, p in zip(done.nodes, done.plans)
                      if p and nd.branch_id not in done.replaced]
                     + done.refine_pruned + [nd.abs_probability for nd in done.unflown])


def truncated_mass(done: _Done) -> float:
    """Probability per flight of the further faults the depth limit left unflown (:func:`truncated`)."""
    return math.fsum(nd.abs_probability * c.probability for nd, c in zip(done.nodes, done.truncated)
                     if c is not None and nd.branch_id not in done.replaced)


def errored_mass(done: _Done) -> float:
    """Probability per flight of the branches whose numerics diverged (they have no children)."""
    err = np.concatenate(done.outcome) == int(Outcome.SIM_ERROR)
    return math.fsum(nd.abs_probability for nd, e in zip(done.nodes, err) if e and nd.branch_id not in done.replaced)


def unresolved_mass(done: _Done) -> float:
    """Probability per flight no class holds for sure: pruned, truncated and errored."""
    return pruned_mass(done) + truncated_mass(done) + errored_mass(done)


def _bound(done: _Done) -> np.ndarray:
    """Discretisation bound per Outcome code [1/flight]: summed over the depths (det.refine)."""
    return np.sum([np.zeros(refine.N_CLASSES), *done.bound.values()], axis=0)


def _concat(done: _Done) -> dict[str, np.ndarray]:
    return {k: np.concatenate([r[k] for r in done.res]) for k in done.res[0]}


def _branches(ctx: Context, done: _Done, res: dict[str, np.ndarray], leaf: np.ndarray) -> pa.Table:
    nodes = done.nodes
    parents = {nd.parent_id for nd in nodes}
    cols = {
        "branch_id": [nd.branch_id for nd in nodes],
        "parent_id": [nd.parent_id for nd in nodes],
        "depth": [nd.depth for nd in nodes],
        "fault_path": [[m.event(t).name for m, t in zip(nd.path, nd.onsets)] for nd in nodes],
        "t_branch": [nd.t_branch for nd in nodes],
        "phase": [nd.phase for nd in nodes],
        "probability": [nd.probability for nd in nodes],
        "abs_probability": [nd.abs_probability for nd in nodes],
        "outcome": outcome_names(np.concatenate(done.outcome)),
        "decided_by": list(np.concatenate(done.decided_by)),
        "mitigation": mitigation_names(res["mitigation"]),
        "is_leaf": [nd.branch_id not in parents for nd in nodes],
        **{m: res[m] for m, _, _ in METRICS},
        "leaf_probability": leaf,
    }
    if ctx.draws is None:
        return pa.table(cols, schema=results.BRANCHES)
    return pa.table({**cols, "sample": [nd.sample for nd in nodes]}, schema=results.BRANCHES_SAMPLED)


def _events(done: _Done) -> pa.Table:
    rows = []
    for nd in (nd for nd in done.nodes if nd.depth):
        m, ev = nd.path[-1], nd.path[-1].event(nd.onsets[-1])
        rows.append(
            {
                "branch_id": nd.branch_id,
                "component": m.slot_label,
                "effect": ev.effect.name.lower(),
                "magnitude": ev.magnitude,
                "duration": ev.duration,
                "time": ev.onset,
                "mode_id": m.mode_id,
                "window_start": nd.child.window.a,
                "window_end": nd.child.window.b,
            }
        )
    return pa.Table.from_pylist(rows, schema=results.schema.EVENTS)


def _modes(ctx: Context) -> pa.Table:
    """The catalog modes the tree was flown for, each with the flown (merged) mode it is in."""
    rows = [
        {
            "mode_id": m.mode_id,
            "flown_mode_id": flown.mode_id,
            "slot": m.slot_label,
            "label": m.label,
            "phases": None if m.phases is None else sorted(m.phases),
            "rate_id": m.rate_key,
            "rate_per_h": m.rate_per_h,
            "error_factor": m.error_factor,
            "source": m.source,
            "hazard": m.hazard.label,
            "hazard_channel": ctx.channel[flown.mode_id],
        }
        for flown, group in zip(ctx.modes, ctx.groups)
        for m in group
    ]
    return pa.Table.from_pylist(rows, schema=results.schema.MODES)


def _exposure(done: _Done) -> pa.Table:
    """The windows each planned branch's children were planned over, and those a branch at the
    depth limit would have branched over (``truncated``), for det.uncertainty; built column by
    column (the fine study's are 246,466 rows)."""
    planned = [(nd.branch_id, p) for nd, p in zip(done.nodes, done.plans) if p is not None]
    cuts = [(nd.branch_id, c) for nd, c in zip(done.nodes, done.truncated) if c is not None]
    cut = np.r_[np.zeros(len(planned), bool), np.ones(len(cuts), bool)]
    spans = planned + cuts  # every branch with windows: its plan, or its depth-limit cut
    n = np.array([len(p.windows) for _, p in spans], dtype=np.int64)
    first = np.repeat(np.cumsum(n) - n, n)
    windows = [w for _, p in spans for w in p.windows]
    mult = [np.zeros((k, 0)) if p.hazard is None else np.asarray(p.hazard, np.float64)
            for k, (_, p) in zip(n, spans)]
    per_row = np.repeat([m.shape[1] for m in mult], n)
    values = pa.array(np.concatenate([m.ravel() for m in mult] + [np.zeros(0)]), pa.float64())
    cols = [
        pa.array(np.repeat([b for b, _ in spans], n).astype(np.int64)),
        pa.array((np.arange(n.sum()) - first).astype(np.int32)),
        pa.array([w.phase for w in windows], pa.string()),
        pa.array([w.a for w in windows], pa.float64()),
        pa.array([w.b for w in windows], pa.float64()),
        pa.ListArray.from_arrays(pa.array(np.r_[0, np.cumsum(per_row)].astype(np.int32)), values),
        pa.array(np.repeat(cut, n)),
    ]
    return pa.Table.from_arrays(cols, schema=results.schema.EXPOSURE)


def _uncertainty(ctx: Context, out: Path) -> dict:
    """Rate-uncertainty tables of the finished tree when the study asks for samples; the
    manifest entries saying how many and how long they took."""
    n = ctx.study.uncertainty.rate_samples
    if not n:
        return {}
    t0 = time.perf_counter()
    bands, ranking = rate_uncertainty(out, n, ctx.study.study.seed, ctx.sim.mission_time_s)
    results.write_parquet(out / "uncertainty.parquet", bands)
    results.write_parquet(out / "uncertainty_importance.parquet", ranking)
    return {"rate_samples": n, "uncertainty_wall_s": time.perf_counter() - t0}


def _described(sim: Simulator) -> dict:
    """What an optional ``sim.describe()`` adds to the manifest (vehicle parameters, maps);
    the engine's own keys take precedence."""
    describe = getattr(sim, "describe", None)
    return {} if describe is None else dict(describe())


def _versions() -> dict[str, str]:
    return {
        "python": platform.python_version(),
        "jax": jax.__version__,
        "numpy": np.__version__,
        "pyarrow": pa.__version__,
    }


def _durations(marks: dict[str, float], wall0: float) -> dict[str, float]:
    """Seconds spent in each stage, from the perf_counter marks at their starts to now (set-up:
    from the engine's start to the first flight)."""
    names, t = ["set_up", *marks], [wall0, *marks.values(), time.perf_counter()]
    return {n: round(b - a, 3) for n, a, b in zip(names, t[:-1], t[1:])}
