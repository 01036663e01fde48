"""Incumbent heuristics of bnb, and the margin of a set.

Errata 3: the greatest lower bound is kept (``if Q_lower > Q_glb``). Incumbents come from
SATURATE + swap polish (the SATURATE set is offered before it is polished, and both stop
at the search's check points) on the sub-problem that fixes the LP's integral components (a
heuristic seed, as in Algorithm 3, which is safe), run at the root and then within a time
share, from short nested searches on that sub-problem, and from rounding every LP
solution (GOOD plus the top-r free ``z``); a rounding within 10% of the incumbent is also
swap-polished (each distinct set once, within the same time share).
"""

import numpy as np

from ...tolerances import TOL

__all__ = ["margin_of", "saturate_heuristic", "polish_set", "integral_parts"]


def margin_of(support_t, offset, metric, sel):
    cols = support_t[sel]
    agg = cols.sum(axis=0) if metric == "qinf" else cols.max(axis=0)
    return float((agg - offset).min())


def saturate_heuristic(problem, include, exclude, stop=None):
    """SATURATE on a sub-problem (the shared :func:`saturate_indices`), unpolished.

    `stop` is called between bisection steps; True ends SATURATE with its best set so far.
    """
    from ..saturate import saturate_indices

    sel = saturate_indices(problem, include=include, exclude=exclude, n_iter=10, stop=stop)
    return np.sort(np.asarray(sel, dtype=np.int64))


def polish_set(problem, sel, include=(), exclude=(), stop=None):
    """Swap local search from `sel` (the shared :func:`polish_indices`), never moving
    `include` out or `exclude` in.

    `stop` is called before each swap; True ends the polish with the set so far.
    """
    from ..polish import polish_indices

    out, _ = polish_indices(problem, sel, include=include, exclude=exclude, stop=stop)
    return np.sort(np.asarray(out, dtype=np.int64))


def integral_parts(good, free, bad, z):
    """The candidates GOOD or at 1 in the LP, and those BAD or at 0 (the heuristics' sub-problem)."""
    include = np.flatnonzero(good | (free & (z >= 1.0 - TOL.integrality)))
    exclude = np.flatnonzero(bad | (free & (z <= TOL.integrality)))
    return include, exclude
