"""Towing a payload with aerial vehicles (the paper's Section 8).

A vehicle hovering at position ``q`` is tied by ``R`` taut ropes to attachment points
``r_i`` of the payload (payload frame, origin at the payload's centre of mass). Rope ``i``
pulls the payload towards the vehicle along the unit direction

    f_i = (q - r_i) / ||q - r_i||,

and a unit tension in it applies the wrench (force, torque about the centre of mass)

    w_i = (f_i, r_i x f_i).

The paper prints the torque as ``f_i x r_i``; that is the negative of the moment of the
force about the centre of mass (the virtual power of a force ``f`` at ``r`` under an
angular velocity ``omega`` is ``f . (omega x r) = omega . (r x f)``), so this module uses
``r_i x f_i`` and its tests keep a check that fails on the printed sign.

With tensions ``t >= 0`` and a thrust budget of one per vehicle, the vehicle's wrench set
is (eq. 28-30)

    W = { sum_i t_i w_i : t >= 0, ||sum_i t_i f_i|| <= 1 }.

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

**Taut configurations.** A configuration is *taut* when the vehicle is strictly above
every attachment point it is tied to, by a rope elevation angle
``asin(f_i . e_z) > min_rope_elevation`` (default 0): a hovering vehicle can keep such a
rope taut by pulling, while a vehicle level with or below a point could only hold it taut
by pulling down or sideways. Taut configurations have bounded wrench sets (every ``f_i``
has a positive vertical component). Anything else is refused with a ValueError.

**Selection.** Candidate positions lie on a hemisphere of radius ``rho`` about the centre
of mass (:func:`candidate_positions`, rings by elevation). The vehicles must supply the
load wrench ``w_load`` (:func:`load_wrench`: the weight ``m g`` lifted at the centre of
mass plus expected inertial loads) and resist disturbances around it. The natural norm is
the minimum-volume ellipsoid ``||A (w - center)|| <= 1`` of the expected disturbance
wrenches (:func:`disturbance_wrenches`: by default the load plus ``+-force_scale`` along
each force axis and ``+-torque_scale`` about each torque axis). In normalised coordinates
``x = A w`` a vehicle's set is ``A W`` with ``h_{A W}(y) = h_W(A^T y)``, i.e. the rope
wrenches become ``A w_i`` while the thrust budget ``||F t|| <= 1`` is unchanged, and the
centre is ``x_c = A center``. The table is ``support[j, i] = h_{A W_i}(y_j)`` with
``offset[j] = y_j . x_c`` and the metric is ``"qinf"`` (each vehicle has its own thrust
budget: a Minkowski sum). :func:`plan` builds it and selects ``k`` vehicles.

**Ties and cuts.** No rope can push down, so in the straight-down direction every vehicle's
support is 0 and every selection gets the same value (the weight over the downward
disturbance): for light loads that row caps every margin alike. :func:`plan` selects on the
rows that tell selections apart (:func:`indifferent_rows` dropped; an optimum of the reduced
table is an optimum of the full one) and re-evaluates on the full table. It then checks
exactly, without direction sampling, that the chosen vehicles can supply the load
(:func:`lift_capacity`); when they cannot, the dual direction separating the load from
their wrench sets is added to the table and the selection repeats.

All forces are in units of one vehicle's maximum thrust: ``k`` vehicles can never lift a
weight above ``k``.
"""

import warnings
from dataclasses import dataclass, field
from itertools import combinations

import numpy as np

from ._validation import as_float_array, check_bool, check_choice, check_int, check_real

__all__ = [
    "LiftWarning",
    "SUPPORT_METHODS",
    "LAYOUTS",
    "attachment_points",
    "rope_directions",
    "rope_wrenches",
    "rope_support",
    "vehicle_support",
    "candidate_positions",
    "elevation_angles",
    "load_wrench",
    "disturbance_wrenches",
    "lift_capacity",
    "TowingGeometry",
    "TowingPlan",
    "towing_problem",
    "plan",
    "plan_from_problem",
    "indifferent_rows",
    "plot_arrangements",
]

SUPPORT_METHODS = ("exact", "nnls", "conic")
LAYOUTS = ("corners", "center", "pair", "triangle")

_DEFAULT_SIZE = (2.0, 1.2, 0.8)
_FEAS_TOL = 1e-9  # relative slack on F^T u >= g in the exact enumeration
_RANK_TOL = 1e-9  # smallest singular value of a usable active set (rope directions are unit)


class LiftWarning(UserWarning):
    """The chosen vehicles cannot hold the load (negative margin or lift capacity below 1)."""


# ----------------------------------------------------------------------------------------
# geometry: attachment points, ropes, rope wrenches
# ----------------------------------------------------------------------------------------
def attachment_points(layout="corners", *, size=_DEFAULT_SIZE):
    """Attachment points on the top face of a box-shaped payload centred at its COM.

    Parameters
    ----------
    layout : {"corners", "center", "pair", "triangle"}, default "corners"
        ``"corners"``: the four top corners; ``"center"``: the centre of the top face (one
        rope per vehicle); ``"pair"``: the midpoints of the two short top edges;
        ``"triangle"``: three points, one at the middle of a long top edge and two at the
        opposite corners.
    size : (3,) float, default (2.0, 1.2, 0.8)
        Edge lengths of the box along x, y, z.

    Returns
    -------
    points : (R, 3) float
        Attachment points in the payload frame (origin at the centre of mass).

    Examples
    --------
    >>> attachment_points("pair", size=(2.0, 1.0, 1.0)).tolist()
    [[-1.0, 0.0, 0.5], [1.0, 0.0, 0.5]]
    """
    layout = check_choice(layout, "layout", LAYOUTS)
    size = as_float_array(size, "size", shape=(3,))
    if np.any(size <= 0):
        raise ValueError(f"`size` must hold three positive edge lengths, got {size.tolist()}")
    a, b, c = size / 2
    if layout == "corners":
        pts = [[-a, -b, c], [a, -b, c], [a, b, c], [-a, b, c]]
    elif layout == "center":
        pts = [[0.0, 0.0, c]]
    elif layout == "pair":
        pts = [[-a, 0.0, c], [a, 0.0, c]]
    else:
        pts = [[0.0, b, c], [-a, -b, c], [a, -b, c]]
    return np.array(pts, dtype=np.float64)


def _as_points(points, name="points"):
    pts = as_float_array(points, name, ndim=2)
    if pts.shape[1] != 3:
        raise ValueError(f"`{name}` must have shape (R, 3), got {pts.shape}")
    if pts.shape[0] == 0:
        raise ValueError(f"`{name}` must hold at least one attachment point (zero ropes), got shape {pts.shape}")
    return pts


def _as_positions(positions, name="positions", *, distinct=True):
    pos = as_float_array(positions, name, ndim=(1, 2))
    if pos.ndim == 1:
        pos = pos[None, :]
    if pos.shape[1] != 3 or pos.shape[0] == 0:
        raise ValueError(f"`{name}` must have shape (n, 3) with n >= 1, got {pos.shape}")
    if distinct and pos.shape[0] > 1:
        order = np.lexsort(pos.T[::-1])
        srt = pos[order]
        scale = max(1.0, float(np.abs(pos).max()))
        close = np.all(np.abs(np.diff(srt, axis=0)) <= 1e-12 * scale, axis=1)
        if np.any(close):
            first = int(np.flatnonzero(close)[0])
            i, j = sorted((int(order[first]), int(order[first + 1])))
            raise ValueError(f"`{name}` rows {i} and {j} coincide ({pos[i].tolist()}): vehicle positions must be distinct")
    return pos


def rope_directions(positions, points, *, min_rope_elevation=0.0):
    """Unit rope directions ``f_i = (q - r_i) / ||q - r_i||`` for every vehicle and rope.

    Parameters
    ----------
    positions : (n_vehicles, 3) float
        Vehicle positions (a single ``(3,)`` position is accepted).
    points : (R, 3) float
        Attachment points, each tied by one rope to every vehicle.
    min_rope_elevation : float, default 0.0
        Smallest allowed rope elevation angle (radians) above the horizontal. A rope at or
        below it is slack: the vehicle is not strictly above that attachment point.

    Returns
    -------
    forces : (n_vehicles, 3, R) float
        Column ``i`` of ``forces[v]`` is the unit pull of rope ``i`` of vehicle ``v``.

    Raises
    ------
    ValueError
        When a vehicle coincides with an attachment point or some rope is slack.
    """
    pos = _as_positions(positions, distinct=False)
    pts = _as_points(points)
    min_rope_elevation = check_real(min_rope_elevation, "min_rope_elevation", low=0.0, high=np.pi / 2, high_open=True)
    d = pos[:, None, :] - pts[None, :, :]  # (n, R, 3)
    length = np.linalg.norm(d, axis=2)
    scale = max(1.0, float(np.abs(pos).max()), float(np.abs(pts).max()))
    if np.any(length <= 1e-12 * scale):
        v, i = np.argwhere(length <= 1e-12 * scale)[0]
        raise ValueError(f"`positions` row {v} coincides with attachment point {i} of `points`: the rope has no direction")
    f = d / length[:, :, None]
    sin_min = np.sin(min_rope_elevation)
    slack = f[:, :, 2] <= sin_min + 1e-12
    if np.any(slack):
        v, i = np.argwhere(slack)[0]
        elev = np.degrees(np.arcsin(np.clip(f[v, i, 2], -1, 1)))
        raise ValueError(
            f"`positions` row {v} {pos[v].tolist()} is slack: rope {i} to attachment point {pts[i].tolist()} "
            f"rises at {elev:.3g} deg, not above `min_rope_elevation`={np.degrees(min_rope_elevation):.3g} deg "
            "(a vehicle must be strictly above every attachment point it is tied to)"
        )
    return np.ascontiguousarray(f.transpose(0, 2, 1))


def rope_wrenches(positions, points, *, min_rope_elevation=0.0):
    """Wrenches per unit tension ``w_i = (f_i, r_i x f_i)`` about the centre of mass.

    Parameters
    ----------
    positions : (n_vehicles, 3) float
    points : (R, 3) float
    min_rope_elevation : float, default 0.0
        See :func:`rope_directions`.

    Returns
    -------
    wrenches : (n_vehicles, 6, R) float
        Column ``i`` of ``wrenches[v]`` is ``(f_i, r_i x f_i)`` (force then torque). The
        paper prints ``f_i x r_i``, the opposite sign of the moment.

    Examples
    --------
    >>> w = rope_wrenches([[1.0, 0.0, 5.0]], [[1.0, 0.0, 0.0]])
    >>> w[0, :, 0].round(6).tolist()
    [0.0, 0.0, 1.0, 0.0, -1.0, 0.0]
    """
    pts = _as_points(points)
    f = rope_directions(positions, pts, min_rope_elevation=min_rope_elevation)  # (n, 3, R)
    torque = np.cross(pts[None, :, :], f.transpose(0, 2, 1)).transpose(0, 2, 1)
    return np.concatenate([f, torque], axis=1)


# ----------------------------------------------------------------------------------------
# the support function of W
# ----------------------------------------------------------------------------------------
def _as_gains_forces(gains, forces):
    forces = as_float_array(forces, "forces", ndim=(2, 3))
    single = forces.ndim == 2
    if single:
        forces = forces[None]
    if forces.shape[1] != 3 or forces.shape[2] == 0:
        raise ValueError(f"`forces` must have shape (n_vehicles, 3, R) with R >= 1 ropes, got {forces.shape}")
    n, _, n_ropes = forces.shape
    norms = np.linalg.norm(forces, axis=1)
    if np.any(np.abs(norms - 1.0) > 1e-9):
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


def _pinv_stack(m):
    """Pseudo-inverses of a stack of full-row-rank (s, 3) matrices, and a usable-rank mask."""
    u, s, vt = np.linalg.svd(m, full_matrices=False)  # (n, s, s), (n, s), (n, s, 3)
    ok = s[:, -1] > _RANK_TOL
    inv = np.where(ok[:, None], 1.0 / np.where(s > 0, s, 1.0), 0.0)
    return np.einsum("nka,na,nba->nkb", vt.transpose(0, 2, 1), inv, u), ok


def _exact(gains, forces):
    """Vectorised active-set enumeration of ``min ||u|| s.t. F^T u >= g`` (see the module notes).

    Every point of the polyhedron has ``||u|| >= f_i . u >= g_i``, so ``max(g, 0)`` is a
    lower bound, attained when the single-rope candidate ``u = g_i f_i`` of the largest
    gain is feasible (most entries). Pairs and triples are enumerated for the rest only.
    """
    n, m, n_ropes = gains.shape
    g = np.ascontiguousarray(np.moveaxis(gains, 2, 0))  # (R, n, m): operations act on (n, m) planes
    tol = _FEAS_TOL * (1.0 + np.abs(g).max(axis=0))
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


def _ldp_one(g, f):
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
    if np.linalg.norm(r) <= 1e-12:
        return np.inf  # the constraints are inconsistent: the wrench set is unbounded
    return scale * float(np.linalg.norm(r[:3]) / abs(r[3]))


def _nnls(gains, forces):
    n, m, _ = gains.shape
    out = np.empty((n, m))
    for v in range(n):
        for j in range(m):
            out[v, j] = _ldp_one(gains[v, j], forces[v])
    return out


def _conic(gains, forces, *, batch_size, tol):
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


def _unbounded_vehicles(forces):
    """Indices of vehicles whose ropes admit t >= 0, t != 0 with F t = 0 (unbounded set)."""
    bad = []
    for v in range(forces.shape[0]):
        if not np.isfinite(_ldp_one(np.ones(forces.shape[2]), forces[v])):
            bad.append(v)
    return bad


def rope_support(gains, forces, *, method="exact", batch_size=4096, tol=1e-10):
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


def vehicle_support(directions, positions, points, *, A=None, method="exact", min_rope_elevation=0.0,
                    batch_size=4096, tol=1e-10, chunk=2_000_000):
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


# ----------------------------------------------------------------------------------------
# candidates, loads, disturbances
# ----------------------------------------------------------------------------------------
def candidate_positions(n_candidates, *, radius=4.0, min_elevation=np.radians(20.0), center=(0.0, 0.0, 0.0)):
    """Candidate vehicle positions on a hemisphere above the payload, in rings by elevation.

    The zenith is always a candidate; the other ``n_candidates - 1`` points lie on rings at
    equally spaced elevations from `min_elevation` up (the spacing chosen so that points are
    about as far apart along a ring as the rings are apart), allocated to the rings in
    proportion to their circumference, staggered in azimuth from ring to ring.

    Parameters
    ----------
    n_candidates : int
        Number of positions, ``>= 1``.
    radius : float, default 4.0
        Radius of the hemisphere, ``> 0``.
    min_elevation : float, default 20 degrees
        Elevation (radians) of the lowest ring, in ``[0, pi/2)``.
    center : (3,) float, default the origin
        Centre of the sphere (the payload's centre of mass by default).

    Returns
    -------
    positions : (n_candidates, 3) float
        Ring by ring from the lowest, the zenith last.

    Examples
    --------
    >>> p = candidate_positions(7, radius=2.0, min_elevation=0.0)
    >>> p.shape, p[-1].tolist()
    ((7, 3), [0.0, 0.0, 2.0])
    """
    n_candidates = check_int(n_candidates, "n_candidates", low=1)
    radius = check_real(radius, "radius", low=0.0, low_open=True)
    min_elevation = check_real(min_elevation, "min_elevation", low=0.0, high=np.pi / 2, high_open=True)
    center = as_float_array(center, "center", shape=(3,))
    zenith = np.array([[0.0, 0.0, 1.0]])
    if n_candidates == 1:
        return center + radius * zenith
    rest = n_candidates - 1
    span = np.pi / 2 - min_elevation
    step = np.sqrt(2 * np.pi * (1 - np.sin(min_elevation)) / rest)
    n_rings = int(min(rest, max(1, round(span / step))))
    elev = min_elevation + span * np.arange(n_rings) / n_rings
    weight = np.cos(elev)
    share = rest * weight / weight.sum()
    counts = np.floor(share).astype(int)
    counts[np.argsort(-(share - counts))[: rest - counts.sum()]] += 1
    if np.any(counts == 0):  # every ring gets a point: take from the fullest rings
        for r in np.flatnonzero(counts == 0):
            counts[np.argmax(counts)] -= 1
            counts[r] = 1
    rows = []
    for r, (e, c) in enumerate(zip(elev, counts)):
        az = 2 * np.pi * (np.arange(c) + 0.5 * (r % 2)) / c
        rows.append(np.column_stack([np.cos(e) * np.cos(az), np.cos(e) * np.sin(az), np.full(c, np.sin(e))]))
    rows.append(zenith)
    unit = np.vstack(rows)
    unit[np.abs(unit) < 1e-15] = 0.0
    return center + radius * unit


def elevation_angles(positions, *, center=(0.0, 0.0, 0.0)):
    """Elevation angles (radians) of positions seen from `center`: ``atan2(z, hypot(x, y))``.

    Parameters
    ----------
    positions : (n, 3) float
    center : (3,) float, default the origin

    Returns
    -------
    elevations : (n,) float
        In ``[-pi/2, pi/2]``; ``pi/2`` is straight above.
    """
    pos = _as_positions(positions, distinct=False)
    d = pos - as_float_array(center, "center", shape=(3,))
    return np.arctan2(d[:, 2], np.hypot(d[:, 0], d[:, 1]))


def load_wrench(weight, *, acceleration=None, torque=None):
    """The wrench the vehicles must apply to carry the payload: lift plus inertial loads.

    Parameters
    ----------
    weight : float
        The payload's weight ``m g`` in units of one vehicle's maximum thrust, ``>= 0``.
    acceleration : (3,) float, optional
        Expected acceleration of the payload in units of ``g``; the vehicles then apply
        ``weight * (e_z + acceleration)``.
    torque : (3,) float, optional
        Expected torque about the centre of mass (e.g. ``I alpha`` for an angular
        acceleration), in thrust x length units.

    Returns
    -------
    wrench : (6,) float
        ``(force, torque)`` about the centre of mass; gravity acts at the centre of mass, so
        it adds no torque.

    Examples
    --------
    >>> load_wrench(2.0, acceleration=[0.1, 0.0, 0.0]).tolist()
    [0.2, 0.0, 2.0, 0.0, 0.0, 0.0]
    """
    weight = check_real(weight, "weight", low=0.0)
    acc = np.zeros(3) if acceleration is None else as_float_array(acceleration, "acceleration", shape=(3,))
    tau = np.zeros(3) if torque is None else as_float_array(torque, "torque", shape=(3,))
    force = weight * (np.array([0.0, 0.0, 1.0]) + acc)
    return np.concatenate([force, tau])


def _as_load(load):
    if np.ndim(load) == 0:
        if isinstance(load, (bool, np.bool_)) or not isinstance(load, (int, float, np.integer, np.floating)):
            raise TypeError(f"`load` must be a weight (float) or a (6,) wrench, got {type(load).__name__} {load!r}")
        if not np.isfinite(load) or load < 0:
            raise ValueError(f"`load` as a weight must be a finite number >= 0, got {load!r}")
        return load_wrench(float(load))
    return as_float_array(load, "load", shape=(6,))


def disturbance_wrenches(load, *, force_scale=0.5, torque_scale=0.5):
    """The default set of expected disturbance wrenches around the load.

    The load wrench plus ``+-force_scale`` along each force axis and ``+-torque_scale``
    about each torque axis (13 wrenches). Their minimum-volume ellipsoid is the
    axis-aligned ellipsoid centred at the load with semi-axes ``force_scale`` (forces) and
    ``torque_scale`` (torques).

    Parameters
    ----------
    load : float or (6,) float
        A weight (see :func:`load_wrench`) or the load wrench itself.
    force_scale : float, default 0.5
        Expected force disturbance, in units of one vehicle's thrust, ``> 0``.
    torque_scale : float, default 0.5
        Expected torque disturbance (thrust x length), ``> 0``.

    Returns
    -------
    wrenches : (13, 6) float
        The load first.
    """
    w = _as_load(load)
    force_scale = check_real(force_scale, "force_scale", low=0.0, low_open=True)
    torque_scale = check_real(torque_scale, "torque_scale", low=0.0, low_open=True)
    steps = np.diag([force_scale] * 3 + [torque_scale] * 3)
    return np.vstack([w, w + steps, w - steps])


def lift_capacity(positions, points, load, *, min_rope_elevation=0.0, tol=1e-9, return_direction=False):
    """The largest multiple of the load wrench that the vehicles can supply together (exact).

    Solves ``max s`` such that ``sum_v W_v t_v = s * load`` with ``t_v >= 0`` and
    ``||F_v t_v|| <= 1`` for every vehicle (a second-order cone programme in Clarabel; no
    direction sampling). The vehicles can hold the load when the value is at least 1.

    Parameters
    ----------
    positions : (k, 3) float
        Vehicle positions.
    points : (R, 3) float
        Attachment points.
    load : float or (6,) float
        A weight (:func:`load_wrench`) or the load wrench.
    min_rope_elevation : float, default 0.0
        See :func:`rope_directions`.
    tol : float, default 1e-9
        Clarabel's gap and feasibility tolerances.
    return_direction : bool, default False
        Also return the dual direction ``y`` (physical wrench coordinates, scaled to
        ``y . load = 1``) that certifies the value: ``sum_v h_{W_v}(y) = capacity``. When the
        capacity is below 1 it separates the load from what the vehicles can supply.

    Returns
    -------
    capacity : float
        ``inf`` for a zero load; 0 when no positive multiple of the load is reachable.
    direction : (6,) float
        Only with `return_direction` (None for a zero load).

    Examples
    --------
    Two vehicles symmetric about one rope point each pull ``3.5 / sqrt(13.25)`` upwards:

    >>> round(lift_capacity([[1, 0, 4.0], [-1, 0, 4.0]], [[0, 0, 0.5]], 1.0), 6)
    1.923048
    """
    import clarabel
    import scipy.sparse as sp

    w_load = _as_load(load)
    tol = check_real(tol, "tol", low=0.0, low_open=True)
    w = rope_wrenches(positions, points, min_rope_elevation=min_rope_elevation)  # (k, 6, R)
    return_direction = check_bool(return_direction, "return_direction")
    if np.linalg.norm(w_load) == 0.0:
        return (float("inf"), None) if return_direction else float("inf")
    k, _, n_ropes = w.shape
    nt = k * n_ropes
    # variables (t_1 .. t_k, s); rows: 6 equalities, nt + 1 sign rows, k SOC(4) blocks
    eq = np.hstack([w.transpose(1, 0, 2).reshape(6, nt), -w_load[:, None]])
    sign = -np.eye(nt + 1)
    soc = np.zeros((4 * k, nt + 1))
    for v in range(k):
        soc[4 * v + 1 : 4 * v + 4, v * n_ropes : (v + 1) * n_ropes] = -w[v, :3, :]
    a_mat = sp.csc_matrix(np.vstack([eq, sign, soc]))
    b = np.zeros(a_mat.shape[0])
    b[6 + nt + 1 + 4 * np.arange(k)] = 1.0
    q = np.zeros(nt + 1)
    q[-1] = -1.0
    cones = [clarabel.ZeroConeT(6), clarabel.NonnegativeConeT(nt + 1)] + [clarabel.SecondOrderConeT(4)] * k
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = tol
    settings.tol_gap_rel = tol
    settings.tol_feas = tol
    sol = clarabel.DefaultSolver(sp.csc_matrix((nt + 1, nt + 1)), q, a_mat, b, cones, settings).solve()
    status = str(sol.status)
    if status not in ("Solved", "AlmostSolved"):
        raise RuntimeError(f"Clarabel did not solve the lift-capacity programme: status {status}")
    ratio = max(float(sol.x[-1]), 0.0)
    if not return_direction:
        return ratio
    # The multiplier of the 6 equalities is the gauge-dual direction: ratio = min over y with
    # y . load = 1 of sum_v h_{W_v}(y); scale it so that y . load = 1.
    y = -np.asarray(sol.z[:6], dtype=np.float64)
    dot = float(y @ w_load)
    if abs(dot) > 1e-12:
        y = y / dot
    return ratio, y


# ----------------------------------------------------------------------------------------
# the selection problem and the plan
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class TowingGeometry:
    """Where a towing table came from (kept on ``SelectionProblem.geometry``).

    Attributes
    ----------
    points : (R, 3) float
        Attachment points (payload frame, origin at the centre of mass).
    positions : (n_candidates, 3) float
        Candidate vehicle positions.
    directions : (n_directions, 6) float
        Unit directions of the table (normalised wrench coordinates).
    A : (6, 6) float
        Shape matrix of the natural norm, ``x = A w``.
    center : (6,) float
        Centre of the disturbance ellipsoid (physical wrench), ``||A (w - center)|| <= 1``.
    load : (6,) float
        The load wrench the vehicles must supply.
    disturbances : (n_disturbances, 6) float
        The expected disturbance wrenches the ellipsoid encloses.
    payload_size : (3,) float or None
        Edge lengths of the payload box (for pictures), None when unknown.
    min_rope_elevation : float
        The taut-rope threshold used (radians).
    """

    points: np.ndarray
    positions: np.ndarray
    directions: np.ndarray
    A: np.ndarray
    center: np.ndarray
    load: np.ndarray
    disturbances: np.ndarray
    payload_size: np.ndarray | None = None
    min_rope_elevation: float = 0.0

    @property
    def x_c(self):
        """The disturbance centre in normalised coordinates, ``A @ center``."""
        return self.A @ self.center

    @property
    def elevations(self):
        """Elevation angles (radians) of the candidate positions about the centre of mass."""
        return elevation_angles(self.positions)


def towing_problem(payload_points, n_vehicles, *, load=1.0, disturbances=None, force_scale=0.5,
                   torque_scale=0.5, positions=None, n_candidates=60, radius=4.0,
                   min_elevation=np.radians(20.0), directions=2, axis_directions=True,
                   support_method="exact", min_rope_elevation=0.0, payload_size=None):
    """The towing :class:`~milpgrasp.SelectionProblem`: choose ``n_vehicles`` positions.

    Parameters
    ----------
    payload_points : (R, 3) float or str
        Attachment points, or a layout name of :func:`attachment_points` (then
        `payload_size` gives the box, default (2.0, 1.2, 0.8)).
    n_vehicles : int
        Number of vehicles ``k`` to place.
    load : float or (6,) float, default 1.0
        The payload's weight in units of one vehicle's thrust, or the load wrench
        (:func:`load_wrench`).
    disturbances : (n_disturbances, 6) float, optional
        Expected disturbance wrenches; by default :func:`disturbance_wrenches` of the load.
    force_scale, torque_scale : float, default 0.5
        Sizes of the default disturbances (ignored with explicit `disturbances`).
    positions : (n_candidates, 3) float, optional
        Candidate positions; by default :func:`candidate_positions` with `n_candidates`,
        `radius` and `min_elevation`.
    n_candidates : int, default 60
    radius : float, default 4.0
    min_elevation : float, default 20 degrees (radians)
    directions : int or (n_directions, 6) float, default 2
        A grid resolution for :func:`milpgrasp.sphere_directions` (2 gives 384
        directions, 3 gives 2916) or explicit directions.
    axis_directions : bool, default True
        Append the 12 coordinate directions ``+-e_i`` (those not already sampled). The
        cell-centred grid misses them for ``n >= 2``
        (its nearest direction to ``e_z`` is 48 degrees away for ``n = 2``), and ``+e_z``
        is the direction that decides whether the vehicles can lift the load at all.
    support_method : {"exact", "nnls", "conic"}, default "exact"
        How the table is computed (:func:`rope_support`).
    min_rope_elevation : float, default 0.0
        See :func:`rope_directions`.
    payload_size : (3,) float, optional
        Edge lengths of the payload box, for layouts and pictures.

    Returns
    -------
    SelectionProblem
        Metric ``"qinf"``, ``support[j, i] = h_{A W_i}(y_j)``, ``offset[j] = y_j . A center``
        and ``geometry`` a :class:`TowingGeometry`.
    """
    from .ellipsoid import min_volume_ellipsoid
    from .problem import SelectionProblem
    from .sphere import as_directions

    if isinstance(payload_points, str):
        size = np.array(_DEFAULT_SIZE if payload_size is None else payload_size, dtype=float)
        pts = attachment_points(payload_points, size=size)
        payload_size = size
    else:
        pts = _as_points(payload_points, "payload_points")
        if payload_size is not None:
            payload_size = as_float_array(payload_size, "payload_size", shape=(3,))
    if positions is None:
        positions = candidate_positions(n_candidates, radius=radius, min_elevation=min_elevation)
    pos = _as_positions(positions, "positions")
    n_vehicles = check_int(n_vehicles, "n_vehicles", low=1, high=pos.shape[0])
    w_load = _as_load(load)
    if disturbances is None:
        dist = disturbance_wrenches(w_load, force_scale=force_scale, torque_scale=torque_scale)
    else:
        dist = as_float_array(disturbances, "disturbances", shape=(None, 6))
        if dist.shape[0] < 7:
            raise ValueError(
                f"`disturbances` must hold at least 7 wrenches spanning the 6-D wrench space, got {dist.shape[0]}"
            )
    A, center = min_volume_ellipsoid(dist)
    y = as_directions(directions, 6, name="directions")
    if check_bool(axis_directions, "axis_directions"):
        axes = np.vstack([np.eye(6), -np.eye(6)])
        missing = (y @ axes.T).max(axis=0) < 1 - 1e-12
        y = np.vstack([y, axes[missing]])
    support = vehicle_support(y, pos, pts, A=A, method=support_method, min_rope_elevation=min_rope_elevation)
    offset = y @ (A @ center)
    geometry = TowingGeometry(
        points=pts, positions=pos, directions=y, A=np.asarray(A), center=np.asarray(center), load=w_load,
        disturbances=dist, payload_size=payload_size, min_rope_elevation=float(min_rope_elevation),
    )
    return SelectionProblem(support, n_vehicles, metric="qinf", offset=offset, geometry=geometry)


@dataclass(frozen=True)
class TowingPlan:
    """Where to fly: the answer of :func:`plan`.

    Attributes
    ----------
    result : SelectionResult
        The selection (``result.selected`` indexes the candidate positions).
    positions : (k, 3) float
        Chosen vehicle positions.
    elevations : (k,) float
        Their elevation angles (radians) about the payload's centre of mass.
    can_lift : bool
        ``result.margin >= 0`` (the sampled set reaches the disturbance centre) and
        ``lift_ratio >= 1`` (the exact check that the load wrench itself is reachable).
        False comes with a :class:`LiftWarning`.
    lift_ratio : float
        :func:`lift_capacity` of the chosen positions: the largest multiple of the load
        wrench they can supply (``inf`` for a zero load).
    n_cuts : int
        Directions added to the table by the refinement (see :func:`plan_from_problem`).
    problem : SelectionProblem
        The table (its ``geometry`` is a :class:`TowingGeometry`).
    """

    result: object
    positions: np.ndarray
    elevations: np.ndarray
    can_lift: bool
    lift_ratio: float
    n_cuts: int
    problem: object = field(repr=False)

    @property
    def selected(self):
        """Indices of the chosen candidate positions."""
        return self.result.selected

    @property
    def margin(self):
        """The selection's margin (negative when the load cannot be held)."""
        return self.result.margin

    @property
    def mean_elevation(self):
        """Mean elevation angle (radians) of the chosen positions."""
        return float(np.mean(self.elevations))

    @property
    def geometry(self):
        """The :class:`TowingGeometry` of the table."""
        return self.problem.geometry

    def to_dict(self):
        """A JSON-ready dictionary."""
        g = self.geometry
        return {
            "result": self.result.to_dict(),
            "positions": self.positions.tolist(),
            "elevations_deg": np.degrees(self.elevations).tolist(),
            "mean_elevation_deg": float(np.degrees(self.mean_elevation)),
            "can_lift": bool(self.can_lift),
            "lift_ratio": None if not np.isfinite(self.lift_ratio) else float(self.lift_ratio),
            "load": g.load.tolist(),
            "attachment_points": g.points.tolist(),
            "n_candidates": int(g.positions.shape[0]),
            "n_directions": int(g.directions.shape[0]),
            "n_cuts": int(self.n_cuts),
        }


def plan(payload_points, n_vehicles, *, load=1.0, method="saturate+polish", disturbances=None, force_scale=0.5,
         torque_scale=0.5, positions=None, n_candidates=60, radius=4.0, min_elevation=np.radians(20.0),
         directions=2, axis_directions=True, support_method="exact", min_rope_elevation=0.0, payload_size=None,
         tie_break=True, refine=10, **solve_options):
    """Choose where ``n_vehicles`` vehicles should fly to carry a payload.

    Builds :func:`towing_problem` and selects with :func:`milpgrasp.solve`.

    Parameters
    ----------
    payload_points, n_vehicles, load, disturbances, force_scale, torque_scale, positions,
    n_candidates, radius, min_elevation, directions, axis_directions, support_method,
    min_rope_elevation, payload_size :
        See :func:`towing_problem`.
    method : str, default "saturate+polish"
        Any method of :func:`milpgrasp.methods`.
    tie_break, refine :
        See :func:`plan_from_problem`.
    **solve_options
        Passed to :func:`milpgrasp.solve` (e.g. ``time_limit``, ``rng``).

    Returns
    -------
    TowingPlan
        ``can_lift`` is False (with a :class:`LiftWarning`) when the chosen set's margin is
        negative: no subset found holds the load.

    Examples
    --------
    >>> p = plan("corners", 3, load=1.0, n_candidates=12, directions=1, method="saturate")
    >>> p.positions.shape, p.can_lift
    ((3, 3), True)
    """
    problem = towing_problem(
        payload_points, n_vehicles, load=load, disturbances=disturbances, force_scale=force_scale,
        torque_scale=torque_scale, positions=positions, n_candidates=n_candidates, radius=radius,
        min_elevation=min_elevation, directions=directions, axis_directions=axis_directions,
        support_method=support_method,
        min_rope_elevation=min_rope_elevation, payload_size=payload_size,
    )
    return _plan(problem, method, tie_break, refine, solve_options, stacklevel=3)


def indifferent_rows(problem, *, tol=1e-12):
    """Rows of the table on which every candidate has the same support.

    Such a direction contributes the same value ``k h_j - offset_j`` to every selection:
    it caps every margin alike but cannot tell selections apart. For towing these are
    the directions in which no rope can pull (straight down, ``h = 0`` for every
    vehicle): a downward disturbance larger than the payload's weight slackens every rope
    whatever the arrangement, which makes every light-load arrangement tie at the cap.

    Parameters
    ----------
    problem : SelectionProblem
    tol : float, default 1e-12
        Relative spread (``ptp / (1 + max |row|)``) below which a row counts as constant.

    Returns
    -------
    mask : (n_directions,) bool
    """
    h = problem.support
    spread = np.ptp(h, axis=1)
    return spread <= tol * (1.0 + np.abs(h).max(axis=1))


def _select_discriminating(problem, method, solve_options):
    """Solve on the rows that tell selections apart; report on the full table.

    Every optimum of the reduced table is an optimum of the full one (the dropped rows
    add the same cap ``c`` to every selection: ``min(c, m(S))`` is maximised wherever
    ``m(S)`` is), so this is a tie-break, not a change of objective. The margin is
    re-evaluated on the full table and a bound ``b`` of the reduced problem becomes
    ``min(b, c)``.
    """
    import time

    from .problem import SelectionProblem
    from .result import make_result
    from .solvers import solve

    flat = indifferent_rows(problem)
    if not flat.any() or flat.all():
        return solve(problem, method=method, **solve_options)
    keep = ~flat
    reduced = SelectionProblem(problem.support[keep], problem.k, metric=problem.metric,
                               offset=problem.offset[keep], geometry=problem.geometry)
    res = solve(reduced, method=method, **solve_options)
    full_values = problem.values(res.selected)
    cap = float(full_values[flat].min())
    bound = None if res.bound is None else min(float(res.bound), cap)
    history = [(t, min(a, cap), min(b, cap)) for t, a, b in res.history]
    note = f"solved on the {int(keep.sum())} of {problem.n_directions} directions that discriminate selections"
    return make_result(
        problem, res.selected, method=res.method, status=res.status, start_time=time.perf_counter() - res.wall_time,
        bound=bound, message=(res.message + "; " if res.message else "") + note, nodes=res.nodes, history=history,
    )


def _with_direction(problem, y):
    """The towing problem with one more table row: the physical direction `y` (normalised)."""
    from dataclasses import replace

    from .problem import SelectionProblem

    g = problem.geometry
    u = np.linalg.solve(g.A.T, y)  # h_{A W}(u) = h_W(A^T u) = h_W(y)
    u = u / np.linalg.norm(u)
    if np.max(g.directions @ u) > 1 - 1e-12:
        return None  # already sampled: no progress possible
    row = vehicle_support(u[None, :], g.positions, g.points, A=g.A, min_rope_elevation=g.min_rope_elevation)
    geometry = replace(g, directions=np.vstack([g.directions, u]))
    return SelectionProblem(np.vstack([problem.support, row]), problem.k, metric=problem.metric,
                            offset=np.append(problem.offset, u @ g.x_c), geometry=geometry)


def plan_from_problem(problem, *, method="saturate+polish", tie_break=True, refine=10, **solve_options):
    """Select on a towing problem built by :func:`towing_problem` and wrap it in a :class:`TowingPlan`.

    Parameters
    ----------
    problem : SelectionProblem
        From :func:`towing_problem`.
    method : str, default "saturate+polish"
    tie_break : bool, default True
        Solve on the rows that discriminate selections (:func:`indifferent_rows` dropped),
        re-evaluating the result on the full table. Without it, light loads tie at the
        cap set by the downward direction and the method returns any of the tied sets.
    refine : int, default 10
        Cutting-direction rounds: while the chosen set cannot supply the load exactly
        (:func:`lift_capacity` below 1) although the sampled margin says it can, add the
        dual direction that separates the load from the set to the table and select
        again, at most `refine` times. Each added row is one more direction of the sphere
        (the sampled margin can only fall towards the true one).
    **solve_options
        Passed to :func:`milpgrasp.solve`.

    Returns
    -------
    TowingPlan
        Its ``problem`` is the (possibly refined) table the answer was selected on.
    """
    return _plan(problem, method, tie_break, refine, solve_options, stacklevel=3)


def _plan(problem, method, tie_break, refine, solve_options, *, stacklevel):
    if not isinstance(getattr(problem, "geometry", None), TowingGeometry):
        raise TypeError("`problem` must be a SelectionProblem built by towing_problem (its geometry is TowingGeometry)")
    tie_break = check_bool(tie_break, "tie_break")
    refine = check_int(refine, "refine", low=0)
    n_cuts = 0
    while True:
        if tie_break:
            result = _select_discriminating(problem, method, solve_options)
        else:
            from .solvers import solve

            result = solve(problem, method=method, **solve_options)
        g = problem.geometry
        pos = g.positions[result.selected]
        ratio, y = lift_capacity(pos, g.points, g.load, min_rope_elevation=g.min_rope_elevation,
                                 return_direction=True)
        if ratio >= 1.0 - 1e-7 or result.margin < 0 or n_cuts >= refine or y is None:
            break
        refined = _with_direction(problem, y)
        if refined is None:
            break
        problem = refined
        n_cuts += 1
    can_lift = bool(result.margin >= 0.0 and ratio >= 1.0 - 1e-7)
    if not can_lift:
        warnings.warn(
            f"the chosen {problem.k} vehicles cannot hold the load: margin {result.margin:.4g} "
            f"(must be >= 0), lift capacity {ratio:.4g} x the load (must be >= 1), method {result.method!r}; "
            "use more vehicles or a lighter load",
            LiftWarning,
            stacklevel=stacklevel,
        )
    return TowingPlan(result=result, positions=pos, elevations=elevation_angles(pos), can_lift=can_lift,
                      lift_ratio=ratio, n_cuts=n_cuts, problem=problem)


# ----------------------------------------------------------------------------------------
# pictures
# ----------------------------------------------------------------------------------------
def _box_faces(size):
    a, b, c = np.asarray(size) / 2
    v = np.array([[x, y, z] for x in (-a, a) for y in (-b, b) for z in (-c, c)])
    idx = [[0, 1, 3, 2], [4, 5, 7, 6], [0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4], [1, 3, 7, 5]]
    return [v[i] for i in idx]


def _plan_view(ax, p, size, rad, show_candidates):
    """The arrangement seen from above, vehicles labelled with their elevation angles."""
    from matplotlib.patches import Circle, Rectangle

    g = p.geometry
    extent = float(np.linalg.norm(g.positions, axis=1).max())
    for e in np.unique(np.round(g.elevations, 9)):
        if e < np.pi / 2 - 1e-9:
            ax.add_patch(Circle((0, 0), extent * np.cos(e), fill=False, color="0.85", linewidth=0.6, zorder=0))
    if show_candidates:
        ax.scatter(g.positions[:, 0], g.positions[:, 1], s=4, c="0.65", zorder=1)
    a, b = size[0] / 2, size[1] / 2
    ax.add_patch(Rectangle((-a, -b), 2 * a, 2 * b, facecolor=(0.72, 0.55, 0.33, 0.6), edgecolor="0.2", zorder=2))
    for q in p.positions:
        for r in g.points:
            ax.plot([q[0], r[0]], [q[1], r[1]], color="0.3", linewidth=0.7, zorder=3)
    ax.scatter(g.points[:, 0], g.points[:, 1], s=18, c="crimson", zorder=4)
    for q, e in zip(p.positions, p.elevations):
        ax.add_patch(Circle((q[0], q[1]), rad, facecolor="0.6", edgecolor="0.3", zorder=5))
        ax.annotate(f"{np.degrees(e):.0f}\N{DEGREE SIGN}", (q[0], q[1]), xytext=(6, 6), textcoords="offset points",
                    fontsize=8, zorder=6)
    lim = 1.12 * extent
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.set_xlabel("x (seen from above; labels: elevation)", fontsize=8)
    ax.set_ylabel("y", fontsize=8)
    ax.tick_params(labelsize=7)


def plot_arrangements(plans, *, titles=None, path=None, show_candidates=True, top_view=True, vehicle_radius=None,
                      figsize=None, dpi=120):
    """Draw towing arrangements side by side (the paper's Figure 6).

    Each panel shows the payload box, its attachment points (red), the candidate positions
    (small dots), the chosen vehicles as grey spheres and their ropes as lines; below it
    (with `top_view`) the same seen from above, each vehicle labelled with its elevation.

    Parameters
    ----------
    plans : TowingPlan or sequence of TowingPlan
    titles : sequence of str, optional
        One per plan; by default the load and the mean elevation.
    path : str or path-like, optional
        Save the figure there (PNG, PDF, ... by extension).
    show_candidates : bool, default True
    top_view : bool, default True
        Add a plan view under each 3-D view (3-D pictures hide the heights).
    vehicle_radius : float, optional
        Radius of the vehicle spheres; 6 % of the hemisphere radius by default.
    figsize : (float, float), optional
    dpi : int, default 120

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    if isinstance(plans, TowingPlan):
        plans = [plans]
    plans = list(plans)
    if not plans or not all(isinstance(p, TowingPlan) for p in plans):
        raise TypeError("`plans` must be a TowingPlan or a non-empty sequence of TowingPlan")
    if titles is not None:
        titles = list(titles)
        if len(titles) != len(plans):
            raise ValueError(f"`titles` must hold one title per plan ({len(plans)}), got {len(titles)}")
    show_candidates = check_bool(show_candidates, "show_candidates")
    top_view = check_bool(top_view, "top_view")
    n = len(plans)
    fig = plt.figure(figsize=figsize or (5.0 * n, 8.0 if top_view else 5.0), dpi=dpi)
    grid = fig.add_gridspec(2 if top_view else 1, n, height_ratios=[5, 3.6] if top_view else [1])
    u, v = np.mgrid[0 : 2 * np.pi : 16j, 0 : np.pi : 10j]
    sphere = np.stack([np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)])
    for k, p in enumerate(plans):
        g = p.geometry
        ax = fig.add_subplot(grid[0, k], projection="3d")
        extent = float(np.linalg.norm(g.positions, axis=1).max())
        size = g.payload_size
        if size is None:
            lo, hi = g.points.min(axis=0), g.points.max(axis=0)
            size = np.maximum(2 * np.maximum(np.abs(lo), np.abs(hi)), 0.1 * extent)
        size = np.asarray(size, dtype=float)
        ax.add_collection3d(
            Poly3DCollection(_box_faces(size), facecolor=(0.72, 0.55, 0.33, 0.6), edgecolor="0.2", linewidth=0.7)
        )
        if show_candidates:
            c = g.positions
            ax.scatter(c[:, 0], c[:, 1], c[:, 2], s=5, c="0.65", depthshade=False, label="candidate positions")
        ax.scatter(g.points[:, 0], g.points[:, 1], g.points[:, 2], s=22, c="crimson", depthshade=False,
                   label="attachment points", zorder=5)
        rad = vehicle_radius if vehicle_radius is not None else 0.06 * extent
        for i, q in enumerate(p.positions):
            for j, r in enumerate(g.points):
                ax.plot([q[0], r[0]], [q[1], r[1]], [q[2], r[2]], color="0.3", linewidth=0.8,
                        label="ropes" if i == 0 and j == 0 else None)
            ax.plot_surface(q[0] + rad * sphere[0], q[1] + rad * sphere[1], q[2] + rad * sphere[2], color="0.6",
                            shade=True, linewidth=0)
        lim = 1.05 * extent
        z_low = -0.6 * float(size[2]) - 0.05 * lim
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_zlim(z_low, lim)
        ax.set_box_aspect((1, 1, (lim - z_low) / (2 * lim)), zoom=0.95)
        ax.view_init(elev=14, azim=-62)
        ax.set_xlabel("x")
        ax.set_ylabel("y")
        ax.set_zlabel("z")
        ax.tick_params(labelsize=7)
        if titles is None:
            weight = float(g.load[2])
            title = (f"load {weight:.3g} with k = {len(p.positions)} vehicles\n"
                     f"mean elevation {np.degrees(p.mean_elevation):.1f} deg, margin {p.margin:.3g}")
            if not p.can_lift:
                title += "\nCANNOT LIFT"
        else:
            title = titles[k]
        ax.set_title(title, fontsize=10, pad=0)
        if k == 0:
            ax.scatter([], [], [], s=60, c="0.6", edgecolors="0.35", label="vehicles")
            ax.legend(loc="upper left", fontsize=7, frameon=False)
        if top_view:
            _plan_view(fig.add_subplot(grid[1, k]), p, size, rad, show_candidates)
    fig.subplots_adjust(left=0.02, right=0.97, bottom=0.05, top=0.95, wspace=0.12, hspace=-0.02)
    if path is not None:
        fig.savefig(path)
    return fig
