"""What a multicopter vehicle file declares: its sourced numbers, in SI units."""
from __future__ import annotations

import math
from dataclasses import dataclass

POWERTRAINS = ("electric", "turboshaft", "hybrid")
THRUST_CONTROLS = ("collective", "rpm")  # collective pitch at a governed speed | fixed pitch, variable RPM
DRIVETRAINS = ("cross_shafted", "central_gearbox", "independent")


def hub_ring(radius: float, n: int, spacing: float) -> float:
    """Hub distance from the rotor-array centre [m]: n rotors of `radius` [m] on a regular
    polygon whose side is the adjacent hub spacing x D (a quadrotor's square)."""
    return spacing * 2.0 * radius / (2.0 * math.sin(math.pi / n))


@dataclass(frozen=True)
class MotorSpec:
    """The electric drives (all alike)."""

    mcp: float  # maximum continuous shaft power at rated speed [W]
    irp: float  # intermediate rated power (30 min) at rated speed [W]
    rated_speed: float  # [rad/s]
    inertia: float  # rotor inertia at the motor shaft [kg m^2]


@dataclass(frozen=True)
class EngineSpec:
    """The turboshafts (all alike) and their fuel."""

    mrp: float  # maximum rated power each, sea-level static [W]
    count: int
    fuel_capacity: float  # usable fuel [kg]


@dataclass(frozen=True)
class VehicleSpec:
    name: str
    description: str
    gross_mass: float  # [kg]
    radius: float  # rotor radius [m]
    solidity: float  # [-]
    tip_speed: float  # hover tip speed [m/s]
    n_blades: int
    twist: float  # [rad]
    lift_slope: float  # [1/rad]
    lock: float  # Lock number [-]
    flap_freq: float  # [per rev]
    figure_of_merit: float  # hover FM used to calibrate cd0 [-]
    kappa: float  # induced power factor [-]
    hub_spacing: float  # adjacent hub distance over rotor diameter [-]
    hub_height: float  # hub plane above the CG over rotor diameter [-]
    rear_rise: float  # rear hubs above the front ones over rotor diameter [-]
    cg_forward: float  # CG ahead of the rotor-array centre [m]
    gyration: tuple[float, float, float]  # radii of gyration over rotor radius [-]
    drag_area: tuple[float, float, float]  # D/q along body x, y, z [m^2]
    eta_gear: float  # planetary gearbox efficiency [-]
    eta_clutch: float  # [-]
    eta_cross: float  # cross-shaft path efficiency [-]
    hub_inertia: float  # central cross-shaft, rotor-equivalent [kg m^2]
    leg_length: float  # [m]
    cruise_height: float  # [m]
    cruise_speed: float  # [m/s]
    climb_speed: float  # [m/s]
    climb_rate: float  # [m/s]
    descent_rate: float  # [m/s]
    vertical_rate: float  # [m/s]
    hover_height: float  # [m]
    low_hover_height: float  # [m]
    ground_altitude: float  # [m]
    delta_isa: float = 0.0  # [K]
    powertrain: str = "electric"  # one of POWERTRAINS; names the parts below it needs
    motors: MotorSpec | None = None  # electric, hybrid
    battery_energy: float | None = None  # [J] electric, hybrid
    battery_packs: int = 1  # packs in parallel on the bus, battery_energy / battery_packs each
    #   (sim_jax.battery), each a fault slot batteryK
    engines: EngineSpec | None = None  # turboshaft, hybrid
    gearbox_inertia: float = 0.0  # rotor gearbox without a motor, rotor-equivalent [kg m^2]
    n_rotors: int = 4
    spins: tuple[int, ...] = (1, -1, 1, -1)  # per rotor, +1 counter-clockwise seen from above (P), -1 (N)
    thrust_control: str = "collective"  # one of THRUST_CONTROLS
    drivetrain: str = "cross_shafted"  # one of DRIVETRAINS; "independent": one motor per rotor, no shafting
    direct_drive: bool = False  # motors on the rotor shafts (no reduction gearbox, no gearbox slots)
    max_speed_ratio: float = 1.0  # rpm control: highest commanded rotor speed over omega_nominal [-]
    min_speed_ratio: float = 1.0  # rpm control: lowest commanded rotor speed of a running rotor [-]
    profile_drag: float | None = None  # blade section cd0 [-]; None: calibrated so that the hover
    #   figure of merit is figure_of_merit (vehicles.build.calibrated_profile_drag); a design variant
    #   keeps its base's (vehicles.design): the same blades
    speed_loop_bandwidth: float = 8.0  # [rad/s] motor speed loop; the quads' 8 rad/s master loop gives
    #   0.31 % droop on a motor loss (measured when it was designed)

    def __post_init__(self):
        needs = {"electric": ("motors", "battery_energy"), "turboshaft": ("engines",),
                 "hybrid": ("motors", "battery_energy", "engines")}
        if self.powertrain not in needs:
            raise ValueError(f"vehicle {self.name!r}: powertrain {self.powertrain!r} is not one of {POWERTRAINS}")
        missing = [f for f in needs[self.powertrain] if getattr(self, f) is None]
        if missing:
            raise ValueError(f"vehicle {self.name!r}: a {self.powertrain} powertrain needs {', '.join(missing)}")
        if self.thrust_control not in THRUST_CONTROLS or self.drivetrain not in DRIVETRAINS:
            raise ValueError(f"vehicle {self.name!r}: thrust control {self.thrust_control!r} / drivetrain "
                             f"{self.drivetrain!r} not in {THRUST_CONTROLS} / {DRIVETRAINS}")
        if len(self.spins) != self.n_rotors or any(abs(sp) != 1 for sp in self.spins):
            raise ValueError(f"vehicle {self.name!r}: spins needs one +1/-1 per rotor ({self.n_rotors})")
        if self.thrust_control == "rpm" and (self.powertrain != "electric" or self.drivetrain != "independent"):
            raise ValueError(f"vehicle {self.name!r}: rpm control needs electric drives, one per rotor")

    @property
    def hub_ring_radius(self) -> float:
        """Distance of the hubs from the rotor-array centre [m]."""
        return hub_ring(self.radius, self.n_rotors, self.hub_spacing)

    @property
    def spin_layout(self) -> str:
        """The spin pattern in the literature's letters, e.g. 'PNPNPN'."""
        return "".join("P" if sp > 0 else "N" for sp in self.spins)

    @property
    def omega_nominal(self) -> float:
        """Nominal rotor speed [rad/s]."""
        return self.tip_speed / self.radius

    def powertrain_summary(self) -> str:
        """One line for `det vehicles`."""
        parts = []
        if self.motors:
            parts.append(f"{self.n_rotors} motors MCP/IRP {self.motors.mcp / 1e3:.1f}/{self.motors.irp / 1e3:.1f} kW")
        if self.engines:
            parts.append(f"{self.engines.count} turboshaft(s) MRP {self.engines.mrp / 1e3:.0f} kW each,"
                         f" fuel {self.engines.fuel_capacity:.0f} kg")
        if self.battery_energy:
            packs = f" in {self.battery_packs} packs" if self.battery_packs > 1 else ""
            parts.append(f"battery {self.battery_energy / 3.6e6:.1f} kWh{packs}")
        return f"{self.powertrain}: " + ", ".join(parts)
