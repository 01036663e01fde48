"""The true quality of a selected set: the minimum over the whole sphere, with the worst direction.

For a selected set ``S`` with wrench sets ``W_i`` (each containing the origin) and the
disturbance centre ``x_c``, the per-direction objective is

    ``phi(y) = agg_{i in S} h_{W_i}(y) - y . x_c``,   ``agg`` = sum (``"qinf"``) or max (``"q1"``),

the support function of ``K - x_c`` with ``K`` the Minkowski sum of the ``W_i`` (Q∞) or the hull
of the origin and the ``W_i`` (Q1). The *true margin* is ``min_{|y| = 1} phi(y)``; a table of
sampled directions only ever gives an upper bound on it. Two facts make it computable:

* when ``x_c`` lies inside ``K`` the minimum is the distance from ``x_c`` to the boundary, attained
  at a facet normal of ``K``; for polytopes this is a finite search (facet enumeration), or a
  branch-and-bound over cones of directions whose per-cell bound is a linear programme;
* when ``x_c`` lies outside, the minimum is ``-dist(x_c, K)``, attained at the unit vector from
  the nearest point of ``K`` to ``x_c``: a convex (second-order cone) projection, for polytopes
  and Coulomb or soft-finger cones alike. Any feasible point of ``K`` gives a lower bound and the
  exact ``phi`` at the direction it defines an upper bound, so the answer is a certified bracket.

Methods (:attr:`TrueQuality.method`):

``"facets"``
    Q∞ of polytopes with known edges: every facet of a Minkowski sum is orthogonal to
    ``dim - 1`` independent edge directions of the summands, so ``phi`` at the normals of all
    ``(dim-1)``-subsets of edge directions (both signs) contains its minimum. Used while the
    number of subsets is moderate.
``"hull"``
    Q1 of polytopes: the facets of ``ConvexHull(0, vertices)`` (Qhull).
``"cells"``
    Branch-and-bound over the faces of the cube ``[-1, 1]^dim``: a cell is a box on one face, a
    polyhedral cone of directions; on it ``min phi(y) / |y|`` is bounded below by the LP
    ``min phi(y)`` subject to ``D(y) = 1`` with ``D`` a linear over-estimate of ``|y|`` on the
    cone (an under-estimate for negative values). The LP's minimiser, normalised, gives an upper
    bound; cells are split until the bounds meet to ``1e-9``.
``"projection"``
    ``x_c`` outside (or on the boundary of) ``K``: the projection described above.
``"inner"``
    Coulomb and soft-finger cones with ``x_c`` inside: ``phi`` of the polytopes inscribed in the
    cones is below the true ``phi`` everywhere, so its exact minimum is a lower bound, and the
    true ``phi`` at its minimiser an upper bound. The inscribed polytopes are refined at the
    current worst direction (each contact gains the vertex of its cone that is extreme there)
    until the bracket is narrower than ``rel_tol`` of the value, or the effort runs out.

The table rows of new directions are ``friction.support(bases, y)`` with offsets ``y . x_c``
(:func:`direction_rows`), so a solver can append the worst directions of a set as lazy rows.
"""

import heapq
import itertools
import time
from dataclasses import dataclass
from math import comb

import numpy as np

from ._validation import as_float_array, check_choice, check_int, check_real
from .friction import Coulomb, Frictionless, FrictionModel, PyramidFriction, SoftFinger, matmul_rows
from .tolerances import TOL

__all__ = ["TrueQuality", "true_quality", "set_true_quality", "worst_directions", "direction_rows"]

METRICS = ("qinf", "q1")

#: Absolute-and-relative width below which a bracket counts as exact.
EXACT_WIDTH = 1e-9
#: Facet enumeration is used while it visits at most this many (dim-1)-subsets of edges.
_MAX_ENUMERATED = 1_500_000
#: Qhull is used for Q1 while the hull has at most this many points.
_MAX_HULL_POINTS = 500
_CHUNK = 20_000
_DEFAULT_MAX_CELLS = 20_000
_LOCAL_SUBSETS = 3000  # a cell whose active edges have at most this many (dim-1)-subsets is enumerated
_LP_MAX_LOSS = 0.05  # cells wider than this relative norm loss are split without an LP
_CONE_START = 16  # vertices of the first inscribed polygon of a cone's cross-section (twice that in 3-D)
_DESCENTS = 4  # local descents from the best seed directions before the branch-and-bound


@dataclass(frozen=True)
class TrueQuality:
    """The true quality of one selected set (over the whole sphere of directions).

    Attributes
    ----------
    margin : float
        The best known value of ``min_y phi(y)`` (the upper end of the bracket: the value at a
        direction actually found, so the table row of `directions`\\ [0] has this margin).
        Negative when the disturbance centre is outside the wrench set.
    quality : float
        ``max(margin, 0)``, the residual radius (the upper end: see `lower`).
    lower, upper : float
        A certified bracket on the true margin, ``lower <= min_y phi(y) <= upper = margin``;
        equal to within ``1e-9 * max(1, |upper|)`` when `exact`.
    exact : bool
        Whether ``upper - lower <= 1e-9 * max(1, |upper|)``.
    directions : (m, dim) float
        Unit directions attaining the smallest values found, the worst first (``phi`` of the
        first is `margin`): the minimising facet normal for polytopes.
    message : str
        What was done, and why the bracket is not tight when it is not (an effort limit).
    method : str
        ``"facets"``, ``"hull"``, ``"cells"``, ``"projection"`` or ``"inner"`` (module docstring).
    evaluations : int
        Facet normals, cells (LPs) or refinement rounds examined.
    wall_time : float
        Seconds.
    """

    margin: float
    quality: float
    lower: float
    upper: float
    exact: bool
    directions: np.ndarray
    message: str
    method: str
    evaluations: int = 0
    wall_time: float = 0.0

    @property
    def lower_quality(self):
        """``max(lower, 0)``: the certified lower end of the quality."""
        return max(self.lower, 0.0)

    def __float__(self):
        return float(self.quality)


# -- the wrench sets ------------------------------------------------------------------------------


@dataclass
class _Sets:
    """The selected wrench sets: the true ``phi`` and a polytope model of them.

    ``verts`` (k, g, dim): ``W_i ⊇ conv(0, verts[i])`` (equal when `polyhedral`);
    ``edges`` (E, dim) or None: directions parallel to every edge of every ``conv(0, verts[i])``.
    """

    bases: np.ndarray
    friction: FrictionModel
    center: np.ndarray
    metric: str
    verts: np.ndarray
    edges: object
    polyhedral: bool
    tangential: object = None  # (k, g, q) unit tangential points of the inner polytopes (cones only)
    scales: object = None  # (q,) the cone's tangential scales

    @property
    def dim(self):
        return self.bases.shape[1]

    def phi(self, dirs):
        """The true ``phi`` at unit directions ``dirs`` (n, dim)."""
        table = self.friction._support(self.bases, dirs)
        agg = table @ np.ones(table.shape[1]) if self.metric == "qinf" else table.max(axis=1)
        return agg - dirs @ self.center

    def phi_poly(self, dirs):
        """``phi`` of the polytope model (equal to :meth:`phi` when `polyhedral`)."""
        k, g, dim = self.verts.shape
        flat = np.ascontiguousarray(self.verts.reshape(k * g, dim).T)
        out = np.empty(dirs.shape[0])
        for start in range(0, dirs.shape[0], _CHUNK):
            block = matmul_rows(dirs[start:start + _CHUNK], flat).reshape(-1, k, g)
            h = np.maximum(block.max(axis=2), 0.0)
            out[start:start + _CHUNK] = h.sum(axis=1) if self.metric == "qinf" else h.max(axis=1)
        return out - dirs @ self.center

    def subgradients(self, dirs):
        """Points ``x`` of ``K - x_c`` with ``x . y = phi_poly(y)`` at each direction (n, dim)."""
        k, g, dim = self.verts.shape
        proj = np.einsum("nd,kgd->nkg", dirs, self.verts)
        best = proj.argmax(axis=2)
        val = np.take_along_axis(proj, best[:, :, None], axis=2)[:, :, 0]
        chosen = self.verts[np.arange(k)[None, :], best]  # (n, k, dim)
        chosen = np.where((val > 0.0)[:, :, None], chosen, 0.0)
        if self.metric == "qinf":
            x = chosen.sum(axis=1)
        else:
            top = np.where(val > 0.0, val, 0.0).argmax(axis=1)
            x = chosen[np.arange(dirs.shape[0]), top]
        return x - self.center


def _pyramid_edges(gens):
    """Edge directions of pyramids ``conv(0, gens[i])`` whose base vertices run round a polygon."""
    k, g, dim = gens.shape
    apex = gens.reshape(-1, dim)
    if g == 1:
        return apex
    if g == 2:
        return np.vstack([apex, gens[:, 0] - gens[:, 1]])
    base = np.roll(gens, -1, axis=1) - gens  # (k, g, dim)
    if g % 2 == 0:
        base = base[:, : g // 2]  # a centrally symmetric polygon: opposite edges are parallel
    return np.vstack([apex, base.reshape(-1, dim)])


def _cone_points(q, count):
    """Unit points on the sphere in R^q whose hull is a good inner approximation of the ball."""
    if q == 1:
        return np.array([[1.0], [-1.0]])
    if q == 2:
        a = 2.0 * np.pi * np.arange(count) / count
        return np.column_stack([np.cos(a), np.sin(a)])
    from .sphere import fibonacci_directions, sphere_directions

    if q == 3:
        return np.asarray(fibonacci_directions(count))
    return np.asarray(sphere_directions(2, q))


def _hull_edges(points):
    """Edge directions of ``ConvexHull(points)`` (a superset: triangulated facets add diagonals)."""
    q = points.shape[1]
    if q == 1:
        return points[:1] - points[1:2]
    if q == 2:
        order = np.argsort(np.arctan2(points[:, 1], points[:, 0]))
        p = points[order]
        return np.roll(p, -1, axis=0) - p
    from scipy.spatial import ConvexHull

    simplices = ConvexHull(points).simplices
    pairs = set()
    for s in simplices:
        for a, b in itertools.combinations(sorted(s), 2):
            pairs.add((a, b))
    pairs = np.array(sorted(pairs))
    return points[pairs[:, 0]] - points[pairs[:, 1]]


def _cone_model(bases, friction):
    """(scales of the tangential columns, number of tangential columns) of a cone model."""
    m = bases.shape[2]
    if isinstance(friction, Coulomb):
        return np.full(m - 1, friction.mu)
    return friction._scales(m)


def _make_sets(bases, friction, center, metric, *, inner_points=None):
    k, dim, m = bases.shape
    if isinstance(friction, Frictionless):
        verts = np.ascontiguousarray(bases[:, :, 0][:, None, :])
        return _Sets(bases, friction, center, metric, verts, verts[:, 0, :], True)
    if isinstance(friction, PyramidFriction):
        gens = friction.generators(bases)
        return _Sets(bases, friction, center, metric, gens, _pyramid_edges(gens), True)
    if isinstance(friction, (Coulomb, SoftFinger)):
        scales = _cone_model(bases, friction)
        q = scales.size
        if q == 1:  # a planar cone is exactly its two edges
            pts = np.array([[1.0], [-1.0]])
            gens = bases[:, :, 0][:, None, :] + np.einsum("kd,g->kgd", bases[:, :, 1] * scales[0], pts[:, 0])
            return _Sets(bases, friction, center, metric, gens, _pyramid_edges(gens), True)
        if inner_points is None:
            start = _CONE_START if q == 2 else 2 * _CONE_START
            inner_points = np.broadcast_to(_cone_points(q, start), (k, start, q))
        return _inner_sets(bases, friction, center, metric, scales, np.array(inner_points))
    raise TypeError(f"`friction`: no oracle for {type(friction).__name__}")


def _inner_sets(bases, friction, center, metric, scales, tangential):
    """The polytopes ``conv(0, G_0 + G_t diag(scales) u)`` over unit tangential points ``u``."""
    tb = bases[:, :, 1:] * scales  # (k, dim, q)
    verts = bases[:, :, 0][:, None, :] + np.einsum("kdq,kgq->kgd", tb, tangential)
    edges = [verts.reshape(-1, bases.shape[1])]
    for i in range(bases.shape[0]):
        edges.append(_hull_edges(tangential[i]) @ tb[i].T)
    edges = np.vstack(edges)
    return _Sets(bases, friction, center, metric, verts, edges, False, tangential, scales)


# -- exact methods for polytopes ------------------------------------------------------------------


class _Best:
    """The `count` lowest values seen and their directions."""

    def __init__(self, count):
        self.count = count
        self.values = np.empty(0)
        self.dirs = None

    def add(self, values, dirs):
        if values.size == 0:
            return
        take = min(self.count, values.size)
        part = np.argpartition(values, take - 1)[:take]
        vals = np.concatenate([self.values, values[part]])
        ds = dirs[part] if self.dirs is None else np.vstack([self.dirs, dirs[part]])
        order = np.argsort(vals, kind="stable")
        keep = []
        for j in order:  # distinct directions only
            if all(np.abs(ds[j] - ds[i]).max() > 1e-12 for i in keep):
                keep.append(j)
            if len(keep) == self.count:
                break
        self.values = vals[keep]
        self.dirs = ds[keep]

    @property
    def value(self):
        return float(self.values[0]) if self.values.size else np.inf


def _rank(x):
    if x.shape[0] == 0:
        return 0
    s = np.linalg.svd(x, compute_uv=False)
    return 0 if s[0] <= TOL.zero else int(np.sum(s > TOL.rank * s[0]))


def _facets(sets, best):
    """Q∞ of polytopes: ``phi_poly`` at +-every normal of ``dim - 1`` edge directions."""
    from .metrics import _zonotope_normals

    n = 0
    for normals in _zonotope_normals(sets.edges):
        both = np.vstack([normals, -normals])
        best.add(sets.phi_poly(both), both)
        n += both.shape[0]
    return n


def _hull(sets, best):
    """Q1 of polytopes: the facets of ``ConvexHull(0, vertices)``."""
    from scipy.spatial import ConvexHull, QhullError

    dim = sets.dim
    pts = np.vstack([np.zeros((1, dim)), sets.verts.reshape(-1, dim)])
    try:
        eq = ConvexHull(pts).equations
    except QhullError:
        return None
    normals = eq[:, :dim] / np.linalg.norm(eq[:, :dim], axis=1, keepdims=True)
    best.add(sets.phi_poly(normals), normals)
    return normals.shape[0]


# -- the projection (centre outside) --------------------------------------------------------------


def _projection(sets):
    """``(lower, upper, direction)`` bracketing ``-dist(x_c, K)`` (a second-order cone programme).

    Exact cones for Coulomb and soft fingers, the vertices for polytopes. ``lower`` is
    ``-|p - x_c|`` for a point ``p`` of ``K`` made exactly feasible, ``upper`` the true ``phi``
    at ``(x_c - p) / |x_c - p|``.
    """
    import clarabel
    import scipy.sparse as sp

    k, dim, m = sets.bases.shape
    if sets.polyhedral:
        g = sets.verts.shape[1]
        gen = sets.verts.reshape(k * g, dim).T  # (dim, k g)
        n_f = k * g
    else:
        tb = np.concatenate([sets.bases[:, :, :1], sets.bases[:, :, 1:] * sets.scales], axis=2)
        gen = tb.transpose(1, 0, 2).reshape(dim, k * m)  # (dim, k m): per contact (f0, scaled tangential)
        n_f = k * m
    n = n_f + 1  # the forces and the distance s
    rows, blocks, cones = [], [], []
    # budget: sum of the normal components <= 1 per contact (qinf) or overall (q1)
    normal_cols = np.arange(k) * (g if sets.polyhedral else m)
    if sets.polyhedral:
        per = [np.arange(i * g, (i + 1) * g) for i in range(k)]
        a_nonneg = -sp.eye(n_f, n, format="csc")
        rows.append(a_nonneg)
        blocks.append(np.zeros(n_f))
        cones.append(clarabel.NonnegativeConeT(n_f))
    else:
        per = [np.array([c]) for c in normal_cols]
    if sets.metric == "qinf":
        budget = sp.lil_matrix((k, n))
        for i, cols in enumerate(per):
            budget[i, cols] = 1.0
        rows.append(budget.tocsc())
        blocks.append(np.ones(k))
        cones.append(clarabel.NonnegativeConeT(k))
    else:
        budget = sp.lil_matrix((1, n))
        for cols in per:
            budget[0, cols] = 1.0
        rows.append(budget.tocsc())
        blocks.append(np.ones(1))
        cones.append(clarabel.NonnegativeConeT(1))
    if not sets.polyhedral:
        for i in range(k):
            cols = np.arange(i * m, (i + 1) * m)
            a = sp.csc_matrix((-np.ones(m), (np.arange(m), cols)), shape=(m, n))
            rows.append(a)
            blocks.append(np.zeros(m))
            cones.append(clarabel.SecondOrderConeT(m))
    dist = sp.lil_matrix((dim + 1, n))
    dist[0, n_f] = -1.0
    dist[1:, :n_f] = -gen
    rows.append(dist.tocsc())
    blocks.append(np.concatenate([[0.0], -sets.center]))
    cones.append(clarabel.SecondOrderConeT(dim + 1))
    a_all = sp.vstack(rows, format="csc")
    b_all = np.concatenate(blocks)
    cost = np.zeros(n)
    cost[n_f] = 1.0
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = 1e-12
    settings.tol_gap_rel = 1e-12
    settings.tol_feas = 1e-12
    settings.tol_ktratio = 1e-10
    solver = clarabel.DefaultSolver(sp.csc_matrix((n, n)), cost, a_all, b_all, cones, settings)
    sol = solver.solve()
    f = np.asarray(sol.x)[:n_f]
    # make the forces exactly feasible, so that p is a point of K
    if sets.polyhedral:
        f = np.maximum(f, 0.0).reshape(k, g)
        if sets.metric == "qinf":
            f /= np.maximum(f.sum(axis=1, keepdims=True), 1.0)
        else:
            f /= max(f.sum(), 1.0)
    else:
        f = f.reshape(k, m).copy()
        f[:, 0] = np.maximum(f[:, 0], np.linalg.norm(f[:, 1:], axis=1))
        if sets.metric == "qinf":
            f /= np.maximum(f[:, :1], 1.0)
        else:
            f /= max(f[:, 0].sum(), 1.0)
    lower, upper, y = _bracket_from_point(sets, gen @ f.ravel())
    if sets.polyhedral and y is not None and upper - lower > _tol(upper):
        polished = _polish_projection(sets, gen, f)
        if polished is not None:
            lo2, up2, y2 = _bracket_from_point(sets, polished)
            if y2 is not None and up2 - lo2 < upper - lower:
                lower, upper, y = lo2, up2, y2
    return lower, upper, y


def _bracket_from_point(sets, p):
    """``(-|x_c - p|, phi((x_c - p) / |x_c - p|), direction)`` for a point ``p`` of ``K``."""
    gap = sets.center - p
    d = float(np.linalg.norm(gap))
    if d <= TOL.zero:
        return -d, None, None
    y = gap / d
    return -d, float(sets.phi(y[None, :])[0]), y


def _polish_projection(sets, gen, f):
    """The exact nearest point on the face the conic solution identifies (an equality-constrained
    least-squares problem on its active vertices), made feasible; None when it is not feasible."""
    k, g = f.shape
    active = f > 1e-7 * max(1.0, float(f.max()))
    if not active.any():
        return None
    if sets.metric == "qinf":
        groups = [np.flatnonzero(active[i]) + i * g for i in range(k)]
        tight = [grp for i, grp in enumerate(groups) if grp.size and f[i].sum() > 1.0 - 1e-7]
    else:
        flat = np.flatnonzero(active.ravel())
        groups = [flat]
        tight = [flat] if f.sum() > 1.0 - 1e-7 else []
    cols = np.concatenate([grp for grp in groups if grp.size])
    v = gen[:, cols]
    n_c = cols.size
    a = np.zeros((len(tight), n_c))
    position = {c: j for j, c in enumerate(cols)}
    for r, grp in enumerate(tight):
        a[r, [position[c] for c in grp]] = 1.0
    kkt = np.block([[v.T @ v, a.T], [a, np.zeros((len(tight), len(tight)))]])
    rhs = np.concatenate([v.T @ sets.center, np.ones(len(tight))])
    sol = np.linalg.lstsq(kkt, rhs, rcond=None)[0]
    lam = sol[:n_c]
    if lam.min() < -1e-9:
        return None
    full = np.zeros(k * g)
    full[cols] = np.maximum(lam, 0.0)
    full = full.reshape(k, g)
    if sets.metric == "qinf":
        full /= np.maximum(full.sum(axis=1, keepdims=True), 1.0)
    else:
        full /= max(full.sum(), 1.0)
    return gen @ full.ravel()


# -- the branch-and-bound over cells of directions ------------------------------------------------


class _CellLP:
    """``min phi_poly(y)`` over a cone of directions with a linear normalisation ``D(y) = 1``.

    The LP is rebuilt per cell with only the rows that can matter there. ``phi_poly`` is a sum
    (Q∞) or a max (Q1) of groups ``max(0, max_v v . y)``; on a cone generated by its corner rays,
    a linear function that is below another at every corner is below it on the whole cone, so a
    vertex dominated at the corners is dropped exactly, a group with one surviving vertex is
    linear and joins the objective, and a cell with no kinked group needs no LP at all (a
    linear-fractional minimum is attained at a corner).
    """

    def __init__(self, sets):
        import highspy

        from .solvers._highs import new_highs

        self.hs = highspy
        k, g, dim = sets.verts.shape
        self.dim = dim
        self.qinf = sets.metric == "qinf"
        # columns per group, the origin last
        if self.qinf:
            cols = np.concatenate([sets.verts, np.zeros((k, 1, dim))], axis=1)  # (k, g + 1, dim)
        else:
            cols = np.concatenate([sets.verts.reshape(1, k * g, dim), np.zeros((1, 1, dim))], axis=1)
        self.cols = cols
        self.flat = np.ascontiguousarray(cols.reshape(-1, dim).T)
        self.center = sets.center
        self.inf = highspy.kHighsInf
        self.h = new_highs(presolve="off", primal_feasibility_tolerance=1e-10, dual_feasibility_tolerance=1e-10)
        self.optimal = highspy.HighsModelStatus.kOptimal
        self.n_lp = 0

    def _kept(self, vals):
        """(n_groups, c) bool: columns not dominated at every corner by a corner-argmax column."""
        n_c, n_groups, c = vals.shape
        if c <= 12:
            ge = (vals[:, :, None, :] >= vals[:, :, :, None]).all(axis=0)  # [g, j, j'] : j' >= j everywhere
            gt = (vals[:, :, None, :] > vals[:, :, :, None]).any(axis=0)
            earlier = np.arange(c)[None, :] < np.arange(c)[:, None]  # [j, j'] : j' < j
            dominated = ge & (gt | earlier[None])
            dominated[:, np.arange(c), np.arange(c)] = False
            return ~dominated.any(axis=2)
        # many columns: test domination by the columns that are largest at some corner only
        tops = vals.argmax(axis=2)  # (n_c, n_groups)
        top_vals = vals[:, np.arange(n_groups)[None, :], tops]  # [x, m, g] = vals[x, g, tops[m, g]]
        ge = (top_vals[..., None] >= vals[:, None]).all(axis=0)  # (m, g, j)
        gt = (top_vals[..., None] > vals[:, None]).any(axis=0)
        col = np.arange(c)
        dominated = ge & (gt | (tops[:, :, None] < col)) & (tops[:, :, None] != col)
        return ~dominated.any(axis=0)

    def local_edges(self, corner_dirs, limit):
        """Differences of the vertices that can be extreme somewhere in the cell, or None if their
        ``(dim-1)``-subsets exceed `limit`.

        A vertex below another at every corner ray is below it on the whole closed cell, so it is
        extreme nowhere there; the faces of every group at a direction inside the cell are spanned
        by differences of the others, and so is every facet of the set whose normal lies in it.
        """
        n_groups, c, dim = self.cols.shape
        vals = (corner_dirs @ self.flat).reshape(-1, n_groups, c)
        if c <= 12:
            strict = (vals[:, :, None, :] > vals[:, :, :, None]).all(axis=0)  # [g, j, j']: j' > j everywhere
            alive = ~strict.any(axis=2)
        else:
            tops = vals.argmax(axis=2)
            top_vals = vals[:, np.arange(n_groups)[None, :], tops]
            alive = ~(top_vals[..., None] > vals[:, None]).all(axis=0).any(axis=0)
        counts = alive.sum(axis=1)
        n_edges = int((counts * (counts - 1) // 2).sum())
        if comb(n_edges, dim - 1) > limit:
            return None
        edges = []
        for grp in np.flatnonzero(counts > 1):
            pts = self.cols[grp, alive[grp]]
            i, j = np.triu_indices(pts.shape[0], 1)
            edges.append(pts[i] - pts[j])
        return np.vstack(edges) if edges else np.zeros((0, dim))

    def solve(self, axis, sign, lo, hi, over, centre, corner_dirs):
        """(lower bound on ``min phi_poly(y) / |y|`` over the cell, a minimising direction)."""
        dim = self.dim
        n_groups, c, _ = self.cols.shape
        vals = (corner_dirs @ self.flat).reshape(-1, n_groups, c)
        kept = self._kept(vals)
        n_kept = kept.sum(axis=1)
        linear = np.zeros(dim) - self.center
        single = n_kept == 1
        if single.any():
            which = kept[single].argmax(axis=1)
            linear += self.cols[np.flatnonzero(single), which].sum(axis=0)
        kinked = np.flatnonzero(n_kept > 1)
        if kinked.size == 0:
            num = corner_dirs @ linear
            ratios = np.minimum(num / (corner_dirs @ over), num / (corner_dirs @ centre))
            j = int(ratios.argmin())
            return float(ratios[j]), corner_dirs[j]
        value, y = self._lp(axis, sign, lo, hi, over, linear, kept, kinked)
        if value is not None and value < 0.0:
            value, y2 = self._lp(axis, sign, lo, hi, centre, linear, kept, kinked)
            y = y2 if y2 is not None else y
        if value is None:
            return None, None
        return value, y

    def _lp(self, axis, sign, lo, hi, norm_row, linear, kept, kinked):
        from .solvers._highs import run_highs

        hs, dim, inf = self.hs, self.dim, self.inf
        n_t = kinked.size
        n_cols = dim + n_t
        rows_v, rows_t = [], []
        for j, grp in enumerate(kinked):
            cols = np.flatnonzero(kept[grp, :-1])  # the origin is the bound t >= 0
            rows_v.append(self.cols[grp, cols])
            rows_t.append(np.full(cols.size, dim + j))
        verts = np.vstack(rows_v)
        t_idx = np.concatenate(rows_t)
        n_v = verts.shape[0]
        others = [b for b in range(dim) if b != axis]
        n_cone = 2 * (dim - 1)
        # vertex rows: t - v . y >= 0 (dim + 1 entries); cone rows: y_b - bound * sign * y_a (2 entries);
        # the normalisation row (dim entries)
        val = np.concatenate([np.hstack([-verts, np.ones((n_v, 1))]).ravel(),
                              np.ravel([[1.0, -lo[j] * sign, 1.0, -hi[j] * sign] for j in range(dim - 1)]),
                              norm_row])
        idx = np.concatenate([np.hstack([np.tile(np.arange(dim), (n_v, 1)), t_idx[:, None]]).ravel(),
                              np.ravel([[b, axis, b, axis] for b in others]),
                              np.arange(dim)]).astype(np.int32)
        start = np.concatenate([np.arange(0, n_v * (dim + 1), dim + 1),
                                n_v * (dim + 1) + np.arange(0, 2 * n_cone, 2),
                                [n_v * (dim + 1) + 2 * n_cone, n_v * (dim + 1) + 2 * n_cone + dim]]).astype(np.int32)
        row_lower = np.concatenate([np.zeros(n_v), np.tile([0.0, -inf], dim - 1), [1.0]])
        row_upper = np.concatenate([np.full(n_v, inf), np.tile([inf, 0.0], dim - 1), [1.0]])
        lp = hs.HighsLp()
        lp.num_col_ = n_cols
        lp.num_row_ = row_lower.size
        lp.col_cost_ = np.concatenate([linear, np.ones(n_t)])
        lp.col_lower_ = np.concatenate([np.full(dim, -inf), np.zeros(n_t)])
        lp.col_upper_ = np.full(n_cols, inf)
        lp.row_lower_ = row_lower
        lp.row_upper_ = row_upper
        lp.a_matrix_.format_ = hs.MatrixFormat.kRowwise
        lp.a_matrix_.start_ = start
        lp.a_matrix_.index_ = idx
        lp.a_matrix_.value_ = val
        h = self.h
        h.clearModel()
        h.passModel(lp)
        self.n_lp += 1
        _, _, status = run_highs(h)
        if status != self.optimal:
            return None, None
        col = np.asarray(h.getSolution().col_value)
        return float(h.getInfo().objective_function_value), col[:dim].copy()


def _cell_geometry(axis, sign, lo, hi, dim):
    """(over, under, centre direction) of a cell: linear ``D >= |y|`` and ``D <= |y|`` on its cone."""
    u0 = 0.5 * (lo + hi)
    half = 0.5 * (hi - lo)
    f0 = np.sqrt(1.0 + u0 @ u0)
    grad = u0 / f0
    corners = u0 + half * np.array(list(itertools.product((-1.0, 1.0), repeat=dim - 1)))
    excess = np.sqrt(1.0 + np.einsum("ij,ij->i", corners, corners)) - (f0 + (corners - u0) @ grad)
    delta = max(float(excess.max()), 0.0) * (1.0 + 1e-12) + 1e-15
    others = [b for b in range(dim) if b != axis]
    over = np.zeros(dim)
    # D(tau (s e_a + u)) = tau (f0 - grad . u0 + delta + grad . u), tau = s y_a
    over[axis] = sign * (f0 - grad @ u0 + delta)
    over[others] = grad
    centre = np.zeros(dim)
    centre[axis] = sign
    centre[others] = u0
    centre /= np.linalg.norm(centre)
    return over, centre, corners


def _corner_directions(axis, sign, corners, dim):
    others = [b for b in range(dim) if b != axis]
    v = np.empty((corners.shape[0], dim))
    v[:, axis] = sign
    v[:, others] = corners
    return v


def _cheap_bound(x0, over, centre, corner_dirs):
    """``min phi / |y|`` >= the linear-fractional minimum of ``x0 . y`` over the cell's corners."""
    num = corner_dirs @ x0
    return float(np.minimum(num / (corner_dirs @ over), num / (corner_dirs @ centre)).min())


def _face_coordinates(y):
    axis = int(np.argmax(np.abs(y)))
    sign = 1.0 if y[axis] > 0 else -1.0
    others = [b for b in range(y.size) if b != axis]
    return axis, sign, y[others] / abs(y[axis])


class _Bounds:
    """Upper bounds of a cell search: ``phi_poly`` at every direction seen, and for cones also the
    true ``phi`` (then cells are pruned against the true value, to the cone's wider tolerance)."""

    def __init__(self, sets, best, tol, true_best=None, true_tol=None):
        self.sets, self.best, self.tol = sets, best, tol
        self.true_best = true_best if true_best is not None else best
        self.true_tol = true_tol if true_tol is not None else tol
        self.cone = true_best is not None

    def observe(self, dirs, poly_values=None):
        values = self.sets.phi_poly(dirs) if poly_values is None else poly_values
        self.best.add(values, dirs)
        if self.cone:
            self.true_best.add(self.sets.phi(dirs), dirs)
        return values

    def threshold(self):
        """Cells whose lower bound reaches this cannot matter."""
        return self.true_best.value - self.true_tol(self.true_best.value)

    def converged(self, lower):
        """Whether no cell can lower ``phi_poly``'s minimum any more (the polytope is solved)."""
        return lower >= self.best.value - self.tol(self.best.value)


def _descend(lp, sets, y, best, *, half=0.25, min_half=1e-7, max_steps=60):
    """Local descent on ``phi_poly`` by LPs on small cells around the current direction.

    Each LP's minimiser is a vertex of the piecewise-linear ``phi`` (a facet normal of the set,
    or a cell corner): move there while it improves, halve the cell when it does not.
    Returns the number of LPs solved.
    """
    dim = sets.dim
    current = float(best.observe(y[None, :])[0])
    steps = 0
    while half > min_half and steps < max_steps:
        steps += 1
        axis, sign, u = _face_coordinates(y)
        lo = np.maximum(u - half, -1.0)
        hi = np.minimum(u + half, 1.0)
        over, centre, corners = _cell_geometry(axis, sign, lo, hi, dim)
        _, y_lp = lp.solve(axis, sign, lo, hi, over, centre, _corner_directions(axis, sign, corners, dim))
        if y_lp is None or np.linalg.norm(y_lp) == 0.0:
            break
        y_lp = y_lp / np.linalg.norm(y_lp)
        value = float(best.observe(y_lp[None, :])[0])
        if value < current - 1e-15 * max(1.0, abs(current)):
            y, current = y_lp, value
        else:
            half *= 0.5
    return steps


def _close_cell(sets, bounds, edges, axis, sign, lo, hi):
    """The least ``phi_poly`` over the facet normals in a cell (inf when it holds none)."""
    from .metrics import _zonotope_normals

    dim = sets.dim
    if edges.shape[0] < dim - 1:
        return np.inf
    others = [b for b in range(dim) if b != axis]
    least = np.inf
    slack = 1e-9
    for normals in _zonotope_normals(edges):
        both = np.vstack([normals, -normals])
        values = bounds.observe(both)
        lead = both[:, axis] * sign
        ok = lead > 0
        u = both[ok][:, others] / lead[ok, None]
        inside = np.all((u >= lo - slack) & (u <= hi + slack), axis=1)
        if inside.any():
            least = min(least, float(values[ok][inside].min()))
    return least


def _coarse_cells(sets, bounds, axis, sign, lo, hi, *, deadline):
    """Refine the cells of one cube face on the cheap bound alone, all at once, until they are
    narrow enough for an LP (or pruned).

    Returns ``(fine, pending, least)``: the cells for the LP and the cells left when the
    deadline passed, as ``(bound, lo, hi)``, and the least bound of a pruned cell.
    """
    dim = sets.dim
    others = [b for b in range(dim) if b != axis]
    signs = np.array(list(itertools.product((-1.0, 1.0), repeat=dim - 1)))
    parent = np.full(lo.shape[0], -np.inf)
    fine, pending = [], []
    least = np.inf
    while lo.shape[0]:
        if deadline is not None and time.perf_counter() > deadline:
            pending = list(zip(parent, lo, hi))
            break
        keep_lo, keep_hi, keep_lb = [], [], []
        for start in range(0, lo.shape[0], 2048):
            l, h, par = lo[start:start + 2048], hi[start:start + 2048], parent[start:start + 2048]
            n = l.shape[0]
            u0, half = 0.5 * (l + h), 0.5 * (h - l)
            centre = np.empty((n, dim))
            centre[:, axis] = sign
            centre[:, others] = u0
            centre /= np.linalg.norm(centre, axis=1, keepdims=True)
            bounds.observe(centre)
            f0 = np.sqrt(1.0 + np.einsum("ij,ij->i", u0, u0))
            grad = u0 / f0[:, None]
            corners = u0[:, None, :] + half[:, None, :] * signs[None]
            corner_norm = np.sqrt(1.0 + np.einsum("nmj,nmj->nm", corners, corners))
            excess = corner_norm - (f0[:, None] + np.einsum("nmj,nj->nm", corners - u0[:, None, :], grad))
            delta = np.maximum(excess.max(axis=1), 0.0) * (1.0 + 1e-12) + 1e-15
            over = np.empty((n, dim))
            over[:, axis] = sign * (f0 - np.einsum("ij,ij->i", grad, u0) + delta)
            over[:, others] = grad
            cdirs = np.empty((n, signs.shape[0], dim))
            cdirs[:, :, axis] = sign
            cdirs[:, :, others] = corners
            x0 = sets.subgradients(centre)
            num = np.einsum("nmd,nd->nm", cdirs, x0)
            d_under = np.einsum("nmd,nd->nm", cdirs, centre)
            cheap = np.minimum(num / np.einsum("nmd,nd->nm", cdirs, over), num / d_under).min(axis=1)
            cheap = np.maximum(cheap, par)
            gone = cheap >= bounds.threshold()
            if gone.any():
                least = min(least, float(cheap[gone].min()))
            narrow = (corner_norm / d_under).max(axis=1) - 1.0 <= _LP_MAX_LOSS  # 1 / cos(radius) - 1
            for j in np.flatnonzero(~gone & narrow):
                fine.append((float(cheap[j]), l[j].copy(), h[j].copy()))
            split = ~gone & ~narrow
            keep_lo.append(l[split])
            keep_hi.append(h[split])
            keep_lb.append(cheap[split])
        lo, hi, lbs = np.vstack(keep_lo), np.vstack(keep_hi), np.concatenate(keep_lb)
        rows = np.arange(lo.shape[0])
        j = np.argmax(hi - lo, axis=1)
        mid = 0.5 * (lo[rows, j] + hi[rows, j])
        lo1, hi1, lo2, hi2 = lo.copy(), hi.copy(), lo.copy(), hi.copy()
        hi1[rows, j] = mid
        lo2[rows, j] = mid
        lo, hi, parent = np.vstack([lo1, lo2]), np.vstack([hi1, hi2]), np.concatenate([lbs, lbs])
    return fine, pending, least


def _cells(sets, best, *, deadline, max_cells, tol, seed_dirs, true_best=None, true_tol=None):
    """Branch-and-bound over cube-face cells; returns (lower, n_cells, limit message or None).

    With `true_best` (cones), cells are pruned against the true ``phi``'s best value less
    `true_tol`, and the search also stops once ``phi_poly`` itself is solved to `tol`.
    """
    dim = sets.dim
    bounds = _Bounds(sets, best, tol, true_best, true_tol)
    lp = _CellLP(sets)
    n0 = 2 if dim > 3 else 4
    edges = np.linspace(-1.0, 1.0, n0 + 1)
    heap = []
    counter = itertools.count()
    if seed_dirs is not None:
        seed_values = bounds.observe(seed_dirs)
    n_cells = 0
    message = None
    pruned = [np.inf]  # the least lower bound of a discarded cell

    def bound(axis, sign, lo, hi, parent=-np.inf):
        nonlocal n_cells
        over, centre, corners = _cell_geometry(axis, sign, lo, hi, dim)
        cdirs = _corner_directions(axis, sign, corners, dim)
        x0 = sets.subgradients(centre[None, :])[0]
        cheap = max(_cheap_bound(x0, over, centre, cdirs), parent)
        if cheap >= bounds.threshold():
            pruned[0] = min(pruned[0], cheap)
            return
        spread = float((cdirs @ centre / np.linalg.norm(cdirs, axis=1)).min())  # cos of the cell's radius
        out_of_effort = n_cells >= max_cells or (deadline is not None and time.perf_counter() > deadline)
        if out_of_effort or 1.0 / spread - 1.0 > _LP_MAX_LOSS:
            # too wide for the LP's linear normalisation to prune: split on the cheap bound
            heapq.heappush(heap, (cheap, next(counter), axis, sign, lo, hi))
            return
        n_cells += 1
        local = lp.local_edges(cdirs, _LOCAL_SUBSETS)
        if local is not None:
            # few edges can be active here: the cell's facet normals, enumerated, close it
            pruned[0] = min(pruned[0], _close_cell(sets, bounds, local, axis, sign, lo, hi))
            return
        value, y = lp.solve(axis, sign, lo, hi, over, centre, cdirs)
        lb = cheap if value is None else max(value, cheap)
        if y is not None and np.linalg.norm(y) > 0:
            bounds.observe((y / np.linalg.norm(y))[None, :])
        if lb < bounds.threshold():
            heapq.heappush(heap, (lb, next(counter), axis, sign, lo, hi))
        else:
            pruned[0] = min(pruned[0], lb)

    if seed_dirs is not None:
        # a good upper bound first: descend from the best seeds (cells prune against it)
        for j in np.argsort(seed_values)[:_DESCENTS]:
            n_cells += _descend(lp, sets, seed_dirs[j], bounds, max_steps=min(60, max(max_cells - n_cells, 0)))
    boxes = np.array(list(itertools.product(range(n0), repeat=dim - 1)))
    for axis in range(dim):
        for sign in (1.0, -1.0):
            fine, pending, least = _coarse_cells(sets, bounds, axis, sign, edges[boxes], edges[boxes + 1],
                                                 deadline=deadline)
            pruned[0] = min(pruned[0], least)
            for lb, lo, hi in pending:
                heapq.heappush(heap, (lb, next(counter), axis, sign, lo, hi))
            for lb, lo, hi in fine:
                bound(axis, sign, lo, hi, lb)
    while heap:
        lb, _, axis, sign, lo, hi = heap[0]
        if lb >= bounds.threshold() or bounds.converged(lb):
            break
        if (deadline is not None and time.perf_counter() > deadline) or n_cells >= max_cells:
            message = "time limit" if n_cells < max_cells else f"cell limit ({max_cells})"
            break
        heapq.heappop(heap)
        j = int(np.argmax(hi - lo))
        mid = 0.5 * (lo[j] + hi[j])
        for a, b in ((lo[j], mid), (mid, hi[j])):
            lo2, hi2 = lo.copy(), hi.copy()
            lo2[j], hi2[j] = a, b
            bound(axis, sign, lo2, hi2, lb)
    lower = min(best.value, pruned[0], heap[0][0] if heap else np.inf)
    return lower, n_cells, message


# -- the oracle -----------------------------------------------------------------------------------


def _tol(value):
    return EXACT_WIDTH * max(1.0, abs(value))


def _polytope_minimum(sets, best, *, deadline, max_cells, seed_dirs, force=None, tol=None, true_best=None,
                      true_tol=None):
    """Exact (or bracketed) ``min phi_poly`` for the polytope model: (lower, method, count, message)."""
    dim = sets.dim
    k = sets.verts.shape[0]
    method = force
    if method is None:
        if sets.metric == "q1":
            method = "hull" if k * sets.verts.shape[1] + 1 <= _MAX_HULL_POINTS else "cells"
        else:
            ok = sets.edges is not None and comb(sets.edges.shape[0], dim - 1) <= _MAX_ENUMERATED
            method = "facets" if ok else "cells"
    if method == "hull":
        count = _hull(sets, best)
        if count is not None:
            return best.value, "hull", count, None
        method = "cells"
    if method == "facets":
        if _rank(sets.edges) < dim:  # flat: no facets; the value is <= 0 and found by projection
            return -np.inf, "facets", 0, None
        count = _facets(sets, best)
        return best.value, "facets", count, None
    lower, count, message = _cells(sets, best, deadline=deadline, max_cells=max_cells, tol=tol or _tol,
                                   seed_dirs=seed_dirs, true_best=true_best, true_tol=true_tol)
    return lower, "cells", count, message


def _seed_directions(dim):
    from .sphere import sphere_directions

    return np.asarray(sphere_directions(3 if dim > 3 else 8, dim))


def _oracle(sets, *, rel_tol, time_limit, max_cells, count, force=None):
    start = time.perf_counter()
    deadline = None if time_limit is None else start + time_limit
    best = _Best(count)
    seed = _seed_directions(sets.dim)

    def finish(lower, method, evaluations, message):
        # report the true phi (the table's definition) at the directions found
        values = sets.phi(best.dirs)
        order = np.argsort(values, kind="stable")
        best.values, best.dirs = values[order], best.dirs[order]
        upper = best.value
        lower = min(lower, upper)
        exact = upper - lower <= 1.01 * _tol(upper)
        return TrueQuality(
            margin=upper, quality=max(upper, 0.0), lower=float(lower), upper=upper, exact=bool(exact),
            directions=best.dirs.copy(), message=message, method=method, evaluations=int(evaluations),
            wall_time=time.perf_counter() - start,
        )

    def outside(evaluations):
        lower, upper, y = _projection(sets)
        if y is not None:
            best.add(np.array([upper]), y[None, :])
            text = "the disturbance centre lies outside the wrench set: margin = -distance, by projection"
        else:
            lower = min(lower, 0.0)
            text = ("the disturbance centre lies on the boundary of the wrench set (not force closure "
                    "about it): margin 0")
        lower = min(lower, best.value)
        return finish(lower, "projection", evaluations, text)

    best.add(sets.phi(seed), seed)
    points = sets.verts.reshape(-1, sets.dim)
    if _rank(points) < sets.dim:
        # a flat set: a normal n of its span has phi(+-n) = -+n . x_c, so the margin is <= 0
        normal = np.linalg.svd(np.vstack([points, np.zeros((1, sets.dim))]))[2][-1]
        both = np.vstack([normal, -normal])
        best.add(sets.phi(both), both)
    if best.value <= 0.0:
        return outside(0)

    if sets.polyhedral:
        lower, method, n, message = _polytope_minimum(sets, best, deadline=deadline, max_cells=max_cells,
                                                      seed_dirs=seed, force=force)
        if best.value <= _tol(0.0):
            return outside(n)
        text = f"exact ({method}, {n} {'cells' if method == 'cells' else 'facet normals'})"
        if message is not None:
            text = f"effort limit reached ({message}): certified bracket only ({method}, {n} cells)"
        return finish(lower, method, n, text)

    # cones: inner polytopes refined at the worst direction; each needs solving only to a
    # fraction of the requested width
    def inner_tol(value):
        return max(_tol(value), 0.25 * rel_tol * abs(value))

    def true_tol(value):
        return max(_tol(value), 0.5 * rel_tol * abs(value))

    rounds = 0
    lower = -np.inf
    message = None
    total = 0
    cells_used = 0
    while True:
        rounds += 1
        inner_best = _Best(count)
        remaining = None if deadline is None else max(deadline - time.perf_counter(), 0.0)
        inner_lower, inner_method, n, inner_message = _polytope_minimum(
            sets, inner_best, deadline=None if remaining is None else time.perf_counter() + remaining,
            max_cells=max(max_cells - cells_used, 1), seed_dirs=seed, force=force, tol=inner_tol, true_best=best,
            true_tol=true_tol)
        total += n
        if inner_method == "cells":
            cells_used += n
        lower = max(lower, inner_lower)
        if inner_best.dirs is not None:
            best.add(sets.phi(inner_best.dirs), inner_best.dirs)
        if best.value <= 0.0:
            return outside(total)
        width = best.value - lower
        if width <= rel_tol * abs(best.value) or width <= _tol(best.value):
            break
        if inner_message is not None:
            message = inner_message
            break
        if deadline is not None and time.perf_counter() > deadline:
            message = "time limit"
            break
        if rounds >= 64:
            message = "refinement round limit (64)"
            break
        sets = _refine(sets, np.vstack([best.dirs[:1], inner_best.dirs[:1]]))
    text = (f"certified bracket from inscribed polytopes ({rounds} rounds, width "
            f"{(best.value - lower) / max(abs(best.value), TOL.zero):.2%} of the value)")
    if message is not None:
        text = f"effort limit reached ({message}): " + text
    return finish(lower, "inner", total, text)


def _refine(sets, dirs):
    """Add to each contact's inscribed polytope its cone's extreme vertex in each of `dirs`."""
    tb = sets.bases[:, :, 1:] * sets.scales  # (k, dim, q)
    proj = np.einsum("kdq,nd->knq", tb, dirs)
    norms = np.linalg.norm(proj, axis=2, keepdims=True)
    new = np.where(norms > TOL.zero, proj / np.maximum(norms, TOL.zero), sets.tangential[:, :1, :])
    tangential = np.concatenate([sets.tangential, new], axis=1)
    return _inner_sets(sets.bases, sets.friction, sets.center, sets.metric, sets.scales, tangential)


# -- public entry points --------------------------------------------------------------------------


def _check_options(rel_tol, time_limit, max_cells, count):
    rel_tol = check_real(rel_tol, "rel_tol", low=0.0)
    if time_limit is not None:
        time_limit = check_real(time_limit, "time_limit", low=0.0)
    max_cells = check_int(max_cells, "max_cells", low=1)
    count = check_int(count, "count", low=1)
    return rel_tol, time_limit, max_cells, count


def _problem_sets(problem, selected):
    from .problem import ProblemGeometry, SelectionProblem

    if not isinstance(problem, SelectionProblem):
        raise TypeError(f"`problem` must be a SelectionProblem, got {type(problem).__name__}")
    geo = problem.geometry
    if not isinstance(geo, ProblemGeometry):
        raise ValueError("`problem` needs the geometry of SelectionProblem.from_contacts (this one is a bare table)")
    sel = problem.check_selection(selected, exact_k=False)
    if sel.size == 0:
        raise ValueError("`selected` must hold at least one index")
    return _make_sets(np.ascontiguousarray(geo.bases[sel]), geo.friction, np.asarray(geo.center), problem.metric)


def true_quality(problem, selected, *, rel_tol=0.01, time_limit=None, max_cells=_DEFAULT_MAX_CELLS, count=1):
    """The true quality of `selected`: ``min`` of ``phi`` over the whole sphere, and where.

    Parameters
    ----------
    problem : SelectionProblem
        Built by :meth:`SelectionProblem.from_contacts` (its geometry supplies the bases, the
        friction model and the disturbance centre; its table is not used).
    selected : sequence of int
        Candidate indices (any number >= 1).
    rel_tol : float, default 0.01
        For Coulomb and soft-finger cones: stop refining once ``upper - lower <= rel_tol * |upper|``.
        Polytopes are solved to ``1e-9`` (unless an effort limit is reached).
    time_limit : float, optional
        Seconds of effort; when reached, the bracket so far is returned with ``exact=False``
        and the message says so (it never raises).
    max_cells : int, default 20000
        Cell (LP) budget of the branch-and-bound, same behaviour as `time_limit`.
    count : int, default 1
        Number of worst directions to return.

    Returns
    -------
    TrueQuality

    Examples
    --------
    >>> from milpgrasp import SelectionProblem, load_object, sample_contacts
    >>> p = SelectionProblem.from_contacts(sample_contacts(load_object("gun"), 40, rng=0), 7)
    >>> t = true_quality(p, [0, 5, 9, 14, 20, 27, 33])
    >>> t.exact, t.quality <= p.quality([0, 5, 9, 14, 20, 27, 33])
    (True, True)
    """
    rel_tol, time_limit, max_cells, count = _check_options(rel_tol, time_limit, max_cells, count)
    sets = _problem_sets(problem, selected)
    return _oracle(sets, rel_tol=rel_tol, time_limit=time_limit, max_cells=max_cells, count=count)


def set_true_quality(wrenches, metric="qinf", *, center=None, friction=None, rel_tol=0.01, time_limit=None,
                     max_cells=_DEFAULT_MAX_CELLS, count=1, method=None):
    """:func:`true_quality` of explicit wrench sets (no :class:`SelectionProblem`).

    Parameters
    ----------
    wrenches : (k, dim) or (k, dim, m) float
        Frictionless generators, or wrench bases when `friction` is given (as for
        :func:`milpgrasp.quality`).
    metric : {"qinf", "q1"}, default "qinf"
    center : (dim,) float, optional
        The disturbance centre; default the origin.
    friction : FrictionModel or str, optional
    rel_tol, time_limit, max_cells, count
        As for :func:`true_quality`.
    method : {None, "facets", "hull", "cells"}, default None
        Force one exact method for the polytopes (None: chosen by size). For tests and timing.

    Returns
    -------
    TrueQuality
    """
    from .metrics import _center, _prepare

    metric = check_choice(metric, "metric", METRICS)
    rel_tol, time_limit, max_cells, count = _check_options(rel_tol, time_limit, max_cells, count)
    if method is not None:
        method = check_choice(method, "method", ("facets", "hull", "cells"))
    model, basis = _prepare(wrenches, friction)
    c = _center(center, basis.shape[1])
    sets = _make_sets(np.ascontiguousarray(basis), model, c, metric)
    if method == "facets" and (metric != "qinf" or sets.edges is None):
        raise ValueError("`method` 'facets' needs metric 'qinf'")
    return _oracle(sets, rel_tol=rel_tol, time_limit=time_limit, max_cells=max_cells, count=count, force=method)


def worst_directions(problem, selected, *, count=4, rel_tol=0.01, time_limit=None, max_cells=_DEFAULT_MAX_CELLS):
    """Unit directions where `selected` is weakest (the worst first), to append as table rows.

    Parameters
    ----------
    problem : SelectionProblem
        From :meth:`SelectionProblem.from_contacts`.
    selected : sequence of int
    count : int, default 4
        At most this many distinct directions (the lowest values of ``phi`` found).
    rel_tol, time_limit, max_cells
        As for :func:`true_quality`.

    Returns
    -------
    directions : (m, dim) float
        ``1 <= m <= count``; see :func:`direction_rows` for their rows.
    """
    return true_quality(problem, selected, count=count, rel_tol=rel_tol, time_limit=time_limit,
                        max_cells=max_cells).directions


def direction_rows(problem, directions):
    """Table rows of new directions for every candidate: ``(support, offset)`` ready to append.

    Parameters
    ----------
    problem : SelectionProblem
        From :meth:`SelectionProblem.from_contacts`.
    directions : (m, dim) float
        Nonzero directions (normalised here).

    Returns
    -------
    support : (m, n_candidates) float
        ``friction.support(bases, y)``.
    offset : (m,) float
        ``y . x_c``.
    """
    from .problem import ProblemGeometry, SelectionProblem
    from .sphere import _directions_view

    if not isinstance(problem, SelectionProblem):
        raise TypeError(f"`problem` must be a SelectionProblem, got {type(problem).__name__}")
    geo = problem.geometry
    if not isinstance(geo, ProblemGeometry):
        raise ValueError("`problem` needs the geometry of SelectionProblem.from_contacts (this one is a bare table)")
    dirs = np.array(_directions_view(as_float_array(directions, "directions", ndim=2), geo.dim))
    return geo.friction.support(geo.bases, dirs), dirs @ geo.center
