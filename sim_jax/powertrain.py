"""What every powertrain stage of the vehicle step returns (electric, turboshaft, hybrid).

Fields of parts a powertrain does not have are None (an empty pytree): they cost nothing in
the compiled program and their time-series columns are absent (DESIGN.md 13).
"""
from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from sim_jax.turboshaft import TurboOut


class PowerOut(NamedTuple):
    """What the vehicle reads from its powertrain each step; n = power units (motors, engines)."""

    torque: jnp.ndarray  # (n,) shaft torque of each power unit [N m]
    p_shaft: jnp.ndarray  # (n,) [W]
    energy_reserve: jnp.ndarray  # () state of charge or remaining fuel fraction [-]
    iq: jnp.ndarray | None = None  # (n,) q-axis current of the electric drives [A]
    motor_temp: jnp.ndarray | None = None  # (n,) hotter of EM and ESC [K]
    battery_voltage: jnp.ndarray | None = None  # () [V]
    battery_current: jnp.ndarray | None = None  # () [A]
    battery_power: jnp.ndarray | None = None  # () [W]
    battery_temp: jnp.ndarray | None = None  # () hottest pack [K]
    battery_soc: jnp.ndarray | None = None  # () usable state of charge (sim_jax.battery.usable_soc) [-]
    pack_temp: jnp.ndarray | None = None  # (packs,) each battery pack's temperature [K] (sim_jax.hazard)
    pack_soc: jnp.ndarray | None = None  # (packs,) each battery pack's state of charge [-]
    engine: TurboOut | None = None  # (n_engines,) fields: speeds [rpm], power [W], fuel flow [kg/s]
    generator_power: jnp.ndarray | None = None  # () DC power to the bus [W]
    winding_temp: jnp.ndarray | None = None  # (n,) EM winding temperature [K] (sim_jax.hazard)
    esc_temp: jnp.ndarray | None = None  # (n,) ESC temperature [K] (sim_jax.hazard)
