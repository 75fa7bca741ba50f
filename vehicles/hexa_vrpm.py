"""Variable-RPM hexacopter, classical PNPNPN spin layout (paper II.B; vehicles/vrpm.py)."""
from vehicles.vrpm import vrpm

SPEC = vrpm(
    "hexa_vrpm", "6-passenger electric hexacopter, fixed pitch, variable RPM, 6 x direct-drive PMSM, PNPNPN",
    n=6, spins=(1, -1, 1, -1, 1, -1),  # PNPNPN (P: counter-clockwise seen from above)
    hover_torque=1247.0,  # [N m] the hover trim's mean rotor torque (tests/test_multirotor.py)
    motor_inertia=1.5,  # EST: outer-rotor direct-drive PMSM of ~2 kN m continuous, rotor ring ~15 kg at r ~0.3 m
)
