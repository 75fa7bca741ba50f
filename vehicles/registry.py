"""The vehicles uam-det knows, by name.

A vehicle's module is imported when its spec is first asked for (it imports JAX and the models,
about a second), so a study with a misspelt vehicle is refused before that: ``NAMES`` is all a
check needs. ``VEHICLES`` ({name: spec}, every module imported) is there for listings. A name may
be a design variant, ``base[key=value,...]`` (vehicles.design).
"""
from __future__ import annotations

import importlib
from functools import lru_cache

from vehicles import design
from vehicles.common import VehicleSpec

NAMES: tuple[str, ...] = (
    "quad_electric", "quad_hybrid", "quad_turboshaft", "hexa_vp", "hexa_vrpm", "hexa_vrpm_ppnnpn", "octo_vrpm",
)
"""Every vehicle, in listing order; each is the module ``vehicles.<name>`` whose SPEC has that name."""


def unknown(name: str) -> str | None:
    """Why ``name`` is no vehicle (with the known names), or None if it is one (a variant's
    overrides are checked by spec())."""
    try:
        base, _ = design.parse_variant(name)
    except design.DesignError as err:
        return str(err)
    return None if base in NAMES else f"unknown vehicle {base!r} (known: {', '.join(sorted(NAMES))})"


def base(name: str) -> str:
    """The vehicle a (variant) name is built on: its fault inventory and catalog are the base's."""
    return design.parse_variant(name)[0]


@lru_cache(maxsize=64)
def spec(name: str) -> VehicleSpec:
    """The vehicle called ``name``; a variant's base with its overrides applied (DesignError
    where one does not apply)."""
    if (why := unknown(name)) is not None:
        raise ValueError(why)
    base, overrides = design.parse_variant(name)
    return design.variant(importlib.import_module(f"vehicles.{base}").SPEC, overrides)


def __getattr__(attr: str):
    if attr == "VEHICLES":
        return {name: spec(name) for name in NAMES}
    raise AttributeError(f"module {__name__!r} has no attribute {attr!r}")
