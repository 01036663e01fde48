"""Compiled cell LPs of the pyramids (polytope contacts) in the cell search of :mod:`._cell_kernels`.

:func:`cell_lp_bound` bounds ``min phi_poly(y) / |y|`` over one cell by the dual of the cell's LP,
solved by a dense simplex (:func:`_pivot`) and certified from its dual point wherever the simplex
stops; :func:`_closable` says whether a cell has few enough active edges for its exact closing by
enumeration instead (:meth:`.cell_lp._CellLP.local_edges`). The cell search calls both, and
:class:`.cell_lp._CellLP` calls :func:`cell_lp_bound` from Python.

These kernels compile into the cache of :mod:`._cell_kernels` (:data:`JIT_HOME`): that module
imports them, so its cache key hashes this file, its ``READY`` mark lists these files too, and
one background warm compiles both (:mod:`milpgrasp._jit_cache`).
"""

import numpy as np

from .._jit import njit

#: The kernel module whose compile cache holds these kernels (read by :func:`milpgrasp._jit.njit`).
JIT_HOME = "milpgrasp.oracle._cell_kernels"


@njit(cache=True)
def _above(vals, w, v):
    """Whether column `w` of `vals` (corners, columns) is above column `v` at every corner."""
    for j in range(vals.shape[0]):
        if not vals[j, w] > vals[j, v]:
            return False
    return True


@njit(cache=True)
def _closable(cols, cdirs, limit):
    """Whether the vertices of `cols` (G, c, dim; the origin among them) that can be extreme somewhere
    in the cell have at most `limit` ``(dim-1)``-subsets of edges (:meth:`.cell_lp._CellLP.local_edges`)."""
    G, c, dim = cols.shape
    nc = cdirs.shape[0]
    vals = np.empty((nc, c))
    n_edges = 0
    for g in range(G):
        for j in range(nc):
            for v in range(c):
                s = 0.0
                for d in range(dim):
                    s += cdirs[j, d] * cols[g, v, d]
                vals[j, v] = s
        alive = 0
        for v in range(c):
            dead = False
            if c <= 12:
                for w in range(c):
                    if w != v and _above(vals, w, v):
                        dead = True
                        break
            else:
                for jt in range(nc):  # the column largest at corner jt
                    w = 0
                    for u in range(1, c):
                        if vals[jt, u] > vals[jt, w]:
                            w = u
                    if _above(vals, w, v):
                        dead = True
                        break
            if not dead:
                alive += 1
        n_edges += alive * (alive - 1) // 2
    # comb(n_edges, dim - 1) <= limit
    r = dim - 1
    if n_edges < r:
        return True
    total = 1.0
    for i in range(r):
        total = total * (n_edges - i) / (i + 1)
        if total > limit * 1e6:
            return False
    return total <= limit


@njit(cache=True)
def _pivot(tab, basis, row, col):
    """One simplex pivot of the dense tableau `tab` (objective last row) on ``(row, col)``."""
    m1, n1 = tab.shape
    inv = 1.0 / tab[row, col]
    for c in range(n1):
        tab[row, c] *= inv
    for r in range(m1):
        if r != row:
            f = tab[r, col]
            if f != 0.0:
                for c in range(n1):
                    tab[r, c] -= f * tab[row, c]
    basis[row] = col


@njit(cache=True)
def _flat_groups(verts):
    """The rows and group starts of the groups of `verts` (G, V, dim): every group `V` vertices."""
    G, V, dim = verts.shape
    starts = np.empty(G + 1, dtype=np.int64)
    for g in range(G + 1):
        starts[g] = g * V
    return np.ascontiguousarray(verts).reshape(G * V, dim), starts


@njit(cache=True)
def cell_lp_bound(verts, center, cdirs, norm, over, under, max_iter):
    """:func:`groups_lp_bound` of the groups of `verts` (G, V, dim): every group `V` vertices."""
    flat, starts = _flat_groups(verts)
    return groups_lp_bound(flat, starts, center, cdirs, norm, over, under, max_iter)


@njit(cache=True)
def unit_cell_lp_bound(verts, center, cdirs, over, under, max_iter):
    """:func:`unit_lp_bound` of the groups of `verts` (G, V, dim): every group `V` vertices."""
    return unit_cell_lp_bound_to(verts, center, cdirs, over, under, max_iter, np.inf)


@njit(cache=True)
def unit_cell_lp_bound_to(verts, center, cdirs, over, under, max_iter, stop):
    """:func:`unit_cell_lp_bound` stopped once its bound reaches `stop` (:func:`weighted_lp_bound`)."""
    flat, starts = _flat_groups(verts)
    return unit_lp_bound_to(flat, starts, center, cdirs, over, under, max_iter, stop)


@njit(cache=True)
def groups_lp_bound(verts, starts, center, cdirs, norm, over, under, max_iter):
    """A certified lower bound of ``min phi_poly(y) / |y|`` over one cell, by the dual of its cell LP.

    ``phi_poly(y) = sum_g max(0, max_v v . y) - x_c . y`` over the groups of `verts` (n_v, dim),
    group `g` its rows ``starts[g]:starts[g + 1]`` (one group: Q1). On the slice ``{y in cell : norm . y = 1}``, the convex hull of the corner
    points ``p_j = c_j / (norm . c_j)`` (`cdirs` (c, dim) the corner rays), the LP's dual is

        max z  s.t.  z <= x(lam) . p_j  for every corner j,  sum_v lam_gv <= 1,  lam >= 0,

    ``x(lam) = sum_g sum_v lam_gv v - x_c`` (a point of ``K - x_c``: ``phi_poly(y) >= x . y``
    everywhere). It is solved by a dense primal simplex (Dantzig's rule, Bland's after ``max_iter / 2``
    pivots, at most `max_iter`) from a crash basis: in each group the vertex highest at its least corner
    basic at ``lam = 1`` where that value is positive, ``z`` at the least corner value of that point
    (feasible: :func:`weighted_lp_bound`).
    Whatever the simplex reaches, the bound returned is recomputed from the point ``x`` alone (``lam``
    clipped into its simplices): ``min x . y / |y|`` over the cell, exact at the corners where positive,
    else linear-fractional with the over- and under-estimates `over`, `under` of ``|y|``
    (:func:`.cell_steps._linear_minimum`), so a pivot's rounding or an unfinished simplex only weakens it.

    Returns ``(bound, x (dim,), y (dim,), optimal, work)``: ``y = sum_j mu_j p_j`` from the optimal
    corner multipliers (a minimiser of the LP's primal, a direction for the upper end); `work` the
    LP's arithmetic in multiply-adds (its tableau's set-up and pivots: :func:`lp_work`), by which the
    cell search prices an LP against its cheap cells the same on every run.
    """
    nc, dim = cdirs.shape
    weights = np.empty(nc)
    for j in range(nc):
        w = 0.0
        for d in range(dim):
            w += norm[d] * cdirs[j, d]
        weights[j] = w
    return weighted_lp_bound(verts, starts, center, cdirs, weights, over, under, max_iter, np.inf)


@njit(cache=True)
def unit_lp_bound(verts, starts, center, cdirs, over, under, max_iter):
    """:func:`groups_lp_bound` with the corner points on the unit sphere, ``p_j = c_j / |c_j|``.

    Its LP then maximises ``min_j x . p_j``, which is the certified bound of ``x`` itself wherever it is
    positive (``min x . y / |y|`` over the cell is at a corner there): of all the points of the polytope,
    it finds the one whose bound is highest, where a linear normalisation ``N . y = 1`` weights the
    corners by ``|c_j| / N . c_j`` (as much as ``1 / 1.5`` apart on a wide cell) and finds another.
    """
    return unit_lp_bound_to(verts, starts, center, cdirs, over, under, max_iter, np.inf)


@njit(cache=True)
def unit_lp_bound_to(verts, starts, center, cdirs, over, under, max_iter, stop):
    """:func:`unit_lp_bound` stopped once its bound reaches `stop` (:func:`weighted_lp_bound`)."""
    nc, dim = cdirs.shape
    weights = np.empty(nc)
    for j in range(nc):
        w = 0.0
        for d in range(dim):
            w += cdirs[j, d] * cdirs[j, d]
        weights[j] = np.sqrt(w)
    return weighted_lp_bound(verts, starts, center, cdirs, weights, over, under, max_iter, stop)


@njit(cache=True)
def weighted_lp_bound(verts, starts, center, cdirs, weights, over, under, max_iter, stop):
    """:func:`groups_lp_bound` with the corner points ``p_j = c_j / weights_j`` given by their weights (c,).

    The simplex also stops once its objective ``z`` reaches `stop` (``inf``: never): every iterate is
    feasible, and ``z <= x . p_j`` at every corner, so with unit corner points (``weights_j = |c_j|``) the
    point's certified bound is then at least `stop` (where positive) and a caller that prunes at `stop`
    needs no more pivots (the search prunes at its threshold; the pivots after it only raise a bound that
    already prunes). ``optimal`` is False then, and ``y`` the corner multipliers of that iterate.

    The start (the crash basis): in each group ``g`` one vertex ``v_g`` is basic at ``lam = 1`` in the
    group's row (that row already has the unit column; the corner rows take ``v_g . p_j`` times it, a few
    operations per corner): the vertex whose least corner value ``min_j v . p_j`` is highest, where that
    is positive (above the origin at every corner), else none (the origin). ``x0 = sum_g v_g - x_c`` is
    feasible with ``z = amin = min_j x0 . p_j``, and the simplex maximises ``z - amin >= 0`` from there
    (the optimum is at least ``amin``: nothing is cut off). On the vase's k = 8 certificates the cone LPs
    then take 9-11 pivots (median) where from ``lam = 0`` they took 28 (19 from the supporting point at
    the cell's centre, 15 from this crash with the centre's vertex where no vertex is positive at every
    corner): the optimum's basic columns are mostly one vertex per contact. Any start gives a certified
    bound: the bound is recomputed from ``x``.
    """
    nc, dim = cdirs.shape
    G = starts.shape[0] - 1
    n_lam = starts[G]
    m = nc + G
    n = 1 + n_lam + m
    tab = np.zeros((m + 1, n + 1))
    basis = np.empty(m, dtype=np.int64)
    p = np.empty((nc, dim))
    a = np.empty(nc)
    pick = np.empty(G, dtype=np.int64)
    for j in range(nc):
        w = weights[j]
        for d in range(dim):
            p[j, d] = cdirs[j, d] / w
        tab[j, 0] = 1.0
        for v in range(n_lam):
            s = 0.0
            for d in range(dim):
                s += verts[v, d] * p[j, d]
            tab[j, 1 + v] = -s
        tab[j, 1 + n_lam + j] = 1.0
        basis[j] = 1 + n_lam + j
    # the crash: per group the vertex of the highest least corner value, where positive (it is above the
    # origin at every corner), else none (the origin: the vertex highest at the centre there instead took
    # 15 pivots where this takes 9-11)
    x0 = np.empty(dim)
    for d in range(dim):
        x0[d] = -center[d]
    for g in range(G):
        pick[g] = -1
        top = 0.0
        for v in range(starts[g], starts[g + 1]):
            least = np.inf
            for j in range(nc):
                least = min(least, -tab[j, 1 + v])
            if least > top:
                top = least
                pick[g] = v
        if pick[g] >= 0:
            for d in range(dim):
                x0[d] += verts[pick[g], d]
    amin = np.inf
    for j in range(nc):
        s = 0.0
        for d in range(dim):
            s += x0[d] * p[j, d]
        a[j] = s
        if s < amin:
            amin = s
    for j in range(nc):
        tab[j, n] = a[j] - amin
    for g in range(G):
        r = nc + g
        for v in range(starts[g], starts[g + 1]):
            tab[r, 1 + v] = 1.0
        tab[r, 1 + n_lam + r] = 1.0
        tab[r, n] = 1.0
        basis[r] = 1 + n_lam + r
        vg = pick[g]
        if vg >= 0:  # v_g basic in its group's row: the corner rows take v_g . p_j times that row
            basis[r] = 1 + vg
            for j in range(nc):
                f = -tab[j, 1 + vg]
                for v in range(starts[g], starts[g + 1]):
                    tab[j, 1 + v] += f
                tab[j, 1 + n_lam + r] += f
    tab[m, 0] = -1.0  # maximise z - amin
    eps = 1e-12
    optimal = False
    pivots = 0
    for it in range(max_iter):
        if tab[m, n] + amin >= stop:
            break
        bland = it >= max_iter // 2
        col = -1
        best = -eps
        for c in range(n):
            rc = tab[m, c]
            if rc < best:
                col = c
                if bland:
                    break
                best = rc
        if col < 0:
            optimal = True
            break
        row = -1
        ratio = np.inf
        for r in range(m):
            t = tab[r, col]
            if t > eps:
                q = tab[r, n] / t
                if q < ratio - 1e-15 or (q <= ratio + 1e-15 and row >= 0 and basis[r] < basis[row]):
                    ratio = q
                    row = r
        if row < 0:
            break  # unbounded: cannot happen (z <= the corner values of a bounded lam)
        _pivot(tab, basis, row, col)
        pivots += 1
    # the point x from lam, clipped into the groups' simplices (the certificate)
    lam = np.zeros(n_lam)
    for r in range(m):
        b = basis[r]
        if 1 <= b <= n_lam:
            val = tab[r, n]
            lam[b - 1] = val if val > 0.0 else 0.0
    x = np.empty(dim)
    for d in range(dim):
        x[d] = -center[d]
    for g in range(G):
        s = 0.0
        for v in range(starts[g], starts[g + 1]):
            s += lam[v]
        scale = 1.0 / s if s > 1.0 else 1.0
        for v in range(starts[g], starts[g + 1]):
            wgt = lam[v] * scale
            if wgt > 0.0:
                for d in range(dim):
                    x[d] += wgt * verts[v, d]
    exact = np.inf
    loose = np.inf
    for j in range(nc):
        num = 0.0
        ln = 0.0
        d_over = 0.0
        d_under = 0.0
        for d in range(dim):
            num += x[d] * cdirs[j, d]
            ln += cdirs[j, d] * cdirs[j, d]
            d_over += over[d] * cdirs[j, d]
            d_under += under[d] * cdirs[j, d]
        exact = min(exact, num / np.sqrt(ln))
        loose = min(loose, min(num / d_over, num / d_under))
    bound = max(exact, loose) if exact > 0.0 else loose
    # the primal minimiser: the corner rows' multipliers (the slacks' reduced costs)
    y = np.zeros(dim)
    for j in range(nc):
        mu = tab[m, 1 + n_lam + j]
        if mu > 0.0:
            for d in range(dim):
                y[d] += mu * p[j, d]
    return bound, x, y, optimal, lp_work(nc, n_lam, G, dim, pivots)


@njit(cache=True)
def lp_work(nc, n_lam, groups, dim, pivots):
    """The multiply-adds of one cell LP of :func:`weighted_lp_bound` (`nc` corners, `n_lam` vertices in
    `groups` groups, `pivots` pivots): the corner rows' products and the crash (``nc n_lam dim``, twice),
    then each pivot's pass over the tableau (``(m + 1) (n + 1)``, ``m = nc + groups`` rows,
    ``n = 1 + n_lam + m`` columns)."""
    m = nc + groups
    return 2.0 * nc * n_lam * dim + pivots * (m + 1.0) * (m + n_lam + 2.0)


@njit(cache=True)
def cone_rim_verts(axs, tb, qinf, cdirs, centre, spacing, flat, starts):
    """The vertices of polytopes inscribed in the contacts' truncated cones, for one cell's LP (in place).

    ``h_i(y) = max(0, axs_i . y + |tb_i^T y|)`` is attained at the rim point ``axs_i + tb_i u``,
    ``u = tb_i^T y / |tb_i^T y|``: the rim points at the cell's centre and corner rays `cdirs` (c, dim)
    are points of ``K_i`` whose hull (with the origin) is exact at those rays and close between them. A
    rim point whose ``u`` is within `spacing` of one kept already is left out. The axis point ``axs_i``
    is a vertex too, and where the cell's rim points are more than 60 degrees apart (the cone's apex
    kink ``tb_i^T y = 0`` near the cell, where the cone's own minimiser lies inside the cone) so are
    ``axs_i +- tb_i e_t``. Writes the rows of `flat` (k (c + 2 + 2 q), dim) and the group starts `starts`
    (one group per contact; one group of all for Q1, whose ``K`` is the hull of the union); returns the
    number of groups.
    """
    k, dim, q = tb.shape
    nc = cdirs.shape[0]
    us = np.empty((nc + 1, q))
    u = np.empty(q)
    sp2 = spacing * spacing
    n = 0
    starts[0] = 0
    for i in range(k):
        for d in range(dim):
            flat[n, d] = axs[i, d]
        n += 1
        kept = 0
        wide = False
        for j in range(nc + 1):
            s2 = 0.0
            for t in range(q):
                p = 0.0
                for d in range(dim):
                    p += tb[i, d, t] * (centre[d] if j == 0 else cdirs[j - 1, d])
                u[t] = p
                s2 += p * p
            inv = 1.0 / np.sqrt(s2) if s2 > 0.0 else 0.0
            for t in range(q):
                u[t] *= inv
            near = False
            for r in range(kept):
                e = 0.0
                for t in range(q):
                    e += (us[r, t] - u[t]) ** 2
                if e <= sp2:
                    near = True
                    break
                wide = wide or e > 1.0
            if near:
                continue
            for t in range(q):
                us[kept, t] = u[t]
            kept += 1
            for d in range(dim):
                x = axs[i, d]
                for t in range(q):
                    x += tb[i, d, t] * u[t]
                flat[n, d] = x
            n += 1
        if wide:
            for t in range(q):
                for d in range(dim):
                    flat[n, d] = axs[i, d] + tb[i, d, t]
                    flat[n + 1, d] = axs[i, d] - tb[i, d, t]
                n += 2
        if qinf:
            starts[i + 1] = n
    if qinf:
        return k
    starts[1] = n
    return 1
