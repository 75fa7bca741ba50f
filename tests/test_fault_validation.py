"""The paper's fault validation cases (section V.D-E, DESIGN.md 9) in hover, and the
quadrotor's unpowered-rotor catastrophe (section IV.A)."""
import numpy as np

from sim_jax.faults import fault_set, parse_fault_spec


def _fly(sim, spec):
    return sim.record([sim.initial_state()], [fault_set([parse_fault_spec(spec)], 3)])[0]


def _metrics(sim, spec):
    """Per-step running metrics (exact extremes, not the 1 s samples of the time series)."""
    import jax

    s0 = jax.tree.map(lambda a: np.asarray(a)[None], sim.initial_state())
    f = jax.tree.map(lambda a: np.asarray(a)[None], fault_set([parse_fault_spec(spec)], 3))
    return sim.run(s0, np.zeros(1), f, np.full((1, 1), 1e9)).metrics


def test_motor_no_torque_is_carried_by_the_other_three(hover_sim):
    m = _metrics(hover_sim, "motor1.no_torque@20")
    assert 0.995 < m["min_rotor_speed_ratio"][0] < 0.9995  # a real dip, under half a percent
    df = _fly(hover_sim, "motor1.no_torque@20")
    before = df[(df["t"] > 10) & (df["t"] < 19)]
    after = df[df["t"] > 40]
    speeds = df[[f"rotor_speed_{i}" for i in range(1, 5)]].to_numpy()
    assert 1 - speeds.min() / speeds[0, 0] < 0.005  # paper: rotor speed loss under half a percent
    assert (df["altitude"] - df["altitude"].iloc[0]).abs().max() < 2.0
    assert after["motor_torque_1"].abs().max() < 1e-6
    share = after[[f"motor_torque_{i}" for i in (2, 3, 4)]].mean() / before["motor_torque_2"].mean()
    np.testing.assert_allclose(share, 4 / 3, rtol=0.03)


def test_cross_shaft_break_isolates_one_pair(hover_sim):
    df = _fly(hover_sim, "xshaft1.shaft_break@10")
    after = df[df["t"] > 30]
    p = after[[f"motor_power_{i}" for i in (2, 3, 4)]].to_numpy()
    assert (p.max(axis=1) / p.min(axis=1)).max() < 1.05  # motors 2-4 uniform
    assert np.ptp(p, axis=0).max() / p.mean() < 0.02  # and steady
    assert np.degrees(df[["phi", "theta"]].abs().to_numpy().max()) < 5.0
    assert abs(after["rotor_speed_1"].mean() / after["rotor_speed_2"].mean() - 1) < 0.01  # own speed loop


def test_rotor_shaft_break_loses_the_quadrotor(hover_sim):
    """An unpowered rotor loses the quadrotor (paper section III.C): within seconds it is on the
    ground or past the upset attitude (the branch then ends where it turned over)."""
    df = _fly(hover_sim, "rshaft1.shaft_break@10")
    assert df["rotor_speed_1"].min() / df["rotor_speed_1"].iloc[0] < 0.8
    upset = np.degrees(df[["phi", "theta"]].abs().to_numpy().max()) > 60.0
    assert (df["altitude"].iloc[-1] < 0.5 or upset) and df["t"].iloc[-1] < 40
