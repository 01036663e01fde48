"""Score the grasps a planner proposes: Q1 / Q∞ of many grasps at once, from points and normals.

A grasp is ``k`` contacts, each a point on the object and the object's *outward* surface
normal there (as trimesh gives it); each contact pushes along the inward normal. Its wrench
set is built exactly as :meth:`milpgrasp.SelectionProblem.from_contacts` builds a candidate's,
and its quality is the true quality (the minimum over every direction, not a grid):

* ``"q1"`` (the epsilon quality of Ferrari and Canny): the residual radius of the hull of the
  origin and every contact's wrench set, about the disturbance centre;
* ``"qinf"``: the residual radius of their Minkowski sum.

The wrench norm, two ways:

* ``center`` and ``torque_scale``: the Euclidean norm of ``(force, (p - center) x force /
  torque_scale)``, unit normal forces, the hull of the (friction-pyramid edge) wrenches: what
  Ferrari-Canny and Dex-Net compute;
* ``obj``: the object's centre of mass and the package's natural norm, the minimum-volume
  ellipsoid of the normal wrenches of the object's surface (up to 500 face centres drawn
  with seed 0, or the points of a point cloud), so the numbers are comparable with
  :meth:`SelectionProblem.from_contacts` on the same object (whose ellipsoid is that of its
  candidates).

How each case is computed:

* frictionless and pyramid friction, Q1: exact, by a compiled enumeration of the hull's facets
  (the vertices of its polar, by the double description method) on both cores, after an exact
  nearest-point test (Wolfe's algorithm) that settles grasps whose centre lies outside the hull;
  while those kernels compile in the background (the first run on a machine), the oracle below
  scores the grasps instead, exactly as well, until they are ready; grasps of more wrench points
  than :data:`_KERNEL_FASTER_UP_TO` (with the origin: e.g. 7 contacts of 16-edge pyramids) go to the
  oracle too, faster there (Qhull to 100 points, then its cell search: the enumeration's facets grow
  fast with the points);
* frictionless and pyramid friction, Q∞, and Coulomb or soft-finger cones (either metric): one
  call of the friction oracle (:func:`milpgrasp.oracle.set_true_quality`) per grasp, exact for
  polytopes and a certified bracket for cones.

``quality`` is always the certified lower end, ``upper`` the upper end.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validation import as_float_array, check_choice, check_real
from .friction import MU_MAX, Coulomb, FrictionModel, Frictionless, PyramidFriction, SoftFinger, friction_model

if TYPE_CHECKING:
    from .objects import RigidObject

__all__ = ["GraspScores", "GraspGeometry", "score_grasps", "prepare_grasps", "score_geometry", "grasp_wrenches",
           "polytope_q1"]

METRICS = ("q1", "qinf")
#: Relative width of the oracle's bracket for cones.
CONE_REL_TOL = 1e-3
#: Surface points used for the ellipsoid norm of an object.
_NORM_POINTS = 500
#: Grasps scored by the oracle between two looks at whether the Q1 kernels have compiled.
_ORACLE_CHUNK = 8
#: The compiled facet enumeration takes at most this many wrench points per grasp.
_MAX_KERNEL_POINTS = 127
#: ... and is used up to this many (with the origin): beyond, a grasp's facets are so many that the oracle
#: (Qhull to 100 points, then its cell search) is faster (30 random vase grasps a size, ms a grasp,
#: kernel / oracle: 33 points 10 / 17, 81 points 46 / 49, 89 points 85 / 51, 97 points 130 / 99,
#: 113 points 296 / 54; both exact).
_KERNEL_FASTER_UP_TO = 85


@dataclass(frozen=True)
class GraspScores:
    """The scores of ``M`` grasps (every array has ``M`` rows).

    Attributes
    ----------
    quality : (M,) float
        The certified lower end of the true quality (residual radius, clipped at 0).
    upper : (M,) float
        The upper end (equal to `quality` where `exact`).
    exact : (M,) bool
        Whether the bracket is exact (width ``<= 1e-9``).
    force_closure : (M,) bool
        Whether the disturbance centre is interior to the grasp's wrench set (with no gravity:
        whether the grasp resists every wrench).
    margin : (M,) float
        The signed margin: the quality when positive, ``-distance`` from the disturbance centre
        to the wrench set when it lies outside (0 on the boundary). Exact for the polytopes of
        the Q1 kernel; the oracle's upper end otherwise.
    direction : (M, dim) float
        The worst direction (unit, in normalised wrench coordinates): the normal of the nearest
        facet, or a separating direction when not force closure.
    metric : str
    friction : str
        The friction model's name.
    method : (M,) str
        ``"hull"`` (the compiled facet enumeration), ``"nearest"`` (the centre outside the set,
        by Wolfe's algorithm), ``"boundary"`` (the centre on the boundary of the set, or the set
        flat) or the oracle's method (:attr:`milpgrasp.TrueQuality.method`).
    wall_time : float
        Seconds for the whole batch.
    """

    quality: NDArray[np.float64]
    upper: NDArray[np.float64]
    exact: NDArray[np.bool_]
    force_closure: NDArray[np.bool_]
    margin: NDArray[np.float64]
    direction: NDArray[np.float64]
    metric: str
    friction: str
    method: NDArray[np.str_]
    wall_time: float = 0.0

    def __len__(self) -> int:
        return int(self.quality.shape[0])

    def rows(self) -> list[dict[str, Any]]:
        """One dict per grasp (``grasp``, ``quality``, ``upper``, ``exact``, ``force_closure``,
        ``margin``, ``method``, ``direction``), for JSON and CSV."""
        out = []
        for g in range(len(self)):
            out.append({
                "grasp": g,
                "quality": float(self.quality[g]),
                "upper": float(self.upper[g]),
                "exact": bool(self.exact[g]),
                "force_closure": bool(self.force_closure[g]),
                "margin": float(self.margin[g]),
                "method": str(self.method[g]),
                "direction": [float(v) for v in self.direction[g]],
            })
        return out


@dataclass(frozen=True)
class GraspGeometry:
    """Checked grasps and their wrench norm (the shared front of scoring and robustness).

    Attributes
    ----------
    points, inward : (M, k, space) float
        Contact points and unit inward normals.
    mu : (M, k) float or None
        Per-contact friction coefficients (None for a model without one).
    centers : (M, space) float
        The point torques are taken about, per grasp.
    transform : (dim, dim) float
        ``x = transform @ w`` for a raw wrench ``w = (f, (p - center) x f)``.
    required : (dim,) float
        The raw wrench the contacts must supply (minus the weight's), before the transform.
    friction : FrictionModel
    """

    points: NDArray[np.float64]
    inward: NDArray[np.float64]
    mu: NDArray[np.float64] | None
    centers: NDArray[np.float64]
    transform: NDArray[np.float64]
    required: NDArray[np.float64]
    friction: FrictionModel
    metric: str = "q1"

    @property
    def space(self) -> int:
        return int(self.points.shape[2])

    @property
    def dim(self) -> int:
        return 3 if self.space == 2 else 6


def _object_norm(obj: RigidObject) -> NDArray[np.float64]:
    """The ellipsoid norm of an object's surface normal wrenches about its centre of mass."""
    from .contacts import sample_contacts
    from .ellipsoid import min_volume_ellipsoid
    from .problem_geometry import _ellipsoid, contact_wrench_bases

    n = min(obj.n_faces, _NORM_POINTS)
    c = sample_contacts(obj, n, rng=0)
    bases = contact_wrench_bases(c.points - obj.center_of_mass, c.normals, c.tangents)
    A, _ = _ellipsoid(min_volume_ellipsoid, bases[:, :, 0], "contacts")
    return np.asarray(A)


def _model_mu(model: FrictionModel) -> float | None:
    return float(model.mu) if isinstance(model, (Coulomb, PyramidFriction, SoftFinger)) else None


def prepare_grasps(
    points: ArrayLike,
    normals: ArrayLike,
    *,
    friction: FrictionModel | str = "frictionless",
    metric: str = "q1",
    mu: ArrayLike | None = None,
    center: ArrayLike | None = None,
    torque_scale: float | None = None,
    obj: RigidObject | None = None,
    gravity: ArrayLike | float | None = None,
) -> GraspGeometry:
    """Check the arguments of :func:`score_grasps` (the one validation of the scoring entry points).

    Parameters are those of :func:`score_grasps`. Raises ValueError or TypeError naming the
    parameter.
    """
    pts = as_float_array(points, "points", ndim=(2, 3))
    if pts.ndim == 2:
        pts = pts[None]
    n_grasps, k, space = pts.shape
    if space not in (2, 3):
        raise ValueError(f"`points` must have 2 or 3 coordinates (axis 2), got shape {pts.shape}")
    if n_grasps == 0:
        raise ValueError("`points` must hold at least one grasp (axis 0)")
    if k < 2:
        raise ValueError(f"`points` must hold at least 2 contacts per grasp (axis 1), got k = {k}")
    nrm = as_float_array(normals, "normals", ndim=(2, 3))
    if nrm.ndim == 2:
        nrm = nrm[None]
    if nrm.shape != pts.shape:
        raise ValueError(f"`normals` must have the shape of `points` {pts.shape}, got {nrm.shape}")
    length = np.linalg.norm(nrm, axis=2)
    if np.any(length <= 1e-12):
        g, i = np.argwhere(length <= 1e-12)[0]
        raise ValueError(f"`normals` must be nonzero vectors; grasp {g} contact {i} is zero")
    inward = -nrm / length[:, :, None]

    metric = check_choice(metric, "metric", METRICS)
    if isinstance(friction, str):
        friction = friction_model(friction)
    if not isinstance(friction, FrictionModel):
        raise TypeError(f"`friction` must be a FrictionModel or its name, got {type(friction).__name__}")
    if isinstance(friction, SoftFinger) and space == 2:
        raise ValueError("`friction` SoftFinger needs spatial (3-D) contacts")
    base_mu = _model_mu(friction)
    mus: NDArray[np.float64] | None = None
    if mu is not None:
        if base_mu is None:
            raise ValueError(f"`mu` is given but `friction` {friction.name!r} has no friction coefficient")
        arr = as_float_array(mu, "mu", ndim=(0, 1, 2))
        if arr.ndim == 1 and arr.shape != (n_grasps,):
            raise ValueError(f"`mu` must be a number, an ({n_grasps},) or an ({n_grasps}, {k}) array, got shape {arr.shape}")
        if arr.ndim == 2 and arr.shape != (n_grasps, k):
            raise ValueError(f"`mu` must be a number, an ({n_grasps},) or an ({n_grasps}, {k}) array, got shape {arr.shape}")
        if np.any(arr < 0) or np.any(arr > MU_MAX):
            raise ValueError(f"`mu` must be >= 0 and <= {MU_MAX:g} (milpgrasp.friction.MU_MAX), got values from "
                             f"{arr.min():g} to {arr.max():g}")
        mus = np.broadcast_to(arr[:, None] if arr.ndim == 1 else arr, (n_grasps, k)).astype(np.float64)
    elif base_mu is not None:
        mus = np.full((n_grasps, k), base_mu)

    dim = 3 if space == 2 else 6
    if obj is not None:
        from .objects import RigidObject

        if not isinstance(obj, RigidObject):
            raise TypeError(f"`obj` must be a RigidObject (see load_object), got {type(obj).__name__}")
        if center is not None or torque_scale is not None:
            raise ValueError("give either `obj` (its centre of mass and ellipsoid norm) or `center` and "
                             "`torque_scale`, not both")
        if obj.dim != space:
            raise ValueError(f"`obj` is {obj.dim}-D but `points` have {space} coordinates")
        centers = np.broadcast_to(np.asarray(obj.center_of_mass, dtype=np.float64), (n_grasps, space))
        transform = _object_norm(obj)
    else:
        if center is None:
            raise ValueError("`center` (or `obj`) is required: torques are taken about the object's centre "
                             "of mass, which the contacts alone do not tell")
        c = as_float_array(center, "center", ndim=(1, 2))
        if c.shape not in ((space,), (n_grasps, space)):
            raise ValueError(f"`center` must have shape ({space},) or ({n_grasps}, {space}), got {c.shape}")
        centers = np.broadcast_to(c, (n_grasps, space))
        scale = 1.0 if torque_scale is None else check_real(torque_scale, "torque_scale", low=0.0, low_open=True)
        transform = np.diag(np.r_[np.ones(space), np.full(dim - space, 1.0 / scale)])
    g_wrench = np.zeros(dim)
    if gravity is not None:
        if np.ndim(gravity) == 0:
            g = check_real(gravity, "gravity", low=0.0)
            g_wrench[space - 1] = -g
        else:
            g_wrench[:space] = as_float_array(gravity, "gravity", shape=(space,))
    from .problem_geometry import check_centre_in_range

    check_centre_in_range(transform, -g_wrench, g_wrench, True)  # (a weight beyond range: NaN scores otherwise)
    return GraspGeometry(pts, inward, mus, np.ascontiguousarray(centers), transform, -g_wrench, friction, metric)


def _force_columns(geo: GraspGeometry) -> NDArray[np.float64]:
    """Contact forces ``(M, k, g, space)`` of the polyhedral models (unit normal component)."""
    from .contacts import tangent_frames

    n_grasps, k, space = geo.points.shape
    n = geo.inward
    if isinstance(geo.friction, Frictionless):
        return n[:, :, None, :]
    assert isinstance(geo.friction, PyramidFriction) and geo.mu is not None
    tang = tangent_frames(n.reshape(-1, space)).reshape(n_grasps, k, space - 1, space)
    if space == 2:
        coef = np.array([1.0, -1.0])
        return n[:, :, None, :] + geo.mu[:, :, None, None] * coef[None, None, :, None] * tang[:, :, 0][:, :, None, :]
    e = geo.friction.edges
    a = 2.0 * np.pi * np.arange(e) / e
    ratio = 1.0 if geo.friction.inscribed else 1.0 / np.cos(np.pi / e)
    r = (geo.mu * ratio)[:, :, None, None]
    circle = np.cos(a)[None, None, :, None] * tang[:, :, 0][:, :, None, :] + np.sin(a)[None, None, :, None] * tang[:, :, 1][:, :, None, :]
    return n[:, :, None, :] + r * circle


def _wrenches(geo: GraspGeometry, forces: NDArray[np.float64]) -> NDArray[np.float64]:
    """Normalised wrenches ``(M, k, g, dim)`` of forces ``(M, k, g, space)`` at the contacts."""
    arms = (geo.points - geo.centers[:, None, :])[:, :, None, :]
    if geo.space == 2:
        torque = arms[..., 0] * forces[..., 1] - arms[..., 1] * forces[..., 0]
        raw = np.concatenate([forces, torque[..., None]], axis=-1)
    else:
        raw = np.concatenate([forces, np.cross(np.broadcast_to(arms, forces.shape), forces)], axis=-1)
    return np.einsum("ab,mkgb->mkga", geo.transform, raw)


def grasp_wrenches(geo: GraspGeometry) -> NDArray[np.float64]:
    """The normalised wrench points ``(M, k, g, dim)`` of polyhedral grasps (frictionless: ``g = 1``)."""
    return _wrenches(geo, _force_columns(geo))


def _oracle_model(model: FrictionModel) -> FrictionModel:
    """The model the oracle sees: ``mu = 1``, each contact's own mu scaled into its bases."""
    if isinstance(model, Coulomb):
        return Coulomb(1.0)
    if isinstance(model, PyramidFriction):
        return PyramidFriction(1.0, model.edges, model.inscribed)
    if isinstance(model, SoftFinger):
        return SoftFinger(1.0, model.torsional_mu)
    return model


def _oracle_bases(geo: GraspGeometry, g: int) -> NDArray[np.float64]:
    """Normalised wrench bases ``(k, dim, m)`` of grasp `g`, tangential columns times mu_i."""
    from .contacts import tangent_frames
    from .problem_geometry import contact_wrench_bases

    pts, n = geo.points[g], geo.inward[g]
    full = contact_wrench_bases(pts - geo.centers[g], n, tangent_frames(n))
    m = geo.friction.columns(geo.dim)
    bases = np.einsum("ab,kbm->kam", geo.transform, full[:, :, :m])
    if geo.mu is not None:
        t_end = m - 1 if isinstance(geo.friction, SoftFinger) else m
        bases[:, :, 1:t_end] *= geo.mu[g][:, None, None]
    return bases


def _kernels() -> Any:
    from ._interrupt import import_deferred

    return import_deferred("milpgrasp._score_kernels")


def polytope_q1(wrench_points: NDArray[np.float64], center: NDArray[np.float64]) -> dict[str, NDArray[Any]]:
    """Exact Q1 of many polytope grasps (the compiled kernels).

    Parameters
    ----------
    wrench_points : (M, n, dim) float
        The wrench points of each grasp (the origin is added here).
    center : (dim,) float
        The disturbance centre.

    Returns
    -------
    dict with ``quality``, ``margin``, ``force_closure``, ``direction``, ``method`` arrays.
    """
    kern = _kernels()
    n_grasps, n, dim = wrench_points.shape
    x = np.empty((n_grasps, n + 1, dim))
    x[:, 0] = -center
    x[:, 1:] = wrench_points - center
    scale = np.maximum(np.abs(x).max(axis=(1, 2)), 1e-300)

    def separated(points):
        """Wolfe's nearest points of the hulls, and whether each strictly separates the origin
        (every point has ``p . nearest > 0``: a certificate, never a rounding verdict)."""
        dist = np.empty(points.shape[0])
        nearest = np.empty((points.shape[0], dim))
        kern.batch_min_norm(points, dist, nearest)
        gap = np.einsum("mnd,md->mn", points, nearest).min(axis=1)
        return dist, nearest, (dist > 0) & (gap > 1e-12 * scale[: points.shape[0]] ** 2)

    dist, nearest, outside = separated(x)
    quality = np.zeros(n_grasps)
    margin = np.where(outside, -dist, 0.0)
    direction = np.zeros((n_grasps, dim))
    status = np.zeros(n_grasps, np.int64)
    with np.errstate(invalid="ignore", divide="ignore"):
        direction[outside] = -nearest[outside] / dist[outside, None]
    if not np.any(center):
        # centre at the origin (a vertex of K): interior iff interior to the hull of the wrenches
        # alone, so a hull of them that misses the origin is not force closure (origin on K's boundary)
        dv, nv, missed = separated(np.ascontiguousarray(x[:, 1:]))
        boundary = missed & ~outside
        with np.errstate(invalid="ignore", divide="ignore"):
            direction[boundary] = -nv[boundary] / dv[boundary, None]
        outside_or_boundary = outside | boundary
    else:
        outside_or_boundary = outside
    inside = np.flatnonzero(~outside_or_boundary)
    if inside.size:
        vals = np.empty(inside.size)
        st = np.empty(inside.size, np.int64)
        dirs = np.empty((inside.size, dim))
        kern.batch_q1(np.ascontiguousarray(x[inside]), vals, st, dirs)
        quality[inside] = vals
        margin[inside] = vals
        status[inside] = st
        direction[inside] = dirs
    method = np.where(outside, "nearest", np.where(status == 1, "hull", "boundary"))
    return {"quality": quality, "margin": margin, "force_closure": status == 1, "direction": direction,
            "method": method}


def score_grasps(
    points: ArrayLike,
    normals: ArrayLike,
    *,
    friction: FrictionModel | str = "frictionless",
    metric: str = "q1",
    mu: ArrayLike | None = None,
    center: ArrayLike | None = None,
    torque_scale: float | None = None,
    obj: RigidObject | None = None,
    gravity: ArrayLike | float | None = None,
    time_limit: float | None = None,
) -> GraspScores:
    """The true quality of many grasps given by contact points and outward normals.

    Parameters
    ----------
    points : (M, k, 3) or (M, k, 2) float
        Contact points of ``M`` grasps of ``k >= 2`` contacts (a 2-D array is one grasp).
    normals : (M, k, 3) or (M, k, 2) float
        The object's *outward* surface normals there (any nonzero length); each contact
        pushes along the inward normal.
    friction : FrictionModel or str, default "frictionless"
        A model (``PyramidFriction(mu, edges=8)``, ``Coulomb(mu)``, ...) or a name accepted
        by :func:`milpgrasp.friction.friction_model`.
    metric : {"q1", "qinf"}, default "q1"
    mu : float, (M,) or (M, k) float, optional
        Friction coefficients per grasp or per contact, in place of the model's ``mu``.
    center : (3,) or (M, 3) float, optional
        The point torques are taken about (the object's centre of mass). Required unless
        `obj` is given.
    torque_scale : float, optional
        Torques are divided by it (a length: Dex-Net's ``1 / torque_scaling``), default 1.
    obj : RigidObject, optional
        Take the centre of mass and the ellipsoid norm from the object (see the module
        docstring) instead of `center` and `torque_scale`.
    gravity : float or (3,) float, optional
        The object's weight at the centre, as in :meth:`SelectionProblem.from_contacts`
        (a magnitude means ``(0, 0, -g)``); the disturbance centre moves to minus its wrench.
    time_limit : float, optional
        Seconds for the grasps scored by the oracle (Q∞, cones, Q1 of grasps beyond
        :data:`_KERNEL_FASTER_UP_TO` wrench points), shared among them; a grasp reached after it
        gets the oracle's bracket at no effort (``exact`` False). The compiled Q1 kernels are not
        timed (about a millisecond a grasp).

    Returns
    -------
    GraspScores

    Examples
    --------
    >>> import numpy as np
    >>> from milpgrasp import PyramidFriction, score_grasps
    >>> p = np.array([[[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]]], dtype=float)
    >>> s = score_grasps(p, p, friction=PyramidFriction(0.5, edges=8), center=[0, 0, 0])
    >>> bool(s.force_closure[0]), bool(s.exact[0]), round(float(s.quality[0]), 4)
    (True, True, 0.3204)
    """
    start = time.perf_counter()
    geo = prepare_grasps(points, normals, friction=friction, metric=metric, mu=mu, center=center,
                         torque_scale=torque_scale, obj=obj, gravity=gravity)
    if time_limit is not None:
        time_limit = check_real(time_limit, "time_limit", low=0.0)
    return score_geometry(geo, time_limit=time_limit, start=start)


def score_geometry(geo: GraspGeometry, *, time_limit: float | None = None, start: float | None = None) -> GraspScores:
    """:func:`score_grasps` of grasps already checked by :func:`prepare_grasps`."""
    if start is None:
        start = time.perf_counter()
    n_grasps = geo.points.shape[0]
    x_c = geo.transform @ geo.required
    polyhedral = isinstance(geo.friction, (Frictionless, PyramidFriction))
    if polyhedral and geo.metric == "q1":
        w = grasp_wrenches(geo)
        flat = w.reshape(n_grasps, -1, geo.dim)
        if flat.shape[1] + 1 <= min(_MAX_KERNEL_POINTS, _KERNEL_FASTER_UP_TO):
            # while the kernels compile in the background (a first run), the oracle scores the
            # grasps, exactly for polytopes too, until they are ready for the rest
            head = _oracle_until_compiled(geo, x_c, start)
            if head is not None and len(head) == n_grasps:
                return head
            done = 0 if head is None else len(head)
            r = polytope_q1(np.ascontiguousarray(flat[done:]), x_c)
            q = np.maximum(r["quality"], 0.0)
            tail = GraspScores(quality=q, upper=q.copy(), exact=np.ones(q.shape[0], bool),
                               force_closure=r["force_closure"], margin=r["margin"], direction=r["direction"],
                               metric=geo.metric, friction=geo.friction.name, method=r["method"])
            return _joined(head, tail, time.perf_counter() - start)
    return _score_by_oracle(geo, x_c, time_limit, start)


def _oracle_until_compiled(geo: GraspGeometry, x_c: NDArray[np.float64], start: float) -> GraspScores | None:
    """The oracle's scores of the first grasps, in chunks, for as long as the Q1 kernels are not
    available (:func:`milpgrasp._jit.available` starts their compile in the background); None
    when they are available at once. Untimed, as the kernels are: exact for these polytopes."""
    from ._jit import available

    n_grasps = geo.points.shape[0]
    done = 0
    parts: list[GraspScores] = []
    while done < n_grasps and not available("milpgrasp._score_kernels"):
        rows = slice(done, min(done + _ORACLE_CHUNK, n_grasps))
        chunk = replace(geo, points=geo.points[rows], inward=geo.inward[rows], centers=geo.centers[rows],
                        mu=None if geo.mu is None else geo.mu[rows])
        parts.append(_score_by_oracle(chunk, x_c, None, start))
        done = rows.stop
    head = None
    for part in parts:
        head = part if head is None else _joined(head, part, 0.0)
    return head


def _joined(head: GraspScores | None, tail: GraspScores, wall_time: float) -> GraspScores:
    """The scores of `head`'s grasps followed by `tail`'s."""
    if head is None:
        return replace(tail, wall_time=wall_time)
    arrays = {name: np.concatenate([getattr(head, name), getattr(tail, name)])
              for name in ("quality", "upper", "exact", "force_closure", "margin", "direction", "method")}
    return GraspScores(**arrays, metric=tail.metric, friction=tail.friction, wall_time=wall_time)


def _score_by_oracle(geo: GraspGeometry, x_c: NDArray[np.float64], time_limit: float | None,
                     start: float) -> GraspScores:
    from .oracle import set_true_quality

    n_grasps = geo.points.shape[0]
    lower = np.empty(n_grasps)
    upper = np.empty(n_grasps)
    margin = np.empty(n_grasps)
    exact = np.empty(n_grasps, bool)
    direction = np.empty((n_grasps, geo.dim))
    method = np.empty(n_grasps, dtype=object)
    model = _oracle_model(geo.friction)
    for g in range(n_grasps):
        limit = None
        if time_limit is not None:
            left = time_limit - (time.perf_counter() - start)
            limit = max(left, 0.0) / (n_grasps - g)
        tq = set_true_quality(_oracle_bases(geo, g), geo.metric, center=x_c, friction=model,
                              rel_tol=CONE_REL_TOL, time_limit=limit,
                              warn=False)  # the scores' `exact` column says so for the batch
        lower[g] = tq.lower
        upper[g] = tq.upper
        margin[g] = tq.margin
        exact[g] = tq.exact
        direction[g] = tq.directions[0]
        method[g] = tq.method
    return GraspScores(quality=np.maximum(lower, 0.0), upper=np.maximum(upper, 0.0), exact=exact,
                       force_closure=lower > 0.0, margin=margin, direction=direction, metric=geo.metric,
                       friction=geo.friction.name, method=method.astype(str), wall_time=time.perf_counter() - start)
