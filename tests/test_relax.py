"""The relaxation kit under both exact searches (milpgrasp.solvers.relax): the one node-LP
loop and the root bound, against scipy's LP and brute force."""

import numpy as np
import pytest
from scipy.optimize import linprog

from bank import brute_optimum, random_table, tol
from milpgrasp.solvers.relax import BAD, FREE, GOOD, RowPool, root_bound, solve_node

SEEDS = range(6)


def scipy_lp(problem, state=None):
    """The Q∞ LP relaxation of the node `state` (eq. 27 with z fixed), from scratch."""
    h, c, k = problem.support, problem.offset, problem.k
    m, n = h.shape
    state = np.zeros(n, dtype=np.int8) if state is None else state
    bounds = [(1, 1) if s == GOOD else (0, 0) if s == BAD else (0, 1) for s in state] + [(None, None)]
    res = linprog(np.r_[np.zeros(n), -1.0], A_ub=np.hstack([-h, np.ones((m, 1))]), b_ub=-c,
                  A_eq=np.r_[np.ones(n), 0.0][None], b_eq=[k], bounds=bounds, method="highs")
    assert res.status == 0
    return -res.fun


@pytest.mark.parametrize("seed", SEEDS)
def test_the_node_loop_converges_to_the_lp_relaxation(seed):
    problem = random_table(seed, n_directions=60, n_candidates=12, k=4, offset_scale=0.3)
    pool = RowPool.of(problem.support, problem.offset, problem.k, problem.metric, None)
    pool.add(pool.tightest(np.full(12, 4 / 12), 3))
    state = np.full(12, FREE, dtype=np.int8)
    state[[0, 5]] = GOOD, BAD
    run = solve_node(pool, state, problem.k, rows_per_round=2)
    assert run.converged and not run.ended
    assert run.last.bound == pytest.approx(scipy_lp(problem, state), abs=1e-7)
    assert run.last.sol.z[0] == pytest.approx(1.0) and run.last.sol.z[5] == pytest.approx(0.0)


def test_the_caller_ends_the_loop_with_a_valid_bound():
    problem = random_table(3, n_directions=60, n_candidates=12, k=4)
    pool = RowPool.of(problem.support, problem.offset, problem.k, problem.metric, None)
    pool.add(pool.tightest(np.full(12, 4 / 12), 1))
    seen = []
    run = solve_node(pool, np.zeros(12, dtype=np.int8), 4, rows_per_round=1,
                     on_round=lambda rnd: seen.append(rnd) or True)
    assert run.ended and not run.converged and len(seen) == 1 and pool.solves == 1
    assert run.last.bound >= scipy_lp(problem) - 1e-9  # a Lagrangian bound of a partial row set


@pytest.mark.parametrize("metric", ["qinf", "q1"])
@pytest.mark.parametrize("seed", SEEDS)
def test_the_root_bound_is_a_proof_and_no_weaker_than_the_lp(seed, metric):
    problem = random_table(seed, n_directions=40, n_candidates=11, k=4, metric=metric, offset_scale=0.3)
    opt = brute_optimum(problem)
    lp, _ = root_bound(problem.support, problem.offset, problem.k, metric, dichotomies=0)
    strong, _ = root_bound(problem.support, problem.offset, problem.k, metric)
    assert opt - tol(opt) <= strong <= lp + 1e-12
    if metric == "qinf":
        assert lp == pytest.approx(scipy_lp(problem), abs=1e-7)


def test_the_root_bound_stops_when_asked():
    problem = random_table(1, n_directions=60, n_candidates=12, k=4)
    bound, solves = root_bound(problem.support, problem.offset, problem.k, "qinf", stop=lambda: True)
    assert solves == 1 and bound >= brute_optimum(problem) - 1e-9
