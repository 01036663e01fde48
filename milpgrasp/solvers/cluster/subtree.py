"""Subtrees of the selection tree, as sub-problems, and the task that searches one.

A subtree fixes some candidates IN (``inside``) and leaves a set of free columns
(``cols``); every other candidate is OUT. Its k-sets are ``inside`` plus ``k - |inside|``
free columns, and it is itself a :class:`~milpgrasp.problem.SelectionProblem` on the free
columns, exactly (no relaxation):

* ``"qinf"``: the fixed contacts' support is a constant per row, so it moves into the
  offset: ``offset' = offset - support[:, inside].sum(1)``;
* ``"q1"``: ``max(a, max_S H) = max_S max(a, H)`` for a non-empty ``S``, so the fixed
  contacts' row maximum ``a`` clamps the free columns from below:
  ``support' = max(support[:, cols], a[:, None])``, the offset unchanged.

A sub-problem's margin of a set ``S'`` is the full problem's margin of ``inside + S'``
(to rounding), so any bound an exact method proves on it bounds the subtree.

Splitting a subtree on a free column ``c`` gives two children, ``c`` IN and ``c`` OUT,
whose k-sets partition the parent's: the tree of subtrees is a binary tree over the
candidates, and a set of open subtrees that covers every k-set (the driver keeps one)
makes ``max(bound of each open subtree)`` a proof at any moment.

:func:`run_subtree` is what a Dask worker runs on one subtree: the exact method's public
entry point on the sub-problem for a slice of time, with the best margin known anywhere
(the *level*, read from a shared :class:`distributed.Variable` when the task starts)
handed over as the method's absolute gap: a sub-search whose own incumbent is at ``v``
stops as soon as it has proven that nothing in the subtree beats the level (``bound <=
v + (level - v)``), instead of proving its own, lower, optimum.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...problem import SelectionProblem

__all__ = ["Subtree", "sub_problem", "run_subtree"]


@dataclass
class Subtree:
    """One open subtree: candidates fixed IN and the free columns (original indices).

    Attributes
    ----------
    inside : (m,) int
        Candidates fixed in every set of the subtree.
    cols : (f,) int
        The free columns, sorted.
    bound : float
        A proven upper bound on the margin of every k-set of the subtree.
    best : (k,) int or None
        The best set of the subtree known (original indices), handed to its next search.
    depth : int
        Splits from the root.
    reruns : int
        Searches that proved the subtree at a level since overtaken (searched again).
    parent : int or None
        The task whose result made this subtree (the record's tree), None for the first ones.
    lost : int
        Times its task was lost with a worker (and submitted again).
    """

    inside: np.ndarray
    cols: np.ndarray
    bound: float = math.inf
    best: np.ndarray | None = None
    depth: int = 0
    reruns: int = 0
    parent: int | None = None
    lost: int = 0


def sub_problem(problem: SelectionProblem, inside: np.ndarray, cols: np.ndarray) -> SelectionProblem:
    """The subtree's k-sets as a problem on the free columns (module docstring).

    Needs ``0 < problem.k - inside.size <= cols.size``.
    """
    k_left = problem.k - int(inside.size)
    support = problem.support[:, cols]
    offset = problem.offset
    if inside.size:
        fixed = problem.support[:, inside]
        if problem.metric == "qinf":
            offset = offset - fixed.sum(axis=1)
        else:
            support = np.maximum(support, fixed.max(axis=1)[:, None])
    return SelectionProblem.from_table(support, k_left, metric=problem.metric, offset=offset)


def in_subtree(selected: np.ndarray | None, inside: np.ndarray, cols: np.ndarray) -> np.ndarray | None:
    """`selected` (original indices) as indices into `cols` when it lies in the subtree, else None."""
    if selected is None:
        return None
    sel = np.asarray(selected)
    if not np.isin(inside, sel).all():
        return None
    rest = np.setdiff1d(sel, inside)
    if not np.isin(rest, cols).all():
        return None
    return np.searchsorted(cols, rest)


def read_level(name: str | None, fallback: float) -> float:
    """The best margin known anywhere: the shared Variable `name` (the driver keeps it), or `fallback`."""
    if name is None:
        return fallback
    try:
        from distributed import Variable

        value = Variable(name).get(timeout=2)
        return max(float(value), fallback)
    except Exception:  # no client in this process, the variable gone: the value at submission
        return fallback


def run_subtree(
    problem: SelectionProblem,
    inside: np.ndarray,
    cols: np.ndarray,
    *,
    method: str,
    options: dict[str, Any],
    seconds: float,
    level: float,
    level_name: str | None,
    seed: np.ndarray | None,
) -> dict[str, Any]:
    """Search one subtree for at most `seconds` with `method`'s public entry point.

    Parameters
    ----------
    problem : SelectionProblem
        The whole problem (a Dask worker holds it once, scattered).
    inside, cols : int arrays
        The subtree.
    method : {"bnb", "dsearch"}
    options : dict
        The method's options (``rel_gap``, ``abs_gap``, its tuning); one core per task:
        ``race=None`` for bnb, ``workers=1`` for dsearch.
    seconds : float
        The slice: the sub-search's time limit.
    level : float
        The best margin known when the task was submitted.
    level_name : str or None
        The shared :class:`distributed.Variable` holding the best margin known now.
    seed : (k,) int or None
        A k-set of the subtree (original indices) to start from; else the subtree's k
        columns of largest sum.

    Returns
    -------
    dict
        ``outcome`` ("pruned" or "searched"), ``status`` (a :class:`Status` value),
        ``bound`` (proven over the subtree), ``selected`` (original indices, or None),
        ``margin``, ``nodes``, ``start`` (epoch seconds), ``cost`` (wall seconds), ``cpu``
        (CPU seconds of the worker process and of child processes that ended meanwhile:
        one core per task makes it at most ``cost`` on a worker of one thread),
        ``children_cpu`` (the part of ``cpu`` in child processes: 0, a task starts none),
        ``setup`` and ``search`` (wall seconds before and in the method's call),
        ``read_level`` (wall seconds reading the shared level), ``threads`` (the worker
        process's threads at the end), ``lp_r`` (dsearch: the node-LP depth it ended
        with), ``node_lp`` (dsearch: the option it ran with) and ``worker``; a dsearch task
        stopped by its slice also returns its open frontier (:func:`..dsearch.search_frontier`):
        ``explored`` (no set of the part searched has a larger margin) and ``frontier``, the
        open rest as ``(inside, cols, bound)`` subtrees (original indices).
    """
    start = time.time()
    t0 = time.perf_counter()
    c0, k0 = _cpu(), _children_cpu()
    level = read_level(level_name, level)
    t_level = time.perf_counter() - t0
    sub = sub_problem(problem, inside, cols)
    trivial = sub.trivial_bound()
    out: dict[str, Any] = {"start": start, "worker": _worker_name(), "nodes": 0, "selected": None,
                           "margin": -math.inf, "level": level, "read_level": t_level}
    if trivial <= level:
        out.update(outcome="pruned", status="optimal", bound=trivial, cost=time.perf_counter() - t0,
                   cpu=_cpu() - c0, children_cpu=_children_cpu() - k0, threads=_threads())
        return out
    from ...report import table_results
    from .. import _resolve

    start_set = in_subtree(seed, inside, cols)
    if start_set is None:
        # the level, not the seed, sets what the search must prove (the gap below): the k
        # columns of largest sum cost nothing, where SATURATE + polish costs 0.05-0.2 s a task
        start_set = sub.largest_columns()
    value = sub.margin(start_set)
    opts = dict(options)
    user_abs = float(opts.get("abs_gap", 0.0))
    if level > value:
        # the level as the sub-search's absolute gap: proving "nothing here beats the level"
        # is all the whole search needs of this subtree
        opts["abs_gap"] = max(user_abs, level - value)
    opts["incumbent"] = start_set
    opts["time_limit"] = max(float(seconds), 1e-3)
    if method == "bnb":
        opts["race"] = None
    else:
        opts["workers"] = 1
        if isinstance(opts.get("node_lp"), int) and not isinstance(opts["node_lp"], bool) \
                and opts["node_lp"] > sub.k:
            opts["node_lp"] = False  # the depth the driver fixed has no node here
        # node LPs stay as the method's default: off, a gun k = 7 piece with 3 contacts
        # fixed took 0.16 s instead of 0.33, but gun k = 11 (where the single search's node
        # LPs prune 1,153 of 1,881 nodes checked) ran 1.6 M nodes in 150 s without proving
        # what one core proves in 692 k nodes (benchmarks/results/cluster_gun_k11_nodelp_off.json)
    t_setup = time.perf_counter() - t0
    lp_r = None
    frontier = None
    with table_results():
        if method == "dsearch":  # its node-LP depth and, stopped, its open frontier as well
            from ..dsearch import DsearchOptions, search_frontier

            res, lp_r, frontier = search_frontier(sub, DsearchOptions(**opts))
        else:
            res = _resolve(method)(sub, **opts)
    t_search = time.perf_counter() - t0 - t_setup
    selected = np.sort(np.concatenate([inside, cols[np.asarray(res.selected)]])).astype(np.int64)
    bound = trivial if res.bound is None else min(float(res.bound), trivial)
    out.update(outcome="searched", status=res.status.value, bound=max(bound, float(res.grid_margin)),
               selected=selected, margin=problem.margin(selected), nodes=int(res.nodes),
               lp_r=lp_r,
               cost=time.perf_counter() - t0, cpu=_cpu() - c0, children_cpu=_children_cpu() - k0, setup=t_setup,
               search=t_search, threads=_threads(), node_lp=opts.get("node_lp"))
    if frontier is not None:
        explored, nodes, settled = frontier
        out["explored"] = explored
        out["nodes"] += int(settled)
        out["frontier"] = [_as_subtree(inside, cols, inc, exc, min(b, trivial)) for inc, exc, b in nodes]
    return out


def _as_subtree(inside, cols, include, exclude, bound):
    """A frontier node of the sub-problem (its columns' indices) as ``(inside, cols, bound)`` of
    the whole problem."""
    taken = cols[include]
    fixed = np.union1d(taken, cols[exclude])
    return np.sort(np.concatenate([inside, taken])).astype(np.int64), np.setdiff1d(cols, fixed), float(bound)


def _children_cpu() -> float:
    """CPU seconds of this process's children that have ended (0 where not POSIX)."""
    try:
        import resource
    except ImportError:  # not POSIX
        return 0.0
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return children.ru_utime + children.ru_stime


def _cpu() -> float:
    """CPU seconds of this process and of its children that have ended (a search that started
    processes of its own would show here as more CPU than wall)."""
    return time.process_time() + _children_cpu()


def _threads() -> int:
    """The threads of this process now (Linux: /proc; elsewhere the Python threads)."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("Threads:"):
                    return int(line.split()[1])
    except OSError:
        pass
    import threading

    return threading.active_count()


def _worker_name() -> str:
    try:
        from distributed import get_worker

        return str(get_worker().address)
    except Exception:  # run outside a worker (a test, the driver itself)
        return "local"
