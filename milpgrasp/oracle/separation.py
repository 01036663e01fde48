"""The true quality of a set where a lazy-row loop needs it (:func:`separate`): a thresholded search.

Q∞ of enumerable polytopes by the compiled facet scan of :mod:`.facets`; every other wrench set
(cones, Q1, pyramids too many for the scan) by the oracle's cell search seeded at the direction
and stopped early. It stands above :mod:`.api` and :mod:`.facets` (both of which it uses), so
that neither imports the other back.
"""

import time
from math import comb

import numpy as np

from .._jit import available
from .api import _DEFAULT_REL_TOL, _oracle, _problem_sets, true_quality
from .cells import _DEFAULT_MAX_CELLS
from .facets import _KERNELS, _MAX_ENUMERATED, _rank, _scan
from .result import TrueQuality, _Best, _tol


def _separation_applies(sets):
    """Whether :func:`separate`'s compiled threshold scan applies (Q∞ of polytopes, enumerable).

    At any size: its caller (the true-metric loop) runs compiled code anyway, so the one-time
    start that :data:`_COMPILED_FROM` weighs is paid already."""
    if sets.metric != "qinf" or not sets.polyhedral or sets.edges is None:
        return False
    return comb(sets.edges.shape[0], sets.dim - 1) <= _MAX_ENUMERATED


def uses_cells(problem, selected):
    """Whether :func:`separate` answers `selected` by the oracle's cell search (cones, Q1, pyramids
    too many for the facet scan), whose compiled loop :func:`.fast_cells.load` loads."""
    sets = _problem_sets(problem, selected)
    return not (sets.polyhedral and sets.metric == "qinf" and _separation_applies(sets))


def separate(problem, selected, *, threshold, direction, stop_below=-np.inf, count=4, time_limit=None):
    """The true quality of `selected` where it matters to a lazy-row loop, by a thresholded scan.

    Q∞ of polytopes (frictionless, pyramid) with an enumerable facet set: the compiled scan
    examines only facets whose value can go below `threshold` (a known value of the set, e.g.
    its table margin, attained at the unit `direction`), and stops early once it holds
    `count` of them and the lowest is at most `stop_below` (the set then cannot beat an
    incumbent worth `stop_below`). Every other set (Coulomb and soft-finger cones, pyramids
    with too many edges, Q1) is :func:`milpgrasp.oracle.true_quality` seeded at `direction`:
    its cell search prunes against the threshold from the start and stops early the same way
    (at `stop_below` with `count` directions held; cones to the default ``rel_tol``). When the
    threshold is not positive, this is :func:`milpgrasp.oracle.true_quality` with `count`.

    Parameters
    ----------
    problem : SelectionProblem
        From :meth:`SelectionProblem.from_contacts`.
    selected : sequence of int
    threshold : float
        ``phi(direction)``: an upper bound on the set's true margin.
    direction : (dim,) float
        A unit direction where ``phi`` is `threshold`.
    stop_below : float, default -inf
    count : int, default 4
    time_limit : float, optional
        The oracle's effort limit when it answers (the scan itself is not timed: it visits at
        most ``_MAX_ENUMERATED`` subsets, well under a second); as for :func:`true_quality`
        (``limited=True``, the certified lower end of the open cells; no warning here).

    Returns
    -------
    TrueQuality
        When the scan completed (always when `stop_below` is ``-inf``), exact as
        :func:`true_quality` is: ``lower == upper`` up to the exactness width, and
        `directions` the lowest facet normals below `threshold` (or `direction` when none
        is). When it stopped early, ``exact=False`` with ``lower = -inf``, `upper` the
        lowest value found and `directions` the facet normals below `threshold` found (for the
        cell searches, the directions found, lowest first; ``limited=False``).
    """
    start = time.perf_counter()
    sets = _problem_sets(problem, selected)
    threshold = float(threshold)
    if not np.isfinite(threshold) or threshold <= _tol(0.0):
        return true_quality(problem, selected, count=count, time_limit=time_limit, warn=False)
    if not _separation_applies(sets) or not available(_KERNELS) or _rank(sets.verts.reshape(-1, sets.dim)) < sets.dim:
        # cones, Q1 and pyramids too many for the scan: the oracle seeded at `direction` (its cell
        # searches prune against the threshold it attains and stop early at `stop_below`)
        y = np.asarray(direction, dtype=np.float64).reshape(-1)
        y = y / np.linalg.norm(y)
        return _oracle(sets, rel_tol=_DEFAULT_REL_TOL, time_limit=time_limit, max_cells=_DEFAULT_MAX_CELLS,
                       count=count, direction=y, stop_below=float(stop_below))
    # the edges most nearly orthogonal to `direction` first: the facets near it (where the set
    # is weak, and an early stop finds what it needs) come first; the order changes no normal
    edges = np.array(sets.edges, dtype=np.float64)
    y = np.asarray(direction, dtype=np.float64).reshape(-1)
    lengths = np.linalg.norm(edges, axis=1)
    lean = np.abs(edges @ y) / np.where(lengths > 0, lengths, 1.0)
    n, complete, vals, dirs = _scan(sets, edges[np.argsort(lean, kind="stable")], max(16, 4 * count), threshold,
                                    float(stop_below), count)
    best = _Best(count)
    found = np.isfinite(vals)
    if found.any():
        d = dirs[found] / np.linalg.norm(dirs[found], axis=1, keepdims=True)
        best.add(sets.phi(d), d)
    if best.value <= _tol(0.0):
        # the centre on or outside the set: the projection decides (the full oracle)
        return true_quality(problem, selected, count=count, time_limit=time_limit, warn=False)
    if not complete:
        upper = best.value
        return TrueQuality(margin=upper, quality=0.0, lower=-np.inf, upper=upper, exact=False,
                           directions=best.dirs.copy(), method="facets", evaluations=int(n),
                           message=f"stopped early at a value <= {stop_below:.6g} ({n} facet normals)",
                           wall_time=time.perf_counter() - start)
    y = np.asarray(direction, dtype=np.float64).reshape(1, -1)
    y = y / np.linalg.norm(y)
    at_direction = float(sets.phi(y)[0])
    if best.dirs is None:
        # no facet below the threshold: the minimum is the threshold, attained at `direction`
        best.add(np.array([at_direction]), y)
        lower = min(threshold, at_direction)
    else:
        lower = best.value
    upper = best.value
    lower = float(min(lower, upper))
    exact = bool(upper - lower <= 1.01 * _tol(upper))
    return TrueQuality(margin=upper, quality=max(upper if exact else lower, 0.0), lower=lower, upper=upper,
                       exact=exact, directions=best.dirs.copy(),
                       method="facets", evaluations=int(n),
                       message=f"exact (facets, {n} facet normals, those above {threshold:.6g} abandoned early)",
                       wall_time=time.perf_counter() - start)

