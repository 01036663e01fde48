"""The selected wrench sets: the true ``phi``, and the polytopes or cones the oracle works on.

What a wrench set is comes from the friction model itself
(:meth:`milpgrasp.friction.FrictionModel.wrench_sets`): polytope vertices with their edge
directions, or truncated second-order cones. The polytopes inscribed in cones (method
``"inner"``, the former default for cones) are kept as an option for comparison.
"""

import itertools
from dataclasses import dataclass

import numpy as np

from ..friction import ConeSets, FrictionModel, PolytopeSets, matmul_rows
from ..tolerances import TOL

_CHUNK = 20_000
_CONE_START = 16  # vertices of the first inscribed polygon of a cone's cross-section (twice that in 3-D)


@dataclass
class _Sets:
    """The selected wrench sets: the true ``phi`` and a polytope model of them.

    ``verts`` (k, g, dim): ``W_i ⊇ conv(0, verts[i])`` (equal when `polyhedral`; None for the
    cones themselves, `cone` True); ``edges`` (E, dim) or None: directions parallel to every
    edge of every ``conv(0, verts[i])``; ``axis`` (k, dim) and ``tb`` (k, dim, q): the cones'
    description (:class:`milpgrasp.friction.ConeSets`), None for polytopes.
    """

    bases: np.ndarray
    friction: FrictionModel
    center: np.ndarray
    metric: str
    verts: object
    edges: object
    polyhedral: bool
    tangential: object = None  # (k, g, q) unit tangential points of the inner polytopes (cones only)
    axis: object = None
    tb: object = None
    _tb_flat: object = None

    @property
    def dim(self):
        return self.bases.shape[1]

    @property
    def cone(self):
        """Whether these are the cones themselves (no polytope model)."""
        return self.verts is None

    def points(self):
        """(n, dim) points whose span is the span of the sets."""
        if self.cone:
            return np.vstack([self.axis, self.tb.transpose(0, 2, 1).reshape(-1, self.dim)])
        return self.verts.reshape(-1, self.dim)

    def phi(self, dirs):
        """The true ``phi`` at unit directions ``dirs`` (n, dim)."""
        table = self.friction._support(self.bases, dirs)
        agg = table @ np.ones(table.shape[1]) if self.metric == "qinf" else table.max(axis=1)
        return agg - dirs @ self.center

    def phi_poly(self, dirs):
        """``phi`` of the polytope model (equal to :meth:`phi` when `polyhedral` or `cone`)."""
        if self.cone:
            # one direction at a time in the searches: the cones' support directly (equal to
            # :meth:`phi` to rounding; the reported ends are re-evaluated by :meth:`phi`)
            return np.array([self._cone_phi1(dirs[0])]) if dirs.shape[0] == 1 else self.phi(dirs)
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
        if self.cone:
            return self._cone_subgradients(dirs)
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

    def contact_points(self, dirs):
        """(n, k, dim) points ``g_i`` of each contact's set ``W_i`` with ``g_i . y = h_i(y)`` at each
        unit direction of `dirs` (n, dim): the supporting points of the contacts one by one (0 where
        ``h_i(y) = 0``), for the per-contact cheap bounds of :func:`.bounds._contact_bound`."""
        n = dirs.shape[0]
        if self.cone:
            k, dim, q = self.tb.shape
            if self._tb_flat is None:
                self._tb_flat = np.ascontiguousarray(self.tb.transpose(1, 0, 2).reshape(dim, k * q))
            proj = (dirs @ self._tb_flat).reshape(n, k, q)
            norms = np.sqrt((proj * proj).sum(axis=2))
            u = proj / np.where(norms > 0.0, norms, 1.0)[:, :, None]
            val = dirs @ self.axis.T + norms
            pts = self.axis[None, :, :] + np.matmul(self.tb[None], u[:, :, :, None])[:, :, :, 0]
        else:
            k, g, dim = self.verts.shape
            proj = (dirs @ self.verts.reshape(k * g, dim).T).reshape(n, k, g)
            best = proj.argmax(axis=2)
            val = np.take_along_axis(proj, best[:, :, None], axis=2)[:, :, 0]
            pts = self.verts[np.arange(self.verts.shape[0])[None, :], best]
        return np.where((val > 0.0)[:, :, None], pts, 0.0)

    def _cone_phi1(self, y):
        """``phi`` at one direction of the cones (:meth:`phi` without the friction model's general path).

        ``h_i(y) = max(0, axis_i . y + |tb_i^T y|)``, the support of :class:`milpgrasp.friction.ConeSets`."""
        if self._tb_flat is None:
            k, dim, q = self.tb.shape
            self._tb_flat = np.ascontiguousarray(self.tb.transpose(1, 0, 2).reshape(dim, k * q))
        k, dim, q = self.tb.shape
        proj = (y @ self._tb_flat).reshape(k, q)
        h = np.maximum(self.axis @ y + np.sqrt((proj * proj).sum(axis=1)), 0.0)
        agg = h.sum() if self.metric == "qinf" else h.max()
        return float(agg - y @ self.center)

    def _cone_subgradient(self, y):
        if self._tb_flat is None:
            k, dim, q = self.tb.shape
            self._tb_flat = np.ascontiguousarray(self.tb.transpose(1, 0, 2).reshape(dim, k * q))
        k, dim, q = self.tb.shape
        proj = (y @ self._tb_flat).reshape(k, q)
        norms = np.sqrt((proj * proj).sum(axis=1))
        val = self.axis @ y + norms
        u = proj / np.where(norms > 0.0, norms, 1.0)[:, None]
        pts = self.axis + np.einsum("kdq,kq->kd", self.tb, u)
        if self.metric == "qinf":
            x = pts[val > 0.0].sum(axis=0)
        else:
            top = int(val.argmax())
            x = pts[top] if val[top] > 0.0 else np.zeros(dim)
        return x - self.center

    def _cone_subgradients(self, dirs):
        # the extreme point of cone i in direction y: axis + tb u, u = tb^T y / |tb^T y| (where h_i > 0)
        if dirs.shape[0] == 1:
            return self._cone_subgradient(dirs[0])[None, :]
        proj = np.einsum("kdq,nd->nkq", self.tb, dirs)
        norms = np.linalg.norm(proj, axis=2)
        u = proj / np.where(norms > 0.0, norms, 1.0)[:, :, None]
        val = dirs @ self.axis.T + norms  # (n, k): the supports before the positive part
        pts = self.axis[None, :, :] + np.einsum("kdq,nkq->nkd", self.tb, u)
        if self.metric == "qinf":
            x = np.einsum("nk,nkd->nd", (val > 0.0).astype(float), pts)
        else:
            top = val.argmax(axis=1)
            x = np.where((val[np.arange(dirs.shape[0]), top] > 0.0)[:, None], pts[np.arange(dirs.shape[0]), top], 0.0)
        return x - self.center


def _pyramid_edges(gens):
    """Edge directions of pyramids ``conv(0, gens[i])`` whose base vertices run round a polygon."""
    from ..friction import _polygon_edges

    return _polygon_edges(gens)


def _cone_points(q, count):
    """Unit points on the sphere in R^q whose hull is a good inner approximation of the ball."""
    if q == 1:
        return np.array([[1.0], [-1.0]])
    if q == 2:
        a = 2.0 * np.pi * np.arange(count) / count
        return np.column_stack([np.cos(a), np.sin(a)])
    from ..sphere import fibonacci_directions, sphere_directions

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


def _make_sets(bases, friction, center, metric, *, inner_points=None, inner=False):
    """The sets of `bases` under `friction`; cones as themselves, or (`inner`) as inscribed polytopes."""
    desc = friction.wrench_sets(bases)
    if isinstance(desc, PolytopeSets):
        verts = np.ascontiguousarray(desc.vertices, dtype=np.float64)
        return _Sets(bases, friction, center, metric, verts, np.asarray(desc.edges, dtype=np.float64), True)
    if not isinstance(desc, ConeSets):
        raise TypeError(f"`friction`: {type(friction).__name__}.wrench_sets returned {type(desc).__name__}, "
                        "not PolytopeSets or ConeSets")
    axis = np.ascontiguousarray(desc.axis, dtype=np.float64)
    tb = np.ascontiguousarray(desc.tangential, dtype=np.float64)
    q = tb.shape[2]
    if q == 1:  # a planar cone is exactly its two edges
        gens = np.stack([axis + tb[:, :, 0], axis - tb[:, :, 0]], axis=1)
        return _Sets(bases, friction, center, metric, gens, _pyramid_edges(gens), True)
    if not inner:
        return _Sets(bases, friction, center, metric, None, None, False, axis=axis, tb=tb)
    k = bases.shape[0]
    if inner_points is None:
        start = _CONE_START if q == 2 else 2 * _CONE_START
        inner_points = np.broadcast_to(_cone_points(q, start), (k, start, q))
    return _inner_sets(bases, friction, center, metric, axis, tb, np.array(inner_points))


def _inner_sets(bases, friction, center, metric, axis, tb, tangential):
    """The polytopes ``conv(0, axis + tb u)`` over unit tangential points ``u``."""
    verts = axis[:, None, :] + np.einsum("kdq,kgq->kgd", tb, tangential)
    edges = [verts.reshape(-1, bases.shape[1])]
    for i in range(bases.shape[0]):
        edges.append(_hull_edges(tangential[i]) @ tb[i].T)
    edges = np.vstack(edges)
    return _Sets(bases, friction, center, metric, verts, edges, False, tangential, axis, tb)


def _refine(sets, dirs):
    """Add to each contact's inscribed polytope its cone's extreme vertex in each of `dirs`."""
    tb = sets.tb  # (k, dim, q)
    proj = np.einsum("kdq,nd->knq", tb, dirs)
    norms = np.linalg.norm(proj, axis=2, keepdims=True)
    new = np.where(norms > TOL.zero, proj / np.maximum(norms, TOL.zero), sets.tangential[:, :1, :])
    tangential = np.concatenate([sets.tangential, new], axis=1)
    return _inner_sets(sets.bases, sets.friction, sets.center, sets.metric, sets.axis, tb, tangential)
