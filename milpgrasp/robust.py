"""Robustness of grasps: quality under noise, the critical friction coefficient, robust selection.

* :func:`robust_quality`: the expected and worst-case quality of each grasp over seeded
  perturbations of its contacts (positions slid in the tangent plane, normals tilted, friction
  coefficients jittered), reported with its spread (Dex-Net's robust Ferrari-Canny is the mean);
* :func:`critical_mu`: the smallest friction coefficient at which each grasp is force closure
  with pyramid friction (graspnetAPI's score), by bisection on an exact test;
* :func:`robust_problem`: a :class:`~milpgrasp.SelectionProblem` whose rows are scenario x
  direction, built from ``S`` perturbed copies of the candidates, so that its max-min over all
  rows is the worst case over the scenarios (design notes, section 8). SATURATE and every exact
  method apply unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validation import SeedLike, as_rng, check_int, check_real
from .friction import FrictionModel, PyramidFriction

if TYPE_CHECKING:
    from .contacts import ContactSet
    from .objects import RigidObject
    from .problem import SelectionProblem
    from .scoring import GraspGeometry, GraspScores

__all__ = ["RobustScores", "robust_quality", "critical_mu", "perturb_contacts", "robust_problem"]


@dataclass(frozen=True)
class RobustScores:
    """Quality of ``M`` grasps over ``S`` sampled perturbations.

    Attributes
    ----------
    mean, std : (M,) float
        Mean and standard deviation of the (certified lower end of the) quality over the samples.
    stderr : (M,) float
        ``std / sqrt(S)``: the Monte Carlo error of `mean`.
    worst : (M,) float
        The lowest quality sampled (an upper bound on the true worst case over the noise).
    quantile : (M,) float
        The `q`-quantile of the sampled quality (``q`` as requested, default 0.05).
    force_closure_rate : (M,) float
        Share of the samples that are force closure.
    nominal : GraspScores
        The unperturbed scores.
    samples : (S, M) float
        Every sampled quality.
    """

    mean: NDArray[np.float64]
    std: NDArray[np.float64]
    stderr: NDArray[np.float64]
    worst: NDArray[np.float64]
    quantile: NDArray[np.float64]
    force_closure_rate: NDArray[np.float64]
    nominal: GraspScores
    samples: NDArray[np.float64]

    def __len__(self) -> int:
        return int(self.mean.shape[0])


def _tangent_noise(normals: NDArray[np.float64], sigma: float, gen: np.random.Generator) -> NDArray[np.float64]:
    """Gaussian vectors of std `sigma` per axis in the plane orthogonal to each unit normal."""
    z = gen.normal(scale=sigma, size=normals.shape)
    return z - np.sum(z * normals, axis=-1, keepdims=True) * normals


def perturb_contacts(
    points: NDArray[np.float64],
    inward: NDArray[np.float64],
    mu: NDArray[np.float64] | None,
    *,
    position_noise: float,
    normal_noise: float,
    mu_noise: float,
    gen: np.random.Generator,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64] | None]:
    """One perturbed copy of contacts (any leading shape, last axis the space).

    Positions move in the tangent plane (Gaussian, std `position_noise` per tangent axis);
    normals tilt by a tangential Gaussian of std `normal_noise` (about that many radians for
    small values) and are renormalised; friction coefficients get an additive Gaussian of std
    `mu_noise`, clipped at 0.
    """
    p = points + _tangent_noise(inward, position_noise, gen) if position_noise > 0 else points
    n = inward
    if normal_noise > 0:
        n = inward + _tangent_noise(inward, normal_noise, gen)
        n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    m = mu
    if mu is not None and mu_noise > 0:
        m = np.maximum(mu + gen.normal(scale=mu_noise, size=mu.shape), 0.0)
    return p, n, m


def _check_noise(position_noise: float, normal_noise: float, mu_noise: float) -> tuple[float, float, float]:
    return (check_real(position_noise, "position_noise", low=0.0), check_real(normal_noise, "normal_noise", low=0.0),
            check_real(mu_noise, "mu_noise", low=0.0))


def robust_quality(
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
    position_noise: float = 0.0,
    normal_noise: float = 0.0,
    mu_noise: float = 0.0,
    n_samples: int = 100,
    q: float = 0.05,
    rng: SeedLike = 0,
    time_limit: float | None = None,
) -> RobustScores:
    """Expected and worst-case quality of grasps under contact noise (seeded Monte Carlo).

    Parameters
    ----------
    points, normals, friction, metric, mu, center, torque_scale, obj, gravity
        As for :func:`milpgrasp.score_grasps` (outward normals).
    position_noise : float, default 0
        Std of the contacts' slide in their tangent plane, per axis (the points' units).
    normal_noise : float, default 0
        Std of the normals' tilt (radians, for small values).
    mu_noise : float, default 0
        Std of an additive Gaussian on each contact's friction coefficient (clipped at 0).
    n_samples : int, default 100
        Perturbations ``S`` per grasp (all grasps are scored in one batch of ``S * M``).
    q : float, default 0.05
        The quantile reported in :attr:`RobustScores.quantile`.
    rng : int, Generator or None, default 0
        Seed.
    time_limit : float, optional
        Passed to the scoring of the samples (oracle cases only).

    Returns
    -------
    RobustScores

    Examples
    --------
    >>> import numpy as np
    >>> from milpgrasp import PyramidFriction, robust_quality
    >>> p = np.array([[[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]]], dtype=float)
    >>> r = robust_quality(p, p, friction=PyramidFriction(0.5, edges=8), center=[0, 0, 0],
    ...                    position_noise=0.05, normal_noise=0.05, n_samples=20, rng=0)
    >>> bool(r.worst[0] <= r.mean[0] <= r.nominal.quality[0] + 0.05)
    True
    """
    from .scoring import prepare_grasps, score_geometry

    geo = prepare_grasps(points, normals, friction=friction, metric=metric, mu=mu, center=center,
                         torque_scale=torque_scale, obj=obj, gravity=gravity)
    position_noise, normal_noise, mu_noise = _check_noise(position_noise, normal_noise, mu_noise)
    if mu_noise > 0 and geo.mu is None:
        raise ValueError(f"`mu_noise` is given but `friction` {geo.friction.name!r} has no friction coefficient")
    n_samples = check_int(n_samples, "n_samples", low=1)
    q = check_real(q, "q", low=0.0, high=1.0)
    gen = as_rng(rng)
    nominal = score_geometry(geo, time_limit=time_limit)
    samples = sample_scores(geo, n_samples, position_noise=position_noise, normal_noise=normal_noise,
                            mu_noise=mu_noise, gen=gen, time_limit=time_limit)
    quality = samples.quality.reshape(n_samples, -1)
    fc = samples.force_closure.reshape(n_samples, -1)
    std = quality.std(axis=0, ddof=1) if n_samples > 1 else np.zeros(quality.shape[1])
    return RobustScores(mean=quality.mean(axis=0), std=std, stderr=std / np.sqrt(n_samples), worst=quality.min(axis=0),
                        quantile=np.quantile(quality, q, axis=0), force_closure_rate=fc.mean(axis=0),
                        nominal=nominal, samples=quality)


def sample_scores(geo: GraspGeometry, n_samples: int, *, position_noise: float, normal_noise: float,
                  mu_noise: float, gen: np.random.Generator, time_limit: float | None = None) -> GraspScores:
    """Scores of ``n_samples`` perturbed copies of every grasp, sample-major (``S * M`` rows)."""
    from .scoring import score_geometry

    reps = (n_samples, 1, 1)
    pts = np.tile(geo.points, reps)
    inward = np.tile(geo.inward, reps)
    mu = None if geo.mu is None else np.tile(geo.mu, (n_samples, 1))
    p, n, m = perturb_contacts(pts, inward, mu, position_noise=position_noise, normal_noise=normal_noise,
                               mu_noise=mu_noise, gen=gen)
    big = replace(geo, points=p, inward=n, mu=m, centers=np.tile(geo.centers, (n_samples, 1)))
    return score_geometry(big, time_limit=time_limit)


def critical_mu(
    points: ArrayLike,
    normals: ArrayLike,
    *,
    edges: int = 8,
    inscribed: bool = True,
    mu_max: float = 4.0,
    tol: float = 1e-4,
) -> NDArray[np.float64]:
    """The smallest friction coefficient at which each grasp is force closure (pyramid friction).

    Force closure (the contact wrenches positively span the wrench space) does not depend on
    the centre torques are taken about nor on the norm, and grows with ``mu`` (each pyramid
    contains the smaller ones), so the answer is found by bisection on an exact test: the
    origin lies in the hull of the edge wrenches (Wolfe's nearest-point algorithm, compiled,
    over the batch) and the wrenches span the space.

    Parameters
    ----------
    points, normals : (M, k, 3) or (M, k, 2) float
        As for :func:`milpgrasp.score_grasps` (outward normals).
    edges : int, default 8
        Pyramid edges.
    inscribed : bool, default True
        Inscribed pyramids (inside the Coulomb cone: the cone's critical coefficient is at most
        the answer, and at least ``cos(pi / edges)`` times it).
    mu_max : float, default 4
        Largest coefficient tried: a grasp not force closure there gets ``inf``.
    tol : float, default 1e-4
        Absolute width of the final bisection interval (its upper end is returned).

    Returns
    -------
    mu : (M,) float
        0 for grasps force closure without friction, ``inf`` above `mu_max`.

    Examples
    --------
    >>> import numpy as np
    >>> from milpgrasp import critical_mu
    >>> p = np.array([[[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]]], dtype=float)
    >>> float(critical_mu(p, p)[0]) < 1e-3
    True
    """
    from .scoring import prepare_grasps

    edges = check_int(edges, "edges", low=3)
    mu_max = check_real(mu_max, "mu_max", low=0.0, low_open=True)
    tol = check_real(tol, "tol", low=0.0, low_open=True)
    model = PyramidFriction(1.0, edges=edges, inscribed=inscribed)
    geo = prepare_grasps(points, normals, friction=model, center=as_center(points))
    # conditioning only (force closure is invariant): torques about each grasp's centroid over its size
    size = np.linalg.norm(geo.points - geo.centers[:, None, :], axis=2).max(axis=1)
    n_grasps = geo.points.shape[0]
    out = np.full(n_grasps, np.inf)
    closed_max = _closure(geo, np.full(n_grasps, mu_max), size, exact=False)
    closed_zero = _closure(geo, np.zeros(n_grasps), size, exact=True)
    out[closed_zero] = 0.0
    todo = np.flatnonzero(closed_max & ~closed_zero)
    lo = np.zeros(n_grasps)
    hi = np.full(n_grasps, mu_max)
    # the origin in the hull (necessary, and sufficient but for degenerate grasps) by the fast
    # nearest-point test; then the facet test at the answer, and bisection with it above where
    # it fails (a pair of contacts closing a 5-D subspace leaves the origin on the boundary)
    _bisect(geo, size, lo, hi, todo, tol, exact=False)
    # closure at the answer: certified at once when a small cross-polytope about the origin lies
    # in the hull (Wolfe's "inside" is never wrong: its point is in the hull), else by the facets
    unsure = todo[~_cross_inside(geo, hi[todo], size, todo)]
    fails = unsure[~_closure(geo, hi[unsure], size, unsure, exact=True)]
    if fails.size:
        at_max = _closure(geo, np.full(fails.size, mu_max), size, fails, exact=True)
        hi[fails[~at_max]] = np.inf
        fails = fails[at_max]
        lo[fails] = hi[fails]
        hi[fails] = mu_max
        _bisect(geo, size, lo, hi, fails, tol, exact=True)
    out[todo] = hi[todo]
    return out


def _bisect(geo: GraspGeometry, size: NDArray[np.float64], lo: NDArray[np.float64], hi: NDArray[np.float64],
            active: NDArray[np.intp], tol: float, *, exact: bool) -> None:
    """Bisection in place on ``[lo, hi]`` (closure at `hi`, not at `lo`) down to width `tol`."""
    active = active[hi[active] - lo[active] > tol]
    while active.size:
        mid = 0.5 * (lo[active] + hi[active])
        ok = _closure(geo, mid, size, active, exact=exact)
        hi[active[ok]] = mid[ok]
        lo[active[~ok]] = mid[~ok]
        active = active[hi[active] - lo[active] > tol]


def as_center(points: ArrayLike) -> NDArray[np.float64]:
    """Each grasp's contact centroid ``(M, space)`` (a 2-D array is one grasp)."""
    arr = np.asarray(points, dtype=np.float64)
    if arr.ndim == 2:
        arr = arr[None]
    if arr.ndim != 3 or not np.all(np.isfinite(arr)):
        return np.zeros(arr.shape[-1] if arr.ndim else 3)  # prepare_grasps reports the real problem
    return arr.mean(axis=1)


#: Half-width of the cross-polytope of the sufficient interior test, relative to the wrenches' size.
_CROSS = 1e-6
#: The compiled kernels of the closure tests.
_KERNELS = "milpgrasp._score_kernels"


def _cross_inside(geo: GraspGeometry, mus: NDArray[np.float64], size: NDArray[np.float64],
                  which: NDArray[np.intp]) -> NDArray[np.bool_]:
    """Whether ``+-eps e_i`` (every axis) lie in the hull of the edge wrenches: the origin interior."""
    from ._jit import available
    from .scoring import _kernels

    if which.size == 0 or not available(_KERNELS):
        return np.zeros(which.size, dtype=bool)  # (no quick answer: the exact test decides)
    flat = _edge_wrenches(geo, mus, size, which)
    m, n, dim = flat.shape
    eps = _CROSS * np.abs(flat).max(axis=(1, 2))
    shifts = np.concatenate([np.eye(dim), -np.eye(dim)])  # (2 dim, dim)
    pts = flat[:, None, :, :] - eps[:, None, None, None] * shifts[None, :, None, :]
    pts = np.ascontiguousarray(pts.reshape(m * 2 * dim, n, dim))
    dist = np.empty(pts.shape[0])
    nearest = np.empty((pts.shape[0], dim))
    _kernels().batch_min_norm(pts, dist, nearest)
    inside = dist.reshape(m, 2 * dim) <= 1e-9 * np.maximum(np.abs(flat).max(axis=(1, 2)), 1.0)[:, None]
    return np.asarray(inside.all(axis=1))


def _edge_wrenches(geo: GraspGeometry, mus: NDArray[np.float64], size: NDArray[np.float64],
                   idx: NDArray[np.intp]) -> NDArray[np.float64]:
    """The pyramid edge wrenches ``(len(idx), k * edges, dim)`` at per-grasp coefficients `mus`,
    torques over each grasp's size (conditioning only)."""
    from .scoring import grasp_wrenches

    scale = np.where(size[idx] > 0, size[idx], 1.0)
    sub = replace(geo, points=geo.points[idx], inward=geo.inward[idx], centers=geo.centers[idx],
                  mu=np.broadcast_to(mus[:, None], (idx.size, geo.points.shape[1])).copy())
    w = grasp_wrenches(sub)
    w[..., geo.space:] /= scale[:, None, None, None]
    return np.ascontiguousarray(w.reshape(idx.size, -1, geo.dim))


def _closure(geo: GraspGeometry, mus: NDArray[np.float64], size: NDArray[np.float64],
             which: NDArray[np.intp] | None = None, *, exact: bool) -> NDArray[np.bool_]:
    """Force closure of the grasps `which` at per-grasp coefficients `mus` (for each of them).

    `exact`: the facet test (the origin interior to the hull); otherwise whether the origin
    lies in the hull and the wrenches span the space (necessary; the two differ only when the
    origin is on the boundary).
    """
    from ._jit import available
    from .scoring import _kernels

    idx = np.arange(geo.points.shape[0]) if which is None else which
    if idx.size == 0:
        return np.zeros(0, dtype=bool)
    dim = geo.dim
    flat = _edge_wrenches(geo, mus, size, idx)
    if not available(_KERNELS):
        return _hull_interior(flat)
    if exact:
        from .scoring import polytope_q1

        return np.asarray(polytope_q1(flat, np.zeros(dim))["force_closure"])
    dist = np.empty(idx.size)
    nearest = np.empty((idx.size, dim))
    _kernels().batch_min_norm(flat, dist, nearest)
    inside = dist <= 1e-9 * np.maximum(np.abs(flat).max(axis=(1, 2)), 1.0)
    # the origin in the hull and the wrenches spanning the space: interior (the hull holds a
    # strictly positive combination at any mu above the critical one)
    s = np.linalg.svd(flat, compute_uv=False)
    full = s[:, -1] > 1e-9 * s[:, 0]
    return inside & full


def _hull_interior(flat: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Whether the origin is interior to the hull of each grasp's points ``(M, n, dim)``, by
    Qhull's facets: the exact test while the compiled kernels are not available (a first run
    compiles them in the background), with the kernels' relative threshold."""
    from scipy.spatial import ConvexHull, QhullError

    from ._score_kernels import DEPENDENT, TIGHT

    out = np.zeros(flat.shape[0], dtype=bool)
    for g, pts in enumerate(flat):
        scale = np.abs(pts).max()
        if not scale > 0:
            continue
        xs = pts / scale
        s = np.linalg.svd(xs, compute_uv=False)
        if s[-1] <= DEPENDENT * s[0]:
            continue  # flat: the origin is not interior
        try:
            offsets = ConvexHull(xs).equations[:, -1]  # unit normals, n . x + offset <= 0 inside
        except QhullError:
            continue
        out[g] = bool(np.all(offsets < -TIGHT))
    return out


def robust_problem(
    contacts: ContactSet,
    k: int,
    *,
    n_scenarios: int = 20,
    position_noise: float = 0.0,
    normal_noise: float = 0.0,
    mu_noise: float = 0.0,
    rng: SeedLike = 0,
    include_nominal: bool = True,
    **options: Any,
) -> SelectionProblem:
    """A selection problem whose optimum is robust to contact noise: rows are scenario x direction.

    Each scenario perturbs every candidate (as :func:`robust_quality` does) and builds its table
    with :meth:`SelectionProblem.from_contacts` under the nominal problem's norm (the same
    ellipsoid and disturbance centre, so the rows are comparable); the tables are stacked. The
    margin of a set in the stacked problem is the minimum over scenarios of its (grid) margin,
    so the max-min machinery maximises the worst case over the scenarios.

    Parameters
    ----------
    contacts : ContactSet
        The nominal candidates.
    k : int
    n_scenarios : int, default 20
        Perturbed copies ``S`` (the nominal one is added as well when `include_nominal`).
    position_noise, normal_noise, mu_noise : float
        As for :func:`robust_quality`.
    rng : seed
    include_nominal : bool, default True
    **options
        Passed to :meth:`SelectionProblem.from_contacts` (``metric``, ``friction``,
        ``resolution``, ``directions``, ``gravity``, ``disturbances``, ...).

    Returns
    -------
    SelectionProblem
        A table problem (no geometry: the true-metric oracle does not apply to a stack), with
        ``(S + 1) * n_directions`` rows (``S *`` without the nominal copy).
    """
    from .contacts import ContactSet
    from .friction import friction_model
    from .problem import SelectionProblem

    if not isinstance(contacts, ContactSet):
        raise TypeError(f"`contacts` must be a ContactSet, got {type(contacts).__name__}")
    n_scenarios = check_int(n_scenarios, "n_scenarios", low=1)
    position_noise, normal_noise, mu_noise = _check_noise(position_noise, normal_noise, mu_noise)
    gen = as_rng(rng)
    nominal = SelectionProblem.from_contacts(contacts, k, **options)
    geo = nominal.geometry
    friction = options.get("friction")
    model = friction_model(friction) if friction is not None else None
    base_mu = getattr(model, "mu", None)
    if mu_noise > 0 and base_mu is None:
        raise ValueError("`mu_noise` needs a `friction` model with a friction coefficient")
    supports = [nominal.support] if include_nominal else []
    offsets = [nominal.offset] if include_nominal else []
    dirs = np.asarray(geo.directions)
    A = np.asarray(geo.transform)
    x_c = np.asarray(geo.center)
    from .contacts import tangent_frames
    from .problem_geometry import contact_wrench_bases

    assert model is None or isinstance(model, FrictionModel)
    fm = geo.friction
    for _ in range(n_scenarios):
        mu = None if base_mu is None else np.full(len(contacts), float(base_mu))
        p, n, m = perturb_contacts(np.asarray(contacts.points), np.asarray(contacts.normals), mu,
                                   position_noise=position_noise, normal_noise=normal_noise, mu_noise=mu_noise,
                                   gen=gen)
        full = contact_wrench_bases(p - np.asarray(geo.center_of_mass), n, tangent_frames(n))
        cols = fm.columns(geo.dim)
        bases = np.einsum("ab,kbm->kam", A, full[:, :, :cols])
        if m is not None and base_mu:
            t_end = cols - 1 if fm.name == "soft" else cols
            bases[:, :, 1:t_end] *= (m / float(base_mu))[:, None, None]
        supports.append(fm.support(bases, dirs))
        offsets.append(dirs @ x_c)
    return SelectionProblem.from_table(np.vstack(supports), k, metric=nominal.metric, offset=np.concatenate(offsets))
