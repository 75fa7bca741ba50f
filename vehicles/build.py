"""Turn a VehicleSpec into simulator parameters: rotors, airframe, drivetrain, trimmed and
LQI-scheduled controller, mission, initial state."""
from __future__ import annotations

from functools import lru_cache, partial

import jax
import jax.numpy as jnp
import numpy as np

from sim_jax import atmosphere, guidance, mission
from sim_jax.airframe import AirframeParams, RigidBody
from sim_jax.allocation import AllocationParams
from sim_jax.controller import ControlParams
from sim_jax.faults import ALLOWED, Component, Effect
from sim_jax import battery as bt
from sim_jax import efficiency_map as emap
from sim_jax import electric_drive as ed
from sim_jax import energy_management as ems
from sim_jax import generator as gn
from sim_jax import speed_control as sc
from sim_jax import turboshaft as ts
from sim_jax.electric_powertrain import ElectricParams, initial_electric_state
from sim_jax.hybrid_powertrain import HybridParams, initial_hybrid_state
from sim_jax.turboshaft_powertrain import TurboshaftPowertrainParams, initial_turboshaft_powertrain_state
from sim_jax.metrics import fresh_metrics
from sim_jax.plant import Mech, PlantParams
from sim_jax.rotor import RotorParams, solve_inflow, thrust_coefficient
from sim_jax.transmission import DrivetrainConfig, DrivetrainParams, independent, quad_central_gearbox, quad_cross_shafted
from sim_jax.trim import RpmLoop, TrimPoint, TrimSetup, guess_from, nominal_setup, trim_level
from sim_jax.vehicle import VehicleConfig, VehicleParams, VehicleState
from vehicles import disk_cache
from vehicles.common import VehicleSpec
from vehicles.configurations import MITIGATION as CONFIG_MITIGATION
from vehicles.configurations import MAX_DEV_STATE, PSI, Design, climb_axis, design_all
from vehicles.envelope import Envelope, envelope

SCHEDULE_FRACTIONS = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0, 1.12)  # of the cruise speed
COLLECTIVE_RANGE = (np.radians(-5.0), np.radians(35.0))  # [rad] commanded blade pitch
# [m] anti-windup bound of the climb-rate integrator: a variable-RPM vehicle holds a steady
# 900 ft/min climb on this integrator (the level-flight schedule has no climb power; the rotor
# speed feedback pulls towards the level trim), which needs ~60 m of climb error; 30 m left a
# 1.3 m/s shortfall
CLIMB_INTEGRATOR_LIMIT = {"collective": 30.0, "rpm": 100.0}
NO_TORQUE_LIMIT = 1e30  # [N m] the allocator's torque limit of a rotor that has none of its own

# Mitigation after a detected fault whose catalog names none (the FMECA's `mitigation` column),
# per component and effect (sim_jax.guidance codes): efficiency losses are flown on; a lost or
# degraded power path leaves the vehicle one failure from a catastrophe, so it diverts to the
# nearest vertiport ahead; a fractured bearing (the rotor may leave its hub) and a pack's cooling
# failure (thermal runaway) land now. A motor whose cooling failed derates and then shuts down
# (sim_jax.electric_drive): it diverts, as the motor loss it becomes.
_EFFECT_MITIGATION = {
    Effect.NO_TORQUE: guidance.DIVERT, Effect.LOW_TORQUE: guidance.DIVERT,
    Effect.TORQUE_RIPPLE: guidance.DIVERT, Effect.HIGH_TORQUE: guidance.DIVERT,
    Effect.SHORT_CIRCUIT_1: guidance.DIVERT, Effect.SHORT_CIRCUIT_2: guidance.DIVERT,
    Effect.SHORT_CIRCUIT_3: guidance.DIVERT, Effect.SHAFT_BREAK: guidance.DIVERT,
    Effect.BEARING_FRACTURE: guidance.LAND_NOW, Effect.GEAR_TOOTH_FRACTURE: guidance.DIVERT,
    Effect.CLUTCH_FRACTURE: guidance.DIVERT, Effect.FLAMEOUT: guidance.DIVERT,
    Effect.FAILURE: guidance.DIVERT, Effect.CELL_FAILURE: guidance.DIVERT,
    Effect.COOLING_FAILURE: guidance.LAND_NOW,
}
MITIGATION: dict[tuple[Component, Effect], int] = {
    **{(c, e): _EFFECT_MITIGATION.get(e, guidance.CONTINUE) for c, effects in ALLOWED.items() for e in effects},
    (Component.MOTOR, Effect.COOLING_FAILURE): guidance.DIVERT,
}


def mitigation_table(flown: bool = True) -> np.ndarray:
    """(n_components, n_effects, 1 + n_mitigations) int32, as sim_jax.guidance looks it up: the
    mitigation after a detected fault of a component and effect whose catalog asks for code
    m - 1 (m = 0: names none, MITIGATION's default; continue for a pair not in it). Not flown
    (a hover mission holds the hover after any fault): continue throughout."""
    n_codes = len(guidance.MITIGATIONS)
    table = np.zeros((max(Component) + 1, max(Effect) + 1, 1 + n_codes), np.int32)
    table[..., 1:] = np.arange(n_codes)
    for (c, e), code in MITIGATION.items():
        table[c, e, 0] = code
    return table if flown else np.zeros_like(table)


def _hover_ct(s: VehicleSpec) -> float:
    rho0, _, _ = atmosphere.isa(s.ground_altitude, s.delta_isa)
    return s.gross_mass * atmosphere.G0 / s.n_rotors / (float(rho0) * np.pi * s.radius**2 * s.tip_speed**2)


def calibrated_profile_drag(s: VehicleSpec) -> float:
    """Blade section cd0 [-] for which the hover figure of merit, kappa and cd0 in the blade-element
    momentum power C_P = kappa C_T^1.5 / sqrt(2) + solidity cd0 / 8, is s.figure_of_merit."""
    return float(8.0 / s.solidity * _hover_ct(s) ** 1.5 / np.sqrt(2.0) * (1.0 / s.figure_of_merit - s.kappa))


def rotor_params(s: VehicleSpec) -> RotorParams:
    """Rotor i (1-based) at azimuth (2 i - 1) 180 deg / n from the nose, clockwise seen from
    above: 1 front-right, then round to the front-left (the quadrotor's 1 front-right, 2 rear-right,
    3 rear-left, 4 front-left); rear hubs raised by rear_rise."""
    n, d = s.n_rotors, 2.0 * s.radius
    az = np.pi / n * (2 * np.arange(n) + 1)
    x_ring, ys = s.hub_ring_radius * np.cos(az), s.hub_ring_radius * np.sin(az)
    xs = x_ring - s.cg_forward
    zs = -d * (s.hub_height + s.rear_rise * (x_ring < -1e-9))
    cd0 = calibrated_profile_drag(s) if s.profile_drag is None else s.profile_drag
    chord = s.solidity * np.pi * s.radius / s.n_blades
    blade_inertia = 1.225 * s.lift_slope * chord * s.radius**4 / s.lock
    one = np.ones(n)
    return RotorParams(
        radius=one * s.radius, solidity=one * s.solidity, lift_slope=one * s.lift_slope, twist=one * s.twist,
        cd0=one * cd0, kappa=one * s.kappa, lock=one * s.lock, flap_freq=one * s.flap_freq,
        n_blades=one * s.n_blades, blade_inertia=one * blade_inertia,
        hub=np.stack([xs, ys, zs], axis=1), spin=np.array(s.spins, float),
    )


def drivetrain_config(s: VehicleSpec) -> DrivetrainConfig:
    """The spec's drivetrain: central gearbox, cross-shafted motor gearboxes, or one motor per rotor."""
    return {"central_gearbox": quad_central_gearbox, "cross_shafted": quad_cross_shafted,
            "independent": lambda: independent(s.n_rotors)}[s.drivetrain]()


def _base_inertia(s: VehicleSpec) -> np.ndarray:
    """(n_nodes,) rotor-equivalent inertia of the rotors, their gearbox (and motor) nodes and,
    on a shafted drivetrain, the hub [kg m^2]: the drivetrain without the engines."""
    rotor_j = 1.1 * s.n_blades * rotor_params(s).blade_inertia[0]  # blades + 10 % hub (EST)
    unit = s.gearbox_inertia + (s.motors.inertia * gear_ratio(s) ** 2 if s.motors else 0.0)
    hub = [] if s.drivetrain == "independent" else [s.hub_inertia]
    return np.array([rotor_j] * s.n_rotors + [unit] * s.n_rotors + hub)


@lru_cache(maxsize=8)
def engine_params(s: VehicleSpec) -> ts.TurboshaftParams:
    """The vehicle's turboshaft(s): the twin engines' governors designed on the drivetrain they
    drive; the hybrid's on its generator shaft."""
    mrp_hp = s.engines.mrp / ts.HP
    if s.powertrain == "hybrid":
        return ts.hybrid_engine_params(mrp_hp)
    return ts.quad_turboshaft_engine_params(float(_base_inertia(s).sum()), s.omega_nominal, s.engines.count, mrp_hp)


def gear_ratio(s: VehicleSpec) -> float:
    """Power-unit speed over rotor speed [-]: motor rated speed, or engine rated PT speed; 1 for
    motors on the rotor shaft."""
    if s.powertrain == "turboshaft":
        return float(engine_params(s).np_rated) / s.omega_nominal
    return 1.0 if s.direct_drive else s.motors.rated_speed / s.omega_nominal


def n_units(s: VehicleSpec) -> int:
    """Power units driving the drivetrain: motors, or engines."""
    return len(drivetrain_config(s).drive_nodes)


def plant_params(s: VehicleSpec) -> PlantParams:
    rp = rotor_params(s)
    k = np.array(s.gyration) * s.radius
    af = AirframeParams(np.float64(s.gross_mass), s.gross_mass * k**2, np.array(s.drag_area))
    inertia = _base_inertia(s)
    if s.powertrain == "turboshaft":  # engine nodes: the power turbines, rotor-equivalent
        inertia = np.concatenate([inertia, np.full(n_units(s), float(engine_params(s).pt_inertia) * gear_ratio(s) ** 2)])
    dp = DrivetrainParams(
        inertia=inertia, gear_ratio=np.full(n_units(s), gear_ratio(s)), eta_drive=np.full(n_units(s), s.eta_clutch),
        eta_rotor=np.full(s.n_rotors, s.eta_gear * s.eta_cross), omega_nominal=np.float64(s.omega_nominal),
    )
    return PlantParams(af, rp, dp)


def mixer(s: VehicleSpec) -> np.ndarray:
    """(n_rotors, n_u) rotor command per control. Shafted quadrotors: collective, longitudinal
    (nose up), lateral (right roll), pedal (nose right) to the four collectives. One motor per
    rotor: each rotor is its own control (the LQI allocates; a lost rotor is a lost column)."""
    if s.drivetrain == "independent":
        return np.eye(s.n_rotors)
    rp = rotor_params(s)
    return np.stack([np.ones(4), np.sign(rp.hub[:, 0]), -np.sign(rp.hub[:, 1]), rp.spin], axis=1)


def command_range(s: VehicleSpec) -> tuple[float, float]:
    """Bounds of a running rotor's command: collective [rad], or speed over nominal [-]."""
    return (s.min_speed_ratio, s.max_speed_ratio) if s.thrust_control == "rpm" else COLLECTIVE_RANGE


def _rho(s: VehicleSpec) -> float:
    return float(atmosphere.isa(s.ground_altitude, s.delta_isa)[0])


def trim_setup(s: VehicleSpec) -> TrimSetup:
    """The intact vehicle's controls: collective through the mixer, or fixed pitch and the rotor
    speed references with the motors' speed PI (sim_jax.trim.RpmLoop)."""
    rpm = None
    if s.thrust_control == "rpm":
        sp = electric_params(s).speed
        kt = float(ed.torque_constant(electric_params(s).drive))
        rpm = RpmLoop(np.full(s.n_rotors, fixed_pitch(s)), float(sp.kp), float(sp.ki), kt)
    return nominal_setup(mixer(s), s.n_rotors, rpm, command_range(s))


def fixed_pitch(s: VehicleSpec) -> float:
    """Blade root pitch [rad] of a fixed-pitch rotor: an isolated rotor at the nominal speed in
    hover out of ground effect carries its share of the weight (C_T of _hover_ct)."""
    rp = rotor_params(s)
    one = jax.tree.map(lambda a: np.asarray(a)[:1], rp._replace(hub=rp.hub[:1]))
    ct = _hover_ct(s)
    zero = np.zeros(1)
    theta = np.full(1, 0.2)
    for _ in range(30):  # C_T is affine in theta at a given inflow: fixed-point on the inflow
        lam = solve_inflow(one, theta, zero, zero)
        theta = theta + (ct - thrust_coefficient(one, theta, zero, lam)) / (0.5 * one.solidity * one.lift_slope / 3.0)
    return float(np.asarray(theta)[0])


@lru_cache(maxsize=16)
def designs(s: VehicleSpec) -> tuple[Design, ...]:
    """Gain schedules of the intact vehicle and, with one motor per rotor, of each rotor lost
    (vehicles.configurations)."""
    speeds = tuple(frac * s.cruise_speed for frac in SCHEDULE_FRACTIONS)
    return disk_cache.cached("designs", s, lambda: design_all(
        drivetrain_config(s), plant_params(s), trim_setup(s), _rho(s), speeds, command_range(s), s.thrust_control,
        s.drivetrain == "independent", partial(rotor_torque_limit, s), climb_axis(s.climb_rate, s.descent_rate)))


def rotor_torque_limit(s: VehicleSpec, omega_rotor: np.ndarray) -> np.ndarray:
    """Most torque [N m] each rotor's drives can give it at rotor speed omega_rotor [rad/s]: the
    IRP (or peak) torque, constant below the base speed, constant power above, through the gears
    (shafted drivetrains: every motor's share; engines: their MRP)."""
    if s.powertrain == "turboshaft":
        return np.full_like(omega_rotor, np.inf)
    motor_speed = np.maximum(omega_rotor * gear_ratio(s), s.motors.rated_speed)
    share = n_units(s) / s.n_rotors
    return share * s.motors.irp / motor_speed * gear_ratio(s) * s.eta_gear * s.eta_cross * s.eta_clutch


def trim_schedule(s: VehicleSpec) -> tuple[TrimPoint, ...]:
    """The intact vehicle's trims at the scheduled speeds."""
    return designs(s)[0].points


@lru_cache(maxsize=32)
def trim_sweep(s: VehicleSpec, speeds: tuple[float, ...]) -> tuple[TrimPoint, ...]:
    """Level-flight trims of the intact vehicle at increasing speeds [m/s] (each from the previous one)."""
    cfg, pp, st = drivetrain_config(s), plant_params(s), trim_setup(s)
    points, guess = [], None
    for v in speeds:
        tp = trim_level(cfg, pp, st, _rho(s), v, guess)
        guess = guess_from(tp)
        points.append(tp)
    return tuple(points)


def energy_draw(s: VehicleSpec, rotor_power: float) -> float:
    """What a steady flight at total rotor shaft power [W] draws from the vehicle's energy
    store: bus power [W] (electric), fuel flow [kg/s] (turboshaft; hybrid with the generator
    carrying the bus, as in cruise)."""
    if s.powertrain == "electric":
        return electric_demand(s, rotor_power)
    e = engine_params(s)
    if s.powertrain == "turboshaft":
        each = rotor_power / (s.eta_gear * s.eta_cross * s.eta_clutch) / s.engines.count
        return s.engines.count * float(ts.steady_fuel_flow(e, each))
    gen = gn.hybrid_generator_params(float(e.np_rated), float(e.pt_inertia))
    return float(ts.steady_fuel_flow(e, electric_demand(s, rotor_power) / float(gen.eta)))


def best_range_speed(s: VehicleSpec, speeds: tuple[float, ...]) -> float:
    """Speed [m/s] of the longest range per unit of stored energy, max V / energy_draw, on the
    trim power curve at `speeds` (refined by a parabola through the best grid point and its
    neighbours). Fuel flow has a large zero-power part, so a fuel burner's best range lies
    well above its best V / P."""
    pts = trim_sweep(s, tuple(speeds))
    v = np.array([tp.speed for tp in pts])
    r = v / np.array([energy_draw(s, tp.power) for tp in pts])
    i = int(np.clip(np.argmax(r), 1, len(v) - 2))
    a, b, _ = np.polyfit(v[i - 1:i + 2], r[i - 1:i + 2], 2)
    return float(np.clip(-b / (2 * a), v[i - 1], v[i + 1]))


RESERVE_S = 20 * 60.0  # [s] NDARC-style fuel reserve: 20 min at the best-range speed
HOVER_S_PER_LEG = 150.0  # [s] EST: vertical segments (2 x 30 s) and the 10/40/15 s hovers, rounded up


def mission_fuel(s: VehicleSpec) -> float:
    """Fuel [kg] for the NDARC mission by NDARC-like sizing: per leg, the hovers and vertical
    segments at hover power, the climb to cruise height at the climb speed's level power
    plus W x climb rate, the whole leg length at the cruise speed; plus RESERVE_S at the
    cruise speed."""
    hover, climb, cruise = trim_sweep(s, (0.0, s.climb_speed, s.cruise_speed))
    climb_power = climb.power + s.gross_mass * atmosphere.G0 * s.climb_rate
    per_leg = (HOVER_S_PER_LEG * energy_draw(s, hover.power)
               + s.cruise_height / s.climb_rate * energy_draw(s, climb_power)
               + s.leg_length / s.cruise_speed * energy_draw(s, cruise.power))
    return 2 * per_leg + RESERVE_S * energy_draw(s, cruise.power)


def control_params(s: VehicleSpec) -> ControlParams:
    """The LQI schedules of every configuration (vehicles.configurations), stacked."""
    ds = designs(s)
    lo, hi = command_range(s)
    return ControlParams(
        speeds=np.array([tp.speed for tp in ds[0].points]),
        climbs=np.array(ds[0].climbs),
        u_trim=np.array([[[tp.controls for tp in row] for row in d.climb_points] for d in ds]),
        x_trim=np.array([[[tp.x_trim for tp in row] for row in d.climb_points] for d in ds]),
        gain=np.array([d.climb_gains for d in ds]), mixer=mixer(s),
        cmd_min=np.float64(lo), cmd_max=np.float64(hi),
        integ_limit=np.array([30.0, CLIMB_INTEGRATOR_LIMIT[s.thrust_control], 100.0, 5.0]),
        # variable RPM: a rotor off is commanded to rest; a collective-pitch one is pitched to
        # no thrust while it spins down (sim_jax.vehicle._unloaded_pitch)
        rotor_off=np.array([[i in d.off for i in range(s.n_rotors)] for d in ds]),
        fixed_pitch=np.full(s.n_rotors, fixed_pitch(s) if s.thrust_control == "rpm" else 0.0),
        allocation=_allocation(s, ds),
        # the design's largest acceptable heading deviation, none where yaw is given up
        heading_linear=np.array([[MAX_DEV_STATE[PSI] if kept else 0.0 for kept in d.yaw_kept] for d in ds]),
    )


def _allocation(s: VehicleSpec, ds: tuple[Design, ...]) -> AllocationParams:
    """The allocator's tables of every configuration, stacked. On a shafted drivetrain every
    motor's torque reaches every rotor still joined to it: the limit is on their sum, which the
    drives' own torque limit keeps, and there is no per-rotor torque bound (NO_TORQUE_LIMIT: finite,
    as the controller blends the tables and 0 x inf is not a number)."""
    table = {f: np.array([[getattr(a, f) for a in d.allocation] for d in ds], np.float64)
             for f in AllocationParams._fields[:-1]}
    if s.drivetrain != "independent":
        table["torque_limit"] = np.full_like(table["torque_limit"], NO_TORQUE_LIMIT)
    return AllocationParams(**table, acting=np.array([d.allocation[0].acting for d in ds]))


def mission_arrays(s: VehicleSpec, name: str) -> mission.MissionArrays:
    """`ndarc` (both legs), `ndarc:leg2` (one leg) or `hover:SECONDS`."""
    prof = mission.MissionProfile(
        leg_length=s.leg_length, hover_height=s.hover_height, low_hover_height=s.low_hover_height,
        cruise_height=s.cruise_height, vertical_rate=s.vertical_rate, climb_rate=s.climb_rate,
        descent_rate=s.descent_rate, climb_speed=s.climb_speed, cruise_speed=s.cruise_speed,
    )
    segs, ports = mission.mission_segments(name, prof)
    return mission.compile_mission(segs, ports)


def guidance_params(s: VehicleSpec, mission_name: str) -> guidance.GuidanceParams:
    hover = mission_name.startswith("hover:")  # the hover validation cases hold the hover
    return guidance.GuidanceParams(
        mission=mission_arrays(s, mission_name),
        accel=np.float64(0.5),  # EST: 0.05 g, passenger-comfort longitudinal acceleration
        vert_accel=np.float64(0.5),  # EST: 0.05 g
        k_pos=np.float64(0.3),  # EST: 3.3 s position-capture time constant
        k_alt=np.float64(0.3),
        emergency_rate=np.float64(500 * 0.3048 / 60),  # EST: 500 ft/min power-on emergency descent
        touchdown_rate=np.float64(0.5 * s.vertical_rate),
        mitigation=mitigation_table(flown=not hover),
        mitigation_of_config=np.array([0 if hover else CONFIG_MITIGATION[d.strategy]
                                       for d in designs(s)], np.int32),
        # a hover mission holds the hover after any fault: no envelope is flown (nor computed)
        envelope=(guidance.unlimited(np.array([tp.speed for tp in trim_schedule(s)]), len(designs(s)))
                  if hover else envelope_limits(s)),
    )


@lru_cache(maxsize=16)
def envelopes(s: VehicleSpec) -> tuple[Envelope, ...]:
    """The degraded flight envelope of every configuration (vehicles.envelope)."""
    cfg, pp = drivetrain_config(s), plant_params(s)
    return disk_cache.cached("envelopes", s, lambda: tuple(
        envelope(d, d.setups, cfg, pp, _rho(s), command_range(s), partial(rotor_torque_limit, s), s.omega_nominal,
                 s.climb_rate, s.descent_rate) for d in designs(s)))


def envelope_limits(s: VehicleSpec) -> guidance.EnvelopeLimits:
    """The envelopes as the guidance flies them (sim_jax.guidance.EnvelopeLimits): at a speed
    without margin, the nearest speed's limits; a configuration with none anywhere, no limits."""
    envs = envelopes(s)
    speeds = envs[0].speeds
    n_c, n_s = len(envs), speeds.size
    climb, descent = np.full((n_c, n_s), np.inf), np.full((n_c, n_s), np.inf)
    speed_max, down_speed, down_rate = np.full(n_c, np.inf), np.full(n_c, np.inf), np.full(n_c, np.inf)
    for c, e in enumerate(envs):
        ok = np.flatnonzero(e.level)
        if ok.size == 0:
            continue
        nearest = ok[np.argmin(np.abs(speeds[:, None] - speeds[ok][None, :]), axis=1)]
        climb[c], descent[c] = e.climb[nearest], e.descent[nearest]
        speed_max[c] = speeds[ok[-1]]
        enough = ok[e.descent[ok] >= s.descent_rate]
        j = enough[-1] if enough.size else ok[np.flatnonzero(e.descent[ok] == e.descent[ok].max())[-1]]
        down_speed[c], down_rate[c] = speeds[j], e.descent[j]
    cell_lo, cell_hi = guidance.level_cells(speeds, np.array([e.level for e in envs]))
    return guidance.EnvelopeLimits(speeds, climb, descent, speed_max, down_speed, down_rate,
                                   np.array([e.level.any() for e in envs]), cell_lo, cell_hi)


def drive_params(s: VehicleSpec) -> ed.DriveParams:
    """The vehicle's PMSM drives, sized to its MCP/IRP at the motors' rated speed."""
    m = s.motors
    return ed.drive_params(m.mcp, m.irp, size_ratio=m.mcp / 83.0e3, rated_speed=m.rated_speed)


def electric_params(s: VehicleSpec) -> ElectricParams:
    """PMSM drives, the pack, and the speed loop (master-follower on a shafted drivetrain, one
    per motor otherwise) of bandwidth s.speed_loop_bandwidth on the inertia one motor turns."""
    drive = drive_params(s)
    pack = bt.pack_params(s.battery_energy / 3600.0 / s.battery_packs)  # one of the packs
    j_motor = float(plant_params(s).drivetrain.inertia.sum()) / gear_ratio(s) ** 2 / n_units(s)
    kt = float(ed.torque_constant(drive))
    speed = sc.speed_ctl_params(j_motor, s.speed_loop_bandwidth, kt, float(drive.i_max))
    return ElectricParams(drive, pack, speed)


def electric_demand(s: VehicleSpec, rotor_power: float) -> float:
    """Bus power [W] of the drives at a total rotor shaft power [W], nominal rotor speed, from
    the drives' loss map (reduction gearbox loss included, as in initial_state)."""
    drive = drive_params(s)
    w = s.omega_nominal * gear_ratio(s)
    torque = rotor_power / n_units(s) / w / s.eta_gear
    loss = emap.em_loss(drive.eff, torque, w) + emap.esc_loss(drive.eff, torque)
    return float(n_units(s) * (torque * w + loss))


def ems_params(s: VehicleSpec) -> ems.EmsParams:
    """The hybrid's energy management: hybrid_ems_params for its pack, except that where the
    hover demand is below the generator's MCP (so the law would never call on the battery)
    the base power is put midway between the cruise and hover bus demands: the battery then
    assists in takeoff and hovers, not in cruise (the NDARC task of the pack, paper V.B)."""
    base = ems.hybrid_ems_params(s.battery_energy / 3600.0)
    pts = trim_schedule(s)
    hover = electric_demand(s, pts[0].power)
    cruise = electric_demand(s, pts[SCHEDULE_FRACTIONS.index(1.0)].power)
    if hover >= float(base.p_gen_base):
        return base
    return base._replace(p_gen_base=jnp.float32(0.5 * (hover + cruise)))


def power_params(s: VehicleSpec):
    """The params of the vehicle's powertrain stage (sim_jax.vehicle.POWERTRAINS)."""
    if s.powertrain == "electric":
        return electric_params(s)
    fuel = np.float64(s.engines.fuel_capacity)
    if s.powertrain == "turboshaft":
        return TurboshaftPowertrainParams(engine_params(s), fuel)
    eng = engine_params(s)
    gen = gn.hybrid_generator_params(float(eng.np_rated), float(eng.pt_inertia))
    return HybridParams(electric_params(s), eng, gen, ems_params(s), fuel)


def config(s: VehicleSpec, dt: float = 0.02, wind: atmosphere.WindParams | None = None) -> VehicleConfig:
    """The static settings of vehicle s at step dt [s] in ``wind`` (calm when None)."""
    turbulent = wind is not None and bool(np.any(np.asarray(wind.turb_sigma) != 0))
    return VehicleConfig(name=s.name, drivetrain=drivetrain_config(s), powertrain=s.powertrain,
                         thrust_control=s.thrust_control, dt=dt, turbulence=turbulent)


def vehicle_params(s: VehicleSpec, mission_name: str, wind: atmosphere.WindParams | None = None) -> VehicleParams:
    ga = guidance_params(s, mission_name)
    p = VehicleParams(
        plant=plant_params(s), control=control_params(s), guidance=ga, power=power_params(s),
        wind=wind if wind is not None else atmosphere.calm_wind(),
        ground_altitude=np.float64(s.ground_altitude), delta_isa=np.float64(s.delta_isa),
        x_final=np.float64(mission.last_destination(ga.mission)), upset_attitude=np.float64(np.radians(90.0)),
        upset_rate=np.float64(np.radians(200.0)),  # ESTIMATE: 4x the 50 deg/s a passenger vehicle's
        # attitude loops ever command; past it the airframe is tumbling (classified catastrophic)
    )
    return to_f32(p)


def held_controller_params(s: VehicleSpec, p: VehicleParams) -> VehicleParams:
    """``p`` (a vehicle's params, its controller designed) with vehicle ``s``'s plant, powertrain
    and rotor command range, float64: a design variant ``s`` flown with the controller of ``p``
    held (gains, trims, allocation tables, envelopes). What a derivative with respect to a design
    number sees (det.sensitivity): re-designing the controller is a variant study's work."""
    lo, hi = command_range(s)
    return p._replace(plant=plant_params(s), power=power_params(s),
                      control=p.control._replace(cmd_min=np.float64(lo), cmd_max=np.float64(hi)))


def to_f32(tree):
    """Floating leaves to float32 (batched runs), the others in JAX's dtypes (int32 for int64):
    host arrays, converted by NumPy (the same rounding as XLA's, without a compiled conversion
    for every leaf shape)."""
    def one(a):
        a = np.asarray(a)
        return a.astype(np.float32 if np.issubdtype(a.dtype, np.floating) else jax.dtypes.canonicalize_dtype(a.dtype))
    return jax.tree.map(one, tree)


def initial_state(s: VehicleSpec, p: VehicleParams, hover: TrimPoint | None = None) -> VehicleState:
    """Trimmed hover (the design's, unless another `hover` trim is given) at the first
    segment's start: on the pad for the NDARC mission, at the hover height for hover:SECONDS."""
    hover = trim_schedule(s)[0] if hover is None else hover
    m = p.guidance.mission
    h0 = float(m.h[0]) if int(m.kind[0]) == mission.Kind.HOVER else 0.0
    body = RigidBody(np.array([0.0, 0.0, -h0]), np.zeros(3), np.asarray(hover.mech.body.euler), np.zeros(3))
    mech = Mech(body, np.asarray(hover.mech.flap), np.asarray(hover.mech.omega))
    st = VehicleState(
        mech=mech, integ=np.zeros(4), power=_initial_power(s, p, hover), guid=guidance.initial_guidance(h0),
        turb=np.zeros(3), alt_cmd=np.float64(h0), metrics=fresh_metrics(), t=np.float64(0.0), k=np.int32(0),
        done=np.bool_(False), finite=np.bool_(True),
    )
    return to_f32(st)


def _initial_power(s: VehicleSpec, p: VehicleParams, hover: TrimPoint):
    """The powertrain in steady state at the hover trim: motors of a shafted drivetrain share the
    rotors' total shaft power equally, a rotor's own motor carries that rotor's torque."""
    rho, _, _ = atmosphere.isa(s.ground_altitude, s.delta_isa)
    sigma = float(rho) / atmosphere.RHO0
    rotor_power = hover.power
    if s.powertrain == "turboshaft":
        each = rotor_power / (s.eta_gear * s.eta_cross * s.eta_clutch) / s.engines.count
        return initial_turboshaft_powertrain_state(p.power, s.engines.count, each, sigma)
    elec = p.power.elec if s.powertrain == "hybrid" else p.power
    if s.drivetrain == "independent":
        dp = plant_params(s).drivetrain
        torque = hover.rotor_torque / (dp.eta_rotor * dp.eta_drive * dp.gear_ratio)
    else:
        torque = rotor_power / n_units(s) / (s.omega_nominal * gear_ratio(s)) / s.eta_gear
    power = initial_electric_state(elec, n_units(s), torque, packs=s.battery_packs)
    if s.powertrain == "hybrid":
        power = initial_hybrid_state(p.power, power, electric_demand(s, rotor_power), sigma)
    return power

