"""Series-hybrid powertrain: the electric drives and pack of sim_jax.electric_powertrain, a
turboshaft directly driving a generator on the DC bus, and the energy management law between
generator and battery (paper III.D-F, V.B), one stage of the vehicle step.

Per step (previous-step quantities break the algebraic loops, as in the electric stage):
1. the energy management splits last step's bus demand (the drives' electric power) between
   generator and battery (sim_jax.energy_management); the generator may give what it could
   last step (0 while its engine is out), the battery its mission power limit, or its
   emergency limit once a motor, engine or generator fault is detected;
2. the master-follower speed loop and the drives run within the bus's supply limit;
3. the engine governs its power-turbine speed against the generator's load; the generator
   delivers the commanded DC power;
4. the pack delivers the rest of the drives' draw (or takes a recharge).
Energy reserve: the lower of the battery SoC and the remaining fuel fraction (either running
out ends the mission's energy).
"""
from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from sim_jax import battery as bt
from sim_jax import energy_management as em
from sim_jax import generator as gn
from sim_jax import turboshaft as ts
from sim_jax.electric_powertrain import ElectricParams, ElectricState, drives_step, pack_step
from sim_jax.faults import Component, FaultSet, detected
from sim_jax.turboshaft_powertrain import burn


class HybridParams(NamedTuple):
    elec: ElectricParams
    engine: ts.TurboshaftParams
    generator: gn.GeneratorParams
    ems: em.EmsParams
    fuel_capacity: jnp.ndarray  # () usable fuel at takeoff [kg]


class HybridState(NamedTuple):
    elec: ElectricState
    engine: ts.TurboshaftState  # one engine: fields (1,)
    generator: gn.GeneratorState
    p_gen: jnp.ndarray  # () last generator command [W]
    p_gen_avail: jnp.ndarray  # () DC power the generator could give last step [W]
    p_demand: jnp.ndarray  # () drives' electric power last step [W]
    fuel: jnp.ndarray  # () fuel left [kg]
    fuel_c: jnp.ndarray  # () Kahan compensation of fuel [kg]


def _fault_detected(faults: FaultSet, n_motors: int, t) -> jnp.ndarray:
    """() bool: a motor, engine or generator fault has been detected (emergency pack rating)."""
    return (jnp.any(detected(faults, Component.MOTOR, n_motors, t))
            | detected(faults, Component.ENGINE, 1, t)[0] | detected(faults, Component.GENERATOR, 1, t)[0])


def hybrid_step(p: HybridParams, s: HybridState, omega_ref, omega_m, group, off, rho_ratio, faults: FaultSet,
                t, dt):
    """omega_ref () motor speed reference [rad/s]; omega_m (n,) motor speeds [rad/s]; group (n,)
    int32 drivetrain group of each motor; off (n,) bool motors switched off; rho_ratio () density
    / SLS density. Returns (HybridState, PowerOut)."""
    e = s.elec
    p_batt = jnp.where(_fault_detected(faults, omega_m.shape[0], t), e.p_emergency, e.p_available)
    split = em.ems_split(p.ems, s.p_demand, bt.usable_soc(e.battery), s.p_gen_avail, p_batt, s.p_gen, dt)
    speed, drive, dout = drives_step(p.elec, e, omega_ref, omega_m, group, off, split.p_supply_max,
                                     split.p_supply_max, faults, t, dt)
    engine, eo = ts.turboshaft_step(p.engine, s.engine, p.generator.omega_rated, s.generator.omega[None],
                                    rho_ratio, faults, t, dt)
    gen, go = gn.generator_step(p.generator, s.generator, split.p_gen, eo.torque[0], faults, t, dt)
    p_elec = jnp.sum(dout.p_elec)
    elec, out = pack_step(p.elec, e, speed, drive, dout, p_elec - go.p_dc, faults, t, dt)
    fuel, fuel_c = burn(s.fuel, s.fuel_c, eo.fuel_flow, dt)
    new = HybridState(elec, engine, gen, split.p_gen, jnp.where(eo.off[0], 0.0, go.p_limit), p_elec, fuel, fuel_c)
    reserve = jnp.minimum(out.energy_reserve, fuel / p.fuel_capacity)
    return new, out._replace(energy_reserve=reserve, engine=eo, generator_power=go.p_dc)


def initial_hybrid_state(p: HybridParams, elec: ElectricState, p_elec: float, rho_ratio: float = 1.0) -> HybridState:
    """Drives and pack as `elec`, drawing p_elec [W] from the bus; the generator carrying what
    the energy management gives it in that steady state (the pack the rest), its engine at
    the matching steady shaft power, full tanks."""
    g = p.generator
    p_gen = jnp.minimum(jnp.float32(p_elec), p.ems.p_gen_base)
    engine = ts.initial_turboshaft_state(p.engine, 1, p_gen / g.eta, rho_ratio)
    gen = gn.initial_generator_state(g)
    z = jnp.float32(0.0)
    return HybridState(elec, engine, gen, p_gen, gn.generator_limit(g, gen, jnp.bool_(False)), jnp.float32(p_elec),
                       jnp.asarray(p.fuel_capacity, jnp.float32), z)
