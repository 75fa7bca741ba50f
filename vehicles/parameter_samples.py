"""Parameter samples on a vehicle (det.parameters, hybrid DET): each sample's params and start.

What each sampled quantity changes; the controller stays the nominal design (a real vehicle flies
one design at every weight and on every day; its integrators take up the difference):

- ``gross_mass_kg``: airframe mass; inertia scaled by mass over nominal (radii of gyration kept:
  an estimate, payload placed like the structure).
- ``cg_forward_m``: hub positions relative to the CG move aft by the CG shift.
- ``isa_offset_k``: the ISA temperature offset (air density in flight and in the trim).
- ``wind_speed_mps``, ``wind_from_deg``: the steady wind's horizontal air velocity
  (N, E) = -V (cos psi, sin psi), psi the direction it blows from; the one not sampled comes from
  mission.wind's steady wind (from the north, a headwind on the northbound mission, when calm).
- ``gust_amplitude_mps``: mission.wind's 1-cosine gust scaled to that peak (direction, timing kept).
- ``battery_soc``, ``battery_temp_k``: the pack's initial state (vehicles with a battery).

A sample whose mass, CG or ISA offset differs is trimmed in hover on the host in float64
(sim_jax.trim.trim_level, from the nominal trim) and starts from its trim, with the LQI
integrators at the values where the nominal gains hold that trim (least squares on the
integrator gains, clipped to their anti-windup bounds). Other samples start from the nominal
initial state (as a study's mission.wind does today: the hover trim is flown into the wind).
"""
from __future__ import annotations

import dataclasses
import math
from functools import lru_cache

import jax
import numpy as np

from sim_jax import atmosphere
from sim_jax import battery as bt
from sim_jax.atmosphere import WindParams
from sim_jax.plant import PlantParams
from sim_jax.trim import TrimPoint, converged, guess_from, trim_level
from sim_jax.vehicle import VehicleParams, VehicleState
from vehicles import build
from vehicles.common import VehicleSpec

TRIMMED = ("gross_mass_kg", "cg_forward_m", "isa_offset_k")
BATTERY = ("battery_soc", "battery_temp_k")


def unavailable(spec: VehicleSpec, names, wind: WindParams) -> dict[str, str]:
    """Sampled quantities this vehicle and mission wind cannot take, with the reason."""
    out = {}
    for n in names:
        if n in BATTERY and spec.battery_energy is None:
            out[n] = f"{spec.name} has no battery (a {spec.powertrain} powertrain)"
    if "gust_amplitude_mps" in names and not (np.linalg.norm(wind.gust_amp) > 0 and np.isfinite(wind.gust_t0)):
        out["gust_amplitude_mps"] = "needs a gust in mission.wind (gust=N,E,D@T0+LEN) for its direction and timing"
    if "wind_from_deg" in names and "wind_speed_mps" not in names and not np.linalg.norm(wind.steady[:2]) > 0:
        out["wind_from_deg"] = "needs a steady wind in mission.wind or a sampled wind_speed_mps"
    return out


def _like(leaf, value) -> np.ndarray:
    return np.full_like(np.asarray(leaf), value)


def _plant(spec: VehicleSpec, pp: PlantParams, v: dict[str, float]) -> PlantParams:
    af, rp = pp.airframe, pp.rotor
    if "gross_mass_kg" in v:
        k = v["gross_mass_kg"] / spec.gross_mass
        af = af._replace(mass=_like(af.mass, v["gross_mass_kg"]), inertia=np.asarray(af.inertia) * k)
    if "cg_forward_m" in v:
        hub = np.array(rp.hub)
        hub[:, 0] -= v["cg_forward_m"] - spec.cg_forward
        rp = rp._replace(hub=hub)
    return pp._replace(airframe=af, rotor=rp)


def _wind(w: WindParams, v: dict[str, float]) -> WindParams:
    steady, gust = np.array(w.steady, np.float64), np.array(w.gust_amp, np.float64)
    if "wind_speed_mps" in v or "wind_from_deg" in v:
        speed0 = math.hypot(steady[0], steady[1])
        from0 = math.degrees(math.atan2(-steady[1], -steady[0])) if speed0 > 0 else 0.0
        speed, psi = v.get("wind_speed_mps", speed0), math.radians(v.get("wind_from_deg", from0))
        steady[:2] = -speed * math.cos(psi), -speed * math.sin(psi)
    if "gust_amplitude_mps" in v:
        gust = gust / np.linalg.norm(gust) * v["gust_amplitude_mps"]
    dtype = np.asarray(w.steady).dtype
    return w._replace(steady=steady.astype(dtype), gust_amp=gust.astype(dtype))


def sample_params(spec: VehicleSpec, p: VehicleParams, v: dict[str, float]) -> VehicleParams:
    """The nominal params ``p`` with sample ``v`` ({quantity: value}) applied."""
    d_isa = _like(p.delta_isa, v["isa_offset_k"]) if "isa_offset_k" in v else p.delta_isa
    return p._replace(plant=_plant(spec, p.plant, v), wind=_wind(p.wind, v), delta_isa=d_isa)


@lru_cache(maxsize=4096)
def hover_trim(spec: VehicleSpec, mass: float, cg: float, d_isa: float) -> TrimPoint:
    """Hover trim [float64] at gross mass [kg], CG [m] and ISA offset [K], from the nominal one."""
    v = {"gross_mass_kg": mass, "cg_forward_m": cg}
    pp = _plant(spec, build.plant_params(spec), v)
    rho = float(atmosphere.isa(spec.ground_altitude, d_isa)[0])
    setup = build.trim_setup(spec)._replace(wheel=np.zeros(spec.n_rotors))  # as the design's: its compiled trim
    tp = trim_level(build.drivetrain_config(spec), pp, setup, rho, 0.0, guess_from(build.trim_schedule(spec)[0]))
    if not converged(tp):
        raise ValueError(f"{spec.name} has no hover trim at {mass:.1f} kg, CG {cg:+.3f} m, ISA{d_isa:+.1f} K "
                         f"(residuals {tp.force_residual:.1e}, {tp.moment_residual:.1e})")
    return tp


def _integrators(p: VehicleParams, tp: TrimPoint) -> np.ndarray:
    """(4,) LQI integrators at which the nominal hover gains command the trim tp."""
    cp = p.control
    hover = (0, 0, int(np.argmin(np.abs(np.asarray(cp.climbs)))))  # intact, hover, level: the schedule's cell
    k = np.asarray(cp.gain[hover], np.float64)
    n_x = tp.x_trim.size
    rhs = (np.asarray(cp.u_trim[hover], np.float64) - k[:, :n_x] @ (tp.x_trim - np.asarray(cp.x_trim[hover]))
           - tp.controls)
    integ = np.linalg.lstsq(k[:, n_x:], rhs, rcond=None)[0]
    lim = np.asarray(cp.integ_limit, np.float64)
    return np.clip(integ, -lim, lim)


def _battery(spec: VehicleSpec, p: VehicleParams, s: VehicleState, v: dict[str, float]) -> VehicleState:
    if not any(n in v for n in BATTERY):
        return s
    hybrid = spec.powertrain == "hybrid"
    elec, pack_p = (s.power.elec, p.power.elec.battery) if hybrid else (s.power, p.power.battery)
    pack = elec.battery  # every pack starts at the sample's SoC and temperature
    soc = np.full_like(pack.soc, v.get("battery_soc", pack.soc[0]), np.float32)
    pack = pack._replace(soc=soc, temp=np.full_like(pack.temp, v.get("battery_temp_k", pack.temp[0]), np.float32))
    elec = elec._replace(battery=pack, v_bus=np.asarray(bt.open_circuit_voltage(pack_p, soc[0]), np.float32))
    return s._replace(power=s.power._replace(elec=elec) if hybrid else elec)


def sample_state(spec: VehicleSpec, p: VehicleParams, s0: VehicleState, v: dict[str, float]) -> VehicleState:
    """Initial state of sample v: its hover trim (mass, CG, ISA offset) and battery."""
    s = s0
    if any(n in v for n in TRIMMED):
        d_isa = v.get("isa_offset_k", spec.delta_isa)
        tp = hover_trim(spec, v.get("gross_mass_kg", spec.gross_mass), v.get("cg_forward_m", spec.cg_forward), d_isa)
        s = build.initial_state(dataclasses.replace(spec, delta_isa=d_isa), sample_params(spec, p, v), hover=tp)
        s = s._replace(integ=_integrators(p, tp).astype(np.float32))
    return jax.tree.map(np.asarray, _battery(spec, p, s, v))


def samples(spec: VehicleSpec, p: VehicleParams, s0: VehicleState, values: dict[str, np.ndarray]):
    """(row_leaves, rows, states) of N samples ({quantity: (N,)}): positions in
    jax.tree.leaves(p) of the leaves any sample changes, their (N, ...) values, and the N
    initial states with leaves (N, ...)."""
    n = len(next(iter(values.values())))
    p = jax.tree.map(np.asarray, p)
    each = [{k: float(a[i]) for k, a in values.items()} for i in range(n)]
    base = [np.asarray(a) for a in jax.tree.leaves(p)]
    per = [[np.asarray(a) for a in jax.tree.leaves(sample_params(spec, p, v))] for v in each]
    row_leaves = tuple(j for j, b in enumerate(base) if any(not np.array_equal(q[j], b) for q in per))
    rows = [np.stack([q[j] for q in per]) for j in row_leaves]
    states = [sample_state(spec, p, s0, v) for v in each]
    return row_leaves, rows, jax.tree.map(lambda *a: np.stack(a), *states)
