"""Exact Q1 selection by bisection over levels with a set-cover MILP in HiGHS: method ``"cover"``.

The optimum is one of the distinct values of ``support - offset``, and a level ``c`` is
reachable by some k-set iff the rows' cover sets ``{i : support[j, i] - offset[j] >= c}``
admit a hitting set of size ``k`` (a set-cover feasibility MILP, the p-center technique).
Conflicts (:attr:`SelectionProblem.conflicts`) are rows ``z_i + z_j <= 1`` of each level's
MILP, which then asks for a conflict-free hitting set of exactly ``k`` candidates (a smaller
one may not extend to a feasible ``k``-set). Stops as :mod:`milpgrasp.solvers.milp` does.
"""

import logging
import time

import numpy as np

from .._logging import get_logger, progress
from .._validation import check_bool
from ..report import make_result
from ..result import Status
from . import _highs
from ._budget import stop_words
from ._highs_common import _monotone, check_limits, trivial_bound
from ._memory import memory_safe
from .saturate import saturate_indices

__all__ = ["cover"]

_log = get_logger("milpgrasp.solvers.milp")  # the logger of "cover" since it was a part of milp.py

def _reduce_rows(covers):
    """Drop duplicate rows and rows implied by another (a superset cover set)."""
    packed = np.packbits(covers, axis=1)
    _, first = np.unique(packed, axis=0, return_index=True)
    rows = covers[np.sort(first)]
    if rows.shape[0] <= 4000:
        a = rows.astype(np.float32)
        with np.errstate(invalid="ignore"):  # OpenBLAS syrk can raise FE_INVALID on 0/1 inputs
            inter = a @ a.T  # |A_l ∩ A_j|
        sizes = a.sum(axis=1)
        contains = inter >= sizes[None, :] - 0.5  # A_j ⊆ A_l, entry [l, j]
        np.fill_diagonal(contains, False)
        rows = rows[~contains.any(axis=1)]
    return rows


def _greedy_cover(rows, k, problem=None):
    """Greedy hitting set of size at most k, or None.

    With a `problem` that has conflicts, candidates in conflict with those chosen are
    skipped and the set must extend to a conflict-free k-set (else None).
    """
    uncovered = np.ones(rows.shape[0], dtype=bool)
    avail = np.ones(rows.shape[1], dtype=bool)
    conflicts = problem is not None and problem.has_conflicts
    chosen = []
    while uncovered.any():
        if len(chosen) == k:
            return None
        counts = np.where(avail, rows[uncovered].sum(axis=0), 0)
        best = int(np.argmax(counts))
        if counts[best] == 0:
            return None
        chosen.append(best)
        avail[best] = False
        if conflicts:
            avail[problem.conflict_neighbors(best)] = False
        uncovered &= ~rows[:, best]
    if conflicts and problem.find_feasible_set(include=chosen) is None:
        return None
    return chosen


def _pad(problem, chosen):
    """Complete a set of at most k indices to exactly k, greedily by margin.

    With conflicts the set must be conflict-free and extend to a feasible k-set: a
    candidate is added only if the set stays extendable (:meth:`find_feasible_set`).
    """
    chosen = list(dict.fromkeys(int(i) for i in chosen))
    values = problem.support - problem.offset[:, None]
    while len(chosen) < problem.k:
        rest = np.setdiff1d(np.arange(problem.n_candidates), chosen)
        if problem.has_conflicts:
            rest = np.array([i for i in rest if problem.find_feasible_set(include=chosen + [int(i)]) is not None],
                            dtype=np.int64)
        current = values[:, chosen].max(axis=1) if chosen else np.full(problem.n_directions, -np.inf)
        gains = np.minimum.reduce(np.maximum(current[:, None], values[:, rest]), axis=0)
        chosen.append(int(rest[int(np.argmax(gains))]))
    return np.sort(np.array(chosen, dtype=np.int64))


@memory_safe("cover")
def cover(problem, *, time_limit=None, threads=None, verbose=False, warm_start=True):
    """Exact Q1 by bisection over threshold levels with a set-cover MILP at each level.

    Parameters
    ----------
    problem : SelectionProblem
        ``metric`` must be ``"q1"``.
    time_limit : float, optional
        Seconds for the whole call; None for no limit.
    threads : int, optional
        HiGHS threads.
    verbose : bool, default False
        Show one line per level (logged at INFO on ``milpgrasp.solvers.milp``, on stderr
        when logging is not configured). HiGHS's log of each level's MILP is on the
        ``milpgrasp.solvers.highs`` logger at DEBUG.
    warm_start : bool, default True
        Start the bisection from the SATURATE set's margin (a feasible level).

    Returns
    -------
    SelectionResult
        OPTIMAL (the bisection is exact: ``bound == margin``), or TIME_LIMIT (INTERRUPTED
        after Ctrl-C) with the best level reached and the largest level not yet refuted
        as the bound.

    Notes
    -----
    The optimal margin ``min_j max_{i in S} v[j, i]`` (``v = support - offset``) is an
    entry of ``v``, so the bisection runs over the sorted distinct entries between the
    warm start's margin (reached) and :func:`trivial_bound`. At a level ``c`` the rows
    ``a_j = {i : v[j, i] >= c}`` are deduplicated and rows containing another row's set
    dropped (implied); a greedy hitting set of size <= k settles the level when it
    finds one, else HiGHS solves ``min sum z`` s.t. ``sum_{i in a_j} z_i >= 1``,
    ``sum z <= k``, z binary, stopping at the first feasible set. A reached level's set
    is padded to exactly ``k`` (greedily by margin, which never lowers it) and its
    re-evaluated margin may skip several levels at once.
    """
    start = time.perf_counter()
    if problem.metric != "q1":
        raise ValueError(f"method 'cover' solves the 'q1' metric only; `problem.metric` is {problem.metric!r}")
    time_limit, _, _, threads, verbose = check_limits(time_limit, 0.0, 0.0, threads, verbose)
    warm_start = check_bool(warm_start, "warm_start")
    values = problem.support - problem.offset[:, None]
    if warm_start:
        best_set = problem.check_selection(np.asarray(saturate_indices(problem), dtype=np.int64))
    else:
        best_set = _pad(problem, [])
    best_margin = problem.margin(best_set)
    upper = trivial_bound(problem)
    levels = np.unique(values)
    levels = levels[(levels >= best_margin) & (levels <= upper)]
    lo = int(np.searchsorted(levels, best_margin))  # levels[lo] == best_margin: reached
    hi = len(levels) - 1  # levels above levels[hi] are refuted
    history = [(time.perf_counter() - start, best_margin, float(levels[hi]))]
    messages = []
    with _highs.SolveGuard(time_limit, start=start) as guard:
        best_set, best_margin, hi, status, nodes, n_milp = _bisect(
            problem, values, levels, lo, hi, best_set, best_margin, history, messages, guard,
            threads=threads, verbose=verbose,
        )
    bound = float(levels[hi])
    if status is None:
        status = Status.OPTIMAL
        messages.append(f"bisection closed after {n_milp} set-cover MILPs")
    return make_result(
        problem,
        best_set,
        method="cover",
        status=status,
        start_time=start,
        bound=max(bound, best_margin),
        message="; ".join(messages),
        nodes=nodes,
        history=_monotone(history),
    )


def _bisect(problem, values, levels, lo, hi, best_set, best_margin, history, messages, guard, *, threads,
            verbose):
    """The bisection of :func:`cover` -> ``(best_set, best_margin, hi, status, nodes, n_milp)``.

    Invariant: ``levels[lo]`` is reached by `best_set`, levels above ``levels[hi]`` are
    refuted; `status` is None when the bracket closed, else the limit that stopped it.
    """
    k = problem.k
    status = None
    nodes = 0
    n_milp = 0
    start = guard.start
    while lo < hi:
        status = guard.stop_reason()
        if status is not None:
            messages.append(stop_words(status))
            break
        mid = (lo + hi + 1) // 2
        level = levels[mid]
        rows = _reduce_rows(values >= level)
        chosen = _greedy_cover(rows, k, problem)
        outcome = "greedy"
        if chosen is None:
            chosen, level_status, message, n = _cover_milp(rows, k, guard, threads, problem.conflicts,
                                                           log_prefix=f"cover level {level:.6g}: ")
            nodes += n
            n_milp += 1
            outcome = message
            if isinstance(level_status, Status):
                status = level_status
                messages.append(message)
                break
        if chosen is None:
            hi = mid - 1
        else:
            candidate = _pad(problem, chosen)
            value = problem.margin(candidate)
            if value > best_margin:
                best_set, best_margin = candidate, value
            lo = int(np.searchsorted(levels, best_margin, side="right")) - 1
            lo = max(lo, mid)
            hi = max(hi, lo)  # a level refuted only within HiGHS's tolerances
        progress(_log, f"cover: level {level:.6g} {'reached' if chosen is not None else 'refuted'} ({outcome})",
                 verbose=verbose)
        history.append((time.perf_counter() - start, best_margin, float(levels[hi])))
    return best_set, best_margin, hi, status, nodes, n_milp


def _cover_milp(rows, k, guard, threads, conflicts=None, *, log_prefix=""):
    """Is there a hitting set of size <= k for the rows' cover sets?

    With `conflicts` ((m, 2) pairs, at least one), a conflict-free hitting set of exactly
    k candidates (one row ``z_i + z_j <= 1`` per pair).

    Returns ``(chosen or None, kind, message, nodes)``; `kind` is "feasible",
    "infeasible", or the Status of a limit (TIME_LIMIT, INTERRUPTED, NODE_LIMIT).
    """
    import scipy.sparse as sp

    n_rows, n = rows.shape
    pairs = np.zeros((0, 2), dtype=np.int64) if conflicts is None else np.asarray(conflicts, dtype=np.int64)
    m = pairs.shape[0]
    a = sp.vstack([
        sp.csr_matrix(np.vstack([rows, np.ones((1, n), dtype=bool)]).astype(np.float64)),
        sp.csr_matrix((np.ones(2 * m), (np.repeat(np.arange(m), 2), pairs.ravel())), shape=(m, n)),
    ], format="csc")
    model = _highs.LinearModel(
        cost=-np.ones(n),  # maximised: minimise the cover size, a guide for the search
        col_lower=np.zeros(n),
        col_upper=np.ones(n),
        integrality=np.ones(n, dtype=bool),
        matrix=a,
        row_lower=np.concatenate([np.ones(n_rows), [float(k) if m else 0.0], np.full(m, -_highs.INF)]),
        row_upper=np.concatenate([np.full(n_rows, _highs.INF), [float(k)], np.ones(m)]),
        z=slice(0, n),
        t=-1,
    )
    # verbose shows the level lines only (one MIP log per level would bury them): the MIP
    # logs are on the DEBUG logger
    h = _highs.new_highs(threads=threads, time_limit=guard.remaining(), log_level=logging.DEBUG,
                         log_prefix=log_prefix, mip_max_improving_sols=1)
    if not _highs.pass_model(h, model, guard=guard):
        status = guard.stop_reason()
        return None, status, f"{stop_words(status)} while loading a set-cover level into HiGHS", 0
    status, message, model_status = _highs.run_highs(h, guard)
    if model_status is None:  # left running: stopped from outside, nothing to read
        return None, status, message, 0
    h.clearCallbacks()
    info = h.getInfo()
    nodes = max(int(info.mip_node_count), 0)
    sol = h.getSolution()
    if info.primal_solution_status == 2 and sol.value_valid:
        z = np.asarray(sol.col_value)
        chosen = np.flatnonzero(z > 0.5)
        chosen_mask = z > 0.5
        clean = not m or not np.any(chosen_mask[pairs[:, 0]] & chosen_mask[pairs[:, 1]])
        if len(chosen) <= k and clean and rows[:, chosen].any(axis=1).all():
            return chosen, "feasible", message, nodes
    if _highs.is_infeasible(model_status):
        return None, "infeasible", message, nodes
    if status in (Status.TIME_LIMIT, Status.INTERRUPTED, Status.NODE_LIMIT, Status.MEMORY_LIMIT):
        return None, status, message, nodes
    # an error, an unknown status, an objective bound: the level is neither reached nor
    # refuted, and the bracket proven so far stands (a heuristic end with a proven bound)
    return None, Status.HEURISTIC, message, nodes
