"""The baselines: plain greedy, random and uniform (farthest-point) selection."""

from types import SimpleNamespace

import numpy as np
import pytest

from bank import bank, brute_optimum
from milpgrasp import SelectionProblem, Status, solve

BANK = bank()
IDS = [name for name, _ in BANK]
PROBLEMS = [p for _, p in BANK]
METHODS = ["greedy", "random", "uniform"]


OPT = {id(p): brute_optimum(p) for p in PROBLEMS}


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("problem", PROBLEMS, ids=IDS)
def test_valid_and_below_brute_force(problem, method):
    opts = {"rng": 0} if method == "random" else {}
    res = solve(problem, method, **opts)
    assert len(res.selected) == problem.k
    assert np.all(np.diff(res.selected) > 0)
    assert res.margin == problem.margin(res.selected)
    assert res.status is Status.HEURISTIC and res.bound is None and res.method == method
    assert res.margin <= OPT[id(problem)] + 1e-12
    assert res.history and res.history[-1][1] == pytest.approx(res.margin, abs=1e-12)


def naive_greedy(problem):
    """Greedy on min_j f_j written with problem.values only (ties: sum, then index)."""
    chosen = []
    for _ in range(problem.k):
        best_key, best_i = None, None
        for i in range(problem.n_candidates):
            if i in chosen:
                continue
            vals = problem.values(chosen + [i])
            key = (vals.min(), vals.sum())
            if best_key is None or key[0] > best_key[0] + 1e-12 or (
                abs(key[0] - best_key[0]) <= 1e-12 and key[1] > best_key[1] + 1e-12
            ):
                best_key, best_i = key, i
        chosen.append(best_i)
    return sorted(chosen)


@pytest.mark.parametrize("problem", PROBLEMS, ids=IDS)
def test_greedy_matches_a_naive_transcription(problem):
    res = solve(problem, "greedy")
    assert res.margin == pytest.approx(problem.margin(naive_greedy(problem)), abs=1e-9)


def naive_farthest(points, k):
    d0 = [np.linalg.norm(p - points.mean(axis=0)) for p in points]
    chosen = [int(np.argmax(d0))]
    while len(chosen) < k:
        best, best_i = -1.0, None
        for i in range(len(points)):
            if i in chosen:
                continue
            d = min(np.linalg.norm(points[i] - points[j]) for j in chosen)
            if d > best:
                best, best_i = d, i
        chosen.append(best_i)
    return sorted(chosen)


@pytest.mark.parametrize("problem", PROBLEMS[:6], ids=IDS[:6])
def test_uniform_is_farthest_point_on_the_table_columns(problem):
    res = solve(problem, "uniform")
    assert res.selected.tolist() == naive_farthest(problem.support.T, problem.k)
    assert "table columns" in res.message


def test_uniform_uses_geometry_wrenches_when_present():
    rng = np.random.default_rng(4)
    wrenches = rng.normal(size=(9, 6))
    table = np.maximum(rng.normal(size=(20, 6)) @ wrenches.T, 0.0)
    p = SelectionProblem(table, 4, geometry=SimpleNamespace(wrenches=wrenches))
    res = solve(p, "uniform")
    assert res.selected.tolist() == naive_farthest(wrenches, 4)
    assert "normalised wrenches" in res.message
    # a geometry whose wrenches do not match the candidates falls back to the columns
    q = SelectionProblem(table, 4, geometry=SimpleNamespace(wrenches=wrenches[:5]))
    assert solve(q, "uniform").selected.tolist() == naive_farthest(table.T, 4)


def test_random_seeded_and_monotone_in_samples():
    p = BANK[1][1]
    a = solve(p, "random", rng=7, n_samples=50)
    b = solve(p, "random", rng=7, n_samples=50)
    assert a.selected.tolist() == b.selected.tolist()
    gen = np.random.default_rng(7)
    c = solve(p, "random", rng=gen, n_samples=50)
    assert c.selected.tolist() == a.selected.tolist()
    # samples are drawn in chunks of 64 from one stream: 128 samples contain the first 64
    m64 = solve(p, "random", rng=3, n_samples=64).margin
    m128 = solve(p, "random", rng=3, n_samples=128).margin
    assert m128 >= m64
    # many samples on a tiny problem find the optimum (missing it has probability ~e^-40)
    small = SelectionProblem.from_table(p.support[:, :10], 2)
    assert solve(small, "random", rng=0, n_samples=2000).margin == brute_optimum(small)
    vals = [h[1] for h in solve(p, "random", rng=1, n_samples=500).history]
    assert all(y > x for x, y in zip(vals, vals[1:]))


def test_random_q1_matches_direct_evaluation():
    p = [q for name, q in BANK if name.startswith("offset-q1")][0]
    res = solve(p, "random", rng=2, n_samples=300)
    assert res.margin == p.margin(res.selected)
    assert res.margin <= OPT[id(p)] + 1e-12


def test_bad_options():
    p = BANK[0][1]
    with pytest.raises(ValueError, match="`n_samples` must be >= 1"):
        solve(p, "random", n_samples=0)
    with pytest.raises(TypeError, match="`rng` must be None, an integer seed or a numpy Generator"):
        solve(p, "random", rng="seed")
    with pytest.raises(ValueError, match="`rng` must be a non-negative seed"):
        solve(p, "random", rng=-1)
    with pytest.raises(ValueError, match="unknown option"):
        solve(p, "greedy", n_iter=3)
    from milpgrasp.solvers.heuristics import greedy, uniform_selection

    with pytest.raises(TypeError, match="`problem` must be a SelectionProblem"):
        greedy(np.ones((2, 2)))
    with pytest.raises(TypeError, match="`problem` must be a SelectionProblem"):
        uniform_selection(None)


def test_greedy_is_worse_than_saturate_on_flat_minima():
    # the textbook failure of plain greedy for max-min: every single candidate leaves
    # some row at 0, so the first pick is decided by the tie-break (sums 2, 2, 2, 1.8:
    # candidate 0), then {0, 3} (min 0.6) beats every other pair (min 0) and the set
    # ends at 0.6, while {0, 1, 2} reaches 1 (worked by hand)
    support = np.array([[1.0, 0.0, 0.0, 0.6], [0.0, 1.0, 0.0, 0.6], [0.0, 0.0, 1.0, 0.6], [1.0, 1.0, 1.0, 0.0]])
    p = SelectionProblem.from_table(support, 3)
    g = solve(p, "greedy")
    assert g.selected.tolist()[:1] == [0] and 3 in g.selected.tolist()
    assert g.margin == pytest.approx(0.6)
    assert solve(p, "saturate").margin == brute_optimum(p) == 1.0
