"""SATURATE (the paper's Algorithm 2) on a support table (the alpha-relaxed variant: :mod:`milpgrasp.solvers.saturate_relaxed`).

For a set ``S`` the per-direction objectives are ``f_j(S) = agg_{i in S} support[j, i] -
offset[j]`` with ``agg`` the sum (``"qinf"``) or the max (``"q1"``). SATURATE bisects on
a level ``c`` between a lower value (the margin of a set in hand) and an upper value (a
valid bound on the optimum) and, at each level, runs the greedy algorithm on the
truncated objective ``sum_j min(f_j(S), c)`` until exactly ``k`` elements are chosen.
A level is *saturated* when the greedy set reaches ``f_j(S) >= c`` for every ``j``: the
lower value moves up to ``c``, otherwise the upper value moves down to ``c``.

Corrections and choices (see ``docs/errata.md``):

* errata 6: the published implementation returned the last set it tried, even when that
  set failed to saturate. Here every greedy set is evaluated and the best one across all
  levels (and the initial lower-bound set) is returned.
* the upper value is ``min_j`` of the best any ``k``-set can do in row ``j`` (the sum of
  the ``k`` largest entries for ``"qinf"``, the largest entry for ``"q1"``), a valid
  bound for any table, also one with negative entries where "all ``N`` elements" (the
  paper's choice, which assumes monotone objectives) is not;
* the lower value starts at the margin of ``k`` fixed elements (those with the largest
  column sums, ties to the lowest index; the paper takes ``k`` arbitrary ones); the
  bisection then follows the paper (``lb = c`` on success, ``ub = c`` on failure) and
  stops early once the best set found reaches the upper value, or (option ``tol``) the
  interval is narrower than ``tol``;
* once a greedy run saturates its level before ``k`` elements are chosen, the remaining
  picks continue the greedy at the upper value (and beyond it, untruncated), so that
  the surplus elements raise the margin instead of being arbitrary;
* ``"q1"`` and the empty set: ``max`` over an empty set is ``-inf``. The greedy starts
  from ``f_j(empty) = min(support - offset)`` (a value below every entry, so that
  ``max(f_j(empty), support[j, i] - offset[j])`` is the true value of every non-empty
  set). Any such value gives the same choices, because the first step's gains differ
  from each other by a constant.

Conflicts (:attr:`SelectionProblem.conflicts`): each greedy step skips the candidates in
conflict with those already chosen. A greedy run that runs out of candidates before
``k`` are chosen yields no set and counts as a failed level; the starting set is the
largest-column-sum one taken greedily without conflicts (or any conflict-free set,
:meth:`SelectionProblem.find_feasible_set`), so every set returned is conflict-free.

Ties are broken deterministically: the largest truncated gain, then the lowest index
(gains are single-precision sums taken by BLAS, so the answer is reproducible for a
given numpy/BLAS build; another build may round near-ties differently).

The greedy is incremental: it keeps the per-direction vector ``v = f(S)`` and computes
all candidates' truncated gains in one vectorised step, ``sum_j min(H[j, i], c - v_j)^+``
for ``"qinf"`` with a non-negative table and ``sum_j (min(G[j, i], c) - v_j)^+`` with
``G = support - offset`` for ``"q1"`` (a table with negative entries uses the general
``sum_j min(v_j + H[j, i], c) - min(v_j, c)``). Measured refinements (see
``benchmarks/saturate.py``):

* saturated rows contribute nothing (non-negative table, or ``"q1"``): once fewer than
  70% of the rows in the working block are below the level, the active rows are gathered
  into a smaller contiguous block (about 2x on mesh tables);
* gains are computed in single precision (they only rank candidates; every margin that
  is compared or returned is recomputed in double precision);
* lazy evaluation (option ``lazy``, default on, submodular objectives only): the gains of
  the previous step bound the current ones, so the 8 candidates with the largest stale
  gains are re-evaluated first; if one of them is the overall leader it is chosen,
  otherwise every candidate is re-evaluated. The choice is the one full evaluation
  makes (up to single-precision rounding in near-ties). Measured: 10-30% faster on mesh
  tables, up to 20% slower on random Gaussian tables, whose gains hardly decay.
"""

import math
import time
import weakref
from dataclasses import dataclass

import numpy as np

from .._validation import check_bool, check_int, check_real
from ..problem import SelectionProblem
from ..report import make_result
from ..result import Status

__all__ = ["saturate", "saturate_polish", "saturate_indices", "saturate_starts"]

# candidates (largest stale gains) re-evaluated first by the lazy greedy at each step
_LAZY_BATCH = 8
# gather the active rows once fewer than this fraction of the current block is active
_COMPACT = 0.7
# entries per BLAS call when summing columns (below OpenBLAS's threading threshold)
_CHUNK = 65536

_TABLES = weakref.WeakKeyDictionary()


class _Table:
    """Per-problem arrays laid out for the greedy (cached on the problem object)."""

    def __init__(self, problem):
        support = problem.support
        offset = problem.offset
        self.support = support
        self.offset = offset
        self.metric = problem.metric
        self.n_directions, self.n_candidates = support.shape
        if self.metric == "qinf":
            # cols[i] is what adding candidate i adds to v
            self.cols = np.ascontiguousarray(support.T)
            self.empty = -offset
            self.nonneg = bool(support.min() >= 0.0)
            self.submodular = self.nonneg
        else:
            g = support - offset[:, None]
            # cols[i] is candidate i's contribution to the max, already offset
            self.cols = np.ascontiguousarray(g.T)
            self.empty = np.full(self.n_directions, float(g.min()))
            self.nonneg = True
            self.submodular = True
        self.column_sums = self.cols.sum(axis=1)
        # gains only rank candidates: single precision halves the memory traffic of the
        # hot loop; every value that is compared or returned is float64. The row layout
        # (directions x candidates) lets the greedy drop saturated rows by gathering the
        # active ones into a smaller contiguous block.
        self.rows32 = np.ascontiguousarray(self.cols.T, dtype=np.float32)
        # rows that reach the level stop contributing to any gain only when entries
        # cannot be negative (always for the max)
        self.compactable = self.nonneg
        self.ones32 = np.ones(self.n_directions, dtype=np.float32)

    # -- evaluation -------------------------------------------------------------------
    def values(self, idx):
        """``f(S)`` for the index array `idx` (possibly empty)."""
        if len(idx) == 0:
            return self.empty.copy()
        if self.metric == "qinf":
            return self.empty + self.cols[idx].sum(axis=0)
        return np.maximum(self.empty, self.cols[idx].max(axis=0))

    def add(self, v, i):
        return v + self.cols[i] if self.metric == "qinf" else np.maximum(v, self.cols[i])

    def gains(self, block, v, c, batch=None):
        """Truncated gains ``sum_j min(f_j(S+i), c) - min(f_j(S), c)``.

        `block` holds table rows (single precision, shape ``(n_rows, n_candidates)``),
        `v` the current values on those rows; `batch` selects candidates (all by
        default). Rows left out of `block` must be saturated (``v_j >= c``) and, unless
        :attr:`compactable`, none may be left out. Computed in single precision: the
        gains only rank the candidates.
        """
        w = block if batch is None else block[:, batch]
        cc = np.float32(c)  # +inf stays +inf
        if self.metric == "qinf":
            if self.nonneg:
                residual = (c - v).astype(np.float32)
                np.maximum(residual, np.float32(0), out=residual)
                return self._column_sums(np.minimum(w, residual[:, None]))
            vv = v.astype(np.float32)[:, None]
            return self._column_sums(np.minimum(w + vv, cc)) - np.minimum(vv, cc).sum()
        return self._column_sums(np.maximum(np.minimum(w, cc) - v.astype(np.float32)[:, None], np.float32(0)))

    def _column_sums(self, m):
        """``m.sum(axis=0)`` as matrix-vector products on row chunks.

        A BLAS product is several times faster than numpy's axis-0 reduction, but above
        a size threshold OpenBLAS splits it over threads, which costs a scheduler tick
        on a busy machine (16 ms instead of 0.1 ms measured on 2 shared cores); chunks
        of at most 65,536 entries stay single-threaded.
        """
        n_rows, n_cols = m.shape
        step = max(1, _CHUNK // max(n_cols, 1))
        ones = self.ones32
        # OpenBLAS's single-precision gemv can raise FE_INVALID on finite inputs (seen
        # here on small blocks, nondeterministically; cf. numpy#24067): the flag is
        # ignored, and a non-finite result falls back to numpy's own reduction
        with np.errstate(invalid="ignore"):
            if n_rows <= step:
                out = ones[:n_rows] @ m
            else:
                out = ones[:step] @ m[:step]
                for a in range(step, n_rows, step):
                    b = min(a + step, n_rows)
                    out += ones[: b - a] @ m[a:b]
        if not np.isfinite(out).all():
            out = m.sum(axis=0, dtype=np.float32)
        return out

    def upper_value(self, include, free, k):
        """``min_j`` of the best value any admissible ``k``-set reaches in row ``j``."""
        n_free = k - len(include)
        base = self.values(include)
        if n_free == 0:
            return float(base.min())
        sub = self.support if free.size == self.n_candidates else self.support[:, free]
        if self.metric == "qinf":
            if n_free == sub.shape[1]:
                return float((base + sub.sum(axis=1)).min())
            return _min_top_sum(sub, n_free, base)
        best = sub.max(axis=1) - self.offset
        return float(np.maximum(base, best).min())


def _min_top_sum(sub, m, base):
    """``min_j base_j + (sum of the m largest entries of sub[j])``."""
    n = sub.shape[1]
    return float((base + np.partition(sub, n - m, axis=1)[:, n - m :].sum(axis=1)).min())


def _table(problem):
    tab = _TABLES.get(problem)
    if tab is None or tab.support is not problem.support or tab.metric != problem.metric:
        tab = _Table(problem)
        _TABLES[problem] = tab
    return tab


# -- the greedy at one level ------------------------------------------------------------
def _greedy(tab, c, c_fill, include, avail, n_pick, lazy, graph=None):
    """Greedy on ``sum_j min(f_j(S), c)`` from ``S = include``, adding `n_pick` elements.

    `avail` is a boolean mask of the candidates that may be added (it is not modified).
    When every row reaches the level before the set is full, the level moves to
    `c_fill`, then to +inf. With `graph` (the conflict adjacency ``(indptr, indices)``)
    a chosen candidate's neighbours leave `avail` (`avail` must already exclude those of
    `include`); returns ``(None, None)`` when no candidate is left before the set is full.
    """
    avail = avail.copy()
    chosen = list(include)
    v = tab.values(np.asarray(chosen, dtype=np.intp))
    levels = [c, c_fill, math.inf] if c_fill > c else [c, math.inf]
    level_pos = 0
    level = levels[0]
    use_lazy = lazy and tab.submodular
    bounds = None
    rows = None  # active row indices of `block`; None: every row
    block = tab.rows32
    for _ in range(n_pick):
        if graph is not None and not avail.any():
            return None, None
        while level_pos + 1 < len(levels) and v.min() >= level:
            level_pos += 1
            level = levels[level_pos]
            bounds = None  # a higher level can raise gains: stale bounds are invalid
            rows, block = None, tab.rows32
        if tab.compactable:
            vr = v if rows is None else v[rows]
            active = vr < level
            n_active = int(active.sum())
            if n_active < _COMPACT * vr.size:
                rows = np.flatnonzero(v < level)
                block = tab.rows32[rows]
        vr = v if rows is None else v[rows]
        if not use_lazy or bounds is None:
            g = tab.gains(block, vr, level).astype(np.float64)
            g[~avail] = -np.inf
            i = int(np.argmax(g))
            if use_lazy:
                bounds = g
        else:
            # evaluate the few leaders by stale gain (an upper bound on the fresh one);
            # when the overall leader is still stale, evaluate everyone
            stale = np.where(avail, bounds, -np.inf)
            if int(avail.sum()) <= _LAZY_BATCH:
                batch = np.flatnonzero(avail)
            else:
                batch = np.argpartition(stale, -_LAZY_BATCH)[-_LAZY_BATCH:]
            fresh_gains = tab.gains(block, vr, level, batch)
            stale[batch] = fresh_gains
            i = int(np.argmax(stale))
            if i in batch:
                bounds = stale
            else:
                bounds = tab.gains(block, vr, level).astype(np.float64)
                bounds[~avail] = -np.inf
                i = int(np.argmax(bounds))
        chosen.append(i)
        avail[i] = False
        if graph is not None:
            nbrs = graph[1][graph[0][i] : graph[0][i + 1]]
            avail[nbrs] = False
            if bounds is not None:
                bounds[nbrs] = -np.inf
        if bounds is not None:
            bounds[i] = -np.inf
        v = tab.add(v, i)
    return np.asarray(chosen, dtype=np.intp), v


# -- option checking ----------------------------------------------------------------------
def _index_set(values, name, n_candidates):
    arr = np.asarray(values)
    if arr.size == 0:
        return np.zeros(0, dtype=np.intp)
    if arr.ndim != 1 or not (np.issubdtype(arr.dtype, np.integer) or np.all(np.mod(arr, 1) == 0)):
        raise ValueError(f"`{name}` must be a 1-D sequence of candidate indices, got {values!r}")
    arr = arr.astype(np.intp)
    if arr.min() < 0 or arr.max() >= n_candidates:
        raise ValueError(f"`{name}` indices must lie in [0, {n_candidates - 1}], got {arr.tolist()}")
    if np.unique(arr).size != arr.size:
        raise ValueError(f"`{name}` indices must be distinct, got {arr.tolist()}")
    return np.sort(arr)


def _check_problem(problem):
    if not isinstance(problem, SelectionProblem):
        raise TypeError(f"`problem` must be a SelectionProblem, got {type(problem).__name__}")


def _check_include_exclude(problem, include, exclude):
    n = problem.n_candidates
    inc = _index_set(include, "include", n)
    exc = _index_set(exclude, "exclude", n)
    both = np.intersect1d(inc, exc)
    if both.size:
        raise ValueError(f"`include` and `exclude` overlap at {both.tolist()}")
    if inc.size > problem.k:
        raise ValueError(f"`include` holds {inc.size} indices, more than k={problem.k}")
    if n - exc.size < problem.k:
        raise ValueError(
            f"`exclude` leaves {n - exc.size} candidates, fewer than k={problem.k}"
        )
    return inc, exc


def _check_n_iter(n_iter, tol):
    n_iter = check_int(n_iter, "n_iter", low=1)
    if tol is not None:
        tol = check_real(tol, "tol", low=0.0)
    return n_iter, tol


# -- Algorithm 2 ---------------------------------------------------------------------------
@dataclass
class _Trace:
    """One greedy run of the bisection (kept for the errata-6 test and diagnostics)."""

    level: float
    selected: np.ndarray
    margin: float
    saturated: bool


def _saturate_core(problem, include, exclude, n_iter, tol, lazy, on_improve=None, trace=None, stop=None):
    tab = _table(problem)
    k = problem.k
    avail = np.ones(tab.n_candidates, dtype=bool)
    avail[include] = False
    avail[exclude] = False
    free = np.flatnonzero(avail)
    n_pick = k - include.size
    graph = None
    if problem.has_conflicts:
        graph = problem.conflict_graph()
        for i in include:
            avail[graph[1][graph[0][i] : graph[0][i + 1]]] = False

    # lower value: k fixed elements (largest column sums, lowest index first)
    order = free[np.lexsort((free, -tab.column_sums[free]))]
    if graph is None:
        best = np.sort(np.concatenate([include, order[:n_pick]])).astype(np.intp)
    else:
        best = _conflict_free_start(problem, include, exclude, order, avail, n_pick)
    best_margin = float(tab.values(best).min())
    if on_improve is not None:
        on_improve(best_margin)
    if n_pick == 0:
        return best, best_margin
    lb = best_margin
    ub = tab.upper_value(include, free, k)
    if trace is not None:
        trace.append(_Trace(math.nan, best.copy(), best_margin, True))
    for _ in range(n_iter):
        if best_margin >= ub or (tol is not None and ub - lb <= tol):
            break
        if stop is not None and stop():
            break
        c = 0.5 * (lb + ub)
        chosen, v = _greedy(tab, c, ub, include, avail, n_pick, lazy, graph)
        if chosen is None:  # the conflicts left too few candidates: no set at this level
            ub = c
            continue
        margin = float(v.min())
        saturated = margin >= c
        if trace is not None:
            trace.append(_Trace(c, np.sort(chosen), margin, saturated))
        if margin > best_margin:
            best, best_margin = np.sort(chosen), margin
            if on_improve is not None:
                on_improve(best_margin)
        if saturated:
            lb = c
        else:
            ub = c
    return best, best_margin


def _conflict_free_start(problem, include, exclude, order, avail, n_pick):
    """The starting set under conflicts: `include` and the free candidates in `order`
    taken greedily without conflicts, or any conflict-free set with `include` and without
    `exclude` (ValueError when there is none)."""
    from ..conflict_graph import greedy_independent

    taken = greedy_independent(*problem.conflict_graph(), order, avail, n_pick)
    if taken is not None:
        return np.sort(np.concatenate([include, taken])).astype(np.intp)
    found = problem.find_feasible_set(include=include, exclude=exclude)
    if found is None:
        if include.size or exclude.size:
            raise ValueError(
                f"no conflict-free set of k={problem.k} holds `include` {include.tolist()} and avoids `exclude` "
                f"{exclude.tolist()}"
            )
        problem.check_feasible()  # raises with the problem's own message
    return found.astype(np.intp)


def saturate_indices(problem, *, include=(), exclude=(), n_iter=10, polish=False, stop=None):
    """SATURATE restricted to sets that contain `include` and avoid `exclude`.

    The lower-bound heuristic of the branch-and-bound: fast, deterministic, no result
    object.

    Parameters
    ----------
    problem : SelectionProblem
    include : sequence of int, optional
        Candidates that must be selected (at most ``k``).
    exclude : sequence of int, optional
        Candidates that must not be selected (disjoint from `include`).
    n_iter : int, default 10
        Bisection steps on the level.
    polish : bool, default False
        Finish with the swap local search of :mod:`milpgrasp.solvers.polish`, swapping
        only free candidates (never an included one out, never an excluded one in).
    stop : callable, optional
        Called before each bisection step; when it returns True the bisection ends with
        the best set so far (the branch-and-bound's clock and Ctrl-C).

    Returns
    -------
    selected : (k,) int ndarray
        Sorted indices of the best set found: every index of `include`, none of
        `exclude`.

    Examples
    --------
    >>> import numpy as np
    >>> from milpgrasp import SelectionProblem
    >>> p = SelectionProblem.from_table(np.array([[2.0, 0.0, 1.0], [0.0, 2.0, 1.0]]), 1)
    >>> saturate_indices(p).tolist(), saturate_indices(p, exclude=[2]).tolist()
    ([2], [0])
    """
    _check_problem(problem)
    inc, exc = _check_include_exclude(problem, include, exclude)
    n_iter, _ = _check_n_iter(n_iter, None)
    polish = check_bool(polish, "polish")
    best, _ = _saturate_core(problem, inc, exc, n_iter, None, True, stop=stop)
    if polish:
        from .polish import polish_indices

        best, _ = polish_indices(problem, best, include=inc, exclude=exc)
    return best


def saturate(problem, *, n_iter=10, tol=None, lazy=True):
    """Select ``k`` candidates with SATURATE (Algorithm 2, errata 6 corrected).

    Parameters
    ----------
    problem : SelectionProblem
    n_iter : int, default 10
        Number of bisection steps on the level (the paper used 10).
    tol : float, optional
        Stop earlier once the bisection interval is at most `tol` wide (absolute).
    lazy : bool, default True
        Use the lazy greedy where the truncated objective is submodular (the same
        choices, fewer gain evaluations); False re-evaluates every candidate each step.

    Returns
    -------
    SelectionResult
        The best set found over all levels; ``status`` HEURISTIC, no bound.

    Examples
    --------
    >>> import numpy as np
    >>> from milpgrasp import SelectionProblem, solve
    >>> p = SelectionProblem.from_table(np.array([[1.0, 0.0, 0.5], [0.0, 1.0, 0.5]]), 2)
    >>> solve(p, "saturate").selected.tolist()
    [0, 1]
    """

    start = time.perf_counter()
    _check_problem(problem)
    n_iter, tol = _check_n_iter(n_iter, tol)
    lazy = check_bool(lazy, "lazy")
    history = []
    empty = np.zeros(0, dtype=np.intp)
    best, best_margin = _saturate_core(
        problem, empty, empty, n_iter, tol, lazy,
        on_improve=lambda m: history.append((time.perf_counter() - start, m, math.inf)),
    )
    return make_result(
        problem, best, method="saturate", status=Status.HEURISTIC, start_time=start,
        message=f"SATURATE, {n_iter} bisection steps, best set over all levels", history=history,
    )


def saturate_starts(problem, n_starts, *, n_iter=10, tol=None, lazy=True, on_improve=None, stop=None):
    """SATURATE's best set and its `n_starts` distinct sets of largest margin (best first).

    The starting sets of :func:`saturate_polish` (and of its true-metric loop,
    :mod:`milpgrasp.solvers.lazy`): one greedy set per bisection level. `stop` (a callable)
    ends the bisection early, as in :func:`saturate_indices`.

    Returns
    -------
    best : (k,) int ndarray
    starts : list of (k,) int ndarray
    """
    empty = np.zeros(0, dtype=np.intp)
    trace = []
    best, _ = _saturate_core(problem, empty, empty, n_iter, tol, lazy, on_improve=on_improve, trace=trace, stop=stop)
    distinct = {}
    for t in trace:
        distinct.setdefault(tuple(t.selected.tolist()), t.margin)
    ranked = sorted(distinct.items(), key=lambda item: -item[1])[:n_starts]
    return best, [np.asarray(sel, dtype=np.intp) for sel, _ in ranked]


def saturate_polish(problem, *, n_iter=10, tol=None, lazy=True, max_swaps=None, n_starts=3):
    """SATURATE followed by the best-improvement swap local search, from several sets.

    The bisection produces one greedy set per level; the `n_starts` distinct sets of
    largest margin (the best one first) are each polished by
    :func:`milpgrasp.solvers.polish.polish_indices` and the best polished set is
    returned. Several starts matter at small ``k``: on the bundled meshes at ``k = 7``
    the best SATURATE set often polishes to a worse local optimum than the second or
    third one (see the "saturate" benchmark).

    Parameters
    ----------
    problem : SelectionProblem
    n_iter, tol, lazy
        As for :func:`saturate`.
    max_swaps : int, optional
        Cap on the number of swaps of each local search (default 1000).
    n_starts : int, default 3
        Number of SATURATE sets to polish (1: polish the best set only).

    Returns
    -------
    SelectionResult
        Method ``"saturate+polish"``; its margin is never below SATURATE's.
    """
    _check_problem(problem)
    n_iter, tol = _check_n_iter(n_iter, tol)
    lazy = check_bool(lazy, "lazy")
    n_starts = check_int(n_starts, "n_starts", low=1)
    if max_swaps is not None:
        max_swaps = check_int(max_swaps, "max_swaps", low=0)
    return stoppable_saturate_polish(problem, n_iter=n_iter, tol=tol, lazy=lazy, max_swaps=max_swaps,
                                     n_starts=n_starts)


def stoppable_saturate_polish(problem, *, n_iter=10, tol=None, lazy=True, max_swaps=None, n_starts=3, stop=None):
    """:func:`saturate_polish` on checked options, ended early by `stop` (the direction
    search's seed, on its clock): called before each bisection step, each start's polish
    and each swap; True ends the work with the best set so far, and the message says so."""
    from .polish import polish_indices

    start = time.perf_counter()
    history = []
    incumbent = [-math.inf]

    def record(m):
        if m > incumbent[0]:
            incumbent[0] = m
            history.append((time.perf_counter() - start, m, math.inf))

    stopped = False

    def asked():
        nonlocal stopped
        stopped = stopped or (stop is not None and bool(stop()))
        return stopped

    best, starts = saturate_starts(problem, n_starts, n_iter=n_iter, tol=tol, lazy=lazy, on_improve=record,
                                   stop=asked)
    best_margin = problem.margin(best)
    total_swaps = 0
    polished_starts = 0
    for sel in starts:
        if asked():
            break
        polished, n_swaps = polish_indices(problem, np.asarray(sel), max_swaps=max_swaps, on_improve=record,
                                           stop=asked)
        polished_starts += 1
        total_swaps += n_swaps
        m = problem.margin(polished)
        if m > best_margin:
            best, best_margin = polished, m
    return make_result(
        problem, best, method="saturate+polish", status=Status.HEURISTIC, start_time=start, history=history,
        message=(
            f"SATURATE, {n_iter} bisection steps; {polished_starts} of its sets polished "
            f"({total_swaps} swap(s) in all)" + ("; stopped early by the caller's clock" if stopped else "")
        ),
    )
