"""What the DET engine needs from a vehicle simulator (implemented by det.runner on sim_jax).

Saved states are opaque pytrees of numpy arrays with a leading branch axis; the engine only
indexes, concatenates and stores them (``jax.tree.map``), never looks inside.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from sim_jax.faults import FaultSet


@dataclass(frozen=True)
class Phase:
    """A mission phase of the nominal flight: label and time window [t0, t1) [s]."""

    label: str
    t0: float
    t1: float


@dataclass
class RunResult:
    """Result of a batch of B branches."""

    metrics: dict[str, np.ndarray]  # det.schema.METRICS names -> (B,) float64
    finite: np.ndarray  # (B,) bool: False where the numerics diverged (NaN/inf)
    landed: np.ndarray  # (B,) bool: touched down (anywhere) before the horizon
    mitigation: np.ndarray  # (B,) int8: 0 continue, 1 divert, 2 land_now
    saved: Any  # state pytree, leaves (B, S, ...): states at the requested save_times
    timeseries: list[dict[str, np.ndarray]] | None = field(default=None)  # per branch, if asked
    hazard_t: np.ndarray | None = None  # (B, S + 2) hazard knot times [s]: start, saves, end
    hazard: np.ndarray | None = None  # (B, S + 2, C) excess exposure of each channel there [s]


class Simulator(Protocol):
    mission_time_s: float  # nominal mission duration [s] (for per-flight-hour figures)
    horizon_s: float  # time at which any branch still flying is stopped [s]
    # Optional: hazard_channels: tuple of (Component, slot, fault_catalog.hazard.Hazard) the
    # simulator integrates (sim_jax.hazard); run() then fills RunResult.hazard_t / hazard.

    def phases(self) -> list[Phase]:
        """Mission phases of the nominal flight, in time order, covering [0, mission_time_s)."""

    def initial_state(self) -> Any:
        """State pytree of one branch at t = 0 (leaves without the branch axis)."""

    def empty_faults(self, n: int) -> FaultSet:
        """A (n, K) fault set with no events."""

    def run(self, states: Any, t0: np.ndarray, faults: FaultSet, save_times: np.ndarray,
            record: np.ndarray | None = None, on_progress=None) -> RunResult:
        """Fly B branches from `states` (leaves (B, ...)) at times t0 (B,) [s] with `faults`
        (leaves (B, K)) to the horizon or an absorbing end (landed, crashed, diverged).

        save_times (B, S) [s], S >= 0: mission times at which to save each branch's state (for
        its children); times past the branch's end return its final state (the engine puts the
        horizon where it needs no state: det.engine._save_times). record (B,) bool:
        branches whose decimated trajectory is returned in RunResult.timeseries (in row order).
        A call whose live rows are all recorded may return the start states as `saved`: the
        engine plans no children from recording calls. on_progress (optional; the engine
        passes it when the signature has it): called with the number of branches just ended.
        """

    # Optional: def describe(self) -> dict: extra manifest.json entries (vehicle_params,
    # motor_efficiency_map); det.engine merges them, its own keys taking precedence.
    # Optional (sampled parameters, det.hdet): def parameter_samples(self, values: dict[str,
    # np.ndarray]) -> Any: initial states (leaves (N, ...)) of N samples of the quantities of
    # det.parameters ({name: (N,)}), raising det.parameters.ParameterError for one it cannot
    # take; the engine then calls run(..., samples=(B,) int) naming each row's sample.
