"""Lagrangian bounds of a node and of its children, from one set of row weights.

For rows ``t <= a_r . z - b_r`` and any ``lam >= 0`` with ``sum lam = 1``,

    max over the node's k-sets S of  min_r (a_r(S) - b_r)
        <=  sum_{i in GOOD} g_i + (sum of the r largest g_i over the free candidates) - lam . b,

with ``g = lam^T A``. The node's LP duals give the lam that makes this equal to the LP
bound; the same lam bounds every child before its LP is solved and drives the variable
fixing. Because the bound is recomputed from lam and the table, an inexact LP or an
incomplete set of generated rows can weaken it but never make it invalid.
"""

import heapq

import numpy as np

__all__ = ["lagrangian_bound", "child_bounds", "forced_bounds"]

#: up to this many children, :func:`child_bounds` works on an (m, m) array instead of a heap
_VECTOR_CHILDREN = 256


def _top_sum(values, r):
    if r <= 0:
        return 0.0
    if r >= values.size:
        return float(values.sum())
    return float(np.partition(values, values.size - r)[values.size - r :].sum())


def lagrangian_bound(g, lam_b, good, free, r):
    """The Lagrangian bound of a node from row weights ``lam``.

    Parameters
    ----------
    g : (n_candidates,) float
        ``lam^T A``, the weighted column sums of the rows ``t <= A z - b``.
    lam_b : float
        ``lam . b``.
    good : (n_candidates,) bool
        Candidates forced in.
    free : (n_candidates,) bool
        Candidates neither forced in nor out.
    r : int
        Number of free candidates still to choose, ``k - |GOOD|``.

    Returns
    -------
    float
        An upper bound on ``min_r (A z - b)_r`` over every 0/1 ``z`` with ``z = 1`` on
        GOOD, ``z = 0`` off GOOD and free, and ``r`` ones among the free candidates.

    Notes
    -----
    Proof. For such a ``z`` and any ``lam >= 0`` with ``sum lam = 1``, a minimum is at
    most a weighted mean: ``min_r (A z - b)_r <= lam^T (A z - b) = g . z - lam . b``,
    and ``g . z = sum_{GOOD} g_i + sum_{chosen free} g_i`` is at most the GOOD part plus
    the ``r`` largest free ``g_i``. By LP duality the smallest such bound over ``lam`` is
    the LP relaxation (the cardinality polytope is integral), attained at the LP's row
    duals; the bound holds for every ``lam``, in particular for the parent's duals at a
    child, and for duals of a restricted row set (zero weight on the others).
    """
    if r < 0 or r > int(free.sum()):
        return -np.inf
    return float(g[good].sum()) + _top_sum(g[free], r) - lam_b


def child_bounds(g, lam_b, good_sum, maybe, r):
    """Lagrangian bounds of Algorithm 3's children, before any of their LPs is solved.

    Parameters
    ----------
    g : (n_candidates,) float
        ``lam^T A`` for the parent's row duals ``lam``.
    lam_b : float
        ``lam . b``.
    good_sum : float
        ``sum_{i in GOOD} g_i``.
    maybe : (m,) int
        The parent's free candidates in branching order; child ``i`` forces
        ``maybe[i]`` in and ``maybe[:i]`` out.
    r : int
        Candidates still to choose at the parent (``>= 1``).

    Returns
    -------
    (m,) float
        ``good_sum + g[maybe[i]] + top_{r-1}(g[maybe[i+1:]]) - lam_b`` for every child
        (the bound of :func:`lagrangian_bound` at the child), ``-inf`` for children with
        fewer than ``r - 1`` free candidates left (they hold no k-set).
    """
    gm = g[maybe]
    m = gm.size
    need = r - 1
    if need <= 0:
        return gm + (good_sum - lam_b)
    if need >= m:
        return np.full(m, -np.inf)
    if m <= _VECTOR_CHILDREN:
        # row i holds gm[i+1:] and -inf before: its `need` largest sum to -inf exactly
        # when fewer than `need` candidates follow i
        suffix = np.where(np.arange(m)[None, :] > np.arange(m)[:, None], gm[None, :], -np.inf)
        top = np.partition(suffix, m - need, axis=1)[:, m - need :].sum(axis=1)
        return gm + top + (good_sum - lam_b)
    out = np.full(m, -np.inf)
    heap = []
    total = 0.0
    # walk from the end: `total` is the sum of the `need` largest of gm[i+1:]
    for i in range(m - 1, -1, -1):
        if len(heap) >= need:
            out[i] = gm[i] + total
        v = gm[i]
        if need > 0:
            if len(heap) < need:
                heapq.heappush(heap, v)
                total += v
            elif v > heap[0]:
                total += v - heapq.heapreplace(heap, v)
    return out + (good_sum - lam_b)


def forced_bounds(g, lam_b, good, free, r):
    """Lagrangian bounds of forcing each free candidate in, and out.

    Returns
    -------
    bound_in, bound_out : (n_candidates,) float
        For free ``i``: the bound of the node with ``i`` added to GOOD, and with ``i``
        added to BAD (``-inf`` when that region holds no k-set); ``nan`` elsewhere.
        A region whose bound is below the incumbent holds no better set, so the
        candidate can be fixed the other way (reduced-cost fixing in Lagrangian form).
    """
    n = g.size
    bound_in = np.full(n, np.nan)
    bound_out = np.full(n, np.nan)
    idx = np.flatnonzero(free)
    m = idx.size
    if m == 0:
        return bound_in, bound_out
    gf = g[idx]
    order = np.argsort(-gf, kind="stable")
    gs = gf[order]
    base = float(g[good].sum()) - lam_b
    top_r = float(gs[:r].sum()) if r > 0 else 0.0
    rank = np.empty(m, dtype=np.int64)
    rank[order] = np.arange(m)
    in_top = rank < r
    # forced in: i plus the r-1 best of the others
    if r >= 1:
        b_in = np.where(in_top, base + top_r, base + top_r - gs[r - 1] + gf)
    else:
        b_in = np.full(m, -np.inf)
    # forced out: the r best of the others
    if m > r:
        b_out = np.where(in_top, base + top_r - gf + gs[r] if r < m else -np.inf, base + top_r)
    else:
        b_out = np.full(m, -np.inf)
    bound_in[idx] = b_in
    bound_out[idx] = b_out
    return bound_in, bound_out

