"""Conflicts (pairs that may not both be selected): every method against brute force over the feasible sets."""

import itertools
import math
import signal
import threading

import numpy as np
import pytest

from bank import random_table, tol
from milpgrasp.problem import SelectionProblem
from milpgrasp.result import Status
from milpgrasp.solvers import EXACT_METHODS, HEURISTIC_METHODS, method_info, solve
from milpgrasp.solvers.conflicts import solve_with_conflicts

# exact answers: zero relative gap, an absolute gap below the agreement tolerance
EXACT = {"rel_gap": 0.0, "abs_gap": 1e-9}
OPTIONS = {"milp": EXACT, "cvxpy": EXACT, "pyomo": EXACT, "bnb": {"rel_gap": 0.0, "race": None},
           "dsearch": {"rel_gap": 0.0, "workers": 1}, "cover": {}, "brute": {}}
AGREE = 1e-7


def random_conflicts(rng, n, density):
    pairs = [(i, j) for i, j in itertools.combinations(range(n), 2) if rng.random() < density]
    return np.array(pairs, dtype=np.int64).reshape(-1, 2)


def conflict_instance(seed, metric="qinf"):
    """A random wrench-like table with a random conflict set that leaves some k-set feasible."""
    rng = np.random.default_rng(1000 + seed)
    n = int(rng.integers(7, 11))
    k = int(rng.integers(2, 5))
    table = random_table(seed, n_directions=30, n_candidates=n, k=k, metric=metric,
                         offset_scale=0.3 if seed % 3 == 0 else 0.0)
    # a little positive noise: without it many small sets tie at margin 0
    base = SelectionProblem.from_table(table.support + 0.1 * rng.random(table.support.shape), k, metric=metric,
                                       offset=table.offset)
    free_best = feasible_optimum(base)[1]
    while True:
        pairs = random_conflicts(rng, n, float(rng.uniform(0.1, 0.45)))
        if seed % 4 != 3:  # make the conflicts bind: forbid a pair of the unconstrained optimum
            pairs = np.vstack([pairs, [free_best[:2]]])
        problem = base.with_conflicts(pairs)
        if feasible_optimum(problem)[1] is not None:
            return problem


def feasible_optimum(problem):
    """The best margin over the conflict-free k-sets, by plain enumeration (no solver code)."""
    bad = {tuple(p) for p in problem.conflicts.tolist()}
    best, best_set = -math.inf, None
    for sel in itertools.combinations(range(problem.n_candidates), problem.k):
        if any((a, b) in bad for a, b in itertools.combinations(sel, 2)):
            continue
        m = problem.margin(list(sel))
        if m > best:
            best, best_set = m, sel
    return best, best_set


INSTANCES = [(f"{metric}-{seed}", conflict_instance(seed, metric)) for metric in ("qinf", "q1") for seed in range(8)]
IDS = [name for name, _ in INSTANCES]


@pytest.fixture(scope="module")
def optima():
    return {name: feasible_optimum(p)[0] for name, p in INSTANCES}


def test_the_instances_have_binding_conflicts(optima):
    # the conflicts must matter: on most instances the unconstrained optimum is infeasible
    binding = 0
    for name, p in INSTANCES:
        free = p.with_conflicts(None)
        best = max(free.margin(list(s)) for s in itertools.combinations(range(p.n_candidates), p.k))
        binding += best > optima[name] + tol(best)
    assert binding >= len(INSTANCES) // 2


@pytest.mark.parametrize("method", ["brute", "bnb", "dsearch", "milp", "cover", "cvxpy", "pyomo"])
@pytest.mark.parametrize("name,problem", INSTANCES, ids=IDS)
def test_exact_methods_equal_brute_force_over_feasible_sets(method, name, problem, optima):
    if problem.metric not in method_info(method).metrics:
        pytest.skip(f"{method} does not solve {problem.metric}")
    if method in ("cvxpy", "pyomo"):
        pytest.importorskip(method if method == "cvxpy" else "pyomo")
    res = solve(problem, method, **OPTIONS[method])
    best = optima[name]
    assert problem.feasible(res.selected), (method, res.selected)
    assert res.status is Status.OPTIMAL, res.message
    assert res.margin == pytest.approx(best, abs=AGREE * max(1.0, abs(best)))
    assert res.bound >= best - AGREE * max(1.0, abs(best))


@pytest.mark.parametrize("method", HEURISTIC_METHODS)
@pytest.mark.parametrize("name,problem", INSTANCES, ids=IDS)
def test_heuristics_return_feasible_sets(method, name, problem, optima):
    res = solve(problem, method, **({"rng": 0} if method == "random" else {}))
    assert problem.feasible(res.selected), (method, res.selected, res.message)
    assert res.margin <= optima[name] + tol(optima[name])
    polished = solve(problem, method, polish=True, **({"rng": 0} if method == "random" else {})) \
        if method != "saturate+polish" else res
    assert problem.feasible(polished.selected)
    assert polished.margin >= res.margin - tol(res.margin)


def test_saturate_polish_is_usually_optimal(optima):
    hits = sum(solve(p, "saturate+polish").margin >= optima[name] - tol(optima[name]) for name, p in INSTANCES)
    assert hits >= len(INSTANCES) // 2


def test_the_wrapper_registry_flags():
    assert not method_info("bnb").conflicts and not method_info("dsearch").conflicts
    for name in HEURISTIC_METHODS + ("milp", "cover", "cvxpy", "pyomo", "brute"):
        assert method_info(name).conflicts, name
    assert set(EXACT_METHODS) >= {"bnb", "dsearch"}


def test_wrapper_bounds_are_valid_when_stopped(optima):
    from milpgrasp.solvers.bnb import branch_and_bound

    for name, p in INSTANCES[:6]:
        res = solve_with_conflicts(p, branch_and_bound, {"node_limit": 1, "race": None}, method="bnb")
        assert p.feasible(res.selected)
        assert res.bound >= optima[name] - tol(optima[name])
        assert res.status in (Status.OPTIMAL, Status.NODE_LIMIT)
        early = solve_with_conflicts(p, branch_and_bound, {"time_limit": 0.0, "race": None}, method="bnb")
        assert p.feasible(early.selected)
        assert early.bound >= optima[name] - tol(optima[name])


def test_wrapper_interrupted_returns_a_feasible_set_and_a_valid_bound():
    from milpgrasp.solvers.brute import brute_force

    name, p = INSTANCES[1]
    best = feasible_optimum(p)[0]
    calls = []

    def pressing(sub, **options):
        calls.append(1)
        if len(calls) == 1:
            signal.raise_signal(signal.SIGINT)  # Ctrl-C while the first sub-problem is solved
        return brute_force(sub, **options)

    if threading.current_thread() is not threading.main_thread():
        pytest.skip("signals reach the main thread only")
    res = solve_with_conflicts(p, pressing, {}, method="brute")
    assert p.feasible(res.selected)
    assert res.bound >= best - tol(best)
    assert res.status in (Status.INTERRUPTED, Status.OPTIMAL)
    if p.violated_conflicts(brute_force(p.with_conflicts(None)).selected).shape[0]:
        assert res.status is Status.INTERRUPTED and len(calls) == 1


def test_wrapper_with_brute_matches_enumeration(optima):
    from milpgrasp.solvers.brute import brute_force

    for name, p in INSTANCES:
        res = solve_with_conflicts(p, lambda sub, **o: brute_force(sub.with_conflicts(None), **o), {},
                                   method="brute")
        assert res.status is Status.OPTIMAL
        assert res.margin == pytest.approx(optima[name], abs=tol(optima[name]))


def test_conflicts_carry_through_rebuilds():
    p = INSTANCES[0][1]
    assert np.array_equal(p.with_k(2).conflicts, p.conflicts)
    assert "n_conflicts" in repr(p)
    q = SelectionProblem.from_table(p.support, p.k, metric=p.metric, offset=p.offset, conflicts=p.conflicts)
    assert np.array_equal(q.conflicts, p.conflicts)
    from milpgrasp.solvers import _highs

    big = SelectionProblem.from_table(p.support * 1e6, p.k, conflicts=p.conflicts)
    work, factor = _highs.scaled_for_highs(big)
    assert factor != 1.0 and np.array_equal(work.conflicts, big.conflicts)


def test_conflicts_are_kept_by_the_true_metric_loop():
    import milpgrasp as mg

    obj = mg.planar_object([[0, 0], [3, 0], [4, 1.5], [3, 3.2], [0.5, 2.8], [-0.8, 1.2]])
    contacts = mg.sample_contacts(obj, 9, scheme="surface", rng=0)
    base = mg.SelectionProblem.from_contacts(contacts, 4, resolution=2)
    free = solve(base, "brute", directions="true").selected
    p = base.with_conflicts([[free[0], free[1]], [free[2], free[3]], [0, 5]])
    grown = p.with_directions(np.eye(3)[:2])
    assert np.array_equal(grown.conflicts, p.conflicts)
    margins = {}
    for method in ("brute", "milp", "dsearch", "bnb", "saturate+polish"):
        res = solve(p, method, directions="true")
        assert p.feasible(res.selected), method
        margins[method] = res.margin
        if method_info(method).exact:
            assert res.status is Status.OPTIMAL, (method, res.message)
    best = margins["brute"]
    for method in ("milp", "dsearch", "bnb"):
        assert margins[method] == pytest.approx(best, abs=1e-6 * max(1.0, abs(best))), margins
    assert margins["saturate+polish"] <= best + 1e-6 * max(1.0, abs(best))


def test_conflict_validation():
    table = np.eye(3)
    with pytest.raises(ValueError, match=r"`conflicts` must be an \(m, 2\) array"):
        SelectionProblem.from_table(table, 2, conflicts=[0, 1, 2])
    with pytest.raises(ValueError, match=r"`conflicts` indices must lie in \[0, 2\]"):
        SelectionProblem.from_table(table, 2, conflicts=[[0, 3]])
    with pytest.raises(ValueError, match=r"`conflicts` indices must lie"):
        SelectionProblem.from_table(table, 2, conflicts=[[-1, 0]])
    with pytest.raises(ValueError, match="two distinct candidates"):
        SelectionProblem.from_table(table, 2, conflicts=[[1, 1]])
    with pytest.raises(ValueError, match="integer candidate indices"):
        SelectionProblem.from_table(table, 2, conflicts=[[0.5, 1]])
    p = SelectionProblem.from_table(table, 2, conflicts=[[2, 0], [0, 2], [1, 0]])
    assert p.conflicts.tolist() == [[0, 1], [0, 2]]
    assert not p.conflicts.flags.writeable
    assert SelectionProblem.from_table(table, 2, conflicts=np.zeros((0, 2))).has_conflicts is False
    with pytest.raises(ValueError, match=r"violates the problem's `conflicts`: it holds both candidates of \(0, 1\)"):
        p.check_selection([1, 0])
    assert p.feasible([1, 2]) and not p.feasible([0, 2]) and not p.feasible([1]) and not p.feasible([1, 1])
    assert p.values([0, 1]).tolist() == [1.0, 1.0, 0.0]  # evaluation does not check conflicts
    assert p.violated_conflicts([0, 1, 2]).tolist() == [[0, 1], [0, 2]]
    assert p.conflict_neighbors(0).tolist() == [1, 2] and p.conflict_neighbors(1).tolist() == [0]


def test_infeasible_problems_are_refused_before_solving():
    # a triangle of conflicts: no two of the three candidates may be chosen together
    p = SelectionProblem.from_table(np.eye(3), 2, conflicts=[[0, 1], [1, 2], [0, 2]])
    assert p.find_feasible_set() is None
    for method in ("saturate", "greedy", "random", "uniform", "brute", "milp", "bnb", "dsearch"):
        with pytest.raises(ValueError, match="no set of k=2 of the 3 candidates avoids the 3 `conflicts`"):
            solve(p, method)
    from milpgrasp.solvers.brute import brute_force
    from milpgrasp.solvers.saturate import saturate

    with pytest.raises(ValueError, match="avoids the 3 `conflicts`"):
        brute_force(p)
    with pytest.raises(ValueError, match="avoids the 3 `conflicts`"):
        saturate(p)


def test_feasibility_search_is_exact():
    # against enumeration on random graphs, including tight ones where greedy fails
    rng = np.random.default_rng(7)
    for trial in range(300):
        n = int(rng.integers(3, 11))
        k = int(rng.integers(1, n + 1))
        p = SelectionProblem.from_table(np.ones((1, n)), k, conflicts=random_conflicts(rng, n, rng.uniform(0, 0.8)))
        exists = any(p.feasible(list(s)) for s in itertools.combinations(range(n), k))
        found = p.find_feasible_set()
        assert (found is not None) == exists, (n, k, p.conflicts.tolist())
        if found is not None:
            assert p.feasible(found)
        inc, exc = [0], [n - 1] if n > 1 else []
        exists = any(p.feasible(list(s)) and 0 in s and not set(exc) & set(s)
                     for s in itertools.combinations(range(n), k))
        found = p.find_feasible_set(include=inc, exclude=exc)
        assert (found is not None) == exists
        if found is not None:
            assert p.feasible(found) and 0 in found
    # a path 0-1-2-3 and a 5-clique joined to 1 and 2: {0, 3, one of the clique} is the
    # only kind of conflict-free 3-set; a 4-set does not exist
    pairs = [(0, 1), (1, 2), (2, 3)]
    clique = list(range(4, 9))
    pairs += list(itertools.combinations(clique, 2)) + [(c, 1) for c in clique] + [(c, 2) for c in clique]
    p = SelectionProblem.from_table(np.ones((1, 9)), 3, conflicts=pairs)
    found = p.find_feasible_set()
    assert found is not None and p.feasible(found) and {0, 3} <= set(found.tolist())
    assert p.with_k(4).find_feasible_set() is None


def test_largest_columns_is_conflict_free():
    p = SelectionProblem.from_table(np.array([[3.0, 2.0, 1.0, 0.5]]), 2, conflicts=[[0, 1]])
    assert p.largest_columns().tolist() == [0, 2]


def test_saturate_relaxed_and_saturate_indices_avoid_conflicts():
    from milpgrasp.solvers.saturate import saturate_indices
    from milpgrasp.solvers.saturate_relaxed import saturate_relaxed

    for name, p in INSTANCES:
        out = saturate_relaxed(p)
        assert p.violated_conflicts(out.selected).shape[0] == 0, name
        for include in ([0], [1]):
            found = p.find_feasible_set(include=include)
            if found is None:
                with pytest.raises(ValueError, match="no conflict-free set"):
                    saturate_indices(p, include=include)
                continue
            sel = saturate_indices(p, include=include, polish=True)
            assert p.feasible(sel) and include[0] in sel, name
