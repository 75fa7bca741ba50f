"""Sampled parameters of the vehicle and the day (``[uncertainty.parameters]``, hybrid DET).

Each sampled quantity has a distribution: ``uniform`` on [low, high], or ``normal`` (mean, sd)
truncated to [low, high] where given and always to the quantity's physical bounds (a state of
charge stays in (0, 1], a mass above 0): the truncated normal's inverse CDF maps a uniform
variate into the allowed interval, so no draw is rejected.

Draws: ``method = "lhs"`` (default) is a Latin hypercube (scipy.stats.qmc.LatinHypercube,
scrambled: each of the N equal-probability strata of every quantity holds exactly one sample,
independent permutations across quantities); ``"monte_carlo"`` is plain iid uniform variates.
Both come from numpy's default_rng(seed) (seed: the table's, else the study's), so a study
draws the same samples every time.

Each sample s gets the weight 1/N and is its own DET with the same fault plan; a class's
probability is the mean over the samples of each sample's class probability.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

INF = math.inf

# name -> (unit, physical bounds [lo, hi] (open where the physics says so), what it sets)
QUANTITIES: dict[str, tuple[str, tuple[float, float], str]] = {
    "gross_mass_kg": ("kg", (0.0, INF), "gross mass (inertia scales with it, radii of gyration kept)"),
    "cg_forward_m": ("m", (-INF, INF), "CG ahead of the rotor-array centre"),
    "isa_offset_k": ("K", (-150.0, 150.0), "ISA temperature offset of the day"),
    "wind_speed_mps": ("m/s", (0.0, INF), "steady horizontal wind speed"),
    "wind_from_deg": ("deg", (-INF, INF), "direction the steady wind blows from, clockwise from north"),
    "gust_amplitude_mps": ("m/s", (0.0, INF), "peak of the 1-cosine gust of mission.wind (its direction and timing kept)"),
    "battery_soc": ("-", (0.0, 1.0), "initial battery state of charge"),
    "battery_temp_k": ("K", (0.0, INF), "initial battery pack temperature"),
}
OPEN_LO = {"gross_mass_kg", "battery_soc", "battery_temp_k"}  # 0 itself is not physical
METHODS = ("lhs", "monte_carlo")
DISTS = {"uniform": ("low", "high"), "normal": ("mean", "sd")}
OPTIONAL = {"uniform": (), "normal": ("low", "high")}


class ParameterError(ValueError):
    """A bad parameter spec: ``key`` is dotted below ``[uncertainty.parameters]``."""

    def __init__(self, key: str, what: str):
        self.key, self.what = key, what
        super().__init__(f"{key}: {what}")


@dataclass(frozen=True)
class Distribution:
    """A sampled quantity's distribution (fields unused by its kind are None)."""

    dist: str  # uniform | normal
    low: float | None = None
    high: float | None = None
    mean: float | None = None
    sd: float | None = None

    def ppf(self, u: np.ndarray, bounds: tuple[float, float]) -> np.ndarray:
        """Values at the uniform variates u (N,) in (0, 1)."""
        if self.dist == "uniform":
            return self.low + u * (self.high - self.low)
        from scipy.stats import truncnorm  # here: scipy.stats takes ~0.5 s to import, which only
        # studies that sample parameters should pay (every det run imports this module)

        a, b = self.interval(bounds)
        return truncnorm.ppf(u, (a - self.mean) / self.sd, (b - self.mean) / self.sd, loc=self.mean, scale=self.sd)

    def interval(self, bounds: tuple[float, float]) -> tuple[float, float]:
        """Support [a, b]: [low, high] within the physical bounds."""
        lo = bounds[0] if self.low is None else max(self.low, bounds[0])
        hi = bounds[1] if self.high is None else min(self.high, bounds[1])
        return lo, hi

    def toml(self) -> str:
        keys = ("dist",) + DISTS[self.dist] + OPTIONAL[self.dist]
        vals = [(k, getattr(self, k)) for k in keys if getattr(self, k) is not None]
        return "{" + ", ".join(f'{k} = "{v}"' if k == "dist" else f"{k} = {v!r}" for k, v in vals) + "}"


@dataclass(frozen=True)
class ParameterSampling:
    """``[uncertainty.parameters]``: N samples of the quantities in ``dists`` (0: off)."""

    samples: int = 0
    seed: int | None = None  # None: the study's seed
    method: str = "lhs"
    dists: tuple[tuple[str, Distribution], ...] = ()

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(n for n, _ in self.dists)

    def draw(self) -> dict[str, np.ndarray]:
        """{quantity: (N,) values} (see the module docstring)."""
        from scipy.stats import qmc  # here, as truncnorm in Distribution.ppf

        n, d = self.samples, len(self.dists)
        rng = np.random.default_rng(self.seed or 0)
        u = qmc.LatinHypercube(d=d, rng=rng).random(n) if self.method == "lhs" else rng.random((n, d))
        u = np.clip(u, 1e-12, 1.0 - 1e-12)  # the inverse CDF of an unbounded normal at 0 or 1 is infinite
        return {name: np.asarray(dist.ppf(u[:, j], QUANTITIES[name][1]), np.float64)
                for j, (name, dist) in enumerate(self.dists)}

    def toml_lines(self) -> list[str]:
        """The table as TOML lines (empty when off)."""
        if not self.samples:
            return []
        head = [f"samples = {self.samples}", f"method = \"{self.method}\""]
        head += [] if self.seed is None else [f"seed = {self.seed}"]
        return head + [f"{name} = {dist.toml()}" for name, dist in self.dists]


def _number(key: str, v) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ParameterError(key, f"expected a finite number, got {v!r}")
    return float(v)


def _distribution(name: str, v) -> Distribution:
    if not isinstance(v, dict):
        raise ParameterError(name, 'expected an inline table, e.g. {dist = "uniform", low = 0, high = 10}')
    kind = v.get("dist")
    if kind not in DISTS:
        raise ParameterError(f"{name}.dist", f"expected one of {', '.join(DISTS)}, got {kind!r}")
    allowed = ("dist",) + DISTS[kind] + OPTIONAL[kind]
    for k in v:
        if k not in allowed:
            raise ParameterError(f"{name}.{k}", f"unknown key for a {kind} distribution (known: {', '.join(allowed)})")
    for k in DISTS[kind]:
        if k not in v:
            raise ParameterError(name, f"a {kind} distribution needs {k!r}")
    d = Distribution(kind, **{k: _number(f"{name}.{k}", v[k]) for k in allowed[1:] if k in v})
    _check_support(name, d)
    return d


def _check_support(name: str, d: Distribution) -> None:
    unit, (lo, hi), _ = QUANTITIES[name]
    if d.sd is not None and d.sd <= 0.0:
        raise ParameterError(f"{name}.sd", f"must be positive, got {d.sd}")
    if d.low is not None and d.high is not None and not d.low < d.high:
        raise ParameterError(f"{name}.high", f"must exceed low ({d.low}), got {d.high}")
    if d.dist == "uniform":
        for k, x in (("low", d.low), ("high", d.high)):
            if x < lo or x > hi or (x == lo and name in OPEN_LO):
                raise ParameterError(f"{name}.{k}", f"{x} {unit} is outside the physical range [{lo}, {hi}] {unit}")
    a, b = d.interval((lo, hi))
    if not a < b:
        raise ParameterError(name, f"[low, high] leaves nothing inside the physical range [{lo}, {hi}] {unit}")


def parse_parameters(table, seed_conv: Callable) -> ParameterSampling:
    """``[uncertainty.parameters]`` from its TOML table. Raises ParameterError naming the key."""
    if not isinstance(table, dict):
        raise ParameterError("", "expected a table")
    samples, seed, method, dists = 0, None, "lhs", []
    for key, v in table.items():
        if key == "samples":
            if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= 100_000:
                raise ParameterError(key, f"expected an integer in [1, 100000], got {v!r}")
            samples = v
        elif key == "seed":
            try:
                seed = seed_conv(v)
            except ValueError as e:
                raise ParameterError(key, str(e)) from None
        elif key == "method":
            if v not in METHODS:
                raise ParameterError(key, f"expected one of {', '.join(METHODS)}, got {v!r}")
            method = v
        elif key in QUANTITIES:
            dists.append((key, _distribution(key, v)))
        else:
            raise ParameterError(key, f"unknown key (known: samples, seed, method, {', '.join(QUANTITIES)})")
    if not samples:
        raise ParameterError("samples", "missing: how many parameter samples to fly")
    if not dists:
        raise ParameterError("", f"no quantity to sample (known: {', '.join(QUANTITIES)})")
    return ParameterSampling(samples, seed, method, tuple(dists))
