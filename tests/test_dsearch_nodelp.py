"""The LP checks at the top levels of the direction search (option ``node_lp`` of dsearch).

Cross-checks: every verdict against brute force over the node's sets, whole searches with
every node checked against brute force, and the search with and without checks against
each other on a real contact table.
"""

import numpy as np
import pytest
from bank import random_table

import milpgrasp
from milpgrasp.problem import SelectionProblem
from milpgrasp.solvers import solve
from milpgrasp.solvers.dsearch import LevelSearch, Tables, direction_search
from milpgrasp.solvers.dsearch.codes import EXCLUDED, EXHAUSTED, FOUND, FREE, SELECTED
from milpgrasp.solvers.dsearch.nodelp import NodeLP
from test_dsearch import _random_fixings, _best_restricted, _check_optimal, _random_tables


def _run(search, level):
    while True:
        code = search.run(level, 50)
        if code in (EXHAUSTED, FOUND):
            return code


@pytest.mark.parametrize("metric", ["qinf", "q1"])
def test_a_pruned_node_holds_no_set_at_the_level(metric):
    rng = np.random.default_rng(11)
    pruned = kept = 0
    for s in range(60):
        problem = random_table(200 + s, n_directions=30, n_candidates=9, k=4, metric=metric,
                               offset_scale=0.3 * (s % 2), ties=s % 5 == 0)
        tables = Tables(problem.support, problem.offset, problem.k, metric)
        lp = NodeLP(tables, lp_r=1)
        include, exclude, status = _random_fixings(rng, 9, s)
        best = _best_restricted(problem, include, exclude)
        for level in (best - 0.05, best, best + 1e-7, best + 0.05, best + 0.5):
            out, rounded = lp.check(status, level, tables.slack)
            if out:
                pruned += 1
                assert level > best + tables.slack, (s, level, best)
            else:
                kept += 1
            if rounded is not None:  # a set of the node
                assert rounded.size == problem.k and set(include) <= set(rounded)
                assert not set(exclude) & set(rounded)
    assert pruned > 30 and kept > 30  # both verdicts were exercised
    assert lp.checks == 5 and lp.cuts <= 5


@pytest.mark.parametrize("metric", ["qinf", "q1"])
@pytest.mark.parametrize("node_lp", [1, 2, False])
def test_search_with_every_node_checked_matches_brute_force(metric, node_lp):
    for problem in _random_tables(metric, 40, 7000 if metric == "qinf" else 8000):
        best = solve(problem, "brute", directions="grid").grid_margin
        lp_r = node_lp if node_lp is False else min(node_lp, problem.k)
        result = direction_search(problem, workers=1, rel_gap=0.0, node_lp=lp_r)
        _check_optimal(problem, result, best)
        if lp_r is False:
            assert "node LPs" not in result.message


def test_two_processes_with_checks_match_brute_force():
    for problem in _random_tables("qinf", 6, 7100):
        best = solve(problem, "brute", directions="grid").grid_margin
        result = direction_search(problem, workers=2, spawn_delay=0.0, rel_gap=0.0, node_lp=1)
        _check_optimal(problem, result, best)


@pytest.fixture(scope="module")
def contact_table():
    """A frictionless contact table (40 candidates, resolution 2, k = 9) where the checks prune."""
    contacts = milpgrasp.sample_contacts(milpgrasp.load_object("gun"), 40, rng=1)
    return SelectionProblem.from_contacts(contacts, 9, resolution=2)


def test_checks_prune_a_contact_table_and_agree_with_the_plain_search(contact_table):
    p = contact_table
    tables = Tables(p.support, p.offset, p.k, p.metric)
    best = solve(p, "dsearch", directions="grid", workers=1, rel_gap=0.0, node_lp=False).grid_margin
    for level in (best + 1e-6, best * 0.9):
        plain = LevelSearch(tables)
        lp = NodeLP(tables, lp_r=5)
        checked = LevelSearch(tables, lp=lp)
        assert _run(plain, level) == _run(checked, level)
        if level > best:
            assert checked.lp_cuts > 0 and lp.cuts == checked.lp_cuts
            assert checked.nodes < plain.nodes
        else:
            assert tables.margin(np.sort(checked.found)) >= level


def test_past_its_deadline_a_check_solves_nothing_and_keeps_the_node(contact_table):
    """The solve's time limit reaches the checks: one past it returns (kept, no set) without
    an LP (a check took 0.4 s on a 2,000-candidate table, past a 2 s limit), and a search
    whose checks have stopped still settles every node by the kernel."""
    import time

    p = contact_table
    tables = Tables(p.support, p.offset, p.k, p.metric)
    best = solve(p, "dsearch", directions="grid", workers=1, rel_gap=0.0, node_lp=False).grid_margin
    status = np.full(p.n_candidates, FREE, dtype=np.int8)
    lp = NodeLP(tables, lp_r=5)
    assert lp.check(status, 10.0 * best, tables.slack)[0]  # in time: the LP prunes a level far above
    lp.deadline = time.perf_counter() - 1.0
    solves = lp.pool.solves
    assert lp.check(status, 10.0 * best, tables.slack) == (False, None)
    assert lp.pool.solves == solves and lp.checks == 1
    late = LevelSearch(tables, lp=lp)
    plain = LevelSearch(tables)
    assert _run(late, best + 1e-6) == _run(plain, best + 1e-6) == EXHAUSTED
    assert late.nodes == plain.nodes and late.lp_cuts == 0


def test_a_grown_table_joins_the_lp():
    # two candidates; the first table says {0} reaches 1, a row added later says it does not
    support = np.array([[1.0, 0.5], [1.0, 0.5]])
    problem = SelectionProblem.from_table(support, 1)
    tables = Tables(problem.support, problem.offset, 1, "qinf")
    lp = NodeLP(tables, lp_r=1)
    status = np.array([FREE, EXCLUDED], dtype=np.int8)
    assert not lp.check(status, 0.9, tables.slack)[0]
    grown = tables.grow(np.array([[0.0, 0.5]]), np.array([0.0]))
    lp.retable(grown)
    assert lp.check(status, 0.9, grown.slack)[0]
    with pytest.raises(ValueError, match="only grow"):
        lp.retable(tables)


def test_tuning_raises_the_level_where_checks_cost_more_than_they_save():
    tables = Tables(random_table(3, k=4).support, np.zeros(40), 4, "qinf")
    lp = NodeLP(tables)
    assert lp.lp_r == 1 and not lp.fixed
    lp.kernel_time(1000, 0.01)  # 10 us a node (no call overhead measured)
    lp.rcount[:] = [5, 100, 20, 4, 1]
    # level 1: subtrees of 1.05 nodes, 10 us each; a check costs 2 ms: raised
    lp.r_checks[1], lp.r_cuts[1], lp.r_seconds[1] = 20, 10, 0.04
    lp.tune()
    assert lp.lp_r == 2
    # level 2: 6.25-node subtrees, still below the cost: raised again
    lp.r_checks[2], lp.r_cuts[2], lp.r_seconds[2] = 20, 20, 0.04
    lp.tune()
    assert lp.lp_r == 3
    # level 3: too few checks to judge yet
    lp.r_checks[3], lp.r_cuts[3], lp.r_seconds[3] = 5, 5, 1e-5
    lp.tune()
    assert lp.lp_r == 3
    # cheap checks that cut: kept
    lp.r_checks[3] = 20
    lp.tune()
    assert lp.lp_r == 3
    # costly checks that prune every node of their level (no subtree to measure): kept
    lp.r_cuts[3], lp.r_seconds[3], lp.rcount[3] = 20, 1.0, 0
    lp.tune()
    assert lp.lp_r == 3
    fixed = NodeLP(tables, lp_r=2)
    fixed.r_checks[2], fixed.r_seconds[2] = 100, 10.0
    fixed.tune()
    assert fixed.lp_r == 2


@pytest.mark.parametrize(
    "value, error, match",
    [(0, ValueError, ">= 1"), (4, ValueError, "<= 3"), (1.5, TypeError, "integer"), ("yes", TypeError, "integer")],
)
def test_node_lp_validation(value, error, match):
    with pytest.raises(error, match=f"`node_lp`.*{match}"):
        direction_search(random_table(1, k=3), node_lp=value)


def test_state_codes_match_bnb():
    # NodeLP orders a node's free candidates with bnb's lp_order, on the dsearch status array
    from milpgrasp.solvers.bnb.node import BAD, GOOD
    from milpgrasp.solvers.bnb.node import FREE as BNB_FREE

    assert (FREE, SELECTED, EXCLUDED) == (BNB_FREE, GOOD, BAD)
