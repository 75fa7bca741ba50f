"""The saturation-aware allocator (sim_jax.allocation): demands inside the bounds pass
unchanged; outside, roll and pitch are kept first, then heave, then yaw, and every command
stays inside its bounds; the LQI integrators stop growing on an axis it could not deliver."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from sim_jax import allocation as al
from sim_jax import controller


def _hexa(lost=(), yaw=True):
    """Effectiveness of a PNPNPN hexacopter on heave, roll, pitch, yaw (rows of unit norm) and
    its pseudo-inverse, rotors `lost` not acting, the yaw row zero once yaw is given up (as the
    configurations' designs do where the rotors left cannot command it)."""
    ang = np.radians(30.0 + 60.0 * np.arange(6))
    e = np.stack([np.ones(6), -np.sin(ang), np.cos(ang), np.array([1, -1, 1, -1, 1, -1.0])])
    acting = np.ones(6, bool)
    acting[list(lost)] = False
    e = e * acting
    e[3] *= yaw
    e = e / np.maximum(np.linalg.norm(e, axis=1, keepdims=True), 1e-300)
    assert np.linalg.matrix_rank(e) == 3 + yaw  # every axis kept is independent
    return jnp.asarray(e), jnp.asarray(np.linalg.pinv(e, rcond=1e-3)), jnp.asarray(acting)


LO, HI = jnp.full(6, 0.4), jnp.full(6, 1.4)
C0 = jnp.full(6, 0.9)
allocate = jax.jit(al.allocate)


def _axes(e, c):
    return np.asarray(e @ (c - C0))


def _demand(v):
    """The intact hexacopter asked for the axis demand v (heave, roll, pitch, yaw; normalised
    units) about C0: (the commands, the axes they give, which axes were delivered)."""
    e, p, acting = _hexa()
    out = allocate(e, p, C0, C0 + p @ v, LO, HI, acting)
    c = np.asarray(out.command)
    return c, _axes(np.asarray(e), c), np.asarray(out.delivered)


def test_a_demand_inside_the_bounds_is_flown_unchanged():
    e, p, acting = _hexa()
    c_d = C0 + jnp.array([0.2, -0.1, 0.3, -0.4, 0.1, 0.0])
    out = allocate(e, p, C0, c_d, LO, HI, acting)
    np.testing.assert_array_equal(np.asarray(out.command), np.asarray(c_d))
    assert bool(jnp.all(out.delivered))


def test_roll_and_pitch_are_kept_and_heave_gives_way():
    """A pitch demand with a heave demand that together push the rotors past their ceiling: the
    pitch is delivered in full, the heave cut, every command inside."""
    _, p, _ = _hexa()
    v = jnp.array([2.0, 0.0, 0.6, 0.0])
    assert float(jnp.max(C0 + p @ v)) > 1.4
    c, got, delivered = _demand(v)
    assert np.all(c >= 0.4 - 1e-6) and np.all(c <= 1.4 + 1e-6)
    assert got[2] == pytest.approx(0.6, rel=1e-3) and abs(got[1]) < 1e-3
    assert got[0] < 2.0 - 0.1
    assert list(delivered) == [False, True, True, True]


def test_yaw_gives_way_before_heave():
    _, got, delivered = _demand(jnp.array([0.5, 0.0, 0.0, 1.5]))
    assert got[0] == pytest.approx(0.5, rel=1e-3)
    assert 0.0 < got[3] < 1.5
    assert list(delivered) == [True, True, True, False]


def test_more_than_the_rotors_can_give_is_scaled_along_its_own_direction():
    """A roll demand no heave shift makes feasible is scaled down, not bent into pitch."""
    _, got, delivered = _demand(jnp.array([0.0, 3.0, 0.0, 0.0]))
    assert 0.5 < got[1] < 3.0 and abs(got[2]) < 2e-3 * got[1]
    assert not delivered[al.ROLL]


@pytest.mark.parametrize("lost, yaw", [((), True), ((0,), True), ((0, 3), False), ((1, 2), False), ((0,), False)])
def test_random_demands_always_land_inside_the_bounds(lost, yaw):
    """Any set of lost rotors: the acting rotors' commands are always inside their bounds, and
    where the trim plus the demanded tilt fits with some heave, the tilt is delivered."""
    e, p, acting = _hexa(lost, yaw)
    rng = np.random.default_rng(7)
    for _ in range(200):
        c_d = C0 + jnp.asarray(rng.normal(0.0, 0.6, 6))
        out = allocate(e, p, C0, c_d, LO, HI, acting)
        c = np.asarray(out.command)[np.asarray(acting)]
        assert np.all(c >= 0.4 - 1e-6) and np.all(c <= 1.4 + 1e-6)
        want = _axes(np.asarray(e), np.asarray(c_d))
        got = _axes(np.asarray(e), np.asarray(out.command))
        if bool(out.delivered[al.ROLL]):
            assert got[1:3] == pytest.approx(want[1:3], abs=1e-4)


def test_a_derated_drive_narrows_its_rotor_bound():
    """Torque linear about the trim: half the torque left caps the command where the torque
    reaches half the limit; a healthy drive keeps the command range."""
    c0, q0, slope, q_lim = jnp.array([1.0, 1.0]), jnp.array([600.0, 600.0]), jnp.array([1000.0, 1000.0]), jnp.array([2000.0, 2000.0])
    lo, hi = al.command_bounds(c0, q0, slope, q_lim, jnp.array([1.0, 0.4]), 0.4, 1.4)
    assert float(hi[0]) == pytest.approx(1.4) and float(hi[1]) == pytest.approx(1.0 + (800.0 - 600.0) / 1000.0)
    assert float(lo[0]) == pytest.approx(0.4)
    lo, hi = al.command_bounds(c0, q0, slope, q_lim, jnp.array([0.25, 0.25]), 0.4, 1.4)
    assert float(hi[0]) == pytest.approx(1.0 + (500.0 - 600.0) / 1000.0)
    assert float(lo[0]) == pytest.approx(max(0.4, 1.0 + (-500.0 - 600.0) / 1000.0))


def test_integrators_stop_growing_on_an_axis_not_delivered():
    """controller.control_law: with the rotors at their ceiling (climb demanded far beyond what
    they give), the climb integrator does not grow; a shrinking one still may."""
    from vehicles import build, registry

    s = registry.spec("quad_electric")
    p = build.to_f32(build.vehicle_params(s, "hover:5"))
    st = build.initial_state(s, p)
    cp = p.control
    m = st.mech._replace(body=st.mech.body._replace(vel=jnp.array([0.0, 0.0, 30.0], jnp.float32)))  # sinking fast
    law = jax.jit(lambda cp, integ, ref_climb: controller.control_law(
        cp, integ, m, jnp.zeros(0, jnp.float32), 0.0, ref_climb, 0.02, 0, jnp.ones(4, jnp.float32)))
    integ0 = jnp.zeros(4, jnp.float32).at[1].set(-20.0)
    integ, cmd, _ = law(cp, integ0, jnp.float32(5.0))
    # a shafted quadrotor has no per-rotor torque bound (its motors' torque reaches every rotor):
    # the most loaded collectives stop at the top of their range (the others trim the pitch)
    assert float(jnp.max(cp.allocation.torque_limit)) >= 1e29
    assert float(jnp.max(cmd)) == pytest.approx(float(cp.cmd_max), abs=1e-6)
    assert float(integ[1]) == pytest.approx(-20.0)  # the climb error (-35 m/s) would grow it
    integ, _, _ = law(cp, integ0.at[1].set(20.0), jnp.float32(5.0))
    assert float(integ[1]) < 20.0  # shrinking is allowed


@pytest.mark.parametrize("lost", [(), (0,), (1, 4)])
def test_the_allocation_has_finite_derivatives_with_rotors_lost(lost):
    """A lost rotor's bounds must not put 0 x inf into the derivatives of the commands
    (det.sensitivity differentiates the flight through them; with infinite bounds every one
    was NaN)."""
    e, p, acting = _hexa(lost, yaw=not lost)
    c_d = C0 + p @ jnp.array([0.4, 1.2, -0.6, 0.0])  # beyond the bounds: the allocator limits it
    f = lambda c0, lo, hi: jnp.sum(al.allocate(e, p, c0, c_d, lo, hi, acting).command ** 2)  # noqa: E731
    grads = jax.grad(f, argnums=(0, 1, 2))(C0, LO, HI)
    assert all(bool(jnp.all(jnp.isfinite(g))) for g in grads)
    assert float(jnp.max(jnp.abs(grads[0]))) > 0.0  # the commands do depend on the trim
