"""Conflicts for exact methods that do not model them: branching on violated pairs.

A problem's conflicts (:attr:`SelectionProblem.conflicts`) are pairs of candidates that
may not both be selected. Methods that cannot state them (``bnb``, ``dsearch``; see
``MethodInfo.conflicts`` in the registry) are run by :func:`solve_with_conflicts` on
conflict-free sub-problems, the table restricted to a subset of its columns:

1. solve the sub-problem without conflicts (the method's own search, within what is left
   of the time and node limits);
2. if its set is conflict-free, it is the best feasible set of the sub-problem within the
   method's gap: the sub-problem is closed, with the method's bound;
3. otherwise the set holds a conflicting pair ``(i, j)``; every feasible set avoids ``i``
   or ``j``, so the sub-problem is replaced by two: its columns without ``i``, and without
   ``j``. Together they hold every feasible set of the parent.

A sub-problem is closed without a solve when it has fewer than ``k`` columns, when no
conflict-free ``k``-set lies in its columns (:meth:`SelectionProblem.find_feasible_set`),
or when its trivial bound does not exceed the incumbent's margin. The leaves cover every
feasible set, so the incumbent (the best feasible set found, starting from SATURATE's) is
optimal within the method's gap when every leaf is closed, and the bound (the largest of
the closed leaves' bounds, of the trivial bounds of the leaves not yet solved, of the
bound of a leaf stopped by a limit, and of the incumbent's margin) is valid at any moment.
A time limit, node limit or Ctrl-C stops the branching with that status and this bound.

The two children overlap (sets avoiding both ``i`` and ``j`` lie in both); a column subset
met twice is solved once. The number of leaves grows with the number of conflicts that
the unconstrained optima keep hitting: exponential in the worst case, like any exact
search, and small when the conflicts are few or the optima rarely violate them.
"""

from __future__ import annotations

import functools
import inspect
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from .._interrupt import SigintCatcher
from .._validation import check_int, check_real
from ..problem import SelectionProblem
from ..report import make_result
from ..result import SelectionResult, Status

__all__ = ["solve_with_conflicts", "conflict_wrapper"]

# options of the wrapped method that the wrapper handles itself
_OWN = ("time_limit", "node_limit", "incumbent", "separate")


def conflict_wrapper(func: Callable[..., SelectionResult], method: str) -> Callable[..., SelectionResult]:
    """``func`` (a registry method without native conflicts) made to honour them.

    The wrapper takes the method's options (its signature, read by the true-metric loop,
    is the method's without ``separate``: rows added inside the search would index the
    sub-problems' columns) and calls :func:`solve_with_conflicts`.
    """
    signature = inspect.signature(func)

    @functools.wraps(func)
    def wrapped(problem: SelectionProblem, **options: Any) -> SelectionResult:
        return solve_with_conflicts(problem, func, options, method=method)

    wrapped.__signature__ = signature.replace(  # type: ignore[attr-defined]
        parameters=[p for name, p in signature.parameters.items() if name != "separate"]
    )
    return wrapped


def _defaults(func):
    params = inspect.signature(func).parameters
    return {n: p.default for n, p in params.items() if p.kind is inspect.Parameter.KEYWORD_ONLY}


def solve_with_conflicts(
    problem: SelectionProblem,
    func: Callable[..., SelectionResult],
    options: dict[str, Any],
    *,
    method: str,
) -> SelectionResult:
    """Solve `problem` with its conflicts by branching on violated pairs (module docstring).

    Parameters
    ----------
    problem : SelectionProblem
        With or without conflicts (without them, `func` is simply called).
    func : callable
        ``func(sub_problem, **options) -> SelectionResult``, an exact method that ignores
        conflicts.
    options : dict
        The method's options. ``time_limit`` and ``node_limit`` are shared by all the
        sub-problems (each gets what is left); ``incumbent`` (a conflict-free set of
        `problem`) seeds the incumbent and, mapped to a sub-problem's columns when it
        lies in them, is passed on to methods that take it; ``separate`` is not passed on.
    method : str
        The registry name (for the result).

    Returns
    -------
    SelectionResult
        A conflict-free set; OPTIMAL when every leaf was closed, else the status of the
        limit that stopped the branching, with a valid bound.
    """
    if not problem.has_conflicts:
        return func(problem, **options)
    start = time.perf_counter()
    defaults = _defaults(func)
    accepted = set(defaults)
    time_limit = options.get("time_limit", defaults.get("time_limit"))
    if time_limit is not None:
        time_limit = check_real(time_limit, "time_limit", low=0.0)
    node_limit = options.get("node_limit", defaults.get("node_limit"))
    if node_limit is not None:
        node_limit = check_int(node_limit, "node_limit", low=1)
    passed = {name: value for name, value in options.items() if name not in _OWN}
    deadline = None if time_limit is None else start + time_limit

    from .saturate import saturate_indices

    best_set = saturate_indices(problem)  # conflict-free (SATURATE honours conflicts)
    best_margin = problem.margin(best_set)
    given = options.get("incumbent")
    if given is not None and problem.feasible(given) and problem.margin(given) > best_margin:
        best_set = problem.check_selection(given)
        best_margin = problem.margin(best_set)
    history = [(time.perf_counter() - start, best_margin, math.inf)]

    n, k = problem.n_candidates, problem.k
    stack = [np.arange(n)]
    seen = set()
    closed_bound = -math.inf  # the largest bound of a closed leaf
    stopped_bound = -math.inf  # the bound of a leaf a limit stopped
    status = None
    nodes = solved = branched = 0
    last = ""
    catcher = SigintCatcher()
    with catcher:
        while stack:
            if catcher.pressed:
                status = Status.INTERRUPTED
                break
            if deadline is not None and time.perf_counter() >= deadline:
                status = Status.TIME_LIMIT
                break
            if node_limit is not None and nodes >= node_limit:
                status = Status.NODE_LIMIT
                break
            cols = stack.pop()
            key = cols.tobytes()
            if key in seen:
                continue
            seen.add(key)
            if cols.size < k:
                continue  # infeasible leaf: no k-set at all
            removed = np.setdiff1d(np.arange(n), cols)
            if problem.find_feasible_set(exclude=removed) is None:
                continue  # no conflict-free k-set among these columns
            sub = SelectionProblem.from_table(problem.support[:, cols], k, metric=problem.metric,
                                              offset=problem.offset)
            trivial = sub.trivial_bound()
            if trivial <= best_margin:
                continue  # cannot beat the incumbent: closed by its bound
            leaf_options = dict(passed)
            if deadline is not None and "time_limit" in accepted:
                leaf_options["time_limit"] = max(deadline - time.perf_counter(), 0.0)
            if node_limit is not None and "node_limit" in accepted:
                leaf_options["node_limit"] = max(node_limit - nodes, 1)
            if "incumbent" in accepted and np.isin(best_set, cols).all():
                leaf_options["incumbent"] = np.searchsorted(cols, best_set)
            res = func(sub, **leaf_options)
            solved += 1
            nodes += int(res.nodes)
            last = res.message
            selected = cols[res.selected]
            leaf_bound = trivial if res.bound is None else min(float(res.bound), trivial)
            violated = problem.violated_conflicts(selected)
            if not violated.shape[0] and res.margin > best_margin:
                best_set, best_margin = problem.check_selection(selected), float(res.margin)
                history.append((time.perf_counter() - start, best_margin, math.inf))
            if res.status is not Status.OPTIMAL:
                status = res.status
                stopped_bound = leaf_bound
                break
            if not violated.shape[0]:
                closed_bound = max(closed_bound, leaf_bound)
                continue
            i, j = (int(v) for v in violated[0])
            branched += 1
            stack.append(cols[cols != j])
            stack.append(cols[cols != i])
    open_bound = -math.inf
    for cols in stack:
        if cols.size >= k:
            open_bound = max(open_bound, SelectionProblem.from_table(
                problem.support[:, cols], k, metric=problem.metric, offset=problem.offset).trivial_bound())
    bound = max(best_margin, closed_bound, stopped_bound, open_bound)
    if status is None:
        status = Status.OPTIMAL
    history.append((time.perf_counter() - start, best_margin, bound))
    message = (f"conflicts: {solved} sub-problem(s) solved by {method} without conflicts, {branched} branching(s) "
               f"on a violated pair")
    if status is not Status.OPTIMAL:
        message += f", stopped ({status.value}) with {len(stack)} sub-problem(s) open"
    if last:
        message += f"; last sub-problem: {last}"
    return make_result(problem, best_set, method=method, status=status, start_time=start, bound=bound,
                       message=message, nodes=nodes, history=history)
