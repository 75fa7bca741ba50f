"""Electric powertrain of a cross-shafted multicopter: master-follower speed control, PMSM
drives and the battery pack, composed into one stage of the vehicle step (paper III.E-F).

The battery's previous-step voltage and available power feed the drives (breaking the algebraic
loop drive <-> pack); the pack then delivers the sum of the drives' electrical power.
"""
from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from sim_jax import battery as bt
from sim_jax import electric_drive as ed
from sim_jax import speed_control as sc
from sim_jax.faults import Component, FaultSet, detected
from sim_jax.powertrain import PowerOut


class ElectricParams(NamedTuple):
    drive: ed.DriveParams
    battery: bt.BatteryParams
    speed: sc.SpeedCtlParams


class ElectricState(NamedTuple):
    speed: sc.SpeedCtlState
    drive: ed.DriveState
    battery: bt.BatteryState
    v_bus: jnp.ndarray  # () DC bus voltage of the previous step [V]
    p_available: jnp.ndarray  # () mission power limit of the pack, previous step [W]
    p_emergency: jnp.ndarray  # () emergency power limit of the pack, previous step [W]


def drives_step(p: ElectricParams, s: ElectricState, omega_ref, omega_m, group, off, p_bus, p_bus_fault,
                faults: FaultSet, t, dt):
    """Master-follower speed loop and the n drives, sharing the bus power limit p_bus [W]
    (p_bus_fault after a detected motor fault) among the drives still running; drives flagged
    ``off`` (n,) bool get no current. Returns (SpeedCtlState, DriveState, DriveOut)."""
    n = omega_m.shape[0]
    faulted = detected(faults, Component.MOTOR, n, t)
    speed, iq_req = sc.speed_control(p.speed, s.speed, omega_ref, omega_m, group, faulted, dt)
    iq_req = jnp.where(off, 0.0, iq_req)
    limit = jnp.where(jnp.any(faulted), p_bus_fault, p_bus)
    share = limit / jnp.maximum(jnp.sum(~s.drive.shutdown), 1)
    drive, dout = ed.drive_step(p.drive, s.drive, iq_req, omega_m, s.v_bus, faults, t, dt, share)
    return speed, drive, dout


def pack_step(p: ElectricParams, s: ElectricState, speed, drive, dout: ed.DriveOut, p_request,
              faults: FaultSet, t, dt) -> tuple[ElectricState, PowerOut]:
    """The pack delivers p_request [W] (the drives' draw, less what another source gives);
    returns the new state and the electric PowerOut (energy reserve = SoC)."""
    pack, bout = bt.battery_step(p.battery, s.battery, p_request, faults, t, dt)
    new = ElectricState(speed, drive, pack, bout.voltage, bout.p_available, bout.p_emergency)
    out = PowerOut(dout.torque, dout.p_shaft, bout.soc, iq=dout.iq, motor_temp=jnp.maximum(dout.t_em, dout.t_esc),
                   battery_voltage=bout.voltage, battery_current=bout.current, battery_power=bout.power,
                   battery_temp=bout.temp, battery_soc=bout.soc, pack_temp=bout.pack_temp, pack_soc=bout.pack_soc,
                   winding_temp=dout.t_em, esc_temp=dout.t_esc)
    return new, out


def electric_step(p: ElectricParams, s: ElectricState, omega_ref, omega_m, group, off, faults: FaultSet, t, dt):
    """omega_ref () motor speed reference [rad/s]; omega_m (n,) motor speeds [rad/s]; group (n,)
    int32 rigid-drivetrain group of each motor; off (n,) bool drives switched off. Returns
    (ElectricState, PowerOut)."""
    speed, drive, dout = drives_step(p, s, omega_ref, omega_m, group, off, s.p_available, s.p_emergency,
                                     faults, t, dt)
    return pack_step(p, s, speed, drive, dout, jnp.sum(dout.p_elec), faults, t, dt)


def initial_electric_state(p: ElectricParams, n: int, hover_torque: float, soc0: float = 1.0,
                           packs: int = 1) -> ElectricState:
    """Drives at the hover torque [N m per drive], the battery's `packs` packs at soc0, everything
    at coolant temperature."""
    iq0 = hover_torque / ed.torque_constant(p.drive)
    drive = ed.initial_drive_state(p.drive, n)._replace(iq=jnp.full(n, iq0), iq_ref=jnp.full(n, iq0))
    pack = bt.initial_battery_state(p.battery, soc0, packs)
    v0 = bt.open_circuit_voltage(p.battery, jnp.float32(soc0))
    big = jnp.float32(1e9)
    return ElectricState(sc.initial_speed_ctl_state(n, iq0), drive, pack, v0, big, big)
