"""What buys safety: d P(class) / d(design number), from the class boundaries of a finished study
and the derivatives of their margins through the flight (issue 29; sim_jax.adjoint).

A class boundary of the tree lies between two neighbouring windows (same parent, same mode,
touching: det.refine) that end in different classes, between their two flown onsets t_l < t_r.
The rule that decided the more severe side (det.classify) gives a margin m (> 0 where it fires),
flown again from each side's onset state with its derivatives dm/dtheta (each design number, the
controller held: vehicles.build.held_controller_params) and dm/dt (a later onset). Where m is
continuous across the gap, the boundary lies at its zero, by linear interpolation,

    t* = t_l + w (t_r - t_l),   w = m_l / (m_l - m_r),

and moves by dt*/dtheta = -(dm/dtheta) / (dm/dt) (both interpolated to t*). The onsets on the
severe side then gain or lose rho dt* of probability, rho the density per second of the fault
there (the window's abs_probability over its length: the rate, constant across one window), so

    d P(severe) / d theta = +- rho dt*/dtheta = - d P(mild) / d theta

(+ where the severe side is the earlier onsets). Summed over the boundaries this is the
derivative of the exact-onset class probabilities the time grid approximates; the grid's own
probabilities are piecewise constant in theta.

Continuity is tested, not assumed: the margin's slope from the derivatives at the crossing must
agree with the secant between the two flights to within a factor CONTINUITY (same sign). A
boundary set by a discrete decision (loss of control on one side, a recovery on the other: a
maximum attitude of 90 deg against 58 deg) fails it, as does one decided by a discrete rule
(mitigation, not landed): such a boundary moves with theta too, but no local derivative says
how far. Those rows are kept with their reason and no derivative, and their fault density is
summed, so that the report says how much of the boundary mass the derivatives cover.

Held, and said so in the table's documentation (docs/parquet.md): the controller (gains, trims,
allocation, envelopes) at the design point, the flight before the fault (each side starts from
its onset state as the study flew it), and the classification's discrete decisions.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from det.classify import Thresholds, rules
from det.outcomes import Outcome

CONTINUITY = 3.0  # the derivative's slope within this factor of the secant's: continuous
DISCRETE_RULES = ("mitigation", "not_landed")
STEP = 1e-3  # relative step of the design tangents' central differences (the build is float64)
METRIC_OF_RULE = {"airborne_altitude_loss": "max_altitude_loss"}  # the landed status is held


@dataclass(frozen=True)
class Rule:
    """The class rule a boundary's severe side was decided by."""

    metric: str  # a sim_jax.metrics.Metrics field
    op: str  # '>' or '<'
    threshold: float  # in the metric's unit
    text: str  # as det.classify writes decided_by, without the value


def deciding_rule(decided_by: str, outcome: str, th: Thresholds) -> Rule | None:
    """The rule behind a ``decided_by`` text of class ``outcome``; None for a discrete rule
    (mitigation, not landed) or text that names no metric rule."""
    name, _, rest = decided_by.partition("=")
    parts = rest.split()
    if name in DISCRETE_RULES or len(parts) < 2:
        return None
    for cls, rule_name, op, thr, _ in rules(th):
        if cls.name.lower() == outcome and rule_name == name and op == parts[1] and op in "<>":
            return Rule(METRIC_OF_RULE.get(name, name), op, float(thr), f"{name} {op} {' '.join(parts[2:])}")
    return None


def boundaries(branches: pd.DataFrame, events: pd.DataFrame, th: Thresholds) -> pd.DataFrame:
    """One row per class boundary of the tree (module docstring): the two branches (left: the
    earlier onset), their onsets and windows, which side is severe, the rule and the fault
    density [1/(flight s)] of each window; ``reason`` is empty where the margin can be flown."""
    d = branches.merge(events[["branch_id", "mode_id", "time", "window_start", "window_end"]], on="branch_id")
    d = d[d.outcome.isin([o.name.lower() for o in (Outcome.MINOR, Outcome.MAJOR, Outcome.CRITICAL,
                                                    Outcome.CATASTROPHIC)])]
    d = d.sort_values(["parent_id", "mode_id", "window_start"]).reset_index(drop=True)
    nxt = d.shift(-1)
    touch = (d.parent_id == nxt.parent_id) & (d.mode_id == nxt.mode_id) & (d.window_end == nxt.window_start)
    rows = []
    rank = {o.name.lower(): int(o) for o in Outcome}
    for i in np.flatnonzero((touch & (d.outcome != nxt.outcome)).to_numpy()):
        left, right = d.iloc[i], d.iloc[i + 1]
        severe_left = rank[left.outcome] > rank[right.outcome]
        sev = left if severe_left else right
        rule = deciding_rule(sev.decided_by, sev.outcome, th)
        reason = "" if rule is not None else f"decided by a discrete rule ({sev.decided_by})"
        rows.append(dict(
            left_id=int(left.branch_id), right_id=int(right.branch_id), mode_id=left.mode_id,
            parent_id=int(left.parent_id), t_left=float(left.time), t_right=float(right.time),
            severe_class=sev.outcome, mild_class=(right if severe_left else left).outcome,
            severe_left=bool(severe_left), rule="" if rule is None else rule.text,
            metric="" if rule is None else rule.metric, op="" if rule is None else rule.op,
            threshold=math.nan if rule is None else rule.threshold,
            density_left=float(left.abs_probability / (left.window_end - left.window_start)),
            density_right=float(right.abs_probability / (right.window_end - right.window_start)),
            window_split=float(left.window_end), reason=reason))
    return pd.DataFrame(rows, columns=BOUNDARY_COLUMNS)


BOUNDARY_COLUMNS = ["left_id", "right_id", "mode_id", "parent_id", "t_left", "t_right", "severe_class", "mild_class",
                    "severe_left", "rule", "metric", "op", "threshold", "density_left", "density_right",
                    "window_split", "reason"]


def boundary_derivatives(b: pd.DataFrame, m_l, m_r, g_l, g_r, gt_l, gt_r
                         ) -> tuple[pd.DataFrame, np.ndarray, np.ndarray, np.ndarray]:
    """Per boundary (rows of ``b``, flyable ones): (columns: the margins, the crossing t*, the
    margin's slopes, the density there, the reason; dm/dtheta at t* (B, P); dt*/dtheta (B, P);
    d P(severe)/d theta per flight (B, P)) (module docstring), from the margins m (B,), their
    design derivatives g (B, P) and onset derivatives gt (B,) at the two sides. A boundary that is not reproduced (the re-flown margins do not change sign across it)
    or not continuous gets its reason and NaN derivatives."""
    m_l, m_r, gt_l, gt_r = (np.asarray(a, np.float64) for a in (m_l, m_r, gt_l, gt_r))
    g_l, g_r = np.asarray(g_l, np.float64), np.asarray(g_r, np.float64)
    sev_l = b.severe_left.to_numpy()
    m_sev, m_mild = np.where(sev_l, m_l, m_r), np.where(sev_l, m_r, m_l)
    gap = (b.t_right - b.t_left).to_numpy()
    secant = (m_r - m_l) / gap
    reproduced = (m_sev > 0.0) & (m_mild <= 0.0)
    w = np.clip(np.divide(m_l, m_l - m_r, out=np.zeros_like(m_l), where=m_l != m_r), 0.0, 1.0)
    t_star = b.t_left.to_numpy() + w * gap
    slope = (1.0 - w) * gt_l + w * gt_r
    ratio = np.divide(slope, secant, out=np.full_like(slope, np.nan), where=secant != 0.0)
    continuous = reproduced & (ratio >= 1.0 / CONTINUITY) & (ratio <= CONTINUITY)
    g_star = (1.0 - w)[:, None] * g_l + w[:, None] * g_r
    dts = np.where(continuous[:, None], -g_star / np.where(slope == 0.0, np.nan, slope)[:, None], np.nan)
    density = np.where(t_star < b.window_split.to_numpy(), b.density_left, b.density_right)
    dp = np.where(sev_l, 1.0, -1.0)[:, None] * density[:, None] * dts
    reason = np.where(~reproduced, "not reproduced: the re-flown margins do not change sign",
                      np.where(continuous, "", "not continuous: the margin's slope is not the secant's"))
    return pd.DataFrame(dict(margin_left=m_l, margin_right=m_r, t_star=t_star, dm_dt_secant=secant,
                             dm_dt=slope, density=density, reason=reason)), g_star, dts, dp


def class_derivatives(table: pd.DataFrame) -> pd.DataFrame:
    """Per design number and class: d P / d theta per flight and per FH (summed over the
    boundaries: + as the severe side, - as the mild side), per percent of theta and per kg."""
    ok = table[table.reason == ""]
    rows = []
    for (param, cls), g in pd.concat([ok.assign(cls=ok.severe_class, s=1.0), ok.assign(cls=ok.mild_class, s=-1.0)]
                                     ).groupby(["parameter", "cls"]):
        first = table[table.parameter == param].iloc[0]
        dp = math.fsum((g.s * g.dp_severe_dtheta).tolist())
        hours = first.mission_time_s / 3600.0
        kg = first.mass_per_unit
        rows.append(dict(parameter=param, outcome=cls, value=first.value, unit=first.unit,
                         dp_dtheta=dp, dp_dtheta_per_fh=dp / hours, dp_per_percent_per_fh=dp / hours * first.value / 100.0,
                         dp_per_kg_per_fh=dp / hours / kg if kg else math.nan, boundaries=len(g)))
    return pd.DataFrame(rows)


def parameters_of(spec) -> dict[str, float]:
    """The design numbers of vehicle ``spec`` that have a derivative (vehicles.design): a count
    (battery_packs) has none, and the rotor radius re-sizes the rotor speed that the held
    controller's trims are scheduled on."""
    from vehicles import design

    return {k: v for k, v in design.values(spec).items()
            if not design.PARAMETERS[k].integer and k != "rotor_radius_m"}


def design_tangents(spec, p, keys) -> tuple[dict, dict]:
    """({key: dp/dtheta as params float32 leaves}, {key: d gross mass / d theta [kg per unit]}) by
    central differences of the float64 build (vehicles.build.held_controller_params)."""
    import jax

    from vehicles import build, design

    tangents, mass = {}, {}
    for key in keys:
        value = design.PARAMETERS[key].get(spec)
        h = STEP * abs(value)
        hi, lo = (design.variant(spec, {key: value + s * h}) for s in (1.0, -1.0))
        p_hi, p_lo = build.held_controller_params(hi, p), build.held_controller_params(lo, p)
        tangents[key] = jax.tree.map(
            lambda a, b: _difference(a, b, h), p_hi, p_lo)
        mass[key] = (hi.gross_mass - lo.gross_mass) / (2.0 * h)
    return tangents, mass


def _difference(a, b, h: float) -> np.ndarray:
    """(a - b) / 2h as float32, zero where a and b agree (unchanged leaves, infinite limits)."""
    a, b = np.asarray(a), np.asarray(b)
    if not np.issubdtype(a.dtype, np.floating):
        return np.zeros(a.shape, np.float32)
    a, b = a.astype(np.float64), b.astype(np.float64)
    same = a == b
    return np.where(same, 0.0, (np.where(same, 0.0, a) - np.where(same, 0.0, b)) / (2.0 * h)).astype(np.float32)


def contract(grad, tangent) -> np.ndarray:
    """(B,) sum over the params' leaves of dm/dp (leaves (B, ...)) times dp/dtheta."""
    import jax

    terms = jax.tree.map(lambda g, t: np.sum(np.asarray(g, np.float64).reshape(np.shape(g)[0], -1)
                                             * np.asarray(t, np.float64).reshape(1, -1), axis=1), grad, tangent)
    return np.sum(np.stack(jax.tree.leaves(terms)), axis=0)


def contract_state(grad, rate) -> np.ndarray:
    """(B,) dm/dx0 . dx0/dt, both leaves (B, ...)."""
    import jax

    terms = jax.tree.map(lambda g, r: np.sum((np.asarray(g, np.float64) * np.asarray(r, np.float64))
                                             .reshape(np.shape(g)[0], -1), axis=1), grad, rate)
    return np.sum(np.stack(jax.tree.leaves(terms)), axis=0)


def _paths(branches: pd.DataFrame, events: pd.DataFrame, ids) -> dict[int, list[tuple[str, float]]]:
    """{branch id: [(mode id, onset [s]), ...] from the root} of the branches ``ids``."""
    parent = dict(zip(branches.branch_id, branches.parent_id))
    own = dict(zip(events.branch_id, zip(events.mode_id, events.time)))
    out = {}
    for b in ids:
        path, node = [], int(b)
        while node in own:
            path.append(own[node])
            node = int(parent[node])
        out[int(b)] = path[::-1]
    return out


def onset_inputs(sim, modes: dict, paths: list[list[tuple[str, float]]]):
    """(faults, faults before the last one, onset states) of branches given by their paths
    [(mode id, onset [s]), ...]: each flown as the study flew it, from the nominal flight's last
    chunk start before its first fault with its metrics afresh (JaxSimulator.start_before), up
    to the step that turns its last fault on (sim_jax.adjoint.fly_to_onset)."""
    from det.runner import CHUNK_STEPS
    from sim_jax import adjoint
    from sim_jax.faults import fault_set, stack

    k = int(np.shape(sim.empty_faults(1).component)[-1])
    f = stack([fault_set([modes[m].event(t) for m, t in path], k) for path in paths])
    f_before = stack([fault_set([modes[m].event(t) for m, t in path[:-1]], k) for path in paths])
    on = np.array([path[-1][1] for path in paths], np.float32)
    longest = max(path[-1][1] - path[0][1] for path in paths)  # [s] from the first fault to the last
    steps = int(math.ceil(longest / sim.cfg.dt)) + CHUNK_STEPS + 2
    return f, f_before, adjoint.fly_to_onset(sim.cfg, steps, sim.params, sim.start_before(f), f, on)


def margins_of(rules_: list[tuple[str, str, float]]):
    """sim_jax.adjoint.Margin of (metric, op, threshold) per branch."""
    from sim_jax import adjoint

    thr = np.array([r[2] for r in rules_], np.float32)
    return adjoint.Margin(np.array([adjoint.METRIC_INDEX[r[0]] for r in rules_], np.int32),
                          np.array([1.0 if r[1] == ">" else -1.0 for r in rules_], np.float32),
                          thr, np.maximum(np.abs(thr), 1e-12).astype(np.float32))


def sides_of(b: pd.DataFrame) -> list[tuple[int, str, str, float]]:
    """The branch sides of boundaries ``b`` to fly, each (branch id, metric, op, threshold) once."""
    return list(dict.fromkeys((int(r[f"{s}_id"]), r.metric, r.op, r.threshold)
                              for _, r in b.iterrows() for s in ("left", "right")))


def fly(sim, modes: dict, branches: pd.DataFrame, events: pd.DataFrame, b: pd.DataFrame, tangents: dict) -> dict:
    """Margins and derivatives of both sides of the flyable boundaries ``b``: {(branch id,
    metric, op, threshold): (m, {key: dm/dtheta}, dm/dt [1/s])}, each branch flown from its
    onset state once per rule it is judged by."""
    import jax

    from sim_jax import adjoint

    cfg, p = sim.cfg, sim.params
    sides = sides_of(b)
    paths = _paths(branches, events, {s[0] for s in sides})
    t_end = dict(zip(branches.branch_id, branches.t_end))
    onset = np.array([paths[s[0]][-1][1] for s in sides])
    post = max(t_end[s[0]] - o for s, o in zip(sides, onset))
    n_steps = int(math.ceil(post / cfg.dt)) + 4
    # every branch to its onset in one batched call (the longest span from a first fault to a last
    # one sets its length), then each branch's reverse pass (one compiled program for all)
    f, f_before, x0 = onset_inputs(sim, modes, [paths[s[0]] for s in sides])
    mg = margins_of([s[1:] for s in sides])
    out = {}
    for i, s in enumerate(sides):
        one = jax.tree.map(lambda a: np.asarray(a)[i], (f, f_before, x0, mg))
        m, gp, gx, _ = adjoint.margin_gradients(cfg, n_steps, p, one[2], one[0], one[3])
        rate = contract_state(_one(gx), _one(adjoint.nominal_rate(cfg, p, one[2], one[1])))[0]
        out[s] = (float(m), {key: float(contract(_one(gp), t)[0]) for key, t in tangents.items()}, float(rate))
    return out


def _one(tree):
    """A branch axis of one in front of every leaf (contract's layout)."""
    import jax

    return jax.tree.map(lambda a: np.asarray(a)[None], tree)


def set_up(folder: Path):
    """(study, simulator, {flown mode id: mode}) of the finished run in ``folder``: the study as
    resolved, flown again as it was (vehicle, mission, step, wind, hazard channels)."""
    from det import runner
    from det.preflight import preflight, selected
    from det.study import load_study
    from det.tree import hazard_channels
    from fault_catalog.modes import equivalence_groups, merged

    study = load_study(folder / "study.toml")
    if study.uncertainty.parameters.samples:
        raise ValueError(f"{folder}: a study with sampled parameters ([uncertainty.parameters]) has one tree per "
                         "sample; derivatives are taken on a study without them")
    named = preflight(study)
    flown = [merged(g) for g in equivalence_groups(selected(study, list(named.catalog.modes)))]
    sim = runner.JaxSimulator(study.vehicle.variant, study.mission.name, batch_size=16, devices=1,
                              dt=study.run.dt, wind=named.wind, hazard_channels=hazard_channels(flown))
    return study, sim, {m.mode_id: m for m in flown}


def sensitivities(folder: Path | str, keys: list[str] | None = None, max_boundaries: int | None = None
                  ) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The boundary table (one row per boundary and design number) and the class table
    (class_derivatives) of the finished study in ``folder``, for the design numbers ``keys``
    (default: every one the vehicle has a derivative for, parameters_of). ``max_boundaries``:
    fly only that many boundaries, those with the most fault probability between their two
    onsets (each side costs a reverse pass as long as the longest side's flight)."""
    t0 = time.perf_counter()
    folder = Path(folder)
    study, sim, modes = set_up(folder)
    own = parameters_of(sim.spec)
    keys = list(own) if keys is None else keys
    for key in keys:
        if key not in own:
            raise ValueError(f"{key}: no derivative on {sim.spec.name} (its design numbers with one: {', '.join(own)})")
    branches = pd.read_parquet(folder / "branches.parquet")
    events = pd.read_parquet(folder / "events.parquet")
    b = at_most(boundaries(branches, events, study.outcomes), max_boundaries)
    flyable = b[b.reason == ""].reset_index(drop=True) if len(b) else b
    tangents, mass = design_tangents(sim.spec, sim.params, keys)
    sides = fly(sim, modes, branches, events, flyable, tangents) if len(flyable) else {}
    table = _table(b, flyable, sides, keys, mass, sim.spec, sim.mission_time_s)
    table.attrs["seconds"] = time.perf_counter() - t0
    return table, class_derivatives(table)


def at_most(b: pd.DataFrame, n: int | None) -> pd.DataFrame:
    """``b`` with only its ``n`` flyable boundaries of most fault probability between their two
    onsets left flyable (None: all); the others get their reason."""
    flyable = b.index[b.reason == ""]
    if n is None or len(flyable) <= n:
        return b
    stake = (b.loc[flyable, ["density_left", "density_right"]].max(axis=1)
             * (b.loc[flyable, "t_right"] - b.loc[flyable, "t_left"]))
    beyond = stake.sort_values(ascending=False, kind="stable").index[n:]
    return b.assign(reason=b.reason.where(~b.index.isin(beyond),
                                          f"not flown: beyond the {n} boundaries of most probability at stake"))


def _table(b, flyable, sides: dict, keys, mass: dict, spec, mission_time_s: float) -> pd.DataFrame:
    """The boundary rows of every design number: flown ones with their derivatives, the others
    with their reason."""
    from vehicles import design

    frames = []
    if len(flyable):
        def side(s, i):
            r = flyable.iloc[i]
            return sides[(int(r[f"{s}_id"]), r.metric, r.op, r.threshold)]

        n = len(flyable)
        L, R = [side("left", i) for i in range(n)], [side("right", i) for i in range(n)]
        g_l = np.array([[x[1][k] for k in keys] for x in L]).reshape(n, len(keys))
        g_r = np.array([[x[1][k] for k in keys] for x in R]).reshape(n, len(keys))
        cols, g_star, dts, dp = boundary_derivatives(flyable, [x[0] for x in L], [x[0] for x in R], g_l, g_r,
                                                     [x[2] for x in L], [x[2] for x in R])
        base = pd.concat([flyable.drop(columns="reason"), cols], axis=1)
        for j, key in enumerate(keys):
            frames.append(base.assign(parameter=key, dm_dtheta=g_star[:, j], dtstar_dtheta=dts[:, j],
                                      dp_severe_dtheta=dp[:, j]))
    rest = b[b.reason != ""] if len(b) else b
    for key in keys:
        if len(rest):
            frames.append(rest.assign(parameter=key, margin_left=np.nan, margin_right=np.nan, t_star=np.nan,
                                      dm_dt_secant=np.nan, dm_dt=np.nan,
                                      density=rest.density_left, dm_dtheta=np.nan, dtstar_dtheta=np.nan,
                                      dp_severe_dtheta=np.nan))
    if not frames:
        return pd.DataFrame(columns=COLUMNS).astype({c: np.float64 for c in FLOAT_COLUMNS})
    out = pd.concat(frames, ignore_index=True)
    out["value"] = out.parameter.map(lambda k: design.PARAMETERS[k].get(spec))
    out["unit"] = out.parameter.map(lambda k: design.PARAMETERS[k].doc.rsplit("[", 1)[-1].split("]")[0])
    out["mass_per_unit"] = out.parameter.map(mass)
    out["dp_severe_dtheta_per_fh"] = out.dp_severe_dtheta / (mission_time_s / 3600.0)
    out["mission_time_s"] = mission_time_s
    return out[COLUMNS].astype({c: np.float64 for c in FLOAT_COLUMNS})


COLUMNS = ["parameter", "value", "unit", "mode_id", "parent_id", "left_id", "right_id", "t_left", "t_right",
           "severe_class", "mild_class", "severe_left", "rule", "metric", "op", "threshold", "margin_left",
           "margin_right", "t_star", "dm_dt_secant", "dm_dt", "density", "dm_dtheta", "dtstar_dtheta",
           "dp_severe_dtheta", "dp_severe_dtheta_per_fh", "mass_per_unit", "mission_time_s", "reason"]
FLOAT_COLUMNS = ["value", "t_left", "t_right", "threshold", "margin_left", "margin_right", "t_star", "dm_dt_secant",
                 "dm_dt", "density", "dm_dtheta", "dtstar_dtheta", "dp_severe_dtheta", "dp_severe_dtheta_per_fh",
                 "mass_per_unit", "mission_time_s"]


def write(folder: Path | str, table: pd.DataFrame) -> Path:
    """``folder``/sensitivities.parquet (docs/parquet.md), written whole or not at all; the
    pass's wall time [s] is in its metadata (``seconds``)."""
    import json

    import pyarrow as pa

    from det.results import write_parquet

    t = pa.Table.from_pandas(table.reset_index(drop=True), preserve_index=False)
    meta = {b"uam_det": json.dumps({"seconds": float(table.attrs.get("seconds", math.nan))}).encode()}
    path = Path(folder) / "sensitivities.parquet"
    write_parquet(path, t.replace_schema_metadata({**(t.schema.metadata or {}), **meta}))
    return path


def coverage(table: pd.DataFrame) -> str:
    """One line: how many boundaries have derivatives, and why the others have none."""
    one = table.drop_duplicates(["left_id", "right_id", "rule"])
    why = one[one.reason != ""].reason.str.split(":").str[0].value_counts()
    text = ", ".join(f"{n} {r}" for r, n in why.items())
    return f"{len(one)} class boundaries, {int((one.reason == '').sum())} with derivatives" + (f"; {text}" if text else "")
