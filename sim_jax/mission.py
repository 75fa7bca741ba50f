"""Missions as data: a static sequence of guidance segments compiled to arrays.

The NDARC UAM mission of the paper (section II.A, Fig. 1): vertical takeoff, timed hover at
location 2 (10 s), climb at 900 ft/min, cruise at best-range speed, descent, timed hovers at
locations 5 (40 s) and 6 (15 s), landing; the leg is flown twice. Where the paper is silent the
figures of NASA's six-passenger concept mission are used (see vehicles/ for each number's source).
The inbound leg is flown as a second, identical leg further along +x (no 180 deg turn): the
profile is two-dimensional and the vehicle symmetric, so the dynamics are the same.
"""
from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

if TYPE_CHECKING:
    import jax.numpy as jnp


class Kind(IntEnum):
    VERTICAL = 0  # climb/descend vertically to h at `rate`, holding position
    HOVER = 1  # hold position and altitude for `duration`
    CLIMB = 2  # accelerate to `speed` along +x while climbing at `rate` to h
    CRUISE = 3  # fly at `speed`, holding h, until the descent point of the destination
    DESCENT = 4  # descend at `rate` to h while decelerating to stop over the destination
    TOUCHDOWN = 5  # descend at `rate` until ground contact (then the next leg, or landed)
    DONE = 6  # absorbing: mission over


PHASES = (
    "takeoff", "hover_2", "climb", "cruise", "descent", "hover_5", "hover_6", "landing",
    "landed", "hover", "divert", "emergency_landing",
)
PHASE_CODE = {name: i for i, name in enumerate(PHASES)}
SEGMENT_ROWS = 19  # rows of a segment table: the two-leg NDARC mission's 18 segments and its DONE
VERTIPORT_ROWS = 7  # vertiports of a mission: the two-leg mission's origin, 2 alternates and a destination a leg


@dataclass(frozen=True)
class Segment:
    kind: Kind
    phase: str  # label of DESIGN.md 13
    h: float = 0.0  # target altitude above ground [m]
    rate: float = 0.0  # vertical speed magnitude [m/s]
    speed: float = 0.0  # forward speed [m/s]
    duration: float = 0.0  # [s] (HOVER)
    x_dest: float = 0.0  # destination of the leg along x [m]
    leg_end: bool = False  # the leg ends when this segment ends (touchdown)


class MissionArrays(NamedTuple):
    """Segment table, every field (n_segments,) (the last segment is DONE)."""

    kind: jnp.ndarray  # int32 Kind
    phase: jnp.ndarray  # int32 PHASE_CODE
    h: jnp.ndarray  # [m]
    rate: jnp.ndarray  # [m/s]
    speed: jnp.ndarray  # [m/s]
    duration: jnp.ndarray  # [s]
    x_dest: jnp.ndarray  # [m]
    vertiports: jnp.ndarray  # (n_vertiports,) positions along x of origin, alternates, destinations [m]


@dataclass(frozen=True)
class MissionProfile:
    """Numbers of one leg of the NDARC-type mission (SI)."""

    leg_length: float  # [m]
    hover_height: float  # height of the timed hovers at 2 and 5 [m]
    low_hover_height: float  # height of the hover at 6 [m]
    cruise_height: float  # [m] above ground
    vertical_rate: float  # takeoff / landing vertical speed [m/s]
    climb_rate: float  # [m/s]
    descent_rate: float  # [m/s]
    climb_speed: float  # [m/s]
    cruise_speed: float  # [m/s]
    hover_times: tuple[float, float, float] = (10.0, 40.0, 15.0)  # at 2, 5, 6 [s]
    alternates_per_leg: int = 2  # alternate vertiports evenly spaced along each leg


def leg_segments(p: MissionProfile, x0: float) -> list[Segment]:
    x1 = x0 + p.leg_length
    t2, t5, t6 = p.hover_times
    return [
        Segment(Kind.VERTICAL, "takeoff", h=p.hover_height, rate=p.vertical_rate, x_dest=x0),
        Segment(Kind.HOVER, "hover_2", h=p.hover_height, duration=t2, x_dest=x0),
        Segment(Kind.CLIMB, "climb", h=p.cruise_height, rate=p.climb_rate, speed=p.climb_speed, x_dest=x1),
        Segment(Kind.CRUISE, "cruise", h=p.cruise_height, rate=p.descent_rate, speed=p.cruise_speed, x_dest=x1),
        Segment(Kind.DESCENT, "descent", h=p.hover_height, rate=p.descent_rate, speed=p.cruise_speed, x_dest=x1),
        Segment(Kind.HOVER, "hover_5", h=p.hover_height, duration=t5, x_dest=x1),
        Segment(Kind.VERTICAL, "landing", h=p.low_hover_height, rate=p.vertical_rate, x_dest=x1),
        Segment(Kind.HOVER, "hover_6", h=p.low_hover_height, duration=t6, x_dest=x1),
        Segment(Kind.TOUCHDOWN, "landing", rate=0.5 * p.vertical_rate, x_dest=x1, leg_end=True),
    ]


def compile_mission(segments: list[Segment], vertiports: list[float], dtype=np.float32) -> MissionArrays:
    """The segment table, padded to at least SEGMENT_ROWS rows with DONE and VERTIPORT_ROWS
    vertiports with copies of the farthest, so that every built-in mission of a vehicle has the
    same array shapes and its simulator programs are compiled once for all of them (the padding
    is never reached: DONE absorbs, and a repeated farthest port changes no min, max or argmin)."""
    import jax.numpy as jnp  # here, not above: the study checks read phase_labels() before JAX starts

    segs = segments + [Segment(Kind.DONE, "landed")] * max(1, SEGMENT_ROWS - len(segments))
    ports = sorted(vertiports)
    ports += ports[-1:] * (VERTIPORT_ROWS - len(ports))

    def col(attr, dt=dtype):
        return jnp.asarray(np.array([getattr(s, attr) for s in segs]), dtype=dt)

    return MissionArrays(
        kind=jnp.asarray([int(s.kind) for s in segs], jnp.int32),
        phase=jnp.asarray([PHASE_CODE[s.phase] for s in segs], jnp.int32),
        h=col("h"), rate=col("rate"), speed=col("speed"), duration=col("duration"), x_dest=col("x_dest"),
        vertiports=jnp.asarray(np.array(ports), dtype),
    )


def last_destination(m: MissionArrays) -> float:
    """x [m] of the mission's last destination: that of the segment before the first DONE."""
    kinds = np.asarray(m.kind)
    return float(np.asarray(m.x_dest)[int(np.argmax(kinds == Kind.DONE)) - 1])


def ndarc(p: MissionProfile, legs: int = 2) -> tuple[list[Segment], list[float]]:
    """Segments and vertiports of `legs` consecutive legs starting at x = 0."""
    segs: list[Segment] = []
    ports: list[float] = [0.0]
    for k in range(legs):
        x0 = k * p.leg_length
        segs += leg_segments(p, x0)
        n = p.alternates_per_leg
        ports += [x0 + p.leg_length * (i + 1) / (n + 1) for i in range(n)] + [x0 + p.leg_length]
    return segs, ports


def hover(p: MissionProfile, seconds: float) -> tuple[list[Segment], list[float]]:
    """Hover out of ground effect for `seconds`, starting trimmed at the hover height."""
    return [Segment(Kind.HOVER, "hover", h=p.hover_height, duration=seconds)], [0.0]


MISSIONS = "ndarc, ndarc:leg2, hover:SECONDS"


def mission_segments(name: str, p: MissionProfile) -> tuple[list[Segment], list[float]]:
    """Segments and vertiports of mission ``name``: ``ndarc`` (both legs), ``ndarc:leg2`` (one
    leg) or ``hover:SECONDS``; ValueError for any other name."""
    if name == "ndarc":
        return ndarc(p, legs=2)
    if name == "ndarc:leg2":
        return ndarc(p, legs=1)
    if name.startswith("hover:"):
        try:
            seconds = float(name.split(":", 1)[1])
        except ValueError:
            raise ValueError(f"mission {name!r}: hover:SECONDS needs a number of seconds") from None
        if not seconds > 0:
            raise ValueError(f"mission {name!r}: hover time must be positive")
        return hover(p, seconds)
    raise ValueError(f"unknown mission {name!r}: one of {MISSIONS}")


def phase_labels(name: str) -> tuple[str, ...]:
    """The phases the nominal flight of mission ``name`` passes through, each once, in order:
    the labels of Simulator.phases(), known without flying (the study checks use them). They are
    the segments' labels, which no number of the profile changes."""
    segs, _ = mission_segments(name, MissionProfile(*[1.0] * 9))
    return tuple(dict.fromkeys(s.phase for s in segs))
