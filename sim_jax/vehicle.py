"""The vehicle: one step of every part, composed as a flat chain of pure stages.

``step(cfg, params, state, faults) -> (state, outputs)``: environment, fault masks, guidance,
flight control, drives, RK4 of the mechanical plant, ground contact, metrics. A branch that
ends (mission done, ground contact off-plan, upset, non-finite numbers) is absorbed: its state
stops changing, so padded or finished branches cost no bookkeeping.
"""
from __future__ import annotations

from dataclasses import dataclass
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp

from sim_jax import atmosphere, controller, guidance, metrics, safe_math, transmission
from sim_jax import hazard as hz
from sim_jax import electric_drive as ed
from sim_jax.airframe import body_to_ned
from sim_jax.faults import Component, Effect, FaultSet, active, detected_effect, detected_scale, scale
from sim_jax.electric_powertrain import ElectricParams, ElectricState, electric_step
from sim_jax.hybrid_powertrain import HybridParams, HybridState, hybrid_step
from sim_jax.powertrain import PowerOut
from sim_jax.turboshaft_powertrain import TurboshaftPowertrainParams, TurboshaftPowertrainState, turboshaft_powertrain_step
from sim_jax.mission import PHASE_CODE, Kind
from sim_jax.plant import Mech, PlantInputs, PlantParams, hub_air_velocity, loads, rk4
from sim_jax.rotor import zero_thrust_pitch


ALT_WASHOUT = 0.05
"""[1/s] The commanded altitude integrates the climb-rate reference and relaxes to the actual
altitude with a 20 s time constant, so a lasting small tracking error stays bounded while a
fault-driven sink shows as altitude loss (metric max_altitude_loss)."""


@dataclass(frozen=True)
class VehicleConfig:
    """Static settings: they shape the compiled program."""

    name: str
    drivetrain: transmission.DrivetrainConfig
    powertrain: str = "electric"  # key of POWERTRAINS: which stage drives the drivetrain
    thrust_control: str = "collective"  # key of THRUST_CONTROLS: what the rotor commands set
    dt: float = 0.02  # vehicle step [s]
    n_fault_slots: int = 3  # K: fault events per branch
    turbulence: bool = True  # False in air without Dryden turbulence (zero intensities): the
    # noise is not drawn and the turbulence state stays zero, as drawing it would leave it


class VehicleParams(NamedTuple):
    plant: PlantParams
    control: controller.ControlParams
    guidance: guidance.GuidanceParams
    power: ElectricParams | TurboshaftPowertrainParams | HybridParams  # cfg.powertrain's
    wind: atmosphere.WindParams
    ground_altitude: jnp.ndarray  # () pressure altitude of the ground [m]
    delta_isa: jnp.ndarray  # () ISA temperature offset [K]
    x_final: jnp.ndarray  # () planned final destination along x [m]
    upset_attitude: jnp.ndarray  # () attitude beyond which control is lost for good [rad]
    upset_rate: jnp.ndarray  # () body rate beyond which the airframe is tumbling [rad/s]
    hazard: hz.HazardParams = hz.EMPTY  # C state-dependent hazard channels


class VehicleState(NamedTuple):
    mech: Mech
    integ: jnp.ndarray  # (4,) LQI integrators (tracked outputs)
    power: ElectricState | TurboshaftPowertrainState | HybridState  # cfg.powertrain's
    guid: guidance.GuidanceState
    turb: jnp.ndarray  # (3,) Dryden turbulence velocity NED [m/s]
    alt_cmd: jnp.ndarray  # () commanded altitude: integrated climb reference, washed out to h [m]
    metrics: metrics.Metrics
    t: jnp.ndarray  # () mission time [s]
    k: jnp.ndarray  # () int32 step counter (turbulence noise index)
    done: jnp.ndarray  # () bool: branch absorbed
    finite: jnp.ndarray  # () bool: numbers stayed finite
    hazard: jnp.ndarray = hz.EMPTY.reference  # (C,) excess hazard exposure [s] (sim_jax.hazard)


class Outputs(NamedTuple):
    """Per-step quantities for time series (DESIGN.md 13)."""

    phase: jnp.ndarray  # () int32 PHASE_CODE
    collective: jnp.ndarray  # (n_rotors,) [rad]
    rotor_thrust: jnp.ndarray  # (n_rotors,) [N]
    rotor_torque: jnp.ndarray  # (n_rotors,) [N m]
    power: PowerOut  # powertrain outputs


class Powertrain(NamedTuple):
    """A powertrain stage: step(params, state, omega_ref (n,) [rad/s], omega_units (n,) [rad/s],
    group (n,) int32, off (n,) bool (units switched off: unloaded_drives), rho_ratio (), faults,
    t, dt) -> (state, PowerOut), ratings(params) -> (continuous, maximum) shaft power of one
    power unit [W] (MCP and IRP or MRP), and health(params, state) -> ((n,) torque capacity
    each unit reports [-] (an electric drive's thermal derating), (n,) bool units their own
    protection has switched off for good (a drive past its shutdown temperature))."""

    step: Callable
    ratings: Callable
    health: Callable


def _drive_health(p: ed.DriveParams, s: ed.DriveState) -> tuple[jnp.ndarray, jnp.ndarray]:
    return ed.thermal_capacity(p, s.t_em, s.t_esc), s.shutdown


def _engine_health(p, s: TurboshaftPowertrainState) -> tuple[jnp.ndarray, jnp.ndarray]:
    """The engines share the central gearbox: one lost (a fault event, or its overspeed trip)
    takes no rotor with it, and no configuration is designed for both lost."""
    return jnp.ones(s.engine.ng.shape), jnp.zeros(s.engine.ng.shape, bool)


def _electric(p, s, omega_ref, omega_units, group, off, rho_ratio, f, t, dt):
    return electric_step(p, s, omega_ref, omega_units, group, off, f, t, dt)


def _turboshaft(p, s, omega_ref, omega_units, group, off, rho_ratio, f, t, dt):
    # engines drive the central gearbox, which only a clutch fracture takes from them; the
    # engine's own fuel control then holds its free turbine (no switch-off is modelled)
    return turboshaft_powertrain_step(p, s, omega_ref, omega_units, rho_ratio, f, t, dt)


POWERTRAINS: dict[str, Powertrain] = {
    "electric": Powertrain(_electric, lambda p: (p.drive.p_mcp, p.drive.p_irp),
                           lambda p, s: _drive_health(p.drive, s.drive)),
    "turboshaft": Powertrain(_turboshaft, lambda p: (p.engine.p_mcp, p.engine.p_mrp), _engine_health),
    "hybrid": Powertrain(hybrid_step, lambda p: (p.elec.drive.p_mcp, p.elec.drive.p_irp),
                         lambda p, s: _drive_health(p.elec.drive, s.elec.drive)),
}
"""Stages by VehicleConfig.powertrain (a static string: the choice is made at trace time)."""


class ThrustControl(NamedTuple):
    """How rotor commands act: rotor_inputs(control params, command (n,), omega_nominal) ->
    (collective (n,) [rad], rotor speed reference (n,) or () [rad/s]); feedback(mech, rotor
    nodes, powertrain state) -> the regulated states beyond controller.regulated_state;
    speed_floor(control params, omega_nominal) -> () the speed [rad/s] a rotor that still
    works never falls below, against which the rotor-speed metrics are taken."""

    rotor_inputs: Callable
    feedback: Callable
    speed_floor: Callable


THRUST_CONTROLS: dict[str, ThrustControl] = {
    "collective": ThrustControl(lambda cp, cmd, om: (cmd, om), lambda m, nodes, ps: jnp.zeros(0, m.omega.dtype),
                                lambda cp, om: om),
    "rpm": ThrustControl(lambda cp, cmd, om: (cp.fixed_pitch, cmd * om),
                         lambda m, nodes, ps: jnp.concatenate([m.omega[nodes], ps.speed.integ]),
                         lambda cp, om: cp.cmd_min * om),
}
"""Stages by VehicleConfig.thrust_control: collective pitch at a governed rotor speed (its
nominal speed is the floor), or fixed pitch with each rotor's speed reference commanded
(variable RPM; its speed loop and rotor speed are states of the LQI, sim_jax.trim; the lowest
speed the controller may command is the floor: slower, the rotor no longer obeys)."""


def _unloaded_pitch(p: "VehicleParams", m: Mech, wind, config, rotor_nodes, collective):
    """(n_rotors,) collective [rad]: a collective-pitch rotor its configuration does without
    (controller.ControlParams.rotor_off) pitched to no thrust while its dead drive spins down
    (rotor.zero_thrust_pitch, from the rotor's speed and the hub's airspeed); the rest as
    commanded. Held at its trim pitch, hexa_vp's rotor 1, lost at 50 m/s, slowed with its disk
    tilted into the flow and pushed down with up to 1.7 kN (no autorotation there: the air comes
    through the disk from above), which the design, where the rotor is stopped, does not know."""
    idle = zero_thrust_pitch(p.plant.rotor, m.omega[rotor_nodes], hub_air_velocity(p.plant, m.body, wind), m.flap)
    idle = jnp.clip(idle, p.control.cmd_min, p.control.cmd_max)
    return jnp.where(p.control.rotor_off[config], idle, collective)


CONTROLLED_ATTITUDE = 0.35  # [rad] EST: 20 deg, det.classify's critical attitude; a flight whose roll
# or pitch is further than this from the trim its gains fly towards is an excursion the
# envelope's steady trims do not speak of, and its speeds are not counted in the envelope excess
# (a vehicle tumbling after a loss of control falls far beyond any envelope). Measured from the
# trim, not from level: a steady descent at 50 m/s is itself pitched 22 deg nose down

ROTOR_LOSS = ((Component.MOTOR, Effect.NO_TORQUE), (Component.MOTOR, Effect.SHORT_CIRCUIT_1))
"""Drive faults that leave its shaft without torque for good (short_circuit_1: after the trip)."""


def _rotor_paths(dcfg: transmission.DrivetrainConfig, f: FaultSet, t) -> jnp.ndarray:
    """(n_rotors, n_drives) bool: as far as the monitor knows (detected faults), drive j is
    still joined to rotor i by intact shafts."""
    label = transmission.group_labels(dcfg, transmission.link_intact(dcfg, f, t, detected_effect))
    return transmission.same_group(label[jnp.array(dcfg.rotor_nodes)], label[jnp.array(dcfg.drive_nodes)])


def lost_rotors(dcfg: transmission.DrivetrainConfig, f: FaultSet, t, shut_down=None) -> jnp.ndarray:
    """(n_rotors,) bool: as far as the monitor knows (detected faults, and shut_down (n_drives,):
    drives their own protection switched off, e.g. over temperature), no working power unit
    turns the rotor: its shaft or bearing broke, or every drive of its group is dead."""
    n_d = len(dcfg.drive_nodes)
    dead = jnp.zeros(n_d, bool) if shut_down is None else shut_down
    for comp, eff in ROTOR_LOSS:
        dead = dead | detected_effect(f, comp, eff, n_d, t)
    return ~jnp.any(_rotor_paths(dcfg, f, t) & ~dead[None, :], axis=1)


def unloaded_drives(dcfg: transmission.DrivetrainConfig, f: FaultSet, t) -> jnp.ndarray:
    """(n_drives,) bool: drives the monitor knows turn no rotor any more (their rotor's shaft
    or bearing broke). Their controllers switch them off: a speed loop tuned for the rotor's
    inertia on a bare motor shaft (about 1 % of it) is unstable, and nothing is left to drive."""
    return ~jnp.any(_rotor_paths(dcfg, f, t), axis=0)


def _torque_capacity(dcfg: transmission.DrivetrainConfig, f: FaultSet, t, reported) -> jnp.ndarray:
    """(n_rotors,) torque fraction each rotor's drive is known to have left (detected low_torque
    faults, times the capacity it reports, `reported` (n_drives,): its thermal derating) where
    each rotor has its own drive; 1 on shafted drivetrains, whose rotors share every drive's
    torque."""
    n_r = len(dcfg.rotor_nodes)
    if not dcfg.per_rotor:
        return jnp.ones(n_r)
    return detected_scale(f, Component.MOTOR, Effect.LOW_TORQUE, n_r, t) * reported


def _mitigation(p: VehicleParams, f: FaultSet, t, config):
    """Mitigation asked by the faults detected by time t (max over detected events: each its
    catalog's, else the vehicle's default for its component and effect) and by the gain set
    flying the vehicle (a degraded configuration may ask for more)."""
    det = (f.component != Component.NONE) & (t >= f.onset + f.latency)
    codes = p.guidance.mitigation[f.component, f.effect, f.mitigation + 1]
    return jnp.maximum(jnp.max(jnp.where(det, codes, guidance.CONTINUE)), p.guidance.mitigation_of_config[config])


def _efficiencies(cfg: VehicleConfig, p: VehicleParams, f: FaultSet, t):
    n_r, n_d = len(cfg.drivetrain.rotor_nodes), len(cfg.drivetrain.drive_nodes)
    rotor_eta = (
        p.plant.drivetrain.eta_rotor
        * scale(f, Component.GEARBOX, Effect.GEAR_SURFACE, n_r, t)
        * scale(f, Component.GEARBOX, Effect.GEAR_TOOTH_FRACTURE, n_r, t)
        * scale(f, Component.BEARING, Effect.BEARING_SPALL, n_r, t)
    )
    drive_eta = p.plant.drivetrain.eta_drive * scale(f, Component.CLUTCH, Effect.CLUTCH_DEGRADE, n_d, t)
    hub = cfg.drivetrain.hub_gearbox_slot
    if hub >= 0:  # a central gearbox: its gear faults act on every power unit's path
        drive_eta = drive_eta * (scale(f, Component.GEARBOX, Effect.GEAR_SURFACE, hub + 1, t)[hub]
                                 * scale(f, Component.GEARBOX, Effect.GEAR_TOOTH_FRACTURE, hub + 1, t)[hub])
    if cfg.drivetrain.clutch_links:  # a fractured clutch breaks its link (transmission.link_intact)
        return rotor_eta, drive_eta
    engaged = ~active(f, Component.CLUTCH, Effect.CLUTCH_FRACTURE, n_d, t)
    return rotor_eta, drive_eta * engaged


def _max_or_zero(x, like):
    """Highest of x; a temperature of a part the vehicle lacks (None) reads 0 K (below any limit)."""
    return jnp.zeros((), like.dtype) if x is None else jnp.max(x)


def _environment(cfg: VehicleConfig, p: VehicleParams, s: VehicleState, h, v_ned):
    """(air density [kg/m^3], wind NED [m/s], new turbulence state) at height h [m] and
    inertial velocity v_ned [m/s]."""
    rho, _, _ = atmosphere.isa(p.ground_altitude + h, p.delta_isa)
    turb = s.turb
    if cfg.turbulence:  # static: in calm air the PRNG's two loops per step are not compiled in
        turb = atmosphere.dryden_step(p.wind, s.turb, safe_math.norm(v_ned - p.wind.steady), h, s.k, cfg.dt)
    return rho, p.wind.steady + atmosphere.gust(p.wind, s.t) + turb, turb


def _touch_and_go(mech: Mech) -> Mech:
    """Put a vehicle that touched down between two legs back on the ground at rest vertically."""
    b = mech.body
    rot = body_to_ned(b.euler)
    v_ned = rot @ b.vel
    v_ned = v_ned.at[2].set(jnp.minimum(v_ned[2], 0.0))
    return mech._replace(body=b._replace(pos=b.pos.at[2].set(jnp.minimum(b.pos[2], 0.0)), vel=rot.T @ v_ned))


def step(cfg: VehicleConfig, p: VehicleParams, s: VehicleState, f: FaultSet):
    """Advance one branch by cfg.dt. Returns (VehicleState, Outputs)."""
    dt, t, dcfg, m = cfg.dt, s.t, cfg.drivetrain, s.mech
    dp = p.plant.drivetrain
    h = -m.body.pos[2]
    v_ned = body_to_ned(m.body.euler) @ m.body.vel
    rho, wind, turb = _environment(cfg, p, s, h, v_ned)
    contact = (h <= 0.0) & (v_ned[2] > 0.05)
    rotor_nodes = jnp.array(dcfg.rotor_nodes)
    stage = POWERTRAINS[cfg.powertrain]
    reported, shut_down = stage.health(p.power, s.power)
    lost = lost_rotors(dcfg, f, t, shut_down)
    config = controller.configuration(p.control, lost)

    with jax.named_scope("guidance"):
        gs, ref = guidance.guidance_step(p.guidance, s.guid, m.body.pos[0], h, v_ned[0], -v_ned[2], t, dt,
                                         _mitigation(p, f, t, config), contact, config)
    with jax.named_scope("controller"):
        thrust = THRUST_CONTROLS[cfg.thrust_control]
        integ, command, trim_tilt = controller.control_law(
            p.control, s.integ, m, thrust.feedback(m, rotor_nodes, s.power), ref.vx, ref.climb, dt, config,
            _torque_capacity(dcfg, f, t, reported))
        collective, omega_ref = thrust.rotor_inputs(p.control, command, dp.omega_nominal)
        if cfg.thrust_control == "collective" and p.control.rotor_off.shape[0] > 1:
            collective = _unloaded_pitch(p, m, wind, config, rotor_nodes, collective)
    label = transmission.group_labels(dcfg, transmission.link_intact(dcfg, f, t))
    reach = transmission.group_matrix(label)
    with jax.named_scope("powertrain"):
        omega_units = m.omega[jnp.array(dcfg.drive_nodes)] * dp.gear_ratio
        group = label[jnp.array(dcfg.drive_nodes)]
        power, dout = stage.step(p.power, s.power, omega_ref * dp.gear_ratio, omega_units, group,
                                 unloaded_drives(dcfg, f, t), rho / atmosphere.RHO0, f, t, dt)
    with jax.named_scope("plant"):
        rotor_eta, drive_eta = _efficiencies(cfg, p, f, t)
        u = PlantInputs(collective, dout.torque, wind, rho, reach, rotor_eta, drive_eta)
        mech = rk4(dcfg, p.plant, m, u, dt)

    kinds, labels = p.guidance.mission.kind, p.guidance.mission.phase
    # the ground supports the vehicle (no event) on the pad: at takeoff, and between two legs
    between_legs = (kinds[s.guid.seg] == Kind.TOUCHDOWN) & (
        kinds[jnp.minimum(s.guid.seg + 1, kinds.shape[0] - 1)] != Kind.DONE)
    supported = (gs.mode == guidance.CONTINUE) & (between_legs | (labels[s.guid.seg] == PHASE_CODE["takeoff"]))
    mech = jax.tree.map(lambda a, b: jnp.where(contact & supported, a, b), _touch_and_go(mech), mech)
    attitude = jnp.maximum(jnp.abs(mech.body.euler[0]), jnp.abs(mech.body.euler[1]))
    finite = jnp.all(jnp.stack([jnp.all(jnp.isfinite(x)) for x in jax.tree.leaves(mech)]))
    # an upset (attitude or body rate past loss of control) absorbs the branch while its numbers
    # are still those of a flying vehicle
    upset = (attitude > p.upset_attitude) | (safe_math.norm(mech.body.rates) > p.upset_rate)
    done = (contact & ~supported) | (kinds[gs.seg] == Kind.DONE) | upset | ~finite

    omega_rotor = mech.omega[rotor_nodes]
    p_mcp, p_max = stage.ratings(p.power)
    # rotor speed over its floor (nominal, or the lowest rpm command), over the rotors still
    # meant to turn: a lost or switched-off rotor is judged by what the vehicle does
    meant = ~(lost | p.control.rotor_off[config])
    speed_ratio = omega_rotor / thrust.speed_floor(p.control, dp.omega_nominal)
    controlled = jnp.max(jnp.abs(mech.body.euler[:2] - trim_tilt)) < CONTROLLED_ATTITUDE
    sample = metrics.Sample(
        rotor_speed_ratio=jnp.where(meant, speed_ratio, 1.0),
        attitude=attitude,
        rate=safe_math.norm(mech.body.rates),
        altitude_error=jnp.where(h > 1.0, s.alt_cmd - h, 0.0),
        path_deviation=jnp.abs(mech.body.pos[1]),
        contact_speed=jnp.where(contact, v_ned[2], 0.0),
        contact_ground_speed=jnp.where(contact, safe_math.sqrt(v_ned[0] ** 2 + v_ned[1] ** 2), 0.0),
        energy_reserve=dout.energy_reserve,
        motor_power_ratio=dout.p_shaft / p_mcp,
        above_irp=jnp.any(dout.p_shaft > p_max * (1.0 + 1e-3)),
        motor_temp=_max_or_zero(dout.motor_temp, dout.p_shaft),
        battery_temp=_max_or_zero(dout.battery_temp, dout.p_shaft),
        dest_distance=jnp.abs(mech.body.pos[0] - p.x_final),
        t=t + dt,
        envelope_excess=jnp.where((h > 1.0) & controlled,
                                  guidance.envelope_excess(p.guidance.envelope, config, v_ned[0], -v_ned[2]), 0.0),
    )
    new = VehicleState(
        mech, integ, power, gs, turb, s.alt_cmd + (ref.climb + ALT_WASHOUT * (h - s.alt_cmd)) * dt,
        metrics.update(s.metrics, sample, dt),
        t + dt, s.k + 1, done, finite, hz.excess_step(p.hazard, s.hazard, dout, p_mcp, dt),
    )
    new = jax.tree.map(lambda old, nw: jnp.where(s.done, old, nw), s, new)
    rl = loads(dcfg, p.plant, mech, u)
    out = Outputs(ref.phase, collective, rl.thrust, rl.torque, dout)
    return new, out
