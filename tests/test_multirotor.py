"""The hexa- and octocopters (paper II.B): trims and stable LQI poles of every configuration,
the rotor-out strategies each layout needs, motors sized for the rotor-out hover, the
variable-RPM speed response, and the octocopter flying on with a motor lost in hover. The
nominal missions and the other layouts' motor-out hovers are under -m slow."""
from types import SimpleNamespace

import numpy as np
import pytest

from sim_jax import guidance

from sim_jax.faults import Component, Effect, FaultEvent, fault_set, parse_fault_spec
from sim_jax.transmission import groups, independent, link_intact, node_acceleration, node_torque
from sim_jax.vehicle import _mitigation, _torque_capacity, lost_rotors, unloaded_drives
from vehicles import build, registry, rotor_response
from vehicles.configurations import opposite

NEW = ("hexa_vp", "hexa_vrpm", "hexa_vrpm_ppnnpn", "octo_vrpm")


@pytest.mark.parametrize("name", NEW)
def test_every_configuration_is_trimmed_and_stable(name):
    s = registry.spec(name)
    ds = build.designs(s)
    assert [d.lost for d in ds] == [None, *range(s.n_rotors)]
    for d in ds:
        if d.strategy == "untrimmable":  # flies the intact gains with the rotor off, and says so
            assert d.gains is ds[0].gains and d.off == (d.lost,)
            continue
        for tp, poles in zip(d.points, d.poles):
            assert tp.force_residual < 1e-9 and tp.moment_residual < 1e-9, (d.label, tp.speed)
            assert poles.real.max() < -1e-3, (d.label, tp.speed)
            assert np.all(np.abs(tp.rotor_torque[list(d.off)]) < 1e-6)  # stopped, or freewheeling
            lo, hi = build.command_range(s)
            cmd = build.mixer(s) @ tp.controls
            on = np.setdiff1d(np.arange(s.n_rotors), d.off)
            assert np.all((cmd[on] >= lo) & (cmd[on] <= hi)), (d.label, tp.speed)


def test_rotor_out_strategies_follow_the_layout():
    """Small-drone analyses (Du, Quan, Cai; McKay, Niemiec, Gandhi): the classical PNPNPN
    hexacopter cannot keep every axis after a rotor failure, the PPNNPN layout can for some
    rotors; an octocopter flies on seven rotors with every axis controlled."""
    strategies = {n: [d.strategy for d in build.designs(registry.spec(n))[1:]] for n in NEW}
    # PNPNPN keeps every axis only after losing an aft rotor (3 or 4): its CG 0.56 m ahead of the
    # rotors' centre loads the aft rotors least (Du et al.'s result is for the CG at the centre)
    kept = {i + 1 for i, st in enumerate(strategies["hexa_vrpm"]) if st != "yaw given up"}
    assert kept <= {3, 4} and strategies["hexa_vrpm"].count("yaw given up") >= 4
    # ... but only in hover and slow flight: from 30 m/s it trims with every axis (McKay et al.:
    # PNPNPN trims in forward flight after a rotor loss), and flies cruise with heading held
    for d in build.designs(registry.spec("hexa_vrpm"))[1:]:
        speeds = np.array([tp.speed for tp in d.points])
        assert all(np.array(d.yaw_kept)[speeds >= 30.0]), d.label
        assert d.strategy != "yaw given up" or not d.yaw_kept[0], d.label
    full = [s for s in strategies["hexa_vrpm_ppnnpn"] if s in ("rotor out", "opposite off")]
    assert 2 <= len(full) < 6  # some, not all: the forward CG loads the front rotors
    assert set(strategies["octo_vrpm"]) == {"rotor out"}
    for d in build.designs(registry.spec("octo_vrpm"))[1:]:
        assert d.off == (d.lost,)  # seven rotors fly on
    assert all(d.off in ((d.lost,), (d.lost, opposite(d.lost, 6))) for d in build.designs(registry.spec("hexa_vp"))[1:])


def test_a_configuration_that_trims_only_up_to_a_speed_flies_below_it():
    """hexa_vrpm_ppnnpn without rotor 6 trims (yaw given up slower than 40 m/s) up to 40 m/s; at
    50 m/s every strategy brakes rotor 4 past its drive's torque. Its design flies the 40 m/s
    trim and gains faster than that, the envelope has no level margin there ("trim"), and the
    guidance's top speed is 40 m/s. A vehicle whose every configuration trims everywhere is
    designed as before (trimmed all True)."""
    s = registry.spec("hexa_vrpm_ppnnpn")
    d = build.designs(s)[6]
    assert d.strategy == "yaw given up" and d.trimmed == (True,) * 5 + (False,) * 2
    assert d.label.endswith("trimmed up to 40 m/s")
    for j in (5, 6):
        assert d.points[j].speed == build.designs(s)[0].points[j].speed  # on the schedule's speeds
        assert np.array_equal(d.points[j].controls, d.points[4].controls) and d.gains[j] is d.gains[4]
        assert d.climb_gains[j] is d.climb_gains[4]
    env = build.envelopes(s)[6]
    assert env.level_limit[5:] == ("trim", "trim") and env.level[4]
    assert build.envelope_limits(s).speed_max[6] == pytest.approx(d.points[4].speed)
    assert all(all(x.trimmed) for x in build.designs(registry.spec("octo_vrpm")))


def test_a_lost_vrpm_rotor_windmills_in_forward_flight():
    """Undriven, a fixed-pitch rotor finds the speed of zero shaft torque: stopped in hover,
    windmilling in cruise (the design keeps it as a state)."""
    d = build.designs(registry.spec("octo_vrpm"))[1]
    speeds = [float(tp.mech.omega[0]) for tp in d.points]
    assert speeds[0] < 1.0 and speeds[-1] > 20.0
    assert abs(d.points[-1].rotor_torque[0]) < 1e-6 * 1e3


@pytest.mark.parametrize("name", NEW)
def test_motors_cover_the_rotor_out_hover(name):
    """Every motor's continuous rating covers its rotor in the hover trims of every accepted
    rotor-out configuration (vehicles/hexa_vp.py, vehicles/vrpm.py); peak is 2x continuous for
    variable RPM (Barnes et al.)."""
    s = registry.spec(name)
    ds = build.designs(s)
    worst = max(float(d.points[0].rotor_torque.max()) for d in ds if d.strategy != "untrimmable")
    gear = build.gear_ratio(s)
    continuous = s.motors.mcp / s.motors.rated_speed * gear * s.eta_gear
    assert worst <= continuous
    assert worst >= 0.8 * continuous  # sized for it, not oversized
    if s.thrust_control == "rpm":
        assert s.motors.irp == pytest.approx(2.0 * s.motors.mcp)
        mean_hover = float(np.mean(ds[0].points[0].rotor_torque))
        assert s.motors.mcp == pytest.approx(1.96 * mean_hover * s.motors.rated_speed, rel=0.01)


@pytest.mark.parametrize("name", ("hexa_vrpm", "octo_vrpm"))
def test_vrpm_rotor_speed_step(name):
    """10-90 % rise of a 2 % speed step in hover at dt 0.05: faster than NASA's 0.4-0.8 s and
    within RPI's motor time constant of 0.122 s (first-order equivalent t_r / 2.2), settled."""
    s = registry.spec(name)
    t, y = rotor_response.speed_step(s, step=0.02, dt=0.05, t_end=4.0)
    y0 = float(build.trim_schedule(s)[0].mech.omega[0])
    final = y0 + 0.02 * s.omega_nominal
    tr = rotor_response.rise_time(t, y, y0, final)
    assert 0.1 < tr < 0.3
    assert tr / 2.2 <= 0.122
    assert (y.max() - final) / (final - y0) < 0.15
    assert abs(y[-1] - final) / (final - y0) < 0.01


def test_lost_rotors_follow_the_drivetrain():
    """A motor lost on a cross-shafted quad leaves every rotor powered; on a vehicle with one
    motor per rotor it loses that rotor, once the monitor has detected it."""
    quad = build.drivetrain_config(registry.spec("quad_electric"))
    hexa = independent(6)
    motor = fault_set([FaultEvent(Component.MOTOR, 1, Effect.NO_TORQUE, 10.0)], 3)
    shaft = fault_set([parse_fault_spec("rshaft3.shaft_break@10")], 3)
    assert not np.any(lost_rotors(quad, motor, 11.0))
    assert list(np.flatnonzero(lost_rotors(quad, shaft, 11.0))) == [2]
    assert not np.any(lost_rotors(hexa, motor, 10.05))  # before the 0.1 s latency
    assert list(np.flatnonzero(lost_rotors(hexa, motor, 10.2))) == [1]
    reach = np.asarray(groups(hexa, link_intact(hexa, shaft, 11.0)))
    assert reach[2, 8] == 0 and reach[1, 7] == 1 and reach[1, 2] == 0  # pairs apart, shaft 3 broken
    # a motor left on a bare shaft is switched off; on the quad every motor still has its rotors
    assert not np.any(unloaded_drives(quad, shaft, 11.0))
    assert list(np.flatnonzero(unloaded_drives(hexa, shaft, 11.0))) == [2]
    assert not np.any(unloaded_drives(hexa, shaft, 10.05)) and not np.any(unloaded_drives(hexa, motor, 11.0))
    # a drive its own protection shut down (over temperature) is a lost motor too
    hot = np.arange(6) == 4
    assert list(np.flatnonzero(lost_rotors(hexa, fault_set([], 3), 11.0, hot))) == [4]
    assert not np.any(lost_rotors(quad, fault_set([], 3), 11.0, np.arange(4) == 0))
    # the allocator's torque bound: a detected low_torque times the drive's own thermal derating,
    # per rotor where each has its own drive; none on the cross-shafted quad
    half = fault_set([FaultEvent(Component.MOTOR, 1, Effect.LOW_TORQUE, 10.0, 0.5)], 3)
    derated = np.array([1.0, 1.0, 0.6, 1.0, 1.0, 1.0])
    assert np.allclose(_torque_capacity(hexa, half, 11.0, derated), [1.0, 0.5, 0.6, 1.0, 1.0, 1.0])
    assert np.allclose(_torque_capacity(quad, half, 11.0, np.full(4, 0.6)), 1.0)


def test_mitigation_of_a_detected_fault():
    """The catalog's mitigation wins over the vehicle's default, from detection on; the default
    is per component and effect (a motor's cooling failure diverts, the pack's lands now); the
    rotor-out configuration flown can ask for more; a hover mission flies none."""
    p = SimpleNamespace(guidance=SimpleNamespace(mitigation=build.mitigation_table(),
                                                 mitigation_of_config=np.array([0, guidance.DIVERT])))

    def flown(*events, t=11.0, config=0, table=p):
        return int(_mitigation(table, fault_set(list(events), 3), t, config))

    motor_hot = FaultEvent(Component.MOTOR, 0, Effect.COOLING_FAILURE, 10.0)
    pack_hot = FaultEvent(Component.BATTERY, 0, Effect.COOLING_FAILURE, 10.0)
    assert flown(motor_hot) == guidance.DIVERT and flown(pack_hot) == guidance.LAND_NOW
    assert flown(pack_hot._replace(mitigation=guidance.CONTINUE)) == guidance.CONTINUE
    assert flown(pack_hot._replace(mitigation=guidance.CONTINUE), config=1) == guidance.DIVERT
    assert flown(motor_hot._replace(mitigation=guidance.LAND_NOW), t=10.05) == guidance.CONTINUE  # not yet detected
    assert flown(motor_hot._replace(mitigation=guidance.LAND_NOW), motor_hot) == guidance.LAND_NOW
    hover = SimpleNamespace(guidance=SimpleNamespace(mitigation=build.mitigation_table(flown=False),
                                                     mitigation_of_config=np.zeros(2, np.int32)))
    assert flown(pack_hot._replace(mitigation=guidance.LAND_NOW), table=hover) == guidance.CONTINUE


def test_octocopter_flies_on_after_a_motor_loss_in_hover(octo_hover):
    df = octo_hover.record([octo_hover.initial_state()], [fault_set([parse_fault_spec("motor1.no_torque@10")], 3)])[0]
    h0 = df["altitude"].iloc[0]
    assert df["t"].iloc[-1] > 59.0  # no crash, no upset
    assert (df["altitude"] - h0).abs().max() < 5.0
    assert np.degrees(df[["phi", "theta"]].abs().to_numpy().max()) < 15.0
    assert df["rotor_speed_1"].iloc[-1] < 0.3 * df["rotor_speed_1"].iloc[0]  # rotor 1 has spun down
    assert abs(df["motor_torque_1"].iloc[-1]) < 1e-6


@pytest.mark.slow
def test_hexacopter_that_gives_up_yaw_in_hover_lands_after_a_cruise_motor_loss():
    """hexa_vrpm loses motor 1 at 50 m/s: it keeps every axis in cruise, slows level, gives up
    yaw below 30 m/s and lands turning, its attitude within the critical 20 deg throughout (it
    rolled past 90 deg within 6 s while yaw was given up at every speed)."""
    from det.runner import JaxSimulator
    from fault_catalog.vehicles import inventory

    sim = JaxSimulator("hexa_vrpm", "ndarc:leg2", batch_size=1, devices=1, dt=0.05)
    event = parse_fault_spec("motor1.no_torque@700", inventory("hexa_vrpm"))
    df = sim.record([sim.initial_state()], [fault_set([event], 3, np.float32)])[0]
    after = df[df["t"] >= 700.0]
    assert df["phase"].iloc[-1] == "landed"
    assert np.degrees(np.maximum(after["phi"].abs(), after["theta"].abs())).max() < 20.0
    assert abs(after["r"]).max() > 0.1  # it did give up yaw (it turns in the slow descent)
    assert after["ground_speed"].iloc[-1] < 1.0


@pytest.mark.slow
@pytest.mark.parametrize("name", ("hexa_vp", "hexa_vrpm", "octo_vrpm"))
def test_nominal_leg2_follows_the_profile(name):
    from det.runner import JaxSimulator

    s = registry.spec(name)
    df = JaxSimulator(name, "ndarc:leg2", batch_size=16, devices=1, dt=0.05).nominal
    assert df["phase"].iloc[-1] == "landed"
    assert abs(df["x"].iloc[-1] - s.leg_length) < 2.0
    climb = df[df["phase"] == "climb"]["climb_rate"]
    assert abs(climb.median() - s.climb_rate) < 0.1 * s.climb_rate
    torque = df[[f"motor_torque_{i}" for i in range(1, s.n_rotors + 1)]].to_numpy()
    continuous = s.motors.mcp / s.motors.rated_speed
    assert torque.max() <= 2.0 * continuous


@pytest.mark.parametrize("vehicle", ["quad_electric", "quad_turboshaft", "hexa_vp"])
def test_each_rigid_group_balances_its_torque_and_angular_momentum(vehicle):
    """Torques placed on their nodes (rotors' and drives'), then every group of nodes turning
    together accelerates as one: J_group * acc = its summed torque; a broken rotor shaft splits
    its rotor off to spin up on its own torque."""
    dcfg = build.drivetrain_config(registry.spec(vehicle))
    rng = np.random.default_rng(3)
    inertia = rng.uniform(0.5, 5.0, dcfg.n_nodes).astype(np.float32)
    tq_r = rng.uniform(-300, -100, len(dcfg.rotor_nodes)).astype(np.float32)
    tq_d = rng.uniform(100, 400, len(dcfg.drive_nodes)).astype(np.float32)
    torque = np.asarray(node_torque(dcfg, tq_r, tq_d))
    expect = np.zeros(dcfg.n_nodes, np.float32)
    np.add.at(expect, list(dcfg.rotor_nodes), tq_r)
    np.add.at(expect, list(dcfg.drive_nodes), tq_d)
    np.testing.assert_array_equal(torque, expect)
    shaft = fault_set([parse_fault_spec("rshaft3.shaft_break@10")], 3)
    for faults in (fault_set([], 3), shaft):
        reach = np.asarray(groups(dcfg, link_intact(dcfg, faults, 11.0)), np.float32)
        acc = np.asarray(node_acceleration(reach, inertia, torque))
        for row in np.unique(reach, axis=0):  # one row per group
            g = row > 0.5
            assert np.ptp(acc[g]) <= 1e-5 * np.abs(acc[g]).max()  # the group turns as one
            assert float(inertia[g] @ acc[g]) == pytest.approx(float(torque[g].sum()), rel=1e-5)
    assert reach[2, 2] == 1 and reach[2].sum() == 1  # rotor 3 alone on its broken shaft


@pytest.mark.parametrize("vehicle", ["quad_electric", "quad_turboshaft", "hexa_vp"])
def test_groups_are_the_nodes_joined_by_intact_links(vehicle):
    """For every set of broken links (all 2^n): two nodes turn together iff a path of the
    drivetrain graph joins them and no link on it is broken (networkx paths, here)."""
    import jax
    import networkx as nx

    dcfg = build.drivetrain_config(registry.spec(vehicle))
    g = nx.Graph([(ln.a, ln.b, {"k": k}) for k, ln in enumerate(dcfg.links)])
    g.add_nodes_from(range(dcfg.n_nodes))
    n = len(dcfg.links)
    intact = (np.arange(2**n)[:, None] >> np.arange(n)[None, :]) & 1 == 1  # (2^n, n_links)
    got = np.asarray(jax.jit(jax.vmap(lambda m: groups(dcfg, m)))(intact))
    for i, j in np.ndindex(dcfg.n_nodes, dcfg.n_nodes):
        if not nx.has_path(g, i, j):
            assert not got[:, i, j].any()
            continue
        path = nx.shortest_path(g, i, j)
        links = [g.edges[a, b]["k"] for a, b in zip(path[:-1], path[1:])]
        np.testing.assert_array_equal(got[:, i, j], intact[:, links].all(axis=1))
