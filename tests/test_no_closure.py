"""Exact methods on sets that cannot hold anything: every true margin is 0, proven without a search.

An exact method on the true metric used to search for the whole time limit there (the direction
search on a frictionless k = 5 annulus ran 3.9 million nodes in 60 s, then reported the bound it
had all along). The theorem (:func:`milpgrasp.solvers.no_closure`) is checked here against the
oracle on every set of small instances, and against an instance where it must not apply.
"""

import itertools
import warnings

import numpy as np
import pytest
import trimesh

import milpgrasp as mg
from milpgrasp.instances import problem_from_model
from milpgrasp.solvers import QualityWarning, no_closure, solve


@pytest.fixture(scope="module")
def annulus(tmp_path_factory):
    path = tmp_path_factory.mktemp("mesh") / "annulus.ply"
    trimesh.creation.annulus(r_min=0.5, r_max=1.0, height=0.3, sections=12).export(path)
    return path


def _every_set_is_zero(problem, n_sets=None):
    sets = list(itertools.combinations(range(problem.n_candidates), problem.k))
    rng = np.random.default_rng(0)
    if n_sets is not None and len(sets) > n_sets:
        sets = [sets[i] for i in rng.choice(len(sets), n_sets, replace=False)]
    return max(mg.true_quality(problem, list(s)).upper for s in sets)


@pytest.mark.parametrize("friction, k", [("frictionless", 5), ("coulomb", 2), ("pyramid", 2)])
def test_exact_methods_prove_zero_at_once_where_no_set_can_hold(annulus, friction, k):
    problem = problem_from_model(annulus, k=k, n_candidates=9, friction=friction, resolution=2)
    assert no_closure(problem) is not None
    # the theorem, against the oracle on every set (polytopes exact; cones to 1e-3 of a value 0)
    assert _every_set_is_zero(problem) <= 1e-9
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", QualityWarning)
        for method in ("bnb", "dsearch", "milp"):
            r = solve(problem, method, time_limit=30.0)
            assert r.status is mg.Status.OPTIMAL and r.bound == 0.0 and r.quality == 0.0, method
            assert "every set has true margin 0" in r.message and r.wall_time < 5.0, (method, r.message)
            with pytest.raises(ValueError, match="`time_limit` must be >= 0"):
                solve(problem, method, time_limit=-1.0)  # (checked as the method would)
        # the reference searches (its answer, 0, agrees); a heuristic returns its own set
        assert solve(problem, "brute").margin == pytest.approx(0.0, abs=1e-9)
        h = solve(problem, "saturate")
        assert h.status is mg.Status.HEURISTIC and h.quality == 0.0 and "every set has true margin 0" in h.message
        # the grid objective (the paper's) is still searched
        grid = solve(problem, "bnb", directions="grid")
        assert grid.status is mg.Status.OPTIMAL and "every set has true margin 0" not in grid.message


def test_no_theorem_where_a_set_can_hold_or_an_offset_ranks_them(annulus):
    soft = problem_from_model(annulus, k=2, n_candidates=9, friction="soft", resolution=2)
    assert no_closure(soft) is None  # torsion about the normals: two soft fingers can hold
    assert no_closure(problem_from_model(annulus, k=3, n_candidates=9, friction="coulomb", resolution=2)) is None
    assert no_closure(problem_from_model(annulus, k=7, n_candidates=9, resolution=2)) is None
    heavy = problem_from_model(annulus, k=5, n_candidates=9, gravity=0.3, resolution=2)
    assert no_closure(heavy) is None  # the offset makes every margin negative, and not all equal
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", QualityWarning)
        r = solve(heavy, "bnb")
    assert r.status is mg.Status.OPTIMAL and r.margin < 0.0 and "every set has true margin 0" not in r.message
