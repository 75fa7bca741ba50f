"""Wind specs of `det simulate --wind` and study files: ';'-separated parts, SI units.

``calm`` | ``steady=N,E[,D]`` (air velocity, m/s) | ``gust=N,E,D@T0+LEN`` (1-cosine peak, m/s,
start and duration, s) | ``turbulence=SIGMA[@SEED]`` (Dryden intensity, m/s, all axes).
Example: ``steady=-5,0;gust=0,6,0@20+4;turbulence=1``.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from sim_jax.atmosphere import WindParams


def _floats(text: str, n_min: int, n_max: int, part: str) -> list[float]:
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        raise ValueError(f"wind {part!r}: numbers expected") from None
    if not n_min <= len(vals) <= n_max:
        raise ValueError(f"wind {part!r}: {n_min} to {n_max} numbers expected")
    return vals + [0.0] * (3 - len(vals))


def wind_fields(spec: str | None) -> dict[str, np.ndarray]:
    """The WindParams fields ``spec`` sets (none for calm); ValueError naming the bad part.
    Needs no JAX, so a study's wind is checked before the models load (det.preflight)."""
    fields: dict[str, np.ndarray] = {}
    if not spec or spec.strip() == "calm":
        return fields
    for part in spec.split(";"):
        key, _, val = part.strip().partition("=")
        if key == "steady":
            fields["steady"] = np.float32(_floats(val, 2, 3, part))
        elif key == "gust":
            amp, _, timing = val.partition("@")
            t0, _, length = timing.partition("+")
            if not t0 or not length:
                raise ValueError(f"wind {part!r}: gust=N,E,D@T0+LEN expected")
            fields.update(gust_amp=np.float32(_floats(amp, 3, 3, part)), gust_t0=np.float32(_number(t0, part)),
                          gust_len=np.float32(_number(length, part)))
        elif key == "turbulence":
            sigma, _, seed = val.partition("@")
            fields.update(turb_sigma=np.full(3, _number(sigma, part), np.float32),
                          turb_seed=np.int32(_number(seed or "0", part, int)))
        else:
            raise ValueError(f"wind {part!r}: unknown part (calm, steady=, gust=, turbulence=)")
    return fields


def _number(text: str, part: str, kind=float):
    try:
        return kind(text)
    except ValueError:
        raise ValueError(f"wind {part!r}: {text!r} is not a{'n integer' if kind is int else ' number'}") from None


def parse_wind(spec: str | None) -> WindParams:
    """The wind of ``spec`` (module docstring)."""
    from sim_jax.atmosphere import calm_wind

    return calm_wind()._replace(**wind_fields(spec))
