"""Compiled facet enumeration for Q∞ of polytopes (numba, ``cache=True``).

:func:`facet_scan` visits the same normals as :func:`milpgrasp.metrics._zonotope_normals` (every
unit normal of ``dim - 1`` independent edge directions, both signs) and keeps the lowest
values of ``phi_poly`` there. It enumerates the ``(dim-2)``-subsets of edges (the *prefix*)
depth first with an incrementally orthonormalised basis of their span; the normals of the
prefix's extensions by one more edge all lie in the 2-D orthogonal complement ``U`` of that
span, so every vertex and the centre are projected onto ``U`` once per prefix and each
extension costs two multiplications per vertex instead of ``dim``:
for an extension edge ``e`` with ``z = U^T e``, the normal is ``U perp(z) / |z|``.

A subset whose edges are dependent (a residual below ``DEPENDENT`` times the edge's norm) has
no normal of its own and is skipped: every facet is orthogonal to an independent subset of
its edges, which is visited. Any direction's value bounds the minimum from above, so the
kept values are exact ``phi_poly`` values (recomputed by the caller in numpy).
"""

import numpy as np
from .._jit import njit

#: Relative residual below which an edge counts as dependent on the prefix before it.
DEPENDENT = 1e-12


@njit(cache=True, fastmath={"reassoc", "nsz", "nnan", "ninf"})
def _positive_sum(px, py, n0, n1, k):
    """``sum_i max(0, n0 px[i] + n1 py[i])`` (the sum vectorised, in any order)."""
    s = 0.0
    for i in range(k):
        p = n0 * px[i] + n1 * py[i]
        s += max(p, 0.0)
    return s


@njit(cache=True)
def _insert(value, sign, u, n2, keep_vals, keep_dirs):
    """Put ``(value, sign * U n2)`` in place of the largest kept value (the caller checked it is lower)."""
    worst = 0
    for t in range(1, keep_vals.shape[0]):
        if keep_vals[t] > keep_vals[worst]:
            worst = t
    keep_vals[worst] = value
    for d in range(u.shape[0]):
        keep_dirs[worst, d] = sign * (n2[0] * u[d, 0] + n2[1] * u[d, 1])
    m = keep_vals[0]
    for t in range(1, keep_vals.shape[0]):
        if keep_vals[t] > m:
            m = keep_vals[t]
    return m


@njit(cache=True)
def _edge_normal(edges, j, u, dim, norm):
    """The unit normal, in the plane of ``u``'s two columns, to edge `j`'s projection there:
    ``(n0, n1, True)``, or ``(0, 0, False)`` when the edge is (nearly) orthogonal to the plane."""
    z0 = 0.0
    z1 = 0.0
    for d in range(dim):
        z0 += edges[j, d] * u[d, 0]
        z1 += edges[j, d] * u[d, 1]
    s = np.sqrt(z0 * z0 + z1 * z1)
    if s <= DEPENDENT * norm:
        return 0.0, 0.0, False
    return -z1 / s, z0 / s, True


@njit(cache=True)
def _keep_both(pos_value, neg_value, threshold, limit, u, n2, keep_vals, keep_dirs, n_kept, lowest):
    """Keep the normal ``n2`` (in the plane ``u``) and its opposite when their values are
    below the threshold: ``(threshold, n_kept, lowest)`` updated."""
    if pos_value < threshold:
        threshold = min(_insert(pos_value, 1.0, u, n2, keep_vals, keep_dirs), limit)
        n_kept += 1
        lowest = min(lowest, pos_value)
    if neg_value < threshold:
        threshold = min(_insert(neg_value, -1.0, u, n2, keep_vals, keep_dirs), limit)
        n_kept += 1
        lowest = min(lowest, neg_value)
    return threshold, n_kept, lowest


@njit(cache=True)
def _reflect(b, level, a, dim):
    """Rows ``level..`` of ``b`` (an orthonormal basis) times the Householder reflection that maps the
    coefficients `a` of a new edge on them to a multiple of the first: row `level` then spans the
    edge's new direction and rows ``level + 1..`` the rest (the new complement)."""
    m = dim - level
    s = 0.0
    for t in range(m):
        s += a[t] * a[t]
    s = np.sqrt(s)
    alpha = -s if a[0] >= 0.0 else s
    a[0] -= alpha  # v = a - alpha e1; H = I - 2 v v^T / v.v
    vv = 0.0
    for t in range(m):
        vv += a[t] * a[t]
    if vv == 0.0:
        return
    for d in range(dim):
        dot = 0.0
        for t in range(m):
            dot += a[t] * b[level + t, d]
        f = 2.0 * dot / vv
        for t in range(m):
            b[level + t, d] -= f * a[t]


@njit(cache=True)
def facet_scan(edges, verts, center, keep_vals, keep_dirs, limit, stop_below, want):
    """``phi_poly`` (Q∞) at +-every normal of ``dim - 1`` independent edges; keeps the lowest.

    Only values below `limit` (and below the largest kept value) are kept; a facet is
    abandoned as soon as its partial sums show both of its values are at least that (the
    summands are nonnegative). The scan stops early once `want` values have been kept and
    the lowest is at most `stop_below` (``-inf``: never).

    Parameters
    ----------
    edges : (n_edges, dim) float64
        Edge directions of the summands (the generators for frictionless contacts).
    verts : (k, g, dim) float64
        ``W_i = conv(0, verts[i])``.
    center : (dim,) float64
    keep_vals : (m,) float64
        In/out: the lowest values found (``inf`` in unused slots); values at or above its
        largest entry on entry are not kept.
    keep_dirs : (m, dim) float64
        Out: their unit directions.
    limit, stop_below : float
    want : int

    Returns
    -------
    n_normals : int
        Normals visited (both signs counted, as :func:`._facets` counts them).
    complete : bool
        False when the scan stopped early (then the kept values only bound the minimum from
        above); True when every normal was visited (then every value not kept is at least
        the final largest kept value, or `limit`).
    """
    n_edges, dim = edges.shape
    k, g, _ = verts.shape
    r = dim - 2
    if n_edges < dim - 1 or dim < 2:
        return 0, True
    norms = np.empty(n_edges)
    for j in range(n_edges):
        s = 0.0
        for d in range(dim):
            s += edges[j, d] * edges[j, d]
        norms[j] = np.sqrt(s)
    # bases[l]: an orthonormal basis of R^dim whose first l rows span the prefix idx[:l]
    bases = np.zeros((r + 1, dim, dim))
    for d in range(dim):
        bases[0, d, d] = 1.0
    idx = np.zeros(r + 1, dtype=np.int64)
    u = np.zeros((dim, 2))
    pv = np.empty((k, g, 2))
    a = np.empty(dim)
    n2 = np.empty(2)
    ext0 = np.empty(n_edges)
    ext1 = np.empty(n_edges)
    ext_pos = np.empty(n_edges)
    px = np.empty(k)
    py = np.empty(k)
    vt = np.empty((dim, k))  # the vertices of frictionless sets, dimension-major
    if g == 1:
        for i in range(k):
            for d in range(dim):
                vt[d, i] = verts[i, 0, d]
    threshold = keep_vals[0]
    for t in range(1, keep_vals.shape[0]):
        if keep_vals[t] > threshold:
            threshold = keep_vals[t]
    threshold = min(threshold, limit)
    n_normals = 0
    n_kept = 0
    lowest = np.inf
    # depth-first over increasing index tuples idx[0] < ... < idx[r-1]; `level` entries are fixed
    level = 0
    idx[0] = -1
    while True:
        if level < r:
            idx[level] += 1
            if idx[level] > n_edges - (r - level) - 1:  # room for the rest of the prefix and one extension
                if level == 0:
                    break
                level -= 1
                continue
            j = idx[level]
            m = dim - level
            s = 0.0
            for t in range(m):
                dot = 0.0
                for d in range(dim):
                    dot += bases[level, level + t, d] * edges[j, d]
                a[t] = dot
                s += dot * dot
            if np.sqrt(s) <= DEPENDENT * norms[j]:
                continue  # dependent on the prefix: no subset through it has a normal
            for t in range(level, dim):
                for d in range(dim):
                    bases[level + 1, t, d] = bases[level, t, d]
            for t in range(level):
                for d in range(dim):
                    bases[level + 1, t, d] = bases[level, t, d]
            _reflect(bases[level + 1], level, a, dim)
            level += 1
            if level < r:
                idx[level] = idx[level - 1]
                continue
        # a full prefix: its complement U (2-D), the vertices and the centre projected onto it
        for d in range(dim):
            u[d, 0] = bases[r, r, d]
            u[d, 1] = bases[r, r + 1, d]
        t0 = 0.0
        t1 = 0.0
        if g == 1:
            # dimension by dimension over the vertices (vectorised)
            for i in range(k):
                px[i] = 0.0
                py[i] = 0.0
            for d in range(dim):
                w0 = u[d, 0]
                w1 = u[d, 1]
                for i in range(k):
                    px[i] += vt[d, i] * w0
                    py[i] += vt[d, i] * w1
            for i in range(k):
                t0 += px[i]
                t1 += py[i]
        for i in range(k if g > 1 else 0):
            for v in range(g):
                a0 = 0.0
                a1 = 0.0
                for d in range(dim):
                    a0 += verts[i, v, d] * u[d, 0]
                    a1 += verts[i, v, d] * u[d, 1]
                pv[i, v, 0] = a0
                pv[i, v, 1] = a1
                t0 += a0
                t1 += a1
        c0 = 0.0
        c1 = 0.0
        for d in range(dim):
            c0 += center[d] * u[d, 0]
            c1 += center[d] * u[d, 1]
        first = idx[r - 1] + 1 if r > 0 else 0
        if g == 1:
            # frictionless: each extension's positive part in one vectorised sum (the same
            # values as the loop below up to rounding; the caller recomputes those it keeps)
            nj = 0
            for j in range(first, n_edges):
                e0, e1, independent = _edge_normal(edges, j, u, dim, norms[j])
                if not independent:
                    continue
                ext0[nj] = e0
                ext1[nj] = e1
                ext_pos[nj] = 0.0
                nj += 1
            for t in range(nj):
                ext_pos[t] = _positive_sum(px, py, ext0[t], ext1[t], k)
            for t in range(nj):
                n2[0] = ext0[t]
                n2[1] = ext1[t]
                nc = n2[0] * c0 + n2[1] * c1
                n_normals += 2
                total = n2[0] * t0 + n2[1] * t1
                pos = ext_pos[t]
                if pos >= threshold + max(nc, total - nc):
                    continue  # both values at least the threshold
                threshold, n_kept, lowest = _keep_both(pos - nc, pos - total + nc, threshold, limit, u, n2, keep_vals,
                                                       keep_dirs, n_kept, lowest)
                if n_kept >= want and lowest <= stop_below:
                    return n_normals, False
            if r == 0:
                break
            level = r - 1
            continue
        for j in range(first, n_edges):
            e0, e1, independent = _edge_normal(edges, j, u, dim, norms[j])
            if not independent:
                continue
            n2[0] = e0
            n2[1] = e1
            pos = 0.0
            neg = 0.0
            nc = n2[0] * c0 + n2[1] * c1
            n_normals += 2
            # pyramids (frictionless sets took the branch above)
            for i in range(k):
                hi = 0.0
                lo = 0.0
                for v in range(g):
                    p = n2[0] * pv[i, v, 0] + n2[1] * pv[i, v, 1]
                    if p > hi:
                        hi = p
                    if p < lo:
                        lo = p
                pos += hi
                neg -= lo
                if pos - nc >= threshold and neg + nc >= threshold:
                    break
            threshold, n_kept, lowest = _keep_both(pos - nc, neg + nc, threshold, limit, u, n2, keep_vals, keep_dirs,
                                                   n_kept, lowest)
            if n_kept >= want and lowest <= stop_below:
                return n_normals, False
        if r == 0:
            break
        level = r - 1
    return n_normals, True
