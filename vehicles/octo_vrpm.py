"""Variable-RPM octocopter, PNPNPNPN spin layout (paper II.B; vehicles/vrpm.py)."""
from vehicles.vrpm import vrpm

SPEC = vrpm(
    "octo_vrpm", "6-passenger electric octocopter, fixed pitch, variable RPM, 8 x direct-drive PMSM, PNPNPNPN",
    n=8, spins=(1, -1, 1, -1, 1, -1, 1, -1),  # PNPNPNPN
    hover_torque=810.0,  # [N m] the hover trim's mean rotor torque (tests/test_multirotor.py)
    motor_inertia=1.0,  # EST: as hexa_vrpm's, for ~0.7 of its torque
)
