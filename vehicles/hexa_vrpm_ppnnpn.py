"""Variable-RPM hexacopter with the alternate PPNNPN spin layout: the same vehicle as hexa_vrpm
with rotors 2-4 spun the other way round, the layout Du, Quan and Cai find controllable after
most single rotor failures (the classical PNPNPN is not)."""
import dataclasses

from vehicles import hexa_vrpm

SPEC = dataclasses.replace(
    hexa_vrpm.SPEC, name="hexa_vrpm_ppnnpn",
    description="6-passenger electric hexacopter, fixed pitch, variable RPM, 6 x direct-drive PMSM, PPNNPN",
    spins=(1, 1, -1, -1, 1, -1),  # PPNNPN
)
