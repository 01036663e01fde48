"""The support function of a vehicle's wrench set, by three back ends.

With tensions ``t >= 0`` and a thrust budget of one per vehicle, the vehicle's wrench set
is (eq. 28-30) ``W = { sum_i t_i w_i : t >= 0, ||sum_i t_i f_i|| <= 1 }`` with the rope
wrenches ``w_i`` and directions ``f_i`` of :mod:`milpgrasp.towing.ropes`.

**Support function.** For a direction ``y`` write ``g_i = y . w_i`` and ``F = [f_1 .. f_R]``
(3 x R). Then ``h_W(y) = max { g^T t : t >= 0, ||F t|| <= 1 }``. For any ``u`` in R^3 with
``F^T u >= g`` and any feasible ``t``, ``g^T t <= u^T F t <= ||u||``; the primal has a
strictly feasible point, so conic duality is tight and

    h_W(y) = min { ||u|| : F^T u >= g },

the distance from the origin to the polyhedron ``P = {u : f_i . u >= g_i}`` in R^3.
Its minimiser is the projection of the origin onto the affine hull of some active set of
at most three linearly independent rope directions (conic Caratheodory applied to the
KKT condition ``u = F_A lambda``, ``lambda >= 0``), so ``h`` is exactly the smallest norm
among the *feasible* points ``u_A = pinv(F_A^T) g_A`` over the subsets ``A`` of at most
three independent ropes (plus ``u = 0`` when ``g <= 0``). That enumeration is
:func:`rope_support` with ``method="exact"``; it is vectorised over directions and
vehicles and holds for every ``R`` (collinear ropes, ``R = 1``, ``R > 3``). Every point of
``P`` has ``||u|| >= f_i . u >= g_i``, so ``max(g, 0)`` is a lower bound; it is attained
by the single-rope candidate of the largest gain for most entries, and only the others go
on to pairs and triples. For ``R <= 3``
independent ropes it is the closed form ``h = ||Proj_K(F^{-T} g)||`` with ``K`` the cone
spanned by the ropes (the subsets are the faces of ``K``). ``method="nnls"`` solves the
same least-distance problem per entry through Lawson and Hanson's reduction to a
non-negative least-squares problem (``scipy.optimize.nnls``), and ``method="conic"``
solves the primal second-order cone programme with Clarabel, many directions and
vehicles batched into one block-diagonal solve: the independent reference.

The set is bounded exactly when no non-zero ``t >= 0`` has ``F t = 0`` (ropes pulling
against each other from one vehicle would otherwise carry unbounded tension).
"""

from __future__ import annotations

from itertools import combinations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import as_float_array, check_choice, check_int, check_real
from ..tolerances import TOL
from .ropes import rope_wrenches

__all__ = ["SUPPORT_METHODS", "rope_support", "vehicle_support"]

SUPPORT_METHODS: tuple[str, ...] = ("exact", "nnls", "conic")


def _as_gains_forces(gains: ArrayLike, forces: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64], bool]:
    forces = as_float_array(forces, "forces", ndim=(2, 3))
    single = forces.ndim == 2
    if single:
        forces = forces[None]
    if forces.shape[1] != 3 or forces.shape[2] == 0:
        raise ValueError(f"`forces` must have shape (n_vehicles, 3, R) with R >= 1 ropes, got {forces.shape}")
    n, _, n_ropes = forces.shape
    norms = np.linalg.norm(forces, axis=1)
    if np.any(np.abs(norms - 1.0) > TOL.unit_rope):
        raise ValueError("`forces` columns must be unit rope directions")
    gains = as_float_array(gains, "gains", ndim=(2, 3))
    if gains.ndim == 2:
        if not single:
            gains = np.broadcast_to(gains, (n,) + gains.shape)
        else:
            gains = gains[None]
    if gains.shape[0] != n or gains.shape[2] != n_ropes:
        raise ValueError(
            f"`gains` must have shape (n_vehicles, n_directions, R) = ({n}, *, {n_ropes}) to match `forces`, "
            f"got {gains.shape}"
        )
    return np.ascontiguousarray(gains), forces, single


def _pinv_stack(m: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Pseudo-inverses of a stack of full-row-rank (s, 3) matrices, and a usable-rank mask."""
    u, s, vt = np.linalg.svd(m, full_matrices=False)  # (n, s, s), (n, s), (n, s, 3)
    ok = s[:, -1] > TOL.support_rank
    inv = np.where(ok[:, None], 1.0 / np.where(s > 0, s, 1.0), 0.0)
    return np.einsum("nka,na,nba->nkb", vt.transpose(0, 2, 1), inv, u), ok


def _exact(gains: NDArray[np.float64], forces: NDArray[np.float64]) -> NDArray[np.float64]:
    """Vectorised active-set enumeration of ``min ||u|| s.t. F^T u >= g`` (see the module notes).

    Every point of the polyhedron has ``||u|| >= f_i . u >= g_i``, so ``max(g, 0)`` is a
    lower bound, attained when the single-rope candidate ``u = g_i f_i`` of the largest
    gain is feasible (most entries). Pairs and triples are enumerated for the rest only.
    """
    n, m, n_ropes = gains.shape
    g = np.ascontiguousarray(np.moveaxis(gains, 2, 0))  # (R, n, m): operations act on (n, m) planes
    tol = TOL.support_feasibility * (1.0 + np.abs(g).max(axis=0))
    lower = g - tol  # F^T u >= g - tol
    floor = np.maximum(g.max(axis=0), 0.0)
    best = np.where(np.all(g <= tol, axis=0), 0.0, np.inf)
    gram = np.einsum("nki,nkj->nij", forces, forces)  # f_i . f_j
    for i in range(n_ropes):  # u = g_i f_i
        feasible = np.ones((n, m), dtype=bool)
        for r in range(n_ropes):
            if r != i:
                feasible &= g[i] * gram[:, i, r, None] >= lower[r]
        np.minimum(best, np.where(feasible, np.abs(g[i]), np.inf), out=best)
    todo = best > floor + tol
    if n_ropes >= 2 and todo.any():
        veh, col = np.nonzero(todo)
        gt, lt, bt = g[:, veh, col], lower[:, veh, col], best[veh, col]
        ft = forces[veh]  # (N, 3, R)
        for size in range(2, min(3, n_ropes) + 1):
            for subset in combinations(range(n_ropes), size):
                idx = list(subset)
                pinv, ok = _pinv_stack(forces[:, :, idx].transpose(0, 2, 1))  # (n, 3, s)
                if not ok.any():
                    continue
                p = pinv[veh]
                # u = pinv(F_A^T) g_A, the projection of the origin onto {f_i . u = g_i, i in A}
                u = [sum(p[:, a, b] * gt[i] for b, i in enumerate(idx)) for a in range(3)]
                feasible = ok[veh].copy()
                for r in range(n_ropes):
                    if r not in subset:  # the active ropes hold with equality by construction
                        feasible &= ft[:, 0, r] * u[0] + ft[:, 1, r] * u[1] + ft[:, 2, r] * u[2] >= lt[r]
                norm = np.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2])
                np.minimum(bt, np.where(feasible, norm, np.inf), out=bt)
        best[veh, col] = bt
    missing = ~np.isfinite(best)
    if missing.any():  # numerically degenerate entries (or an unbounded set): the NNLS route
        v_idx, j_idx = np.nonzero(missing)
        for v, j in zip(v_idx, j_idx):
            best[v, j] = _ldp_one(gains[v, j], forces[v])
    return best


def _ldp_one(g: NDArray[np.float64], f: NDArray[np.float64]) -> float:
    """``min ||u|| s.t. f^T u >= g`` by Lawson and Hanson's LDP -> NNLS reduction."""
    from scipy.optimize import nnls

    scale = float(np.abs(g).max())
    if scale == 0.0:
        return 0.0
    g = g / scale  # h is positively homogeneous; the reduction is accurate for |g| ~ 1
    e = np.vstack([f, g[None, :]])  # (4, R)
    target = np.zeros(4)
    target[3] = 1.0
    z, _ = nnls(e, target, maxiter=50 * max(e.shape[1], 4))
    r = e @ z - target
    if np.linalg.norm(r) <= TOL.ldp_residual:
        return np.inf  # the constraints are inconsistent: the wrench set is unbounded
    return scale * float(np.linalg.norm(r[:3]) / abs(r[3]))


def _nnls(gains: NDArray[np.float64], forces: NDArray[np.float64]) -> NDArray[np.float64]:
    n, m, _ = gains.shape
    out = np.empty((n, m))
    for v in range(n):
        for j in range(m):
            out[v, j] = _ldp_one(gains[v, j], forces[v])
    return out


def _conic(gains: NDArray[np.float64], forces: NDArray[np.float64], *, batch_size: int, tol: float) -> NDArray[np.float64]:
    import clarabel
    import scipy.sparse as sp

    n, m, n_ropes = gains.shape
    g_all = gains.reshape(n * m, n_ropes)
    f_all = np.repeat(forces, m, axis=0)  # (n*m, 3, R)
    out = np.empty(n * m)
    for start in range(0, n * m, batch_size):
        stop = min(start + batch_size, n * m)
        g = g_all[start:stop]
        f = f_all[start:stop]
        pairs = stop - start
        nvar = pairs * n_ropes
        # nonnegative rows: -t + s = 0, s >= 0; cone rows per pair: (1, F t) in SOC(4)
        rows_nn = np.arange(nvar)
        p_idx, a_idx, r_idx = np.meshgrid(np.arange(pairs), np.arange(3), np.arange(n_ropes), indexing="ij")
        rows_soc = nvar + 4 * p_idx + 1 + a_idx
        cols_soc = p_idx * n_ropes + r_idx
        vals_soc = -f[p_idx, a_idx, r_idx]
        rows = np.concatenate([rows_nn, rows_soc.ravel()])
        cols = np.concatenate([rows_nn, cols_soc.ravel()])
        vals = np.concatenate([-np.ones(nvar), vals_soc.ravel()])
        a_mat = sp.csc_matrix((vals, (rows, cols)), shape=(nvar + 4 * pairs, nvar))
        b = np.zeros(nvar + 4 * pairs)
        b[nvar + 4 * np.arange(pairs)] = 1.0
        p_mat = sp.csc_matrix((nvar, nvar))
        cones = [clarabel.NonnegativeConeT(nvar)] + [clarabel.SecondOrderConeT(4)] * pairs
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        settings.tol_gap_abs = tol
        settings.tol_gap_rel = tol
        settings.tol_feas = tol
        solver = clarabel.DefaultSolver(p_mat, -g.ravel(), a_mat, b, cones, settings)
        sol = solver.solve()
        status = str(sol.status)
        if status not in ("Solved", "AlmostSolved"):
            raise RuntimeError(f"Clarabel did not solve the support programme: status {status}")
        t = np.maximum(np.asarray(sol.x).reshape(pairs, n_ropes), 0.0)
        thrust = np.linalg.norm(np.einsum("par,pr->pa", f, t), axis=1)
        out[start:stop] = np.maximum(np.einsum("pr,pr->p", g, t) / np.maximum(thrust, 1.0), 0.0)
    return out.reshape(n, m)


def _unbounded_vehicles(forces: NDArray[np.float64]) -> list[int]:
    """Indices of vehicles whose ropes admit t >= 0, t != 0 with F t = 0 (unbounded set)."""
    bad = []
    for v in range(forces.shape[0]):
        if not np.isfinite(_ldp_one(np.ones(forces.shape[2]), forces[v])):
            bad.append(v)
    return bad


def rope_support(
    gains: ArrayLike, forces: ArrayLike, *, method: str = "exact", batch_size: int = 4096, tol: float = 1e-10
) -> NDArray[np.float64]:
    """Support ``h(g) = max { g^T t : t >= 0, ||F t|| <= 1 }`` for many gains and vehicles.

    Parameters
    ----------
    gains : (n_vehicles, n_directions, R) or (n_directions, R) float
        ``gains[v, j, i] = y_j . w_i`` for rope ``i`` of vehicle ``v`` (a 2-D array is
        shared by every vehicle).
    forces : (n_vehicles, 3, R) or (3, R) float
        Unit rope directions ``F`` of each vehicle (columns).
    method : {"exact", "nnls", "conic"}, default "exact"
        ``"exact"``: vectorised enumeration of the active sets of the dual least-distance
        problem ``min ||u|| s.t. F^T u >= g`` (see the module notes); ``"nnls"``: the same
        problem per entry through ``scipy.optimize.nnls`` (Lawson-Hanson LDP); ``"conic"``:
        the primal SOCP in Clarabel, ``batch_size`` (vehicle, direction) pairs per solve.
    batch_size : int, default 4096
        Pairs per Clarabel solve (``"conic"`` only).
    tol : float, default 1e-10
        Clarabel's gap and feasibility tolerances (``"conic"`` only).

    Returns
    -------
    support : (n_vehicles, n_directions) or (n_directions,) float
        Non-negative support values (1-D when `forces` is a single ``(3, R)`` matrix).

    Raises
    ------
    ValueError
        When some vehicle's ropes pull against each other (``F t = 0`` for some non-zero
        ``t >= 0``): its wrench set is unbounded.

    Examples
    --------
    >>> import numpy as np
    >>> f = np.array([[0.0], [0.0], [1.0]])          # one vertical rope
    >>> rope_support(np.array([[2.0], [-1.0]]), f).tolist()
    [2.0, 0.0]
    """
    method = check_choice(method, "method", SUPPORT_METHODS)
    gains, forces, single = _as_gains_forces(gains, forces)
    bad = _unbounded_vehicles(forces)
    if bad:
        raise ValueError(
            f"`forces` of vehicle(s) {bad[:5]} pull against each other (some tensions t >= 0, t != 0 give "
            "zero thrust): the wrench set is unbounded; rope directions must lie in an open half-space"
        )
    out: NDArray[np.float64]
    if gains.shape[1] == 0:
        out = np.zeros((forces.shape[0], 0))
    elif method == "exact":
        # blocks of about 2**16 entries keep the working planes in cache
        per = max(1, (1 << 16) // gains.shape[1])
        out = np.empty(gains.shape[:2])
        for start in range(0, gains.shape[0], per):
            out[start : start + per] = _exact(gains[start : start + per], forces[start : start + per])
    elif method == "nnls":
        out = _nnls(gains, forces)
    else:
        batch_size = check_int(batch_size, "batch_size", low=1)
        tol = check_real(tol, "tol", low=0.0, low_open=True)
        out = _conic(gains, forces, batch_size=batch_size, tol=tol)
    return out[0] if single else out


def vehicle_support(directions: ArrayLike, positions: ArrayLike, points: ArrayLike, *, A: ArrayLike | None = None,
                    method: str = "exact", min_rope_elevation: float = 0.0, batch_size: int = 4096,
                    tol: float = 1e-10, chunk: int = 2_000_000) -> NDArray[np.float64]:
    """Support table ``h_{A W_v}(y_j)`` of the vehicles' wrench sets, in normalised coordinates.

    Parameters
    ----------
    directions : (n_directions, 6) float
        Directions ``y_j`` (normalised wrench coordinates); need not be unit.
    positions : (n_vehicles, 3) float
        Vehicle positions.
    points : (R, 3) float
        Attachment points (every vehicle is tied to every point).
    A : (6, 6) float, optional
        The natural norm's shape matrix (normalised wrenches are ``x = A w``); the identity
        by default. ``h_{A W}(y) = h_W(A^T y)``: the rope wrenches become ``A w_i``, the
        thrust budget is unchanged.
    method : {"exact", "nnls", "conic"}, default "exact"
        See :func:`rope_support`.
    min_rope_elevation : float, default 0.0
        See :func:`rope_directions`.
    batch_size, tol : see :func:`rope_support` (``"conic"`` only).
    chunk : int, default 2000000
        Upper bound on ``n_vehicles x n_directions x R`` evaluated at once (memory).

    Returns
    -------
    support : (n_directions, n_vehicles) float
        ``support[j, v] = h_{A W_v}(y_j)``.
    """
    y = as_float_array(directions, "directions", ndim=2)
    if y.shape[1] != 6:
        raise ValueError(f"`directions` must have shape (n_directions, 6), got {y.shape}")
    w = rope_wrenches(positions, points, min_rope_elevation=min_rope_elevation)  # (n, 6, R)
    f = w[:, :3, :]
    if A is not None:
        A = as_float_array(A, "A", shape=(6, 6))
        w = np.einsum("ab,nbr->nar", A, w)
    chunk = check_int(chunk, "chunk", low=1)
    n, _, n_ropes = w.shape
    per = max(1, chunk // max(1, y.shape[0] * n_ropes))
    out = np.empty((y.shape[0], n))
    for start in range(0, n, per):
        stop = min(n, start + per)
        gains = np.einsum("jd,ndr->njr", y, w[start:stop])
        out[:, start:stop] = rope_support(gains, f[start:stop], method=method, batch_size=batch_size, tol=tol).T
    return out
