"""The selected wrench sets: the true ``phi`` and its polytope model (exact, or inscribed in cones)."""

import itertools
from dataclasses import dataclass

import numpy as np

from ..friction import Coulomb, Frictionless, FrictionModel, PyramidFriction, SoftFinger, matmul_rows
from ..tolerances import TOL

_CHUNK = 20_000
_CONE_START = 16  # vertices of the first inscribed polygon of a cone's cross-section (twice that in 3-D)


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


def _refine(sets, dirs):
    """Add to each contact's inscribed polytope its cone's extreme vertex in each of `dirs`."""
    tb = sets.bases[:, :, 1:] * sets.scales  # (k, dim, q)
    proj = np.einsum("kdq,nd->knq", tb, dirs)
    norms = np.linalg.norm(proj, axis=2, keepdims=True)
    new = np.where(norms > TOL.zero, proj / np.maximum(norms, TOL.zero), sets.tangential[:, :1, :])
    tangential = np.concatenate([sets.tangential, new], axis=1)
    return _inner_sets(sets.bases, sets.friction, sets.center, sets.metric, sets.scales, tangential)
