"""The work a study plans, known before its first branch flies: branches per depth, their
branch-steps, the wall time that takes at this machine's rate, and the budget
(``[run] max_branch_steps``) that refuses a plan too large to finish.

The plan is the engine's own (det.engine.plan on the nominal flight's windows), with every
hazard multiplier at 1 (the loads are known only once the branches fly). Depth 1 is then the
count the engine flies; a deeper depth is at most its count were every branch above it to
survive its fault (the engine plans children only of survivors), and refinement rounds add
pieces on top. A branch's steps run from its onset to the nominal mission's end: a branch that
lands off-plan flies fewer, a long divert more.

The planned steps are thus an upper estimate (the flagship plans 26.2 M and flies 8.5 M: most
faulted branches divert to a nearer vertiport or land now), so the wall time is estimated from
planned steps per second of engine wall time, as measured by the last run of the same vehicle
on this machine with as many devices (remembered in ``$UAM_DET_CACHE/rates.json``, default
``~/.cache/uam-det``, from the manifest's ``planned`` entry): that rate holds the ratio of
flown to planned steps, the compile and the machine's speed. Before the first such run the
flagship's stands in, and the estimate says so.
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

from det import engine
from det.outcomes import Outcome
from det.results import write_json
from det.simulator import Simulator
from det.study import Study
from det.tree import may_pass
from fault_catalog.modes import FaultMode
from vehicles.disk_cache import cache_dir

REFERENCE_RATE = 7.4e5
"""[planned branch-steps/s of engine wall time] The flagship (studies/quad_electric.toml, 256
slots x 2 devices) on the project's 2-core machine, cold (its pool program compiled in the run):
26.2 M planned, 8.5 M flown, engine 35.6 s (2026-12-22)."""


@dataclass(frozen=True)
class Workload:
    """A study's planned work (module docstring)."""

    branches: tuple[int, ...]  # per depth 1, 2, ...: depth 1 exact, deeper ones at most
    complete: bool  # False: counting stopped at a depth above max_branches (the engine refuses it)
    branch_steps: float  # of every branch counted, each from its onset to the mission's end

    @property
    def total(self) -> int:
        return sum(self.branches)

    def describe(self) -> str:
        """One line: the branches per depth and the branch-steps."""
        depths = [f"depth 1: {self.branches[0]:,}"] + [
            f"depth {d}: at most {n:,}" for d, n in enumerate(self.branches[1:], 2)]
        more = "" if self.complete else "; deeper depths not counted"
        return (f"{'at most ' if len(self.branches) > 1 else ''}{self.total:,} branches "
                f"({', '.join(depths)}{more}), up to {self.branch_steps / 1e6:,.1f} M branch-steps")

    def manifest_entry(self) -> dict:
        """The manifest's ``planned`` entry (read back by :func:`remember_rate`)."""
        return {"branches_per_depth": {d: n for d, n in enumerate(self.branches, 1)},
                "complete": self.complete, "branch_steps": round(self.branch_steps)}


def planned(study: Study, sim: Simulator, catalog_modes: list[FaultMode]) -> Workload:
    """The work ``study`` plans on ``sim`` (after its set-up: the windows need the nominal
    flight's phase times), before anything flies."""
    ctx = engine.context(study, sim, catalog_modes)
    roots = 1 if ctx.draws is None else len(next(iter(ctx.draws.values())))
    dt = float(getattr(sim, "dt_s", 0.05))
    end, limit = sim.mission_time_s, study.branching.max_branches
    level = [engine.Node(0, -1, (), (), "", 1.0, ctx.weight)]
    counts: list[int] = []
    seconds: list[float] = []
    cutoff = study.branching.probability_cutoff * ctx.weight
    widest = max((ctx.peak_rate[w.phase] * (w.b - w.a) for w in ctx.grid), default=0.0)
    while level:
        nxt = []
        for nd in level:
            if nd.depth and not may_pass(nd.abs_probability * widest, cutoff):
                continue  # no child of it can reach the cutoff (det.tree.may_pass): nothing to plan
            ones = [1.0] * (len(ctx.windows(nd)) * len(ctx.channels))
            p = engine.plan(ctx, nd, Outcome.MINOR if nd.depth else Outcome.NONE, end, ones)
            nxt += [engine.child_node(nd, c, 0) for c in (p.children if p else ())]
        if not nxt:
            break
        counts.append(roots * len(nxt))
        seconds.append(roots * math.fsum(max(end - nd.t0, 0.0) for nd in nxt))
        if counts[-1] > limit:
            break
        level = nxt
    complete = not counts or counts[-1] <= limit
    if study.branching.resolve_to is not None:
        return _best_first(counts, seconds, limit, complete, dt)
    return Workload(tuple(counts), complete, math.fsum(seconds) / dt)


def _best_first(counts: list[int], seconds: list[float], limit: int, complete: bool, dt: float) -> Workload:
    """Best-first (``resolve_to``) flies depth 1 whole and then at most ``max_branches`` in all:
    the deeper depths' counts (and their branch-steps, pro rata) are capped to that."""
    room = max(limit - (counts[0] if counts else 0), 0)
    deeper = sum(counts[1:])
    if deeper <= room:
        return Workload(tuple(counts), complete, math.fsum(seconds) / dt)
    share = room / deeper
    capped = counts[:1] + [int(n * share) for n in counts[1:]]
    return Workload(tuple(capped), True, (seconds[0] + share * math.fsum(seconds[1:])) / dt)


def _rates_path() -> Path:
    return cache_dir() / "rates.json"


def _key(vehicle: str, devices: int) -> str:
    return f"{vehicle} devices={devices}"


def remembered_rate(vehicle: str, devices: int) -> tuple[float, str]:
    """(branch-steps/s, where it comes from) for an estimate (module docstring)."""
    try:
        entry = json.loads(_rates_path().read_text())[_key(vehicle, devices)]
        return float(entry["rate"]), f"{vehicle}'s last run on this machine ({entry['date']})"
    except (OSError, ValueError, KeyError, TypeError):
        return REFERENCE_RATE, "estimate: the flagship's rate on a 2-core machine; no run of this vehicle here yet"


def remember_rate(manifest: dict) -> None:
    """Keep a finished run's planned steps per engine second for the next estimate (nothing if
    it planned nothing, was resumed, or the cache cannot be written: the estimate is a
    convenience)."""
    steps, wall = manifest.get("planned", {}).get("branch_steps"), manifest.get("wall_time_s")
    if not steps or not wall or manifest.get("resumed"):
        return
    path = _rates_path()
    try:
        rates = json.loads(path.read_text()) if path.exists() else {}
        rates[_key(manifest["vehicle"], int(manifest["devices"]))] = {
            "rate": steps / wall, "date": time.strftime("%Y-%m-%d"), "study": manifest.get("study")}
        path.parent.mkdir(parents=True, exist_ok=True)
        write_json(path, rates)
    except (OSError, ValueError, TypeError):
        pass


def check_budget(study: Study, work: Workload, rate: float) -> None:
    """Refuse a plan above ``[run] max_branch_steps`` (a StudyError at that key)."""
    budget = study.run.max_branch_steps
    if work.branch_steps > budget:
        need = f"{work.branch_steps:.3g} branch-steps" + ("" if work.complete else " and more")
        raise study.error(
            "run.max_branch_steps",
            f"the plan needs {need} ({work.describe()}), more than max_branch_steps = {budget:.3g} "
            f"(about {budget / rate / 3600:.1f} h at {rate:,.0f} planned branch-steps/s): raise it in [run], "
            "or plan less (branching.intervals, probability_cutoff, max_depth)")


def estimate_line(work: Workload, rate: float, source: str) -> str:
    """What ``det run`` prints before flying."""
    return (f"planned: {work.describe()}; about {_duration(work.branch_steps / rate)} at "
            f"{rate:,.0f} planned branch-steps/s ({source})")


def _duration(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"
