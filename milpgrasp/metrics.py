"""Grasp quality Q1 and Q∞: sampled, exact (polyhedral) and certified.

For contact wrench sets ``W_i`` (normalised coordinates) and the disturbance centre ``x_c``:

* ``Q1``  = residual radius about ``x_c`` of ``ConvexHull(0, W_1, ..., W_k)`` (a budget on the
  sum of contact efforts). The hull contains the origin (errata 4: eq. (3) omits it, eq. (9)
  and Algorithm 1 use the positive part, i.e. zero effort is allowed).
* ``Q∞`` = residual radius about ``x_c`` of ``MinkowskiSum(W_1, ..., W_k)`` (a budget on each
  contact's effort); frictionless, the zonotope ``sum_i [0, w_i]``.

By the paper's Proposition 1, for unit directions ``y`` the residual radius is
``max(0, min_y (agg_i h_{W_i}(y) - y . x_c))`` with ``agg = max`` (Q1) or ``sum`` (Q∞), and
``h_{W_i} >= 0`` because ``0 in W_i``. The *sampled* value (eqs. (9)-(10), (12)-(13)) takes the
minimum over a finite direction set; it is never below the exact value, and
:func:`certified_quality` bounds it from below (errata 2):
``Q_sampled - L * 2 sin(theta / 2) <= Q_true <= Q_sampled``, with ``theta`` the covering
angle of the directions and ``L = max ||x - x_c||`` over the set (a Lipschitz constant of
``h(y) - y . x_c``).

The *margin* is the raw max-min value (errata 5): negative when the set does not reach the
disturbance centre, while the quality (residual radius) is then 0.

:func:`direction_values` is the single definition of the per-direction objective shared with
:class:`milpgrasp.SelectionProblem` (``support`` = :func:`support_table`, ``offset`` =
:func:`center_offset`): ``values[j] = agg_i support[j, i] - offset[j]``.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from functools import lru_cache
from math import comb

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validation import as_float_array, check_bool, check_choice, check_real
from .friction import Frictionless, FrictionModel, friction_model, matmul_rows
from .sphere import _directions_view, covering_angle
from .tolerances import TOL

__all__ = [
    "quality",
    "quality_report",
    "certified_quality",
    "QualityReport",
    "support_table",
    "center_offset",
    "direction_values",
    "exact_q1",
    "exact_qinf",
    "lipschitz_bound",
]

METRICS = ("qinf", "q1")
_MAX_SUBSETS = 1_000_000  # exact Q∞ enumerates C(k, dim - 1) subsets (memory ~ 100 MB at the limit)
_CHUNK = 100_000


@dataclass(frozen=True)
class QualityReport:
    """The outcome of one quality evaluation.

    Attributes
    ----------
    value : float
        Residual radius about the disturbance centre, ``max(margin, 0)`` (0 for degenerate sets).
    margin : float
        Raw max-min value ``min_y (h(y) - y . x_c)`` over the examined directions (sampled
        directions, or facet normals when exact). Equal to `value` when positive; negative when
        the centre is outside the set (for ``exact=True`` it is then the signed distance to the
        most violated facet hyperplane, which is >= minus the distance to the set).
    metric : str
        ``"q1"`` or ``"qinf"``.
    exact : bool
        Whether `value` is the exact residual radius (facets) or the sampled one.
    reason : str or None
        Why the value is 0 when it is (``"rank-deficient: ..."``, ``"centre outside ..."``).
    n_directions : int
        Number of directions (sampled) or facet normals (exact) examined.
    rank : int
        Rank of the set of generators (exact mode) or -1 when not computed.
    """

    value: float
    margin: float
    metric: str
    exact: bool
    reason: str | None = None
    n_directions: int = 0
    rank: int = -1

    def __float__(self) -> float:
        return float(self.value)


# -- input handling -------------------------------------------------------------------


def _prepare(wrenches: ArrayLike, friction: FrictionModel | str | None) -> tuple[FrictionModel, NDArray[np.float64]]:
    """(model, basis (k, dim, m)) from generators or bases and a friction model."""
    model: FrictionModel
    if friction is None:
        w = as_float_array(wrenches, "wrenches", ndim=(2, 3))
        if w.ndim == 3:
            raise ValueError(
                f"`wrenches` of shape {w.shape} looks like per-contact bases (k, dim, m); pass `friction=` "
                "(a friction model or its name), or frictionless generators of shape (k, dim)"
            )
        model = Frictionless()
    else:
        if not isinstance(friction, (FrictionModel, str)):
            raise TypeError(f"`friction` must be a friction model or its name, got {type(friction).__name__}")
        model = friction_model(friction)
        w = as_float_array(wrenches, "wrenches", ndim=(2, 3))
    if w.shape[0] == 0:
        raise ValueError(f"`wrenches` must hold at least one contact, got shape {w.shape}")
    if w.shape[1] < 2:
        raise ValueError(f"`wrenches` must have dim >= 2 coordinates (axis 1), got shape {w.shape}")
    try:
        basis = model.check_basis(w)
    except ValueError as exc:
        raise ValueError(str(exc).replace("`basis`", "`wrenches`", 1)) from None
    return model, basis


def _center(center: ArrayLike | None, dim: int) -> NDArray[np.float64]:
    if center is None:
        return np.zeros(dim)
    return as_float_array(center, "center", shape=(dim,))


def support_table(
    wrenches: ArrayLike, directions: int | ArrayLike = 3, *, friction: FrictionModel | str | None = None
) -> NDArray[np.float64]:
    """The support table ``H[j, i] = h_{W_i}(y_j)`` (nonnegative).

    Parameters
    ----------
    wrenches : (k, dim) or (k, dim, m) float
        Frictionless generators, or wrench bases when `friction` is given.
    directions : int or (n_directions, dim) float, default 3
        Grid resolution for :func:`milpgrasp.sphere_directions`, or explicit directions
        (normalised here).
    friction : FrictionModel or str, optional
        Friction model (default: frictionless).

    Returns
    -------
    support : (n_directions, k) float
    """
    model, basis = _prepare(wrenches, friction)
    dirs = _directions_view(directions, basis.shape[1])
    return model._support(basis, dirs)


def center_offset(directions: int | ArrayLike, center: ArrayLike) -> NDArray[np.float64]:
    """The offset ``h_c[j] = y_j . x_c`` of the disturbance centre.

    Parameters
    ----------
    directions : (n_directions, dim) float
        Unit directions (an int grid resolution needs `center` to fix ``dim``).
    center : (dim,) float

    Returns
    -------
    offset : (n_directions,) float
    """
    c = as_float_array(center, "center", ndim=1)
    dirs = _directions_view(directions, c.shape[0])
    return dirs @ c


def _aggregate(table: NDArray[np.float64], metric: str) -> NDArray[np.float64]:
    # a matrix-vector product sums rows much faster than a short-axis reduction
    return table @ np.ones(table.shape[1]) if metric == "qinf" else table.max(axis=1)


def _values(model: FrictionModel, basis: NDArray[np.float64], dirs: NDArray[np.float64], c: NDArray[np.float64], metric: str) -> NDArray[np.float64]:
    values = _aggregate(model._support(basis, dirs), metric)
    if np.any(c):
        values -= dirs @ c
    return values


def direction_values(
    wrenches: ArrayLike,
    metric: str = "qinf",
    *,
    center: ArrayLike | None = None,
    directions: int | ArrayLike = 3,
    friction: FrictionModel | str | None = None,
) -> NDArray[np.float64]:
    """Per-direction objective ``f_j = agg_i H[j, i] - y_j . x_c`` (the quantity minimised).

    Identical to :meth:`milpgrasp.SelectionProblem.values` on the table
    ``support_table(...)`` with offset ``center_offset(...)`` and all contacts selected.

    Parameters
    ----------
    wrenches : (k, dim) or (k, dim, m) float
    metric : {"qinf", "q1"}, default "qinf"
    center : (dim,) float, optional
        Disturbance centre in normalised coordinates (default: the origin).
    directions : int or (n_directions, dim) float, default 3
    friction : FrictionModel or str, optional

    Returns
    -------
    values : (n_directions,) float
    """
    metric = check_choice(metric, "metric", METRICS)
    model, basis = _prepare(wrenches, friction)
    dim = basis.shape[1]
    c = _center(center, dim)
    dirs = _directions_view(directions, dim)
    return _values(model, basis, dirs, c, metric)


# -- sampled, exact, certified -----------------------------------------------------------


def quality(
    wrenches: ArrayLike,
    metric: str = "qinf",
    *,
    center: ArrayLike | None = None,
    directions: int | ArrayLike = 3,
    exact: bool = False,
    friction: FrictionModel | str | None = None,
) -> float:
    """Grasp quality Q1 or Q∞: the residual radius about the disturbance centre.

    Parameters
    ----------
    wrenches : (k, dim) or (k, dim, m) float
        Frictionless contact wrenches (rows, normalised coordinates), or per-contact wrench
        bases when `friction` is given.
    metric : {"qinf", "q1"}, default "qinf"
        ``"q1"``: ``ConvexHull(0, W_i)`` (hull WITH the origin, errata 4); ``"qinf"``:
        ``MinkowskiSum(W_i)``.
    center : (dim,) float, optional
        Disturbance centre ``x_c`` in normalised coordinates; default the origin.
    directions : int or (n_directions, dim) float, default 3
        Grid resolution ``n`` (``2 dim n^(dim-1)`` directions) or explicit directions, for the
        sampled formulas (9)-(10) / (12)-(13). Ignored when ``exact=True``.
    exact : bool, default False
        Exact residual radius from the facets: Q1 from ``scipy.spatial.ConvexHull`` of
        ``{0} ∪ generators`` (frictionless or polyhedral friction), Q∞ from the zonotope's facet
        normals (frictionless only).
    friction : FrictionModel or str, optional
        Friction model of the bases; default frictionless generators.

    Returns
    -------
    value : float
        ``>= 0``. Degenerate (rank-deficient) sets give 0 in exact mode; see
        :func:`quality_report` for the reason and the raw margin.

    Examples
    --------
    >>> import numpy as np
    >>> w = np.vstack([np.eye(3), -np.eye(3)])
    >>> quality(w, "qinf", exact=True), round(quality(w, "q1", exact=True), 6)
    (1.0, 0.57735)
    """
    return quality_report(wrenches, metric, center=center, directions=directions, exact=exact,
                          friction=friction).value


def quality_report(
    wrenches: ArrayLike,
    metric: str = "qinf",
    *,
    center: ArrayLike | None = None,
    directions: int | ArrayLike = 3,
    exact: bool = False,
    friction: FrictionModel | str | None = None,
) -> QualityReport:
    """Like :func:`quality`, returning a :class:`QualityReport` (value, margin, reason)."""
    if hasattr(wrenches, "support") and hasattr(wrenches, "k"):  # a SelectionProblem, a common slip
        raise TypeError(
            "`wrenches` must be an array of contact wrenches, got a SelectionProblem; for a selection of "
            "a problem use milpgrasp.true_quality(problem, selected) or problem.margin(selected)"
        )
    metric = check_choice(metric, "metric", METRICS)
    exact = check_bool(exact, "exact")
    model, basis = _prepare(wrenches, friction)
    dim = basis.shape[1]
    c = _center(center, dim)
    if exact:
        if metric == "q1":
            if not model.polyhedral:
                raise ValueError(f"`exact=True` needs a polyhedral friction model, got {model!r}; "
                                 "use certified_quality for an interval")
            gens = model.generators(basis).reshape(-1, dim)
            return exact_q1(gens, center=c)
        if not isinstance(model, Frictionless):
            raise ValueError(f"`exact=True` with metric 'qinf' supports frictionless generators only, got {model!r}; "
                             "use certified_quality for an interval")
        return exact_qinf(basis[:, :, 0], center=c)
    dirs = _directions_view(directions, dim)
    values = _values(model, basis, dirs, c, metric)
    margin = float(values.min())
    reason = None if margin > 0 else "the sampled directions do not all reach beyond the disturbance centre"
    return QualityReport(max(margin, 0.0), margin, metric, False, reason, dirs.shape[0])


def _rank(gens: NDArray[np.float64]) -> int:
    if gens.shape[0] == 0:
        return 0
    sing = np.linalg.svd(gens, compute_uv=False)
    if sing[0] <= TOL.zero:
        return 0
    return int(np.sum(sing > TOL.rank * sing[0]))


def _flat_margin(gens: NDArray[np.float64], c: NDArray[np.float64]) -> float:
    """Margin of a flat (rank-deficient) set: a normal ``n`` of its linear span has ``h(+-n) = 0``."""
    _, _, vt = np.linalg.svd(np.vstack([gens, np.zeros((1, gens.shape[1]))]), full_matrices=True)
    n = vt[-1]
    return -abs(float(n @ c)) + 0.0


def exact_q1(generators: ArrayLike, *, center: ArrayLike | None = None) -> QualityReport:
    """Exact Q1: residual radius of ``ConvexHull(0, generators)`` about `center`.

    Parameters
    ----------
    generators : (k, dim) float
    center : (dim,) float, optional

    Returns
    -------
    report : QualityReport
        ``value = max(0, min_facets (-(n . c + b)))`` from Qhull's facet equations
        ``n . x + b <= 0`` (unit ``n``); 0 with a reason for rank-deficient sets.
    """
    from scipy.spatial import ConvexHull, QhullError

    gens = as_float_array(generators, "generators", ndim=2)
    k, dim = gens.shape
    c = _center(center, dim)
    rank = _rank(gens)
    if rank < dim:
        return QualityReport(0.0, _flat_margin(gens, c), "q1", True,
                             f"rank-deficient: the generators span {rank} < {dim} dimensions", 0, rank)
    pts = np.vstack([np.zeros((1, dim)), gens])
    try:
        hull = ConvexHull(pts)
    except QhullError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else "QhullError"
        raise ValueError(f"`generators` are nearly degenerate; Qhull failed ({first})") from None
    eq = hull.equations
    dist = -(eq[:, :dim] @ c + eq[:, dim])
    margin = float(dist.min())
    reason = None if margin > 0 else "the disturbance centre lies on or outside the convex hull"
    return QualityReport(max(margin, 0.0), margin, "q1", True, reason, eq.shape[0], rank)


@lru_cache(maxsize=16)
def _subset_tree(k: int, r: int) -> list[tuple[NDArray[np.intp], NDArray[np.intp]]]:
    """Combinations of r of k items, level by level: per level (parent index, last element)."""
    levels = []
    last = np.array([-1])
    for _ in range(r):
        counts = k - 1 - last
        counts = np.maximum(counts, 0)
        parent = np.repeat(np.arange(last.size), counts)
        starts = np.cumsum(counts) - counts
        new = np.arange(int(counts.sum())) - np.repeat(starts, counts) + np.repeat(last + 1, counts)
        levels.append((parent, new))
        last = new
    return levels


@lru_cache(maxsize=16)
def _column_tables(
    d: int, r: int
) -> list[tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.float64], list[tuple[int, ...]]]]:
    """Per level l = 1..r: column sets T (lex) and, per position p, (index of T without t_p, t_p)."""
    from itertools import combinations

    tables = []
    prev_index: dict[tuple[int, ...], int] = {(): 0}
    for level in range(1, r + 1):
        sets = list(combinations(range(d), level))
        index = {s: i for i, s in enumerate(sets)}
        sub = np.array([[prev_index[s[:p] + s[p + 1:]] for p in range(level)] for s in sets], dtype=np.intp)
        col = np.array(sets, dtype=np.intp)
        sign = np.array([(-1.0) ** (level - 1 + p) for p in range(level)])
        tables.append((sub, col, sign, sets))
        prev_index = index
    return tables


def _zonotope_normals(gens: NDArray[np.float64]) -> Iterator[NDArray[np.float64]]:
    """Unit normals of every hyperplane spanned by dim-1 generators, in chunks.

    Generalised cross products by a vectorised Laplace expansion: the minors of every
    l-subset of generators on every l-subset of columns are built from those of its
    (l-1)-prefix, level by level; the last level is processed in chunks to bound memory.
    Exactly dependent subsets give a zero vector and are dropped (nearly dependent ones
    give some unit direction, which is harmless: any direction's value bounds the minimum
    from above, and every facet is also spanned by an independent subset).
    """
    k, dim = gens.shape
    r = dim - 1
    tree = _subset_tree(k, r)
    cols = _column_tables(dim, r)
    minors = np.ones((1, 1))
    for (parent, new), (sub, col, sign, _) in zip(tree[:-1], cols[:-1]):
        minors = np.einsum("csl,csl->cs", (gens[:, col] * sign)[new], minors[:, sub][parent])
    parent, new = tree[-1]
    sub, col, sign, sets = cols[-1]
    # (dim-1)-column sets in lex order: set T misses column c; n_c = (-1)^(dim-1+c) minor_T
    missing = np.array([sorted(set(range(dim)) - set(t))[0] for t in sets])
    col_sign = (-1.0) ** (dim - 1 + missing)
    g_cols = gens[:, col] * sign  # (k, n_sets, dim-1): each generator's entries, signed
    m_cols = minors[:, sub]  # (C(k, dim-2), n_sets, dim-1): the prefixes' complementary minors
    for start in range(0, parent.size, _CHUNK):
        p_chunk = parent[start:start + _CHUNK]
        n_chunk = new[start:start + _CHUNK]
        last = np.einsum("csl,csl->cs", g_cols[n_chunk], m_cols[p_chunk])
        normals = np.empty((last.shape[0], dim))
        normals[:, missing] = last * col_sign
        norms = np.sqrt(np.einsum("ij,ij->i", normals, normals))
        keep = norms > 0.0
        yield normals[keep] / norms[keep, None]


def exact_qinf(generators: ArrayLike, *, center: ArrayLike | None = None) -> QualityReport:
    """Exact Q∞: residual radius of the zonotope ``sum_i [0, w_i]`` about `center`.

    Every facet of the zonotope is orthogonal to ``dim - 1`` linearly independent generators;
    for each such unit normal ``n``, ``h(n) = sum_i max(0, n . w_i)``, and
    ``Q∞ = max(0, min over +-n of h(+-n) - (+-n) . c)``. Enumerates ``C(k, dim - 1)`` subsets
    with a vectorised Laplace expansion of the generalised cross products.

    Parameters
    ----------
    generators : (k, dim) float
    center : (dim,) float, optional

    Returns
    -------
    report : QualityReport
    """
    gens = as_float_array(generators, "generators", ndim=2)
    k, dim = gens.shape
    c = _center(center, dim)
    rank = _rank(gens)
    if rank < dim:
        return QualityReport(0.0, _flat_margin(gens, c), "qinf", True,
                             f"rank-deficient: the generators span {rank} < {dim} dimensions", 0, rank)
    n_subsets = comb(k, dim - 1)
    if n_subsets > _MAX_SUBSETS:
        raise ValueError(
            f"`generators`: exact Q∞ would enumerate C({k}, {dim - 1}) = {n_subsets} subsets (limit {_MAX_SUBSETS}); "
            "use the sampled or certified quality"
        )
    margin = np.inf
    n_normals = 0
    ones = np.ones(k)
    gens_t = np.ascontiguousarray(gens.T)
    for normals in _zonotope_normals(gens):
        proj = matmul_rows(normals, gens_t)
        total = proj @ ones
        np.maximum(proj, 0.0, out=proj)
        h_plus = proj @ ones
        h_minus = h_plus - total  # sum max(0, -p) = sum max(0, p) - sum p
        off = normals @ c
        if normals.shape[0]:
            margin = min(margin, float((h_plus - off).min()), float((h_minus + off).min()))
        n_normals += normals.shape[0]
    margin = float(margin) if n_normals else 0.0
    reason = None if margin > 0 else "the disturbance centre lies on or outside the zonotope"
    return QualityReport(max(margin, 0.0), margin, "qinf", True, reason, 2 * n_normals, rank)


def lipschitz_bound(
    wrenches: ArrayLike,
    metric: str = "qinf",
    *,
    center: ArrayLike | None = None,
    friction: FrictionModel | str | None = None,
) -> float:
    """An upper bound ``L`` on ``max ||x - x_c||`` over the set (the Lipschitz constant of errata 2).

    Frictionless Q1: exact, ``max(||c||, max_i ||w_i - c||)``; polyhedral Q1: the same over the
    generators; otherwise ``||c|| + agg_i r_i`` with ``r_i`` the friction model's bound on
    ``max ||x||`` over ``W_i`` and ``agg`` = max (Q1) or sum (Q∞).

    Returns
    -------
    L : float
    """
    metric = check_choice(metric, "metric", METRICS)
    model, basis = _prepare(wrenches, friction)
    dim = basis.shape[1]
    c = _center(center, dim)
    cn = float(np.linalg.norm(c))
    if metric == "q1" and model.polyhedral:
        gens = model.generators(basis).reshape(-1, dim)
        return max(cn, float(np.linalg.norm(gens - c, axis=1).max()))
    radii = model._radius(basis)
    return cn + float(radii.sum() if metric == "qinf" else radii.max())


def certified_quality(
    wrenches: ArrayLike,
    metric: str = "qinf",
    *,
    center: ArrayLike | None = None,
    directions: int | ArrayLike = 3,
    friction: FrictionModel | str | None = None,
    angle: float | None = None,
) -> tuple[float, float]:
    """A certified interval ``(lower, upper)`` for the true quality (errata 2).

    ``upper`` is the sampled quality and ``lower = max(0, margin - L * 2 sin(theta / 2))``,
    where ``theta`` is the covering angle of the directions and ``L`` bounds
    ``max ||x - x_c||`` over the set: the smaller of :func:`lipschitz_bound` and
    ``max_j values_j / cos(theta)`` (valid for ``theta < pi/2``, since some sample lies within
    ``theta`` of the farthest point's direction).

    Parameters
    ----------
    wrenches, metric, center, friction
        As for :func:`quality`.
    directions : int or (n_directions, dim) float, default 3
        A grid resolution (its :func:`milpgrasp.covering_angle` is used), or an explicit array
        together with `angle`.
    angle : float, optional
        Covering angle of explicit `directions` (radians, in ``(0, pi]``); required for arrays.

    Returns
    -------
    lower, upper : float
    """
    metric = check_choice(metric, "metric", METRICS)
    model, basis = _prepare(wrenches, friction)
    dim = basis.shape[1]
    c = _center(center, dim)
    if isinstance(directions, (int, np.integer)) and not isinstance(directions, bool):
        dirs = _directions_view(directions, dim)
        theta = covering_angle(int(directions), dim) if angle is None else check_real(angle, "angle", low=0.0, high=np.pi)
    else:
        if angle is None:
            raise ValueError("`angle` (the covering angle of the explicit `directions`) is required when "
                             "`directions` is an array")
        theta = check_real(angle, "angle", low=0.0, high=np.pi)
        dirs = _directions_view(directions, dim)
    values = _values(model, basis, dirs, c, metric)
    margin = float(values.min())
    lip = lipschitz_bound(basis if friction is not None else basis[:, :, 0], metric, center=c, friction=friction)
    if theta < np.pi / 2:
        lip = min(lip, max(float(values.max()), 0.0) / np.cos(theta))
    upper = max(margin, 0.0)
    lower = max(0.0, margin - lip * 2.0 * np.sin(theta / 2.0))
    return lower, upper
