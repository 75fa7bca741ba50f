"""`det fta` bounds its cut-set search by default (order, time, count), always gives the exact
probability, and says when the list is truncated and which flags give the rest."""

import json
import time

import pytest

from fault_catalog.bdd import TreeBDD
from fault_catalog.catalog import default_paths
from fault_catalog.cli import main
from fault_catalog.cutsets import MinimalCutSets, bounded_search
from fault_catalog.mef import write_mef
from tests.fta_generated import exact_probability, generated_tree

FLAGS = ("--max-order N", "--time-budget S", "--max-cut-sets N")


def _json(capsys, args):
    assert main(["fta", *args, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_default_fta_on_a_large_generated_tree_is_bounded_and_exact(tmp_path, capsys):
    tree = generated_tree(150)
    assert (len(tree.gates), len(tree.events)) == (2401, 3004)
    path = tmp_path / "generated.xml"
    write_mef(tree, path)
    t0 = time.perf_counter()
    res = _json(capsys, [str(path)])
    assert time.perf_counter() - t0 < 60.0
    assert res["probability"] == pytest.approx(exact_probability(tree), rel=1e-12)
    s = res["search"]
    assert s["truncated"] and not s["complete"] and s["listed"] == len(res["cut_sets"]) == 1000
    assert s["count"] == sum(s["count_by_order"]) > 1000
    assert all(flag in s["truncation"] for flag in FLAGS)
    probs = [c["probability"] for c in res["cut_sets"]]
    assert probs == sorted(probs, reverse=True)


def _shipped():
    _, (gates, events) = default_paths("quad_electric")
    return [str(gates), "--events", str(events), "--mission-time", "1"]


def test_text_output_says_the_list_is_truncated_and_how_to_get_the_rest(capsys):
    assert main(["fta", *_shipped(), "--max-order", "1", "--max-cut-sets", "3"]) == 0
    out = capsys.readouterr().out
    assert "minimal cut sets of order <= 1: 9 (by order: 1: 9)" in out
    assert "cut-set list truncated: cut sets of more than 1 events exist" in out
    assert "listed the 3 most probable of 9" in out and all(flag in out for flag in FLAGS)
    assert main(["fta", *_shipped()]) == 0
    assert "truncated" not in capsys.readouterr().out  # the defaults hold all of a small tree


def test_time_budget_stops_the_search_but_not_the_exact_probability(capsys):
    full = _json(capsys, _shipped())
    hurried = _json(capsys, [*_shipped(), "--time-budget", "1e-9"])
    assert hurried["probability"] == full["probability"]
    assert hurried["search"]["timed_out"] and hurried["search"]["truncated"]
    assert "time budget ran out" in hurried["search"]["truncation"]


def test_unbounded_search_finds_every_cut_set_and_the_best_are_listed_first():
    tree = generated_tree(12)
    tb, p = TreeBDD(tree), tree.probabilities()
    search = bounded_search(tb, None, None)
    every = MinimalCutSets(tb)
    assert search.complete and not search.timed_out
    assert search.mcs.family == every.family and every.count() > 300
    ranked = sorted(c.probability for c in every.enumerate(p))[::-1]
    assert [c.probability for c in search.mcs.most_probable(p, 50)] == ranked[:50]
    assert [c.probability for c in search.mcs.most_probable(p, 50, cutoff=ranked[9])] == ranked[:10]


@pytest.mark.parametrize("flag", ["--max-order", "--time-budget", "--max-cut-sets"])
def test_negative_bounds_are_refused(capsys, flag):
    assert main(["fta", *_shipped(), flag, "-1"]) == 2
    assert flag in capsys.readouterr().err
