"""The open frontier a stopped direction search hands back (milpgrasp.solvers.dsearch.frontier),
checked against brute force: its nodes are disjoint, bound their sets, and hold every set the
search has not ruled out, as read off the stack and after the short search of each node
(settle); searching them finishes the proof."""

import itertools

import numpy as np
import pytest

from milpgrasp.problem import SelectionProblem
from milpgrasp.report import table_results
from milpgrasp.result import Status
from milpgrasp.solvers import solve
from milpgrasp.solvers.dsearch import DsearchOptions, LevelSearch, Tables, loader, search_frontier
from milpgrasp.solvers.dsearch.codes import BUDGET, EXHAUSTED, FOUND
from milpgrasp.solvers.dsearch.frontier import frontier, settle


@pytest.fixture(scope="module", autouse=True)
def kernels():
    loader.start()
    assert loader.wait(lambda: False)


def _random(rng, trial):
    m, n, k = int(rng.integers(3, 12)), int(rng.integers(5, 11)), int(rng.integers(1, 5))
    rows = rng.standard_normal((m, n))
    if trial % 2:
        rows = np.maximum(rows, 0.0)  # disjoint supports: antipodal pairs for the Q∞ search
    return rows, 0.1 * rng.standard_normal(m), k, "q1" if trial % 3 == 0 else "qinf"


def _in(s, include, exclude):
    return set(include.tolist()) <= s and not set(exclude.tolist()) & s


def test_the_frontier_covers_what_the_search_has_not_ruled_out():
    rng = np.random.default_rng(0)
    checked = 0
    for trial in range(120):
        rows, offset, k, metric = _random(rng, trial)
        tables = Tables(rows, offset, k, metric)
        n = rows.shape[1]
        margins = {s: tables.margin(list(s)) for s in itertools.combinations(range(n), k)}
        level = float(np.quantile(list(margins.values()), rng.uniform(0.5, 0.99)))
        include = rng.choice(n, size=int(rng.integers(0, 2)), replace=False)
        exclude = np.setdiff1d(rng.choice(n, size=int(rng.integers(0, 3)), replace=False), include)
        search = LevelSearch(tables, include, exclude)
        code = BUDGET
        for _ in range(int(rng.integers(1, 6))):
            code = search.run(level, int(rng.integers(1, 4)))
            if code != BUDGET:
                break
        if code == EXHAUSTED:
            assert frontier(search) == []
            continue
        nodes = frontier(search)
        found = set(search.found.tolist()) if code == FOUND else None
        settled, _ = settle(tables, nodes, level, budget=int(rng.integers(1, 8)))
        checked += 1
        for s, margin in margins.items():
            s = set(s)
            if not _in(s, include, exclude):
                continue
            for front in (nodes, settled):  # as read off the stack, and after a short search of each node
                holding = [b for inc, exc, b in front if _in(s, inc, exc)]
                assert len(holding) <= 1  # disjoint
                if holding:
                    assert margin <= holding[0] + 1e-12  # each node's bound bounds its sets
                elif s != found:
                    assert margin < level  # outside the frontier: ruled out at the level
    assert checked >= 60  # most trials stopped before the end


@pytest.mark.parametrize("metric", ["qinf", "q1"])
def test_searching_the_handed_back_frontier_finishes_the_proof(metric):
    """A search stopped by its node limit, then its frontier nodes (after two node evaluations
    each) searched as sub-problems of their own, again stopped and handed back, to the end: the best of the parts is the brute
    force optimum, and the explored parts' bounds with the closed nodes' bound it."""
    rng = np.random.default_rng(3)
    problem = SelectionProblem.from_table(rng.standard_normal((30, 14)), 4, metric=metric,
                                          offset=0.2 * rng.standard_normal(30))
    truth = solve(problem, "brute")
    open_nodes = [(np.zeros(0, dtype=np.int64), np.arange(14))]
    best, bound, handed = -np.inf, -np.inf, 0
    with table_results():
        while open_nodes:
            inside, cols = open_nodes.pop()
            k_left = problem.k - inside.size
            if k_left == 0 or cols.size == k_left:
                best = max(best, problem.margin(np.concatenate([inside, cols[:k_left]])))
                continue
            if cols.size < k_left:
                continue
            fixed = problem.support[:, inside]
            offset = problem.offset - fixed.sum(axis=1) if metric == "qinf" else problem.offset
            support = problem.support[:, cols]
            if metric == "q1" and inside.size:
                support = np.maximum(support, fixed.max(axis=1)[:, None])
            sub = SelectionProblem.from_table(support, k_left, metric=metric, offset=offset)
            res, _, front = search_frontier(sub, DsearchOptions(workers=1, node_limit=3, node_lp=False),
                                             settle_nodes=2)
            best = max(best, problem.margin(np.concatenate([inside, cols[res.selected]])))
            if front is None:
                assert res.status is Status.OPTIMAL
                bound = max(bound, res.bound)
                continue
            handed += 1
            explored, nodes, _ = front
            bound = max(bound, explored)
            for inc, exc, _ in nodes:
                open_nodes.append((np.sort(np.concatenate([inside, cols[inc]])),
                                   np.setdiff1d(cols, np.union1d(cols[inc], cols[exc]))))
    assert handed >= 3
    assert best == pytest.approx(truth.margin, abs=1e-12)
    assert truth.margin - 1e-12 <= max(bound, best) <= truth.margin + 1e-4 * max(1.0, abs(truth.margin))
