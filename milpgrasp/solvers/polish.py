"""Polish: a best-improvement swap local search on the max-min objective.

Starting from a ``k``-set, every exchange of one selected candidate ``o`` with one
unselected candidate ``i`` is evaluated at once (vectorised over ``i`` for each ``o``:
``f(S - o + i)`` is ``f(S) - H[:, o] + H[:, i]`` for ``"qinf"``, and for ``"q1"`` the
row maximum without ``o`` comes from the per-row top two of ``S``). The swap with the
largest margin is taken when it raises the margin; otherwise, to walk across plateaus
(several rows tied at the minimum, common on symmetric meshes and with ties in the
table), a swap that keeps the margin and strictly reduces the number of rows at the
minimum is taken. Each accepted swap strictly raises the key ``(margin, -rows at the
minimum)``, so the search cannot cycle; it stops at a local optimum for that key or
after ``max_swaps`` swaps. Ties go to the lowest ``(o, i)`` pair. The margin never goes
down: the final set is re-evaluated from the table and the starting set is kept if
rounding made the search's set worse.

Swaps are screened before they are evaluated in full: for each ``o`` the minimum over
the 48 rows where ``S - o`` is weakest is an upper bound on the margin of every swap
``(o, i)``, and only the swaps whose bound reaches the current margin are evaluated on
every row (the rest can neither improve nor tie). With ``compiled=True`` the same margins are
computed by :func:`._polish_kernel.swap_margins` (numba, ``"qinf"``): each swap is abandoned at
the first row that puts it below the current margin, which gives the same choices; the
true-metric loop, which polishes hundreds of times on tall tables, uses it (there, with nothing
to call back between swaps, the whole search runs compiled: :func:`._polish_kernel.local_search`
for ``"qinf"`` and :func:`._polish_kernel.local_search_max` for ``"q1"``, the same swaps in the
same order).

Conflicts (:attr:`SelectionProblem.conflicts`): a swap ``(o, i)`` is allowed only when
``i`` conflicts with no member of ``S - o``, so a conflict-free start stays conflict-free.
"""

import math
import time

import numpy as np

from .._interrupt import import_deferred
from .._validation import check_int, check_real
from ..report import make_result
from ..result import SelectionResult, Status

__all__ = ["polish_result", "polish_indices"]

_DEFAULT_MAX_SWAPS = 1000
# rows used to screen swaps before evaluating them on every row
_SCREEN_ROWS = 48


def _count_at_min(w, level, tol):
    return (w <= level + tol).sum(axis=-1)


class _Columns:
    """``cols[idx]``: the columns ``idx`` of a table as rows (``support[:, idx].T``), without
    transposing the whole table."""

    def __init__(self, support):
        self.support = support

    def __getitem__(self, idx):
        return self.support[:, idx].T


class _LazyBases:
    """``bases[r] = v - cols[sel[outs[r]]]`` on demand (the plateau step needs only a few)."""

    def __init__(self, v, cols, sel, outs):
        self.v, self.cols, self.sel, self.outs = v, cols, sel, outs

    def __getitem__(self, r):
        return self.v - self.cols[self.sel[self.outs[r]]]


def _readonly(a):
    """`a` as a read-only C-contiguous float64 array (no copy when it is one already): numba
    compiles (and caches) one specialisation per array type, so the kernels always get this one."""
    a = np.ascontiguousarray(a, dtype=np.float64)
    if a.flags.writeable:
        a = a.view()
        a.flags.writeable = False
    return a


def _kernel():
    return import_deferred("milpgrasp.solvers._polish_kernel")


def polish_indices(problem, selected, *, include=(), exclude=(), max_swaps=None, on_improve=None, stop=None,
                   compiled=False, scale=None):
    """Swap local search from `selected`, never moving `include` out or `exclude` in.

    Parameters
    ----------
    problem : SelectionProblem
    selected : (k,) int array_like
        The starting set (it must contain `include` and avoid `exclude`).
    include, exclude : sequence of int, optional
        Candidates that stay in, and candidates that stay out.
    max_swaps : int, optional
        Cap on the number of accepted swaps (default 1000).
    on_improve : callable, optional
        Called with the new margin after each accepted swap.
    stop : callable, optional
        Called before each swap is searched for; when it returns True the search ends with
        the set so far (the branch-and-bound's clock and Ctrl-C).
    compiled : bool, default False
        Evaluate the swaps of a ``"qinf"`` table with the compiled kernel (same result; it
        pays numba's one-time start, about half a second per process); without conflicts,
        `stop` or `on_improve` the whole search runs compiled
        (:func:`._polish_kernel.local_search`). A ``"q1"`` table's search runs compiled whole under the
        same conditions (:func:`._polish_kernel.local_search_max`), else in numpy.
    scale : float, optional
        With `compiled` on a ``"qinf"`` table: ``max(1, support.max(), -support.min())`` when
        the caller knows it (the tolerances are relative to it; the true-metric loop keeps it
        up to date as its table grows), which saves a pass over the table. Default: computed.

    Returns
    -------
    selected : (k,) int ndarray
        Sorted indices of the polished set.
    n_swaps : int
        Swaps accepted.
    """
    max_swaps = _DEFAULT_MAX_SWAPS if max_swaps is None else check_int(max_swaps, "max_swaps", low=0)
    start_sel = problem.check_selection(selected)
    include = np.asarray(include, dtype=np.intp).reshape(-1)
    exclude = np.asarray(exclude, dtype=np.intp).reshape(-1)
    if ((include.size and np.setdiff1d(include, start_sel).size)
            or (exclude.size and np.intersect1d(exclude, start_sel).size)):
        raise ValueError("`selected` must contain every index of `include` and none of `exclude`")
    if stop is not None and stop():  # before the setup: a transposed copy of a big table takes 0.2 s
        return start_sel, 0
    support = problem.support
    n_directions, n_candidates = support.shape
    is_sum = problem.metric == "qinf"
    fixed_in = np.zeros(n_candidates, dtype=bool)
    fixed_in[include] = True
    fixed_out = np.zeros(n_candidates, dtype=bool)
    fixed_out[exclude] = True
    graph = problem.conflict_graph() if problem.has_conflicts else None
    if compiled and not is_sum and graph is None and stop is None and on_improve is None:
        # a "q1" table with nothing to call back between swaps: the whole search compiled, on the table as
        # stored (the same swaps; its margins are exact in any order)
        sel = start_sel.astype(np.int64)
        n_swaps = int(_kernel().local_search_max(_readonly(support), _readonly(problem.offset), sel, fixed_in,
                                                 fixed_out, max_swaps))
        return sel.astype(np.intp), n_swaps
    kernel = _kernel() if compiled and is_sum else None
    # cols[i]: candidate i's contribution (offset folded in for "q1"); the kernel reads the table
    # as stored, cols gives candidate i's column as its row
    if kernel is not None:
        cols = _Columns(_readonly(support))
        offset = _readonly(problem.offset)
        empty = -problem.offset
    elif is_sum:
        cols = np.ascontiguousarray(support.T)
        empty = -problem.offset
    else:
        g = support - problem.offset[:, None]
        cols = np.ascontiguousarray(g.T)
        empty = np.full(n_directions, float(g.min()))

    if kernel is not None:  # the tolerance scale, max(1, |entry|), in one pass (or the caller's)
        scale = max(1.0, *kernel.extremes(cols.support)) if scale is None else check_real(scale, "scale", low=1.0)
    if kernel is not None and graph is None and stop is None and on_improve is None:
        # nothing to call back between swaps: the whole search runs compiled
        sel = start_sel.astype(np.int64)
        margins = np.empty(2)
        n_swaps = int(kernel.local_search(cols.support, offset, sel, fixed_in, fixed_out, max_swaps,
                                          1e-9 * scale, 1e-12 * scale, margins))
        sel = sel.astype(np.intp)
        # a gain above the tie tolerance is far beyond any rounding of the table's own sums;
        # only a search of plateau swaps alone is checked against them
        if n_swaps and margins[1] - margins[0] <= 1e-9 * scale and problem.margin(sel) < problem.margin(start_sel):
            return start_sel, 0
        return sel, n_swaps

    def values(sel):
        if kernel is not None:
            out = np.empty(n_directions)
            kernel.set_values(cols.support, offset, sel.astype(np.int64), out)
            return out
        return empty + cols[sel].sum(axis=0) if is_sum else np.maximum(empty, cols[sel].max(axis=0))

    sel = start_sel.copy()
    v = values(sel)
    margin = float(v.min())
    if kernel is None:
        scale = max(1.0, float(np.abs(cols).max()))
    tol = 1e-9 * scale
    count = int(_count_at_min(v, margin, tol))
    n_swaps = 0
    while n_swaps < max_swaps:
        if stop is not None and stop():
            break
        in_set = np.zeros(n_candidates, dtype=bool)
        in_set[sel] = True
        outs = [p for p in range(sel.size) if not fixed_in[sel[p]]]
        ins = np.flatnonzero(~in_set & ~fixed_out)
        if not outs or ins.size == 0:
            break
        blocked = None
        if graph is not None:
            # hits[i]: members of S in conflict with i; a swap (o, i) is allowed when the
            # only such member, if any, is o
            indptr, indices = graph
            members = np.concatenate([indices[indptr[o] : indptr[o + 1]] for o in sel])
            hits = np.bincount(members, minlength=n_candidates)[ins]
            blocked = []
            for p in outs:
                o_nbrs = np.zeros(n_candidates, dtype=np.int64)
                o_nbrs[indices[indptr[sel[p]] : indptr[sel[p] + 1]]] = 1
                blocked.append(hits - o_nbrs[ins] > 0)
        cand = cols[ins] if kernel is None else None
        if not is_sum:
            block = cols[sel]
            top_pos = np.argmax(block, axis=0)
            first = block.max(axis=0)
            if sel.size > 1:
                second = np.partition(block, sel.size - 2, axis=0)[sel.size - 2]
            else:
                second = empty
        bases = []
        margins = np.empty((len(outs), ins.size))
        if kernel is not None:
            order = kernel.visit_order(v)
            kernel.swap_margins(cols.support, v, order, sel[outs].astype(np.int64), ins.astype(np.int64), margin, margins)
            bases = _LazyBases(v, cols, sel, outs)
        for r, p in enumerate(outs if kernel is None else ()):
            base = v - cols[sel[p]] if is_sum else np.where(top_pos == p, second, first)
            bases.append(base)
            if n_directions > 2 * _SCREEN_ROWS:
                # screen on the rows where the set without p is weakest: the minimum over
                # a subset of rows bounds the swap's margin from above (same arithmetic)
                rows = np.argpartition(base, _SCREEN_ROWS)[:_SCREEN_ROWS]
                sub = cand[:, rows]
                w = sub + base[rows] if is_sum else np.maximum(sub, base[rows])
                upper = w.min(axis=1)
                keep = np.flatnonzero(upper >= margin)
                margins[r] = upper
                if keep.size:
                    w = cand[keep] + base if is_sum else np.maximum(cand[keep], base)
                    margins[r, keep] = w.min(axis=1)
            else:
                w = cand + base if is_sum else np.maximum(cand, base)
                margins[r] = w.min(axis=1)
        if blocked is not None:  # swaps that would create a conflict (both paths)
            for r in range(len(outs)):
                margins[r, blocked[r]] = -np.inf
        flat = int(np.argmax(margins))
        best = float(margins.flat[flat])
        choice = None
        if best > margin + 1e-12 * scale:
            r, c = divmod(flat, ins.size)
            choice = (r, c, best)
        else:
            # plateau: same margin, fewer rows at the minimum
            rr, cc = np.nonzero(margins >= margin)
            best_count = count
            for r in np.unique(rr):
                cs = cc[rr == r]
                base = bases[r]
                if kernel is not None:
                    w = cols[ins[cs]] + base
                elif is_sum:
                    w = cand[cs] + base
                else:
                    w = np.maximum(cand[cs], base)
                cnt = _count_at_min(w, margin, tol)
                j = int(np.argmin(cnt))
                if cnt[j] < best_count:
                    best_count = int(cnt[j])
                    choice = (r, int(cs[j]), float(margins[r, cs[j]]))
        if choice is None:
            break
        r, c, new_margin = choice
        sel = sel.copy()
        sel[outs[r]] = ins[c]
        sel.sort()
        v = values(sel)  # recomputed from scratch: no drift
        margin = float(v.min())
        count = int(_count_at_min(v, margin, tol))
        n_swaps += 1
        if on_improve is not None:
            on_improve(margin)
    if problem.margin(sel) < problem.margin(start_sel):
        return start_sel, 0
    return sel, n_swaps


def polish_result(problem, result, *, max_swaps=None, method=None):
    """Polish a heuristic's :class:`SelectionResult` with the swap local search.

    Parameters
    ----------
    problem : SelectionProblem
        The problem `result` answers.
    result : SelectionResult
        A heuristic result (status HEURISTIC).
    max_swaps : int, optional
        Cap on the number of swaps (default 1000).
    method : str, optional
        The method name of the new result; default ``result.method + "+polish"``.

    Returns
    -------
    SelectionResult
        A new result whose margin is at least ``result.margin``; its history is
        ``result.history`` followed by one entry per accepted swap, and its wall time
        includes the original method's.
    """

    if not isinstance(result, SelectionResult):
        raise TypeError(f"`result` must be a SelectionResult, got {type(result).__name__}")
    if result.status is not Status.HEURISTIC:
        raise ValueError(f"`result` must be a heuristic result to polish, got status {result.status.value}")
    start = time.perf_counter() - result.wall_time
    history = list(result.history)
    incumbent = [result.margin]

    def record(m):
        if m > incumbent[0]:  # plateau swaps keep the margin: not an improvement
            incumbent[0] = m
            history.append((time.perf_counter() - start, m, math.inf))
    sel, n_swaps = polish_indices(
        problem, result.selected, max_swaps=max_swaps,
        on_improve=lambda m: record(m),
    )
    name = method if method is not None else result.method + "+polish"
    message = (result.message + "; " if result.message else "") + f"polished with {n_swaps} swap(s)"
    return make_result(
        problem, sel, method=name, status=Status.HEURISTIC, start_time=start, message=message, history=history,
    )
