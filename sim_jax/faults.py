"""The fault contract (DESIGN.md 4): fault modes as arrays the simulator turns into masks.

A branch carries up to ``K`` fault events (a static number). Event ``k`` says: component kind
``component[k]`` at slot ``slot[k]`` (0-based) suffers ``effect[k]`` with ``magnitude[k]`` from
``onset[k]`` [s] for ``duration[k]`` [s] (``inf`` = permanent); the vehicle's monitor detects it
``latency[k]`` [s] after onset, and then flies the mitigation ``mitigation[k]`` (a
sim_jax.guidance code, from the catalog's FMECA; :data:`VEHICLE_MITIGATION`: the vehicle's
default for the component and effect). Unused events have ``component == Component.NONE``.

Models never branch on these in Python: they ask :func:`active` for a per-slot boolean mask
and combine simultaneous faults by fixed rules (capacity scales multiply, breaks OR), so the
order of events never decides which fault wins.
"""
from __future__ import annotations

import math
import re
from enum import IntEnum
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np


class Component(IntEnum):
    """Slot kinds of a vehicle; names are the 1-based prefixes of DESIGN.md 4."""

    NONE = 0
    MOTOR = 1  # electric drive: PMSM and its ESC
    RSHAFT = 2  # rotor shaft i: its break leaves rotor i unpowered
    XSHAFT = 3  # cross-shaft segment j: its break isolates motor-rotor pair j
    GEARBOX = 4
    BEARING = 5
    CLUTCH = 6
    BATTERY = 7
    ENGINE = 8  # turboshaft
    GENERATOR = 9
    SENSOR = 10


class Effect(IntEnum):
    """Fault effects, from the paper's classification (section IV)."""

    NONE = 0
    NO_TORQUE = 1
    LOW_TORQUE = 2
    TORQUE_RIPPLE = 3
    HIGH_TORQUE = 4
    SHORT_CIRCUIT_1 = 5  # torque transient, then the drive is switched off
    SHORT_CIRCUIT_2 = 6  # sustained high torque oscillation
    SHORT_CIRCUIT_3 = 7  # damped torque oscillation
    SHAFT_BREAK = 8
    BEARING_SPALL = 9
    GEAR_SURFACE = 10
    CLUTCH_DEGRADE = 11
    BEARING_FRACTURE = 12
    GEAR_TOOTH_FRACTURE = 13
    CLUTCH_FRACTURE = 14
    FLAMEOUT = 15  # recoverable: power zero for `duration`, then relight
    FAILURE = 16  # non-recoverable: power zero for the rest of the flight
    CELL_FAILURE = 17  # battery internal cell failure: capacity and voltage loss
    COOLING_FAILURE = 18  # heat rejection lost: over-temperature, derating, shutdown


# Which effects a component kind can suffer.
ALLOWED: dict[Component, frozenset[Effect]] = {
    Component.MOTOR: frozenset(
        {
            Effect.NO_TORQUE,
            Effect.LOW_TORQUE,
            Effect.TORQUE_RIPPLE,
            Effect.HIGH_TORQUE,
            Effect.SHORT_CIRCUIT_1,
            Effect.SHORT_CIRCUIT_2,
            Effect.SHORT_CIRCUIT_3,
            Effect.COOLING_FAILURE,
        }
    ),
    Component.RSHAFT: frozenset({Effect.SHAFT_BREAK}),
    Component.XSHAFT: frozenset({Effect.SHAFT_BREAK}),
    Component.GEARBOX: frozenset({Effect.GEAR_SURFACE, Effect.GEAR_TOOTH_FRACTURE}),
    Component.BEARING: frozenset({Effect.BEARING_SPALL, Effect.BEARING_FRACTURE}),
    Component.CLUTCH: frozenset({Effect.CLUTCH_DEGRADE, Effect.CLUTCH_FRACTURE}),
    Component.BATTERY: frozenset({Effect.CELL_FAILURE, Effect.COOLING_FAILURE}),
    Component.ENGINE: frozenset({Effect.FLAMEOUT, Effect.FAILURE}),
    Component.GENERATOR: frozenset({Effect.FAILURE}),
    Component.SENSOR: frozenset({Effect.TORQUE_RIPPLE}),
}

# Magnitude used when a spec gives none; meaning per effect (dimensionless):
# low_torque: remaining torque capacity fraction; torque_ripple / short circuits: amplitude as a
# fraction of rated torque; high_torque: torque offset as a fraction of rated torque; efficiency
# effects: remaining efficiency fraction of the element; cell_failure: remaining capacity
# fraction. Breaks, no_torque, flameout and failure ignore it.
DEFAULT_MAGNITUDE: dict[Effect, float] = {
    Effect.LOW_TORQUE: 0.5,
    Effect.TORQUE_RIPPLE: 0.2,
    Effect.HIGH_TORQUE: 0.3,
    Effect.SHORT_CIRCUIT_1: 1.5,
    Effect.SHORT_CIRCUIT_2: 0.8,
    Effect.SHORT_CIRCUIT_3: 1.0,
    Effect.BEARING_SPALL: 0.97,
    Effect.GEAR_SURFACE: 0.97,
    Effect.CLUTCH_DEGRADE: 0.97,
    Effect.GEAR_TOOTH_FRACTURE: 0.6,
    Effect.CELL_FAILURE: 0.9,
}

VEHICLE_MITIGATION = -1
"""An event's mitigation when the catalog names none: the vehicle's default for its component
and effect (vehicles.build.MITIGATION)."""

DEFAULT_LATENCY_S = 0.1
"""Fault detection latency of the vehicle health monitor when the catalog gives none [s]
(estimate: a few control frames of a 100 Hz monitor plus debounce)."""


class FaultSet(NamedTuple):
    """Fault events of one branch; every field has shape (K,)."""

    component: jnp.ndarray  # (K,) int32 Component code
    slot: jnp.ndarray  # (K,) int32 0-based slot index
    effect: jnp.ndarray  # (K,) int32 Effect code
    onset: jnp.ndarray  # (K,) fault start time [s]
    magnitude: jnp.ndarray  # (K,) effect magnitude [-]
    duration: jnp.ndarray  # (K,) time the effect lasts [s]; inf = permanent
    latency: jnp.ndarray  # (K,) detection delay after onset [s]
    mitigation: jnp.ndarray  # (K,) int32 guidance code flown once detected; VEHICLE_MITIGATION: the vehicle's


class FaultEvent(NamedTuple):
    """One fault event in host (Python) form."""

    component: Component
    slot: int  # 0-based
    effect: Effect
    onset: float  # [s]
    magnitude: float = 1.0  # [-]
    duration: float = math.inf  # [s]
    latency: float = DEFAULT_LATENCY_S  # [s]
    mitigation: int = VEHICLE_MITIGATION  # sim_jax.guidance code flown once detected

    @property
    def name(self) -> str:
        """`component{i}.effect@t` with a 1-based slot, as written in Parquet and specs."""
        return f"{slot_name(self.component, self.slot)}.{self.effect.name.lower()}@{self.onset:g}"


def slot_name(component: Component, slot: int) -> str:
    """1-based slot name: (MOTOR, 0) -> 'motor1', (BATTERY, 1) -> 'battery2' (pack 2)."""
    return f"{component.name.lower()}{slot + 1}"


def fault_set(events: list[FaultEvent] | tuple[FaultEvent, ...], k: int, dtype=np.float32) -> FaultSet:
    """Pack up to ``k`` events into fixed-shape numpy arrays (unused slots are NONE)."""
    if len(events) > k:
        raise ValueError(f"{len(events)} fault events do not fit in {k} slots")
    pad = k - len(events)
    ev = list(events)

    def col(i, fill, dt):
        return np.array([e[i] for e in ev] + [fill] * pad, dtype=dt)

    return FaultSet(
        component=col(0, 0, np.int32),
        slot=col(1, 0, np.int32),
        effect=col(2, 0, np.int32),
        onset=col(3, np.inf, dtype),
        magnitude=col(4, 0.0, dtype),
        duration=col(5, 0.0, dtype),
        latency=col(6, 0.0, dtype),
        mitigation=col(7, VEHICLE_MITIGATION, np.int32),
    )


def stack(sets: list[FaultSet]) -> FaultSet:
    """Stack per-branch fault sets along a new leading branch axis."""
    return FaultSet(*(np.stack(f) for f in zip(*sets)))


def acting(f: FaultSet, component: Component, t) -> jnp.ndarray:
    """(K,) bool: is each event a fault of `component` acting at time t [s] (past its onset,
    within its duration)?"""
    return (f.component == component) & (t >= f.onset) & (t < f.onset + f.duration)


def on_slots(f: FaultSet, n_slots: int) -> jnp.ndarray:
    """(K, n_slots) bool: which slot each event is on."""
    return f.slot[:, None] == jnp.arange(n_slots)[None, :]


def active(f: FaultSet, component: Component, effect: Effect, n_slots: int, t) -> jnp.ndarray:
    """(n_slots,) bool: is `effect` acting on each slot of `component` at time t [s]?"""
    on = acting(f, component, t) & (f.effect == effect)
    return jnp.any(on[:, None] & on_slots(f, n_slots), axis=0)


def detected(f: FaultSet, component: Component, n_slots: int, t) -> jnp.ndarray:
    """(n_slots,) bool: has any fault of `component` been detected on each slot by time t?"""
    on = (f.component == component) & (t >= f.onset + f.latency)
    return jnp.any(on[:, None] & on_slots(f, n_slots), axis=0)


def detected_effect(f: FaultSet, component: Component, effect: Effect, n_slots: int, t) -> jnp.ndarray:
    """(n_slots,) bool: has `effect` on each slot of `component` been detected by time t (and
    not yet ended)? Same signature as :func:`active`, seen through the monitor's latency."""
    on = (f.component == component) & (f.effect == effect) & (t >= f.onset + f.latency) & (t < f.onset + f.duration)
    return jnp.any(on[:, None] & on_slots(f, n_slots), axis=0)


def since_onset(f: FaultSet, component: Component, effect: Effect, n_slots: int, t) -> jnp.ndarray:
    """(n_slots,) time since the earliest onset of `effect` on each slot [s]; -1 where none."""
    match = (f.component == component) & (f.effect == effect) & (t >= f.onset)
    match = match[:, None] & on_slots(f, n_slots)
    dt = jnp.where(match, t - f.onset[:, None], -jnp.inf)
    return jnp.where(jnp.any(match, axis=0), jnp.max(dt, axis=0), -1.0)


def scale(f: FaultSet, component: Component, effect: Effect, n_slots: int, t) -> jnp.ndarray:
    """(n_slots,) product of the magnitudes of `effect` acting now (1 where none)."""
    m = (acting(f, component, t) & (f.effect == effect))[:, None] & on_slots(f, n_slots)
    return jnp.prod(jnp.where(m, f.magnitude[:, None], 1.0), axis=0)


def detected_scale(f: FaultSet, component: Component, effect: Effect, n_slots: int, t) -> jnp.ndarray:
    """(n_slots,) product of the magnitudes of `effect` the monitor knows of by time t (1 where
    none): :func:`scale` seen through the latency."""
    on = (f.component == component) & (f.effect == effect) & (t >= f.onset + f.latency) & (t < f.onset + f.duration)
    m = on[:, None] & on_slots(f, n_slots)
    return jnp.prod(jnp.where(m, f.magnitude[:, None], 1.0), axis=0)


def magnitude(f: FaultSet, component: Component, effect: Effect, n_slots: int, t) -> jnp.ndarray:
    """(n_slots,) largest magnitude of `effect` acting now on each slot (0 where none)."""
    m = (acting(f, component, t) & (f.effect == effect))[:, None] & on_slots(f, n_slots)
    return jnp.max(jnp.where(m, f.magnitude[:, None], 0.0), axis=0)


_SPEC = re.compile(
    r"^(?P<comp>[a-z]+)(?P<idx>\d*)\.(?P<eff>[a-z_0-9]+)@(?P<t>[0-9.eE+-]+?)"
    r"(?:\*(?P<mag>[0-9.eE+-]+?))?(?:\+(?P<dur>[0-9.eE+-]+))?$"
)


def parse_fault_spec(spec: str, n_slots: dict[Component, int] | None = None) -> FaultEvent:
    """Parse ``COMPONENT.EFFECT@T[*MAGNITUDE][+DURATION]`` (DESIGN.md 12).

    ``n_slots`` (slots per component kind of the vehicle) checks the index exists.
    Raises ValueError with a message naming the part that is wrong.
    """
    m = _SPEC.match(spec.strip())
    if not m:
        raise ValueError(f"fault spec {spec!r}: expected COMPONENT.EFFECT@T[*MAGNITUDE][+DURATION]")
    try:
        comp = Component[m["comp"].upper()]
    except KeyError:
        names = ", ".join(c.name.lower() for c in Component if c != Component.NONE)
        raise ValueError(f"fault spec {spec!r}: unknown component {m['comp']!r} (one of {names})") from None
    try:
        eff = Effect[m["eff"].upper()]
    except KeyError:
        raise ValueError(f"fault spec {spec!r}: unknown effect {m['eff']!r}") from None
    if eff not in ALLOWED.get(comp, ()):
        ok = ", ".join(sorted(e.name.lower() for e in ALLOWED.get(comp, ())))
        raise ValueError(f"fault spec {spec!r}: {comp.name.lower()} cannot have {eff.name.lower()} (allowed: {ok})")
    packs = 1 if n_slots is None else n_slots.get(Component.BATTERY, 0)
    if comp == Component.BATTERY and not m["idx"] and packs <= 1:
        idx = 1  # `battery` of a one-pack vehicle is its pack
    elif not m["idx"]:
        raise ValueError(f"fault spec {spec!r}: {comp.name.lower()} needs a 1-based index, e.g. {comp.name.lower()}1")
    else:
        idx = int(m["idx"])
    if idx < 1 or (n_slots is not None and idx > n_slots.get(comp, 0)):
        have = 0 if n_slots is None else n_slots.get(comp, 0)
        raise ValueError(f"fault spec {spec!r}: the vehicle has {have} {comp.name.lower()} slot(s)")
    mag = float(m["mag"]) if m["mag"] else DEFAULT_MAGNITUDE.get(eff, 1.0)
    dur = float(m["dur"]) if m["dur"] else math.inf
    if eff == Effect.FLAMEOUT and not m["dur"]:
        raise ValueError(f"fault spec {spec!r}: flameout is recoverable and needs +DURATION")
    return FaultEvent(comp, idx - 1, eff, float(m["t"]), mag, dur)
