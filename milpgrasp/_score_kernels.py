"""Compiled exact Q1 of many small polytopes (numba, ``cache=True``, parallel over grasps).

Q1 of a grasp whose wrench sets are polytopes is the distance from the disturbance centre to
the boundary of ``K = conv(points)`` (the points already measured from the centre, the origin's
image among them), i.e. the smallest facet offset, when the centre is interior; otherwise 0.

The facets are found as the vertices of the polar ``K* = {y : x . y <= 1 for every point x}``
(a facet ``{x : y . x = 1}`` of ``K`` has offset ``1 / |y|``), enumerated by the double
description method (Motzkin et al.; Fukuda and Prodon, *Double description method revisited*,
1996) on the homogenised cone ``{(y, t) : x . y - t <= 0, t >= 0}`` in ``R^(dim+1)``:
its extreme rays with ``t > 0`` are the vertices of ``K*``; a ray with ``t = 0`` is a direction
``y`` with ``x . y <= 0`` for every point, so the centre is not interior (not force closure)
and ``y`` is a separating direction. Constraints are added one at a time; the rays that a new
constraint cuts off are combined with the rays it keeps when the pair is adjacent, by the
combinatorial test (no third ray is tight on every constraint both are tight on), which is
exact in degenerate configurations (the coplanar edge wrenches of one pyramid). The sets of
tight constraints are bit masks, so the test is a few word operations.
"""

import numpy as np
from numba import prange

from ._jit import njit

#: Relative threshold (to the largest point norm) below which a constraint value counts as tight.
TIGHT = 1e-10
#: Relative residual below which a point is in the span of those picked for the first basis.
DEPENDENT = 1e-10


@njit(cache=True, inline="always")
def _popcount(x):
    x = x - ((x >> np.uint64(1)) & np.uint64(0x5555555555555555))
    x = (x & np.uint64(0x3333333333333333)) + ((x >> np.uint64(2)) & np.uint64(0x3333333333333333))
    x = (x + (x >> np.uint64(4))) & np.uint64(0x0F0F0F0F0F0F0F0F)
    return (x * np.uint64(0x0101010101010101)) >> np.uint64(56)


@njit(cache=True)
def _initial_basis(x, dep):
    """Indices of ``dim`` linearly independent points (largest residual first), or -1 when flat."""
    n, d = x.shape
    q = np.zeros((d, d))
    picked = np.full(d, -1, np.int64)
    used = np.zeros(n, np.bool_)
    for b in range(d):
        best = -1
        best_norm = -1.0
        for j in range(n):
            if used[j]:
                continue
            r = x[j].copy()
            for c in range(b):
                r -= (r @ q[c]) * q[c]
            nr = np.sqrt(r @ r)
            if nr > best_norm:
                best_norm = nr
                best = j
        if best < 0 or best_norm <= dep:
            picked[0] = -1
            return picked
        r = x[best].copy()
        for c in range(b):
            r -= (r @ q[c]) * q[c]
        q[b] = r / np.sqrt(r @ r)
        used[best] = True
        picked[b] = best
    return picked


@njit(cache=True)
def _bit(c):
    return np.uint64(1) << np.uint64(c % 64)


@njit(cache=True)
def polar_q1(x, out_dir):
    """Q1 of ``conv(x)`` about the origin: ``(value, status)``, the worst direction in `out_dir`.

    ``x`` (n, dim) with ``n < 128``. ``status`` 1: the origin is interior, ``value`` the smallest
    facet offset, `out_dir` its unit normal; 0: not interior (``value`` 0), `out_dir` a unit ``y``
    with ``x . y <= 0`` for every point (a normal of the span when the points are flat).
    """
    n, d = x.shape
    D = d + 1
    scale = 0.0
    for j in range(n):
        s = 0.0
        for t in range(d):
            s += x[j, t] * x[j, t]
        s = np.sqrt(s)
        if s > scale:
            scale = s
    if scale == 0.0:
        out_dir[:] = 0.0
        out_dir[0] = 1.0
        return 0.0, 0
    xs = x / scale  # unit scale: the tolerances are relative
    basis = _initial_basis(xs, DEPENDENT)
    if basis[0] < 0:
        # flat: a unit normal of the span (smallest right singular vector) separates
        u, sv, vt = np.linalg.svd(xs)
        for t in range(d):
            out_dir[t] = vt[d - 1, t]
        return 0.0, 0
    m = n + 1  # constraints: the points, then t >= 0 (index n)
    a = np.empty((m, D))
    for j in range(n):
        for t in range(d):
            a[j, t] = xs[j, t]
        a[j, d] = -1.0
    a[n, :d] = 0.0
    a[n, d] = -1.0
    # the simplicial starting cone: basis rows (d points and t >= 0); rays = columns of -B^-1
    rows = np.empty(D, np.int64)
    rows[:d] = basis
    rows[d] = n
    bmat = np.empty((D, D))
    for i in range(D):
        bmat[i] = a[rows[i]]
    inv = np.linalg.inv(bmat)
    cap = 256
    rays = np.empty((cap, D))
    lo = np.zeros(cap, np.uint64)  # tight constraints 0..63
    hi = np.zeros(cap, np.uint64)  # tight constraints 64..127
    nr = D
    for i in range(D):
        big = 0.0
        for c in range(D):
            rays[i, c] = -inv[c, i]
            big = max(big, abs(rays[i, c]))
        for c in range(D):
            rays[i, c] /= big
        for t in range(D):
            if t != i:
                r = rows[t]
                if r < 64:
                    lo[i] |= _bit(r)
                else:
                    hi[i] |= _bit(r)
    in_basis = np.zeros(m, np.bool_)
    for i in range(D):
        in_basis[rows[i]] = True
    vals = np.empty(cap)
    pos = np.empty(cap, np.int64)
    neg = np.empty(cap, np.int64)
    new_rays = np.empty((cap, D))
    new_lo = np.zeros(cap, np.uint64)
    new_hi = np.zeros(cap, np.uint64)
    need = np.uint64(D - 2)
    wide = m > 64
    for c in range(m):
        if in_basis[c]:
            continue
        if vals.shape[0] < rays.shape[0]:
            vals = np.empty(rays.shape[0])
            pos = np.empty(rays.shape[0], np.int64)
            neg = np.empty(rays.shape[0], np.int64)
        n_pos = 0
        n_neg = 0
        for i in range(nr):
            v = 0.0
            for t in range(D):
                v += a[c, t] * rays[i, t]
            if abs(v) <= TIGHT:
                v = 0.0
            vals[i] = v
            if v > 0.0:
                pos[n_pos] = i
                n_pos += 1
            elif v < 0.0:
                neg[n_neg] = i
                n_neg += 1
        blo = _bit(c) if c < 64 else np.uint64(0)
        bhi = _bit(c) if c >= 64 else np.uint64(0)
        if n_pos == 0:
            for i in range(nr):
                if vals[i] == 0.0:
                    lo[i] |= blo
                    hi[i] |= bhi
            continue
        if new_rays.shape[0] < rays.shape[0]:
            new_rays = np.empty((rays.shape[0], D))
            new_lo = np.zeros(rays.shape[0], np.uint64)
            new_hi = np.zeros(rays.shape[0], np.uint64)
        k = 0
        for i in range(nr):  # the rays the constraint keeps
            if vals[i] <= 0.0:
                for t in range(D):
                    new_rays[k, t] = rays[i, t]
                new_lo[k] = lo[i]
                new_hi[k] = hi[i]
                if vals[i] == 0.0:
                    new_lo[k] |= blo
                    new_hi[k] |= bhi
                k += 1
        for ip in range(n_pos):
            p = pos[ip]
            plo = lo[p]
            phi = hi[p]
            for iq in range(n_neg):
                q = neg[iq]
                clo = plo & lo[q]
                if wide:
                    chi = phi & hi[q]
                    if _popcount(clo) + _popcount(chi) < need:
                        continue
                else:
                    chi = np.uint64(0)
                    if _popcount(clo) < need:
                        continue
                adjacent = True
                for r in range(nr):
                    if (lo[r] & clo) == clo:
                        if (not wide or (hi[r] & chi) == chi) and r != p and r != q:
                            adjacent = False
                            break
                if not adjacent:
                    continue
                if k >= new_rays.shape[0]:
                    grown = np.empty((2 * new_rays.shape[0], D))
                    grown[:k] = new_rays[:k]
                    new_rays = grown
                    glo = np.zeros(grown.shape[0], np.uint64)
                    glo[:k] = new_lo[:k]
                    new_lo = glo
                    ghi = np.zeros(grown.shape[0], np.uint64)
                    ghi[:k] = new_hi[:k]
                    new_hi = ghi
                vp = vals[p]
                vq = -vals[q]
                big = 0.0
                for t in range(D):
                    z = vp * rays[q, t] + vq * rays[p, t]
                    new_rays[k, t] = z
                    big = max(big, abs(z))
                for t in range(D):
                    new_rays[k, t] /= big
                new_lo[k] = clo | blo
                new_hi[k] = chi | bhi
                k += 1
        rays, new_rays = new_rays, rays
        lo, new_lo = new_lo, lo
        hi, new_hi = new_hi, hi
        nr = k
    # vertices (t > 0) give facets; a ray with t = 0 separates
    best = np.inf
    for i in range(nr):
        yn = 0.0
        for t in range(d):
            yn += rays[i, t] * rays[i, t]
        yn = np.sqrt(yn)
        tt = rays[i, d]
        if tt <= TIGHT * max(yn, 1.0):
            for t in range(d):
                out_dir[t] = rays[i, t] / yn
            return 0.0, 0
        v = tt / yn
        if v < best:
            best = v
            for t in range(d):
                out_dir[t] = rays[i, t] / yn
    return best * scale, 1


@njit(cache=True, parallel=True)
def batch_q1(points, values, status, dirs):
    """:func:`polar_q1` of every grasp, ``points`` (M, n, dim), over the cores."""
    for g in prange(points.shape[0]):
        v, s = polar_q1(points[g], dirs[g])
        values[g] = v
        status[g] = s


@njit(cache=True)
def _solve_small(a, b, n, tiny):
    """Solve ``a[:n, :n] x = b[:n]`` in place (x into `b`) by Gaussian elimination with partial
    pivoting; False when a pivot is below `tiny` (then `a` and `b` are spoilt)."""
    for col in range(n):
        piv = col
        for row in range(col + 1, n):
            if abs(a[row, col]) > abs(a[piv, col]):
                piv = row
        if abs(a[piv, col]) <= tiny:
            return False
        if piv != col:
            for t in range(n):
                tmp = a[col, t]
                a[col, t] = a[piv, t]
                a[piv, t] = tmp
            tmp = b[col]
            b[col] = b[piv]
            b[piv] = tmp
        for row in range(col + 1, n):
            f = a[row, col] / a[col, col]
            for t in range(col, n):
                a[row, t] -= f * a[col, t]
            b[row] -= f * b[col]
    for row in range(n - 1, -1, -1):
        acc = b[row]
        for t in range(row + 1, n):
            acc -= a[row, t] * b[t]
        b[row] = acc / a[row, row]
    return True


@njit(cache=True)
def min_norm_point(p, out_x):
    """Wolfe's algorithm (1976): the point of ``conv(p)`` nearest the origin, into `out_x`; its norm.

    ``p`` (n, dim). Exact up to rounding: it stops when no point improves the current one by
    more than ``TIGHT`` (relative to the largest squared point norm), or when the current point
    is within ``TIGHT`` of the origin (the origin in the hull).
    """
    n, d = p.shape
    scale = 0.0
    for j in range(n):
        s = 0.0
        for t in range(d):
            s += p[j, t] * p[j, t]
        if s > scale:
            scale = s
    if scale == 0.0:
        out_x[:] = 0.0
        return 0.0
    eps = TIGHT * scale
    cap = d + 2
    gram = np.empty((cap, cap))
    rhs = np.empty(cap)
    active = np.empty(cap, np.int64)
    w = np.zeros(cap)
    v = np.zeros(cap)
    best = 0
    bn = np.inf
    for j in range(n):
        s = 0.0
        for t in range(d):
            s += p[j, t] * p[j, t]
        if s < bn:
            bn = s
            best = j
    active[0] = best
    w[0] = 1.0
    na = 1
    x = p[best].copy()
    for _major in range(50 * (n + d)):
        xx = 0.0
        for t in range(d):
            xx += x[t] * x[t]
        if xx <= eps * TIGHT:
            break
        j = 0
        low = np.inf
        for i in range(n):
            s = 0.0
            for t in range(d):
                s += p[i, t] * x[t]
            if s < low:
                low = s
                j = i
        if xx - low <= eps:
            break
        present = False
        for a in range(na):
            if active[a] == j:
                present = True
        if present or na >= cap:
            break
        active[na] = j
        w[na] = 0.0
        na += 1
        for _minor in range(cap + 1):
            # the projection of the origin on the affine hull of the active points, by least
            # squares on the differences (unique as a point even when they are dependent)
            p0 = active[0]
            if na == 1:
                v[0] = 1.0
            else:
                r = na - 1
                # normal equations of the differences, G c = -Q^T p0, by Gaussian elimination
                # (partial pivoting); a (nearly) singular G falls back to least squares
                for a1 in range(r):
                    for b1 in range(r):
                        acc = 0.0
                        for t in range(d):
                            acc += (p[active[a1 + 1], t] - p[p0, t]) * (p[active[b1 + 1], t] - p[p0, t])
                        gram[a1, b1] = acc
                    acc = 0.0
                    for t in range(d):
                        acc -= (p[active[a1 + 1], t] - p[p0, t]) * p[p0, t]
                    rhs[a1] = acc
                ok = _solve_small(gram, rhs, r, 1e-12 * scale)
                if ok:
                    total = 0.0
                    for c in range(1, na):
                        v[c] = rhs[c - 1]
                        total += rhs[c - 1]
                    v[0] = 1.0 - total
                else:
                    q = np.empty((d, na - 1))
                    for c in range(1, na):
                        for t in range(d):
                            q[t, c - 1] = p[active[c], t] - p[p0, t]
                    coef = np.linalg.lstsq(q, -p[p0].copy())[0]
                    total = 0.0
                    for c in range(1, na):
                        v[c] = coef[c - 1]
                        total += coef[c - 1]
                    v[0] = 1.0 - total
            if np.min(v[:na]) > 1e-14:
                for a in range(na):
                    w[a] = v[a]
                break
            theta = 1.0
            for a in range(na):
                if v[a] <= 1e-14 and w[a] - v[a] > 0.0:
                    th = w[a] / (w[a] - v[a])
                    if th < theta:
                        theta = th
            for a in range(na):
                w[a] = w[a] + theta * (v[a] - w[a])
            keep = 0
            for a in range(na):
                if w[a] > 1e-14:
                    active[keep] = active[a]
                    w[keep] = w[a]
                    keep += 1
            na = keep
            total = 0.0
            for a in range(na):
                total += w[a]
            for a in range(na):
                w[a] /= total
        x[:] = 0.0
        for a in range(na):
            for t in range(d):
                x[t] += w[a] * p[active[a], t]
    for t in range(d):
        out_x[t] = x[t]
    return np.sqrt(max(0.0, x @ x))


@njit(cache=True, parallel=True)
def batch_min_norm(points, dist, nearest):
    """:func:`min_norm_point` of every grasp, ``points`` (M, n, dim), over the cores."""
    for g in prange(points.shape[0]):
        dist[g] = min_norm_point(points[g], nearest[g])
