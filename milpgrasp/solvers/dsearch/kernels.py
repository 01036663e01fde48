"""The compiled per-node work of the direction search (numba, ``cache=True``).

One call of :func:`search_slice` runs the depth-first search at a fixed level for at most
``budget`` node evaluations and returns; all of its state lives in preallocated arrays
(:class:`~milpgrasp.solvers.dsearch.search.LevelSearch` owns them), so the next call
resumes where this one stopped. The driver checks the clock, Ctrl-C and the other process
between calls.

Array conventions (``m`` directions, ``n`` candidates)
------------------------------------------------------
``rows``     (m, n) float64, the support table (row j = direction j);
``cols``     (n, m) float64, its transpose (one candidate's column, contiguous);
``order``    (m, n) int32, each row's candidates by decreasing value;
``partner``  (m,) int64, the row whose positive support is disjoint from row j's (the
             antipodal direction for frictionless contacts), or -1;
``status``   (n,) int8, FREE / SELECTED / EXCLUDED;
``ist``      int64 scalars of the search (see the ``I_*`` indices).

Stack: level ``d`` is a branched node; ``brow[d]`` its direction, ``children[d, :nch[d]]``
its live children (candidates of that row in decreasing value) and ``chi[d]`` the child
whose subtree is being searched. Child ``t`` selects ``children[d, t]`` with
``children[d, :t]`` excluded, so the children partition the node's sets.
"""

import numpy as np
from ..._jit import njit

from .codes import (  # noqa: F401  (module globals: numba compiles them in as constants)
    BUDGET,
    EXCLUDED,
    EXHAUSTED,
    FOUND,
    FREE,
    I_EXPAND,
    I_KILL,
    I_LPOK,
    I_NODES,
    I_NSEL,
    I_PAIR_CUTS,
    I_SP,
    LPCHECK,
    N_IST,
    N_KILLERS,
    N_PACK,
    N_TIGHT,
    SELECTED,
)


@njit(cache=True)
def _select(p, sign, cols, status, cur, metc, thr, ist, q1):
    col = cols[p]
    m = col.shape[0]
    if sign > 0:
        status[p] = SELECTED
        ist[I_NSEL] += 1
        if q1:
            for j in range(m):
                if col[j] >= thr[j]:
                    metc[j] += 1
        else:
            for j in range(m):
                cur[j] += col[j]
    else:
        status[p] = FREE
        ist[I_NSEL] -= 1
        if q1:
            for j in range(m):
                if col[j] >= thr[j]:
                    metc[j] -= 1
        else:
            for j in range(m):
                cur[j] -= col[j]


@njit(cache=True)
def _remember(j, killers, ist):
    for t in range(N_KILLERS):
        if killers[t] == j:
            return
    killers[ist[I_KILL] % N_KILLERS] = j
    ist[I_KILL] += 1


@njit(cache=True)
def _leaf_alive(col, cur, thr, killers, ist):
    """Q∞: whether the complete set of the selected candidates and `col`'s reaches the level on
    every row (``cur + col >= thr``, the sums the select would form); the recent killers are
    tried first, and the row that fails is remembered as one."""
    m = col.shape[0]
    for t in range(N_KILLERS):
        j = killers[t]
        if 0 <= j < m and cur[j] + col[j] < thr[j]:
            return False
    for j in range(m):
        if cur[j] + col[j] < thr[j]:
            _remember(j, killers, ist)
            return False
    return True


@njit(cache=True)
def _row_prefix(j, r, rows, order, status, prefix):
    """prefix[j, q] = sum of the q largest free entries of row j, q = 0..r; False if < r free."""
    n = rows.shape[1]
    prefix[j, 0] = 0.0
    cnt = 0
    t = 0
    s = 0.0
    while cnt < r and t < n:
        i = order[j, t]
        t += 1
        if status[i] == FREE:
            s += rows[j, i]
            cnt += 1
            prefix[j, cnt] = s
    return cnt == r


@njit(cache=True)
def _pair_alive(j, jp, r, need_j, need_jp, prefix, slack):
    """Joint test of two rows with disjoint positive supports: q of the r contacts serve j."""
    for q in range(r + 1):
        if prefix[j, q] >= need_j - slack and prefix[jp, r - q] >= need_jp - slack:
            return True
    return False


@njit(cache=True)
def _live_children(j, r, need, rows, order, status, slack, out):
    """Fill `out` with row j's live children (free candidates, decreasing value); their count.

    Child t (the t-th free entry) lives when its entry plus the next r - 1 free entries
    of the row can meet the need, the others being excluded.
    """
    n = rows.shape[1]
    # the free entries of the row in decreasing order, into `out` (indices)
    f = 0
    for t in range(n):
        i = order[j, t]
        if status[i] == FREE:
            out[f] = i
            f += 1
    window = 0.0
    for t in range(min(r, f)):
        window += rows[j, out[t]]
    live = 0
    for t in range(f - r + 1):
        if window < need - slack:
            break
        live += 1
        if t + r < f:
            window += rows[j, out[t + r]] - rows[j, out[t]]
    return live


@njit(cache=True)
def _count_live(j, w, need, limit, rows, order, status, vals):
    """Row j's live children with windows of `w` free entries, counted up to limit + 1."""
    n = rows.shape[1]
    f = 0
    window = 0.0
    live = 0
    for t in range(n):
        i = order[j, t]
        if status[i] != FREE:
            continue
        v = rows[j, i]
        vals[f] = v
        f += 1
        if f <= w:
            window += v
            if f == w:
                if window < need:
                    return 0
                live = 1
                if live > limit:
                    break
        else:
            window += v - vals[f - 1 - w]
            if window < need:
                break
            live += 1
            if live > limit:
                break
    return live


@njit(cache=True)
def _evaluate_qinf(rows, cols, order, partner, off, k, level, slack, status, cur, thr, prefix, killers, brow, nch,
                   chi, children, ist, found, use_pairs, nonneg, wsize):
    """-1: dead; 1: found (a complete set reaching the level, in `found`); 0: branched.

    ``wsize[j]``: how many of the r contacts to come can add to row j (-1: row met). It is
    r, or with an antipodal partner the most the partner's need leaves to row j.

    A node with one contact left is branched on its complete sets directly: each free
    candidate's column is tested on every row (:func:`_leaf_alive`, the recent killers
    first), and the children are those that reach the level (dead when none does). The
    top-1 test of every row reads each row's first free entry (a random access per row,
    most of the search's time on friction tables of 4,000 rows); the columns are
    contiguous, and a child that reaches the level is found at once.
    """
    m, n = rows.shape
    r = k - ist[I_NSEL]
    if r == 0:
        for j in range(m):
            if cur[j] < level + off[j] - slack:
                _remember(j, killers, ist)
                return -1
        c = 0
        for i in range(n):
            if status[i] == SELECTED:
                found[c] = i
                c += 1
        return 1
    if r == 1:
        # the recent killers first, row by row (contiguous): a candidate below one's need is out
        alive = prefix[m]  # scratch row: 1.0 while the candidate may complete the set
        left = 0
        for i in range(n):
            alive[i] = 1.0 if status[i] == FREE else 0.0
            left += status[i] == FREE
        for t in range(N_KILLERS):
            j = killers[t]
            if j < 0 or j >= m:
                continue
            need = thr[j] - cur[j]
            row = rows[j]
            for i in range(n):
                if alive[i] > 0.0 and row[i] < need:
                    alive[i] = 0.0
                    left -= 1
            if left == 0:
                return -1
        d = ist[I_SP]
        cnt = 0
        for i in range(n):
            if alive[i] > 0.0 and _leaf_alive(cols[i], cur, thr, killers, ist):
                children[d, cnt] = i
                cnt += 1
        if cnt == 0:
            return -1
        brow[d] = -1
        nch[d] = cnt
        chi[d] = -1
        ist[I_SP] = d + 1
        return 0
    # the directions that pruned recently first (most nodes die here)
    for t in range(N_KILLERS):
        j = killers[t]
        if j < 0 or j >= m:
            continue
        if not _row_prefix(j, r, rows, order, status, prefix):
            return -1
        need = level + off[j] - cur[j]
        if prefix[j, r] < need - slack:
            return -1
        jp = partner[j]
        if use_pairs and jp >= 0:
            _row_prefix(jp, r, rows, order, status, prefix)
            if not _pair_alive(j, jp, r, need, level + off[jp] - cur[jp], prefix, slack):
                return -1
    # every row: the top-r test
    for j in range(m):
        need = level + off[j] - cur[j] - slack
        if nonneg[j] and need <= 0.0:
            wsize[j] = -1  # met, and no entry can lower it: it neither prunes nor branches
            continue
        if not _row_prefix(j, r, rows, order, status, prefix):
            return -1
        if prefix[j, r] < need:
            _remember(j, killers, ist)
            return -1
        wsize[j] = r
    # antipodal pairs: q of the r contacts add to row j, the others to its partner
    if use_pairs:
        for j in range(m):
            jp = partner[j]
            if jp <= j or wsize[j] < 0 or wsize[jp] < 0:
                continue
            need_j = level + off[j] - cur[j] - slack
            need_jp = level + off[jp] - cur[jp] - slack
            if nonneg[j] and nonneg[jp]:
                # prefixes grow with q: the largest q the partner allows is the best for row j
                qj = r
                while qj > 0 and prefix[jp, r - qj] < need_jp:
                    qj -= 1
                qjp = r
                while qjp > 0 and prefix[j, r - qjp] < need_j:
                    qjp -= 1
                if prefix[j, qj] < need_j or prefix[jp, qjp] < need_jp:
                    _remember(j, killers, ist)
                    ist[I_PAIR_CUTS] += 1
                    return -1
                wsize[j] = qj
                wsize[jp] = qjp
            elif not _pair_alive(j, jp, r, need_j + slack, need_jp + slack, prefix, slack):
                _remember(j, killers, ist)
                ist[I_PAIR_CUTS] += 1
                return -1
    # the branching row: fewest live children (the parent's row and the killers first, so
    # that the counts stop early), ties to the least slack
    d = ist[I_SP]
    buf = children[d]
    vals = prefix[m]  # scratch row (prefix has m + 1 rows)
    # the tightest rows (least slack with their window) are counted exactly
    cand_rows = np.empty(N_TIGHT, dtype=np.int64)
    cand_slack = np.empty(N_TIGHT)
    n_cand = 0
    for j in range(m):
        if wsize[j] <= 0:
            continue
        sl = prefix[j, wsize[j]] - (level + off[j] - cur[j])
        if n_cand < N_TIGHT or sl < cand_slack[n_cand - 1]:
            pos = n_cand if n_cand < N_TIGHT else N_TIGHT - 1
            while pos > 0 and cand_slack[pos - 1] > sl:
                if pos < N_TIGHT:
                    cand_slack[pos] = cand_slack[pos - 1]
                    cand_rows[pos] = cand_rows[pos - 1]
                pos -= 1
            cand_slack[pos] = sl
            cand_rows[pos] = j
            if n_cand < N_TIGHT:
                n_cand += 1
    best = -1
    best_live = n + 1
    best_slack = np.inf
    for u in range(N_KILLERS + 1 + n_cand):
        if u < N_KILLERS:
            j = killers[u]
        elif u == N_KILLERS:
            j = brow[d - 1] if d > 0 else -1
        else:
            j = cand_rows[u - N_KILLERS - 1]
        if j < 0 or j >= m or wsize[j] <= 0:
            continue
        need = level + off[j] - cur[j] - slack
        live = _count_live(j, wsize[j], need, best_live, rows, order, status, vals)
        if live == 0:
            _remember(j, killers, ist)
            return -1
        sl = prefix[j, wsize[j]] - need
        if live < best_live or (live == best_live and sl < best_slack):
            best_live = live
            best_slack = sl
            best = j
    if best < 0:
        # every direction is met and no entry is negative: any completion reaches the level
        c = 0
        for i in range(n):
            if status[i] == SELECTED:
                found[c] = i
                c += 1
        for i in range(n):
            if c >= k:
                break
            if status[i] == FREE:
                found[c] = i
                c += 1
        return 1
    _live_children(best, wsize[best], level + off[best] - cur[best], rows, order, status, slack, buf)
    brow[d] = best
    nch[d] = best_live
    chi[d] = -1
    ist[I_SP] = d + 1
    return 0


@njit(cache=True)
def _evaluate_q1(rows, order, thr, k, status, metc, killers, brow, nch, chi, children, stamp, ist, found):
    """Q1 at a level: every direction needs one selected candidate at or above its threshold."""
    m, n = rows.shape
    r = k - ist[I_NSEL]
    for t in range(N_KILLERS):
        j = killers[t]
        if j < 0 or j >= m or metc[j] > 0:
            continue
        if r == 0:
            return -1
        alive = False
        for u in range(n):
            i = order[j, u]
            if rows[j, i] < thr[j]:
                break
            if status[i] == FREE:
                alive = True
                break
        if not alive:
            return -1
    pack_rows = np.empty(N_PACK, dtype=np.int64)
    pack_cnt = np.empty(N_PACK, dtype=np.int64)
    n_pack = 0
    best = -1
    best_cnt = n + 1
    for j in range(m):
        if metc[j] > 0:
            continue
        if r == 0:
            _remember(j, killers, ist)
            return -1
        cnt = 0
        for u in range(n):
            i = order[j, u]
            if rows[j, i] < thr[j]:
                break
            if status[i] == FREE:
                cnt += 1
        if cnt == 0:
            _remember(j, killers, ist)
            return -1
        if cnt < best_cnt:
            best_cnt = cnt
            best = j
        if n_pack < N_PACK or cnt < pack_cnt[n_pack - 1]:
            pos = n_pack if n_pack < N_PACK else N_PACK - 1
            while pos > 0 and pack_cnt[pos - 1] > cnt:
                if pos < N_PACK:
                    pack_cnt[pos] = pack_cnt[pos - 1]
                    pack_rows[pos] = pack_rows[pos - 1]
                pos -= 1
            pack_cnt[pos] = cnt
            pack_rows[pos] = j
            if n_pack < N_PACK:
                n_pack += 1
    if best < 0:
        # every direction is met: any completion reaches the level
        c = 0
        for i in range(n):
            if status[i] == SELECTED:
                found[c] = i
                c += 1
        for i in range(n):
            if c >= k:
                break
            if status[i] == FREE:
                found[c] = i
                c += 1
        return 1
    # packing bound: rows whose free good sets are pairwise disjoint each need their own contact
    stamp[n] += 1
    mark = stamp[n]
    picked = 0
    for c in range(n_pack):
        j = pack_rows[c]
        clash = False
        for u in range(n):
            i = order[j, u]
            if rows[j, i] < thr[j]:
                break
            if status[i] == FREE and stamp[i] == mark:
                clash = True
                break
        if clash:
            continue
        for u in range(n):
            i = order[j, u]
            if rows[j, i] < thr[j]:
                break
            if status[i] == FREE:
                stamp[i] = mark
        picked += 1
        if picked > r:
            _remember(j, killers, ist)
            return -1
    d = ist[I_SP]
    c = 0
    for u in range(n):
        i = order[best, u]
        if rows[best, i] < thr[best]:
            break
        if status[i] == FREE:
            children[d, c] = i
            c += 1
    brow[d] = best
    nch[d] = c
    chi[d] = -1
    ist[I_SP] = d + 1
    return 0


@njit(cache=True)
def search_slice(rows, cols, order, partner, off, k, q1, level, slack, budget, status, cur, metc, thr, prefix,
                 killers, brow, nch, chi, children, stamp, ist, found, use_pairs, nonneg, wsize, lp_r, rcount):
    """Run the search at `level` for at most `budget` node evaluations.

    Returns EXHAUSTED (no set of the sub-problem reaches the level: proven), FOUND (a set
    reaching it is in ``found[:k]``; the node is evaluated again on the next call, at the
    level the caller sets then), BUDGET (resume with another call) or LPCHECK: the node
    to evaluate next has at least `lp_r` contacts left to choose (``status`` is that node);
    the caller prunes it (``ist[I_EXPAND] = 0``) or keeps it (``ist[I_LPOK] = 1``) and calls
    again. ``rcount[r]`` counts the nodes evaluated with ``r`` contacts left.
    """
    m, n = rows.shape
    # derived state, rebuilt on entry: the level or the table may have changed
    for j in range(m):
        thr[j] = level + off[j] - slack
        cur[j] = 0.0
        metc[j] = 0
    for i in range(n):
        if status[i] == SELECTED:
            col = cols[i]
            for j in range(m):
                cur[j] += col[j]
                if col[j] >= thr[j]:
                    metc[j] += 1
    count = 0
    while True:
        if ist[I_EXPAND] == 1:
            if count >= budget:
                return BUDGET
            if ist[I_LPOK] == 0 and k - ist[I_NSEL] >= lp_r:
                return LPCHECK
            ist[I_LPOK] = 0
            count += 1
            ist[I_NODES] += 1
            rcount[k - ist[I_NSEL]] += 1
            ist[I_EXPAND] = 0
            if q1:
                res = _evaluate_q1(rows, order, thr, k, status, metc, killers, brow, nch, chi, children, stamp, ist,
                                   found)
            else:
                res = _evaluate_qinf(rows, cols, order, partner, off, k, level, slack, status, cur, thr, prefix,
                                     killers, brow, nch, chi, children, ist, found, use_pairs, nonneg, wsize)
            if res == 1:
                ist[I_EXPAND] = 1
                return FOUND
        sp = ist[I_SP]
        if sp == 0:
            return EXHAUSTED
        d = sp - 1
        c = chi[d]
        if c >= 0:
            p = children[d, c]
            _select(p, -1, cols, status, cur, metc, thr, ist, q1)
            status[p] = EXCLUDED
        c += 1
        if c < nch[d]:
            chi[d] = c
            _select(children[d, c], 1, cols, status, cur, metc, thr, ist, q1)
            ist[I_EXPAND] = 1
        else:
            for t in range(nch[d]):
                status[children[d, t]] = FREE
            ist[I_SP] = d


@njit(cache=True)
def sort_rows(rows):
    """(m, n) int32: each row's candidates by decreasing value (ties by index)."""
    m, n = rows.shape
    out = np.empty((m, n), dtype=np.int32)
    for j in range(m):
        out[j] = np.argsort(-rows[j], kind="mergesort").astype(np.int32)
    return out


@njit(cache=True)
def node_bound(rows, order, off, k, q1, status):
    """:func:`~.search.node_upper_bound` from the sorted rows: each row's r largest free
    entries are the first free ones of its order, so a row costs r entries plus the
    excluded and selected ones before them, not a partition of the whole row."""
    m, n = rows.shape
    sel = np.empty(k + 1, dtype=np.int64)
    n_sel = 0
    n_free = 0
    for i in range(n):
        if status[i] == SELECTED:
            if n_sel <= k:
                sel[n_sel] = i
            n_sel += 1
        elif status[i] == FREE:
            n_free += 1
    r = k - n_sel
    if r < 0 or n_free < r:
        return -np.inf  # an empty node
    best = np.inf
    for j in range(m):
        if q1:  # the largest selected entry, or free one when some are still to choose
            value = -np.inf
            for t in range(n_sel):
                if rows[j, sel[t]] > value:
                    value = rows[j, sel[t]]
            if r > 0:
                for t in range(n):
                    i = order[j, t]
                    if status[i] == FREE:
                        if rows[j, i] > value:
                            value = rows[j, i]
                        break
        else:
            value = 0.0
            for t in range(n_sel):
                value += rows[j, sel[t]]
            taken = 0
            t = 0
            while taken < r:
                i = order[j, t]
                if status[i] == FREE:
                    value += rows[j, i]
                    taken += 1
                t += 1
        value -= off[j]
        if value < best:
            best = value
    return best


@njit(cache=True)
def disjoint_partners(rows, tol):
    """For each row, the row whose positive support is disjoint from its own (-1: none).

    Among the disjoint rows the one covering the most candidates is taken (for frictionless
    contacts, the antipodal direction covers every candidate the row misses). Partners
    are made symmetric: a row keeps a partner only if it is that partner's choice too.
    """
    m, n = rows.shape
    words = (n + 63) // 64
    bits = np.zeros((m, words), dtype=np.uint64)
    count = np.zeros(m, dtype=np.int64)
    for j in range(m):
        for i in range(n):
            if rows[j, i] > tol:
                bits[j, i // 64] |= np.uint64(1) << np.uint64(i % 64)
                count[j] += 1
    best = np.full(m, -1, dtype=np.int64)
    for j in range(m):
        if count[j] == 0:
            continue
        top = -1
        for jj in range(m):
            if jj == j or count[jj] == 0:
                continue
            ok = True
            for w in range(words):
                if bits[j, w] & bits[jj, w]:
                    ok = False
                    break
            if ok and count[jj] > top:
                top = count[jj]
                best[j] = jj
    out = np.full(m, -1, dtype=np.int64)
    for j in range(m):
        jj = best[j]
        if jj >= 0 and best[jj] == j:
            out[j] = jj
    return out
