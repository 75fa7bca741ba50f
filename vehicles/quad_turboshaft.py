"""NASA RVLT six-passenger turboshaft quadrotor, as flown in the paper (Table 1-2, III.C-D, Fig. 9).

Two turboshafts drive the four cross-shafted rotors through overrunning clutches and a central
gearbox. Numbers not listed here are the electric quadrotor's (vehicles/quad_electric.py, with
their sources): the same NASA rotor and airframe technology (blades, Lock number, flap
frequency, figure of merit, layout proportions, radii of gyration over R, transmission losses)
and the same NDARC mission. Abbreviations as in vehicles/quad_electric.py, and
  [T] the trim power curve of this model (vehicles.build.best_range_speed), at SLS ISA.
"""
from __future__ import annotations

from dataclasses import replace

from sim_jax.turboshaft import HP
from vehicles import quad_electric
from vehicles.common import EngineSpec

FT, LB, KT = 0.3048, 0.45359237, 0.514444

SPEC = replace(
    quad_electric.SPEC,
    name="quad_turboshaft",
    description="6-passenger turboshaft quadrotor, collective pitch, 2 turboshafts, central gearbox",
    gross_mass=3734 * LB,  # [P] Table 2
    radius=9.2 * FT,  # [S18] 9.2 ft (2.80 m): disk loading 3.5 lb/ft^2
    solidity=0.065,  # [S18]
    tip_speed=550 * FT,  # [S18] -> 59.9 rad/s (572 rpm)
    cg_forward=0.14 * 9.2 * FT,  # EST: 0.14 R as the electric quad ([M20] proportions)
    drag_area=tuple(d * (3734 / 6469) ** (2 / 3) for d in quad_electric.SPEC.drag_area),
    #   EST: the electric quad's D/q scaled by (weight ratio)^(2/3) (geometrically similar
    #   fuselage; no NASA figure for this vehicle in our sources): x 10.3 ft^2
    hub_inertia=3.0,  # EST: central gearbox with the engines' combining gears, rotor-equivalent
    #   (the electric quad's cross-shaft hub 2.0 plus the combining stage)
    gearbox_inertia=10.0,  # EST: rotor gearbox input stage, ~0.003 kg m^2 at ~57x rotor speed
    cruise_speed=112 * KT,  # [T]: best-range speed (max V / fuel flow) of this model, 112.0 kt
    #   on a 5-kt grid (tests recompute it); the electric quad's model gives 85 kt (NASA: 98 kt),
    #   and [P] V.C: the turboshaft quad cruises faster than the electric one
    climb_speed=60 * KT,  # EST: as the electric quad, near the minimum-power speed
    powertrain="turboshaft",
    drivetrain="central_gearbox",  # [P] Fig. 9: engines -> central gearbox -> cross-shafts -> rotor gearboxes
    motors=None,
    battery_energy=None,
    engines=EngineSpec(
        mrp=450 * HP,  # [P] III.D: NPSS model of MRP 450 hp at SLS (Table 2's 240 hp: NDARC rating)
        count=2,  # [P] Table 1
        fuel_capacity=102.0,  # EST: NDARC-like sizing by vehicles.build.mission_fuel, 101.9 kg:
        #   two legs (hovers, climb to 4,000 ft, 37.5 nm at 112 kt) + 20 min reserve at 112 kt
    ),
)
