"""Selection with friction, on the grid and on the true metric, against brute force.

The independent references: enumeration of every k-subset of a few candidates, each set's
true margin bracketed by the oracle (exact for pyramids and planar cones), and a dense
random sample of directions, whose smallest exact value is an upper bound on any set's true
margin (no certified lower end may lie above it).
"""

import itertools

import numpy as np
import pytest

import milpgrasp as mg
from milpgrasp.oracle import true_quality
from milpgrasp.result import Status, relative_gap

REL_GAP = 1e-4  # the exact methods' default
# spatial cones: a proof within REL_GAP asks the oracle for brackets of REL_GAP / 2; the tests
# ask a coarser gap of the exact methods there, to stay fast (the logic is the same)
CONE_GAP = 1e-3


def _planar(friction, k=3, n=10):
    obj = mg.planar_object([[0, 0], [3, 0], [4, 1.5], [3, 3.2], [0.5, 2.8], [-0.8, 1.2]])
    contacts = mg.sample_contacts(obj, n, scheme="surface", rng=0)
    return mg.SelectionProblem.from_contacts(contacts, k, friction=friction, resolution=2)


def _spatial(friction, k=3, n=7):
    return mg.problem_from_model("gun", k=k, n_candidates=n, friction=friction, resolution=2, seed=1)


CASES = {
    "planar-coulomb": lambda: _planar(mg.Coulomb(0.3)),
    "planar-pyramid": lambda: _planar(mg.PyramidFriction(0.3, 4)),
    "spatial-coulomb": lambda: _spatial(mg.Coulomb(0.5)),
    "spatial-pyramid": lambda: _spatial(mg.PyramidFriction(0.5, 4)),
    "spatial-soft": lambda: _spatial(mg.SoftFinger(0.5, 0.1)),
}
_CACHE = {}


def _reference(name):
    """(problem, brackets of the k-subsets that could be optimal, the true optimum's bracket, grid optimum).

    Subsets in decreasing grid margin (an upper bound on the true margin) are bracketed until
    the grid margin is at most the best certified lower end: the rest cannot be optimal.
    """
    if name not in _CACHE:
        problem = CASES[name]()
        subsets = sorted(itertools.combinations(range(problem.n_candidates), problem.k), key=problem.margin,
                         reverse=True)
        grid = problem.margin(subsets[0])
        evaluated, brackets = [], []
        for s in subsets:
            if brackets and problem.margin(s) <= max(b[0] for b in brackets):
                rest = problem.margin(s)  # every later subset is below it, on the grid and in truth
                break
            t = true_quality(problem, s)
            evaluated.append(s)
            brackets.append((t.lower, t.upper))
        else:
            rest = -np.inf
        brackets = np.array(brackets)
        optimum = (brackets[:, 0].max(), max(brackets[:, 1].max(), rest))
        _CACHE[name] = (problem, evaluated, brackets, optimum, grid)
    return _CACHE[name]


def _sampled_upper(problem, selected, n=20_000, seed=0):
    """The smallest exact value of the set over dense random directions (and the grid's)."""
    geo = problem.geometry
    rng = np.random.default_rng(seed)
    dirs = rng.standard_normal((n, geo.dim))
    dirs = np.vstack([dirs / np.linalg.norm(dirs, axis=1, keepdims=True), geo.directions])
    phi = geo.friction.support(geo.bases[np.asarray(selected)], dirs).sum(axis=1) - dirs @ geo.center
    return float(phi.min())


EXACT = ["brute", "milp", "bnb", "dsearch"]
# every exact method on the fast cases; the spatial cones (an oracle call is ~1 s) split them
PAIRS = [(name, method) for name in CASES for method in EXACT
         if (name, method) not in {("spatial-coulomb", "milp"), ("spatial-soft", "brute"), ("spatial-soft", "dsearch")}]


@pytest.mark.parametrize("name, method", PAIRS)
def test_exact_methods_prove_the_grid_optimum_with_friction(name, method):
    problem, _, _, _, grid = _reference(name)
    res = mg.solve(problem, method, directions="grid", **({} if method == "brute" else {"time_limit": 60}))
    assert res.objective == "grid" and res.status is Status.OPTIMAL, res.message
    assert res.grid_margin >= grid - REL_GAP * abs(grid) - 1e-9 and res.bound >= grid - 1e-9


@pytest.mark.parametrize("name, method", PAIRS)
def test_exact_methods_prove_the_true_friction_optimum(name, method):
    problem, _, _, (best_lower, best_upper), _ = _reference(name)
    gap = CONE_GAP if name in ("spatial-coulomb", "spatial-soft") else REL_GAP
    options = {} if method == "brute" else {"rel_gap": gap, "time_limit": 60}  # brute: gap 1e-4
    res = mg.solve(problem, method, **options)
    assert res.objective == "true"  # the default for every friction model
    assert res.status is Status.OPTIMAL, res.message
    # the bound is a proof for the true metric; the certified lower end is within the gap of it
    assert res.bound >= best_lower - 1e-9
    assert res.bound - res.margin <= gap * abs(res.bound) + 1e-9
    assert res.gap == pytest.approx(relative_gap(res.margin, res.bound))
    # so the set is optimal within the gap, and its certified value is a true lower bound
    assert res.margin >= best_lower - gap * abs(best_lower) - 1e-9
    assert res.margin <= best_upper + 1e-9
    assert res.margin <= _sampled_upper(problem, res.selected) + 1e-9
    assert res.margin <= res.margin_upper <= res.grid_margin + 1e-9


@pytest.mark.parametrize("name", list(CASES))
def test_the_default_heuristic_optimises_the_true_metric_with_friction(name):
    problem, _, _, (_, best_upper), _ = _reference(name)
    res = mg.solve(problem)
    assert res.objective == "true" and res.status is Status.HEURISTIC and res.bound is None
    assert res.margin <= best_upper + 1e-9
    assert res.margin <= _sampled_upper(problem, res.selected) + 1e-9
    # its bracket is the one the loop asks of the oracle (1e-3 of the value), or exact
    assert res.margin_upper - res.margin <= 1e-3 * abs(res.margin_upper) + 1e-9


def test_no_certified_lower_end_lies_above_a_dense_sample():
    for name in CASES:
        problem, subsets, brackets, _, _ = _reference(name)
        for s, (lower, _) in zip(subsets, brackets):
            assert lower <= _sampled_upper(problem, s, n=5_000) + 1e-9, (name, s)


def test_a_bracket_too_wide_for_the_gap_is_not_optimal():
    # a gap far below what the oracle brackets: optimal only within the table/oracle agreement
    # tolerance (TOL.bound, absolute), otherwise not optimal and the message says why
    from milpgrasp.tolerances import TOL

    problem = _reference("spatial-coulomb")[0]
    res = mg.solve(problem, "bnb", rel_gap=1e-12, abs_gap=0.0, time_limit=3)
    slack = TOL.bound * max(1.0, abs(res.margin_upper))
    if res.status is Status.OPTIMAL:
        assert res.bound - res.margin <= 1e-12 * abs(res.bound) + slack
    else:
        assert res.bound - res.margin > 1e-12 * abs(res.bound) + slack or res.status is Status.TIME_LIMIT
        assert "too wide to certify" in res.message or res.status is Status.TIME_LIMIT, res.message
