import warnings

import numpy as np
import pytest

from milpgrasp import min_volume_ellipsoid
from milpgrasp.ellipsoid import ellipsoid_contains, normalize, normalized_center


def _radii(A, center, points):
    return np.linalg.norm((points - center) @ A.T, axis=1)


def _volume_factor(A):
    return 1.0 / np.linalg.det(A)  # volume = unit-ball volume / det(A)


def test_axis_aligned_diamond_by_hand():
    pts = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 2.0], [0.0, -2.0]]) + [3.0, -1.0]
    for method in ("khachiyan", "cvxpy"):
        A, c = min_volume_ellipsoid(pts, method=method)
        np.testing.assert_allclose(A, [[1.0, 0.0], [0.0, 0.5]], atol=1e-5)
        np.testing.assert_allclose(c, [3.0, -1.0], atol=1e-5)


def test_regular_simplex_gets_its_circumscribed_ball():
    # the vertices of a regular simplex: the minimum-volume ellipsoid is the circumscribed ball
    pts = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], dtype=float)
    A, c = min_volume_ellipsoid(pts)
    np.testing.assert_allclose(c, 0.0, atol=1e-6)
    np.testing.assert_allclose(A, np.eye(3) / np.sqrt(3), atol=1e-6)


@pytest.mark.parametrize("seed, n_points, dim, heavy", [(0, 40, 3, False), (1, 200, 6, False), (2, 13, 6, False),
                                                       (3, 60, 2, False), (4, 300, 3, False), (5, 150, 6, True),
                                                       (6, 30, 7, True), (7, 500, 4, True)])
def test_khachiyan_matches_cvxpy(seed, n_points, dim, heavy):
    rng = np.random.default_rng(seed)
    pts = rng.standard_t(2, size=(n_points, dim)) if heavy else rng.normal(size=(n_points, dim))
    pts = pts @ rng.normal(size=(dim, dim)) + 5.0 * rng.normal(size=dim)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # cvxpy's "solution may be inaccurate" chatter
        results = {m: min_volume_ellipsoid(pts, method=m) for m in ("khachiyan", "cvxpy")}
    for A, c in results.values():
        np.testing.assert_allclose(A, A.T, atol=1e-12)
        assert np.all(np.linalg.eigvalsh(A) > 0)
        assert _radii(A, c, pts).max() <= 1.0 + 1e-12  # every point inside
        assert _radii(A, c, pts).max() >= 1.0 - 1e-9  # and the ellipsoid touches some point
    vk = _volume_factor(results["khachiyan"][0])
    vc = _volume_factor(results["cvxpy"][0])
    assert abs(vk - vc) <= 1e-3 * vc  # the requirement
    assert abs(vk - vc) <= 1e-5 * vc  # what the Newton polish actually delivers (about 3 tol)


def test_affine_equivariance():
    rng = np.random.default_rng(11)
    pts = rng.normal(size=(50, 3))
    M = rng.normal(size=(3, 3))
    t = rng.normal(size=3)
    A, c = min_volume_ellipsoid(pts)
    A2, c2 = min_volume_ellipsoid(pts @ M.T + t)
    # {x : ||A (x - c)|| <= 1} maps to {y : ||A M^-1 (y - Mc - t)|| <= 1}
    np.testing.assert_allclose(c2, M @ c + t, atol=1e-4)
    np.testing.assert_allclose(A2.T @ A2, np.linalg.inv(M).T @ A.T @ A @ np.linalg.inv(M), rtol=1e-4, atol=1e-5)


def test_interior_points_do_not_matter():
    rng = np.random.default_rng(5)
    hull = rng.normal(size=(20, 3))
    inner = 0.01 * rng.normal(size=(200, 3)) + hull.mean(axis=0)
    A1, c1 = min_volume_ellipsoid(hull)
    A2, c2 = min_volume_ellipsoid(np.vstack([hull, inner]))
    np.testing.assert_allclose(A1, A2, atol=1e-5)
    np.testing.assert_allclose(c1, c2, atol=1e-5)


def test_rank_deficient_points_raise_or_regularise():
    rng = np.random.default_rng(8)
    flat = rng.normal(size=(30, 3))
    flat[:, 2] = 0.5  # all points in the plane z = 0.5
    with pytest.raises(ValueError, match=r"`points` span an affine subspace of dimension 2 < 3.*`regularize=eps`"):
        min_volume_ellipsoid(flat)
    with pytest.raises(ValueError, match=r"dimension 1 < 3"):
        min_volume_ellipsoid([[0.0, 0, 0], [1, 1, 1], [2, 2, 2], [-1, -1, -1]])
    with pytest.raises(ValueError, match=r"dimension 2 < 3"):  # fewer than dim + 1 points
        min_volume_ellipsoid(rng.normal(size=(3, 3)))
    for method in ("khachiyan", "cvxpy"):
        A, c = min_volume_ellipsoid(flat, regularize=0.1, method=method)
        assert _radii(A, c, flat).max() <= 1.0 + 1e-9
        assert c[2] == pytest.approx(0.5)
        semi = np.sort(1.0 / np.linalg.eigvalsh(A))
        # the flat direction (z) gets 0.1 x the largest in-plane semi-axis
        assert semi[0] == pytest.approx(0.1 * semi[2], rel=1e-6)
        z_axis = np.linalg.eigh(A)[1][:, np.argmax(np.linalg.eigvalsh(A))]
        assert abs(z_axis[2]) == pytest.approx(1.0, abs=1e-9)
    # the in-plane part is the 2-D minimum-volume ellipse
    A2, c2 = min_volume_ellipsoid(flat[:, :2])
    A3, _ = min_volume_ellipsoid(flat, regularize=0.1)
    np.testing.assert_allclose(A3[:2, :2], A2, atol=1e-5)


def test_coincident_points():
    with pytest.raises(ValueError, match=r"`points` must contain at least two distinct points"):
        min_volume_ellipsoid(np.ones((5, 3)), regularize=0.1)


def test_iteration_cap_warns_but_contains():
    pts = np.random.default_rng(0).normal(size=(100, 4))
    with pytest.warns(RuntimeWarning, match=r"max_iter=3"):
        A, c = min_volume_ellipsoid(pts, max_iter=3)
    assert _radii(A, c, pts).max() <= 1.0 + 1e-12


def test_normalisation_helpers():
    pts = np.array([[2.0, 0.0], [0.0, 1.0], [-2.0, 0.0], [0.0, -1.0]]) + [1.0, 1.0]
    A, c = min_volume_ellipsoid(pts)
    xc = normalized_center(A, c)
    np.testing.assert_allclose(xc, A @ c)
    x = normalize(pts, A)
    # in normalised coordinates the ellipsoid is the unit ball about x_c
    np.testing.assert_allclose(np.linalg.norm(x - xc, axis=1), 1.0, atol=1e-6)
    basis = np.stack([pts.T, 2 * pts.T], axis=0)  # (2, dim, 4): columns are wrenches
    np.testing.assert_allclose(normalize(basis, A)[1], 2 * A @ pts.T)
    assert ellipsoid_contains(A, c, pts).all()
    assert not ellipsoid_contains(A, c, [[10.0, 10.0]]).any()


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: min_volume_ellipsoid([[0.0, np.inf], [1.0, 2.0], [3, 1]]), r"`points` must contain only finite values"),
        (lambda: min_volume_ellipsoid(np.ones(4)), r"`points` must be a 2-D array"),
        (lambda: min_volume_ellipsoid(np.zeros((0, 3))), r"`points` must hold at least one point"),
        (lambda: min_volume_ellipsoid(np.eye(3), method="newton"), r"`method` must be one of 'khachiyan', 'cvxpy'"),
        (lambda: min_volume_ellipsoid(np.eye(3), tol=0.0), r"`tol` must be > 0"),
        (lambda: min_volume_ellipsoid(np.eye(3), max_iter=0), r"`max_iter` must be >= 1"),
        (lambda: min_volume_ellipsoid(np.eye(3), regularize=-1.0), r"`regularize` must be > 0"),
        (lambda: normalized_center(np.ones((2, 3)), [0, 0]), r"`A` must be a square matrix"),
        (lambda: normalized_center(np.eye(2), [0, 0, 0]), r"`center` must have shape \(2,\)"),
        (lambda: normalize(np.ones((4, 3)), np.eye(2)), r"`wrenches` must have 2 rows per wrench"),
    ],
)
def test_bad_input(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_many_points_take_memory_in_proportion_to_their_number():
    """The fit's SVD keeps only the right singular vectors: 8,000 points of 6-D peaked at the 8,000 x 8,000
    left ones (512 MB; 30,000 points needed 6.7 GiB, before a table's size was checked)."""
    import tracemalloc

    pts = np.random.default_rng(0).normal(size=(8000, 6))
    tracemalloc.start()
    try:
        A, c = min_volume_ellipsoid(pts)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 50e6
    assert np.all(np.linalg.norm((pts - c) @ A.T, axis=1) <= 1.0 + 1e-6)


def test_the_symmetric_factor_is_the_polar_factor_at_any_grading():
    """``symmetric_factor(a)`` is symmetric, positive semi-definite, with ``P^T P = a^T a``: against the SVD's
    polar factor on random matrices, and on ``B D`` with ``D`` grading the columns by up to 1e-30 (a norm
    fitted on unit-free torques, mapped back to a mesh 1e30 across), column by column to its scale."""
    from milpgrasp.ellipsoid import symmetric_factor

    rng = np.random.default_rng(4)
    for _ in range(20):
        a = rng.normal(size=(6, 6))
        _, sv, vt = np.linalg.svd(a)
        np.testing.assert_allclose(symmetric_factor(a), (vt.T * sv) @ vt, atol=1e-12)
    for s in (1e-3, 1e-12, 1e-30):
        b = rng.normal(size=(6, 6))
        d = np.array([1.0, 1.0, 1.0, s, s, s])
        p = symmetric_factor(b * d)
        assert np.array_equal(p, p.T) and np.linalg.eigvalsh(p / np.sqrt(np.outer(d, d))).min() > 0
        np.testing.assert_allclose((p.T @ p) / np.outer(d, d), b.T @ b, rtol=1e-10, atol=1e-12)
