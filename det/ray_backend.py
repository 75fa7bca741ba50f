"""Branch batches on Ray (DESIGN.md 11): a det.simulator.Simulator whose run() splits the rows of
each call across Ray actors, one per CPU of the cluster.

Each actor is pinned to a core of its node and holds its own simulator, built once by a
picklable ``factory(slots)`` (det.cli: a JaxSimulator with one device and ``slots`` pool slots,
the study's slots shared out between the actors), so it compiles once per study. A call's rows
go to the actors longest remaining flight first, each to the least loaded actor; each actor
flies its share with ``sim.run`` and the results are put back in row order, so the engine gets
the same RunResult as from the local simulator. Within
one compiled program a row's result does not depend on its slot or its neighbours, and
one-device programs of any multiple of det.runner.LANES slots agree with each other (measured
at 16 to 256 slots, sim_jax.linalg): the backends agree bit for bit with a one-device local run.
Two-device programs differ from one-device ones in the last float bits.

Failures: an actor that dies is restarted by Ray (``max_restarts``) and its task re-sent
(``max_task_retries``); a task's rows come back from exactly one successful attempt, so none is
lost or duplicated. Progress: each actor reports the branches it ended to a Ray queue while it
flies; a retried task's reports count only past what its lost attempt had already reported.
"""
from __future__ import annotations

import fcntl
import inspect
import os
import tempfile
import time
import uuid
from collections.abc import Callable
from typing import Any

import jax
import numpy as np
import ray
from ray.util.queue import Empty, Queue

from det.simulator import Phase, RunResult, Simulator
from sim_jax.faults import FaultSet

MAX_RETRIES = 3  # restarts of a lost actor, and re-sends of its task
POLL_S = 0.25  # [s] how often the driver drains the progress queue while the actors fly


_CORE_LOCKS: list = []  # this process's core claim (see _pin_to_free_core)


class RayBackendError(RuntimeError):
    """An actor was lost more often than MAX_RETRIES."""


def _pin_to_free_core() -> int | None:
    """Pin this process to the first core of the node no other actor holds (a flock per core,
    released when the process dies, so a restarted actor can take it again); None if all
    are taken (more actors than cores: the scheduler shares them)."""
    for core in sorted(os.sched_getaffinity(0)):
        handle = open(os.path.join(tempfile.gettempdir(), f"uam-det-ray-core{core}.lock"), "w")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        _CORE_LOCKS.append(handle)  # kept open for the life of the process
        os.sched_setaffinity(0, {core})
        return core
    return None


class SimActor:
    """One pinned worker holding a simulator (the Ray actor class is made in RaySimulator)."""

    def __init__(self, factory: Callable[[int], Simulator], slots: int, progress: Queue,
                 cache_dir: str | None):
        # pinned before JAX starts its threads here, so all of them share the one core (the XLA
        # flags stay the driver's, so the actors find its compiled programs in the cache)
        self.core = _pin_to_free_core()
        if cache_dir:
            jax.config.update("jax_compilation_cache_dir", cache_dir)
            jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
        self.incarnation = uuid.uuid4().hex  # a restarted actor has a new one
        self.sim = factory(slots)
        self.progress = progress
        self.draws_key: int | None = None  # parameter draws the simulator flies (parameter_samples)

    def facts(self) -> dict:
        """What the driver serves without flying: mission times, phases, shapes, manifest, and
        this incarnation of the actor."""
        sim = self.sim
        describe = getattr(sim, "describe", None)
        return {
            "incarnation": self.incarnation,
            "mission_time_s": sim.mission_time_s,
            "horizon_s": sim.horizon_s,
            "dt_s": getattr(sim, "dt_s", None),
            "phases": sim.phases(),
            "initial_state": sim.initial_state(),
            "empty_fault": sim.empty_faults(1),
            "describe": None if describe is None else describe(),
            "hazard_channels": tuple(getattr(sim, "hazard_channels", ())),
        }

    def parameter_samples(self, draws: tuple[int, dict]):
        """Fly the parameter samples ``draws`` = (key, {quantity: (N,)}) from now on; their
        initial states (leaves (N, ...))."""
        self.draws_key = draws[0]
        return self.sim.parameter_samples(draws[1])

    def run(self, task: tuple, states, t0, faults, save_times, record, samples=None,
            draws: tuple[int, dict] | None = None) -> tuple[str, RunResult, float]:
        """Fly one share of a call; progress goes to the queue tagged (task, incarnation).
        ``samples``: each row's parameter sample, of the study's ``draws`` (given with every
        call, so that a restarted actor sets them again). Returns (incarnation, result, seconds
        spent flying)."""
        args, kwargs = (states, t0, faults, save_times, record), {}
        if samples is not None:
            if self.draws_key != draws[0]:
                self.parameter_samples(draws)
            kwargs["samples"] = samples
        if "on_progress" in inspect.signature(self.sim.run).parameters:
            kwargs["on_progress"] = lambda n: self.progress.put((task, self.incarnation, int(n)))
        t = time.perf_counter()
        res = self.sim.run(*args, **kwargs)
        return self.incarnation, res, time.perf_counter() - t


class RaySimulator:
    """det.simulator.Simulator flying each call's rows on a pool of Ray actors."""

    def __init__(self, factory: Callable[[int | str], Simulator], slots: int | str = 1024,
                 actors: int | None = None, address: str | None = None,
                 cache_dir: str | None = None):
        """factory(slots): builds one actor's simulator (picklable). slots: pool slots of the
        whole cluster, shared out between the actors, or "auto": each actor sizes each call's
        pool from its share of the rows (det.pool_size). actors: how many (default: one per CPU
        of the cluster). address: of a running cluster ("auto": the one this node joined;
        None: a local one started here, unless Ray is already initialised in this process).
        cache_dir: JAX's persistent compilation cache for the actors (default: the driver's)."""
        if not ray.is_initialized():
            try:
                ray.init(address=address, include_dashboard=False, log_to_driver=False)
            except ConnectionError as err:
                raise ConnectionError(f"cannot reach the Ray cluster at {address}: {err}") from err
        cpus = int(ray.cluster_resources().get("CPU", 0))
        n = actors or max(1, cpus)
        if n > cpus:
            raise ValueError(f"{n} actors asked for, but the Ray cluster has {cpus} CPUs")
        cache_dir = cache_dir or jax.config.jax_compilation_cache_dir
        self._queue = Queue(actor_options={"num_cpus": 0})
        remote = ray.remote(num_cpus=1, max_restarts=MAX_RETRIES, max_task_retries=MAX_RETRIES)
        cls = remote(SimActor)
        per_actor = slots if slots == "auto" else -(-slots // n)
        self.actors = [cls.remote(factory, per_actor, self._queue, cache_dir) for _ in range(n)]
        every = ray.get([a.facts.remote() for a in self.actors])
        facts = every[0]
        self.mission_time_s, self.horizon_s = facts["mission_time_s"], facts["horizon_s"]
        self._draws: tuple[int, dict] | None = None  # parameter samples flown (parameter_samples)
        self.dt_s, self._facts = facts["dt_s"], facts
        self.calls = 0
        self.rows_per_actor = np.zeros(n, np.int64)  # live rows each actor has flown
        self.busy_s = np.zeros(n)  # [s] time each actor spent in its simulator's run()
        self.wait_s = 0.0  # [s] time run() waited for the actors (bench/bench_ray.py)
        self.critical_s = 0.0  # [s] per call, the busiest actor's time, summed over the calls
        self.reflown = 0  # shares flown again after their actor was lost mid-flight
        # each actor's incarnations seen, from its start on (>1: it was restarted)
        self.incarnations: list[set[str]] = [{f["incarnation"]} for f in every]

    def close(self) -> None:
        """End the actors and the progress queue (their CPUs return to the cluster)."""
        for actor in self.actors:
            ray.kill(actor, no_restart=True)
        self._queue.shutdown()

    # -- Simulator protocol -------------------------------------------------------------------
    def phases(self) -> list[Phase]:
        return list(self._facts["phases"])

    def initial_state(self) -> Any:
        return self._facts["initial_state"]

    def empty_faults(self, n: int) -> FaultSet:
        return jax.tree.map(lambda a: np.repeat(a, n, axis=0), self._facts["empty_fault"])

    def describe(self) -> dict:
        return dict(self._facts["describe"] or {})

    @property
    def hazard_channels(self) -> tuple:
        return self._facts["hazard_channels"]

    def parameter_samples(self, values: dict[str, np.ndarray]):
        """Initial states of the parameter samples (det.runner.JaxSimulator.parameter_samples),
        from one actor; every actor flies the same draws (they go with each call)."""
        self._draws = (self._draws[0] + 1 if self._draws else 0, values)
        return ray.get(self.actors[0].parameter_samples.remote(self._draws))

    def run(self, states, t0, faults: FaultSet, save_times, record=None,
            on_progress=None, samples=None) -> RunResult:
        t0 = np.asarray(t0)
        shares = _shares(np.maximum(self.horizon_s - t0, 0.0), len(self.actors))
        self.calls += 1
        sel = lambda tree, i: jax.tree.map(lambda a: np.asarray(a)[i], tree)  # noqa: E731
        refs, live = {}, {}
        for j, rows in enumerate(shares):
            if len(rows):
                task = (self.calls, j)
                rec = None if record is None else np.asarray(record)[rows]
                rows_samples = None if samples is None else np.asarray(samples)[rows]
                refs[task] = self.actors[j].run.remote(
                    task, sel(states, rows), t0[rows], sel(faults, rows),
                    np.asarray(save_times)[rows], rec, rows_samples, self._draws)
                live[task] = int(np.sum(t0[rows] < self.horizon_s))
        t = time.perf_counter()
        results, busy = self._gather(refs, live, on_progress)
        self.wait_s += time.perf_counter() - t
        self.critical_s += max(busy)
        flown = [(results[(self.calls, j)], r) for j, r in enumerate(shares) if len(r)]
        rec = np.zeros(len(t0), bool) if record is None else np.asarray(record, bool)
        return _merge([p for p, _ in flown], [r for _, r in flown], rec)

    # -- helpers ------------------------------------------------------------------------------
    def _gather(self, refs: dict, live: dict, on_progress) -> tuple[dict, list[float]]:
        """Wait for every task, forwarding the actors' progress; (results by task, the tasks'
        flying times [s])."""
        reported = dict.fromkeys(refs, 0)  # forwarded so far per task (at most its live rows)
        sent: dict[tuple, int] = {}  # per (task, incarnation): what that attempt reported
        pending, by_ref, out, busy = list(refs.values()), {r: t for t, r in refs.items()}, {}, []

        def drain() -> None:
            while True:
                try:
                    task, inc, n = self._queue.get_nowait()
                except Empty:
                    return
                if task not in reported:  # an attempt of an earlier call, finished since
                    continue
                sent[task, inc] = sent.get((task, inc), 0) + n
                delta = min(sent[task, inc], live[task]) - reported[task]
                if delta > 0 and on_progress is not None:
                    reported[task] += delta
                    on_progress(delta)

        while pending:
            ready, pending = ray.wait(pending, num_returns=len(pending), timeout=POLL_S)
            for ref in ready:
                task = by_ref[ref]
                try:
                    inc, res, busy_s = ray.get(ref)
                except ray.exceptions.RayActorError as err:
                    raise RayBackendError(
                        f"ray actor {task[1]} was lost more than {MAX_RETRIES} times: {err}"
                    ) from err
                out[task] = res
                drain()  # this attempt's reports, before asking whether a lost one reported
                self.reflown += any(t == task and i != inc for t, i in sent)
                self.incarnations[task[1]].add(inc)
                self.rows_per_actor[task[1]] += live[task]
                self.busy_s[task[1]] += busy_s
                busy.append(busy_s)
            drain()
        return out, busy


def _shares(remaining: np.ndarray, n: int) -> list[np.ndarray]:
    """Row indices per actor: rows by remaining flight time [s], longest first, each to the
    actor with the least flight time so far (ties: lowest row, lowest actor); each share in
    row order."""
    load, shares = np.zeros(n), [[] for _ in range(n)]
    for i in np.lexsort((np.arange(len(remaining)), -remaining)):
        j = int(np.argmin(load))
        shares[j].append(i)
        load[j] += remaining[i]
    return [np.sort(np.array(s, dtype=np.int64)) for s in shares]


def _merge(parts: list[RunResult], rows: list[np.ndarray], record: np.ndarray) -> RunResult:
    """One RunResult of the call's rows from the actors' parts (part k holds rows[k], in that
    order); the recorded rows' trajectories in row order."""
    n = len(record)

    def put(*leaves):
        out = np.empty((n,) + np.shape(leaves[0])[1:], np.asarray(leaves[0]).dtype)
        for r, leaf in zip(rows, leaves):
            out[r] = leaf
        return out

    series = None
    if any(p.timeseries is not None for p in parts):
        recorded = [(int(i), s) for r, p in zip(rows, parts) for i, s in
                    zip(r[record[r]], p.timeseries or [])]
        series = [s for _, s in sorted(recorded, key=lambda x: x[0])]
    hazard = parts[0].hazard is not None
    return RunResult(
        metrics={k: put(*(p.metrics[k] for p in parts)) for k in parts[0].metrics},
        finite=put(*(p.finite for p in parts)),
        landed=put(*(p.landed for p in parts)),
        mitigation=put(*(p.mitigation for p in parts)),
        saved=jax.tree.map(put, *(p.saved for p in parts)),
        timeseries=series,
        hazard_t=put(*(p.hazard_t for p in parts)) if hazard else None,
        hazard=put(*(p.hazard for p in parts)) if hazard else None,
    )
