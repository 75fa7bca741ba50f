"""Slot inventories of the vehicles: how many slots of each component kind they have.

Keyed by vehicle name (DESIGN.md 8). The FMECA loader checks every ``component`` against
these, so a catalog cannot name a part the vehicle does not have.
"""

from __future__ import annotations

from sim_jax.faults import Component, slot_name

_ELECTRIC_DRIVETRAIN = {
    Component.MOTOR: 4,
    Component.RSHAFT: 4,
    Component.XSHAFT: 4,
    Component.GEARBOX: 4,
    Component.BEARING: 4,
    Component.CLUTCH: 4,
}

def _per_rotor(n: int, gearbox: bool) -> dict[Component, int]:
    """A motor per rotor, no cross-shafting (hexa- and octocopters): motor, rotor shaft and
    bearing i of rotor i, its reduction gearbox where the motor is geared, and the battery."""
    inv = {Component.MOTOR: n, Component.RSHAFT: n, Component.BEARING: n, Component.BATTERY: 1}
    return {**inv, Component.GEARBOX: n} if gearbox else inv


INVENTORIES: dict[str, dict[Component, int]] = {
    "quad_electric": {**_ELECTRIC_DRIVETRAIN, Component.BATTERY: 1},
    "quad_hybrid": {
        **_ELECTRIC_DRIVETRAIN,
        Component.BATTERY: 1,
        Component.ENGINE: 1,
        Component.GENERATOR: 1,
    },
    # Two turboshafts through clutches into a central gearbox (gearbox5) and cross-shafts to
    # the four rotor gearboxes.
    "quad_turboshaft": {
        Component.ENGINE: 2,
        Component.RSHAFT: 4,
        Component.XSHAFT: 4,
        Component.GEARBOX: 5,
        Component.BEARING: 4,
        Component.CLUTCH: 2,
    },
    "hexa_vp": _per_rotor(6, gearbox=True),
    "hexa_vrpm": _per_rotor(6, gearbox=False),  # direct-drive motors
    "hexa_vrpm_ppnnpn": _per_rotor(6, gearbox=False),
    "octo_vrpm": _per_rotor(8, gearbox=False),
}


def inventory(vehicle: str, battery_packs: int = 1) -> dict[Component, int]:
    """The slot counts of ``vehicle`` with its battery split into ``battery_packs`` packs (a
    design variant's, vehicles.design); KeyError names the known vehicles."""
    try:
        inv = dict(INVENTORIES[vehicle])
    except KeyError:
        raise KeyError(f"unknown vehicle {vehicle!r} (known: {', '.join(INVENTORIES)})") from None
    if battery_packs != 1:
        if Component.BATTERY not in inv:
            raise KeyError(f"vehicle {vehicle!r} has no battery to split into {battery_packs} packs")
        inv[Component.BATTERY] = battery_packs
    return inv


def slot_names(inv: dict[Component, int]) -> dict[str, tuple[Component, int]]:
    """Every slot of an inventory by its name: {'motor1': (MOTOR, 0), ..., 'battery1': ...}."""
    return {slot_name(c, i): (c, i) for c, n in inv.items() for i in range(n)}
