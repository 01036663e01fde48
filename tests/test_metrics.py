from itertools import combinations, product

import numpy as np
import pytest
from scipy.spatial import ConvexHull

import milpgrasp
from milpgrasp import Coulomb, PyramidFriction, SelectionProblem, SoftFinger, certified_quality
from milpgrasp.metrics import (
    QualityReport,
    center_offset,
    direction_values,
    exact_q1,
    exact_qinf,
    lipschitz_bound,
    quality,
    quality_report,
    support_table,
)
from milpgrasp.sphere import random_directions


def plus_minus_e(dim):
    return np.vstack([np.eye(dim), -np.eye(dim)])


# -- golden values by hand ------------------------------------------------------------


@pytest.mark.parametrize("dim", [2, 3, 6])
def test_plus_minus_unit_vectors(dim):
    w = plus_minus_e(dim)
    # Q1: the cross-polytope, inradius 1/sqrt(dim); Q∞: the cube [-1, 1]^dim, inradius 1
    assert quality(w, "q1", exact=True) == pytest.approx(1 / np.sqrt(dim))
    assert quality(w, "qinf", exact=True) == pytest.approx(1.0)
    for metric, truth in (("q1", 1 / np.sqrt(dim)), ("qinf", 1.0)):
        lo, up = certified_quality(w, metric, directions=3)
        assert lo <= truth <= up
        assert quality(w, metric, directions=3) == pytest.approx(up)
    # the sampled Q∞ is exact here: +-e_k are grid directions (n odd) and minimise h
    assert quality(w, "qinf", directions=3) == pytest.approx(1.0)


@pytest.mark.parametrize("m", [3, 4, 5, 8])
def test_regular_polygon_q1(m):
    a = 2 * np.pi * np.arange(m) / m
    w = np.column_stack([np.cos(a), np.sin(a)])
    assert quality(w, "q1", exact=True) == pytest.approx(np.cos(np.pi / m))


def test_three_vectors_at_120_degrees_qinf():
    a = 2 * np.pi * np.arange(3) / 3
    w = np.column_stack([np.cos(a), np.sin(a)])
    # the zonotope is a hexagon; h(y) = sum (y.w_i)^+ is smallest (sqrt(3)/2) orthogonal to a w_i
    assert quality(w, "qinf", exact=True) == pytest.approx(np.sqrt(3) / 2)
    assert quality(w, "q1", exact=True) == pytest.approx(0.5)


def square_grasp(a):
    """Planar wrenches (f_x, f_y, tau) of 8 frictionless contacts on the square [-1, 1]^2 at offsets +-a."""
    wrenches = []
    for (px, py), (nx, ny) in [((1, 1), (-1, 0)), ((-1, 1), (1, 0)), ((1, 1), (0, -1)), ((1, -1), (0, 1))]:
        for s in (a, -a):
            x, y = (px, s) if nx else (s, py)
            wrenches.append([nx, ny, x * ny - y * nx])
    return np.array(wrenches, dtype=float)


@pytest.mark.parametrize("a", [0.5, 1.0])
def test_symmetric_planar_square_grasp(a):
    w = square_grasp(a)
    assert sorted(map(tuple, np.round(np.abs(w), 12))) == sorted([(1, 0, a)] * 4 + [(0, 1, a)] * 4)
    # hull: top faces at distance a, side faces x + y = 1 at 1/sqrt(2)
    assert quality(w, "q1", exact=True) == pytest.approx(min(a, 1 / np.sqrt(2)))
    # zonotope of four segments [-v, v]: h = 2 along x, 4a/sqrt(2a^2+1) along (-a, -a, 1)
    assert quality(w, "qinf", exact=True) == pytest.approx(min(2.0, 4 * a / np.sqrt(2 * a * a + 1)))


def test_disc_grasp_without_friction_is_degenerate():
    # frictionless contacts on a disc: every normal passes through the centre, no torque at all
    t = 2 * np.pi * np.arange(6) / 6
    w = np.column_stack([-np.cos(t), -np.sin(t), np.zeros(6)])
    for metric in ("q1", "qinf"):
        rep = quality_report(w, metric, exact=True)
        assert rep.value == 0.0 and rep.rank == 2
        assert "rank-deficient" in rep.reason and rep.margin <= 0.0
    # with Coulomb friction the same contacts resist torque
    basis = np.stack([w, np.column_stack([-np.sin(t), np.cos(t), np.ones(6)])], axis=2)  # tangent: torque 1
    assert quality(basis, "qinf", friction=Coulomb(0.5), directions=8) > 0.1


def test_centre_outside_and_shifted_centre():
    w = plus_minus_e(3)
    rep = quality_report(w, "q1", exact=True, center=[2.0, 0, 0])
    assert rep.value == 0.0 and rep.margin < 0 and "outside" in rep.reason
    rep = quality_report(w, "qinf", exact=True, center=[0.25, 0, 0])
    assert rep.value == pytest.approx(0.75) and rep.reason is None
    s = quality_report(w, "qinf", center=[3.0, 0, 0], directions=3)
    assert s.value == 0.0 and s.margin == pytest.approx(-2.0)
    assert quality(w, "q1", exact=True, center=[0.1, 0.1, 0.1]) == pytest.approx((1 - 0.3) / np.sqrt(3))


def test_q1_hull_includes_the_origin_errata_4():
    # ConvexHull(0, e1, e2) holds the ball of radius 0.2 about (0.2, 0.2); the hull of the
    # generators alone, as eq. (3) prints it, is a segment with no interior at all.
    w = np.eye(2)
    c = [0.2, 0.2]
    assert quality(w, "q1", exact=True, center=c) == pytest.approx(0.2)
    assert quality(w, "q1", center=c, directions=64) == pytest.approx(0.2, abs=1e-2)
    assert quality(w, "q1", center=c, directions=64) >= 0.2 - 1e-12


# -- independent oracles --------------------------------------------------------------


def zonotope_by_vertex_sums(w, c):
    verts = np.array([np.array(s) @ w for s in product((0.0, 1.0), repeat=len(w))])
    eq = ConvexHull(verts).equations
    return max(0.0, float((-(eq[:, :-1] @ c + eq[:, -1])).min()))


def hull_by_brute_force(w, c):
    pts = np.vstack([np.zeros(w.shape[1]), w])
    dim = w.shape[1]
    best = np.inf
    for subset in combinations(range(len(pts)), dim):
        diffs = pts[list(subset[1:])] - pts[subset[0]]
        _, s, vt = np.linalg.svd(diffs, full_matrices=True)
        if s[-1] < 1e-9:
            continue
        n = vt[-1]
        b = n @ pts[subset[0]]
        side = pts @ n - b
        if side.max() <= 1e-9:
            best = min(best, b - n @ c)
        elif side.min() >= -1e-9:
            best = min(best, -b + n @ c)
    return max(0.0, best)


@pytest.mark.parametrize("dim, k", [(3, 6), (3, 8), (6, 8), (4, 9)])
def test_exact_against_brute_force(dim, k):
    rng = np.random.default_rng(dim * 100 + k)
    for _ in range(6):
        w = rng.normal(size=(k, dim))
        c = 0.1 * rng.normal(size=dim)
        assert exact_qinf(w, center=c).value == pytest.approx(zonotope_by_vertex_sums(w, c), abs=1e-9)
        assert exact_q1(w, center=c).value == pytest.approx(hull_by_brute_force(w, c), abs=1e-9)


def random_sets(dim, count, seed):
    rng = np.random.default_rng(seed)
    for t in range(count):
        k = int(rng.integers(dim + 2, 2 * dim + 5))
        w = rng.normal(size=(k, dim)) * rng.uniform(0.5, 2.0)
        c = 0.0 if t % 2 == 0 else 0.05 * rng.normal(size=dim)
        yield w, c * np.ones(dim)


@pytest.mark.parametrize("dim, n, count", [(3, 6, 150), (6, 3, 100)])
def test_sampled_dominates_exact_within_the_certified_width(dim, n, count):
    positive = 0
    for w, c in random_sets(dim, count, seed=dim):
        for metric in ("q1", "qinf"):
            exact = quality(w, metric, exact=True, center=c)
            sampled = quality(w, metric, directions=n, center=c)
            lower, upper = certified_quality(w, metric, directions=n, center=c)
            assert upper == sampled
            assert sampled >= exact - 1e-9
            assert sampled - exact <= (upper - lower) + 1e-9
            assert lower <= exact + 1e-9
            positive += exact > 0
    assert positive >= count  # most sets (about 3/4) contain the centre: the checks are not vacuous


def test_certified_width_shrinks_with_the_resolution():
    w = np.random.default_rng(3).normal(size=(10, 3))
    exact = quality(w, "qinf", exact=True)
    widths = []
    for n in (4, 8, 16, 32, 64):
        lo, up = certified_quality(w, "qinf", directions=n)
        assert lo <= exact <= up + 1e-12
        widths.append(up - lo)
    assert widths == sorted(widths, reverse=True)
    assert widths[-1] < 0.6 * widths[-2] and widths[-1] < 0.2 * widths[0]  # O(1/n) once the lower bound is positive


def test_certified_with_explicit_directions_needs_the_angle():
    w = plus_minus_e(3)
    dirs = random_directions(500, 3, rng=0)
    with pytest.raises(ValueError, match=r"`angle` \(the covering angle of the explicit `directions`\) is required"):
        certified_quality(w, "q1", directions=dirs)
    lo, up = certified_quality(w, "q1", directions=dirs, angle=0.2)
    assert up == pytest.approx(quality(w, "q1", directions=dirs))
    assert lo <= 1 / np.sqrt(3) <= up


def test_lipschitz_bound_frictionless_q1_is_the_farthest_vertex():
    w = np.array([[3.0, 0.0], [0.0, 1.0], [-1.0, -1.0]])
    assert lipschitz_bound(w, "q1") == pytest.approx(3.0)
    assert lipschitz_bound(w, "q1", center=[-1.0, 0.0]) == pytest.approx(4.0)
    assert lipschitz_bound(w, "qinf") == pytest.approx(3.0 + 1.0 + np.sqrt(2))


# -- friction -------------------------------------------------------------------------


def test_frictional_quality_is_bracketed_by_the_pyramids():
    rng = np.random.default_rng(21)
    basis = rng.normal(size=(14, 6, 3))
    for metric in ("q1", "qinf"):
        inner = quality(basis, metric, friction=PyramidFriction(0.5, 4), directions=3)
        cone = quality(basis, metric, friction=Coulomb(0.5), directions=3)
        outer = quality(basis, metric, friction=PyramidFriction(0.5, 4, inscribed=False), directions=3)
        assert inner <= cone <= outer
        assert outer > 0
    # exact Q1 of the (polyhedral) pyramid model, and its certified interval
    model = PyramidFriction(0.5, 4)
    exact = quality(basis, "q1", friction=model, exact=True)
    lo, up = certified_quality(basis, "q1", friction=model, directions=3)
    assert lo <= exact <= up + 1e-12 and exact > 0
    assert quality(basis, "q1", friction="pyramid", exact=True) == pytest.approx(exact)  # the registry default


@pytest.mark.parametrize("model, m", [(Coulomb(0.4), 3), (SoftFinger(0.4, 0.1), 4)])
def test_frictional_certified_intervals_overlap_across_resolutions(model, m):
    basis = np.random.default_rng(5).normal(size=(6, 6, m))
    for metric in ("q1", "qinf"):
        coarse = certified_quality(basis, metric, friction=model, directions=2)
        fine = certified_quality(basis, metric, friction=model, directions=4)
        # both intervals contain the true value
        assert coarse[0] <= fine[1] + 1e-12 and fine[0] <= coarse[1] + 1e-12
        assert fine[1] <= coarse[1] + 0.5 and fine[1] > 0


def test_coulomb_mu_zero_equals_frictionless():
    basis = np.random.default_rng(6).normal(size=(9, 3, 2))
    for metric in ("q1", "qinf"):
        assert quality(basis, metric, friction=Coulomb(0.0), directions=5) == pytest.approx(
            quality(basis[:, :, 0], metric, directions=5))
        assert quality(basis, metric, friction="none", exact=True) == pytest.approx(
            quality(basis[:, :, 0], metric, exact=True))


# -- one definition of the per-direction values ----------------------------------------


@pytest.mark.parametrize("metric", ["q1", "qinf"])
def test_direction_values_match_selection_problem(metric):
    rng = np.random.default_rng(2)
    w = rng.normal(size=(7, 3))
    c = 0.1 * rng.normal(size=3)
    table = support_table(w, 4)
    offset = center_offset(4, c)
    prob = SelectionProblem.from_table(table, 7, metric=metric, offset=offset)
    np.testing.assert_allclose(prob.values(range(7)), direction_values(w, metric, center=c, directions=4))
    assert prob.quality(range(7)) == pytest.approx(quality(w, metric, center=c, directions=4))
    rep = quality_report(w, metric, center=c, directions=4)
    assert isinstance(rep, QualityReport) and float(rep) == rep.value and rep.n_directions == table.shape[0]


def test_exact_qinf_is_fast_enough_to_enumerate_and_refuses_huge_enumerations():
    w = np.random.default_rng(0).normal(size=(20, 6))
    rep = exact_qinf(w)
    assert rep.n_directions == 2 * 15504
    with pytest.raises(ValueError, match=r"exact Q∞ would enumerate C\(200, 5\)"):
        exact_qinf(np.random.default_rng(0).normal(size=(200, 6)))


# -- bad input ------------------------------------------------------------------------


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: quality(np.eye(3), "q2"), r"`metric` must be one of 'qinf', 'q1'"),
        (lambda: quality(np.ones((3, 3, 2))), r"`wrenches` of shape \(3, 3, 2\) looks like per-contact bases"),
        (lambda: quality(np.full((3, 3), np.nan)), r"`wrenches` must contain only finite values"),
        (lambda: quality(np.ones(3)), r"`wrenches` must be a 2-D or 3-D array"),
        (lambda: quality(np.zeros((0, 3))), r"`wrenches` must hold at least one contact"),
        (lambda: quality(np.ones((3, 1))), r"`wrenches` must have dim >= 2"),
        (lambda: quality(np.eye(3), center=[0, 0]), r"`center` must have shape \(3,\)"),
        (lambda: quality(np.eye(3), center=[0, np.inf, 0]), r"`center` must contain only finite values"),
        (lambda: quality(np.eye(3), directions=0), r"`directions` as a grid resolution must be >= 1"),
        (lambda: quality(np.eye(3), directions=np.ones((4, 2))), r"`directions` must have shape \(\*, 3\)"),
        (lambda: quality(np.ones((3, 6, 3)), "qinf", friction=Coulomb(0.5), exact=True),
         r"`exact=True` with metric 'qinf' supports frictionless generators only"),
        (lambda: quality(np.ones((3, 6, 3)), "q1", friction=Coulomb(0.5), exact=True),
         r"`exact=True` needs a polyhedral friction model"),
        (lambda: quality(np.ones((3, 6, 1)), friction="coulomb"), r"`wrenches` for Coulomb must have >= 2 columns"),
        (lambda: quality(np.eye(3), friction="sticky"), r"`name` must be one of"),
        (lambda: certified_quality(np.eye(3), "q1", directions=2, angle=4.0), r"`angle` must be <= "),
    ],
)
def test_bad_input(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_wrong_kinds():
    with pytest.raises(TypeError, match=r"`exact` must be True or False"):
        quality(np.eye(3), exact=1)
    with pytest.raises(TypeError, match=r"`friction` must be a friction model or its name"):
        quality(np.ones((3, 3, 2)), friction=0.5)


def test_package_level_quality_is_the_function():
    w = plus_minus_e(3)
    assert milpgrasp.quality(w, "qinf", exact=True) == pytest.approx(1.0)
    assert milpgrasp.metrics.exact_q1(w).value == pytest.approx(1 / np.sqrt(3))


@pytest.mark.parametrize("eps", [1e-6, 1e-8, 1e-9, 1e-12, 0.0])
def test_nearly_flat_sets_never_raise(eps):
    w = np.random.default_rng(0).normal(size=(10, 3))
    w[:, 2] *= eps
    for metric in ("q1", "qinf"):
        rep = quality_report(w, metric, exact=True)
        assert 0.0 <= rep.value <= 10 * eps  # the thickness bounds the residual radius
        if rep.value == 0.0:
            assert rep.reason is not None
