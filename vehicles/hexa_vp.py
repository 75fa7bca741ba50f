"""Variable-pitch hexacopter (paper II.B): six collective-pitch rotors, each on its own geared
PMSM, no cross-shafting: redundancy by rotor count instead of a mechanical link. Sized from the
electric quadrotor by equal gross weight and total disk area (vehicles/multirotor.py); the same
rotor blades scaled to R = 3.26 m, tip speed and solidity kept (so the same blade loading
C_T/sigma in hover)."""
from __future__ import annotations

from vehicles.common import MotorSpec
from vehicles.multirotor import QUAD, sized_like_quad

SPEC = sized_like_quad(
    "hexa_vp", "6-passenger electric hexacopter, collective pitch, 6 x geared PMSM, no cross-shafting",
    n=6,
    spins=(1, -1, 1, -1, 1, -1),  # PNPNPN, the classical layout (P: counter-clockwise seen from above)
    motors=MotorSpec(
        # EST: sized for one rotor out: the most loaded motor of the rotor-out hover trims needs
        # 120 kW (rotor 6 lost, yaw given up: rotor 1 carries the forward CG alone at the front;
        # tests/test_multirotor.py checks MCP covers it); IRP / MCP = 1.51 as the quadrotor's
        # NDARC drive ([P] Fig. 11)
        mcp=122.0e3, irp=122.0e3 * QUAD.motors.irp / QUAD.motors.mcp,
        rated_speed=QUAD.motors.rated_speed,  # [P] Fig. 11: 8 krpm, through the quad's planetary gearbox
        inertia=QUAD.motors.inertia * 122.0 / 83.0,  # EST: the quad's motor scaled by power
    ),
)
