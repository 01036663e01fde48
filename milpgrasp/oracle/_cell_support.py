"""Compiled support of the cell search of :mod:`._cell_kernels`: the contacts' supporting points, the
floor of a point over a cell, and the corner ascent of the cheap bound.

:func:`corner_ascent` raises the cheap bound of a cell (:func:`._cell_kernels._bound`) by a few steps of a
Frank-Wolfe ascent on ``min_j x . c_j`` (`c_j` the cell's unit corner rays) over the points ``x`` of
``K - x_c``: from the pooled supporting point at the cell's centre, each step takes the supporting point
``s`` at the corner where ``x`` is lowest and moves to the best point of the segment ``[x, s]`` (an exact
line search on a concave piecewise-linear function). Every point it visits is a convex combination of points
of ``K - x_c`` (each contact's supporting point, or the origin where its support is not positive), so its
floor over the cell (:func:`_floor`) is a certified bound whatever the steps do. Where the centre's point is
tilted away from the cell's weakest corner (wide cells, far from the minimum), a few steps find most of
what the cell's LP would, at the price of a few cheap cells.

These kernels compile into the cache of :mod:`._cell_kernels` (:data:`JIT_HOME`), as
:mod:`._cell_lp_kernels` does.
"""

import numpy as np

from .._jit import njit

#: The kernel module whose compile cache holds these kernels (read by :func:`milpgrasp._jit.njit`).
JIT_HOME = "milpgrasp.oracle._cell_kernels"
#: Steps of the corner ascent per cell the centre's point leaves open.
ASCENT_STEPS = 3


@njit(cache=True)
def _floor(point, ucorn, cos_max, acc):
    """``min point . y`` over the unit directions of a cell, from below (:func:`.bounds._floor_over_cell`);
    `ucorn` (dim, c) the unit corner rays by coordinate (the corners inner: the loops vectorise),
    `acc` (c,) scratch."""
    dim, nc = ucorn.shape
    p0 = point[0]
    for j in range(nc):
        acc[j] = p0 * ucorn[0, j]
    for d in range(1, dim):
        pd = point[d]
        for j in range(nc):
            acc[j] += pd * ucorn[d, j]
    m = acc[0]
    for j in range(1, nc):
        m = min(m, acc[j])
    if m >= 0.0:
        return m
    if cos_max > 0.0:
        return m / max(cos_max, 1e-300)
    return -np.inf


@njit(cache=True)
def _contacts(cone, axs, tb, verts, centre, g, val, proj):
    """The contacts' supporting points `g` (k, dim) at `centre` (0 where the support is not
    positive) and their values ``val`` before the positive part (written in place)."""
    dim = centre.shape[0]
    if cone:
        k, _, q = tb.shape
        for i in range(k):
            s2 = 0.0
            a = 0.0
            for d in range(dim):
                a += axs[i, d] * centre[d]
            for t in range(q):
                p = 0.0
                for d in range(dim):
                    p += tb[i, d, t] * centre[d]
                proj[t] = p
                s2 += p * p
            nrm = np.sqrt(s2)
            val[i] = a + nrm
            scale = 1.0 / nrm if nrm > 0.0 else 1.0
            for d in range(dim):
                x = axs[i, d]
                for t in range(q):
                    x += tb[i, d, t] * proj[t] * scale
                g[i, d] = x
    else:
        k, nv, _ = verts.shape
        for i in range(k):
            top = 0
            best = -np.inf
            for v in range(nv):
                s = 0.0
                for d in range(dim):
                    s += verts[i, v, d] * centre[d]
                if s > best:
                    best = s
                    top = v
            val[i] = best
            for d in range(dim):
                g[i, d] = verts[i, top, d]
    for i in range(g.shape[0]):
        if not val[i] > 0.0:
            for d in range(dim):
                g[i, d] = 0.0


@njit(cache=True)
def _phi_at(cone, axs, tb, verts, center, qinf, y, g, val, proj):
    """``phi`` (cones) or ``phi_poly`` at the unit direction `y` (the contacts of :func:`_contacts`)."""
    _contacts(cone, axs, tb, verts, y, g, val, proj)
    agg = 0.0
    for i in range(val.shape[0]):
        h = val[i] if val[i] > 0.0 else 0.0
        if qinf:
            agg += h
        elif h > agg:
            agg = h
    for d in range(y.shape[0]):
        agg -= center[d] * y[d]
    return agg


@njit(cache=True)
def _pooled_point(g, val, center, qinf, out):
    """The supporting point of ``K - x_c`` whose contacts' points are `g` (k, dim), their values `val` (k,): their
    sum (Q∞) or the top contact's (Q1), less `center` (written in `out`)."""
    k, dim = g.shape
    top = 0
    for i in range(1, k):
        if val[i] > val[top]:
            top = i
    for d in range(dim):
        if qinf:
            t = 0.0
            for i in range(k):
                t += g[i, d]
        else:
            t = g[top, d]
        out[d] = t - center[d]


@njit(cache=True)
def _line_max(a, s):
    """The ``t`` in ``[0, 1]`` that maximises ``f(t) = min_j (a_j + t s_j)`` (`a`, `s` (c,)), exactly.

    ``f`` is concave and piecewise linear: from ``t = 0`` the walk follows the lowest line (of the least
    slope among those tied) to where a line of a smaller slope crosses it, until the lowest line's slope is
    not positive (there ``f`` stops rising) or ``t = 1``. The slopes fall at every step, so it ends within
    ``c`` steps (one or two on a cell: a few hundred operations, where bisection to 1e-6 took 20 passes).
    """
    nc = a.shape[0]
    cur = 0
    for j in range(1, nc):
        if a[j] < a[cur] or (a[j] == a[cur] and s[j] < s[cur]):
            cur = j
    t = 0.0
    for _ in range(nc):
        if not s[cur] > 0.0:
            return t
        nxt = -1
        tn = 1.0
        for j in range(nc):
            if s[j] < s[cur]:
                tj = (a[j] - a[cur]) / (s[cur] - s[j])
                if tj < tn or (tj == tn and nxt >= 0 and s[j] < s[nxt]):
                    tn = tj
                    nxt = j
        if nxt < 0:
            return 1.0
        if tn > t:
            t = tn
        cur = nxt
    return t


@njit(cache=True)
def corner_ascent(cone, axs, tb, verts, center, qinf, x, ucorn, cos_max, acc, asc, va, proj, stop):
    """The floor over the cell (unit corner rays `ucorn` (dim, c), least cosine `cos_max`) of the best point
    the corner ascent (module docstring) finds from the point `x` (dim,) of ``K - x_c``, or as soon as one
    reaches `stop`. Scratch: `acc` (c,), `asc` (k + 3, dim), `va` (k + c,), `proj` (q,)."""
    dim, nc = ucorn.shape
    k = asc.shape[0] - 3
    sc = va[k:k + nc]
    va = va[:k]
    g = asc[:k]
    xa = asc[k]
    yv = asc[k + 1]
    s = asc[k + 2]
    for d in range(dim):
        xa[d] = x[d]
    best = _floor(xa, ucorn, cos_max, acc)
    for _ in range(ASCENT_STEPS):
        if best >= stop:
            break
        jmin = 0
        for j in range(1, nc):
            if acc[j] < acc[jmin]:
                jmin = j
        for d in range(dim):
            yv[d] = ucorn[d, jmin]
        _contacts(cone, axs, tb, verts, yv, g, va, proj)
        _pooled_point(g, va, center, qinf, s)
        for j in range(nc):
            t = 0.0
            for d in range(dim):
                t += s[d] * ucorn[d, j]
            sc[j] = t - acc[j]
        t = _line_max(acc, sc)
        if t <= 0.0:
            break
        for d in range(dim):
            xa[d] += t * (s[d] - xa[d])
        b = _floor(xa, ucorn, cos_max, acc)
        if b > best:
            best = b
    return best
