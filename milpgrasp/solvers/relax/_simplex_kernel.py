"""Compiled bounded dual simplex for the node LP of the relaxation kit (numba, ``cache=True``).

The LP (:class:`~.lp.CardinalityLP`'s model) over the structural columns ``x = (z, t)``::

    maximise  t
    s.t.      sum_i z_i = k                              (the cardinality row)
              -a_r . z + t + s_r = -b_r,  s_r >= 0       (one row per active t row)
              lo <= z <= hi,  t free

A basis is kept in a small form: the basic structural columns ``S`` (``t`` always among
them) and the *tight* rows ``T`` (nonbasic slack); every other row's slack is basic.
``|S| = |T| + 1`` (the cardinality row is always tight), and the basis matrix reduces to
the kernel ``K = M[card + T, S]``, a few dozen square at most, factorised afresh at every
iteration (no drift). The nonbasic ``z`` sit at a bound (``at_up``). The duals ``y`` solve
``K^T y = e_t``; they depend only on the basis, so a change of bounds (a node) keeps a
basis dual feasible once the boxed ``z`` are flipped to the bound their reduced cost asks
for, and the dual simplex re-optimises from there: the most violated bound or row leaves,
the entering column comes from a bound-flipping ratio test (Harris's among the last).

A failure (a singular kernel, a tight row's dual below zero, the iteration limit) is
reported; the caller (:class:`~.lp.CompiledLP`) then retries from a cold basis and last
from HiGHS. The search only ever uses the duals through the Lagrangian bound, which is
valid for any nonnegative weights, so an inexact answer can weaken a bound but never
invalidate it.
"""

import numpy as np

from ..._jit import njit

__all__ = ["OPTIMAL", "SINGULAR", "DUAL_INFEASIBLE", "PRIMAL_INFEASIBLE", "ITERATION_LIMIT", "dual_simplex"]

OPTIMAL, SINGULAR, DUAL_INFEASIBLE, PRIMAL_INFEASIBLE, ITERATION_LIMIT = 0, 1, 2, 3, 4

_PIVOT_SMALL = 1e-11  # a kernel pivot below this (relative to the column) is singular


@njit(cache=True)
def _factor(K, nb, piv):
    """In-place LU of ``K[:nb, :nb]`` with partial pivoting (``P K = L U``); False if singular."""
    for c in range(nb):
        p = c
        best = abs(K[c, c])
        for r in range(c + 1, nb):
            v = abs(K[r, c])
            if v > best:
                best = v
                p = r
        if best <= _PIVOT_SMALL:
            return False
        piv[c] = p
        if p != c:
            for cc in range(nb):
                tmp = K[c, cc]
                K[c, cc] = K[p, cc]
                K[p, cc] = tmp
        d = K[c, c]
        for r in range(c + 1, nb):
            f = K[r, c] / d
            K[r, c] = f
            if f != 0.0:
                for cc in range(c + 1, nb):
                    K[r, cc] -= f * K[c, cc]
    return True


@njit(cache=True)
def _solve(K, nb, piv, rhs):
    """``K x = rhs`` in place, from :func:`_factor`'s LU."""
    for c in range(nb):
        p = piv[c]
        if p != c:
            tmp = rhs[c]
            rhs[c] = rhs[p]
            rhs[p] = tmp
    for r in range(nb):
        acc = rhs[r]
        for c in range(r):
            acc -= K[r, c] * rhs[c]
        rhs[r] = acc
    for r in range(nb - 1, -1, -1):
        acc = rhs[r]
        for c in range(r + 1, nb):
            acc -= K[r, c] * rhs[c]
        rhs[r] = acc / K[r, r]


@njit(cache=True)
def _solve_t(K, nb, piv, rhs):
    """``K^T y = rhs`` in place, from :func:`_factor`'s LU (``K^T = U^T L^T P``)."""
    for r in range(nb):
        acc = rhs[r]
        for c in range(r):
            acc -= K[c, r] * rhs[c]
        rhs[r] = acc / K[r, r]
    for r in range(nb - 1, -1, -1):
        acc = rhs[r]
        for c in range(r + 1, nb):
            acc -= K[c, r] * rhs[c]
        rhs[r] = acc
    for c in range(nb - 1, -1, -1):
        p = piv[c]
        if p != c:
            tmp = rhs[c]
            rhs[c] = rhs[p]
            rhs[p] = tmp


@njit(cache=True)
def _activities(AT, m, x, act):
    """``act[r] = a_r . z`` for the active rows, from the rows transposed (`AT`, a column's
    coefficients contiguous), summed over the nonzero ``z`` only (an LP point has few; a zero
    term adds nothing) in increasing column order: for each row the same sum as a row's loop
    over its columns, to the last bit."""
    for r in range(m):
        act[r] = 0.0
    for j in range(AT.shape[0]):
        xj = x[j]
        if xj != 0.0:
            for r in range(m):
                act[r] += AT[j, r] * xj


@njit(cache=True)
def _axpy(w, A, r, out):
    """``out += w * A[r]`` (a product then a sum per entry, as the column loops it replaces)."""
    for j in range(out.shape[0]):
        out[j] += w * A[r, j]


@njit(cache=True)
def _axpy_neg(w, A, r, out):
    """``out -= w * A[r]``."""
    for j in range(out.shape[0]):
        out[j] -= w * A[r, j]


@njit(cache=True)
def dual_simplex(A, AT, b, m, lo, hi, k, cols, rows, nb, at_up, max_iter, ptol, dtol, x, y_rows):
    """Re-optimise the LP from the basis ``(cols[:nb], rows[:nb-1], at_up)``, updated in place.

    Parameters
    ----------
    A : (capacity, n) float64
        Row coefficients ``a_r``; rows ``0 .. m-1`` are active.
    AT : (n, capacity) float64
        The same coefficients transposed (the row activities read them a column at a time).
    b : (capacity,) float64
        Row offsets ``b_r``.
    m : int
        Active rows.
    lo, hi : (n,) float64
        Bounds of ``z``.
    k : float
        Right-hand side of the cardinality row.
    cols : (n + 1,) int64
        Basic structural columns (``n`` is ``t``), first `nb` used.
    rows : (n + 1,) int64
        Tight rows (indices into `A`), first ``nb - 1`` used.
    nb : int
        Size of the kernel.
    at_up : (n,) bool
        Nonbasic ``z`` at their upper bound.
    max_iter : int
    ptol, dtol : float
        Primal and dual feasibility tolerances.
    x : (n + 1,) float64
        Out: the primal point ``(z, t)``.
    y_rows : (capacity,) float64
        Out: the duals of the active rows (zero off the tight rows).

    Returns
    -------
    (status, nb, iterations)
    """
    n = A.shape[1]
    size = n + 1
    K = np.empty((size, size))
    piv = np.empty(size, dtype=np.int64)
    y = np.empty(size)
    rhs = np.empty(size)
    beta = np.empty(n)
    beta_s = np.empty(size)
    d = np.empty(n)
    is_basic = np.zeros(size, dtype=np.bool_)
    tight = np.zeros(m, dtype=np.bool_)
    act = np.empty(m)
    zprev = np.empty(n)
    moved = np.empty(n, dtype=np.int64)
    cand = np.empty(size + n, dtype=np.int64)
    cand_rate = np.empty(size + n)
    cand_ratio = np.empty(size + n)
    cand_span = np.empty(size + n)
    for it in range(max_iter + 1):
        is_basic[:] = False
        for q in range(nb):
            is_basic[cols[q]] = True
        tight[:] = False
        for i in range(nb - 1):
            tight[rows[i]] = True
        # the kernel: row 0 the cardinality row, row i the tight row rows[i-1]
        for q in range(nb):
            c = cols[q]
            K[0, q] = 0.0 if c == n else 1.0
            for i in range(1, nb):
                K[i, q] = 1.0 if c == n else -A[rows[i - 1], c]
        if not _factor(K, nb, piv):
            return SINGULAR, nb, it
        # duals: K^T y = c_S (the objective is t)
        for q in range(nb):
            y[q] = 1.0 if cols[q] == n else 0.0
        _solve_t(K, nb, piv, y)
        for i in range(1, nb):
            if y[i] < -dtol:
                return DUAL_INFEASIBLE, nb, it
        # reduced costs of the nonbasic z, and the flips that make them dual feasible (summed a
        # row at a time over every column: for each z the same terms in the same order)
        for j in range(n):
            d[j] = -y[0]
        for i in range(1, nb):
            _axpy(y[i], A, rows[i - 1], d)
        for j in range(n):
            if is_basic[j]:
                continue
            dj = d[j]
            if lo[j] < hi[j]:
                if dj > dtol:
                    at_up[j] = True
                elif dj < -dtol:
                    at_up[j] = False
        # primal: nonbasic z at their bounds, the basic columns from the kernel
        for j in range(n):
            if not is_basic[j]:
                x[j] = hi[j] if at_up[j] else lo[j]
        acc = k
        for j in range(n):
            if not is_basic[j]:
                acc -= x[j]
        rhs[0] = acc
        n_nz = 0  # the nonbasic z away from zero (a zero term adds nothing: the same sums)
        for j in range(n):
            if not is_basic[j] and x[j] != 0.0:
                moved[n_nz] = j
                n_nz += 1
        for i in range(1, nb):
            r = rows[i - 1]
            acc = -b[r]
            for c in range(n_nz):
                j = moved[c]
                acc += A[r, j] * x[j]
            rhs[i] = acc
        _solve(K, nb, piv, rhs)
        for q in range(nb):
            x[cols[q]] = rhs[q]
        t = x[n]
        # row activities a_r . z: updated over the columns that moved, recomputed from
        # scratch at the start, every 32 iterations, when many moved, and before an optimum
        n_moved = 0
        for j in range(n):
            if x[j] != zprev[j]:
                moved[n_moved] = j
                n_moved += 1
        fresh = it == 0 or it % 32 == 0 or 3 * n_moved > n
        if fresh:
            _activities(AT, m, x, act)
        else:
            # a column at a time (contiguous in AT): for each row the same terms in the same order
            for c in range(n_moved):
                j = moved[c]
                dx = x[j] - zprev[j]
                for r in range(m):
                    act[r] += AT[j, r] * dx
        for j in range(n):
            zprev[j] = x[j]
        # the leaving variable: the largest violation of a basic z's bound or of a row
        for attempt in range(2):
            worst = ptol
            leave_col = -1
            leave_row = -1
            delta = 0
            for q in range(nb):
                c = cols[q]
                if c == n:
                    continue
                if lo[c] - x[c] > worst:
                    worst = lo[c] - x[c]
                    leave_col, leave_row, delta = q, -1, 1
                elif x[c] - hi[c] > worst:
                    worst = x[c] - hi[c]
                    leave_col, leave_row, delta = q, -1, -1
            for r in range(m):
                if tight[r]:
                    continue
                viol = t + b[r] - act[r]
                if viol > worst:
                    worst = viol
                    leave_col, leave_row, delta = -1, r, 1
            if leave_col >= 0 or leave_row >= 0 or fresh:
                break
            _activities(AT, m, x, act)  # an optimum is claimed on fresh activities only
            fresh = True
        if leave_col < 0 and leave_row < 0:
            y_rows[:m] = 0.0
            for i in range(1, nb):
                y_rows[rows[i - 1]] = y[i]
            return OPTIMAL, nb, it
        if it == max_iter:
            break
        # the pivot row: the rate of change of the leaving variable per nonbasic column
        if leave_col >= 0:
            for q in range(nb):
                rhs[q] = 0.0
            rhs[leave_col] = 1.0
            _solve_t(K, nb, piv, rhs)
            for j in range(n):
                beta[j] = -rhs[0]
            for i in range(1, nb):
                _axpy(rhs[i], A, rows[i - 1], beta)
            for i in range(1, nb):
                beta_s[i] = -rhs[i]
        else:
            p = leave_row
            for q in range(nb):
                c = cols[q]
                rhs[q] = 1.0 if c == n else -A[p, c]
            _solve_t(K, nb, piv, rhs)
            for j in range(n):
                beta[j] = A[p, j] + rhs[0]
            for i in range(1, nb):
                _axpy_neg(rhs[i], A, rows[i - 1], beta)
            for i in range(1, nb):
                beta_s[i] = rhs[i]
        # bound-flipping ratio test: the candidates by their ratio |d_j| / rate_j; a boxed z
        # whose breakpoint still leaves the leaving variable infeasible once it flips is
        # passed (it moves to its other bound; the reduced costs at the next iteration flip
        # it), the first one that would not is the entering column, chosen (Harris) as the
        # largest pivot among those within the relaxed tolerance of its ratio
        big = 0.0
        for j in range(n):
            if not is_basic[j] and lo[j] < hi[j]:
                big = max(big, abs(beta[j]))
        for i in range(1, nb):
            big = max(big, abs(beta_s[i]))
        ptiny = 1e-9 * max(1.0, big)
        nc = 0
        for j in range(n):
            if is_basic[j] or lo[j] == hi[j]:
                continue
            sig = -1.0 if at_up[j] else 1.0
            rate = delta * beta[j] * sig
            if rate > ptiny:
                cand[nc] = j
                cand_rate[nc] = rate
                cand_ratio[nc] = abs(d[j]) / rate
                cand_span[nc] = hi[j] - lo[j]
                nc += 1
        for i in range(1, nb):
            rate = delta * beta_s[i]
            if rate > ptiny:
                cand[nc] = -i  # a tight row's slack
                cand_rate[nc] = rate
                cand_ratio[nc] = max(y[i], 0.0) / rate
                cand_span[nc] = np.inf
                nc += 1
        if nc == 0:
            return PRIMAL_INFEASIBLE, nb, it
        order = np.argsort(cand_ratio[:nc])
        slope = worst
        first = nc - 1
        for o in range(nc):
            c = order[o]
            slope -= cand_rate[c] * cand_span[c]
            if not slope > 0.0:
                first = o
                break
        # Harris among the candidates from `first` on: the largest pivot within the
        # relaxed ratio bound
        theta = np.inf
        for o in range(first, nc):
            c = order[o]
            theta = min(theta, cand_ratio[c] + dtol / cand_rate[c])
        enter_col = -1
        enter_slack = -1
        best = 0.0
        for o in range(first, nc):
            c = order[o]
            if cand_ratio[c] > theta:
                break
            if cand_rate[c] > best:
                best = cand_rate[c]
                if cand[c] >= 0:
                    enter_col, enter_slack = cand[c], -1
                else:
                    enter_col, enter_slack = -1, -cand[c]
        for o in range(first):
            c = order[o]
            at_up[cand[c]] = not at_up[cand[c]]  # passed: to its other bound
        # the basis change
        if leave_col >= 0:
            c = cols[leave_col]
            at_up[c] = delta < 0  # it leaves at the bound it violated
            if enter_col >= 0:
                cols[leave_col] = enter_col
            else:
                nb -= 1
                cols[leave_col] = cols[nb]
                rows[enter_slack - 1] = rows[nb - 1]
        else:
            if enter_col >= 0:
                cols[nb] = enter_col
                rows[nb - 1] = leave_row
                nb += 1
            else:
                rows[enter_slack - 1] = leave_row
    return ITERATION_LIMIT, nb, max_iter


@njit(cache=True)
def set_margin(support_t, offset, sel, work):
    """``min(support_t[sel].sum(axis=0) - offset)``, summed in the order of `sel` as numpy's
    axis-0 sum of the rows is, to the last bit."""
    d = offset.shape[0]
    for r in range(d):
        work[r] = support_t[sel[0], r]
    for t in range(1, sel.shape[0]):
        j = sel[t]
        for r in range(d):
            work[r] += support_t[j, r]
    best = np.inf
    for r in range(d):
        v = work[r] - offset[r]
        if v < best:
            best = v
    return best


# the node steps around the LP (a part of this module's compile cache)
from ._node_kernels import (child_bounds_into, fix_by_bounds, forced_bounds_into, lagrangian_state,  # noqa: E402,F401
                            branching_order, lp_rounding_into, lp_weights, node_prologue, prune_mask, pseudocost_scores,
                            root_duals_min, row_values, rows_upper, violated_into)
