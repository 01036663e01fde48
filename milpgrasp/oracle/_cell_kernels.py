"""Compiled cell search of the pooled oracle searches (cones, soft fingers, pyramids; numba, ``cache=True``).

:func:`cell_bounds` is the cheap bound of :func:`.bounds._cheap_cell_bound` (NumPy), one cell at
a time: at the cell's unit centre ``c`` the supporting points ``g_i(c)`` of the contacts, the
pooled point ``x0 = sum_i g_i - x_c`` (Q∞; the top contact for Q1), the points of a pool
(dual points of the cell programmes solved so far) and the cell's parent's point, each bounded
over the cell by :func:`.bounds._floor_over_cell` (exact at the corners where positive), and the
per-contact bound of :func:`.bounds._contact_bound` (the ``max(0, .)`` of each contact kept). The
exact ``phi(c)`` comes for free: it is the upper end's candidate.

:func:`search` is a best-first branch-and-bound on that bound: the lowest open cell is split in
two along its widest coordinate, the children bounded (their parent's bound is a bound too) and
pruned once at least ``upper - tol(upper)``; the upper end is the least exact ``phi`` at a cell
centre (and whatever the caller found).

Where the cheap bounds are slow (a kink of ``phi`` they follow only linearly: the vase's torque
about its axis), a cell programme does better; which cells, is decided as renting against buying
is: a cell narrow enough for a programme becomes an *ancestor* (so does, below a programmed
ancestor, a cell `nest` splits further down), and the cheap cells spent below it
are counted; once they cost as much as a programme (`cost`, in cheap cells, measured by the
caller) and its cells are still open, the search hands the ancestor back for its programme
(:data:`STALLED`) and every cell below it takes the programme's bound (lazily, when popped) and
its dual point as a cheap bound. The caller sets `cost` from a programme's measured time in
cheap cells and from how often renting won so far (``ist[I_WON]`` against ``ist[I_BOUGHT]``):
where nearly every ancestor ends up bought, little is spent renting. At the full rent no region
costs much more than twice what the better of the two ways would have (the rent-or-buy bound),
and easy regions go at microseconds a cell. Polytopes (pyramids) buy here, without going back:
their cell LP is compiled (:func:`._cell_lp_kernels.unit_cell_lp_bound_to`, the LP's dual by a dense simplex on
the unit corner rays, its bound certified from its dual point); only a cell with few active edges goes back,
for its exact closing. Cones try the same LP on polytopes inscribed in their cones at the cell's rays first,
and go back for the cone programme only where it leaves a narrow ancestor open (a wide one is split, on the
LP's bound and dual point: there the cone programme seldom prunes either).
Every bound is a certified lower bound of ``min phi`` over its cell, so the least bound of the open and pruned cells is a
certified lower end at any time.

The cells live in arrays owned by the caller (:class:`.fast_cells._KernelCells`): boxes ``lo``,
``hi`` (cap, dim - 1) of the faces ``face = 2 axis + (sign < 0)``, each with its ancestor (or -1),
and a binary heap of ``(bound, id)``; the search returns after `max_evals` cells, or with a code
saying why.
"""

import numpy as np

from .._jit import njit
from ._cell_lp_kernels import (_closable, cell_lp_bound, cone_rim_verts, unit_cell_lp_bound_to,  # (compiled)
                               unit_lp_bound_to)
from ._cell_support import _contacts, _floor, _phi_at, _pooled_point, corner_ascent  # (compiled here too)

#: Return codes of :func:`search`.
DONE, CHUNK, STALLED, FULL, OUTSIDE, STOPPED = 0, 1, 2, 3, 4, 5
#: ``ist`` slots: heap size, slots used, free slots, cells bounded (total), ancestors handed back, kept,
#: ancestors.
I_HEAP, I_USED, I_FREE, I_EVALS, I_STALLED, I_KEPT, I_ANC = 0, 1, 2, 3, 4, 5, 6
#: ``ist`` slots: ancestors whose cells the cheap bounds all pruned before their programme was due
#: (renting won), ancestors queued for their programme (buying did).
I_WON, I_BOUGHT = 7, 8
#: ``ist`` slots: points held in ``pts``; cell LPs solved inside :func:`search` (polytopes).
I_NPTS, I_LPS = 9, 10
#: States of an ancestor: its cells split on cheap bounds; queued for its programme; programmed
#: (its bound and dual point hold for every cell below it); closed (no cell below it matters).
A_OPEN, A_QUEUED, A_DONE, A_CLOSED = 0, 1, 2, 3
#: ``fst`` slots: the upper end, the least bound of a pruned cell, the multiply-adds of the cell LPs solved
#: inside :func:`search` (:func:`._cell_lp_kernels.lp_work`: what prices an LP in cheap cells).
F_UPPER, F_PRUNED, F_LPWORK = 0, 1, 2


@njit(cache=True)
def _unit_centre(axis, sign, lo, hi, centre):
    """The unit ray through the centre of the cell (`axis`, `sign`, ``[lo, hi]``), in place."""
    s2 = 1.0
    b = 0
    for d in range(centre.shape[0]):
        if d == axis:
            centre[d] = sign
        else:
            u = 0.5 * (lo[b] + hi[b])
            centre[d] = u
            s2 += u * u
            b += 1
    inv = 1.0 / np.sqrt(s2)
    for d in range(centre.shape[0]):
        centre[d] *= inv


@njit(cache=True)
def _geometry(axis, sign, lo, hi, signs, centre, ucorn):
    """The cell's unit centre and unit corner rays (written in place); returns the least cosine."""
    d1 = lo.shape[0]
    dim = d1 + 1
    nc = signs.shape[0]
    _unit_centre(axis, sign, lo, hi, centre)
    cos_max = np.inf
    for j in range(nc):
        s2 = 1.0
        b = 0
        for d in range(dim):
            if d == axis:
                ucorn[d, j] = sign
            else:
                u = 0.5 * (lo[b] + hi[b]) + 0.5 * (hi[b] - lo[b]) * signs[j, b]
                ucorn[d, j] = u
                s2 += u * u
                b += 1
        inv = 1.0 / np.sqrt(s2)
        c = 0.0
        for d in range(dim):
            ucorn[d, j] *= inv
            c += ucorn[d, j] * centre[d]
        if c < cos_max:
            cos_max = c
    return cos_max


@njit(cache=True)
def _bound(cone, axs, tb, verts, center, qinf, signs, pts, pool_lo, pool_hi, parent_point, axis, sign, lo, hi,
           centre, ucorn, g, val, work, proj, acc, asc, va, ascend, stop):
    """``(bound, phi at the centre, least cosine)`` of one cell (:func:`.bounds._cheap_cell_bound`); the
    bound returned as soon as one of its parts reaches `stop` (the cell is pruned then: the rest could
    only raise it)."""
    dim = centre.shape[0]
    k = g.shape[0]
    cos_max = _geometry(axis, sign, lo, hi, signs, centre, ucorn)
    _contacts(cone, axs, tb, verts, centre, g, val, proj)
    # exact phi at the centre, and the pooled supporting point x0 - x_c
    agg = 0.0
    top = -1
    for i in range(k):
        h = val[i] if val[i] > 0.0 else 0.0
        if qinf:
            agg += h
        elif top < 0 or val[i] > val[top]:
            top = i
    if not qinf:
        agg = val[top] if val[top] > 0.0 else 0.0
    xc = 0.0
    for d in range(dim):
        xc += center[d] * centre[d]
    phi_c = agg - xc
    _pooled_point(g, val, center, qinf, work)
    bound = _floor(work, ucorn, cos_max, acc)
    if parent_point >= 0 and bound < stop:
        b = _floor(pts[parent_point], ucorn, cos_max, acc)
        if b > bound:
            bound = b
    for p in range(pool_lo, pool_hi):
        if bound >= stop:
            return bound, phi_c, cos_max
        b = _floor(pts[p], ucorn, cos_max, acc)
        if b > bound:
            bound = b
    if bound >= stop:
        return bound, phi_c, cos_max
    if ascend:  # the corner ascent from the centre's point (:func:`._cell_support.corner_ascent`)
        b = corner_ascent(cone, axs, tb, verts, center, qinf, work, ucorn, cos_max, acc, asc, va, proj, stop)
        if b > bound:
            bound = b
        if bound >= stop:
            return bound, phi_c, cos_max
    # per contact: b_i = max(0, floor(g_i)); the contacts positive at every corner pooled
    for d in range(dim):
        work[d] = -center[d]
    xterm = _floor(work, ucorn, cos_max, acc)
    sep = 0.0
    for d in range(dim):
        work[d] = -center[d]
    any_together = False
    for i in range(k):
        f = _floor(g[i], ucorn, cos_max, acc)
        b = f if f > 0.0 else 0.0
        if qinf:
            sep += b
            if f > 0.0:
                any_together = True
                for d in range(dim):
                    work[d] += g[i, d]
        elif b > sep:
            sep = b
    contact = sep + xterm
    if qinf:
        grouped = _floor(work, ucorn, cos_max, acc) if any_together else xterm
        if grouped > contact:
            contact = grouped
    if contact > bound:
        bound = contact
    return bound, phi_c, cos_max


@njit(cache=True)
def _scratch(cone, axs, tb, verts, signs, dim):
    """The work arrays of :func:`_bound`: ``(ucorn, acc, g, val, work, proj, asc, va)``."""
    nc = signs.shape[0]
    k = axs.shape[0] if cone else verts.shape[0]
    return (np.empty((dim, nc)), np.empty(nc), np.empty((k, dim)), np.empty(k), np.empty(dim),
            np.empty(tb.shape[2] if cone else 1), np.empty((k + 3, dim)), np.empty(k + nc))


@njit(cache=True)
def cell_bounds(cone, axs, tb, verts, center, qinf, signs, pts, pool_lo, pool_hi, parent_points, axis, sign, lo, hi):
    """``(bounds (n,), phi at the centres (n,), unit centres (n, dim))`` of `n` cells of one face
    (for the tests and the NumPy comparison); `parent_points` (n,) indices into `pts` or -1."""
    n, d1 = lo.shape
    dim = d1 + 1
    out = np.empty(n)
    phis = np.empty(n)
    centres = np.empty((n, dim))
    ucorn, acc, g, val, work, proj, asc, va = _scratch(cone, axs, tb, verts, signs, dim)
    for r in range(n):
        b, phi_c, _ = _bound(cone, axs, tb, verts, center, qinf, signs, pts, pool_lo, pool_hi, parent_points[r],
                             axis, sign, lo[r], hi[r], centres[r], ucorn, g, val, work, proj, acc, asc, va, False,
                             np.inf)
        out[r] = b
        phis[r] = phi_c
    return out, phis, centres


@njit(cache=True)
def _sift_up(hkey, hid, pos):
    key = hkey[pos]
    ident = hid[pos]
    while pos > 0:
        parent = (pos - 1) >> 1
        if hkey[parent] <= key:
            break
        hkey[pos] = hkey[parent]
        hid[pos] = hid[parent]
        pos = parent
    hkey[pos] = key
    hid[pos] = ident


@njit(cache=True)
def heap_push(hkey, hid, ist, key, ident):
    """Push ``(key, ident)`` on the heap (the caller made room)."""
    n = ist[I_HEAP]
    hkey[n] = key
    hid[n] = ident
    ist[I_HEAP] = n + 1
    _sift_up(hkey, hid, n)


@njit(cache=True)
def _heap_pop(hkey, hid, ist):
    n = ist[I_HEAP] - 1
    key = hkey[0]
    ident = hid[0]
    ist[I_HEAP] = n
    if n > 0:
        lk = hkey[n]
        li = hid[n]
        pos = 0
        while True:
            child = 2 * pos + 1
            if child >= n:
                break
            if child + 1 < n and hkey[child + 1] < hkey[child]:
                child += 1
            if hkey[child] >= lk:
                break
            hkey[pos] = hkey[child]
            hid[pos] = hid[child]
            pos = child
        hkey[pos] = lk
        hid[pos] = li
    return key, ident


@njit(cache=True)
def _tol(value, tol_abs, tol_rel):
    a = abs(value)
    return max(tol_abs * max(1.0, a), tol_rel * a)


@njit(cache=True)
def _keep(value, centre, top_vals, top_dirs, ist):
    """Keep `centre` among the lowest values seen (``top_vals`` sorted ascending, ``ist[I_KEPT]`` held)."""
    m = top_vals.shape[0]
    held = ist[I_KEPT]
    if held == m and not value < top_vals[m - 1]:
        return
    pos = held if held < m else m - 1
    while pos > 0 and top_vals[pos - 1] > value:
        top_vals[pos] = top_vals[pos - 1]
        for d in range(centre.shape[0]):
            top_dirs[pos, d] = top_dirs[pos - 1, d]
        pos -= 1
    top_vals[pos] = value
    for d in range(centre.shape[0]):
        top_dirs[pos, d] = centre[d]
    if held < m:
        ist[I_KEPT] = held + 1


@njit(cache=True)
def _drop(a, anc_live, anc_state, ist):
    """One cell fewer below ancestor `a` (-1: none); the ancestor's cells all gone before its
    programme was due counts as a win of the cheap bounds."""
    if a < 0:
        return
    anc_live[a] -= 1
    if anc_live[a] == 0 and anc_state[a] == A_OPEN:
        anc_state[a] = A_DONE
        ist[I_WON] += 1


@njit(cache=True)
def _lp_geometry(axis, sign, lo, hi, signs, over, centre, cdirs):
    """A cell's linear over-estimate `over` of ``|y|``, unit centre and corner rays (written in place;
    :func:`.cell_steps._cell_geometry` and :func:`.cell_steps._corner_directions`)."""
    d1 = lo.shape[0]
    dim = d1 + 1
    nc = signs.shape[0]
    f0 = 1.0
    for b in range(d1):
        u = 0.5 * (lo[b] + hi[b])
        f0 += u * u
    f0 = np.sqrt(f0)
    delta = 0.0
    for j in range(nc):
        c2 = 1.0
        lin = f0
        for b in range(d1):
            u0 = 0.5 * (lo[b] + hi[b])
            cb = u0 + 0.5 * (hi[b] - lo[b]) * signs[j, b]
            c2 += cb * cb
            lin += (cb - u0) * (u0 / f0)
        delta = max(delta, np.sqrt(c2) - lin)
    delta = delta * (1.0 + 1e-12) + 1e-15
    g_u0 = 0.0
    for b in range(d1):
        u0 = 0.5 * (lo[b] + hi[b])
        g_u0 += (u0 / f0) * u0
    b = 0
    for d in range(dim):
        if d == axis:
            over[d] = sign * (f0 - g_u0 + delta)
        else:
            over[d] = 0.5 * (lo[b] + hi[b]) / f0
            b += 1
    _unit_centre(axis, sign, lo, hi, centre)
    for j in range(nc):
        b = 0
        for d in range(dim):
            if d == axis:
                cdirs[j, d] = sign
            else:
                cdirs[j, d] = 0.5 * (lo[b] + hi[b]) + 0.5 * (hi[b] - lo[b]) * signs[j, b]
                b += 1


@njit(cache=True)
def _narrow(cdirs, centre, cos_min):
    """Whether every corner ray of `cdirs` (c, dim) is within ``acos(cos_min)`` of the unit `centre`."""
    for j in range(cdirs.shape[0]):
        s = 0.0
        n2 = 0.0
        for d in range(centre.shape[0]):
            s += cdirs[j, d] * centre[d]
            n2 += cdirs[j, d] * cdirs[j, d]
        if s < cos_min * np.sqrt(n2):
            return False
    return True


@njit(cache=True, nogil=True)  # (the sides of a search run it on two threads: .cell_sides)
def search(cone, axs, tb, verts, center, qinf, signs, pts, pool_lo, pool_hi,
           lo, hi, face, anc, age, hkey, hid, free,
           anc_lo, anc_hi, anc_face, anc_spent, anc_bound, anc_state, anc_point, anc_live,
           ist, fst, top_vals, top_dirs, stalled_out,
           tol_abs, tol_rel, max_evals, max_loss, allow_stall, cost, nest, stop_below, want,
           lp_cols, lp_in, max_pivots, pool_cap, local_subsets, cone_lp, rim_spacing, back_cos, lp_spare, lp_evals):
    """Best-first splitting of the open cells on the cheap bound; returns a code (module docstring).

    On :data:`STALLED`, ``stalled_out[0]`` is an ancestor (state :data:`A_QUEUED`) whose cell the
    caller is to bound by a programme (``anc_bound``, ``anc_point``, state :data:`A_DONE`) or close
    (state :data:`A_CLOSED`: every cell below it is then dropped, the caller counts its least value).
    With `lp_in` (polytopes: `lp_cols` (G, c, dim) the groups' columns of :class:`.cell_lp._CellLP`,
    the origin last), an ancestor is bound here by the compiled cell LP (:func:`unit_cell_lp_bound`, at
    most `max_pivots` pivots), its dual point stored in ``pts`` (the pool its last `pool_cap` points)
    and its minimiser's ``phi`` kept for the upper end; only an ancestor whose active edges have at most
    `local_subsets` ``(dim-1)``-subsets (:func:`_closable`) goes back for its exact closing. Cones with
    `cone_lp` try the same LP on polytopes inscribed in the cones first (rim points `rim_spacing` apart,
    :func:`._cell_lp_kernels.cone_rim_verts`; certified from its dual point too): an ancestor it
    prunes is done here, and so is one wider than ``acos(back_cos)`` (its LP's bound and point kept, as a
    polytope's are), else it goes back for its cone programme. A cell LP counts as `lp_evals` cells of
    `max_evals` (its price in cheap cells: a call's work is bounded, LPs included).
    """
    dim = center.shape[0]
    d1 = dim - 1
    cap = lo.shape[0]
    anc_cap = anc_lo.shape[0]
    centre = np.empty(dim)
    ucorn, acc, g, val, work, proj, asc, va = _scratch(cone, axs, tb, verts, signs, dim)
    l_over = np.empty(dim)
    l_centre = np.empty(dim)
    l_cdirs = np.empty((signs.shape[0], dim))
    l_dir = np.empty(dim)
    rim = np.empty((axs.shape[0] * (signs.shape[0] + 2 + 2 * tb.shape[2]) if cone_lp else 1, dim))
    starts = np.empty(axs.shape[0] + 1, dtype=np.int64)
    evals = 0
    ist[I_STALLED] = 0
    while True:
        if ist[I_HEAP] == 0:
            return DONE
        upper = fst[F_UPPER]
        if upper <= 0.0:
            return OUTSIDE
        if upper <= stop_below and ist[I_KEPT] >= want:
            return STOPPED
        threshold = upper - _tol(upper, tol_abs, tol_rel)
        if hkey[0] >= threshold:
            return DONE
        if evals >= max_evals:
            return CHUNK
        if ist[I_HEAP] + 2 > cap or (ist[I_FREE] == 0 and ist[I_USED] + 1 > cap) or ist[I_ANC] + 2 > anc_cap:
            return FULL
        if (lp_in or cone_lp) and ist[I_NPTS] + 1 > pts.shape[0]:
            return FULL
        key, cid = _heap_pop(hkey, hid, ist)
        a = anc[cid]
        if a >= 0:
            state = anc_state[a]
            if state == A_CLOSED:
                free[ist[I_FREE]] = cid
                ist[I_FREE] += 1
                _drop(a, anc_live, anc_state, ist)
                continue
            if anc_bound[a] > key:  # its ancestor's programme raised it (lazily)
                key = anc_bound[a]
                if key >= threshold:
                    if key < fst[F_PRUNED]:
                        fst[F_PRUNED] = key
                    free[ist[I_FREE]] = cid
                    ist[I_FREE] += 1
                    _drop(a, anc_live, anc_state, ist)
                else:
                    heap_push(hkey, hid, ist, key, cid)
                continue
            if state == A_OPEN and allow_stall and anc_spent[a] >= cost:
                # the cheap bounds spent a programme's worth of cells below this ancestor: its programme now
                anc_state[a] = A_QUEUED
                ist[I_BOUGHT] += 1
                heap_push(hkey, hid, ist, key, cid)
                f = anc_face[a]
                l_axis = f // 2
                l_sign = -1.0 if f % 2 == 1 else 1.0
                if lp_in or cone_lp:
                    _lp_geometry(l_axis, l_sign, anc_lo[a], anc_hi[a], signs, l_over, l_centre, l_cdirs)
                # the LPs stop once their bound prunes with `lp_spare` to spare (a relative margin: the point
                # goes to the pool, and a point with some to spare prunes the cells beside this one too; at
                # least a hair, for the rounding between the simplex's objective and the bound recomputed
                # from its point); where negative, the bound's normalisation is looser than the objective's,
                # and a negative `lp_spare` asks for the optimum: no early stop then
                lp_stop = np.inf
                if threshold > 0.0 and lp_spare >= 0.0:
                    lp_stop = threshold + max(lp_spare * threshold, 1e-9 * max(1.0, threshold))
                if cone_lp:  # the inscribed polytopes' LP: this ancestor done here if it prunes it
                    n_g = cone_rim_verts(axs, tb, qinf, l_cdirs, l_centre, rim_spacing, rim, starts)
                    value, x, ylp, _, work_lp = unit_lp_bound_to(rim[:starts[n_g]], starts[:n_g + 1], center, l_cdirs,
                                                                 l_over, l_centre, max_pivots, lp_stop)
                    ist[I_LPS] += 1
                    evals += lp_evals
                    # (the rim points' products too: every contact's tangential part at the centre and corners)
                    fst[F_LPWORK] += work_lp + tb.shape[0] * (signs.shape[0] + 1.0) * tb.shape[2] * dim
                    if value > anc_bound[a]:
                        anc_bound[a] = value
                back = cone_lp and value < threshold and _narrow(l_cdirs, l_centre, back_cos)
                if (not lp_in and not cone_lp) or back or (lp_in and _closable(lp_cols, l_cdirs, local_subsets)):
                    stalled_out[0] = a
                    ist[I_STALLED] = 1
                    return STALLED
                if lp_in:
                    lverts = lp_cols[:, :-1]
                    value, x, ylp, _, work_lp = unit_cell_lp_bound_to(lverts, center, l_cdirs, l_over, l_centre,
                                                                      max_pivots, lp_stop)
                    if value < 0.0:  # the under-estimate of |y| normalises the negative part better
                        value2, x2, y2, _, work2 = cell_lp_bound(lverts, center, l_cdirs, l_centre, l_over, l_centre,
                                                                 max_pivots)
                        work_lp += work2
                        if value2 > value:
                            value, x, ylp = value2, x2, y2
                    ist[I_LPS] += 1
                    evals += lp_evals
                    fst[F_LPWORK] += work_lp
                if value > anc_bound[a]:
                    anc_bound[a] = value
                n_p = ist[I_NPTS]
                for d in range(dim):
                    pts[n_p, d] = x[d]
                ist[I_NPTS] = n_p + 1
                anc_point[a] = n_p
                pool_hi = n_p + 1
                pool_lo = max(0, pool_hi - pool_cap)
                anc_state[a] = A_DONE
                s2 = 0.0
                for d in range(dim):
                    s2 += ylp[d] * ylp[d]
                if s2 > 0.0:
                    inv = 1.0 / np.sqrt(s2)
                    for d in range(dim):
                        l_dir[d] = ylp[d] * inv
                    phi_y = _phi_at(cone, axs, tb, verts, center, qinf, l_dir, g, val, proj)
                    if phi_y < fst[F_UPPER]:
                        fst[F_UPPER] = phi_y
                    _keep(phi_y, l_dir, top_vals, top_dirs, ist)
                continue
        # split along the widest coordinate: the first child in the parent's slot
        j = 0
        for b in range(1, d1):
            if hi[cid, b] - lo[cid, b] > hi[cid, j] - lo[cid, j]:
                j = b
        if ist[I_FREE] > 0:
            other = free[ist[I_FREE] - 1]
            ist[I_FREE] -= 1
        else:
            other = ist[I_USED]
            ist[I_USED] += 1
        mid = 0.5 * (lo[cid, j] + hi[cid, j])
        for b in range(d1):
            lo[other, b] = lo[cid, b]
            hi[other, b] = hi[cid, b]
        hi[cid, j] = mid
        lo[other, j] = mid
        face[other] = face[cid]
        anc[other] = a
        if a >= 0:
            anc_live[a] += 1
        depth = age[cid] + 1
        age[cid] = depth
        age[other] = depth
        f = face[cid]
        axis = f // 2
        sign = -1.0 if f % 2 == 1 else 1.0
        point = anc_point[a] if a >= 0 else -1
        for child in (cid, other):
            b, phi_c, cos_max = _bound(cone, axs, tb, verts, center, qinf, signs, pts, pool_lo, pool_hi, point,
                                       axis, sign, lo[child], hi[child], centre, ucorn, g, val, work, proj, acc,
                                       asc, va, True, threshold)
            evals += 1
            if key > b:
                b = key
            if a >= 0:
                anc_spent[a] += 1
            if phi_c < fst[F_UPPER]:
                fst[F_UPPER] = phi_c
            _keep(phi_c, centre, top_vals, top_dirs, ist)
            upper = fst[F_UPPER]
            threshold = upper - _tol(upper, tol_abs, tol_rel)
            if b >= threshold:
                if b < fst[F_PRUNED]:
                    fst[F_PRUNED] = b
                free[ist[I_FREE]] = child
                ist[I_FREE] += 1
                _drop(a, anc_live, anc_state, ist)
                continue
            nested = a < 0 or (anc_state[a] == A_DONE and depth >= nest)
            if allow_stall and nested and 1.0 / cos_max - 1.0 <= max_loss:
                # narrow enough for a programme (for the first time, or a round of splits below one):
                # an ancestor, whose programme is solved once its cells cost as much
                na = ist[I_ANC]
                ist[I_ANC] = na + 1
                for t in range(d1):
                    anc_lo[na, t] = lo[child, t]
                    anc_hi[na, t] = hi[child, t]
                anc_face[na] = f
                anc_spent[na] = 0
                anc_bound[na] = b
                anc_state[na] = A_OPEN
                anc_point[na] = point
                anc[child] = na
                anc_live[na] = 1
                _drop(a, anc_live, anc_state, ist)
                age[child] = 0
            heap_push(hkey, hid, ist, b, child)
        ist[I_EVALS] += 2
