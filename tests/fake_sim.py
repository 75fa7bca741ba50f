"""A NumPy stand-in for det.runner implementing det.simulator.Simulator, for engine tests.

Outcomes follow the fault, as on a cross-shafted quadrotor: a rotor-shaft break drops the rotor
speed ratio to 0.3 (catastrophic, crash 5 s later); one motor no_torque dips it to 0.93 (minor);
two motors out force land_now (critical); a battery cell failure leaves 5 % reserve (major); a
motor cooling failure heats the motor to 440 K (major). The running minimum of the rotor speed
ratio lives in the state, so children inherit their parent's excursion from the saved state.

With ``fall_accel`` set, height decides a rotor-shaft break instead (as on the real quadrotor,
whose unpowered rotor leaves the rotor-speed metric): the vehicle drops from its height h on the
nominal profile ``ALTITUDE`` with net downward acceleration a, touching down at sqrt(2 a h)
after sqrt(2 h / a) s. Below 4 m (a = 0.5 m/s^2) that is within the 2 m/s gear limit (minor),
up to 9 m a hard landing (critical), higher a crash (catastrophic).

Hazard channels (det.tree.hazard_channels): a motor's drivers step when another motor's
no_torque starts (load sharing): winding / ESC temperature ``drive_temp`` = (before, after) [K],
shaft load ``load`` = (before, after) [-]; the battery stays at 310 K. The excess exposure
E = integral of (g - 1) dt is exact for these piecewise-constant drivers.
"""

from __future__ import annotations

import numpy as np

from det.schema import METRICS
from det.simulator import Phase, RunResult
from sim_jax.faults import Component, Effect, FaultSet, fault_set, stack
from sim_jax.hazard import BOLTZMANN_EV, Driver, Model

PHASES = (
    Phase("takeoff", 0.0, 30.0),
    Phase("climb", 30.0, 120.0),
    Phase("cruise", 120.0, 900.0),
    Phase("landing", 900.0, 960.0),
)
HEIGHT_PHASES = (  # a vertical take-off and landing mission for the height-decided faults
    Phase("takeoff", 0.0, 30.0),
    Phase("climb", 30.0, 120.0),
    Phase("cruise", 120.0, 800.0),
    Phase("descent", 800.0, 900.0),
    Phase("landing", 900.0, 960.0),
)
# nominal height (t [s], h [m]) of HEIGHT_PHASES: 1 m/s vertical take-off to 30 m, 3 m/s climb,
# cruise at 300 m, 2.7 m/s descent, 0.5 m/s vertical landing from 30 m
ALTITUDE = ((0.0, 0.0), (30.0, 30.0), (120.0, 300.0), (800.0, 300.0), (900.0, 30.0), (960.0, 0.0))
FALL_ACCEL = 0.5  # [m/s^2] net sink acceleration after a rotor-shaft break (estimate)
RATIO = {
    (Component.RSHAFT, Effect.SHAFT_BREAK): 0.3,
    (Component.MOTOR, Effect.NO_TORQUE): 0.93,
    (Component.MOTOR, Effect.LOW_TORQUE): 0.97,
    (Component.XSHAFT, Effect.SHAFT_BREAK): 0.96,
}


class FakeSim:
    dt_s = 0.01  # [s] nominal step, for branch-step counts

    def __init__(
        self,
        phases=PHASES,
        k: int = 3,
        nan_modes=(),
        interrupt_on_call: int | None = None,
        fall_accel: float | None = None,
        hazard_channels=(),
        drive_temp=(350.0, 370.0),
        load=(0.75, 1.0),
        altitude=ALTITUDE,
    ):
        self.altitude = altitude  # nominal (t [s], h [m]) knots a rotor-shaft break falls from
        self.hazard_channels = tuple(hazard_channels)
        self.drive_temp, self.load = drive_temp, load
        self._phases = list(phases)
        self.fall_accel = fall_accel  # [m/s^2]; None: a rotor-shaft break drops the rotor speed
        self.ratio = {
            k: r for k, r in RATIO.items() if fall_accel is None or k[0] != Component.RSHAFT
        }
        self.mission_time_s = self._phases[-1].t1
        self.horizon_s = self.mission_time_s + 300.0
        self.k, self.nan_modes, self.interrupt_on_call = k, set(nan_modes), interrupt_on_call
        self.calls, self.batch_sizes = 0, []

    def phases(self) -> list[Phase]:
        return self._phases

    def initial_state(self) -> dict:
        return {"min_ratio": np.float64(1.0), "t": np.float64(0.0)}

    def empty_faults(self, n: int) -> FaultSet:
        return stack([fault_set([], self.k)] * n)

    def _effects(self, f: FaultSet, until: np.ndarray):
        """Per branch: rotor speed ratio minimum of events started by ``until``, and flags."""
        on = (f.component != 0) & (f.onset <= until[:, None])
        ratio = np.ones(f.component.shape)
        for (c, e), r in self.ratio.items():
            ratio = np.where(on & (f.component == c) & (f.effect == e), r, ratio)
        motors_out = np.sum(
            on & (f.component == Component.MOTOR) & (f.effect == Effect.NO_TORQUE), axis=1
        )
        return ratio.min(axis=1), motors_out, on

    def run(self, states, t0, faults, save_times, record=None) -> RunResult:
        self.calls += 1
        self.batch_sizes.append(len(t0))
        if self.interrupt_on_call == self.calls:
            raise KeyboardInterrupt
        f = FaultSet(*(np.asarray(x) for x in faults))
        last = np.max(np.where(f.component != 0, f.onset, 0.0), axis=1)
        ratio, motors_out, on = self._effects(f, np.full(len(t0), np.inf))
        ratio = np.minimum(ratio, states["min_ratio"])
        crash, land_now = ratio < 0.8, motors_out >= 2
        t_end = np.where(crash, last + 5.0, np.where(land_now, last + 60.0, self.mission_time_s))
        touchdown, drop = np.where(crash, 9.0, 0.5), 50.0 * (1.0 - ratio)
        if self.fall_accel is not None:
            broke = on & (f.component == Component.RSHAFT) & (f.effect == Effect.SHAFT_BREAK)
            t_break = np.min(np.where(broke, f.onset, np.inf), axis=1)
            fell = np.isfinite(t_break)
            h = np.interp(np.where(fell, t_break, 0.0), *zip(*self.altitude))  # [m]
            touchdown = np.where(fell, np.sqrt(2.0 * self.fall_accel * h), touchdown)
            drop = np.where(fell, h, drop)
            t_end = np.where(fell, t_break + np.sqrt(2.0 * h / self.fall_accel), t_end)
        t_end = np.maximum(t_end, t0)
        has = lambda c, e: np.any(on & (f.component == c) & (f.effect == e), axis=1)
        m = {n: np.zeros(len(t0)) for n, _, _ in METRICS}
        m.update(
            min_rotor_speed_ratio=ratio,
            max_rotor_speed_ratio=np.full(len(t0), 1.02),
            max_attitude=0.05 + (1.0 - ratio),
            max_altitude_loss=drop,
            touchdown_speed=touchdown,
            max_motor_temp=np.where(has(Component.MOTOR, Effect.COOLING_FAILURE), 440.0, 350.0),
            min_energy_reserve=np.where(has(Component.BATTERY, Effect.CELL_FAILURE), 0.05, 0.3),
            max_battery_temp=np.full(len(t0), 310.0),
            dest_distance=np.where(land_now, 3000.0, 0.0),
            t_end=t_end,
        )
        bad = np.zeros(len(t0), dtype=bool)
        for c, s, e in self.nan_modes:
            bad |= np.any(on & (f.component == c) & (f.slot == s) & (f.effect == e), axis=1)
        for v in m.values():
            v[bad] = np.nan
        s_t = np.minimum(save_times, t_end[:, None])
        s_ratio = np.zeros(s_t.shape)  # (B, S), S may be 0
        for j in range(s_t.shape[1]):
            s_ratio[:, j] = self._effects(f, s_t[:, j])[0]
        saved = {"min_ratio": np.minimum(s_ratio, states["min_ratio"][:, None]), "t": s_t}
        ts = None
        if record is not None and np.any(record):
            ts = [
                {"t": np.linspace(t0[i], t_end[i], 11), "altitude": np.full(11, 300.0)}
                for i in np.flatnonzero(record)
            ]
        knot_t = np.concatenate([np.asarray(states["t"])[:, None], s_t, t_end[:, None]], axis=1)
        return RunResult(
            metrics=m,
            finite=~bad,
            landed=np.ones(len(t0), dtype=bool),
            mitigation=np.where(land_now, 2, 0).astype(np.int8),
            saved=saved,
            timeseries=ts,
            hazard_t=knot_t,
            hazard=self._excess(f, knot_t),
        )

    def _g(self, hazard, x: float) -> float:
        if hazard.model == Model.ARRHENIUS:
            return float(np.exp(hazard.activation_energy_ev / BOLTZMANN_EV * (1 / hazard.reference - 1 / x)))
        return (x / hazard.reference) ** hazard.exponent if hazard.model == Model.LOAD else 1.0

    def _excess(self, f: FaultSet, t: np.ndarray) -> np.ndarray:
        """(B, K, C) excess exposure at times t (B, K) [s]: drivers step at the first no_torque
        of another motor."""
        out = np.zeros(t.shape + (len(self.hazard_channels),))
        for c, (_, slot, hz) in enumerate(self.hazard_channels):
            before, after = {Driver.SHAFT_LOAD: self.load, Driver.BATTERY_TEMP: (310.0, 310.0)}.get(
                hz.driver, self.drive_temp)
            other = (f.component == Component.MOTOR) & (f.effect == Effect.NO_TORQUE) & (f.slot != slot)
            t_f = np.min(np.where(other, f.onset, np.inf), axis=1)[:, None]
            g0, g1 = self._g(hz, before) - 1.0, self._g(hz, after) - 1.0
            out[:, :, c] = g0 * np.minimum(t, t_f) + g1 * np.maximum(t - t_f, 0.0)
        return out


class WindFakeSim(FakeSim):
    """FakeSim with a sampled steady wind (the only parameter it takes): a motor no_torque in a
    wind of at least WIND_LIMIT m/s drops the rotor speed ratio to 0.3 (catastrophic), below it
    to 0.93 (minor); so a branch's class depends on its sample."""

    WIND_LIMIT = 5.0  # [m/s]

    def parameter_samples(self, values: dict) -> dict:
        from det.parameters import ParameterError

        for name in values:
            if name != "wind_speed_mps":
                raise ParameterError(name, "the fake simulator samples only wind_speed_mps")
        self.wind = np.asarray(values["wind_speed_mps"])
        return {k: np.full(len(self.wind), v) for k, v in self.initial_state().items()}

    def run(self, states, t0, faults, save_times, record=None, samples=None) -> RunResult:
        r = super().run(states, t0, faults, save_times, record)
        if samples is None:  # the study samples nothing: calm
            return r
        f = FaultSet(*(np.asarray(x) for x in faults))
        motor = np.any((f.component == Component.MOTOR) & (f.effect == Effect.NO_TORQUE), axis=1)
        hit = motor & (self.wind[np.asarray(samples)] >= self.WIND_LIMIT)
        onset = np.max(np.where(f.component != 0, f.onset, 0.0), axis=1)
        m = r.metrics
        m["min_rotor_speed_ratio"] = np.where(hit, 0.3, m["min_rotor_speed_ratio"])
        m["touchdown_speed"] = np.where(hit, 9.0, m["touchdown_speed"])
        m["t_end"] = np.where(hit, np.maximum(onset + 5.0, t0), m["t_end"])
        return r
