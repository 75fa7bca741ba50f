"""Physics of the simulator core: trim, controller, mission following, disturbances."""
import jax
import numpy as np
import pytest

from sim_jax import atmosphere
from sim_jax.faults import fault_set, parse_fault_spec
from sim_jax.lqi import closed_loop_poles
from vehicles.build import control_params, designs, trim_schedule
from vehicles.quad_electric import SPEC

FT_MIN = 0.3048 / 60.0


def test_trim_residuals_below_1e6_of_weight():
    for tp in trim_schedule(SPEC):
        assert tp.force_residual < 1e-6 and tp.moment_residual < 1e-6, tp.speed


def test_hover_power_matches_momentum_theory_with_figure_of_merit():
    hover = trim_schedule(SPEC)[0]
    rho, _, _ = atmosphere.isa(SPEC.ground_altitude)
    weight = SPEC.gross_mass * atmosphere.G0
    area = 4 * np.pi * SPEC.radius**2
    ideal = weight**1.5 / np.sqrt(2 * float(rho) * area)
    # the forward CG loads the front rotors more than the rear ones: a little above equal sharing
    assert hover.power == pytest.approx(ideal / SPEC.figure_of_merit, rel=0.03)
    assert hover.power > ideal / SPEC.figure_of_merit


def test_closed_loop_poles_of_every_scheduled_point_are_stable():
    """Every (speed, climb rate) cell of the intact schedule: its trim with its own gain, as
    the controller tables hold them."""
    cp = control_params(SPEC)
    d = designs(SPEC)[0]  # configuration 0: the intact vehicle
    assert np.allclose(cp.climbs, d.climbs) and 0.0 in d.climbs and min(d.climbs) < 0.0 < max(d.climbs)
    for j, (row, gains) in enumerate(zip(d.climb_points, d.climb_gains)):
        for c, (tp, k) in enumerate(zip(row, gains)):
            assert np.array_equal(cp.gain[0, j, c], k) and tp.climb == pytest.approx(d.climbs[c])
            poles = closed_loop_poles(tp.a, tp.b, tp.c, np.asarray(k, np.float64))
            assert poles.real.max() < -1e-3, (tp.speed, tp.climb)
            assert np.abs(poles).max() * 0.05 < 1.0  # slow enough for the 20 Hz discrete controller


def _phase_span(df, name):
    t = df["t"][df["phase"] == name]
    return t.min(), t.max()


def test_ndarc_leg2_follows_the_profile(leg2):
    df = leg2.nominal
    assert np.isfinite(df.drop(columns="phase").to_numpy()).all()
    t0, t1 = _phase_span(df, "climb")
    steady = df[(df["phase"] == "climb") & (df["t"] > t0 + 30) & (df["altitude"] < df["altitude"].max() - 50)]
    assert np.median(steady["climb_rate"]) == pytest.approx(900 * FT_MIN, rel=0.10)
    for name, seconds in (("hover_2", 10), ("hover_5", 40), ("hover_6", 15)):
        a, b = _phase_span(df, name)
        assert b - a == pytest.approx(seconds, abs=1.5), name
    assert df["phase"].iloc[-1] == "landed"
    dest = SPEC.leg_length
    assert abs(df["x"].iloc[-1] - dest) < 5.0
    assert df["y"].abs().max() < 10.0
    assert np.degrees(df["phi"].abs().max()) < 10.0
    speeds = df[[f"rotor_speed_{i}" for i in range(1, 5)]].to_numpy()
    assert (speeds.max(axis=1) / speeds.min(axis=1)).max() < 1.01
    cruise = df[df["phase"] == "cruise"]
    assert cruise["ground_speed"].iloc[-1] == pytest.approx(SPEC.cruise_speed, rel=0.03)


def test_lateral_gust_in_light_turbulence_is_rejected(hover_sim):
    from det.runner import JaxSimulator
    from det.wind import parse_wind

    sim = JaxSimulator("quad_electric", "hover:60", batch_size=16, devices=1,
                       wind=parse_wind("gust=0,6,0@10+3;turbulence=0.5@7"))
    assert sim.cfg.turbulence and not hover_sim.cfg.turbulence  # calm air compiles no noise
    df = sim.nominal
    assert np.degrees(df["phi"].abs().max()) < 10.0
    late = df[df["t"] > 50]
    assert late["y"].abs().max() < 1.5 and np.degrees(late["phi"].abs().max()) < 1.0
    assert (df["altitude"] - df["altitude"].iloc[0]).abs().max() < 2.0
    calm = hover_sim.nominal  # before the gust: calm air holds the attitude, turbulence buffets it
    for angle in ("phi", "theta"):  # peak to peak [rad]: calm 1e-5 at most, turbulent 5e-4 (measured)
        assert np.ptp(calm[angle][calm["t"] < 10]) < 1e-4 < np.ptp(df[angle][df["t"] < 10])


def test_dryden_turbulence_has_its_intensity_and_correlation():
    """The discretised first-order Dryden process: stationary standard deviation sigma on each
    axis, lag correlation exp(-V tau / L) (MIL-F-8785C scale lengths)."""
    sigma, v, h, dt, n = np.float32([1.0, 1.5, 0.7]), 30.0, 30.0, 0.05, 4000
    w = atmosphere.calm_wind()._replace(turb_sigma=sigma)
    scale = np.asarray(atmosphere.dryden_scales(h))

    def flight(seed):
        w_seed = w._replace(turb_seed=seed)
        x0 = sigma * jax.random.normal(jax.random.PRNGKey(seed + 1000), (3,))  # a stationary start
        body = lambda x, k: (atmosphere.dryden_step(w_seed, x, v, h, k, dt),) * 2  # noqa: E731
        return jax.lax.scan(body, x0, np.arange(n, dtype=np.int32))[1]

    x = np.asarray(jax.jit(jax.vmap(flight))(np.arange(64, dtype=np.int32)))  # (64, n, 3)
    np.testing.assert_allclose(x.std(axis=(0, 1)), sigma, rtol=0.06)
    lag = 40  # 2 s: 0.4 of the correlation time L / V along and across, 2 of the vertical one
    rho = (x[:, lag:] * x[:, :-lag]).mean(axis=(0, 1)) / x.var(axis=(0, 1))
    np.testing.assert_allclose(rho, np.exp(-v * lag * dt / scale), atol=0.05)


def test_batched_equals_one_by_one(hover_sim):
    events = [[parse_fault_spec("motor1.no_torque@20")], [parse_fault_spec("xshaft2.shaft_break@15")]]
    s0 = hover_sim.initial_state()
    both = hover_sim.record([s0, s0], [fault_set(e, 3) for e in events])
    for e, df in zip(events, both):
        alone = hover_sim.record([s0], [fault_set(e, 3)])[0]
        np.testing.assert_allclose(df.drop(columns="phase").to_numpy(), alone.drop(columns="phase").to_numpy(),
                                   rtol=1e-6, atol=1e-6)


def _cast(tree, dtype, batch):
    def one(a):
        a = np.asarray(a)
        a = a.astype(dtype) if np.issubdtype(a.dtype, np.floating) else a
        return a[None] if batch else a

    return jax.tree.map(one, tree)


def test_float32_agrees_with_float64(hover_sim):
    from sim_jax import simulate
    from vehicles.build import initial_state

    p = hover_sim.params
    s0 = initial_state(SPEC, p)
    f = fault_set([parse_fault_spec("motor1.no_torque@5")], 3)
    # float32: the simulator's own recording program (compiled for its nominal flight); its
    # states at every 1 s chunk start, the 20th after the 400 steps of the float64 flight
    _, _, chunks = hover_sim._record([s0], [f])
    with jax.enable_x64(True):
        args = (_cast(p, np.float64, False), _cast(s0, np.float64, True), _cast(f, np.float64, True))
        out64, _ = simulate.record_batch(hover_sim.cfg, 20, 20, *args)
        alt64, om64 = -np.asarray(out64.mech.body.pos[0, 2]), np.asarray(out64.mech.omega[0])
    assert np.asarray(chunks.t)[0, 20] == pytest.approx(20.0, abs=1e-3)
    alt32, om32 = -np.asarray(chunks.mech.body.pos[0, 20, 2]), np.asarray(chunks.mech.omega[0, 20])
    assert abs(alt32 - alt64) < 0.01
    np.testing.assert_allclose(om32, om64, rtol=1e-4)


def test_ndarc_leg2_power_and_battery(leg2):
    """Paper V.A: motors below IRP throughout, above MCP only in takeoff and climb (here also
    a few seconds of altitude recapture entering hover 5); battery discharge about linear."""
    df = leg2.nominal
    power = df[[f"motor_power_{i}" for i in range(1, 5)]].max(axis=1)
    assert power.max() < SPEC.motors.irp
    dt = float(np.median(np.diff(df["t"])))
    over = df["phase"][power > SPEC.motors.mcp]
    assert {"takeoff", "climb"} <= set(over)
    assert (~over.isin(["takeoff", "climb"])).sum() * dt < 15.0
    soc = df["battery_soc"].to_numpy()
    fit = np.polyfit(df["t"], soc, 1)
    resid = soc - np.polyval(fit, df["t"])
    assert fit[0] < 0 and 1 - resid.var() / soc.var() > 0.98
    assert 0.7 < soc[-1] < 0.9  # one leg of 37.5 nm from the 552 kWh pack


def test_rotor_loads_stay_bounded_at_any_speed_sign_and_inflow():
    """A rotor spun down, stopped, reversing or in the vortex-ring state has finite loads that fall
    to zero with its speed; momentum theory's vortex-ring singularity (lam -> 0) once gave 1e8 N m
    on a freewheeling octocopter rotor in a slow descent."""
    import jax.numpy as jnp

    from sim_jax.rotor import rotor_loads
    from vehicles import build, registry

    rp = build.plant_params(registry.spec("octo_vrpm")).rotor
    n = 2001
    one = jax.tree.map(lambda a: jnp.broadcast_to(jnp.asarray(a, jnp.float32)[0], (n,) + np.shape(a)[1:]), rp)
    omega_hover = 450 * 0.3048 / float(rp.radius[0])
    omega = jnp.linspace(-1.5 * omega_hover, 1.5 * omega_hover, n, dtype=jnp.float32)
    worst = 0.0
    for vx in (0.0, 2.0, 30.0, 60.0):
        for vz in np.linspace(-12.0, 12.0, 25):  # hub velocity, body z down: + is a descent
            v = jnp.tile(jnp.array([[vx, 0.0, vz]], jnp.float32), (n, 1))
            loads = rotor_loads(one, omega, jnp.full(n, 0.32, jnp.float32), v, jnp.zeros(3, jnp.float32),
                                jnp.zeros((n, 2), jnp.float32), jnp.float32(1.225))
            thrust, torque = np.asarray(loads.thrust), np.asarray(loads.torque)
            assert np.all(np.isfinite(thrust)) and np.all(np.isfinite(torque))
            assert np.all(thrust[np.asarray(omega) <= 0.0] == 0.0) and np.all(torque[np.asarray(omega) <= 0.0] == 0.0)
            worst = max(worst, float(np.abs(torque).max()))
    # the bound: the torque of the rotor at 1.5 x hover speed in a 12 m/s climb, with margin
    assert worst < 4000.0, worst


def test_a_rotor_at_its_zero_thrust_pitch_gives_no_thrust():
    """rotor.zero_thrust_pitch (a lost collective-pitch rotor spinning down): in edgewise flight,
    level, climbing or descending, with the disk tilted into the flow, the loads at that pitch
    carry under 1 % of the hover thrust from full speed down to a tenth of it; and in hover the
    pitch is -0.75 x the twist (the 3/4-radius section at zero pitch). In hover itself the
    plant's floored momentum inflow (rotor.solve_inflow) has no zero-thrust solution near that
    pitch (C_T jumps across zero between 9 and 11 deg), so the loads are not checked there."""
    import jax.numpy as jnp

    from sim_jax.rotor import rotor_loads, zero_thrust_pitch
    from vehicles import build, registry

    s = registry.spec("hexa_vp")
    rp = jax.tree.map(lambda a: jnp.asarray(a, jnp.float32)[:1], build.plant_params(s).rotor)
    hover_thrust = s.gross_mass * 9.80665 / s.n_rotors
    flap = jnp.zeros((1, 2), jnp.float32)
    for v in ([50.0, 0.0, -6.7], [50.0, 0.0, 0.0], [30.0, 0.0, 3.0], [20.0, 0.0, -1.0], [20.0, 0.0, 1.0]):
        v_hub = jnp.array([v], jnp.float32)
        for omega in np.linspace(0.1, 1.0, 10) * s.omega_nominal:
            om = jnp.array([omega], jnp.float32)
            pitch = zero_thrust_pitch(rp, om, v_hub, flap)
            thrust = rotor_loads(rp, om, pitch, v_hub, jnp.zeros(3, jnp.float32), flap, jnp.float32(1.225)).thrust
            assert abs(float(thrust[0])) < 0.01 * hover_thrust, (v, omega, float(thrust[0]))
    pitch = zero_thrust_pitch(rp, jnp.array([s.omega_nominal], jnp.float32), jnp.zeros((1, 3), jnp.float32), flap)
    assert float(pitch[0]) == pytest.approx(-0.75 * float(rp.twist[0]), rel=1e-5)
