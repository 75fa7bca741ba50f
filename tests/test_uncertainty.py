"""Rate uncertainty on a flown tree (det/uncertainty.py) with the fake simulator: no spread gives
the run's numbers back, every sample sums to one, a one-mode tree follows its lognormal."""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from uam_det import cli
from det.engine import run_study
from det.progress import NoProgress
from det.study import UncertaintySpec, load_study
from det.uncertainty import Z95, leaf_probabilities, load_tree
from fault_catalog.modes import FaultMode
from sim_jax.faults import Component as C
from sim_jax.faults import Effect as E
from tests.fake_sim import FakeSim

TINY = Path(__file__).resolve().parent / "data" / "tiny_study.toml"
HOURS = 960.0 / 3600.0  # the fake mission


def modes(ef_motor=1.0, ef_shaft=1.0, ef_battery=1.0):
    return (
        [FaultMode(f"EM-NT-{i + 1}", C.MOTOR, i, E.NO_TORQUE, 2e-4, error_factor=ef_motor) for i in range(4)]
        + [FaultMode(f"EM-LT-{i + 1}", C.MOTOR, i, E.LOW_TORQUE, 1e-4, error_factor=ef_motor) for i in range(4)]
        + [
            FaultMode(f"RS-SB/rshaft{i + 1}", C.RSHAFT, i, E.SHAFT_BREAK, 1e-5, error_factor=ef_shaft,
                      rate_id="RS-SB")
            for i in range(4)
        ]
        + [FaultMode("BAT-CF-A", C.BATTERY, 0, E.CELL_FAILURE, 3e-5, phases=frozenset({"cruise"}),
                     error_factor=ef_battery)]
        + [FaultMode("BAT-CF-B", C.BATTERY, 0, E.CELL_FAILURE, 1e-5, phases=frozenset({"cruise"}),
                     error_factor=ef_battery)]  # merged with BAT-CF-A into one flown mode
    )


def run(tmp_path, catalog, samples, name="run", **branching):
    s = load_study(TINY)
    s = dataclasses.replace(
        s,
        branching=dataclasses.replace(s.branching, **branching),
        uncertainty=UncertaintySpec(samples),
    )
    return run_study(s, FakeSim(), catalog, tmp_path / name, progress=NoProgress())


def table(out, name):
    return pq.read_table(out / name).to_pandas()


def test_no_spread_gives_the_run_back_in_every_sample(tmp_path):
    out = run(tmp_path, modes(), 7, probability_cutoff=1e-9)
    flown = table(out, "modes.parquet")
    assert "BAT-CF-A+BAT-CF-B" in set(flown.flown_mode_id)  # the merge is recorded
    summary = table(out, "summary.parquet").set_index("outcome")
    bands = table(out, "uncertainty.parquet").set_index("outcome")
    assert (summary.probability_per_flight > 0).sum() >= 4  # none, minor, major, catastrophic...
    for cls, p in summary.probability_per_flight.drop(["pruned"]).items():
        for col in ("mean", "p05", "p50", "p95"):
            assert bands.loc[cls, f"{col}_per_flight"] == pytest.approx(p, rel=1e-12, abs=1e-300)
            assert bands.loc[cls, f"{col}_per_fh"] == pytest.approx(p / HOURS, rel=1e-12, abs=1e-300)
    b = table(out, "branches.parquet").sort_values("branch_id")
    leaf, pruned, _ = leaf_probabilities(load_tree(out), np.zeros((2, 4 + 4 + 1 + 2)))
    np.testing.assert_allclose(leaf[:, 1], b.leaf_probability.to_numpy(), rtol=1e-12, atol=0)
    assert pruned[0] > 0  # the cutoff pruned something, and the same as the run says
    # the pruned mass is a difference (planned fault mass less the kept children): exact to
    # rounding per flight, not relative to its own size
    assert pruned[0] == pytest.approx(summary.loc["pruned", "probability_per_flight"], abs=1e-15)
    assert bands.loc["pruned", "p50_per_flight"] == pytest.approx(pruned[0], abs=1e-15)
    cat = summary.loc["catastrophic"]
    assert bands.loc["catastrophic", "probability_meets_target"] == float(
        cat.probability_per_fh <= cat.target_per_fh
    )


def test_leaves_and_pruned_mass_sum_to_one_in_every_sample(tmp_path):
    out = run(tmp_path, modes(3.0, 10.0, 5.0), 0, probability_cutoff=1e-8)
    tree = load_tree(out)
    z = np.random.default_rng(1).standard_normal((300, len(tree.rate_ids))) * 2.0  # wide
    leaf, pruned, _ = leaf_probabilities(tree, z)
    assert pruned.min() > 0 and np.ptp(pruned) > 0
    np.testing.assert_allclose(leaf.sum(axis=0) + pruned, 1.0, rtol=0, atol=1e-12)
    assert not (out / "uncertainty.parquet").exists()  # rate_samples = 0: off


@pytest.mark.parametrize("max_depth", [1, 2])
def test_rate_samples_reweight_the_truncated_mass(tmp_path, max_depth):
    """The further faults below the branches at max_depth: at the catalog rates the run's
    truncated mass, in every sample inside the leaves (which still sum to one with the pruned
    mass), and with every rate doubled about 2^(d + 1) times as large at depth d (the branch's
    own d faults and its further one each double, less the exp(-H) curvature)."""
    out = run(tmp_path, modes(3.0, 3.0, 3.0), 5, max_depth=max_depth, probability_cutoff=1e-10)
    summary = table(out, "summary.parquet").set_index("outcome")
    t0 = summary.loc["truncated", "probability_per_flight"]
    assert t0 > 0
    exposure = table(out, "exposure.parquet")
    b = table(out, "branches.parquet").set_index("branch_id")
    assert set(b.loc[exposure.branch_id[exposure.truncated], "depth"]) == {max_depth}
    tree = load_tree(out)
    k = np.log(2.0) / tree.sigma[0]  # every rate x 2 (one error factor for all of them)
    r = leaf_probabilities(tree, np.array([[0.0] * len(tree.rate_ids), [k] * len(tree.rate_ids)]))
    assert r.truncated[0] == pytest.approx(t0, rel=1e-9)
    assert r.truncated[1] / r.truncated[0] == pytest.approx(2.0 ** (max_depth + 1), rel=2e-3)
    assert r.truncated[1] / r.truncated[0] < 2.0 ** (max_depth + 1)
    np.testing.assert_allclose(r.leaf.sum(axis=0) + r.pruned, 1.0, rtol=0, atol=1e-12)
    bands = table(out, "uncertainty.parquet").set_index("outcome")
    assert bands.loc["truncated", "p05_per_flight"] < t0 < bands.loc["truncated", "p95_per_flight"]


def test_spread_moves_the_classes_and_the_shaft_rate_drives_the_catastrophic_band(tmp_path):
    out = run(tmp_path, modes(1.5, 10.0, 3.0), 2000, probability_cutoff=0.0)
    bands = table(out, "uncertainty.parquet").set_index("outcome")
    cat = bands.loc["catastrophic"]
    assert cat.p05_per_flight < cat.p50_per_flight < cat.p95_per_flight
    # catastrophic = a shaft break (EF 10, one draw for the 4 shafts): p95 / p05 = EF^2
    assert cat.p95_per_flight / cat.p05_per_flight == pytest.approx(100.0, rel=0.3)  # 2000 samples
    rank = table(out, "uncertainty_importance.parquet")
    assert list(rank["rank"]) == list(range(1, len(rank) + 1))
    top = rank.iloc[0]
    assert top.rate_id == "RS-SB" and top.importance > 0.95 and len(top.labels) == 4
    assert rank.importance.sum() <= 1.0 + 0.02  # shares of one variance (sampling noise aside)


def _one_mode_quantiles(median, ef, t_h, qs):
    """Quantiles of P = 1 - exp(-lambda t) for lambda lognormal (monotone in lambda)."""
    from statistics import NormalDist

    sigma = math.log(ef) / Z95
    return [-math.expm1(-median * math.exp(sigma * NormalDist().inv_cdf(q)) * t_h) for q in qs]


def test_one_mode_tree_follows_the_lognormal(tmp_path):
    from statistics import NormalDist

    median, ef, n = 1.5e-9, 3.0, 20_000
    one = [FaultMode("RS-SB", C.RSHAFT, 0, E.SHAFT_BREAK, median, error_factor=ef)]
    out = run(tmp_path, one, n, max_depth=1, probability_cutoff=0.0)
    cat = table(out, "uncertainty.parquet").set_index("outcome").loc["catastrophic"]
    p05, p50, p95 = _one_mode_quantiles(median, ef, HOURS, (0.05, 0.5, 0.95))
    assert cat.p05_per_flight == pytest.approx(p05, rel=0.05)
    assert cat.p50_per_flight == pytest.approx(p50, rel=0.03)
    assert cat.p95_per_flight == pytest.approx(p95, rel=0.05)
    assert cat.p95_per_flight / cat.p50_per_flight == pytest.approx(ef, rel=0.05)  # what EF means
    sigma = math.log(ef) / Z95
    mean = median * math.exp(sigma**2 / 2) * HOURS  # E[lambda] t (lambda t ~ 4e-10: 1 - e^-x = x)
    assert cat.mean_per_flight == pytest.approx(mean, rel=0.03)
    # meets the 1e-9 /FH target when lambda <= lambda_t: P(meet) = Phi(ln(lambda_t / median) / sigma)
    lam_t = -math.log1p(-cat.target_per_fh * HOURS) / HOURS
    meet = NormalDist().cdf(math.log(lam_t / median) / sigma)
    assert 0.2 < meet < 0.5 and cat.probability_meets_target == pytest.approx(meet, abs=0.015)


@pytest.mark.parametrize(
    "text,key,words",
    [
        ("[uncertainty]\nrate_samples = -3\n", "uncertainty.rate_samples", "out of range"),
        ("[uncertainty]\nrate_samples = 1.5\n", "uncertainty.rate_samples", "expected an integer"),
        ("[uncertainty]\nsamples = 10\n", "uncertainty.samples", "unknown key"),
    ],
)
def test_malformed_uncertainty_key_exits_2_naming_file_line_and_key(tmp_path, capsys, text, key, words):
    path = tmp_path / "s.toml"
    path.write_text(TINY.read_text() + "\n" + text)
    line = len(path.read_text().splitlines())
    assert cli.main(["run", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert f"{path}:{line}: [{key}]" in err and words in err


def test_report_shows_rates_bands_and_ranking_and_rebuilds_byte_identical(tmp_path):
    import subprocess
    import sys

    from reports.build import build_report

    out = run(tmp_path, modes(1.5, 10.0, 3.0), 300, probability_cutoff=0.0)
    first = build_report(out).read_bytes()
    text = first.decode()
    assert "Rate data and uncertainty" in text and "Uncertainty bands against the targets" in text
    rank = table(out, "uncertainty_importance.parquet")
    ranking = text[text.index("Uncertainty importance</h3>"):]
    assert ranking.index(rank.rate_id[0]) < ranking.index(rank.rate_id[1])  # in rank order
    cat = table(out, "uncertainty.parquet").set_index("outcome").loc["catastrophic"]
    assert f"{cat.p95_per_fh:.3e}" in text and "1e-09" in text  # the band beside its target
    root = Path(__file__).resolve().parents[1]
    proc = subprocess.run(
        [sys.executable, "-m", "reports.cli", str(out)], cwd=root, capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr
    assert (out / "report.html").read_bytes() == first


def test_adding_rate_samples_to_a_finished_run_resumes_without_flying_a_batch(tmp_path):
    s = load_study(TINY)
    first, again = FakeSim(), FakeSim()
    out = run_study(s, first, modes(3.0, 10.0, 3.0), tmp_path / "r", progress=NoProgress())
    assert not (out / "uncertainty.parquet").exists()
    s = dataclasses.replace(s, uncertainty=UncertaintySpec(50))
    run_study(s, again, modes(3.0, 10.0, 3.0), out, resume=True, progress=NoProgress())
    batches = len(list((out / "parts").glob("d*_b*.parquet")))
    assert batches >= 3 and again.calls == first.calls - batches  # only the recordings again
    assert table(out, "uncertainty.parquet").n_samples.eq(50).all()
