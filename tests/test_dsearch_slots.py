"""The Lagrangian rows of node LPs kept in the direction search's table (dsearch/surrogate.py).

Cross-checks against brute force: a written slot is at least the margin of every k-set
(so the table's margins are unchanged), every node a slot prunes holds no set at the
level, whole searches with few slots (rewritten often) find the brute-force optimum, with
one and two processes and with a separator growing the table behind the slots.
"""

import itertools

import numpy as np
import pytest
from bank import random_table

from milpgrasp.problem import SelectionProblem
from milpgrasp.solvers import solve
from milpgrasp.solvers.dsearch import DsearchOptions, Tables, direction_search, search_and_table
from milpgrasp.solvers.dsearch.codes import EXCLUDED, FREE, SELECTED
from milpgrasp.solvers.dsearch.nodelp import NodeLP
from test_dsearch import _random_fixings, _Revealer, _best_restricted, _check_optimal, _hidden_rows_problem, _random_tables

AGREE = 1e-9


def _all_sets(problem):
    return [np.array(c) for c in itertools.combinations(range(problem.n_candidates), problem.k)]


def _filled(problem, slots, seed, checks=12):
    """Tables with `slots` slots and a NodeLP that has checked `checks` random nodes."""
    tables = Tables(problem.support, problem.offset, problem.k, "qinf", slots=slots)
    lp = NodeLP(tables, lp_r=1)
    rng = np.random.default_rng(seed)
    n = problem.n_candidates
    for _ in range(checks):
        status = np.full(n, FREE, dtype=np.int8)
        perm = rng.permutation(n)
        status[perm[: rng.integers(0, problem.k)]] = SELECTED
        status[perm[problem.k: problem.k + rng.integers(0, 3)]] = EXCLUDED
        lp.check(status, float(rng.uniform(0.0, 2.0)) * max(problem.trivial_bound(), 0.1), tables.slack)
    return tables, lp


def test_written_slots_bound_every_set_and_leave_margins_unchanged():
    written = 0
    for s in range(8):
        problem = random_table(300 + s, n_directions=25, n_candidates=8, k=3, offset_scale=0.3 * (s % 2),
                               ties=s % 4 == 0)
        tables, lp = _filled(problem, 3, s, checks=10)
        written += lp.surrogates.installed
        rows, offset = tables.table_rows()
        np.testing.assert_array_equal(rows, problem.support)
        np.testing.assert_array_equal(offset, problem.offset)
        slot = slice(tables.slot_start, tables.slot_start + tables.n_slots)
        for sel in _all_sets(problem):
            margin = problem.margin(sel)
            assert tables.margin(sel) == margin  # bit for bit: a slot is never the minimum
            assert np.all(tables.rows[slot][:, sel].sum(axis=1) - tables.offset[slot] >= margin)
    assert written >= 16  # each table's slots written, some of them again


@pytest.mark.parametrize("slots", [1, 4])
def test_a_node_pruned_by_the_slots_holds_no_set_at_the_level(slots):
    rng = np.random.default_rng(5)
    slot_cuts = 0
    for s in range(40):
        problem = random_table(400 + s, n_directions=30, n_candidates=9, k=4, offset_scale=0.3 * (s % 2),
                               ties=s % 5 == 0)
        tables, lp = _filled(problem, slots, 50 + s)
        for _ in range(6):
            include, exclude, status = _random_fixings(rng, 9, s)
            best = _best_restricted(problem, include, exclude)
            for level in (best - 0.05, best, best + 1e-7, best + 0.05):
                before = lp.slot_cuts
                pruned, _ = lp.check(status, level, tables.slack)
                slot_cuts += lp.slot_cuts - before
                if pruned:
                    assert level > best + tables.slack, (s, level, best)
    assert slot_cuts > 20  # the slots pruned before an LP, often


@pytest.mark.parametrize("slots", [1, 3])
def test_search_with_few_slots_matches_brute_force(slots):
    for problem in _random_tables("qinf", 40, 7300):
        best = solve(problem, "brute", directions="grid").grid_margin
        result = direction_search(problem, workers=1, rel_gap=0.0, node_lp=1, surrogate_rows=slots)
        _check_optimal(problem, result, best)


def test_two_processes_with_slots_match_brute_force():
    for problem in _random_tables("qinf", 3, 7400):
        best = solve(problem, "brute", directions="grid").grid_margin
        result = direction_search(problem, workers=2, spawn_delay=0.0, rel_gap=0.0, node_lp=1, surrogate_rows=2)
        _check_optimal(problem, result, best)


@pytest.mark.parametrize("workers", [1, 2])
def test_a_separator_grows_the_table_behind_the_slots(workers):
    for seed in range(6 if workers == 1 else 2):  # a second process per solve: few
        big, small = _hidden_rows_problem(800 + seed, "qinf")
        separate = _Revealer(big, small)
        options = DsearchOptions(workers=workers, separate=separate, rel_gap=0.0, spawn_delay=0.0, node_lp=1,
                                 surrogate_rows=2)
        r, table = search_and_table(small, options)
        best = solve(big, "brute", directions="grid").grid_margin
        assert r.status.value == "optimal", r.message
        assert big.margin(r.selected) == pytest.approx(best, abs=AGREE)
        assert r.bound >= best - AGREE
        # the result's table is the given one plus the separator's rows, without the slots
        assert table.n_directions == separate.rows.shape[0] > small.n_directions
        np.testing.assert_array_equal(table.support, separate.rows)


def test_grown_tables_keep_their_slots():
    problem = random_table(9, n_directions=12, n_candidates=6, k=2)
    tables, lp = _filled(problem, 2, 1)
    grown = tables.grow(np.ones((3, 6)), np.zeros(3))
    assert (grown.slot_start, grown.n_slots) == (12, 2)
    np.testing.assert_array_equal(grown.rows[12:14], tables.rows[12:14])
    rows, _ = grown.table_rows()
    np.testing.assert_array_equal(rows, np.vstack([problem.support, np.ones((3, 6))]))
    lp.retable(grown)
    assert lp.surrogates.tables is grown
    assert Tables(problem.support, problem.offset, 2, "q1", slots=4).n_slots == 0  # Q∞ only


def test_no_slots_without_node_lps_and_the_option_is_checked():
    assert DsearchOptions(node_lp=False).slots() == 0
    assert DsearchOptions().slots() == 16 and DsearchOptions(surrogate_rows=0).slots() == 0
    with pytest.raises(ValueError, match="`surrogate_rows`"):
        DsearchOptions(surrogate_rows=-1)
    p = SelectionProblem.from_table(np.array([[1.0, 0.0, 0.5], [0.0, 1.0, 0.5]]), 2)
    assert direction_search(p, workers=1, surrogate_rows=0).optimal


def test_the_benchmark_refuses_malformed_instances(capsys):
    from benchmarks import dsearch_slots

    with pytest.raises(SystemExit):
        dsearch_slots.main(["--solves=gun", "--levels=none", "--no-write"])
    assert "--solves: expected model:k pairs" in capsys.readouterr().err
