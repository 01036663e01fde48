"""The public entry points and the dispatch between the methods (see the package docstring)."""

from __future__ import annotations

import time
import warnings
from collections.abc import Sequence
from math import comb
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import check_choice, check_int, check_real
from ..tolerances import TOL
from .cells import _DEFAULT_MAX_CELLS, _Bounds, _cells, _descend
from .facets import _MAX_ENUMERATED, _facets, _rank
from .hull import _MAX_HULL_POINTS, _hull
from .projection import _projection
from .cones import _CellSOCP
from .result import OracleLimitWarning, TrueQuality, _Best, _tol
from .sets import _make_sets, _refine

if TYPE_CHECKING:
    from ..friction import FrictionModel
    from ..problem import SelectionProblem

METRICS = ("qinf", "q1")
#: Default relative width of a cone bracket (polytopes are exact whatever it is).
_DEFAULT_REL_TOL = 1e-3


def _polytope_minimum(sets, best, *, deadline, max_cells, seed_dirs, force=None, tol=None, true_best=None,
                      true_tol=None, stop_below=-np.inf):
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
                                   seed_dirs=seed_dirs, true_best=true_best, true_tol=true_tol,
                                   stop_below=stop_below, want=best.count)
    return lower, "cells", count, message


def _seed_directions(dim):
    from ..sphere import sphere_directions

    return np.asarray(sphere_directions(3 if dim > 3 else 8, dim))


def _oracle(sets, *, rel_tol, time_limit, max_cells, count, force=None, direction=None, stop_below=-np.inf):
    """The oracle on `sets`; `direction` (dim,) a known weak direction (a seed of the search),
    `stop_below` an early stop of the cell searches (:func:`.separation.separate`)."""
    from .cell_steps import STOPPED

    start = time.perf_counter()
    deadline = None if time_limit is None else start + time_limit
    best = _Best(count)
    seed = _seed_directions(sets.dim)
    if direction is not None:
        seed = np.vstack([np.asarray(direction, dtype=np.float64).reshape(1, -1), seed])
    # every support is >= 0 (each wrench set holds the origin), so phi(u) >= -u . x_c >= -|x_c|:
    # a finite certified floor even when an effort limit stops the search before its first bound
    floor = 0.0 - float(np.linalg.norm(sets.center))

    def finish(lower, method, evaluations, message, limited=False):
        # report the true phi (the table's definition) at the directions found
        values = sets.phi(best.dirs)
        order = np.argsort(values, kind="stable")
        best.values, best.dirs = values[order], best.dirs[order]
        upper = best.value
        lower = float(min(max(lower, floor), upper))
        exact = upper - lower <= 1.01 * _tol(upper)
        # exact: the value at the direction found (as before, bit for bit); else the certified lower end
        quality = max(upper if exact else lower, 0.0)
        return TrueQuality(
            margin=upper, quality=quality, lower=lower, upper=upper, exact=bool(exact),
            directions=best.dirs.copy(), message=message, method=method, evaluations=int(evaluations),
            wall_time=time.perf_counter() - start, limited=bool(limited),
        )

    def stopped(method, evaluations):
        # the early stop of a cell search: only the upper end and the directions below it are known
        values = sets.phi(best.dirs)
        order = np.argsort(values, kind="stable")
        best.values, best.dirs = values[order], best.dirs[order]
        return TrueQuality(margin=best.value, quality=0.0, lower=-np.inf, upper=best.value, exact=False,
                           directions=best.dirs.copy(), method=method, evaluations=int(evaluations),
                           message=f"stopped early at a value <= {stop_below:.6g} ({method}, {evaluations} cells)",
                           wall_time=time.perf_counter() - start)

    def outside(evaluations, projected=None):
        lower, upper, y = _projection(sets) if projected is None else projected
        if y is not None:
            best.add(np.array([upper]), y[None, :])
            text = "the disturbance centre lies outside the wrench set: margin = -distance, by projection"
        else:
            lower = min(lower, 0.0)
            text = ("the disturbance centre lies on the boundary of the wrench set (not force closure "
                    "about it): margin 0")
        if sets.cone and y is not None and best.value - lower > _CONE_WIDTH * rel_tol * abs(best.value):
            # the conic projection is accurate to the solver's tolerance only: descend from its
            # direction for a tighter upper end
            bounds = _Bounds(sets, best, _tol)
            evaluations += _descend(_CellSOCP(sets), sets, best.dirs[0], bounds, half=0.01, min_half=1e-6,
                                    max_steps=30)
        lower = min(lower, best.value)
        return finish(lower, "projection", evaluations, text)

    best.add(sets.phi(seed), seed)
    points = sets.points()
    if _rank(points) < sets.dim:
        # a flat set: a normal n of its span has phi(+-n) = -+n . x_c, so the margin is <= 0
        normal = np.linalg.svd(np.vstack([points, np.zeros((1, sets.dim))]))[2][-1]
        both = np.vstack([normal, -normal])
        best.add(sets.phi(both), both)
    if best.value <= 0.0:
        return outside(0)

    if sets.polyhedral:
        lower, method, n, message = _polytope_minimum(sets, best, deadline=deadline, max_cells=max_cells,
                                                      seed_dirs=seed, force=force, stop_below=stop_below)
        if best.value <= _tol(0.0):
            return outside(n)
        if message == STOPPED:
            return stopped(method, n)
        text = f"exact ({method}, {n} {'cells' if method == 'cells' else 'facet normals'})"
        if message is not None:
            text = (f"effort limit reached ({message}): certified bracket only ({method}, {n} cells, width "
                    f"{_width_text(lower, best.value)})")
        return finish(lower, method, n, text, limited=message is not None)
    if force == "inner":
        return _inner_oracle(sets, best, finish, outside, floor, seed, rel_tol=rel_tol, deadline=deadline,
                             max_cells=max_cells, count=count)

    # cones: one projection first (a few ms): a centre outside the set is answered by it, where the
    # search would first have to bring its upper bound below 0
    projected = _projection(sets)
    if projected[2] is not None and projected[1] <= 0.0:
        return outside(0, projected)
    # the same cell branch-and-bound as polytopes, each cell bounded by a second-order cone programme
    def cone_tol(value):
        return max(_tol(value), _CONE_WIDTH * rel_tol * abs(value))

    lower, n, message = _cells(sets, best, deadline=deadline, max_cells=max_cells, tol=cone_tol, seed_dirs=seed,
                               solver=_CellSOCP, stop_below=stop_below, want=count, rel_width=_CONE_WIDTH * rel_tol)
    if best.value <= _tol(0.0):
        return outside(n)
    if message == STOPPED:
        return stopped("cells", n)
    # `n` counts every cell bound the search solved: the inscribed LPs tried first and the cone
    # programmes bought where they fail (a vase k = 8 certificate: about 2,400, of which about 100 cones)
    text = f"certified bracket (cells, {n} cell programmes: LPs and cones, width {_width_text(lower, best.value)})"
    if message is not None:
        text = f"effort limit reached ({message}): " + text
    return finish(lower, "cells", n, text, limited=message is not None)


#: Cone brackets are solved to this fraction of `rel_tol` (a margin for the re-evaluated ends).
_CONE_WIDTH = 0.9


def _width_text(lower, upper):
    if not np.isfinite(lower):
        return "unbounded below"
    return f"{(upper - lower) / max(abs(upper), TOL.zero):.3%} of the value"


def _inner_oracle(sets, best, finish, outside, floor, seed, *, rel_tol, deadline, max_cells, count):
    """The former cone method (``"inner"``): inscribed polytopes refined at the worst direction.

    Kept for comparison (``set_true_quality(..., method="inner")``); each polytope needs solving
    only to a fraction of the requested width.
    """
    sets = _make_sets(sets.bases, sets.friction, sets.center, sets.metric, inner=True)

    def inner_tol(value):
        return max(_tol(value), 0.25 * rel_tol * abs(value))

    def true_tol(value):
        return max(_tol(value), 0.5 * rel_tol * abs(value))

    rounds = 0
    lower = floor
    message = None
    total = 0
    cells_used = 0
    while True:
        rounds += 1
        inner_best = _Best(count)
        inner_lower, inner_method, n, inner_message = _polytope_minimum(
            sets, inner_best, deadline=deadline, max_cells=max(max_cells - cells_used, 1), seed_dirs=seed,
            tol=inner_tol, true_best=best, true_tol=true_tol)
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
            f"{_width_text(lower, best.value)})")
    if message is not None:
        text = f"effort limit reached ({message}): " + text
    return finish(lower, "inner", total, text, limited=message is not None)


def _warn_limited(result, stacklevel):
    if result.limited:
        warnings.warn(f"true quality: {result.message}; the certified quality is {result.quality:.6g} "
                      f"(upper end {result.quality_upper:.6g})", OracleLimitWarning, stacklevel=stacklevel + 1)
    return result


def _check_options(
    rel_tol: float, time_limit: float | None, max_cells: int, count: int
) -> tuple[float, float | None, int, int]:
    rel_tol = check_real(rel_tol, "rel_tol", low=0.0)
    if time_limit is not None:
        time_limit = check_real(time_limit, "time_limit", low=0.0)
    max_cells = check_int(max_cells, "max_cells", low=1)
    count = check_int(count, "count", low=1)
    return rel_tol, time_limit, max_cells, count


def _problem_sets(problem, selected):
    from ..problem import ProblemGeometry, SelectionProblem

    if not isinstance(problem, SelectionProblem):
        raise TypeError(f"`problem` must be a SelectionProblem, got {type(problem).__name__}")
    geo = problem.geometry
    if not isinstance(geo, ProblemGeometry):
        raise ValueError("`problem` needs the geometry of SelectionProblem.from_contacts (this one is a bare table)")
    sel = problem.check_selection(selected, exact_k=False)
    if sel.size == 0:
        raise ValueError("`selected` must hold at least one index")
    return _make_sets(np.ascontiguousarray(geo.bases[sel]), geo.friction, np.asarray(geo.center), problem.metric)


def true_quality(
    problem: SelectionProblem,
    selected: Sequence[int] | NDArray[np.integer],
    *,
    rel_tol: float = _DEFAULT_REL_TOL,
    time_limit: float | None = None,
    max_cells: int = _DEFAULT_MAX_CELLS,
    count: int = 1,
    warn: bool = True,
) -> TrueQuality:
    """The true quality of `selected`: ``min`` of ``phi`` over the whole sphere, and where.

    Parameters
    ----------
    problem : SelectionProblem
        Built by :meth:`SelectionProblem.from_contacts` (its geometry supplies the bases, the
        friction model and the disturbance centre; its table is not used).
    selected : sequence of int
        Candidate indices (any number >= 1).
    rel_tol : float, default 1e-3
        For Coulomb and soft-finger cones: stop once ``upper - lower <= rel_tol * |upper|``.
        Polytopes are solved to ``1e-9`` (unless an effort limit is reached).
    time_limit : float, optional
        Seconds of effort; when reached, the certified bracket so far is returned with
        ``exact=False`` and ``limited=True``, the message says so and an
        :class:`OracleLimitWarning` is issued (it never raises). The lower end is still certified.
    max_cells : int, default 20000
        Cell (LP or cone programme) budget of the branch-and-bound, same behaviour as `time_limit`.
    count : int, default 1
        Number of worst directions to return.
    warn : bool, default True
        Whether an effort limit issues the warning (callers that report it otherwise pass False).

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
    result = _oracle(sets, rel_tol=rel_tol, time_limit=time_limit, max_cells=max_cells, count=count)
    return _warn_limited(result, 2) if warn else result


def set_true_quality(
    wrenches: ArrayLike,
    metric: str = "qinf",
    *,
    center: ArrayLike | None = None,
    friction: FrictionModel | str | None = None,
    rel_tol: float = _DEFAULT_REL_TOL,
    time_limit: float | None = None,
    max_cells: int = _DEFAULT_MAX_CELLS,
    count: int = 1,
    method: str | None = None,
    warn: bool = True,
) -> TrueQuality:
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
    rel_tol, time_limit, max_cells, count, warn
        As for :func:`true_quality`.
    method : {None, "facets", "hull", "cells", "inner"}, default None
        Force one exact method for the polytopes (None: chosen by size), or for cones the former
        method ``"inner"`` (inscribed polytopes refined round by round). For tests and timing.

    Returns
    -------
    TrueQuality
    """
    from ..metrics import _center, _prepare

    metric = check_choice(metric, "metric", METRICS)
    rel_tol, time_limit, max_cells, count = _check_options(rel_tol, time_limit, max_cells, count)
    if method is not None:
        method = check_choice(method, "method", ("facets", "hull", "cells", "inner"))
    model, basis = _prepare(wrenches, friction)
    c = _center(center, basis.shape[1])
    sets = _make_sets(np.ascontiguousarray(basis), model, c, metric)
    if method == "facets" and (metric != "qinf" or sets.edges is None):
        raise ValueError("`method` 'facets' needs metric 'qinf'")
    if method == "inner" and not sets.cone:
        raise ValueError("`method` 'inner' needs a cone friction model (Coulomb or SoftFinger)")
    if method is not None and method != "inner" and sets.cone:
        raise ValueError(f"`method` {method!r} needs polytopes (frictionless or pyramid contacts); cones take None "
                         "or 'inner'")
    result = _oracle(sets, rel_tol=rel_tol, time_limit=time_limit, max_cells=max_cells, count=count, force=method)
    return _warn_limited(result, 2) if warn else result


def worst_directions(
    problem: SelectionProblem,
    selected: Sequence[int] | NDArray[np.integer],
    *,
    count: int = 4,
    rel_tol: float = _DEFAULT_REL_TOL,
    time_limit: float | None = None,
    max_cells: int = _DEFAULT_MAX_CELLS,
) -> NDArray[np.float64]:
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
                        max_cells=max_cells, warn=False).directions
