"""A cheap look for directions where a set is weaker than its table says (any wrench-set model).

The true-metric loop (:mod:`milpgrasp.solvers.lazy`) needs, between two polish rounds, only
*some* direction whose exact value is below the set's table margin: any direction's exact
support values form a valid table row, so such a direction is a valid cut whether or not it
is the worst one. The certified oracle (:func:`milpgrasp.true_quality`) is asked only when
this local search finds nothing (it is the one that may declare a set converged).

The search descends ``phi(y) = agg_i h_i(y) - y . x_c`` on the unit sphere from the table's
weakest rows of the set (a gradient step along the geodesic, with a step that grows on
success and shrinks on failure); ``h_i`` and its gradient (the support point) are computed
in closed form for every bundled model: the generator attaining the maximum for polytopes
(frictionless, pyramid), ``G_0 + G_c s^2 G_c^T y / ||s G_c^T y||`` for Coulomb and
soft-finger cones. The values reported are recomputed by the model's own support function,
the one the table rows use, so a direction is returned only if its row truly cuts the set.
"""

import numpy as np

from .._jit import available
from .._threads import each
from ..friction import Coulomb, SoftFinger
from ..tolerances import TOL

# the kernel modules the cheap looks call when they are compiled (milpgrasp._jit.available)
_POLISH = "milpgrasp.solvers._polish_kernel"
_FACETS = "milpgrasp.oracle.kernels"
_DESCENT = "milpgrasp.solvers._probe_kernel"

# search effort per look: starts (the set's weakest rows) and descent steps
_STARTS = 12
_STEPS = 30
# the deep look, asked only when the quick one found nothing and the certified oracle would be
# next (it costs a few tens of ms where an oracle call on a cone costs about a second): more of
# the weakest rows, random directions (the violated region of a set whose table already knows
# its weak directions is often far from its weakest rows) and longer descents
DEEP_STARTS = 200
DEEP_RANDOM = 128
DEEP_STEPS = 60
_FIRST_STEP = 0.2  # radians
#: Compiled descents from at least this many starts run in two halves, on two cores when there are.
_SPLIT = 4
# two directions closer than this (radians) are one row
_DISTINCT = 1e-3


def _cone_scales(friction, m):
    if isinstance(friction, Coulomb):
        return np.full(m - 1, friction.mu)
    if isinstance(friction, SoftFinger):
        return np.concatenate([np.full(m - 2, friction.mu), [friction.torsional_mu]])
    return None


class SetModel:
    """``phi`` of one selected set and its gradient at many directions at once.

    Parameters
    ----------
    geometry : ProblemGeometry
    selected : (k,) int
    metric : {"qinf", "q1"}
    """

    def __init__(self, geometry, selected, metric):
        self.friction = geometry.friction
        self.bases = np.ascontiguousarray(geometry.bases[np.asarray(selected, dtype=np.intp)])
        self.center = np.asarray(geometry.center, dtype=np.float64)
        self.metric = metric
        self.gens = None
        self.scales = None
        if self.friction.polyhedral:
            self.gens = self.friction.generators(self.bases)  # (k, g, dim)
            columns = self.gens.reshape(-1, self.gens.shape[2])  # row i * g + e
        else:
            self.scales = _cone_scales(self.friction, self.bases.shape[2])
            columns = self.bases.transpose(0, 2, 1).reshape(-1, self.bases.shape[1])  # row i * m + c
        self.flat = np.ascontiguousarray(columns.T)  # (dim, k * columns)

    @property
    def supported(self):
        """Whether the gradient is known in closed form for this model."""
        return self.gens is not None or self.scales is not None

    def phi(self, dirs):
        """The exact ``phi`` at unit `dirs` (n, dim), by the model's support function."""
        table = self.friction.support(self.bases, dirs)
        agg = table.sum(axis=1) if self.metric == "qinf" else table.max(axis=1)
        return agg - dirs @ self.center

    def phi_grad(self, dirs):
        """``(phi, grad)`` at `dirs` (n, dim): values (n,) and Euclidean gradients (n, dim)."""
        n = dirs.shape[0]
        if self.gens is not None:
            k, g, dim = self.gens.shape
            proj = (dirs @ self.flat).reshape(n, k, g)
            best = proj.argmax(axis=2)
            h = np.take_along_axis(proj, best[:, :, None], axis=2)[:, :, 0]
            active = h > 0.0
            # the gradient is the sum (or the argmax) of the attaining generators: one-hot weights
            weights = np.zeros((n, k, g))
            np.put_along_axis(weights, best[:, :, None], active[:, :, None].astype(np.float64), axis=2)
        else:
            k, dim, m = self.bases.shape
            proj = (dirs @ self.flat).reshape(n, k, m)  # y . G_c for every contact and column
            t = proj[:, :, 1:] * self.scales
            norm = np.sqrt((t * t).sum(axis=2))
            h = proj[:, :, 0] + norm
            active = h > 0.0
            # d||s G^T y|| / dy = G s^2 G^T y / ||s G^T y||
            inv = np.where(active & (norm > TOL.zero), 1.0 / np.maximum(norm, TOL.zero), 0.0)
            weights = np.empty((n, k, m))
            weights[:, :, 0] = active
            weights[:, :, 1:] = t * self.scales * inv[:, :, None]
        h = np.where(active, h, 0.0)
        if self.metric == "qinf":
            value = h.sum(axis=1)
        else:
            arg = h.argmax(axis=1)
            value = h[np.arange(n), arg]
            keep = np.zeros(h.shape)
            keep[np.arange(n), arg] = 1.0
            weights = weights * keep[:, :, None]
        grad = weights.reshape(n, -1) @ self.flat.T
        return value - dirs @ self.center, grad - self.center


def descend(model, starts, *, steps=_STEPS, compiled=None):
    """Local minima of ``phi`` on the sphere from `starts` (m, dim): ``(directions, values)``.

    `compiled` None: the compiled descent (:mod:`._probe_kernel`, start by start) once its
    kernels are cached, the vectorised NumPy one below meanwhile; True or False forces a path.
    """
    if compiled is None:
        compiled = model.supported and available(_DESCENT)
    if compiled:
        return _descend_compiled(model, starts, steps)
    y = starts / np.linalg.norm(starts, axis=1, keepdims=True)
    f, g = model.phi_grad(y)
    step = np.full(len(y), _FIRST_STEP)
    for _ in range(steps):
        tangent = g - (g * y).sum(axis=1, keepdims=True) * y
        size = np.linalg.norm(tangent, axis=1)
        live = (size > TOL.zero) & (step > 1e-7)
        if not live.any():
            break
        d = -tangent[live] / size[live, None]
        s = step[live, None]
        trial = np.cos(s) * y[live] + np.sin(s) * d
        trial /= np.linalg.norm(trial, axis=1, keepdims=True)
        ft, gt = model.phi_grad(trial)
        better = ft < f[live]
        idx = np.flatnonzero(live)
        ok = idx[better]
        y[ok], f[ok], g[ok] = trial[better], ft[better], gt[better]
        step[ok] = np.minimum(step[ok] * 1.5, 0.5)
        step[idx[~better]] *= 0.3
    return y, f


def _descend_compiled(model, starts, steps):
    from .._interrupt import import_deferred

    from .polish import _readonly  # (one specialisation: the model's arrays may be read-only views or not)

    kernel = import_deferred(_DESCENT)
    starts = np.array(starts, dtype=np.float64, order="C")
    n, dim = starts.shape
    cone = model.gens is None
    width = model.bases.shape[2] if cone else model.gens.shape[1]
    k = model.bases.shape[0]
    scales = _readonly(model.scales if cone else np.zeros(1))
    dirs = np.empty((n, dim))
    values = np.empty(n)
    args = (_readonly(model.flat), k, width, cone, scales, model.metric == "q1", _readonly(model.center), int(steps),
            float(_FIRST_STEP), float(TOL.zero))

    def part(rows):  # (each start's descent is its own: the same on one core or two)
        kernel.descend(starts[rows], *args, dirs[rows], values[rows])

    half = (n + 1) // 2
    each([slice(0, half), slice(half, n)] if n >= _SPLIT else [slice(0, n)], part)
    return dirs, values


def violated_directions(geometry, metric, selected, table_directions, values, *, count, extra_starts=None,
                        n_starts=_STARTS, steps=_STEPS, random_starts=0, rng=None):
    """Unit directions where `selected` is below its table margin, the worst first, or None.

    Parameters
    ----------
    geometry : ProblemGeometry
    metric : {"qinf", "q1"}
    selected : (k,) int
    table_directions : (m, dim) float
        The table's directions.
    values : (m,) float
        The set's value on each row of the table (its margin is the minimum).
    count : int
        At most this many directions.
    extra_starts : (s, dim) float, optional
        Further starting directions (e.g. where the oracle found other sets weakest).
    n_starts : int, default 12
        Descents from this many of the set's weakest rows.
    steps : int, default 30
        Descent steps from each start.
    random_starts : int, default 0
        Further descents from this many uniformly random directions (drawn from `rng`).
    rng : numpy.random.Generator, optional
        The random directions' source (required when `random_starts` > 0).

    Returns
    -------
    (r, dim) float or None
        Directions whose exact value is below ``min(values)`` by more than the bound
        tolerance (``1 <= r <= count``), or None when the local search found none.
    """
    model = SetModel(geometry, selected, metric)
    if not model.supported:
        return None
    margin = float(values.min())
    limit = margin - TOL.bound * max(1.0, abs(margin))
    n = min(int(n_starts), len(values))
    weakest = np.argpartition(values, n - 1)[:n] if n < len(values) else np.arange(len(values))
    starts = [np.array(table_directions[weakest], dtype=np.float64)]
    if extra_starts is not None and len(extra_starts):
        starts.append(np.asarray(extra_starts, dtype=np.float64))
    if random_starts:
        starts.append(rng.standard_normal((int(random_starts), starts[0].shape[1])))
    dirs, _ = descend(model, np.vstack(starts), steps=steps)
    phi = model.phi(dirs)  # the rows' own arithmetic
    order = np.argsort(phi)
    keep = []
    for j in order:
        if phi[j] >= limit or len(keep) == count:
            break
        if all(float(dirs[j] @ dirs[i]) < np.cos(_DISTINCT) for i in keep):
            keep.append(j)
    return dirs[keep] if keep else None


def _table_values(table, selected):
    """``table.values(selected)`` of a ``"qinf"`` table by the polish's compiled sum (no gathered
    copy of the columns; the same values up to rounding), else by the table."""
    if table.metric != "qinf" or not available(_POLISH):
        return table.values(selected)
    from .polish import _kernel, _readonly

    out = np.empty(table.n_directions)
    _kernel().set_values(_readonly(table.support), _readonly(table.offset),
                         np.asarray(selected, dtype=np.int64), out)
    return out


def _first_of_each(rows):
    """Indices of the first of each distinct row of `rows` (m, d), in order (``np.unique(rows, axis=0,
    return_index=True)`` sorted, without its sort of structured rows: a tenth of the time on a few dozen)."""
    first = {}
    for i, row in enumerate(rows + 0.0):  # (+ 0.0: -0.0 and 0.0 are one value, as for np.unique)
        first.setdefault(row.tobytes(), i)
    return np.fromiter(first.values(), dtype=np.intp, count=len(first))


def _near_facets(problem, selected, table, *, count, n_near=9, n_starts=3):
    """Facet normals of `selected`'s polytope near the table's weakest rows that beat it.

    Q∞ of polytopes only (frictionless, pyramid): every facet of the Minkowski sum is
    orthogonal to ``dim - 1`` independent edge directions of the summands, and a facet
    near a direction ``y`` is spanned by edges nearly orthogonal to ``y``. For each of the
    `n_starts` weakest rows of `table`, the normals of every ``(dim-1)``-subset of its
    `n_near` most orthogonal edges are tried. Returns the unit directions whose value is
    below the set's table margin (at most `count`), or None. Any direction is a
    valid row, so this may only miss a violation, never report a false one.

    The normals of each row's subsets and their values come from the compiled facet scan
    (:func:`milpgrasp.oracle.kernels.facet_scan` on the row's near edges); the values of
    those returned are recomputed from the support function.
    """
    from ..oracle.facets import _kernels

    geo = problem.geometry
    if problem.metric != "qinf" or not geo.friction.polyhedral or not available(_FACETS):
        return None  # (while the scan compiles: no cheap cuts, the full oracle answers)
    gens = geo.friction.generators(geo.bases[selected])  # (k, g, dim)
    verts = np.array(gens, dtype=np.float64, order="C")
    dim = gens.shape[2]
    if gens.shape[1] > 1:  # a pyramid: its apex edges and the edges of its base
        gens = np.concatenate([gens, gens - np.roll(gens, 1, axis=1)], axis=1)
    edges = gens.reshape(-1, dim)
    edges = edges[np.linalg.norm(edges, axis=1) > TOL.zero]
    if len(edges) < dim - 1:
        return None
    unit = edges / np.linalg.norm(edges, axis=1, keepdims=True)
    values = _table_values(table, selected)
    margin = float(values.min())
    limit = margin - TOL.bound * max(1.0, abs(margin))
    kernels = _kernels()
    center = np.array(geo.center, dtype=np.float64)
    found = []
    n = min(n_starts, len(values))  # the weakest rows, weakest first (not a sort of the whole table)
    weakest = np.argpartition(values, n - 1)[:n] if n < len(values) else np.arange(len(values))
    for j in weakest[np.argsort(values[weakest], kind="stable")]:
        near = np.argsort(np.abs(unit @ table.geometry.directions[j]))[: min(n_near, len(unit))]
        vals = np.full(count, np.inf)
        dirs = np.zeros((count, dim))
        kernels.facet_scan(np.array(unit[near], order="C"), verts, center, vals, dirs, limit, -np.inf, 1)
        found.append(dirs[np.isfinite(vals)])
    normals = np.vstack(found)
    if not len(normals):
        return None
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    normals = normals[_first_of_each(np.round(normals, 12))]  # one row per facet (the rows' near edges overlap)
    phi = geo.friction.support(geo.bases[selected], normals).sum(axis=1) - normals @ geo.center
    below = np.flatnonzero(phi < margin - TOL.bound * max(1.0, abs(margin)))
    if not below.size:
        return None
    return normals[below[np.argsort(phi[below])][:count]]
