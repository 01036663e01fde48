"""The minimum-volume enclosing ellipsoid and the paper's "natural" wrench norm (Section 3).

Convention (the paper's eq. (7)-(8)): the ellipsoid is ``{w : ||A w - x_c|| <= 1}`` with
``A`` symmetric positive definite, and normalised coordinates are ``x = A w``, in which the
ellipsoid is the unit ball about ``x_c``. :func:`min_volume_ellipsoid` returns ``(A, center)``
with ``center = A^{-1} x_c`` in the original coordinates, i.e. ``||A (w - center)|| <= 1``;
:func:`normalized_center` gives ``x_c = A @ center`` and :func:`normalize` maps wrenches or
wrench bases to ``x = A w``.

Two methods compute the same ellipsoid:

* ``"khachiyan"`` (default): Khachiyan's first-order algorithm on the lifted points
  ``q_i = (x_i, 1)`` in numpy, started from the Kumar-Yildirim extreme points, with the
  Todd-Yildirim away ("drop") steps and rank-one updates of the inverse moment matrix; once a
  coarse gap (1e-2) is reached, Newton's method on the weights of the (small) support set
  finishes the job. Stops when ``omega_i <= (1 + tol) (dim + 1)`` for every point and
  ``omega_i >= (1 - tol) (dim + 1)`` on the support, which bounds the volume excess (about
  ``3 tol`` relative in practice).
* ``"cvxpy"``: ``maximize log_det(A)`` subject to ``||A x_i - b|| <= 1``, solved by Clarabel;
  the independent cross-check.

Both results are finally scaled so that every point satisfies ``||A (x - center)|| <= 1``
(up to floating-point rounding), whatever the solver tolerance.

Rank-deficient point sets (fewer than ``dim + 1`` affinely independent points, e.g. all
wrenches in one hyperplane) have no bounded-volume-minimising ellipsoid: they raise a
ValueError, unless ``regularize=eps > 0`` is given, in which case the minimum-volume
ellipsoid is computed within the points' affine hull and the flat directions get the
semi-axis ``eps`` times the largest in-hull semi-axis.
"""

from __future__ import annotations

import warnings

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validation import as_float_array, check_choice, check_int, check_real
from .tolerances import TOL

__all__ = ["min_volume_ellipsoid", "normalized_center", "normalize", "ellipsoid_contains"]

METHODS = ("khachiyan", "cvxpy")


def _right_singular(a: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The singular values of `a` (n, dim) and all `dim` right singular vectors (rows), without the
    (n, n) left ones: the SVD of the R factor of ``a``'s QR (the same singular values and vectors) when
    there are more rows than columns."""
    r = np.linalg.qr(a, mode="r") if a.shape[0] > a.shape[1] else a
    _, sing, vt = np.linalg.svd(r, full_matrices=True)
    return sing, vt


def symmetric_factor(a: NDArray[np.float64], *, sweeps: int = 60) -> NDArray[np.float64]:
    """The symmetric positive semi-definite ``P`` with ``P^T P = a^T a`` (the polar factor of square `a`:
    the same norm ``|a w| = |P w|``), to the relative accuracy of each singular value.

    By one-sided Jacobi rotations of the columns (``a V = U S``, ``P = V S V^T``): unlike a bidiagonalising
    SVD, it keeps the small singular values of a matrix whose columns differ in scale by many orders
    (``a = B D`` with ``B`` well conditioned, as a norm fitted on unit-free torques and mapped back to a
    mesh 1e30 units across; the SVD gave those singular values an error of about ``1e-16 max |a|``).
    """
    m = np.array(a, dtype=np.float64)
    n = m.shape[1]
    v = np.eye(n)
    for _ in range(sweeps):
        rotated = False
        for i in range(n - 1):
            for j in range(i + 1, n):
                alpha, beta = float(m[:, i] @ m[:, i]), float(m[:, j] @ m[:, j])
                gamma = float(m[:, i] @ m[:, j])
                if gamma == 0.0 or abs(gamma) <= 1e-15 * np.sqrt(alpha * beta):
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                t = np.copysign(1.0, zeta) / (abs(zeta) + np.hypot(1.0, zeta))
                c = 1.0 / np.hypot(1.0, t)
                rot = np.array([[c, c * t], [-c * t, c]])
                m[:, [i, j]] = m[:, [i, j]] @ rot
                v[:, [i, j]] = v[:, [i, j]] @ rot
        if not rotated:
            break
    sing = np.linalg.norm(m, axis=0)
    return _symmetrize((v * sing) @ v.T)


def min_volume_ellipsoid(
    points: ArrayLike,
    *,
    method: str = "khachiyan",
    tol: float = 1e-7,
    max_iter: int = 100_000,
    regularize: float | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Minimum-volume ellipsoid enclosing a point set.

    Parameters
    ----------
    points : (n_points, dim) float
        The points (task wrenches, or contact wrenches when no disturbances are known).
    method : {"khachiyan", "cvxpy"}, default "khachiyan"
        Khachiyan/Todd-Yildirim in numpy, or the log-det conic program solved by Clarabel.
    tol : float, default 1e-7
        Khachiyan's stopping tolerance ``epsilon`` (the ellipsoid inflated by ``1 + tol``
        contains the points before the final scaling); ignored by ``"cvxpy"``.
    max_iter : int, default 100000
        Iteration cap for ``"khachiyan"``; a RuntimeWarning is issued when it is reached
        (the returned ellipsoid still contains every point).
    regularize : float, optional
        For rank-deficient point sets only: the semi-axis of the flat directions, relative to
        the largest semi-axis within the affine hull. Without it such sets raise ValueError.

    Returns
    -------
    A : (dim, dim) float
        Symmetric positive definite shape matrix.
    center : (dim,) float
        Centre of the ellipsoid; ``||A @ (p - center)|| <= 1`` for every point ``p``.

    Examples
    --------
    >>> import numpy as np
    >>> pts = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 2.0], [0.0, -2.0]])
    >>> A, c = min_volume_ellipsoid(pts)
    >>> np.round(A, 4).tolist(), np.round(c, 6).tolist()
    ([[1.0, 0.0], [0.0, 0.5]], [0.0, 0.0])
    """
    pts = as_float_array(points, "points", ndim=2)
    n_points, dim = pts.shape
    if dim < 1:
        raise ValueError(f"`points` must have at least one coordinate, got shape {pts.shape}")
    if n_points == 0:
        raise ValueError("`points` must hold at least one point")
    method = check_choice(method, "method", METHODS)
    tol = check_real(tol, "tol", low=0.0, low_open=True)
    max_iter = check_int(max_iter, "max_iter", low=1)
    if regularize is not None:
        regularize = check_real(regularize, "regularize", low=0.0, low_open=True)

    # condition: translate to the mean, scale to unit spread
    mean = pts.mean(axis=0)
    centred = pts - mean
    scale = float(np.max(np.abs(centred)))
    if scale <= TOL.zero * max(1.0, float(np.max(np.abs(pts)))):
        raise ValueError("`points` must contain at least two distinct points (all points coincide)")
    centred = centred / scale

    # (the right singular vectors only: U would be n_points x n_points, 6.7 GiB for 30,000 points; vt is
    # completed to dim rows where there are fewer points than dimensions)
    sing, vt = _right_singular(centred)
    rank = int(np.sum(sing > TOL.rank * max(1.0, np.sqrt(n_points)) * sing[0]))
    if rank < dim:
        if regularize is None:
            raise ValueError(
                f"`points` span an affine subspace of dimension {rank} < {dim} (need at least dim+1 affinely "
                "independent points); pass `regularize=eps` to inflate the flat directions"
            )
        basis = vt[:rank].T  # (dim, rank): the affine hull's directions
        null = vt[rank:].T
        sub = centred @ basis
        a_sub, c_sub = _solve(sub, method, tol, max_iter)
        largest = 1.0 / float(np.min(np.linalg.eigvalsh(a_sub)))
        a_full = basis @ a_sub @ basis.T + null @ null.T / (regularize * largest)
        c_full = basis @ c_sub
    else:
        a_full, c_full = _solve(centred, method, tol, max_iter)

    A = _symmetrize(a_full) / scale
    center = mean + scale * c_full
    # guarantee containment up to rounding
    worst = float(np.max(np.linalg.norm((pts - center) @ A.T, axis=1)))
    if worst > 1.0:
        A = A / worst
    return A, center


def _symmetrize(a: NDArray[np.float64]) -> NDArray[np.float64]:
    return 0.5 * (a + a.T)


def _solve(pts: NDArray[np.float64], method: str, tol: float, max_iter: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(A, center) for a full-rank, well-scaled point set; A scaled for containment."""
    if method == "khachiyan":
        A, center = _khachiyan(pts, tol, max_iter)
    else:
        A, center = _cvxpy(pts)
    worst = float(np.max(np.linalg.norm((pts - center) @ A.T, axis=1)))
    return A / worst, center


def _sqrtm_psd(m: NDArray[np.float64]) -> NDArray[np.float64]:
    vals, vecs = np.linalg.eigh(_symmetrize(m))
    vals = np.maximum(vals, 0.0)
    return (vecs * np.sqrt(vals)) @ vecs.T


def _kumar_yildirim_start(pts: NDArray[np.float64]) -> NDArray[np.float64]:
    """Initial weights on at most 2 dim extreme points (Kumar and Yildirim, 2005).

    Along ``dim`` mutually orthogonal directions, each orthogonal to the differences of the
    extreme pairs found so far, take the two extreme points; the pairs are affinely
    independent, so the initial moment matrix is nonsingular. Starting from them, rather than
    from uniform weights, spares thousands of away steps on interior points.
    """
    n_points, dim = pts.shape
    chosen: list[int] = []
    span = np.zeros((0, dim))
    for _ in range(dim):
        # the coordinate axis with the largest residual orthogonal to the current span
        resid = np.eye(dim) - span.T @ span
        b = resid[int(np.argmax(np.linalg.norm(resid, axis=0)))]
        proj = pts @ b
        hi, lo = int(np.argmax(proj)), int(np.argmin(proj))
        chosen.extend((hi, lo))
        diff = pts[hi] - pts[lo]
        diff = diff - span.T @ (span @ diff)
        norm = np.linalg.norm(diff)
        if norm > 0:
            span = np.vstack([span, diff / norm])
    u = np.zeros(n_points)
    u[np.unique(chosen)] = 1.0
    return u / u.sum()


def _omega(q: NDArray[np.float64], u: NDArray[np.float64]) -> tuple[NDArray[np.floating], NDArray[np.float64]]:
    x = (q * u[:, None]).T @ q
    xinv = np.linalg.inv(_symmetrize(x))
    return xinv, np.einsum("ij,jk,ik->i", q, xinv, q)


def _away_steps(q: NDArray[np.float64], u: NDArray[np.float64], tol: float, budget: int) -> tuple[NDArray[np.float64], bool, int]:
    """Khachiyan / Todd-Yildirim coordinate steps (forward and away) until the gap is <= tol.

    Returns ``(u, converged, iterations)``. The inverse moment matrix and the ``omega_i``
    are updated by rank-one formulas and refreshed every 200 steps.
    """
    lifted = q.shape[1]
    # both set at it == 0
    xinv: NDArray[np.floating] = np.empty((0, 0))
    omega: NDArray[np.float64] = np.empty(0)
    for it in range(budget):
        if it % 200 == 0:
            xinv, omega = _omega(q, u)
        j = int(np.argmax(omega))
        kappa = omega[j]
        om_active = np.where(u > 0, omega, np.inf)
        low = int(np.argmin(om_active))
        lam = om_active[low]
        up_gap = kappa / lifted - 1.0
        down_gap = 1.0 - lam / lifted
        if up_gap <= tol and down_gap <= tol:
            return u, True, it
        if up_gap >= down_gap:
            idx, om = j, kappa
            tau = (om / lifted - 1.0) / (om - 1.0)
        else:
            idx, om = low, lam
            tau = (om / lifted - 1.0) / (om - 1.0)  # negative: an away step
            if u[idx] < 1.0:
                tau = max(tau, -u[idx] / (1.0 - u[idx]))
            if tau == 0.0:
                return u, False, it
        # X <- (1 - tau) X + tau q q^T, and the matching rank-one updates
        beta = tau / (1.0 - tau)
        xq = xinv @ q[idx]
        g = q @ xq
        denom = 1.0 + beta * om
        xinv = (xinv - (beta / denom) * np.outer(xq, xq)) / (1.0 - tau)
        omega = (omega - (beta / denom) * g * g) / (1.0 - tau)
        u *= 1.0 - tau
        u[idx] += tau
        if u[idx] < 1e-14:
            u[idx] = 0.0
    return u, False, budget


def _newton_polish(q: NDArray[np.float64], u: NDArray[np.float64], tol: float, max_steps: int = 60) -> NDArray[np.float64]:
    """Newton's method on log det X(u) over the weights of the current support (simplex, u >= 0).

    The support of the optimal design is small (at most (d+1)(d+2)/2 points), so once the
    coordinate steps have (nearly) found it, a few Newton steps on those weights converge
    quadratically where the coordinate steps converge linearly. Weights that reach zero with
    a descent direction pointing below zero are fixed at zero (an active-set method); the
    caller re-checks the optimality gap over all points.
    """
    lifted = q.shape[1]
    _, omega = _omega(q, u)
    support = np.flatnonzero((u > 0) | (omega >= lifted))
    qs = q[support]
    us = u[support].copy()
    free = np.ones(support.size, dtype=bool)

    def objective(w: NDArray[np.float64]) -> float:
        sign, logdet = np.linalg.slogdet((qs * w[:, None]).T @ qs)
        return logdet if sign > 0 else -np.inf

    f = objective(us)
    for _ in range(max_steps):
        xinv = np.linalg.inv(_symmetrize((qs * us[:, None]).T @ qs))
        k = qs @ xinv @ qs.T
        om = np.diag(k)
        live = us > 0
        if np.all(np.abs(om[live] / lifted - 1.0) <= 0.1 * tol) and np.all(om[~live] <= lifted * (1 + 0.1 * tol)):
            break
        idx = np.flatnonzero(free)
        s = idx.size
        kkt = np.ones((s + 1, s + 1))
        kkt[s, s] = 0.0
        kkt[:s, :s] = k[np.ix_(idx, idx)] ** 2
        rhs = np.zeros(s + 1)
        rhs[:s] = om[idx]
        delta = np.linalg.lstsq(kkt, rhs, rcond=None)[0][:s]
        blocked = (us[idx] <= 0) & (delta < 0)
        if np.any(blocked):
            free[idx[blocked]] = False
            continue
        neg = delta < 0
        ratios = np.where(neg, us[idx] / np.where(neg, -delta, 1.0), np.inf)
        hit = int(np.argmin(ratios))
        t_max = float(ratios[hit])
        t = min(1.0, t_max)
        while t > 1e-12:
            trial = us.copy()
            trial[idx] += t * delta
            if t == t_max:
                trial[idx[hit]] = 0.0
            trial = np.maximum(trial, 0.0)
            trial /= trial.sum()
            f_trial = objective(trial)
            if f_trial >= f - 1e-14 * abs(f):
                break
            t *= 0.5
        else:
            break
        us, f = trial, f_trial
    out = np.zeros_like(u)
    out[support] = us
    return out


def _khachiyan(pts: NDArray[np.float64], tol: float, max_iter: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    n_points, dim = pts.shape
    q = np.hstack([pts, np.ones((n_points, 1))])  # lifted points, (N, d+1)
    u = _kumar_yildirim_start(pts)
    used = 0
    converged = False
    coarse = max(tol, 1e-2)
    while used < max_iter:
        u, converged, it = _away_steps(q, u, coarse, max_iter - used)
        used += it
        if coarse == tol and converged:
            break
        if converged:  # near the optimum: identify the support, polish, check the full gap
            u = _newton_polish(q, u, tol)
            u, converged, it = _away_steps(q, u, tol, min(50, max_iter - used))
            used += it
            if converged:
                break
            coarse = max(tol, coarse * 0.1)
        elif it == 0 or used >= max_iter:
            break
    if not converged:
        warnings.warn(
            f"min_volume_ellipsoid: Khachiyan stopped after max_iter={max_iter} iterations before reaching "
            f"tol={tol}; the ellipsoid contains the points but may be larger than the minimum",
            RuntimeWarning,
            stacklevel=4,
        )
    center = u @ pts
    diff = pts - center
    sigma = (diff * u[:, None]).T @ diff
    shape = np.linalg.inv(_symmetrize(sigma)) / dim  # (x-c)^T shape (x-c) <= 1 (approximately)
    return _sqrtm_psd(shape), center


def _cvxpy(pts: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    import cvxpy as cp

    n_points, dim = pts.shape
    a = cp.Variable((dim, dim), PSD=True)
    b = cp.Variable(dim)
    residual = pts @ a - np.ones((n_points, 1)) @ cp.reshape(b, (1, dim), order="C")
    prob = cp.Problem(cp.Maximize(cp.log_det(a)), [cp.norm(residual, 2, axis=1) <= 1])
    try:
        prob.solve(solver=cp.CLARABEL)
    except cp.error.SolverError as exc:  # pragma: no cover - depends on the solver build
        raise RuntimeError(f"min_volume_ellipsoid(method='cvxpy'): Clarabel failed ({exc})") from None
    if prob.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or a.value is None:
        raise RuntimeError(f"min_volume_ellipsoid(method='cvxpy'): solver status {prob.status!r}")
    A = _symmetrize(np.asarray(a.value))
    vals, vecs = np.linalg.eigh(A)
    A = (vecs * np.maximum(vals, 1e-12 * vals.max())) @ vecs.T
    center = np.linalg.solve(A, np.asarray(b.value))
    return A, center


def normalized_center(A: ArrayLike, center: ArrayLike) -> NDArray[np.float64]:
    """The disturbance centre in normalised coordinates, ``x_c = A @ center``.

    Parameters
    ----------
    A : (dim, dim) float
    center : (dim,) float

    Returns
    -------
    x_c : (dim,) float
        The ellipsoid is ``{w : ||A w - x_c|| <= 1}``.
    """
    A = as_float_array(A, "A", ndim=2)
    if A.shape[0] != A.shape[1]:
        raise ValueError(f"`A` must be a square matrix, got shape {A.shape}")
    center = as_float_array(center, "center", shape=(A.shape[0],))
    return A @ center


def normalize(wrenches: ArrayLike, A: ArrayLike) -> NDArray[np.float64]:
    """Map wrenches (or wrench bases) to normalised coordinates ``x = A w``.

    Parameters
    ----------
    wrenches : (k, dim) or (k, dim, m) float
        Wrench vectors (rows), or per-contact bases whose columns are wrenches.
    A : (dim, dim) float

    Returns
    -------
    normalised : same shape as `wrenches`
    """
    A = as_float_array(A, "A", ndim=2)
    if A.shape[0] != A.shape[1]:
        raise ValueError(f"`A` must be a square matrix, got shape {A.shape}")
    dim = A.shape[0]
    w = as_float_array(wrenches, "wrenches", ndim=(2, 3))
    if w.shape[1] != dim:
        raise ValueError(f"`wrenches` must have {dim} rows per wrench (axis 1), got shape {w.shape}")
    if w.ndim == 2:
        return w @ A.T
    return np.einsum("ab,kbm->kam", A, w)


def ellipsoid_contains(A: ArrayLike, center: ArrayLike, points: ArrayLike, *, tol: float = 1e-9) -> NDArray[np.bool_]:
    """Boolean mask: which points satisfy ``||A (p - center)|| <= 1 + tol``.

    Parameters
    ----------
    A : (dim, dim) float
    center : (dim,) float
    points : (n_points, dim) float
    tol : float, default 1e-9

    Returns
    -------
    inside : (n_points,) bool
    """
    A = as_float_array(A, "A", ndim=2)
    center = as_float_array(center, "center", shape=(A.shape[0],))
    pts = as_float_array(points, "points", shape=(None, A.shape[0]))
    return np.linalg.norm((pts - center) @ A.T, axis=1) <= 1.0 + tol
