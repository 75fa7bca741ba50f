"""The vehicles uam-det knows, by name."""
from __future__ import annotations

from vehicles import hexa_vp, hexa_vrpm, hexa_vrpm_ppnnpn, octo_vrpm, quad_electric, quad_hybrid, quad_turboshaft
from vehicles.common import VehicleSpec

VEHICLES: dict[str, VehicleSpec] = {v.SPEC.name: v.SPEC for v in (
    quad_electric, quad_hybrid, quad_turboshaft, hexa_vp, hexa_vrpm, hexa_vrpm_ppnnpn, octo_vrpm)}


def spec(name: str) -> VehicleSpec:
    try:
        return VEHICLES[name]
    except KeyError:
        raise ValueError(f"unknown vehicle {name!r} (known: {', '.join(sorted(VEHICLES))})") from None
