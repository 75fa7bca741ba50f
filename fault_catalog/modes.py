"""A fault mode of the catalog: what can fail, how it acts in the simulator, and how often.

This is the contract between the catalog (FMECA / fault-tree import, default catalogs) and the
DET planner: the planner branches on ``FaultMode`` objects, the runner turns them into
:class:`sim_jax.faults.FaultEvent` at a branch time.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from fault_catalog.hazard import CONSTANT, Hazard
from sim_jax.faults import DEFAULT_LATENCY_S, VEHICLE_MITIGATION, Component, Effect, FaultEvent, slot_name
from sim_jax.mitigation import MITIGATIONS


@dataclass(frozen=True)
class FaultMode:
    """One failure mode of one component slot."""

    mode_id: str  # unique id, e.g. "EM-NT-1" or "FM-012/motor3"
    component: Component
    slot: int  # 0-based slot index
    effect: Effect
    rate_per_h: float  # occurrence rate of this mode [1/flight hour] (lambda_item * alpha)
    magnitude: float = 1.0  # effect magnitude [-] (sim_jax.faults.DEFAULT_MAGNITUDE meanings)
    duration_s: float = math.inf  # effect duration [s]; inf = permanent
    latency_s: float = DEFAULT_LATENCY_S  # detection latency [s]
    phases: frozenset[str] | None = None  # mission phases it applies to; None = all
    beta: float | None = None  # FMECA conditional probability of the end effect, if given
    severity: str | None = None  # FMECA severity class I..IV, if given
    source: str = ""  # where the rate comes from
    error_factor: float = 1.0  # lognormal EF of the rate (95th / 50th percentile); 1 = exact
    rate_id: str = ""  # the uncertain rate this mode's is (FMECA row, shared by its slots); "" = mode_id
    hazard: Hazard = CONSTANT  # how the rate depends on the simulated state (rate_per_h at its reference)
    mitigation: str | None = None  # one of MITIGATIONS flown once detected; None: the vehicle's default

    @property
    def rate_key(self) -> str:
        """Id of the uncertain rate: modes with one key share one sampled rate."""
        return self.rate_id or self.mode_id

    @property
    def slot_label(self) -> str:
        return slot_name(self.component, self.slot)

    @property
    def label(self) -> str:
        """`motor1.no_torque`: component slot and effect, as written in reports."""
        return f"{self.slot_label}.{self.effect.name.lower()}"

    def event(self, onset_s: float) -> FaultEvent:
        """The simulator fault event of this mode starting at ``onset_s`` [s]."""
        code = VEHICLE_MITIGATION if self.mitigation is None else MITIGATIONS.index(self.mitigation)
        return FaultEvent(
            self.component, self.slot, self.effect, onset_s, self.magnitude, self.duration_s, self.latency_s, code
        )


def equivalence_groups(modes: list[FaultMode] | tuple[FaultMode, ...]) -> list[list[FaultMode]]:
    """Modes the simulator cannot tell apart (same slot, effect, magnitude, duration, latency,
    phases and mitigation: e.g. one effect from several causes, the paper's Table 3) and with one hazard
    model (so their summed rate scales as one), grouped in order of first appearance."""
    groups: dict[tuple, list[FaultMode]] = {}
    for m in modes:
        key = (m.component, m.slot, m.effect, m.magnitude, m.duration_s, m.latency_s, m.phases, m.hazard,
               m.mitigation)
        groups.setdefault(key, []).append(m)
    return list(groups.values())


def merged(group: list[FaultMode]) -> FaultMode:
    """One mode standing for an :func:`equivalence_groups` group: its rate is their sum and its
    id joins theirs with '+' (a group of one is that mode)."""
    if len(group) == 1:
        return group[0]
    first = group[0]
    return FaultMode(
        mode_id="+".join(m.mode_id for m in group), component=first.component, slot=first.slot,
        effect=first.effect, rate_per_h=sum(m.rate_per_h for m in group), magnitude=first.magnitude,
        duration_s=first.duration_s, latency_s=first.latency_s, phases=first.phases,
        source="; ".join(dict.fromkeys(m.source for m in group if m.source)), hazard=first.hazard,
        mitigation=first.mitigation,
    )


def merge_equivalent(modes: list[FaultMode] | tuple[FaultMode, ...]) -> list[FaultMode]:
    """Merge equivalent modes (:func:`equivalence_groups`) into one :func:`merged` mode each.

    Competing exponential modes with one effect are exactly one mode of the summed rate for
    every outcome probability, so the tree is flown once per effect instead of once per cause.
    """
    return [merged(g) for g in equivalence_groups(modes)]
