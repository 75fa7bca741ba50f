"""The vehicles uam-det knows, by name.

A vehicle's module is imported when its spec is first asked for (it imports JAX and the models,
about a second), so a study with a misspelt vehicle is refused before that: ``NAMES`` is all a
check needs. ``VEHICLES`` ({name: spec}, every module imported) is there for listings.
"""
from __future__ import annotations

import importlib

from vehicles.common import VehicleSpec

NAMES: tuple[str, ...] = (
    "quad_electric", "quad_hybrid", "quad_turboshaft", "hexa_vp", "hexa_vrpm", "hexa_vrpm_ppnnpn", "octo_vrpm",
)
"""Every vehicle, in listing order; each is the module ``vehicles.<name>`` whose SPEC has that name."""


def unknown(name: str) -> str | None:
    """Why ``name`` is no vehicle (with the known names), or None if it is one."""
    return None if name in NAMES else f"unknown vehicle {name!r} (known: {', '.join(sorted(NAMES))})"


def spec(name: str) -> VehicleSpec:
    if (why := unknown(name)) is not None:
        raise ValueError(why)
    return importlib.import_module(f"vehicles.{name}").SPEC


def __getattr__(attr: str):
    if attr == "VEHICLES":
        return {name: spec(name) for name in NAMES}
    raise AttributeError(f"module {__name__!r} has no attribute {attr!r}")
