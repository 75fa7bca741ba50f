"""The DET's simulator (det.simulator.Simulator) on sim_jax: one compiled program per study.

Branches are flown in calls of a fixed number of chunks (fixed shapes: nothing recompiles) until
every branch of the batch has ended. With several host devices the batch axis is split across
them with ``shard_map`` (DESIGN.md 10: two host devices use both cores). Sampled parameters
(hybrid DET) fly in the same calls: each row carries its sample's values of the params leaves
the samples change (sim_jax.simulate rows).
"""
from __future__ import annotations

import time
from functools import cache, partial

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec as P

from det import pool_size
from det.parameters import ParameterError
from det.simulator import Phase, RunResult
from det.timeseries import frame
from sim_jax import atmosphere, packing, simulate
from sim_jax import hazard as hz
from sim_jax.faults import FaultSet, fault_set, stack
from sim_jax.metrics import fresh_metrics
from sim_jax.mission import Kind
from sim_jax.vehicle import VehicleState
from vehicles import build, describe, parameter_samples, registry

CHUNK_STEPS = 20  # steps between save checks (1 s at dt 0.05 s)
CALL_CHUNKS = 100  # chunks per compiled call
RECORD_EVERY = CHUNK_STEPS  # record one sample per chunk: the samples are the saves' candidates
LANES = 16  # a pool's slots per device are a multiple of this: XLA's CPU code flies the last
# slot of a 4-, 8- or 12-slot program with other last float bits than the others (the same faulted
# row in every slot, 2026-12-18, AVX-512 and AVX2 alike), while at 16, 32, 48, 64, 128 and 256
# slots every slot gives the same bits and the programs agree with each other; so a row's result
# does not depend on the slot it is refilled into, nor on the pool it drains into or the Ray
# actor that flies it
RECORD_NARROW = 8  # up to 7 recorded branches a device fly in an 8-slot recording program, its
# last slot padding: slots 0-6 give the pool's bits, and the set-up's nominal flight costs 3.3-3.6
# s there against 5.0-5.6 s at 16 slots (2026-12-18); more fly in multiples of LANES
RECORD_CALL = 300  # samples per compiled recording call
REFILL_FRACTION = 16  # a call returns to have its slots refilled once 1/REFILL_FRACTION have ended
# (the fine study's engine, programs compiled, one process, alternating: 4: 93.6 s in 66 calls,
# 88.8 % of slot-steps live; 8: 94.7 / 86.0 s, 102 calls, 93.1 %; 16: 85.8 / 82.3 s, 164 calls,
# 95.2 %; 32: 75.3 / 79.0 s against 16's 78.7 s, 264 calls, 96.9 %: a call's fixed cost, ~8 ms
# on the device (calls of 1 to 100 chunks) and its refill, costs less than slots left idle until
# a quarter had ended; the flagship's 256 slots 15.4 / 17.6 -> 15.4 / 18.6 s. When the saves
# returned calls early, at 365-450 calls, 8 was slower than 4)
SAVE_WINDOW = 16  # save times a pool slot carries into a call (it returns before one could fill up)
POOL_SHRINK = 8  # a pool drains into one of 1/POOL_SHRINK its slots once nothing waits ...
MIN_POOL = 128  # ... down to this many slots: a drain pool is a second program (~10 s to compile
# cold) and pays only where the tail is long: at 768 slots the fine study's last 96 branches flew
# 2 calls, 1.9 s, in the big pool (bench/README.md), so pools under 1,024 slots do not drain
AXIS = "b"  # the device mesh's axis: a batch's rows are split along it


class JaxSimulator:
    """A vehicle on a mission, ready to fly batches of branches."""

    def __init__(self, vehicle: str, mission: str, batch_size: int | str = 1024, devices: int = 1,
                 dt: float = 0.05, wind: atmosphere.WindParams | None = None, horizon_margin_s: float = 600.0,
                 hazard_channels: tuple = ()):
        """batch_size: the pool's slots (rounded up to LANES a device), or "auto": each call's
        own (pool_slots). hazard_channels: (Component, slot, fault_catalog.hazard.Hazard) the
        carry integrates."""
        self.spec = registry.spec(vehicle)
        self.mission = mission
        self.cfg = build.config(self.spec, dt, wind)
        self.hazard_channels = tuple(hazard_channels)
        hp = _hazard_params(self.hazard_channels, self.spec)
        self.params = build.vehicle_params(self.spec, mission, wind)._replace(hazard=hp)
        self._on_devices: dict = {}  # devices: the params there (_params_on; not pickled)
        self._s0 = build.initial_state(self.spec, self.params)._replace(hazard=np.zeros(len(hp.model), np.float32))
        self._row_leaves, self._rows = (), []  # params leaves set per sample, (N, ...) each
        self.dt_s = dt
        self.devices = max(1, min(devices, len(jax.devices())))
        self.set_slots(batch_size)
        # pool calls so far: slot-steps computed, branch-steps of live branches among them, seconds
        self.pool_stats = {"calls": 0, "slot_steps": 0.0, "live_steps": 0.0, "seconds": 0.0}
        self.pool_sizes_used: set[int] = set()  # slot counts of the pools flown so far
        self.horizon_s = 4.0 * 3600.0  # until the nominal flight tells the mission's length
        # the nominal flight, flown once: its DataFrame, end state and state at every chunk start
        # (run() answers the fault-free root from it, saves included)
        frames, final, chunks = self._record([self._s0], [fault_set([], self.cfg.n_fault_slots)])
        self.nominal = frames[0]
        self._nominal = (self._prepare(_rows_of(self._s0, 1), np.zeros(1), self.empty_faults(1)), final, chunks,
                         {k: v.to_numpy() for k, v in self.nominal.items()})
        self.mission_time_s = float(self.nominal["t"].iloc[-1])
        self.horizon_s = self.mission_time_s + horizon_margin_s

    def start_before(self, faults: FaultSet) -> VehicleState:
        """Where the branches of ``faults`` (leaves (n, K)) start, as a study flies them: the
        nominal flight's state at the last chunk start before each one's first fault, its
        metrics afresh (det.sensitivity re-flies branches from here)."""
        chunks = self._nominal[2]
        times = np.asarray(chunks.t)[0]
        first = np.min(np.where(np.asarray(faults.component) > 0, np.asarray(faults.onset), np.inf), axis=1)
        at = np.maximum(np.searchsorted(times, first.astype(np.float32), side="left") - 1, 0)
        states = jax.tree.map(lambda a: np.asarray(a)[0, at], chunks)
        return self._prepare(states, np.asarray(states.t), faults)

    def __getstate__(self) -> dict:
        """Pickled (a Ray actor's simulator shipped from the driver) without the params put on
        this process's devices: the other process puts them on its own."""
        return {**self.__dict__, "_on_devices": {}}

    # -- Simulator protocol -------------------------------------------------------------------
    def phases(self) -> list[Phase]:
        t, ph = self.nominal["t"].to_numpy(), self.nominal["phase"].to_numpy()
        cuts = [0] + [i for i in range(1, len(ph)) if ph[i] != ph[i - 1]] + [len(ph)]
        out = []
        for a, b in zip(cuts[:-1], cuts[1:]):
            t0 = 0.0 if a == 0 else float(t[a - 1])
            t1 = self.mission_time_s if b == len(ph) else float(t[b - 1])
            if ph[a] not in ("landed",) and t1 > t0:
                out.append(Phase(str(ph[a]), t0, t1))
        return out

    def describe(self) -> dict:
        """Manifest entries (det.engine): the vehicle's numbers and its drives' efficiency map."""
        return describe.manifest_entries(self.spec, self.params.power, envelope=not self.mission.startswith("hover:"))

    def initial_state(self):
        return jax.tree.map(np.asarray, self._s0)

    def empty_faults(self, n: int) -> FaultSet:
        return stack([fault_set([], self.cfg.n_fault_slots)] * n)

    def parameter_samples(self, values: dict[str, np.ndarray]):
        """Initial states (leaves (N, ...)) of N parameter samples ({quantity: (N,)},
        vehicles.parameter_samples); later calls to run() name each row's sample."""
        bad = parameter_samples.unavailable(self.spec, values, self.params.wind)
        if bad:
            name, what = next(iter(bad.items()))
            raise ParameterError(name, what)
        self._row_leaves, self._rows, states = parameter_samples.samples(self.spec, self.params, self._s0, values)
        return states

    def run(self, states, t0, faults: FaultSet, save_times, record=None, on_progress=None,
            samples=None) -> RunResult:
        t0 = np.asarray(t0)
        rows = [] if samples is None else [r[np.asarray(samples)] for r in self._rows]
        states = self._prepare(states, t0, faults)
        save_t = np.asarray(save_times, np.float32)
        rec = np.zeros(len(t0), bool) if record is None else np.asarray(record, bool)
        nominal = self._is_nominal(states, t0, faults, rows)
        s = jax.tree.map(np.array, states)
        saved = jax.tree.map(np.array, _at_every_save(states, save_t.shape[1]))
        series: dict[int, dict] = {}
        put = lambda dst, i, src: jax.tree.map(lambda d, x: d.__setitem__(i, x), dst, src)  # noqa: E731
        if nominal.any():  # the fault-free root: the set-up's flight
            i = np.flatnonzero(nominal)
            _, final, chunks, frame_cols = self._nominal
            put(s, i, jax.tree.map(lambda a: np.repeat(a, len(i), 0), final))
            put(saved, i, _saves(jax.tree.map(lambda a: np.repeat(a, len(i), 0), chunks), save_t[i], self.dt_s))
            series.update({int(k): frame_cols for k in i[rec[i]]})
        recorded = np.flatnonzero(rec & ~nominal)
        if recorded.size:  # a recorded flight also gives the row's end state and saves
            sel = lambda tree: jax.tree.map(lambda a: np.asarray(a)[recorded], tree)  # noqa: E731
            frames, final, chunks = self._record(_unstack(sel(states)), _unstack(sel(faults)),
                                                 [r[recorded] for r in rows])
            put(s, recorded, final)
            put(saved, recorded, _saves(chunks, save_t[recorded], self.dt_s))
            series.update({int(k): {c: v.to_numpy() for c, v in df.items()} for k, df in zip(recorded, frames)})
        pooled = np.flatnonzero((t0 < self.horizon_s) & ~rec & ~nominal)
        if pooled.size:
            self._fly_pooled(s, saved, faults, save_t, pooled, on_progress, rows)
        kinds = np.asarray(self.params.guidance.mission.kind)
        m = s.metrics
        knots = [np.asarray(states.t)[:, None], np.asarray(saved.t), np.asarray(s.t)[:, None]]
        excess = [np.asarray(states.hazard)[:, None], np.asarray(saved.hazard), np.asarray(s.hazard)[:, None]]
        return RunResult(
            metrics={k: np.asarray(getattr(m, k), np.float64) for k in m._fields},
            finite=np.asarray(s.finite),
            landed=kinds[np.asarray(s.guid.seg)] == Kind.DONE,
            mitigation=np.asarray(s.guid.mode, np.int8),
            saved=saved,
            timeseries=[series[int(k)] for k in np.flatnonzero(rec)] if rec.any() else None,
            hazard_t=np.concatenate(knots, axis=1).astype(np.float64),
            hazard=np.concatenate(excess, axis=1).astype(np.float64),
        )

    # -- helpers ------------------------------------------------------------------------------
    def _is_nominal(self, states, t0, faults: FaultSet, rows) -> np.ndarray:
        """(B,) bool: rows that are the nominal flight (the initial state at t = 0, no fault,
        the nominal parameters), which the set-up has flown already."""
        cand = (np.asarray(t0) == 0.0) & np.all(np.asarray(faults.component) == 0, axis=1)
        if rows or not cand.any():
            return np.zeros(len(t0), bool)
        ref = self._nominal[0]
        for a, b in zip(jax.tree.leaves(states), jax.tree.leaves(ref)):
            a = np.asarray(a)
            cand &= np.all((a == b).reshape(len(a), -1), axis=1)
        return cand

    def set_slots(self, slots: int | str) -> None:
        """The pool's slots from now on: a count (rounded up to LANES a device) or "auto"."""
        self.auto_slots = slots == "auto"
        largest = pool_size.auto_sizes(self.devices)[-1] if self.auto_slots else int(slots)
        self.batch_size = -(-largest // (LANES * self.devices)) * LANES * self.devices  # pool slots (LANES)

    def pool_sizes(self) -> list[int]:
        """Every slot count a pool of this simulator may fly (its programs)."""
        return pool_size.auto_sizes(self.devices) if self.auto_slots else self._tiers(self.batch_size)

    def pool_slots(self, rows: int) -> int:
        """The slots a call of ``rows`` pooled rows flies: the set count, or "auto"'s (det.pool_size)."""
        return pool_size.auto_slots(rows, self.devices) if self.auto_slots else self.batch_size

    def _tiers(self, slots: int) -> list[int]:
        """Slot counts of the pools a call flies through, from ``slots`` down (POOL_SHRINK, MIN_POOL)."""
        tiers = [slots]
        while tiers[-1] // POOL_SHRINK >= MIN_POOL and (tiers[-1] // POOL_SHRINK) % (LANES * self.devices) == 0:
            tiers.append(tiers[-1] // POOL_SHRINK)
        return tiers

    def _fly_pooled(self, s, saved, faults: FaultSet, save_t, live, on_progress=None, sampled=()) -> None:
        """Fly the ``live`` rows of ``s`` (final states) and ``saved`` (their saves), both
        updated in place, through a pool of compiled slots: a slot whose branch has ended is
        refilled with the next row, so the cost is the sum of the branches' flights, not the
        longest one times the batch. Once no row waits and the rest fit a pool of 1/POOL_SHRINK
        the slots (_tiers), they move to it: the last long branches no longer cost a full
        pool's steps. ``sampled``: the rows' per-sample params leaves (or none). States and
        faults travel packed (sim_jax.packing): one array per dtype, not one per leaf; the
        saves (B, S, ...) stay a tree, of which only a slot's window is packed."""
        ptr = np.sum(save_t < np.asarray(s.t)[:, None] - 0.25 * self.dt_s, axis=1).astype(np.int32)
        pk = self._packings()
        rows = {"s": packing.pack(pk[0], s), "f": packing.pack(pk[1], faults), "t": save_t, "sv": saved,
                "p": ptr, "r": [np.array(r) for r in sampled]}
        pending = list(live)
        tiers = self._tiers(self.pool_slots(len(pending)))
        slots = min([q for q in tiers if q >= len(pending)], default=tiers[0])
        while pending:
            drain = max([q for q in tiers if q < slots], default=0)
            pending = self._fly_pool(rows, pending, slots, drain, on_progress)
            slots = drain or slots
        jax.tree.map(lambda dst, src: dst.__setitem__(live, src[live]), s, packing.unpack(pk[0], rows["s"]))

    def _packings(self) -> tuple[packing.Packing, packing.Packing]:
        """How a branch's state and its faults pack (sim_jax.packing)."""
        return packing.packing(self._s0), packing.packing(fault_set([], self.cfg.n_fault_slots))

    def _fly_pool(self, rows: dict, pending: list, slots: int, drain: int, on_progress=None) -> list:
        """Fly ``pending`` rows of ``rows`` (updated in place) through ``slots`` slots; with
        ``drain`` > 0, returns the rows still in flight once nothing waits and no more than
        ``drain`` fly, their state, saves and save pointer written back to ``rows`` so that
        they resume from there in a smaller pool. A slot carries a window of its row's next
        SAVE_WINDOW save times and saves (the call returns before one can fill up), so the
        program's shape and the state it carries do not grow with the study's save times."""
        pk = self._packings()[0]
        owner = np.full(slots, -1)  # row flown by each slot (-1: empty)
        start = np.zeros(slots, np.int64)  # index of each slot's first save of the window
        pool = {k: jax.tree.map(lambda a: np.array(a[np.full(slots, pending[0])]), rows[k]) for k in ("s", "f", "r")}
        pool["t"] = np.full((slots, SAVE_WINDOW), np.inf, np.float32)
        pool["sv"] = tuple(np.repeat(m[:, None], SAVE_WINDOW, axis=1) for m in pool["s"])
        pool["p"] = np.zeros(slots, np.int32)
        n_save = rows["t"].shape[1]
        leaf = lambda name: packing.field(pk, pool["s"], name)  # noqa: E731

        def window(into: np.ndarray) -> None:
            """Load the save window of the rows flown by slots ``into`` from their pointers."""
            start[into] = rows["p"][owner[into]]
            pool["p"][into] = 0
            if not n_save:
                return
            j = start[into][:, None] + np.arange(SAVE_WINDOW)
            r, jc = owner[into][:, None], np.minimum(j, n_save - 1)
            pool["t"][into] = np.where(j < n_save, rows["t"][r, jc], np.inf)
            packed = packing.pack(pk, jax.tree.map(lambda a: a[r, jc], rows["sv"]), lead=2)
            for dst, src in zip(pool["sv"], packed):
                dst[into] = src

        def save_back(flown: np.ndarray) -> None:
            """Write the saves taken in slots ``flown`` to their rows, and advance the pointers."""
            taken = pool["p"][flown]
            i, k = np.nonzero(np.arange(SAVE_WINDOW)[None, :] < taken[:, None])
            at = (owner[flown][i], start[flown][i] + k)
            taken_saves = packing.unpack(pk, tuple(m[flown[i], k] for m in pool["sv"]))
            jax.tree.map(lambda dst, src: dst.__setitem__(at, src), rows["sv"], taken_saves)
            rows["p"][owner[flown]] = start[flown] + taken

        def refill(free: np.ndarray) -> None:
            take = pending[: len(free)]
            del pending[: len(take)]
            owner[free] = -1
            # an emptied slot (flown as ended: it saves nothing) keeps no save count: the one its
            # last branch left (up to the window) would end every later call before its first
            # chunk (run_chunks' room)
            pool["p"][free] = 0
            if take:
                into = free[: len(take)]
                owner[into] = take
                for key in ("s", "f", "r"):
                    jax.tree.map(lambda dst, src: dst.__setitem__(into, src[np.array(take)]), pool[key], rows[key])
                window(into)
            leaf("done")[owner < 0] = True  # a view: empty slots fly as ended branches

        refill(np.arange(slots))
        fn = self._program(slots, rows=bool(rows["r"]))
        self.pool_sizes_used.add(slots)
        while (owner >= 0).any():
            # return to refill once 1/REFILL_FRACTION of the slots has ended, or, with nothing
            # left to refill, as soon as the rest fit the smaller pool
            flying = int(np.sum(owner >= 0))
            stop = flying - drain if drain and not pending else max(1, slots // REFILL_FRACTION)
            t_in, clock = leaf("t").copy(), time.perf_counter()
            out = fn(pool["s"], pool["f"], pool["t"], pool["sv"], pool["p"],
                     np.float32(self.horizon_s), np.int32(max(1, stop)), tuple(pool["r"]))
            pool["s"], pool["sv"], pool["p"] = jax.tree.map(np.array, out)
            t, done = leaf("t"), leaf("done")
            self._count(slots, t - t_in, owner >= 0, time.perf_counter() - clock)
            owned = np.flatnonzero(owner >= 0)
            save_back(owned)
            ended = (owner >= 0) & (done | (t >= self.horizon_s))
            leave = drain and not pending and np.sum((owner >= 0) & ~ended) <= drain
            back = np.flatnonzero((owner >= 0) if leave else ended)
            for dst, src in zip(rows["s"], pool["s"]):
                dst[owner[back]] = src[back]
            free = np.flatnonzero(ended)
            if on_progress is not None and len(free):
                on_progress(len(free))
            if leave:
                return [int(r) for r in owner[(owner >= 0) & ~ended]]
            window(np.flatnonzero((owner >= 0) & ~ended))
            refill(free)
        return []

    def _count(self, slots: int, advanced: np.ndarray, owned: np.ndarray, seconds: float) -> None:
        """Add a pool call to pool_stats: its steps (the longest advance) times its slots, and
        the steps its branches flew (bench/bench_study.py reports the ratio)."""
        st = self.pool_stats
        steps = np.rint(advanced / self.dt_s)
        st["calls"] += 1
        st["slot_steps"] += float(slots * steps.max(initial=0.0))
        st["live_steps"] += float(steps[owned].sum())
        st["seconds"] += seconds

    def _prepare(self, states, t0, faults: FaultSet):
        """Padding rows (t0 past the horizon) end at once; branches whose first fault is still
        ahead start their metrics afresh (depth 1 and the nominal), deeper ones keep them."""
        st = jax.tree.map(np.array, states)
        first = np.min(np.where(np.asarray(faults.component) > 0, np.asarray(faults.onset), np.inf), axis=1)
        fresh = first >= np.asarray(st.t) - 1e-3
        blank = jax.tree.map(lambda a: np.broadcast_to(np.asarray(a), (len(t0),)), fresh_metrics())
        metrics = jax.tree.map(lambda new, old: np.where(fresh, new, old), blank, st.metrics)
        done = np.asarray(st.done) | (t0 >= self.horizon_s)
        return st._replace(metrics=type(st.metrics)(*metrics), done=done)

    def _program(self, b: int, n_chunks: int = CALL_CHUNKS, rows: bool = False):
        """The compiled call for b slots, given the params: n_chunks x CHUNK_STEPS steps, split
        over the devices; with ``rows``, the sampled params leaves per row."""
        return self._bound("pool", n_chunks, b, rows, self._packings())

    def _params_on(self, devices: int):
        """The params on the first ``devices`` devices, copied there once (every device holds
        them all): not sent with every call (~5 ms of each pool call's 18 ms of overhead on two
        devices). On one device the host arrays are passed, as the tests' direct calls do."""
        if devices == 1:
            return self.params
        if devices not in self._on_devices:
            self._on_devices[devices] = jax.device_put(self.params, NamedSharding(_mesh(devices), P()))
        return self._on_devices[devices]

    def _split(self, b: int) -> int:
        """Devices a batch of b rows is split over (one when b does not divide among them)."""
        return self.devices if b % self.devices == 0 else 1

    def record(self, starts: list, faults: list) -> list:
        """Fly a few branches with decimated recording; one DataFrame per branch."""
        return self._record(starts, faults)[0]

    def _record(self, starts: list, faults: list, sampled=()):
        """(DataFrames, final states with leaves (n, ...), states at every chunk start with
        leaves (n, chunks + 1, ...)) of a few recorded branches; ``sampled``: their per-sample
        params leaves (n, ...) (or none). Flown in a padded program at the slots _record_slots
        gives them (padding: copies of the first start without faults)."""
        n = len(starts)
        slot, b = self._record_slots(n)
        src = np.full(b, n)  # each slot's row; n: the padding, the first start without faults
        src[slot] = np.arange(n)
        rows = tuple(np.concatenate([r, r[:1]])[src] for r in map(np.asarray, sampled))
        st = jax.tree.map(lambda *a: np.stack(a)[src], *starts, starts[0])
        ft = jax.tree.map(lambda a: a[src], stack([*faults, fault_set([], self.cfg.n_fault_slots)]))
        st = self._prepare(st, np.zeros(b), ft)
        fn = self._recorder(b, bool(rows))
        parts = [(jax.tree.map(lambda a: np.asarray(a)[:, None], st), None)]
        while len(parts) == 1 or not bool(np.all(np.asarray(st.done) | (np.asarray(st.t) >= self.horizon_s))):
            # host arrays in, as the first call had (committed device arrays would compile it again)
            st, rec = jax.tree.map(np.asarray, fn(st, ft, rows))
            parts.append(rec)
        chunks = jax.tree.map(lambda *a: np.concatenate(a, axis=1)[slot], *[p[0] for p in parts])
        outs = jax.tree.map(lambda *a: np.concatenate(a, axis=1)[slot], *[p[1] for p in parts[1:]])
        dp = self.params.plant.drivetrain
        dc = self.cfg.drivetrain
        at = lambda tree, i, first=0: jax.tree.map(lambda a: a[i, first:], tree)  # noqa: E731
        frames = [frame(at(chunks, i, 1), at(outs, i), np.asarray(dp.gear_ratio), dc.rotor_nodes, dc.drive_nodes)
                  for i in range(n)]
        return frames, jax.tree.map(lambda a: np.asarray(a)[slot], st), chunks

    def _record_slots(self, n: int) -> tuple[np.ndarray, int]:
        """(slot of each of n recorded branches, the recording program's slots): up to
        RECORD_NARROW - 1 a device in programs of RECORD_NARROW slots a device, never in their
        last slot; more in programs of a multiple of LANES a device, every slot used."""
        usable, width = RECORD_NARROW - 1, RECORD_NARROW
        if n > usable * self.devices:
            usable = width = -(-n // (LANES * self.devices)) * LANES
        i = np.arange(n)
        return (i // usable) * width + i % usable, width * self.devices

    def _recorder(self, b: int, rows: bool):
        """The compiled recording call for b rows (RECORD_CALL samples, one per chunk), given
        the params."""
        return self._bound("record", RECORD_CALL, b, rows)

    def _bound(self, kind: str, n: int, b: int, rows: bool, packings: tuple = ()):
        """_compiled's program of ``kind`` and n for b rows, with this simulator's params."""
        d = self._split(b)
        fn = _compiled(self.cfg, kind, n, self._row_leaves if rows else (), d, packings)
        return partial(fn, self._params_on(d))


@cache
def _compiled(cfg, kind: str, n: int, row_leaves: tuple[int, ...], devices: int, packings: tuple = ()):
    """The program of ``kind`` for a vehicle configuration, shared by every simulator of it
    (a jit wrapper traces once per shape; a new wrapper would trace the vehicle again):
    "pool", sim_jax.simulate.run_packed of n chunks (``packings``: the state's and the faults'),
    or "record", record_batch of n samples; split over ``devices`` host devices with shard_map
    when more than one."""
    axis = AXIS if devices > 1 else None
    if kind == "pool":
        run = partial(simulate.run_packed, cfg, n, CHUNK_STEPS, axis, *packings, row_leaves=row_leaves)
        # (p, s0, f, save_t, saved, ptr, t_end, stop, rows) -> (states, saved, ptr)
        shared, ins, outs = (0, 6, 7), 9, 3
    else:
        run = partial(simulate.record_batch, cfg, n, RECORD_EVERY, row_leaves=row_leaves)
        shared, ins, outs = (0,), 4, 2  # (p, s0, f, rows) -> (final states, records)
    if axis is None:
        return run
    in_specs = tuple(P() if i in shared else P(axis) for i in range(ins))
    # check_vma=False: the step's primitives are bound directly (sim_jax.batch_last)
    return jax.jit(jax.shard_map(run, mesh=_mesh(devices), in_specs=in_specs, out_specs=(P(axis),) * outs,
                                 check_vma=False))


def _mesh(devices: int) -> Mesh:
    """The first ``devices`` host devices along AXIS: the programs' mesh, and the params' place."""
    return Mesh(np.array(jax.devices()[:devices]), (AXIS,))


def _hazard_params(channels: tuple, spec) -> hz.HazardParams:
    """Carry params of (Component, slot, Hazard) channels; every driver named must exist."""
    if channels and spec.powertrain not in ("electric", "hybrid"):
        raise ValueError(f"{spec.name}: hazard drivers (drive and battery temperatures, motor load) "
                         "need electric drives")
    rows = [(h.driver, slot, h.model, h.activation_energy_ev, h.reference, h.exponent)
            for _, slot, h in channels]
    return hz.hazard_params(rows, build.n_units(spec))


def _at_every_save(states, n_save: int):
    """State leaves (B, ...) repeated as the saves (B, n_save, ...) of branches not yet flown."""
    return jax.tree.map(lambda a: np.broadcast_to(a[:, None], (a.shape[0], n_save) + a.shape[1:]), states)


def _rows_of(state, n: int):
    """A branch's state leaves repeated as n rows (n, ...)."""
    return jax.tree.map(lambda a: np.repeat(np.asarray(a)[None], n, axis=0), state)


def _unstack(tree) -> list:
    """Leaves (n, ...) -> n trees of one row each."""
    n = len(jax.tree.leaves(tree)[0])
    return [jax.tree.map(lambda a: a[i], tree) for i in range(n)]


def _saves(chunks, save_t: np.ndarray, dt: float):
    """Saves (leaves (n, S, ...)) of n recorded branches, from their states at every chunk start
    (leaves (n, K, ...), the first the start), taken as ``sim_jax.simulate.run_chunks`` takes
    them: save time t_s goes to the first chunk start T with t_s < T + span - dt / 4, at most
    two per chunk, none before the start nor once the branch has ended; those not reached keep
    the start state."""
    span = np.float32(CHUNK_STEPS * dt)
    t = np.asarray(chunks.t, np.float32)
    limit = (t + span) - np.float32(0.25 * dt)
    flying = np.argmax(np.asarray(chunks.done), axis=1)  # chunk starts before the end
    flying[~np.asarray(chunks.done).any(axis=1)] = t.shape[1]
    idx = np.zeros(save_t.shape, np.int64)
    for i in range(len(t)):
        k_at, taken = 0, 0
        for j in np.flatnonzero(~(save_t[i] < t[i, 0] - 0.25 * dt)):
            k = max(int(np.searchsorted(limit[i], save_t[i, j], side="right")), k_at)
            k, taken = (k + 1, 0) if k == k_at and taken == 2 else (k, taken if k == k_at else 0)
            if k >= flying[i]:
                break
            idx[i, j], k_at, taken = k, k, taken + 1
    rows = np.arange(len(t))[:, None]
    return jax.tree.map(lambda a: a[rows, idx], chunks)
