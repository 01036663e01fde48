"""Exact selection with the HiGHS MILP solver: ``"milp"`` (both metrics) and ``"cover"`` (Q1).

``"milp"`` solves the models of :mod:`milpgrasp.solvers._highs` (Q∞: ``support @ z - t
>= offset``; Q1: the assignment model with continuous ``u``) warm-started with the
SATURATE set. ``"cover"`` solves Q1 exactly by bisection over the distinct values of
``support - offset``: the optimum is one of them, and a level ``c`` is reachable by
some k-set iff the rows' cover sets ``{i : support[j, i] - offset[j] >= c}`` admit a
hitting set of size ``k`` (a set-cover feasibility MILP, the p-center technique).

Conflicts (:attr:`SelectionProblem.conflicts`) are rows ``z_i + z_j <= 1`` of both
models (for ``"cover"`` the level's MILP then asks for a conflict-free hitting set of
exactly ``k`` candidates, since a smaller one may not extend to a feasible ``k``-set).

Both report the margin re-evaluated from the table, the bound HiGHS proves, and
TIME_LIMIT or INTERRUPTED (never an exception) when the time limit or Ctrl-C stops them:
the whole call runs under a :class:`milpgrasp.solvers._highs.SolveGuard`, checked while
the model is built and loaded and while HiGHS runs, so a stop ends the call within about
a second with the incumbent (at least the SATURATE set) and a valid bound (at least
:func:`trivial_bound`).
"""

import logging
import time

import numpy as np

from .._logging import get_logger, progress
from .._validation import check_bool, check_int, check_real
from ..result import Status, gap_closed, make_result
from . import _highs
from ._memory import memory_safe
from .saturate import saturate_indices

__all__ = ["milp", "cover", "trivial_bound", "finish_highs_result", "stopped_before_highs", "highs_gaps",
           "with_conflict_rows"]

_log = get_logger(__name__)


def trivial_bound(problem):
    """A cheap valid upper bound on the optimal margin: :meth:`SelectionProblem.trivial_bound`."""
    return problem.trivial_bound()


def stopped_before_highs(problem, work, factor, stop, what, *, method, start_time, rel_gap, abs_gap):
    """The result of a HiGHS route that `stop` (a :class:`_highs.Stopped`) ended before HiGHS ran.

    `work` is `problem` rescaled by `factor` (:func:`_highs.scaled_for_highs`); the result has
    the warm start (SATURATE) and the trivial bound, in `problem`'s scale.
    """
    result = finish_highs_result(work, None, None, stop.status, f"{stop.reason} {what}", method=method,
                                 start_time=start_time, rel_gap=rel_gap, abs_gap=abs_gap / factor)
    return _highs.unscaled_result(problem, result, factor, start_time=start_time)


def check_limits(time_limit, rel_gap, abs_gap, threads, verbose):
    """Validate the options every HiGHS-backed method shares."""
    if time_limit is not None:
        time_limit = check_real(time_limit, "time_limit", low=0.0)
    rel_gap = check_real(rel_gap, "rel_gap", low=0.0)
    abs_gap = check_real(abs_gap, "abs_gap", low=0.0)
    if threads is not None:
        threads = check_int(threads, "threads", low=1)
    verbose = check_bool(verbose, "verbose")
    return time_limit, rel_gap, abs_gap, threads, verbose


def highs_gaps(problem, rel_gap, abs_gap):
    """``(mip_rel_gap, mip_abs_gap)`` for HiGHS such that HiGHS's gap test implies milpgrasp's.

    HiGHS divides its gap by ``max(1, |objective|)``, milpgrasp by ``max(|bound|,
    |margin|)`` (:func:`milpgrasp.result.relative_gap`): for margins below 1 HiGHS's
    test is the looser one, and a run HiGHS calls optimal would end HEURISTIC here. The
    relative gap is therefore shrunk by the SATURATE margin (a lower bound on the
    optimum) when that is below 1; ``"milp"`` re-runs HiGHS instead.
    """
    floor = problem.margin(saturate_indices(problem))
    if 0.0 < floor < 1.0:
        return rel_gap * floor, abs_gap
    return rel_gap, abs_gap


def _gap_closed(margin, bound, rel_gap, abs_gap):
    return bound is not None and np.isfinite(bound) and gap_closed(margin, bound, rel_gap, abs_gap)


def with_conflict_rows(model, problem):
    """`model` (a :class:`_highs.LinearModel`) with one row ``z_i + z_j <= 1`` per conflict of `problem`.

    The rows are appended after the model's own; `model` itself is returned when the
    problem has no conflicts.
    """
    import scipy.sparse as sp

    pairs = problem.conflicts
    if not pairs.shape[0]:
        return model
    m = pairs.shape[0]
    z0 = model.z.start or 0
    rows = sp.csr_matrix(
        (np.ones(2 * m), (np.repeat(np.arange(m), 2), (pairs + z0).ravel())), shape=(m, model.n_cols)
    )
    matrix = sp.vstack([model.matrix, rows], format="csc")
    matrix.sort_indices()
    return _highs.LinearModel(
        cost=model.cost, col_lower=model.col_lower, col_upper=model.col_upper, integrality=model.integrality,
        matrix=matrix, row_lower=np.concatenate([model.row_lower, np.full(m, -_highs.INF)]),
        row_upper=np.concatenate([model.row_upper, np.ones(m)]), z=model.z, t=model.t, u=model.u,
    )


def _top_k(values, k):
    """The k indices with the largest values (a MILP incumbent rounded to a k-set)."""
    values = np.asarray(values, dtype=np.float64)
    order = np.argsort(-values, kind="stable")
    return np.sort(order[:k])


# HiGHS proves its bounds only up to its feasibility tolerances (1e-6 on rows and on
# integrality, scaled by the objective's size): a bound within this of the exactly
# re-evaluated margin is no evidence of a better set.
HIGHS_SLACK = 1e-6


def _lift_bound(bound, margin, *, closed):
    """Lift a HiGHS bound that is within its tolerance of the margin (or, when HiGHS
    declared the gap closed, within its tolerance above it) to the margin."""
    slack = HIGHS_SLACK * max(1.0, abs(margin))
    if margin - slack <= bound < margin or (closed and margin <= bound <= margin + slack):
        return margin
    return bound


#: Seconds the SATURATE stand-in of a solve stopped by its limit or Ctrl-C may take (its
#: bisection ends with the best set so far): 1 s of a full one on a 2,000 x 3,000 table
#: came on top of a 3 s limit.
_STAND_IN_SECONDS = 0.25


def finish_highs_result(
    problem, z, bound, status, message, *, method, start_time, rel_gap, abs_gap, nodes=0, prefix=""
):
    """A :class:`SelectionResult` from what a modelling layer got back from HiGHS.

    The shared tail of ``"cvxpy"`` and ``"pyomo"``: `z` (HiGHS's selection values, or
    None without a solution) is rounded to its ``k`` largest entries; without one the
    SATURATE set stands in (its bisection cut to :data:`_STAND_IN_SECONDS` when the solve
    was stopped). `status` and `message` are those of
    :func:`milpgrasp.solvers._highs.run_highs` (or of the guard that stopped the solve
    before HiGHS ran). The bound is HiGHS's dual bound capped by :func:`trivial_bound`
    (the trivial bound alone when HiGHS did not answer, or when :data:`_highs.STATUS_TABLE`
    says its bound is no proof: out of memory, an error); the status is OPTIMAL only when
    milpgrasp's gap test holds on the re-evaluated margin.
    """
    if prefix:
        message = f"{prefix}; {message}"
    until = time.perf_counter() + _STAND_IN_SECONDS

    def late():  # stopped by its limit or Ctrl-C: the stand-in's bisection is cut short
        return time.perf_counter() >= until

    stop = late if status in (Status.TIME_LIMIT, Status.INTERRUPTED) else None
    selected = problem.check_selection(saturate_indices(problem, stop=stop))
    margin = problem.margin(selected)
    if z is not None and np.all(np.isfinite(np.asarray(z, dtype=np.float64))):
        candidate = _top_k(np.asarray(z, dtype=np.float64).ravel(), problem.k)
        if not problem.feasible(candidate):
            message += "; HiGHS's set, rounded, violates a conflict: the SATURATE set stands in"
        elif problem.margin(candidate) >= margin:
            selected, margin = problem.check_selection(candidate), problem.margin(candidate)
        else:
            message += "; the SATURATE set beats HiGHS's"
    else:
        message += "; no HiGHS solution, the SATURATE set stands in"
    upper = trivial_bound(problem)
    if status in _highs.PROVEN_STATUSES and bound is not None and np.isfinite(bound):
        upper = min(upper, float(bound))
    upper = _lift_bound(upper, margin, closed=status is Status.OPTIMAL)
    if _gap_closed(margin, upper, rel_gap, abs_gap):
        status = Status.OPTIMAL
    elif status is Status.OPTIMAL or status is None:
        message += "; gap not proven on the re-evaluated margin"
        status = Status.HEURISTIC
    elapsed = time.perf_counter() - start_time
    return make_result(
        problem,
        selected,
        method=method,
        status=status,
        start_time=start_time,
        bound=upper,
        message=message,
        nodes=max(int(nodes or 0), 0),
        history=((elapsed, margin, max(upper, margin)),),
    )


@memory_safe("milp")
def milp(problem, *, time_limit=None, rel_gap=1e-4, abs_gap=0.0, threads=None, verbose=False, warm_start=True):
    """Solve the selection MILP with HiGHS.

    Parameters
    ----------
    problem : SelectionProblem
    time_limit : float, optional
        Seconds for the whole call (the warm start and the model build included); None
        for no limit. Held to within about a second.
    rel_gap : float, default 1e-4
        Stop when ``relative_gap(margin, bound) <= rel_gap`` (milpgrasp's definition,
        :func:`milpgrasp.result.relative_gap`; checked on the re-evaluated margin, and
        HiGHS is re-run with a tighter gap if its own test was looser).
    abs_gap : float, default 0.0
        ...or when ``bound - margin <= abs_gap`` (absolute, in the table's units: the
        default keeps the test relative at every scale).
    threads : int, optional
        HiGHS threads (None: HiGHS's default).
    verbose : bool, default False
        Show the HiGHS log on stderr even when logging is not configured (it is always
        on the ``milpgrasp.solvers.highs`` logger at DEBUG; never on stdout).
    warm_start : bool, default True
        Start HiGHS from the SATURATE set (``saturate_indices``).

    Returns
    -------
    SelectionResult
        OPTIMAL when the gap is proven; TIME_LIMIT (or INTERRUPTED after Ctrl-C) with the
        incumbent and HiGHS's dual bound when the search was stopped. ``history`` records the warm start,
        every improving solution and bound change HiGHS reports, and the end point.

    Notes
    -----
    Every set HiGHS reports is rounded to its ``k`` largest ``z`` and re-evaluated on the
    table; the best of these and the warm start is returned. The bound is the smaller
    of HiGHS's ``mip_dual_bound`` and :func:`trivial_bound`. HiGHS proves bounds only to
    its feasibility tolerances: a bound within ``HIGHS_SLACK * max(1, |margin|)`` of the
    re-evaluated margin (below it, or above it when HiGHS declared the gap closed) is
    set to the margin. For Q1 the assignment model is large (``n_directions *
    n_candidates`` columns) and weak; ``"cover"`` solves the same problem exactly and
    much faster.
    """
    start = time.perf_counter()
    time_limit, rel_gap, abs_gap, threads, verbose = check_limits(time_limit, rel_gap, abs_gap, threads, verbose)
    warm_start = check_bool(warm_start, "warm_start")
    work, factor = _highs.scaled_for_highs(problem)
    with _highs.SolveGuard(time_limit, start=start) as guard:
        result = _milp(work, guard, rel_gap=rel_gap, abs_gap=abs_gap / factor, threads=threads, verbose=verbose,
                       warm_start=warm_start)
    return _highs.unscaled_result(problem, result, factor, start_time=start)


def _milp(problem, guard, *, rel_gap, abs_gap, threads, verbose, warm_start):
    """The body of :func:`milp` under its guard (Ctrl-C and the clock checked throughout)."""
    start = guard.start
    k = problem.k
    bound = trivial_bound(problem)

    if warm_start:
        best_set = np.asarray(saturate_indices(problem), dtype=np.int64)
    else:
        best_set = problem.largest_columns()
    best_set = problem.check_selection(best_set)
    best_margin = problem.margin(best_set)
    history = [(time.perf_counter() - start, best_margin, bound)]
    finished = False  # a HiGHS run left behind must not touch the result once it is made

    def record(elapsed, candidate, new_bound):
        # candidate: a k-set HiGHS reports (re-evaluated here), or None
        nonlocal best_set, best_margin, bound
        if finished:
            return
        changed = False
        if candidate is not None and problem.feasible(candidate):
            value = problem.margin(candidate)
            if value > best_margin:
                best_set, best_margin = candidate, value
                changed = True
        if (new_bound is not None and np.isfinite(new_bound) and new_bound < bound
                and new_bound >= best_margin - HIGHS_SLACK * max(1.0, abs(best_margin))):
            # (a bound below a set HiGHS itself reported is no proof: skipped, not trusted)
            bound = float(new_bound)
            changed = True
        if changed:
            history.append((elapsed, best_margin, max(bound, best_margin)))

    z_cols = slice(0, problem.n_candidates)

    def on_solution(event):
        z = np.asarray(event.data_out.mip_solution)[z_cols]
        record(time.perf_counter() - start, _top_k(z, k), event.data_out.mip_dual_bound)

    def on_interrupt(event):
        record(time.perf_counter() - start, None, event.data_out.mip_dual_bound)

    messages = []
    status = None
    nodes = 0
    target_abs, target_rel = abs_gap, rel_gap
    if _gap_closed(best_margin, bound, rel_gap, abs_gap):
        messages.append("the warm start meets the trivial bound: HiGHS not needed")
    model = None
    if not messages and guard.stop_reason() is None:
        model = with_conflict_rows(_highs.selection_arrays(problem), problem)
    for attempt in range(0 if messages else 4):
        status = guard.stop_reason()
        if status is not None:
            messages.append(f"{_highs.stop_reason(status)} before HiGHS could (re)start")
            break
        h = _highs.new_highs(
            threads=threads,
            time_limit=guard.remaining(),
            verbose=verbose,
            log_level=logging.DEBUG,
            log_prefix="" if attempt == 0 else f"milp run {attempt + 1}: ",
            mip_rel_gap=float(target_rel),
            mip_abs_gap=float(target_abs),
        )
        _highs.pass_model(h, model, guard=guard)
        status = guard.stop_reason()
        if status is not None:
            messages.append(f"{_highs.stop_reason(status)} while loading the model into HiGHS")
            break
        x0 = np.zeros(model.n_cols)
        x0[best_set] = 1.0
        x0[model.t] = best_margin
        if model.u is not None:
            x0[model.u] = _assignment_start(problem, best_set).ravel()
        h.setSolution(_solution(x0))
        h.cbMipImprovingSolution.subscribe(on_solution)
        h.cbMipInterrupt.subscribe(on_interrupt)
        status, message, model_status = _highs.run_highs(h, guard)
        messages.append(message)
        if model_status is None:  # left running: stopped from outside, nothing to read
            break
        info = h.getInfo()
        nodes += max(int(info.mip_node_count), 0)
        sol = h.getSolution()
        if info.primal_solution_status == 2 and sol.value_valid:
            candidate = _top_k(np.asarray(sol.col_value)[model.z], k)
            value = problem.margin(candidate) if problem.feasible(candidate) else -np.inf
            if value > best_margin:
                best_set, best_margin = candidate, value
        if _highs.bound_proven(model_status) and np.isfinite(info.mip_dual_bound):
            bound = min(bound, float(info.mip_dual_bound))
        h.clearCallbacks()
        bound = _lift_bound(bound, best_margin, closed=status is Status.OPTIMAL)
        if status is None:
            # the selection model is always feasible: an error status keeps the warm start
            status = Status.HEURISTIC
            break
        if status is not Status.OPTIMAL or guard.pressed:
            break
        if _gap_closed(best_margin, bound, rel_gap, abs_gap):
            break
        # HiGHS's relative gap is measured differently: ask for an absolute gap that
        # meets ours and run again from the incumbent.
        # (half of what our test needs, measured on HiGHS's floating objective)
        target_abs = max(0.5 * max(abs_gap, rel_gap * abs(best_margin)), 1e-12)
        target_rel = 0.0
        messages.append("gap not met on the re-evaluated margin; re-running with a tighter gap")
        status = None
    finished = True
    if _gap_closed(best_margin, bound, rel_gap, abs_gap):
        status = Status.OPTIMAL
    elif guard.pressed:
        status = Status.INTERRUPTED
    elif status is Status.OPTIMAL or status is None:
        status = Status.HEURISTIC
    history.append((time.perf_counter() - start, best_margin, max(bound, best_margin)))
    return make_result(
        problem,
        best_set,
        method="milp",
        status=status,
        start_time=start,
        bound=bound,
        message="; ".join(messages),
        nodes=nodes,
        history=_monotone(history),
    )


def _solution(x):
    sol = _highs.highspy.HighsSolution()
    sol.col_value = np.asarray(x, dtype=np.float64)
    sol.value_valid = True
    return sol


def _assignment_start(problem, selected):
    """The assignment ``u`` of the Q1 model for a set: each row to its best selected column."""
    m, n = problem.n_directions, problem.n_candidates
    u = np.zeros((m, n))
    sel = np.asarray(selected)
    best = sel[np.argmax(problem.support[:, sel], axis=1)]
    u[np.arange(m), best] = 1.0
    return u


def _monotone(history):
    out = []
    best, bound = -np.inf, np.inf
    for t, inc, b in sorted(history, key=lambda h: h[0]):
        best = max(best, inc)
        bound = min(bound, b)
        out.append((t, best, max(bound, best)))
    return out


# ----------------------------------------------------------------------------- cover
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
            messages.append("interrupted" if status is Status.INTERRUPTED else "time limit reached")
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
        return None, status, f"{_highs.stop_reason(status)} while loading a set-cover level into HiGHS", 0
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
