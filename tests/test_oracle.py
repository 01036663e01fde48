"""The separation oracle: the true quality over the whole sphere, against independent constructions."""

import itertools
import warnings

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from milpgrasp import SelectionProblem, load_object, planar_object, sample_contacts, solve
from milpgrasp.friction import Coulomb, Frictionless, PyramidFriction, SoftFinger
from milpgrasp.metrics import exact_q1, exact_qinf
from milpgrasp.oracle import (
    OracleLimitWarning,
    TrueQuality,
    direction_rows,
    set_true_quality,
    true_quality,
    worst_directions,
)
from milpgrasp.report import exact_quality

from bank import random_wrench_sets


def _unit(x):
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def _phi(model, bases, center, metric, dirs):
    table = model.support(bases, dirs)
    return (table.sum(axis=1) if metric == "qinf" else table.max(axis=1)) - dirs @ center


def _dense_min(model, bases, center, metric, rng, around=None, n=100_000):
    """Sampled minimum of phi: uniform directions, and (optionally) a cloud around a direction."""
    dim = bases.shape[1]
    dirs = _unit(rng.normal(size=(n, dim)))
    if around is not None:
        dirs = np.vstack([dirs, _unit(around + 0.02 * rng.normal(size=(n, dim)))])
    return float(_phi(model, bases, center, metric, dirs).min())


def _brute_zonotope(gens, center):
    """Min over +-every normal of dim-1 generators (no vectorised expansion: SVD per subset)."""
    dim = gens.shape[1]
    best = np.inf
    for subset in itertools.combinations(range(gens.shape[0]), dim - 1):
        _, s, vt = np.linalg.svd(gens[list(subset)], full_matrices=True)
        if s[-1] <= 1e-12 * s[0]:
            continue
        n = vt[-1]
        for y in (n, -n):
            best = min(best, float(np.maximum(gens @ y, 0.0).sum() - y @ center))
    return best


def _hull_margin(points, center):
    eq = ConvexHull(points).equations
    return float((-(eq[:, :-1] @ center + eq[:, -1])).min())


def _interior_center(verts, metric, shrink=0.4):
    """A point well inside the set: a fraction of each summand's centroid (Q∞) or of the hull's (Q1)."""
    centroids = verts.mean(axis=1) * verts.shape[1] / (verts.shape[1] + 1)  # with the origin
    return shrink * (centroids.sum(axis=0) if metric == "qinf" else centroids.mean(axis=0))


# -- frictionless: brute-force facets and dense sampling ------------------------------------------
@pytest.mark.parametrize("dim, k, method", [(3, 5, None), (3, 9, None), (6, 7, None), (6, 10, None),
                                            (3, 9, "cells"), (6, 8, "cells")])
def test_frictionless_qinf_equals_brute_force_facets(dim, k, method):
    rng = np.random.default_rng(dim * 100 + k)
    for trial in range(3):
        gens = rng.normal(size=(k, dim))
        center = _interior_center(gens[:, None, :], "qinf") if trial < 2 else 0.8 * rng.normal(size=dim)
        t = set_true_quality(gens, "qinf", center=center, method=method)
        assert isinstance(t, TrueQuality) and t.exact, t.message
        brute = _brute_zonotope(gens, center)
        if brute > 1e-9:  # centre inside: the minimum is a facet normal's value
            assert t.margin == pytest.approx(brute, abs=1e-9)
            assert t.quality == pytest.approx(exact_qinf(gens, center=center).value, abs=1e-9)
        else:  # outside: -distance, below every facet hyperplane's value
            assert t.margin <= brute + 1e-9 and t.margin <= 1e-12
        # the reported direction attains the margin, and no sampled direction goes below it
        assert _phi(Frictionless(), gens, center, "qinf", t.directions[:1])[0] == pytest.approx(t.margin, abs=1e-12)
        assert _dense_min(Frictionless(), gens, center, "qinf", rng, t.directions[0]) >= t.lower - 1e-12


@pytest.mark.parametrize("dim, k", [(3, 6), (6, 7)])
@pytest.mark.parametrize("method", [None, "cells"])
def test_frictionless_q1_equals_the_hull_with_the_origin(dim, k, method):
    rng = np.random.default_rng(7 + dim + k)
    for _ in range(1 if (dim, method) == (6, "cells") else 3):
        gens = rng.normal(size=(k, dim))
        center = gens.sum(axis=0) / (k + 1)  # the centroid of the hull's vertices, 0 included
        t = set_true_quality(gens, "q1", center=center, method=method)
        assert t.exact, t.message
        hull = _hull_margin(np.vstack([np.zeros(dim), gens]), center)
        if hull > 1e-9:
            assert t.margin == pytest.approx(hull, abs=1e-9)
            assert t.margin == pytest.approx(exact_q1(gens, center=center).margin, abs=1e-9)
        else:
            assert t.margin <= hull + 1e-9
        assert _dense_min(Frictionless(), gens, center, "q1", rng, t.directions[0]) >= t.lower - 1e-12


# -- pyramids: Q∞ against the hull of all vertex sums ---------------------------------------------
@pytest.mark.parametrize("dim, k, edges", [(3, 3, 4), (6, 2, 4), (6, 3, 4), (6, 3, 5), (6, 2, 8)])
@pytest.mark.parametrize("method", [None, "facets", "cells"])
def test_pyramid_qinf_equals_the_hull_of_vertex_sums(dim, k, edges, method):
    rng = np.random.default_rng(dim + 10 * k + edges)
    model = PyramidFriction(0.6, edges)
    m = 2 if dim == 3 else 3
    bases = rng.normal(size=(k, dim, m))
    verts = model.generators(bases)  # (k, g, dim)
    center = _interior_center(verts, "qinf")
    with_origin = [np.vstack([np.zeros(dim), v]) for v in verts]
    sums = np.array([np.sum(choice, axis=0) for choice in itertools.product(*with_origin)])
    want = _hull_margin(sums, center)
    assert want > 0
    t = set_true_quality(bases, "qinf", center=center, friction=model, method=method)
    assert t.exact and t.margin == pytest.approx(want, abs=1e-9)
    assert _dense_min(model, bases, center, "qinf", rng, t.directions[0]) >= t.lower - 1e-12


@pytest.mark.parametrize("edges, default", [(4, "hull"), (24, "cells")])
def test_pyramid_q1_equals_the_hull_of_every_edge_wrench(edges, default):
    """Up to 100 points Qhull gives Q1 by default; beyond, the cell search (faster there), both exact."""
    rng = np.random.default_rng(3)
    model = PyramidFriction(0.4, edges)
    bases = rng.normal(size=(5, 6, 3))
    verts = model.generators(bases)
    center = _interior_center(verts, "q1")
    want = _hull_margin(np.vstack([np.zeros(6), verts.reshape(-1, 6)]), center)
    for method in (None, "cells", "hull"):
        t = set_true_quality(bases, "q1", center=center, friction=model, method=method)
        assert t.exact and t.margin == pytest.approx(want, abs=1e-9)
        assert t.method == (method or default)


# -- the centre outside: a negative margin, the distance ------------------------------------------
@pytest.mark.parametrize("metric", ["qinf", "q1"])
def test_center_outside_gives_minus_the_distance(metric):
    from scipy.optimize import minimize

    rng = np.random.default_rng(11)
    gens = rng.normal(size=(6, 3))
    center = 3.0 * np.abs(gens).sum(axis=0) * np.array([1.0, -1.0, 1.0])  # far outside
    t = set_true_quality(gens, metric, center=center)
    assert t.margin < 0 and t.quality == 0.0 and t.method == "projection" and t.exact

    def dist(lam):
        return np.linalg.norm(lam @ gens - center)

    if metric == "qinf":
        res = minimize(dist, np.full(6, 0.5), bounds=[(0, 1)] * 6, method="SLSQP", options={"ftol": 1e-14})
    else:
        res = minimize(dist, np.full(6, 0.1), bounds=[(0, 1)] * 6, method="SLSQP", options={"ftol": 1e-14},
                       constraints=[{"type": "ineq", "fun": lambda lam: 1.0 - lam.sum()}])
    assert t.margin == pytest.approx(-res.fun, abs=1e-6)
    assert _dense_min(Frictionless(), gens, center, metric, rng, t.directions[0]) >= t.lower - 1e-12


def test_flat_set_has_margin_at_most_zero():
    gens = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-1.0, -1.0, 0.0]])
    t = set_true_quality(gens, "qinf", center=np.zeros(3))
    assert t.margin == pytest.approx(0.0, abs=1e-9) and t.quality <= 1e-9
    t = set_true_quality(gens, "qinf", center=np.array([0.0, 0.0, 0.5]))
    assert t.margin == pytest.approx(-0.5, abs=1e-8)


# -- cones: a certified bracket -------------------------------------------------------------------
def test_coulomb_bracket_contains_sampling_and_fine_pyramids():
    rng = np.random.default_rng(5)
    bases = rng.normal(size=(2, 6, 3))
    mu = 0.5
    center = _interior_center(PyramidFriction(mu, 16).generators(bases), "qinf", shrink=0.3)
    t = set_true_quality(bases, "qinf", center=center, friction=Coulomb(mu), time_limit=4.0)
    assert t.lower <= t.upper and t.upper > 0 and t.method == "cells"
    assert (t.upper - t.lower) <= 1e-3 * t.upper and not t.limited, t.message
    # the cone lies between its inscribed and circumscribed pyramids, so its margin does too
    inner = set_true_quality(bases, "qinf", center=center, friction=PyramidFriction(mu, 12)).margin
    outer = set_true_quality(bases, "qinf", center=center, friction=PyramidFriction(mu, 12, inscribed=False)).margin
    assert inner < outer
    assert t.lower <= outer + 1e-9 and t.upper >= inner - 1e-9
    assert _dense_min(Coulomb(mu), bases, center, "qinf", rng, t.directions[0]) >= t.lower - 1e-12
    assert _phi(Coulomb(mu), bases, center, "qinf", t.directions[:1])[0] == pytest.approx(t.margin, abs=1e-12)


@pytest.mark.parametrize("metric", ["qinf", "q1"])
def test_soft_finger_bracket_contains_sampling(metric):
    rng = np.random.default_rng(6)
    model = SoftFinger(0.5, 0.2)
    bases = rng.normal(size=(2, 6, 4))
    center = 0.15 * bases[:, :, 0].sum(axis=0) / (1 if metric == "qinf" else 2)
    t = set_true_quality(bases, metric, center=center, friction=model, time_limit=30.0)
    assert t.lower <= t.upper and t.upper > 0
    assert (t.upper - t.lower) <= 1e-3 * t.upper and not t.limited, t.message
    assert _dense_min(model, bases, center, metric, rng, t.directions[0]) >= t.lower - 1e-12
    assert _phi(model, bases, center, metric, t.directions[:1])[0] == pytest.approx(t.margin, abs=1e-12)


def test_planar_coulomb_is_exact():
    rng = np.random.default_rng(8)
    bases = rng.normal(size=(4, 3, 2))
    center = 0.1 * bases[:, :, 0].sum(axis=0)
    t = set_true_quality(bases, "qinf", center=center, friction=Coulomb(0.4))
    p = set_true_quality(bases, "qinf", center=center, friction=PyramidFriction(0.4))
    assert t.exact and t.margin == pytest.approx(p.margin, abs=1e-9)


# -- effort limits --------------------------------------------------------------------------------
def test_effort_limit_gives_a_flagged_bracket():
    rng = np.random.default_rng(2)
    gens = rng.normal(size=(9, 6))
    center = _interior_center(gens[:, None, :], "qinf")
    exact = set_true_quality(gens, "qinf", center=center)
    with pytest.warns(OracleLimitWarning, match=r"effort limit reached \(cell limit \(3\)\)") as record:
        limited = set_true_quality(gens, "qinf", center=center, method="cells", max_cells=3)
    assert record[0].filename == __file__  # the warning points at the caller
    assert not limited.exact and limited.limited and "effort limit" in limited.message
    assert limited.quality == max(limited.lower, 0.0) == float(limited)
    assert limited.lower <= exact.margin + 1e-12 <= limited.upper + 2e-12
    bases = rng.normal(size=(4, 6, 3))
    center = _interior_center(PyramidFriction(0.5, 8).generators(bases), "qinf", shrink=0.3)
    with pytest.warns(OracleLimitWarning, match=r"effort limit reached \(time limit\)"):
        timed = set_true_quality(bases, "qinf", friction=Coulomb(0.5), center=center, time_limit=0.0)
    assert not timed.exact and timed.limited and "effort limit reached (time limit)" in timed.message
    assert timed.lower < timed.upper and timed.upper > 0 and np.isfinite(timed.lower)
    assert timed.quality == max(timed.lower, 0.0) and timed.quality_upper == timed.upper
    # warn=False: the same bracket, no warning (for callers that report the message themselves)
    with warnings.catch_warnings():
        warnings.simplefilter("error", OracleLimitWarning)
        quiet = set_true_quality(bases, "qinf", friction=Coulomb(0.5), center=center, time_limit=0.0, warn=False)
    assert quiet.limited and quiet.quality == max(quiet.lower, 0.0)


def test_bad_options_are_refused():
    gens = np.eye(3)
    with pytest.raises(ValueError, match="`rel_tol`"):
        set_true_quality(gens, rel_tol=-1.0)
    with pytest.raises(ValueError, match="`max_cells`"):
        set_true_quality(gens, max_cells=0)
    with pytest.raises(ValueError, match="`method`"):
        set_true_quality(gens, method="sampling")
    with pytest.raises(ValueError, match="`method` 'facets' needs metric 'qinf'"):
        set_true_quality(gens, "q1", method="facets")


# -- on problems built from contacts --------------------------------------------------------------
@pytest.fixture(scope="module")
def gun_contacts():
    return sample_contacts(load_object("gun"), 40, rng=0)


@pytest.mark.parametrize("metric", ["qinf", "q1"])
def test_true_quality_of_real_contacts(gun_contacts, metric):
    p = SelectionProblem.from_contacts(gun_contacts, 9, metric=metric)
    sel = solve(p, "saturate").selected
    t = true_quality(p, sel, count=3)
    old = (exact_qinf if metric == "qinf" else exact_q1)(p.geometry.wrenches[sel], center=p.geometry.center)
    assert t.exact and t.quality == pytest.approx(old.value, abs=1e-9)
    assert t.quality <= p.quality(sel) + 1e-12
    assert exact_quality(p, sel) == pytest.approx(t.quality, abs=1e-12)
    # the worst direction, appended as a row, makes the table's margin the true margin
    grown = p.with_directions(t.directions)
    assert grown.n_directions == p.n_directions + t.directions.shape[0]
    assert grown.margin(sel) == pytest.approx(t.margin, abs=1e-12)
    np.testing.assert_array_equal(grown.support[: p.n_directions], p.support)
    assert grown.k == p.k and grown.metric == p.metric and grown.geometry.friction == p.geometry.friction
    rows, offsets = direction_rows(p, t.directions)
    np.testing.assert_allclose(rows, grown.support[p.n_directions:])
    np.testing.assert_allclose(offsets, grown.offset[p.n_directions:])
    np.testing.assert_allclose(grown.geometry.directions[p.n_directions:], t.directions)


def test_pyramid_qinf_exact_quality_now_works(gun_contacts):
    p = SelectionProblem.from_contacts(gun_contacts, 4, friction=PyramidFriction(0.3), gravity=0.5)
    sel = solve(p, "saturate").selected
    value = exact_quality(p, sel)
    assert 0.0 <= value <= p.quality(sel) + 1e-12
    dirs = worst_directions(p, sel, count=2)
    assert 1 <= dirs.shape[0] <= 2
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=1), 1.0)


def test_planar_contacts_and_large_k():
    obj = planar_object([[0, 0], [4, 0], [4, 1], [1, 1], [1, 3], [0, 3]])
    c = sample_contacts(obj, 30, rng=1)
    for friction in (None, "pyramid"):
        p = SelectionProblem.from_contacts(c, 30, friction=friction)
        t = true_quality(p, np.arange(30))
        assert t.exact and t.quality <= p.quality(np.arange(30)) + 1e-12
    big = SelectionProblem.from_contacts(sample_contacts(load_object("gun"), 60, rng=0), 50)
    sel = solve(big, "saturate").selected
    t = true_quality(big, sel)  # C(50, 5) subsets: no combinatorial refusal
    assert t.exact and t.quality <= big.quality(sel) + 1e-12


def test_problem_errors(gun_contacts):
    p = SelectionProblem.from_contacts(gun_contacts, 4)
    with pytest.raises(ValueError, match="bare table"):
        true_quality(SelectionProblem.from_table(p.support, 4), [0, 1, 2, 3])
    with pytest.raises(ValueError, match="at least one index"):
        true_quality(p, [])
    with pytest.raises(TypeError, match="`problem` must be a SelectionProblem"):
        true_quality(p.support, [0])
    with pytest.raises(ValueError, match="`extra_directions`"):
        p.with_directions(np.ones((2, 5)))
    cone = SelectionProblem.from_contacts(gun_contacts, 4, friction=Coulomb(0.3))
    with pytest.raises(ValueError, match="`exact_quality` is available for frictionless contacts"):
        exact_quality(cone, [0, 1, 2, 3])
    t = true_quality(cone, [0, 1, 2, 3])
    assert t.lower <= t.upper


# -- cones: the cell programme against cvxpy, brackets against dense sampling --------------------
@pytest.mark.parametrize("model", [Coulomb(0.5), SoftFinger(0.5, 0.2)])
@pytest.mark.parametrize("metric", ["qinf", "q1"])
def test_cell_cone_programme_matches_cvxpy(model, metric):
    import cvxpy as cp

    from milpgrasp.oracle.cell_steps import _cell_geometry
    from milpgrasp.oracle.cones import _SAFETY, _CellSOCP

    bases, center, sets = random_wrench_sets(model, metric, 31)
    solver = _CellSOCP(sets)
    rng = np.random.default_rng(32)
    dim = 6
    for _ in range(4):
        axis, sign = int(rng.integers(dim)), float(rng.choice([-1.0, 1.0]))
        lo = rng.uniform(-1.0, 0.7, size=dim - 1)
        hi = lo + rng.uniform(0.05, 0.3, size=dim - 1)
        over, centre, corners = _cell_geometry(axis, sign, lo, hi, dim)
        value, y = solver._socp(axis, sign, lo, hi, over)
        # the same programme written independently in cvxpy: min phi(y) on the slice over . y = 1
        yv = cp.Variable(dim)
        h = [cp.pos(bases[i, :, 0] @ yv + cp.norm(sets.tb[i].T @ yv)) for i in range(3)]
        agg = sum(h) if metric == "qinf" else cp.maximum(*h)
        others = [b for b in range(dim) if b != axis]
        tau = sign * yv[axis]
        cons = [over @ yv == 1] + [yv[b] >= lo[j] * tau for j, b in enumerate(others)]
        cons += [yv[b] <= hi[j] * tau for j, b in enumerate(others)]
        prob = cp.Problem(cp.Minimize(agg - center @ yv), cons)
        prob.solve(solver=cp.CLARABEL)
        assert prob.status == cp.OPTIMAL
        assert value == pytest.approx(prob.value - _SAFETY * max(1.0, abs(prob.value)), abs=1e-6)
        assert sets.phi((y / np.linalg.norm(y))[None, :])[0] >= value - 1e-9
        # its dual point is a point of K - x_c: phi(u) >= x . u everywhere
        dirs = _unit(rng.normal(size=(2000, dim)))
        assert np.all(sets.phi(dirs) >= dirs @ solver.last_point - 1e-9)
        # and the bound holds over the cell: phi(u) / |u| >= value (when it is nonnegative)
        u = rng.uniform(lo, hi, size=(3000, dim - 1))
        cell = np.empty((3000, dim))
        cell[:, axis] = sign
        cell[:, others] = u
        if value >= 0:
            assert sets.phi(_unit(cell)).min() >= value - 1e-12


@pytest.mark.parametrize("model, metric, seed", [
    (Coulomb(0.5), "qinf", 41), (Coulomb(0.3), "qinf", 42), (Coulomb(0.5), "q1", 43),
    (SoftFinger(0.5, 0.2), "qinf", 44), (SoftFinger(0.4, 0.1), "q1", 45),
])
def test_cone_bracket_is_certified_and_within_1e3(model, metric, seed):
    bases, center, _ = random_wrench_sets(model, metric, seed)
    t = set_true_quality(bases, metric, center=center, friction=model)
    assert t.method == "cells" and not t.limited, t.message
    assert 0 < t.upper and t.upper - t.lower <= 1e-3 * t.upper
    assert t.quality == max(t.lower, 0.0) == float(t) and t.quality_upper == t.upper
    # zero certified lower ends above a dense-sampling upper bound
    rng = np.random.default_rng(seed)
    assert _dense_min(model, bases, center, metric, rng, t.directions[0]) >= t.lower - 1e-12
    assert _phi(model, bases, center, metric, t.directions[:1])[0] == pytest.approx(t.upper, abs=1e-12)


def test_cone_bracket_meets_the_inscribed_polytope_method():
    model = Coulomb(0.5)
    bases, center, _ = random_wrench_sets(model, "qinf", 46, k=2)
    new = set_true_quality(bases, "qinf", center=center, friction=model)
    # the former method, given 1 s: its bracket (certified, if wide) must meet the new one
    old = set_true_quality(bases, "qinf", center=center, friction=model, method="inner", rel_tol=0.05,
                           time_limit=1.0, warn=False)
    assert old.method == "inner" and new.method == "cells"
    assert max(new.lower, old.lower) <= min(new.upper, old.upper) + 1e-12
    assert new.upper - new.lower <= old.upper - old.lower


def test_selection_result_quality_is_the_certified_lower_end(gun_contacts):
    from milpgrasp.report import make_result
    from milpgrasp.result import Status

    p = SelectionProblem.from_contacts(gun_contacts, 4, friction=Coulomb(0.5))
    sel = [0, 12, 28, 37]  # SATURATE's set: force closure, a bracket takes about 150 cone programmes
    with pytest.warns(OracleLimitWarning):
        truth = true_quality(p, sel, time_limit=0.0)
    r = make_result(p, sel, method="saturate", status=Status.HEURISTIC, start_time=0.0, truth=truth)
    assert r.quality == max(r.margin, 0.0) == r.quality_bracket[0] and r.quality_upper == r.quality_bracket[1]
    assert r.margin <= truth.upper and "true quality: effort limit reached (time limit)" in r.message
    assert type(r).from_dict(r.to_dict()) == r
