"""det.runner: the three ways a branch is flown give the same flight and the same saves.

A row is flown in the slot pool (sim_jax.simulate.run_chunks), or recorded (its trajectory is
wanted), or, for the fault-free root, taken from the set-up's nominal flight; the children of
a recorded or nominal row start from saves taken from its recorded chunk-start states
(det.runner._saves), which must be the states the pool saves.
"""
import jax
import numpy as np

from det.runner import _at_every_save
from sim_jax.faults import fault_set, parse_fault_spec, stack

# two saves fall in one chunk (1 s at dt 0.05), three in the next (the third waits a chunk),
# the last ones after the shaft break's crash, and one at the horizon
SAVES = [0.5, 0.9, 2.1, 2.2, 2.3, 12.0, 30.0, 59.0]


def _rows(sim, specs):
    n = len(specs)
    states = jax.tree.map(lambda a: np.repeat(np.asarray(a)[None], n, 0), sim.initial_state())
    faults = stack([fault_set([parse_fault_spec(x) for x in s], 3) for s in specs])
    save = np.array([SAVES + [sim.horizon_s]] * n)
    return states, np.zeros(n), faults, save


def _pooled(sim, states, t0, faults, save):
    """The rows flown in the pool, whatever they are (the reference)."""
    prep = sim._prepare(states, t0, faults)
    s = jax.tree.map(np.array, prep)
    saved = jax.tree.map(np.array, _at_every_save(prep, save.shape[1]))
    sim._fly_pooled(s, saved, faults, save.astype(np.float32), np.arange(len(t0)))
    return s, saved


def test_recorded_and_nominal_rows_save_what_the_pool_saves(hover_sim):
    specs = [[], ["motor1.no_torque@12.3"], ["rshaft2.shaft_break@20", "rshaft3.shaft_break@20"]]
    args = _rows(hover_sim, specs)
    final, saved = _pooled(hover_sim, *args)
    recorded = hover_sim.run(*args, record=np.ones(3, bool))
    plain = hover_sim.run(*args)  # the root from the set-up's flight, the others pooled
    assert len(recorded.timeseries) == 3
    # the chunk rule: two saves a chunk at most, none after the end (the start state stays)
    np.testing.assert_allclose(saved.t[0, :6], [0.0, 0.0, 2.0, 2.0, 3.0, 12.0], atol=1e-4)
    assert recorded.metrics["t_end"][2] < 30.0 and np.all(saved.t[2, 6:] == 0.0)
    for got in (recorded, plain):  # the recording program's first 7 slots fly the pool's bits
        for a, b in zip(jax.tree.leaves(got.saved), jax.tree.leaves(saved)):
            np.testing.assert_array_equal(a, b)
        for k in ("t_end", "max_attitude", "min_energy_reserve", "max_altitude_loss"):
            np.testing.assert_array_equal(got.metrics[k], np.asarray(getattr(final.metrics, k), np.float64))
    power = np.asarray(final.metrics.max_motor_power_ratio)
    assert power[1] > 1.1 * power[0]  # the motor fault acted: the other three carry its share


def test_recorded_branches_never_fly_in_a_narrow_programs_last_slot(hover_sim, monkeypatch):
    """Up to 7 a device in 8-slot recording programs (their last slot flies other bits:
    runner.LANES), more in multiples of 16 a device, each branch in its own slot."""
    for devices, n, width in ((1, 1, 8), (1, 7, 8), (1, 8, 16), (1, 17, 32), (2, 1, 16), (2, 14, 16), (2, 15, 32)):
        monkeypatch.setattr(hover_sim, "devices", devices)
        slot, b = hover_sim._record_slots(n)
        assert b == width and len(set(slot.tolist())) == n and slot.max() < b
        per_device = b // devices
        if per_device == 8:
            assert not np.any(slot % 8 == 7)
        else:
            assert per_device % 16 == 0


def test_a_later_start_skips_the_saves_before_it(hover_sim):
    states, t0, faults, save = _rows(hover_sim, [["motor2.no_torque@40"]])
    mid = hover_sim.run(states, t0, faults, save).saved  # states at every save: start from one
    start = jax.tree.map(lambda a: a[:, 6], mid)  # the state saved for 30 s
    t_mid = np.asarray(start.t)
    final, saved = _pooled(hover_sim, start, t_mid, faults, save)
    rec = hover_sim.run(start, t_mid, faults, save, record=np.ones(1, bool))
    assert np.all(saved.t[0, :6] == t_mid[0])  # earlier saves keep the start state
    for a, b in zip(jax.tree.leaves(rec.saved), jax.tree.leaves(saved)):
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6)


def test_a_recording_feeds_host_arrays_to_every_call(leg2, monkeypatch):
    """Each call of the recording program gets host (NumPy) arrays, as the first does: a call
    given the previous call's device arrays, sharded over two devices, compiled the program a
    second time (8 s of every `det run`'s set-up)."""
    from det import runner

    inputs, compiled = [], runner._compiled

    def spy(*key):
        fn = compiled(*key)
        return lambda *args: inputs.append({type(a) for a in jax.tree.leaves(args[1:])}) or fn(*args)

    monkeypatch.setattr(runner, "_compiled", spy)
    leg2.record([leg2.initial_state()], [fault_set([], leg2.cfg.n_fault_slots)])
    assert len(inputs) > 2 and all(kinds == {np.ndarray} for kinds in inputs), inputs


def test_a_pool_drains_into_a_smaller_one_with_the_same_flights(hover_sim, monkeypatch):
    """Once no row waits and few fly, a pool moves them to one of fewer slots (_tiers), their
    states, saves and save pointers written back and resumed there: 36 rows through 32 slots,
    then 16, give the same bits as through 32 alone (the rows refilled into other slots, and
    resumed in another program: runner.LANES)."""
    from det import runner

    specs = [["rshaft1.shaft_break@3"], [], ["motor1.no_torque@5"], ["motor3.low_torque@2*0.6"],
             ["rshaft2.shaft_break@8"], [], ["motor2.no_torque@20"], ["rshaft4.shaft_break@30"],
             ["motor4.low_torque@4*0.3"], [], ["rshaft3.shaft_break@45"], ["motor1.no_torque@50"]] * 3
    monkeypatch.setattr(hover_sim, "batch_size", 32)
    args = _rows(hover_sim, specs)
    final, saved = _pooled(hover_sim, *args)
    monkeypatch.setattr(runner, "MIN_POOL", 16)
    monkeypatch.setattr(runner, "POOL_SHRINK", 2)
    assert hover_sim._tiers(32) == [32, 16]
    calls = []
    fly = hover_sim._fly_pool
    monkeypatch.setattr(hover_sim, "_fly_pool", lambda rows, pending, slots, drain, on_progress=None:
                        calls.append((slots, len(pending))) or fly(rows, pending, slots, drain, on_progress))
    drained, saved_d = _pooled(hover_sim, *args)
    assert [c[0] for c in calls] == [32, 16]  # the rest moved to the 16-slot pool
    for a, b in zip(jax.tree.leaves((final, saved)), jax.tree.leaves((drained, saved_d))):
        np.testing.assert_array_equal(a, b)
    assert np.asarray(final.t).min() < 40.0 < np.asarray(final.t).max()  # some crashed, some flew on


def test_a_slot_emptied_with_its_save_window_full_does_not_stop_the_pool(hover_sim, monkeypatch):
    """A branch that takes its window's last saves in the chunk where it ends leaves its slot
    empty with that window's save count; with no row waiting to refill the slot, that stale
    count (the program returns before a slot's window can overflow) ended every later call
    before its first chunk, and the branches still flying never moved: hexa_vrpm's resolve
    study spun on 30 of them for 25 min. Each pool call must advance a flying branch, and the
    one flying on must fly as it does alone."""
    from det import runner

    crash = ["rshaft2.shaft_break@20", "rshaft3.shaft_break@20"]
    states, t0, faults, save = _rows(hover_sim, [crash, []])
    end = float(np.asarray(_pooled(hover_sim, states, t0, faults, save)[0].t)[0])  # the crash, < 30 s
    last = int(np.floor(end))  # the chunk (1 s) in which it ends
    assert end - last > 0.3
    # two saves in each of the 8 chunks up to that one: the window's 16, the last two in it
    dense = [c + d for c in range(last - 7, last + 1) for d in (0.1, 0.2)]
    assert len(dense) == runner.SAVE_WINDOW
    save = np.array([dense + [hover_sim.horizon_s]] * 2)

    count = hover_sim._count

    def moved(slots, advanced, owned, seconds):
        assert np.max(advanced[owned]) > 0.0, "a pool call flew no step"
        return count(slots, advanced, owned, seconds)

    monkeypatch.setattr(hover_sim, "_count", moved)
    final, saved = _pooled(hover_sim, states, t0, faults, save)
    np.testing.assert_allclose(saved.t[0, :16], np.repeat(np.arange(last - 7, last + 1), 2), atol=1e-4)
    alone = _pooled(hover_sim, *[jax.tree.map(lambda a: a[1:], x) for x in (states, t0, faults, save)])
    for a, b in zip(jax.tree.leaves((final, saved)), jax.tree.leaves(alone)):
        np.testing.assert_array_equal(a[1:], b)
    assert float(np.asarray(final.t)[1]) > 60.0  # the nominal flew its mission to the end


def test_auto_slots_fly_each_call_in_the_pool_its_rows_fill(hover_sim, monkeypatch):
    """slots = "auto" (det.pool_size): a call of 12 rows flies the smaller pool, one of 36 the
    larger one its rows fill, each with the bits of that pool set by hand."""
    from det import pool_size

    monkeypatch.setattr(pool_size, "AUTO_SLOTS", (16, 32))
    monkeypatch.setattr(pool_size, "AUTO_ROWS_PER_SLOT", 1)
    specs = [["rshaft1.shaft_break@3"], [], ["motor1.no_torque@5"], ["motor3.low_torque@2*0.6"]] * 9
    calls = []
    fly = hover_sim._fly_pool
    monkeypatch.setattr(hover_sim, "_fly_pool", lambda rows, pending, slots, drain, on_progress=None:
                        calls.append(slots) or fly(rows, pending, slots, drain, on_progress))
    flown = {}
    try:
        for slots in (16, 32, "auto"):
            hover_sim.set_slots(slots)
            flown[slots] = [_pooled(hover_sim, *_rows(hover_sim, specs[:n])) for n in (12, 36)]
        assert calls[-2:] == [16, 32] and hover_sim.pool_sizes() == [16, 32]
    finally:
        hover_sim.set_slots(16)  # the session's simulator, as the other tests expect it
    for got, want in zip(flown["auto"], (flown[16][0], flown[32][1])):
        for a, b in zip(jax.tree.leaves(got), jax.tree.leaves(want)):
            np.testing.assert_array_equal(a, b)


def test_a_row_gives_the_same_bits_in_every_slot(hover_sim):
    """A faulted row flown in each of a 16-slot pool's slots, beside copies of itself or beside
    other rows, ends with the same bits (runner.LANES: the last slot of a 4-, 8- or 12-slot
    program does not), which refills, resumes and the Ray backend rely on."""
    row = ["rshaft3.shaft_break@45"]
    others = [["motor1.no_torque@5"], [], ["motor3.low_torque@2*0.6"], ["rshaft2.shaft_break@8"]] * 4
    assert hover_sim.batch_size == 16
    same, _ = _pooled(hover_sim, *_rows(hover_sim, [row] * 16))
    mixed, _ = _pooled(hover_sim, *_rows(hover_sim, others[:15] + [row]))  # the row in the last slot
    for a, b in zip(jax.tree.leaves(same), jax.tree.leaves(mixed)):
        a, b = np.asarray(a), np.asarray(b)
        np.testing.assert_array_equal(a, np.broadcast_to(a[:1], a.shape))  # every slot alike
        np.testing.assert_array_equal(b[-1], a[0])
