"""Compiled node steps of method "bnb" around its compiled node LP (numba, ``cache=True``).

A node of the LP search spends most of its time in small NumPy calls around the LP: the prune
test of a vector of bounds, the LP rounding, the Lagrangian bounds of the root duals and of the
fixings. Each kernel here is one of those steps as one call, computing the same formulas as its
NumPy form (the test file ``tests/test_relax_node_kernels.py`` holds them side by side):

- :func:`prune_mask`: ``_Search.prunable_many`` (which bounds are within the gap tolerance);
- :func:`lp_rounding_into`: :func:`~.node.lp_rounding` (GOOD and the ``r`` free candidates of
  largest ``z``, ties by larger ``g`` and then by index, sorted);
- :func:`lagrangian_state`: :func:`~.bounds.lagrangian_bound` of a node given by its state array;
- :func:`root_duals_min`: ``_Search.root_duals_bound`` (the smallest of the stacked root duals'
  bounds);
- :func:`fix_by_bounds`: the fixing step of a node (the fixings' Lagrangian bounds, their prunes,
  the fixings applied to the state), on :func:`forced_bounds_into` (:func:`~.bounds.forced_bounds`);
- :func:`child_bounds_into`: :func:`~.bounds.child_bounds` (Algorithm 3's children);
- :func:`node_prologue`: a node taken up, with the global fixings applied, and its counts;
- :func:`pseudocost_scores` and :func:`branching_order`: reliability branching's estimates and its
  MAYBE order (``bnb.branching.StrongBranching``);
- :func:`lp_weights`: the end of a compiled LP solve (the point, the normalised duals, ``g = lam^T A``
  and ``lam . b``, which ``RowPool.resolve`` computed by NumPy);
- :func:`row_values` (the table's rows at an LP point) and :func:`violated_into`: the separation's scan of every Q-inf row (``_QinfRows.most_violated``).

Every bound is the Lagrangian bound of the weights it is given, summed in another order than
NumPy's at most (a few ulps), so each stays a proof (:mod:`.bounds`).

These kernels compile into the cache of :mod:`._simplex_kernel` (:data:`JIT_HOME`), which imports
them.
"""

import numpy as np

from ..._jit import njit

#: The kernel module whose compile cache holds these kernels (read by :func:`milpgrasp._jit.njit`).
JIT_HOME = "milpgrasp.solvers.relax._simplex_kernel"

FREE, GOOD, BAD = 0, 1, 2  # the kit's state codes (:mod:`.node`)


@njit(cache=True)
def _tolerance(bound, inc, abs_gap, rel_gap):
    """``_Search.tolerance``: the gap tolerance of a finite `bound` against the incumbent `inc`."""
    scale = max(abs(bound), abs(inc))
    return max(max(abs_gap, rel_gap * scale), 1e-10 * max(1.0, scale))


@njit(cache=True)
def prune_mask(bounds, has_inc, inc, abs_gap, rel_gap, out):
    """``out[i]``: whether a region of bound ``bounds[i]`` cannot beat the incumbent `inc` by the
    gap tolerance (without an incumbent: ``bounds[i] == -inf``). Returns the largest pruned bound
    above `inc` (``-inf`` if none): the caller's ``pruned_max`` must cover it."""
    top = -np.inf
    for i in range(bounds.shape[0]):
        b = bounds[i]
        if not has_inc:
            out[i] = b == -np.inf
            continue
        if b <= inc:
            out[i] = True
        elif np.isfinite(b) and b - inc <= _tolerance(b, inc, abs_gap, rel_gap):
            out[i] = True
            if b > top:
                top = b
        else:
            out[i] = False
    return top


@njit(cache=True)
def _before(za, ga, a, zb, gb, b):
    """Candidate `a` comes before `b` in the paper's order: larger z, then larger g, then index."""
    if za != zb:
        return za > zb
    if ga != gb:
        return ga > gb
    return a < b


@njit(cache=True)
def lp_rounding_into(state, z, g, k, sel):
    """:func:`~.node.lp_rounding` into `sel` (at least ``k`` long); returns the set's size (``k``,
    or ``|GOOD|`` when it is ``k`` or more)."""
    n = state.shape[0]
    n_good = 0
    for j in range(n):
        if state[j] == GOOD:
            n_good += 1
    r = k - n_good
    top = np.empty(max(r, 0), dtype=np.int64)
    have = 0
    if r > 0:
        # the r first free candidates in the order, kept sorted (an insertion at most r deep)
        for j in range(n):
            if state[j] != FREE:
                continue
            if have == r and not _before(z[j], g[j], j, z[top[r - 1]], g[top[r - 1]], top[r - 1]):
                continue
            p = have if have < r else r - 1
            while p > 0 and _before(z[j], g[j], j, z[top[p - 1]], g[top[p - 1]], top[p - 1]):
                top[p] = top[p - 1]
                p -= 1
            top[p] = j
            if have < r:
                have += 1
    chosen = np.zeros(n, dtype=np.bool_)
    for t in range(have):
        chosen[top[t]] = True
    c = 0
    for j in range(n):
        if state[j] == GOOD or chosen[j]:
            sel[c] = j
            c += 1
    return c


@njit(cache=True)
def _top_sum(values, m, r):
    """The sum of the `r` largest of ``values[:m]`` (all of them when ``r >= m``); `values` is
    reordered."""
    if r <= 0:
        return 0.0
    total = 0.0
    if r >= m:
        for t in range(m):
            total += values[t]
        return total
    # partial selection: the r largest moved to the front
    for t in range(r):
        best = t
        for u in range(t + 1, m):
            if values[u] > values[best]:
                best = u
        tmp = values[t]
        values[t] = values[best]
        values[best] = tmp
        total += values[t]
    return total


@njit(cache=True)
def lagrangian_state(g, lam_b, state, k, work):
    """:func:`~.bounds.lagrangian_bound` of the node `state` (``r = k - |GOOD|``; ``-inf`` when it
    holds no k-set); `work` is scratch of at least ``n`` floats."""
    base = -lam_b
    m = 0
    n_good = 0
    for j in range(state.shape[0]):
        s = state[j]
        if s == GOOD:
            base += g[j]
            n_good += 1
        elif s == FREE:
            work[m] = g[j]
            m += 1
    r = k - n_good
    if r < 0 or r > m:
        return -np.inf
    return base + _top_sum(work, m, r)


@njit(cache=True)
def root_duals_min(g_all, lam_b, state, k, work):
    """The smallest :func:`lagrangian_state` over the rows of `g_all` (root duals, ``(d, n)``)
    with their ``lam . b`` in `lam_b`; ``-inf`` when the node holds no k-set."""
    best = np.inf
    for row in range(g_all.shape[0]):
        v = lagrangian_state(g_all[row], lam_b[row], state, k, work)
        if v < best:
            best = v
    return best


@njit(cache=True)
def fix_by_bounds(g, lam_b, state, k, has_inc, inc, abs_gap, rel_gap, b_in, b_out, dead):
    """The fixing step of a node: the Lagrangian bounds of forcing each free candidate in and out
    (:func:`forced_bounds_into`), pruned as :func:`prune_mask` prunes; a free
    candidate whose "in" region is pruned is fixed out, one whose "out" region is pruned fixed in
    (`state` changed in place).

    Returns
    -------
    (status, pruned_top) : (int, float)
        ``status`` -1 when some candidate's both regions are pruned (the node holds no better
        set; `state` unchanged), else the number of candidates fixed; ``pruned_top`` the largest
        pruned bound above `inc` (``-inf`` if none), over both regions of every free candidate.
    """
    n = state.shape[0]
    good = np.empty(n, dtype=np.bool_)
    free = np.empty(n, dtype=np.bool_)
    n_good = 0
    m = 0
    for j in range(n):
        good[j] = state[j] == GOOD
        free[j] = state[j] == FREE
        n_good += good[j]
        m += free[j]
    r = k - n_good
    forced_bounds_into(g, lam_b, good, free, r, b_in, b_out)
    fb_in = np.empty(m)
    fb_out = np.empty(m)
    fidx = np.empty(m, dtype=np.int64)
    c = 0
    for j in range(n):
        if free[j]:
            fidx[c] = j
            fb_in[c] = b_in[j]
            fb_out[c] = b_out[j]
            c += 1
    dead_in = dead[:m]
    dead_out = np.empty(m, dtype=np.bool_)
    top = max(prune_mask(fb_in, has_inc, inc, abs_gap, rel_gap, dead_in),
              prune_mask(fb_out, has_inc, inc, abs_gap, rel_gap, dead_out))
    for c in range(m):
        if dead_in[c] and dead_out[c]:
            return -1, top
    fixed = 0
    for c in range(m):
        if dead_in[c]:
            state[fidx[c]] = BAD
            fixed += 1
        elif dead_out[c]:
            state[fidx[c]] = GOOD
            fixed += 1
    return fixed, top


@njit(cache=True)
def forced_bounds_into(g, lam_b, good, free, r, bound_in, bound_out):
    """:func:`~.bounds.forced_bounds` into `bound_in` and `bound_out` (``nan`` off the free
    candidates), the same formulas: ``base + top_r`` and its swaps at the r-th and
    (r+1)-th largest free weights."""
    n = g.shape[0]
    base = -lam_b
    m = 0
    for j in range(n):
        bound_in[j] = np.nan
        bound_out[j] = np.nan
        if good[j]:
            base += g[j]
        if free[j]:
            m += 1
    if m == 0:
        return
    gf = np.empty(m)
    idx = np.empty(m, dtype=np.int64)
    c = 0
    for j in range(n):
        if free[j]:
            gf[c] = -g[j]
            idx[c] = j
            c += 1
    order = np.argsort(gf, kind="mergesort")  # decreasing g, stable
    top_r = 0.0
    for t in range(min(r, m)):
        top_r += -gf[order[t]]
    rth = -gf[order[r - 1]] if 1 <= r <= m else 0.0
    next_ = -gf[order[r]] if 0 <= r < m else 0.0
    for t in range(m):
        j = idx[order[t]]
        in_top = t < r
        if r >= 1:
            bound_in[j] = base + top_r if in_top else base + top_r - rth + g[j]
        else:
            bound_in[j] = -np.inf
        if m > r:
            bound_out[j] = base + top_r - g[j] + next_ if in_top else base + top_r
        else:
            bound_out[j] = -np.inf


@njit(cache=True)
def child_bounds_into(g, lam_b, good_sum, maybe, r, out):
    """:func:`~.bounds.child_bounds` into `out`: ``good_sum + g[maybe[i]] + top_{r-1}(g[maybe[i+1:]])
    - lam_b``, ``-inf`` where fewer than ``r - 1`` candidates follow ``i``; walks from the end
    keeping the ``r - 1`` largest so far in a sorted buffer."""
    m = maybe.shape[0]
    need = r - 1
    shift = good_sum - lam_b
    if need <= 0:
        for i in range(m):
            out[i] = g[maybe[i]] + shift
        return
    buf = np.empty(need)  # the largest `have` values seen, increasing
    have = 0
    total = 0.0
    for i in range(m - 1, -1, -1):
        v = g[maybe[i]]
        out[i] = v + total + shift if have >= need else -np.inf
        if have < need:
            p = have
            while p > 0 and buf[p - 1] > v:
                buf[p] = buf[p - 1]
                p -= 1
            buf[p] = v
            have += 1
            total += v
        elif v > buf[0]:
            total += v - buf[0]
            p = 0
            while p + 1 < need and buf[p + 1] < v:
                buf[p] = buf[p + 1]
                p += 1
            buf[p] = v


@njit(cache=True)
def lp_weights(x, y_rows, m, A, b, z, lam, g):
    """The end of a compiled LP solve (:meth:`~.lp.CompiledLP.solve`): ``z`` the LP point's
    candidate columns clipped to ``[0, 1]``, ``lam`` the row duals clipped at zero and normalised,
    ``g = lam^T A`` over the `m` active rows. Returns ``(total, lam_b)``: the duals' sum before
    the normalisation (not positive, or not finite: no weights, `lam` and `g` unset) and
    ``lam . b``."""
    n = z.shape[0]
    for j in range(n):
        v = x[j]
        z[j] = 0.0 if v < 0.0 else (1.0 if v > 1.0 else v)
    total = 0.0
    for r in range(m):
        v = y_rows[r]
        lam[r] = v if v > 0.0 else 0.0
        total += lam[r]
    if not (np.isfinite(total) and total > 0.0):
        return total, 0.0
    for j in range(n):
        g[j] = 0.0
    lam_b = 0.0
    for r in range(m):
        lam[r] /= total
        w = lam[r]
        if w != 0.0:
            lam_b += w * b[r]
            for j in range(n):
                g[j] += w * A[r, j]
    return total, lam_b


@njit(cache=True)
def row_values(support_t, offset, z, out):
    """``out = support_t.T @ z - offset`` over the nonzero ``z`` only (an LP point has few:
    the k-ish at 1 and the fractional ones), reading `support_t` (candidates x directions) a
    candidate's row at a time."""
    d = offset.shape[0]
    for r in range(d):
        out[r] = -offset[r]
    for j in range(z.shape[0]):
        zj = z[j]
        if zj != 0.0:
            for r in range(d):
                out[r] += zj * support_t[j, r]


@njit(cache=True)
def violated_into(support_t, offset, z, threshold, values, ids):
    """The separation's scan of every Q-inf row ``t <= H[j] . z - h_c[j]``: `values` its values
    at `z` (:func:`row_values`), `ids` (increasing) the rows whose value is below `threshold`.
    Returns ``(count, smallest value)``."""
    row_values(support_t, offset, z, values)
    d = offset.shape[0]
    count = 0
    smallest = np.inf
    for r in range(d):
        v = values[r]
        if v < smallest:
            smallest = v
        if v < threshold:
            ids[count] = r
            count += 1
    return count, smallest


@njit(cache=True)
def pseudocost_scores(state, z, pc, reliability, tol_int, eps, cand, scores, reliable):
    """The estimates of reliability branching (``bnb.branching.StrongBranching.score``): `cand`
    the free candidates with a fractional ``z`` (increasing), `scores` the product of their
    pseudocost estimates of the bound's decrease in and out (a candidate never measured takes the
    mean of those measured, or 1), `reliable` whether both of its pseudocosts rest on
    `reliability` samples. `pc` is ``(4, n)``: the sums and counts in, then out. Returns the
    number of candidates."""
    nc = 0
    for j in range(state.shape[0]):
        if state[j] == FREE and z[j] > tol_int and z[j] < 1.0 - tol_int:
            cand[nc] = j
            nc += 1
    sum_in = 0.0
    sum_out = 0.0
    n_in = 0
    n_out = 0
    for c in range(nc):
        j = cand[c]
        if pc[1, j] > 0:
            sum_in += pc[0, j] / max(pc[1, j], 1.0)
            n_in += 1
        if pc[3, j] > 0:
            sum_out += pc[2, j] / max(pc[3, j], 1.0)
            n_out += 1
    avg_in = sum_in / n_in if n_in else 1.0
    avg_out = sum_out / n_out if n_out else 1.0
    for c in range(nc):
        j = cand[c]
        mean_in = pc[0, j] / max(pc[1, j], 1.0) if pc[1, j] > 0 else avg_in
        mean_out = pc[2, j] / max(pc[3, j], 1.0) if pc[3, j] > 0 else avg_out
        scores[c] = max(mean_in * (1.0 - z[j]), eps) * max(mean_out * z[j], eps)
        reliable[c] = pc[1, j] >= reliability and pc[3, j] >= reliability
    return nc


@njit(cache=True)
def branching_order(state, z, g, cand, scores, maybe):
    """MAYBE of reliability branching: `cand` by decreasing `scores` (ties in `cand`'s order),
    then the other free candidates in the paper's order (:func:`~.node.lp_order`: larger ``z``,
    then larger ``g``, then index). Returns its length."""
    nc = cand.shape[0]
    order = np.argsort(-scores, kind="mergesort")
    is_cand = np.zeros(state.shape[0], dtype=np.bool_)
    for c in range(nc):
        maybe[c] = cand[order[c]]
        is_cand[cand[c]] = True
    m = nc
    for j in range(state.shape[0]):
        if state[j] != FREE or is_cand[j]:
            continue
        p = m
        while p > nc and _before(z[j], g[j], j, z[maybe[p - 1]], g[maybe[p - 1]], maybe[p - 1]):
            maybe[p] = maybe[p - 1]
            p -= 1
        maybe[p] = j
        m += 1
    return m


@njit(cache=True)
def node_prologue(gstate, state, out):
    """A node taken up: `out` its `state` with the global fixings `gstate` applied. Returns
    ``(ok, r, n_free)``: False when they contradict it (a GOOD fixed out or a BAD fixed in),
    else the candidates still to choose beyond GOOD (``r`` without ``k``: ``-|GOOD|``) and the
    free ones."""
    n_good = 0
    n_free = 0
    for j in range(state.shape[0]):
        s = state[j]
        gs = gstate[j]
        if gs == BAD:
            if s == GOOD:
                return False, 0, 0
            s = BAD
        elif gs == GOOD:
            if s == BAD:
                return False, 0, 0
            s = GOOD
        out[j] = s
        if s == GOOD:
            n_good += 1
        elif s == FREE:
            n_free += 1
    return True, -n_good, n_free


@njit(cache=True)
def rows_upper(A, b, m, sel):
    """``min_r (sum_{i in sel} A[r, i]) - b[r]`` over the `m` rows in the LP: the margin of the set
    `sel` over those rows only, summed in `sel`'s order as :func:`~._simplex_kernel.set_margin`
    sums every row, so an upper bound on the set's margin over all rows, to the last bit."""
    best = np.inf
    for r in range(m):
        acc = A[r, sel[0]]
        for t in range(1, sel.shape[0]):
            acc += A[r, sel[t]]
        v = acc - b[r]
        if v < best:
            best = v
    return best
