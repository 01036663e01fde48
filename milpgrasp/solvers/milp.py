"""Exact selection with the HiGHS MILP solver: method ``"milp"`` (both metrics).

``"milp"`` solves the models of :mod:`milpgrasp.solvers._highs` (Q∞: ``support @ z - t
>= offset``; Q1: the assignment model with continuous ``u``) warm-started with the
SATURATE set. ``"cover"`` (:mod:`milpgrasp.solvers.cover`) solves Q1 exactly by bisection
over levels with a set-cover MILP at each; the helpers both share (and ``modeling/``
uses) are :mod:`milpgrasp.solvers._highs_common`.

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

from .._logging import get_logger
from .._validation import check_bool
from ..report import make_result
from ..result import Status
from . import _highs
from ._budget import stop_words
from ._highs_common import (  # noqa: F401 (finish_highs_result: importable from here, tests)
    HIGHS_SLACK,
    _gap_closed,
    _lift_bound,
    _monotone,
    _solution,
    _top_k,
    check_limits,
    finish_highs_result,
    trivial_bound,
    with_conflict_rows,
)
from ._memory import memory_safe
from .saturate import saturate_indices

__all__ = ["milp"]

_log = get_logger(__name__)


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
    return _highs.unscaled_result(problem, result, factor, start_time=start, work=work)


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
            messages.append(f"{stop_words(status)} before HiGHS could (re)start")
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
            messages.append(f"{stop_words(status)} while loading the model into HiGHS")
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


def _assignment_start(problem, selected):
    """The assignment ``u`` of the Q1 model for a set: each row to its best selected column."""
    m, n = problem.n_directions, problem.n_candidates
    u = np.zeros((m, n))
    sel = np.asarray(selected)
    best = sel[np.argmax(problem.support[:, sel], axis=1)]
    u[np.arange(m), best] = 1.0
    return u
