"""The hexa- and octocopters of the paper's section II.B, sized from the electric quadrotor by
the published rule for a fair multicopter comparison: equal gross weight and equal total disk
area (Bahr, McKay, Niemiec, Gandhi, "Handling qualities of fixed-pitch, variable-speed
multicopters for urban air mobility", Aeronautical Journal 2021). The paper gives no data for
them, so everything not listed here is the electric quadrotor's number with its source
(vehicles/quad_electric.py). NASA's own trade (Withrow-Maser, Malpica, Nagami, VFS Forum)
kept payload and mission and let weight and power grow instead; equal weight is chosen here so
that the DET compares architectures, not sizing.

Abbreviations as in quad_electric.py, plus
  [B21] Bahr et al. 2021 (above);   [W22] Withrow-Maser, Malpica, Nagami, "Multirotor
  configuration trades informed by handling qualities for UAM", VFS Forum 78, 2022;
  [BA23] Barnes et al., VFS Forum 79, 2023 (six-passenger RPM-controlled hexacopter);
  [M20] Malpica, Withrow-Maser 2020 (one-passenger VRPM quad: 450 ft/s tip speed).
"""
from __future__ import annotations

import dataclasses
import math

from vehicles import quad_electric
from vehicles.common import VehicleSpec, hub_ring

FT = quad_electric.FT
QUAD = quad_electric.SPEC


def equal_disk_area(n: int) -> float:
    """Rotor radius [m] of n rotors with the quadrotor's total disk area [B21]: 3.99 sqrt(4/n)."""
    return QUAD.radius * math.sqrt(QUAD.n_rotors / n)


def sized_like_quad(name: str, description: str, n: int, spins: tuple[int, ...], **changes) -> VehicleSpec:
    """The electric quadrotor with n rotors of equal total disk area on a ring, each on its own
    motor (no cross-shafting), and the given changes."""
    radius = equal_disk_area(n)
    # EST: the quad's radii of gyration [m] grow with the hub ring (rotors, motors and booms move
    # out; the cabin stays): k = k_quad x ring / ring_quad, stored over the new rotor radius
    grow = hub_ring(radius, n, QUAD.hub_spacing) / QUAD.hub_ring_radius
    gyration = tuple(g * QUAD.radius * grow / radius for g in QUAD.gyration)
    return dataclasses.replace(
        QUAD, name=name, description=description, n_rotors=n, spins=spins, radius=radius,
        gyration=gyration,
        rear_rise=0.0,  # EST: a flat rotor ring (no published geometry; [W22] draws coplanar rotors)
        drivetrain="independent",
        eta_cross=1.0,  # no cross-shafting
        eta_clutch=1.0,  # EST: no overrunning clutch between a rotor and its only motor
        hub_inertia=0.0,  # no central shaft
        **changes,
    )
