"""Compiled swap evaluation of the polish for ``"qinf"`` tables (numba, ``cache=True``).

:func:`swap_margins` fills the same matrix as the numpy loop of
:func:`milpgrasp.solvers.polish.polish_indices` wherever it matters: the margin of every swap
``(o, i)`` whose margin reaches the current one is computed exactly, with the same floating
point operations (``(v_j - H[j, o]) + H[j, i]``, minimised over the rows); a swap that falls
below it is abandoned at the first row that shows so and gets that row's value (still below
the current margin, so it can neither improve nor tie). The rows where the set is weakest
are visited first, so most swaps are abandoned after a few rows. The kernels read the table
row by row (``support[j, :]``), as it is stored, so no transposed copy is made.
"""

import numpy as np
from .._jit import njit

@njit(cache=True)
def set_values(support, offset, sel, out):
    """``out[j] = -offset[j] + sum_t support[j, sel[t]]``, summed in the order of `sel` (as numpy's
    ``-offset + support.T[sel].sum(axis=0)``, to the last bit)."""
    for j in range(support.shape[0]):
        acc = support[j, sel[0]]
        for t in range(1, sel.shape[0]):
            acc += support[j, sel[t]]
        out[j] = -offset[j] + acc


@njit(cache=True)
def swap_margins(support, v, order, outs, ins, margin, out):
    """``out[r, c]`` = margin of ``S - outs[r] + ins[c]`` when it is ``>= margin``, else a value below.

    Every swap starts alive; the rows are visited in `order`, and at each row every live
    swap's running minimum is updated; a swap whose minimum falls below `margin` dies there.
    The weakest rows of the set come first, and they kill most swaps at once.

    Parameters
    ----------
    support : (n_rows, n_candidates) float64
        The table.
    v : (n_rows,) float64
        Per-row values of the current set (offsets included).
    order : (n_rows,) int64
        The rows in the order they are visited (the weakest of `v` first; any permutation
        gives the same result).
    outs, ins : (n_outs,), (n_ins,) int64
        Candidates leaving and entering.
    margin : float
    out : (n_outs, n_ins) float64
    """
    n_rows = v.shape[0]
    n_ins = ins.shape[0]
    n_pairs = outs.shape[0] * n_ins
    alive, col_out, col_in, m = _pair_lists(outs, ins)
    n_alive = n_pairs
    for t in range(n_rows):
        if n_alive == 0:
            break
        j = order[t]
        vj = v[j]
        row = support[j]
        a = 0
        while a < n_alive:
            p = alive[a]
            x = (vj - row[col_out[p]]) + row[col_in[p]]
            if x < m[p]:
                m[p] = x
                if x < margin:  # below: abandoned
                    n_alive -= 1
                    alive[a] = alive[n_alive]
                    continue
            a += 1
    for p in range(n_pairs):
        out[p // n_ins, p % n_ins] = m[p]


@njit(cache=True, fastmath={"nnan", "ninf", "nsz"})
def extremes(support):
    """``(support.max(), -support.min())`` in one pass (a finite table: the flags only let the
    comparisons vectorise; maximum and minimum are exact in any order)."""
    hi = -np.inf
    lo = np.inf
    for j in range(support.shape[0]):
        row = support[j]
        for i in range(row.shape[0]):
            hi = max(hi, row[i])
            lo = min(lo, row[i])
    return hi, -lo


@njit(cache=True)
def _count_at(v, level):
    c = 0
    for j in range(v.shape[0]):
        if v[j] <= level:
            c += 1
    return c


@njit(cache=True)
def _moves(sel, fixed_in, fixed_out, in_set, outs, ins, positions):
    """The swaps' two sides: into `outs` the members of `sel` that may leave (their positions in
    `sel` when `positions`, else the candidates), into `ins` the candidates that may enter, in
    increasing order; returns their counts."""
    in_set[:] = False
    for t in range(sel.shape[0]):
        in_set[sel[t]] = True
    n_out = 0
    for t in range(sel.shape[0]):
        if not fixed_in[sel[t]]:
            outs[n_out] = t if positions else sel[t]
            n_out += 1
    n_in = 0
    for i in range(in_set.shape[0]):
        if not in_set[i] and not fixed_out[i]:
            ins[n_in] = i
            n_in += 1
    return n_out, n_in


@njit(cache=True)
def _pair_lists(outs, ins):
    """Every swap ``(outs[r], ins[c])`` as a pair ``r * len(ins) + c``: ``(alive, leaving, entering,
    running minimum)``, every pair alive with minimum +inf."""
    n_ins = ins.shape[0]
    n_pairs = outs.shape[0] * n_ins
    alive = np.empty(n_pairs, dtype=np.int64)
    leaving = np.empty(n_pairs, dtype=np.int64)
    entering = np.empty(n_pairs, dtype=np.int64)
    for p in range(n_pairs):
        alive[p] = p
        leaving[p] = outs[p // n_ins]
        entering[p] = ins[p % n_ins]
    return alive, leaving, entering, np.full(n_pairs, np.inf)


@njit(cache=True)
def visit_order(v, head=256):
    """The row order of the swap kernels: the `head` weakest rows by value, then the others as
    stored (any permutation gives the same margins; the weakest rows first abandon most swaps)."""
    n = v.shape[0]
    if n <= head:
        return np.argsort(v)
    level = np.partition(v, head - 1)[head - 1]
    weak = np.flatnonzero(v <= level)
    first = weak[np.argsort(v[weak])]
    order = np.empty(n, dtype=np.int64)
    taken = np.zeros(n, dtype=np.bool_)
    for t in range(first.shape[0]):
        order[t] = first[t]
        taken[first[t]] = True
    a = first.shape[0]
    for j in range(n):
        if not taken[j]:
            order[a] = j
            a += 1
    return order


#: Rows every swap is checked on before the survivors are evaluated one at a time.
_HEAD = 32


@njit(cache=True)
def _best_swap(support, v, order, outs, ins, margin, step, out):
    """The best swap (largest margin, then lowest ``(r, c)``): ``(margin, r, c)``.

    `out` as :func:`swap_margins` fills it, except that a swap below ``max(margin, b - step)``,
    `b` the best margin found so far, may be abandoned there too: every swap that could be
    chosen (at least the best when it improves by more than `step`, else at least `margin`)
    gets its exact margin. All swaps are checked on the `_HEAD` weakest rows first; the
    survivors are then finished one at a time, largest running minimum first, so the best
    is found early and raises the bar for the others.
    """
    n_rows = v.shape[0]
    n_ins = ins.shape[0]
    n_pairs = outs.shape[0] * n_ins
    head = min(_HEAD, n_rows)
    alive = np.empty(n_pairs, dtype=np.int64)
    m = np.full(n_pairs, np.inf)
    n_alive = 0
    for p in range(n_pairs):
        o = outs[p // n_ins]
        i = ins[p % n_ins]
        mp = np.inf
        for t in range(head):
            j = order[t]
            x = (v[j] - support[j, o]) + support[j, i]
            if x < mp:
                mp = x
                if x < margin:
                    break
        m[p] = mp
        if mp >= margin:
            alive[n_alive] = p
            n_alive += 1
    live = alive[:n_alive]
    ranked = live[np.argsort(-m[live], kind="mergesort")]
    best = -np.inf
    bp = -1
    bar = margin
    for a in range(n_alive):
        p = ranked[a]
        if m[p] < bar:
            break  # the rest are below too (ranked by running minimum, an upper bound)
        o = outs[p // n_ins]
        i = ins[p % n_ins]
        mp = m[p]
        done = True
        for t in range(head, n_rows):
            j = order[t]
            x = (v[j] - support[j, o]) + support[j, i]
            if x < mp:
                mp = x
                if x < bar:
                    done = False
                    break
        m[p] = mp
        if done and (mp > best or (mp == best and p < bp)):
            best = mp
            bp = p
            bar = max(margin, best - step)
    for p in range(n_pairs):
        out[p // n_ins, p % n_ins] = m[p]
    if bp < 0:
        return -np.inf, -1, -1
    return best, bp // n_ins, bp % n_ins


@njit(cache=True)
def local_search(support, offset, sel, fixed_in, fixed_out, max_swaps, tol, step, margins):
    """The whole swap search of :func:`milpgrasp.solvers.polish.polish_indices` (``"qinf"``, no
    conflicts), compiled: the same swaps, in the same order, as its numpy loop.

    Each step evaluates the swaps with :func:`_best_swap` (rows visited weakest first) and
    takes the one of largest margin when it beats the current margin by more than `step`;
    otherwise the first swap (by position in the set, then by candidate) that keeps the margin
    and has the fewest rows within `tol` of it, when that is fewer than the set's own.

    Parameters
    ----------
    support : (n_rows, n_candidates) float64
    offset : (n_rows,) float64
    sel : (k,) int64
        In/out: the set, sorted; replaced by the polished set (sorted).
    fixed_in, fixed_out : (n_candidates,) bool
        Candidates that never leave, and never enter.
    max_swaps : int
    tol, step : float
        The tie tolerance of the row counts, and the least improvement of an improving swap.
    margins : (2,) float64
        Out: the margins of the starting and of the polished set.

    Returns
    -------
    int
        Swaps accepted.
    """
    n_rows, n_cand = support.shape
    k = sel.shape[0]
    v = np.empty(n_rows)
    set_values(support, offset, sel, v)
    margin = v.min()
    margins[0] = margin
    count = _count_at(v, margin + tol)
    in_set = np.zeros(n_cand, dtype=np.bool_)
    outs = np.empty(k, dtype=np.int64)
    ins = np.empty(n_cand, dtype=np.int64)
    n_swaps = 0
    while n_swaps < max_swaps:
        n_out, n_in = _moves(sel, fixed_in, fixed_out, in_set, outs, ins, False)
        if n_out == 0 or n_in == 0:
            break
        order = visit_order(v)
        swaps = np.empty((n_out, n_in))
        best, br, bc = _best_swap(support, v, order, outs[:n_out], ins[:n_in], margin, step, swaps)
        if not best > margin + step:
            # plateau: same margin, fewer rows at the minimum
            br = -1
            best_count = count
            for r in range(n_out):
                o = outs[r]
                for c in range(n_in):
                    if swaps[r, c] >= margin:
                        i = ins[c]
                        cnt = 0
                        for t in range(n_rows):  # weakest first: the count reaches the bar soonest
                            j = order[t]
                            if (v[j] - support[j, o]) + support[j, i] <= margin + tol:
                                cnt += 1
                                if cnt >= best_count:
                                    break  # not fewer: it cannot be chosen
                        if cnt < best_count:
                            best_count = cnt
                            br = r
                            bc = c
            if br < 0:
                break
        o = outs[br]
        for t in range(k):
            if sel[t] == o:
                sel[t] = ins[bc]
        sel.sort()
        set_values(support, offset, sel, v)
        margin = v.min()
        count = _count_at(v, margin + tol)
        n_swaps += 1
    margins[1] = margin
    return n_swaps


#: Rows that abandoned a 2-swap in the full pass, kept to be checked first by the next survivors.
_KILLERS = 16


@njit(cache=True)
def _weakest(base, head, idx, vals):
    """The `head` smallest entries of `base` into `idx` (their rows) and `vals`, smallest first (an
    insertion into a sorted buffer: most rows fail the test against its largest at once)."""
    m = 0
    for j in range(base.shape[0]):
        x = base[j]
        if m < head:
            p = m
            m += 1
        elif x < vals[head - 1]:
            p = head - 1
        else:
            continue
        while p > 0 and vals[p - 1] > x:
            vals[p] = vals[p - 1]
            idx[p] = idx[p - 1]
            p -= 1
        vals[p] = x
        idx[p] = j


@njit(cache=True)
def best_pair_swap(columns, v, outs, ins, bar, head, out):
    """The best 2-swap of a set: ``S - {o1, o2} + {i1, i2}`` of largest margin, when above `bar`.

    Every pair of `outs` leaves and every pair of `ins` enters (``C(len(outs), 2) x
    C(len(ins), 2)`` sets). A set's margin is ``min_j (v_j - H[j, o1] - H[j, o2]) + H[j, i1] +
    H[j, i2]``, and a set is abandoned at the first row at or below the level: `bar`, then the
    best margin found so far (only a strictly larger one replaces it, so ties go to the first
    set in order: leaving pairs, then entering pairs, by position). For each leaving pair the
    `head` weakest rows of ``v - H[:, o1] - H[:, o2]`` are copied (entering candidate by row);
    an entering ``i1`` whose bound over them with the largest partner entry of each row is at or
    below the level is skipped with all its partners, the other pairs are checked on these rows,
    then on the last :data:`_KILLERS` rows that abandoned a set in the full pass, then on every
    row. The table is read by candidate (`columns`, its transpose), so that each pass over a
    set's rows reads two contiguous columns: read by row, the full passes of the survivors
    fetched two cache lines a row and took most of the time (1.3-1.6 ms a call at 3,000 rows,
    against 0.9 by columns).

    Parameters
    ----------
    columns : (n_candidates, m) float64
        The table by candidate: ``columns[i, j] = H[j, i]`` for the ``n_rows = len(v)`` first
        entries of each row (``m >= n_rows``: a buffer that grows with the table may be wider).
    v : (n_rows,) float64
        Per-row values of the current set (offsets included).
    outs : (n_outs,) int64
        Candidates that may leave (members of the set).
    ins : (n_ins,) int64
        Candidates that may enter (not in the set).
    bar : float
        Only a set of margin above it is returned.
    head : int
        Rows of the small copy.
    out : (4,) int64
        Out: ``o1, o2, i1, i2`` of the best set (``-1`` when none beats `bar`).

    Returns
    -------
    float
        The best set's margin (``-inf`` when none beats `bar`).
    """
    n_rows = v.shape[0]
    n_outs = outs.shape[0]
    n_ins = ins.shape[0]
    head = min(head, n_rows)
    base = np.empty(n_rows)
    small = np.empty((n_ins, head))
    small_base = np.empty(head)
    rows = np.empty(head, dtype=np.int64)
    top = np.empty(head)
    killers = np.zeros(_KILLERS, dtype=np.int64)
    n_killers = 0
    slot = 0
    best = -np.inf
    out[:] = -1
    for a in range(n_outs):
        oa = outs[a]
        col_a = columns[oa]
        for b in range(a + 1, n_outs):
            ob = outs[b]
            col_b = columns[ob]
            for j in range(n_rows):
                base[j] = (v[j] - col_a[j]) - col_b[j]
            _weakest(base, head, rows, small_base)
            for t in range(head):
                top[t] = -np.inf
            for c in range(n_ins):
                col = columns[ins[c]]
                for t in range(head):
                    x = col[rows[t]]
                    small[c, t] = x
                    top[t] = max(top[t], x)
            for c in range(n_ins):
                level = max(bar, best)
                bound = np.inf  # over every partner: the largest entry of each row
                for t in range(head):
                    x = (small_base[t] + small[c, t]) + top[t]
                    if x < bound:
                        bound = x
                        if x <= level:
                            break
                if bound <= level:
                    continue
                sc = small[c]
                ic = ins[c]
                col_c = columns[ic]
                for d in range(c + 1, n_ins):
                    level = max(bar, best)
                    sd = small[d]
                    mp = np.inf
                    for t in range(head):
                        x = (small_base[t] + sc[t]) + sd[t]
                        if x < mp:
                            mp = x
                            if x <= level:
                                break
                    if mp <= level:
                        continue
                    id_ = ins[d]
                    col_d = columns[id_]
                    for q in range(n_killers):
                        j = killers[q]
                        x = (base[j] + col_c[j]) + col_d[j]
                        if x < mp:
                            mp = x
                            if x <= level:
                                break
                    if mp <= level:
                        continue
                    for j in range(n_rows):
                        x = (base[j] + col_c[j]) + col_d[j]
                        if x < mp:
                            mp = x
                            if x <= level:
                                killers[slot] = j
                                slot = (slot + 1) % _KILLERS
                                n_killers = min(n_killers + 1, _KILLERS)
                                break
                    if mp > level:
                        best = mp
                        out[0] = oa
                        out[1] = ob
                        out[2] = ic
                        out[3] = id_
    return best


@njit(cache=True)
def _max_values(support, offset, sel, v):
    """``v[j] = max_t (support[j, sel[t]] - offset[j])``: the ``"q1"`` row values of `sel` (exact in any order)."""
    for j in range(v.shape[0]):
        best = -np.inf
        for t in range(sel.shape[0]):
            best = max(best, support[j, sel[t]] - offset[j])
        v[j] = best


@njit(cache=True)
def local_search_max(support, offset, sel, fixed_in, fixed_out, max_swaps):
    """The whole swap search of :func:`milpgrasp.solvers.polish.polish_indices` on a ``"q1"`` table
    (no conflicts), compiled: the same swaps, in the same order, as its numpy loop.

    A swap's row value is ``max(g[j, i], b_o[j])``, ``g = support - offset[:, None]`` and ``b_o`` the
    row maxima of ``S - o`` (from the per-row top two of the set); maxima and minima are exact in any
    order, so every margin is the numpy loop's to the bit. The rows are visited weakest first, each
    for every live swap (the table is read as stored), and a swap dies at the first row below the
    current margin (it can neither improve nor tie). The swap of largest margin (the first by
    position in the set, then by candidate) is taken when it beats the margin by more than
    ``1e-12 * scale``; otherwise the first that keeps it with the fewest rows within ``1e-9 * scale``
    of it, when that is fewer than the set's own (``scale = max(1, |g|)``, the numpy loop's).

    Parameters
    ----------
    support : (n_rows, n_candidates) float64
    offset : (n_rows,) float64
    sel : (k,) int64
        In/out: the set, sorted; replaced by the polished set (sorted).
    fixed_in, fixed_out : (n_candidates,) bool
    max_swaps : int

    Returns
    -------
    int
        Swaps accepted.
    """
    n_rows, n_cand = support.shape
    k = sel.shape[0]
    scale = 1.0
    for j in range(n_rows):
        for i in range(n_cand):
            scale = max(scale, abs(support[j, i] - offset[j]))
    tol = 1e-9 * scale
    step = 1e-12 * scale
    v = np.empty(n_rows)
    _max_values(support, offset, sel, v)
    margin = v.min()
    count = _count_at(v, margin + tol)
    in_set = np.zeros(n_cand, dtype=np.bool_)
    outs = np.empty(k, dtype=np.int64)
    ins = np.empty(n_cand, dtype=np.int64)
    first = np.empty(n_rows)
    second = np.empty(n_rows)
    top = np.empty(n_rows, dtype=np.int64)
    n_swaps = 0
    while n_swaps < max_swaps:
        n_out, n_in = _moves(sel, fixed_in, fixed_out, in_set, outs, ins, True)  # (positions leave)
        if n_out == 0 or n_in == 0:
            break
        for j in range(n_rows):  # the per-row top two (the first position at the maximum; ties kept)
            first[j] = -np.inf
            second[j] = -np.inf  # (k = 1: the set without its one member, below every entry)
            top[j] = -1
            for t in range(k):
                x = support[j, sel[t]] - offset[j]
                if x > first[j]:
                    second[j] = first[j]
                    first[j] = x
                    top[j] = t
                elif x > second[j]:
                    second[j] = x
        order = visit_order(v)  # (the weakest rows first; any order gives the same margins)
        n_pairs = n_out * n_in
        alive, pair_out, pair_in, m = _pair_lists(outs[:n_out], ins[:n_in])  # (a position leaves)
        n_alive = n_pairs
        for t in range(n_rows):
            if n_alive == 0:
                break
            j = order[t]
            row = support[j]
            off = offset[j]
            hi = first[j]
            lo = second[j]
            at = top[j]
            a = 0
            while a < n_alive:
                q = alive[a]
                x = max(row[pair_in[q]] - off, lo if pair_out[q] == at else hi)
                if x < m[q]:
                    m[q] = x
                    if x < margin:  # below: abandoned
                        n_alive -= 1
                        alive[a] = alive[n_alive]
                        continue
                a += 1
        best = -np.inf
        bq = -1
        for q in range(n_pairs):  # (the first of the largest, as numpy's argmax)
            if m[q] >= margin and m[q] > best:
                best = m[q]
                bq = q
        if not best > margin + step:
            bq = -1
            best_count = count
            for q in range(n_pairs):
                if m[q] >= margin:
                    p = pair_out[q]
                    i = pair_in[q]
                    cnt = 0
                    for t in range(n_rows):
                        j = order[t]
                        if max(support[j, i] - offset[j], second[j] if top[j] == p else first[j]) <= margin + tol:
                            cnt += 1
                            if cnt >= best_count:
                                break
                    if cnt < best_count:
                        best_count = cnt
                        bq = q
            if bq < 0:
                break
        sel[outs[bq // n_in]] = ins[bq % n_in]
        sel.sort()
        _max_values(support, offset, sel, v)
        margin = v.min()
        count = _count_at(v, margin + tol)
        n_swaps += 1
    return n_swaps
