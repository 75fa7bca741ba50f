"""Rate uncertainty on a flown tree (``[uncertainty] rate_samples``): the tree re-weighted, not re-flown.

A branch's outcome does not depend on the rates, only its probability does, so each rate sample
recomputes the probabilities of the finished run's branches with det.tree's formulas.

Rates. Uncertain rate k (an FMECA row; its slots share it) is lognormal with median lambda~_k
(the catalog rate) and error factor EF_k = 95th / 50th percentile (NUREG/CR-6823):

    ln lambda_k = ln lambda~_k + sigma_k Z_k,   sigma_k = ln EF_k / z_95,   Z_k ~ N(0, 1) iid

drawn with numpy's default_rng(study seed). Catalog mode o of rate k(o) has rate
lambda_o exp(sigma_k Z_k), and a flown mode m (equivalent modes merged) the sum over its members.

Tree. Branch b's children were planned over its exposure windows j (phase q_j, start s_j,
length D_j [s]) among its eligible modes E_b (no failed slot on its path). With the rates per
second, and g_m,j the mean multiplier of mode m's hazard channel over window j
(exposure.parquet's ``hazard_multiplier``, from the flight; 1 for a constant rate), as det.tree
plans them:

    Lambda_j = sum_{m in E_b applying in q_j} lambda_m g_m,j / 3600
    H_j = sum_{i < j} Lambda_i D_i,     w_j = exp(-H_j) * -expm1(-Lambda_j D_j)
    p_c = lambda_m g_m,j / 3600 / Lambda_j * exp(-H(a_c)) * -expm1(-Lambda_j (b_c - a_c))

for child c: mode m in [a_c, b_c) inside window j of b (all of it, or a refined part of it,
events.parquet window_start / window_end), H(a_c) = H_j + Lambda_j (a_c - s_j); this is
det.tree.window_probability, and p_c = lambda_m g_m,j / 3600 / Lambda_j * w_j for a whole window.
    P_c = P_b p_c,  P_root = 1  (with N parameter samples, det.hdet: one root each, P_root = 1/N)
    leaf_b = P_b exp(-H_end(b))  (planned b),  P_b  (absorbed, or at max depth)
    pruned = sum_b P_b (sum_j w_j - sum_{c of b} p_c)
    truncated = sum_b P_b (1 - exp(-H_end(b)))  over the surviving b at max depth, H over the
        windows their children would have had (exposure.parquet rows with ``truncated``)

so the leaves and the pruned mass of every sample sum to one. Class k per flight: the sum of its
leaves; per flight hour: that over the mission hours T_h.

Output per class over the samples: mean, 5th / 50th / 95th percentiles (numpy linear
interpolation), and the fraction of samples meeting the class's target per flight hour.
Uncertainty importance of rate k for the catastrophic class: corr(ln P_cat, Z_k)^2, the share of
the variance of ln P_cat that a linear fit on ln lambda_k alone explains (the Z_k are
independent, so the shares add up to the R^2 of the joint linear fit, at most 1).

Work is vectorized over a chunk of samples at a time (arrays of branches x chunk).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from scipy import sparse

from det import schema
from det.outcomes import TARGET_PER_FH, Outcome
from det.tree import SECONDS_PER_HOUR, window_probability

Z95 = 1.6448536269514722  # standard normal 95th percentile
CHUNK_ELEMENTS = 4_000_000  # samples x (branches or windows) per chunk


@dataclass(frozen=True)
class Tree:
    """A finished run's tree as index arrays (rows of branches.parquet in branch-id order)."""

    rate_ids: list[str]  # uncertain rates, first appearance in modes.parquet
    sigma: np.ndarray  # (K,) lognormal sigma of each rate
    rate_of: np.ndarray  # (O,) rate index of each catalog mode
    median: np.ndarray  # (O,) catalog rate [1/h]
    members: np.ndarray  # (O, M) 1 where catalog mode o is a member of flown mode m
    allowed: np.ndarray  # (C, M) 1 where flown mode m counts in exposure kind c (phase, failed slots)
    planned: np.ndarray  # (P,) branch rows with exposure windows: planned, or cut by the depth limit
    cut: np.ndarray  # (P,) bool: at max_depth, its windows those of the further faults not flown
    kind: np.ndarray  # (W, P) exposure kind of window w of planned branch p (pad: no mode)
    duration: np.ndarray  # (W, P) window length [s] (pad: 0)
    hazard: np.ndarray  # (W, P, C + 1) hazard channel multipliers; column C (constant) is 1
    channel: np.ndarray  # (M,) hazard channel of each flown mode (C: constant rate)
    child: np.ndarray  # (Nc,) branch rows with a parent, in depth order
    parent: np.ndarray  # (Nc,) their parents' branch rows
    parent_plan: np.ndarray  # (Nc,) their parents' positions in ``planned``
    children_of: sparse.csr_array  # (P, Nc) 1 where child c is planned branch p's
    window: np.ndarray  # (Nc,) window of the parent's exposure they start in
    offset: np.ndarray  # (Nc,) a_c - s_j: their window's start past that window's start [s]
    span: np.ndarray  # (Nc,) b_c - a_c: their window's length [s]
    mode: np.ndarray  # (Nc,) flown mode they fly
    depth: np.ndarray  # (Nc,) their depths
    outcome: np.ndarray  # (N,) outcome names
    root_abs: np.ndarray  # (N,) absolute probability of the roots (1, or 1/N per parameter sample), else 1


def _read(out: Path, name: str):
    return pq.read_table(out / name).to_pandas()


def _incidence(rows: np.ndarray, n_rows: int) -> sparse.csr_array:
    """(n_rows, len(rows)) sparse matrix with a 1 at (rows[c], c)."""
    cols = np.arange(len(rows))
    return sparse.csr_array((np.ones(len(rows)), (rows, cols)), shape=(n_rows, len(rows)))


def _failed_slots(b, events, flown: dict[str, int], slot: list[str]) -> tuple[dict, dict]:
    """Per branch id: the flown mode of its last fault and the slots failed on its path."""
    bid, pid = b.branch_id.to_numpy(), b.parent_id.to_numpy()
    failed: dict[int, frozenset[str]] = {int(r): frozenset() for r in bid[pid < 0]}
    mode_id = dict(zip(events.index.to_numpy().tolist(), events.mode_id.tolist()))
    mode_of: dict[int, int] = {}
    child = pid >= 0
    for c, p in zip(bid[child].tolist(), pid[child].tolist()):  # parents come first
        mode_of[c] = flown[mode_id[c]]
        failed[c] = failed[p] | {slot[mode_of[c]]}
    return mode_of, failed


def _windows(exposure, row: dict[int, int], failed: dict, n_channels: int) -> tuple[np.ndarray, ...]:
    """Rows (P,) of the branches with windows, whether each is a depth-limit cut (P,), and per
    window (P, W): exposure kind, length [s], start [s], hazard multipliers (P, W, C + 1); a kind
    is (phase, failed slots), kind 0 pads."""
    kinds: dict[tuple[str, frozenset[str]], int] = {("", frozenset()): 0}
    e = exposure.sort_values(["branch_id", "window"])
    bids = e.branch_id.to_numpy()
    ids, p, n = np.unique(bids, return_inverse=True, return_counts=True)
    w = np.arange(len(e)) - np.repeat(np.cumsum(n) - n, n)  # each row's place in its branch
    shape = (len(ids), int(n.max(initial=1)))
    kind = np.zeros(shape, dtype=np.int64)
    duration = np.zeros(shape)
    start = np.full(shape, np.inf)
    hazard = np.ones(shape + (n_channels + 1,))
    kind[p, w] = [kinds.setdefault((ph, failed[b]), len(kinds)) for ph, b in zip(e.phase.tolist(), bids.tolist())]
    t_start = e.t_start.to_numpy()
    duration[p, w] = e.t_end.to_numpy() - t_start
    start[p, w] = t_start
    if n_channels and len(e):
        hazard[p, w, :n_channels] = np.stack(e.hazard_multiplier.to_numpy())
    planned = np.array([row[bid] for bid in ids.tolist()], dtype=np.int64)
    cut = np.zeros(len(ids), bool)  # a run before the column: no cut recorded
    if "truncated" in e:
        cut[p[e.truncated.to_numpy(dtype=bool)]] = True
    return planned, cut, kind, duration, start, hazard, kinds


def _allowed(kinds: dict, slot: list[str], phases: list) -> np.ndarray:
    """(C, M) 1 where flown mode m applies in kind c's phase and its slot has not failed."""
    allowed = np.zeros((len(kinds), len(slot)))
    for (phase, down), c in kinds.items():
        for m, (s, ph) in enumerate(zip(slot, phases)):
            allowed[c, m] = float(bool(phase) and (ph is None or phase in ph) and s not in down)
    return allowed


def load_tree(out: Path) -> Tree:
    """The tree of run folder ``out`` (branches, events, modes and exposure tables)."""
    b = _read(out, "branches.parquet").sort_values("branch_id").reset_index(drop=True)
    modes, exposure = _read(out, "modes.parquet"), _read(out, "exposure.parquet")
    events = _read(out, "events.parquet").set_index("branch_id")
    row = {i: r for r, i in enumerate(b.branch_id.tolist())}
    rate_ids = list(dict.fromkeys(modes.rate_id))
    rate_index = {k: i for i, k in enumerate(rate_ids)}
    first = modes.drop_duplicates("flown_mode_id")
    flown = {f: m for m, f in enumerate(first.flown_mode_id)}
    slot = list(first.slot)
    members = np.zeros((len(modes), len(flown)))
    members[np.arange(len(modes)), [flown[f] for f in modes.flown_mode_id]] = 1.0
    ef = modes.drop_duplicates("rate_id").set_index("rate_id").error_factor
    mode_of, failed = _failed_slots(b, events, flown, slot)
    channel = first.hazard_channel.to_numpy() if "hazard_channel" in first else np.full(len(first), -1)
    n_channels = int(channel.max(initial=-1)) + 1
    planned, cut, kind, duration, start, hazard, kinds = _windows(exposure, row, failed, n_channels)
    rooted = np.flatnonzero(b.parent_id.to_numpy() >= 0)
    order = rooted[np.argsort(b.depth.to_numpy()[rooted], kind="stable")]
    plan_of = {r: p for p, r in enumerate(planned.tolist())}
    parent = np.array([row[i] for i in b.parent_id.to_numpy()[order].tolist()], dtype=np.int64)
    parent_plan = np.array([plan_of[r] for r in parent.tolist()], dtype=np.int64)
    t = b.t_branch.to_numpy()[order]
    window = np.sum(start[parent_plan] <= t[:, None], axis=1) - 1  # the window holding t_branch
    ids = b.branch_id.to_numpy()[order]
    a_c, b_c = (events.loc[ids, k].to_numpy(dtype=float) for k in ("window_start", "window_end"))
    return Tree(
        rate_ids,
        np.log(ef.loc[rate_ids].to_numpy(dtype=float)) / Z95,
        np.array([rate_index[k] for k in modes.rate_id], dtype=np.int64),
        modes.rate_per_h.to_numpy(dtype=float),
        members,
        _allowed(kinds, slot, list(first.phases)),
        planned,
        cut,
        kind.T.copy(),
        duration.T.copy(),
        hazard.transpose(1, 0, 2).copy(),
        np.where(channel < 0, n_channels, channel).astype(np.int64),
        order,
        parent,
        parent_plan,
        _incidence(parent_plan, len(planned)),
        window,
        a_c - start[parent_plan, window],
        b_c - a_c,
        np.array([mode_of[i] for i in b.branch_id.to_numpy()[order].tolist()], dtype=np.int64),
        b.depth.to_numpy()[order],
        b.outcome.to_numpy(),
        np.where(b.parent_id.to_numpy() < 0, b.abs_probability.to_numpy(), 1.0),
    )


class Reweighted(NamedTuple):
    """A tree's probabilities under S rate samples (samples last)."""

    leaf: np.ndarray  # (N, S) leaf probability of every branch
    pruned: np.ndarray  # (S,) mass of the children not flown
    truncated: np.ndarray  # (S,) mass of the further faults below the branches at max_depth (in their leaves)


def leaf_probabilities(tree: Tree, z: np.ndarray) -> Reweighted:
    """Leaf probabilities, pruned and truncated mass for standard normal draws ``z`` (S, K) of
    the rates (module docstring)."""
    lam = tree.members.T @ (tree.median[:, None] * np.exp(tree.sigma[tree.rate_of, None] * z.T[tree.rate_of]))
    per_s = lam / SECONDS_PER_HOUR  # (M, S) flown mode rates [1/s]
    total = np.zeros(tree.kind.shape + (len(z),))  # (W, P, S) Lambda_j [1/s], summed per channel
    for c in range(tree.hazard.shape[2]):
        by_kind = (tree.allowed * (tree.channel == c)) @ per_s  # (kinds, S)
        total += by_kind[tree.kind] * tree.hazard[:, :, c, None]
    h = total * tree.duration[:, :, None]  # Lambda_j D_j
    h_start = np.cumsum(h, axis=0) - h  # H_j
    w = window_probability(total, total, h_start, tree.duration[:, :, None])  # (W, P, S) w_j
    at = (tree.window, tree.parent_plan)
    g = tree.hazard[tree.window, tree.parent_plan, tree.channel[tree.mode]][:, None]  # (Nc, 1)
    h_a = h_start[at] + total[at] * tree.offset[:, None]  # H(a_c)
    p = window_probability(per_s[tree.mode] * g, total[at], h_a, tree.span[:, None])  # (Nc, S)
    absolute = np.repeat(tree.root_abs[:, None], len(z), axis=1)
    for d in np.unique(tree.depth):
        level = tree.depth == d
        absolute[tree.child[level]] = absolute[tree.parent[level]] * p[level]
    leaf = absolute.copy()
    h_end, planned, cut = h_start[-1] + h[-1], tree.planned[~tree.cut], tree.planned[tree.cut]
    leaf[planned] *= np.exp(-h_end[~tree.cut])  # a cut branch keeps its further faults' mass
    kept = tree.children_of @ p  # (P, S) sum of each planned branch's children
    pruned = np.sum((absolute[tree.planned] * (w.sum(axis=0) - kept))[~tree.cut], axis=0)
    truncated = np.sum(absolute[cut] * -np.expm1(-h_end[tree.cut]), axis=0)
    return Reweighted(leaf, pruned, truncated)


def class_samples(tree: Tree, z: np.ndarray) -> dict[str, np.ndarray]:
    """Probability per flight of every outcome class, ``pruned`` and ``truncated`` for each
    sample (S,)."""
    names = [c.name.lower() for c in Outcome]
    member = np.array([tree.outcome == n for n in names], dtype=float)  # (classes, N)
    work = max(len(tree.outcome), tree.kind.size)
    step = max(1, CHUNK_ELEMENTS // work)
    classes, pruned, truncated = [], [], []
    for k in range(0, len(z), step):
        r = leaf_probabilities(tree, z[k : k + step])
        classes.append(member @ r.leaf)
        pruned.append(r.pruned)
        truncated.append(r.truncated)
    by_class = np.concatenate(classes, axis=1)
    return dict(zip(names, by_class)) | {"pruned": np.concatenate(pruned), "truncated": np.concatenate(truncated)}


def importance(tree: Tree, z: np.ndarray, p_cat: np.ndarray) -> np.ndarray:
    """corr(ln P_cat, Z_k)^2 per rate (K,); 0 for a rate without spread or a class never hit."""
    if not np.all(p_cat > 0):
        return np.zeros(len(tree.rate_ids))
    y = np.log(p_cat) - np.log(p_cat).mean()
    zc = z - z.mean(axis=0)
    num, den = (zc * y[:, None]).sum(axis=0) ** 2, (zc**2).sum(axis=0) * (y**2).sum()
    spread = (tree.sigma > 0) & (den > 0)
    return np.where(spread, num / np.where(spread, den, 1.0), 0.0)


def _band(name: str, per_flight: np.ndarray, hours: float) -> dict:
    per_fh = per_flight / hours
    cls = {c.name.lower(): c for c in Outcome}.get(name)
    target = TARGET_PER_FH.get(cls)
    row = {"outcome": name, "n_samples": len(per_flight)}
    for per, x in (("per_flight", per_flight), ("per_fh", per_fh)):
        row[f"mean_{per}"] = float(np.mean(x))
        for q in (5, 50, 95):
            row[f"p{q:02d}_{per}"] = float(np.percentile(x, q))
    row["target_per_fh"] = target
    row["probability_meets_target"] = None if target is None else float(np.mean(per_fh <= target))
    return row


def constant_rate_classes(out: Path) -> dict[str, float] | None:
    """Probability per flight of every class on the same tree with every hazard multiplier set
    to 1 (the constant-rate answer at the catalog rates); None if the run has no hazard model.
    Outcomes and the planned branches are those of the run, so only the rates' state
    dependence differs (with a cutoff, children it pruned stay pruned)."""
    tree = load_tree(Path(out))
    if tree.hazard.shape[2] == 1:
        return None
    flat = dataclasses.replace(tree, hazard=np.ones_like(tree.hazard))
    samples = class_samples(flat, np.zeros((1, len(tree.rate_ids))))
    return {name: float(x[0]) for name, x in samples.items()}


def rate_uncertainty(
    out: Path, n_samples: int, seed: int, mission_time_s: float
) -> tuple[pa.Table, pa.Table]:
    """(bands per class, importance per rate) of run folder ``out`` for ``n_samples`` draws."""
    tree = load_tree(Path(out))
    z = np.random.default_rng(seed).standard_normal((n_samples, len(tree.rate_ids)))
    samples = class_samples(tree, z)
    hours = mission_time_s / SECONDS_PER_HOUR
    bands = pa.Table.from_pylist(
        [_band(name, x, hours) for name, x in samples.items()], schema=schema.UNCERTAINTY
    )
    imp = importance(tree, z, samples["catastrophic"])
    per_rate = _read(Path(out), "modes.parquet").groupby("rate_id", sort=False)
    rows = [
        {
            "rate_id": k,
            "labels": list(g.label),
            "rate_per_h": float(g.rate_per_h.iloc[0]),
            "error_factor": float(g.error_factor.iloc[0]),
            "importance": float(imp[tree.rate_ids.index(k)]),
        }
        for k, g in per_rate
    ]
    rows.sort(key=lambda r: -r["importance"])  # stable: ties keep the catalog order
    ranked = [r | {"rank": i} for i, r in enumerate(rows, 1)]
    return bands, pa.Table.from_pylist(ranked, schema=schema.RATE_IMPORTANCE)
