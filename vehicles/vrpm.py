"""Variable-RPM (fixed-pitch) multicopters of the paper's section II.B: thrust and moments come
from each rotor's speed alone, commanded by the LQI and held by each direct-drive motor's speed
loop (PI on q-axis current) within its torque and current limits.

Rotor speed: NASA's RPM-controlled concepts hover at 450 ft/s tip speed instead of the
collective-pitch 550 ft/s so that the rotors can speed up for control ([M20]). The highest
commanded speed is 1.4 x hover (630 ft/s, tip Mach 0.56): thrust margin 1.4^2 = 1.96, chosen so
that a hexacopter carrying its weight on four rotors after losing one and switching off its
opposite still has control margin: those four carry 1.5 x their hover thrust on average, and
the front ones, nearer the forward CG, need 1.31 x hover speed (1.72 x thrust) in the
rotor-out hover trim, leaving 14 % of thrust for control (1.3 x, the first choice, left none). The lowest commanded
speed of a running rotor is 0.4 x hover (16 % thrust) (EST: stays clear of the stopped-rotor
region where the speed loop loses authority).

Motors, sized for control as well as power: continuous torque 1.96 x the mean hover torque,
which covers the most loaded rotor of the rotor-out hover trims (PPNNPN with rotor 2 lost:
rotor 1, next to it at the front, carries 1.95 x; PNPNPN 1.90; the octocopter 1.70;
tests/test_multirotor.py checks it) up to the base speed 1.4 x hover, and transient peak torque 2 x continuous ([BA23]: 2x rated continuous
for Level 1 limited agility), modelled as the drive's IRP (constant peak torque below base
speed). Blades: solidity scaled by (550/450)^2 so hover blade loading C_T/sigma stays the
quadrotor's, and the fixed pitch makes an isolated rotor carry its share at hover speed
(vehicles.build.fixed_pitch).
"""
from __future__ import annotations

from vehicles.common import MotorSpec, VehicleSpec
from vehicles.multirotor import FT, QUAD, sized_like_quad

HOVER_TIP_SPEED = 450 * FT  # [M20] NASA RPM-controlled quadrotor hover tip speed
MAX_SPEED_RATIO = 1.4  # see module docstring
MIN_SPEED_RATIO = 0.4  # EST, see module docstring
CONTINUOUS_OVER_HOVER = 1.96  # continuous motor torque over the mean hover torque (module docstring)
PEAK_OVER_CONTINUOUS = 2.0  # [BA23]


def vrpm(name: str, description: str, n: int, spins: tuple[int, ...], hover_torque: float,
         motor_inertia: float) -> VehicleSpec:
    """A fixed-pitch multicopter sized like the quad, with direct-drive motors sized on
    hover_torque [N m] (the rotor's hover trim torque, checked by tests/test_multirotor.py)."""
    omega_hover = HOVER_TIP_SPEED / (QUAD.radius * (4 / n) ** 0.5)
    base = MAX_SPEED_RATIO * omega_hover
    mcp = CONTINUOUS_OVER_HOVER * hover_torque * base
    return sized_like_quad(
        name, description, n=n, spins=spins,
        tip_speed=HOVER_TIP_SPEED,
        solidity=QUAD.solidity * (QUAD.tip_speed / HOVER_TIP_SPEED) ** 2,
        thrust_control="rpm", direct_drive=True,
        eta_gear=1.0,  # direct drive: no reduction gearbox
        max_speed_ratio=MAX_SPEED_RATIO, min_speed_ratio=MIN_SPEED_RATIO,
        speed_loop_bandwidth=6.0,  # EST: 10-90 % rise of a small speed step ~0.3 s (tests/test_multirotor.py)
        motors=MotorSpec(mcp=mcp, irp=PEAK_OVER_CONTINUOUS * mcp, rated_speed=base, inertia=motor_inertia),
    )
