"""The alpha-relaxed SATURATE of Krause et al.: a set of at most ``alpha k`` candidates.

On the table rounded to integers it reaches at least the optimum of the ``k``-problem
(their guarantee); see :func:`saturate_relaxed`. Kept beside SATURATE
(:mod:`milpgrasp.solvers.saturate`), whose table and checks it shares.
"""

import math
from dataclasses import dataclass

import numpy as np

from .._validation import check_real
from .saturate import _check_problem

__all__ = ["saturate_relaxed", "RelaxedSaturateResult"]


@dataclass(frozen=True)
class RelaxedSaturateResult:
    """The answer of :func:`saturate_relaxed`.

    Attributes
    ----------
    selected : (m,) int ndarray
        Sorted indices, ``m <= floor(alpha * k)`` (possibly more than ``k``).
    scaled_value : int
        ``min_j F_j(selected) - round(scale * offset_j)`` on the rounded integer table
        ``F = round(scale * support)``; at least the optimum of the ``k``-problem on
        that integer table (Krause et al.'s guarantee).
    margin : float
        ``min_j f_j(selected)`` on the original table.
    alpha : float
        ``1 + log(max_i sum_j F[j, i])`` (eq. 42).
    scale : float
        The factor applied before rounding.
    """

    selected: np.ndarray
    scaled_value: int
    margin: float
    alpha: float
    scale: float


def saturate_relaxed(problem, *, scale=None):
    """Krause et al.'s SATURATE with its guarantee: up to ``alpha * k`` elements.

    The table is rescaled and rounded to integers, ``F = round(scale * support)`` and
    ``b = round(scale * offset)``, so that the objectives ``F_j(S) = agg_{i in S}
    F[j, i]`` (sum or max; ``F_j(empty) = 0``, the hull with the origin for ``"q1"``)
    are integer, monotone and submodular. Bisection on integer levels ``c``: the greedy
    partial cover adds the element of largest gain in ``sum_j min(F_j(S), (c +
    b_j)^+)`` until every row is covered, and the level counts as reached when that
    happens within ``floor(alpha * k)`` elements. By the greedy set-cover bound for
    integer submodular coverage (Wolsey 1982) every level that some ``k``-set reaches is
    reached, so the returned set is at least as good as the optimal ``k``-set *of the
    integer problem*: ``scaled_value >= max_{|S| = k} min_j F_j(S) - b_j``. On the
    original table the rounding costs up to ``|S| / (2 * scale)`` per row for ``"qinf"``
    (``1 / (2 * scale)`` for ``"q1"``) on each side.

    Parameters
    ----------
    problem : SelectionProblem
        Its support must be non-negative (the objectives must be monotone).
    scale : float, optional
        Rounding scale; default ``100 / max(support)`` (entries rounded to 1% of the
        largest). ``alpha`` grows with the log of the scale.

    Notes
    -----
    With conflicts (:attr:`SelectionProblem.conflicts`) the greedy cover skips the
    candidates in conflict with those chosen, so the set returned is conflict-free; the
    guarantee above then no longer holds (the greedy cover bound assumes every element
    stays available).

    Returns
    -------
    RelaxedSaturateResult

    Examples
    --------
    >>> import numpy as np
    >>> from milpgrasp import SelectionProblem
    >>> p = SelectionProblem.from_table(np.array([[2.0, 0.0, 1.0], [0.0, 2.0, 1.0]]), 1)
    >>> out = saturate_relaxed(p, scale=1.0)
    >>> out.selected.tolist(), out.scaled_value, round(out.alpha, 3)
    ([2], 1, 1.693)
    """
    _check_problem(problem)
    support = problem.support
    if support.min() < 0:
        raise ValueError("`problem` must have a non-negative support table for saturate_relaxed")
    top = float(support.max())
    if scale is None:
        scale = 100.0 / top if top > 0 else 1.0
    else:
        scale = check_real(scale, "scale", low=0.0, low_open=True)
    F = np.rint(support * scale).astype(np.int64)
    b = np.rint(problem.offset * scale).astype(np.int64)
    n_directions, n_candidates = F.shape
    k = problem.k
    alpha = 1.0 + math.log(max(int(F.sum(axis=0).max()), 1))
    limit = min(int(math.floor(alpha * k + 1e-9)), n_candidates)
    cols = np.ascontiguousarray(F.T)
    is_sum = problem.metric == "qinf"
    graph = problem.conflict_graph() if problem.has_conflicts else None

    def cover(c):
        """Greedy partial cover at level c: the set, or None when it needs more than limit."""
        target = np.maximum(c + b, 0)
        v = np.zeros(n_directions, dtype=np.int64)
        avail = np.ones(n_candidates, dtype=bool)
        chosen = []
        while True:
            short = target - np.minimum(v, target)
            if not short.any():
                return chosen
            if len(chosen) >= limit:
                return None
            if is_sum:
                g = np.minimum(cols, short).sum(axis=1)
            else:
                g = np.minimum(np.maximum(cols - v, 0), short).sum(axis=1)
            g[~avail] = -1
            i = int(np.argmax(g))
            if g[i] <= 0:
                return None
            chosen.append(i)
            avail[i] = False
            if graph is not None:
                avail[graph[1][graph[0][i] : graph[0][i + 1]]] = False
            v = v + cols[i] if is_sum else np.maximum(v, cols[i])

    # integer bisection: the empty set reaches c_lo, nothing reaches c_hi
    c_lo = int((-b).min())
    best = []
    all_v = F.sum(axis=1) if is_sum else F.max(axis=1)
    c_hi = int((all_v - b).min()) + 1
    while c_hi - c_lo > 1:
        c = (c_lo + c_hi) // 2
        found = cover(c)
        if found is None:
            c_hi = c
        else:
            c_lo, best = c, found
    sel = np.sort(np.asarray(best, dtype=np.intp))
    if sel.size:
        agg = F[:, sel].sum(axis=1) if is_sum else F[:, sel].max(axis=1)
    else:
        agg = np.zeros(n_directions, dtype=np.int64)
    scaled_value = int((agg - b).min())
    if sel.size:
        margin = problem.margin(sel)
    else:
        margin = float((np.zeros(n_directions) - problem.offset).min())
    sel.flags.writeable = False
    return RelaxedSaturateResult(selected=sel, scaled_value=scaled_value, margin=margin, alpha=alpha, scale=scale)
