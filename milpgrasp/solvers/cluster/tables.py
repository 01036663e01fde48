"""One table per worker: a ``dsearch`` task searches its subtree on the whole problem's tables.

A cluster task of method ``dsearch`` used to build a sub-problem of its subtree (the free
columns, the fixed contacts moved into the offset), then the direction search's tables of it
(each row sorted, the antipodal row pairs found, a node LP with its first rows): about
0.09 s a task on the suite's 2,916-row tables, paid again by every task of the solve. The
direction search itself takes a sub-problem as fixings, though (:class:`~..dsearch.search.LevelSearch`
with candidates forced IN and OUT, as the stopped search's frontier does), so a worker
process builds the tables of the whole problem once per solve, keyed by the solve's token,
and every task of that solve on that worker searches its subtree as fixings on them:

* :func:`worker_tables` keeps them in a process-wide cache: the last :data:`CACHE_SOLVES`
  solves' tables (a second solve on the same cluster gets its own; an entry whose table
  does not match the problem it is asked for is rebuilt), and one node LP per thread and
  ``node_lp`` option (its generated rows and its tuning carry from task to task, as in one
  search); a restarted worker starts with an empty cache and builds them again from the
  scattered problem;
* :func:`search_subtree` is the task: the level above the best margin known anywhere (read
  from the driver's shared Variable when the task starts and about every second after), a
  depth-first search of the subtree at that level in kernel slices of about 0.05 s, a found
  set polished and raising the level (what was searched stays ruled out: it was below a
  lower level), until the subtree is exhausted (proven) or its slice runs out; a stopped task
  returns its open frontier (:mod:`milpgrasp.solvers.dsearch.frontier`) as subtrees of the
  whole problem, with the level the searched part is below.

What a task returns is the dict of :func:`.subtree.run_subtree` (same fields), so the
driver treats both alike; its ``setup`` is the seconds to the search's first node (the
cache's build included on a worker's first task).
"""

from __future__ import annotations

import math
import threading
import time
from collections import OrderedDict
from typing import Any

import numpy as np

from ...problem import SelectionProblem

__all__ = ["CACHE_SOLVES", "worker_tables", "build_tables", "search_subtree", "cache_info"]

#: the solves whose tables a worker process keeps (the least recently used dropped past it)
CACHE_SOLVES = 2

#: seconds between two reads of the shared level inside a task
LEVEL_EVERY = 1.0

#: one kernel call lasts about this long (the dsearch driver's slice: clocks, the level)
KERNEL_SECONDS = 0.05

#: solve token -> ``(pairs, slots, thread or None)`` -> entry (the tables and their node LPs)
_CACHE: OrderedDict[str, dict[tuple[Any, ...], dict[str, Any]]] = OrderedDict()
_LOCK = threading.Lock()


def cache_info() -> dict[str, Any]:
    """What this process's cache holds: ``{"tokens": [...], "builds": int}`` (tests, diagnostics)."""
    with _LOCK:
        return {"tokens": list(_CACHE), "builds": _BUILDS[0]}


_BUILDS = [0]


def _matches(entry, problem):
    return (entry["shape"] == problem.support.shape and entry["k"] == problem.k
            and entry["metric"] == problem.metric and entry["checksum"] == _checksum(problem))


def _checksum(problem):
    """A cheap fingerprint of the table (its shape, k and metric are checked beside it)."""
    s = problem.support
    return (float(s[:, 0].sum()), float(s[0].sum()), float(s[-1].sum()), float(problem.offset.sum()))


def task_slots(options: dict[str, Any]) -> int:
    """The Lagrangian slots of a task's tables (:meth:`~..dsearch.options.DsearchOptions.slots`)
    for the ``dsearch`` options `options` of a solve."""
    from ..dsearch.options import DsearchOptions

    return int(DsearchOptions(**{n: v for n, v in options.items() if n != "incumbent"}, workers=1).slots())


def worker_tables(problem: SelectionProblem, token: str, *, pairs: bool = True,
                  node_lp: bool | int = True, slots: int = 0) -> tuple[Any, Any, float, bool]:
    """The whole problem's direction-search tables in this process, built once per solve.

    Parameters
    ----------
    problem : SelectionProblem
        The whole problem (scattered to the workers once).
    token : str
        The solve's key: two solves never share an entry.
    pairs : bool
        :class:`~..dsearch.search.Tables`' antipodal row pairs.
    node_lp : bool or int
        The node LP option (:func:`~..dsearch.nodelp.make_node_lp`): one NodeLP per thread of
        this process and option, kept with the tables.
    slots : int
        Lagrangian slots of the tables (:mod:`~..dsearch.surrogate`): the node LPs write their
        rows there as the search goes, so tables with slots are one per thread (no thread reads
        a row another is writing).

    Returns
    -------
    tables : Tables
        Of the problem, rescaled by `factor` (:func:`milpgrasp.solvers._scale.normalised`).
    lp : NodeLP or None
    factor : float
        Margins and bounds on `tables` times `factor` are the problem's.
    built : bool
        True when this call built the tables.
    """
    from .._scale import normalised
    from ..dsearch import loader
    from ..dsearch.nodelp import make_node_lp
    from ..dsearch.search import Tables

    key = (bool(pairs), int(slots), threading.get_ident() if slots else None)
    built = False
    with _LOCK:
        solve_entries = _CACHE.setdefault(token, {})
        entry = solve_entries.get(key)
        if entry is not None and not _matches(entry, problem):
            entry = None  # the token reused for another table: never search the wrong one
        if entry is None:
            loader.start()
            loader.wait(lambda: False)
            work, factor = normalised(problem)
            directions = getattr(problem.geometry, "directions", None)
            tables = Tables(work.support, work.offset, work.k, work.metric, pairs=pairs, directions=directions,
                            slots=slots)
            entry = {"shape": problem.support.shape, "k": problem.k, "metric": problem.metric,
                     "checksum": _checksum(problem), "tables": tables, "factor": factor, "lps": {}}
            solve_entries[key] = entry
            _BUILDS[0] += 1
            built = True
        _CACHE.move_to_end(token)
        while len(_CACHE) > CACHE_SOLVES:
            _CACHE.popitem(last=False)
        lp_key = (threading.get_ident(), node_lp)
        if lp_key not in entry["lps"]:
            entry["lps"][lp_key] = make_node_lp(entry["tables"], node_lp)
        return entry["tables"], entry["lps"][lp_key], entry["factor"], built


def build_tables(problem: SelectionProblem, *, token: str, pairs: bool = True, node_lp: bool | int = True,
                 slots: int = 0) -> float:
    """:func:`worker_tables` as a task (the driver submits one to each worker while the root
    task runs): the seconds it took."""
    t0 = time.perf_counter()
    worker_tables(problem, token, pairs=pairs, node_lp=node_lp, slots=slots)
    return time.perf_counter() - t0


def search_subtree(
    problem: SelectionProblem,
    inside: np.ndarray,
    cols: np.ndarray,
    *,
    token: str,
    options: dict[str, Any],
    seconds: float,
    level: float,
    level_name: str | None,
) -> dict[str, Any]:
    """Search one subtree of `problem` on this worker's tables for at most `seconds`.

    Parameters
    ----------
    problem : SelectionProblem
    inside, cols : int arrays
        The subtree: candidates fixed IN, the free columns (every other candidate is OUT).
    token : str
        The solve's key of the worker's tables (:func:`worker_tables`).
    options : dict
        ``dsearch`` options: ``rel_gap``, ``abs_gap``, ``pairs``, ``node_lp`` are read (the
        rest, checked by :class:`~..dsearch.options.DsearchOptions`, do not apply to a task).
    seconds : float
        The slice (wall seconds).
    level : float
        The best margin known when the task was submitted.
    level_name : str or None
        The driver's shared :class:`distributed.Variable` of the best margin known.

    Returns
    -------
    dict
        As :func:`.subtree.run_subtree`: ``selected`` is the best set this task found that
        beats the level it started with (None when none), ``bound`` a proven bound over the
        subtree; stopped by its slice, ``explored`` and ``frontier``.
    """
    from ...result import Status
    from ..dsearch import DsearchOptions
    from ..dsearch.codes import EXCLUDED, EXHAUSTED, FOUND, FREE, SELECTED
    from ..dsearch.driver import level_above
    from ..dsearch.frontier import frontier, settle
    from ..dsearch.search import LevelSearch, node_upper_bound
    from ..polish import polish_indices
    from .subtree import _children_cpu, _cpu, _threads, _worker_name, read_level

    start = time.time()
    t0 = time.perf_counter()
    c0, k0 = _cpu(), _children_cpu()
    best = read_level(level_name, level)
    t_level = time.perf_counter() - t0
    opts = DsearchOptions(**{n: v for n, v in options.items() if n != "incumbent"}, workers=1)
    inside = np.asarray(inside, dtype=np.int64)
    cols = np.asarray(cols, dtype=np.int64)
    node_lp, asked = opts.node_lp, options.get("node_lp")  # (reported as asked: None for the default)
    if not isinstance(node_lp, bool) and node_lp > problem.k - inside.size:
        node_lp = asked = False  # the depth the driver fixed has no node here
    tables, lp, factor, built = worker_tables(problem, token, pairs=opts.pairs, node_lp=node_lp,
                                              slots=opts.slots())
    deadline = time.perf_counter() + max(float(seconds), 1e-3)  # the slice is the search's (a build is set-up)
    status = np.full(problem.n_candidates, EXCLUDED, dtype=np.int8)
    status[cols] = FREE
    status[inside] = SELECTED
    exclude = np.flatnonzero(status == EXCLUDED)
    out: dict[str, Any] = {"start": start, "worker": _worker_name(), "nodes": 0, "selected": None,
                           "margin": -math.inf, "level": best, "read_level": t_level, "built": built}

    def finish(**fields):
        out.update(fields, cost=time.perf_counter() - t0, cpu=_cpu() - c0, children_cpu=_children_cpu() - k0,
                   threads=_threads())
        return out

    trivial = node_upper_bound(tables, status) * factor
    if trivial <= best:
        return finish(outcome="pruned", status=Status.OPTIMAL.value, bound=trivial)
    rel, gap = opts.rel_gap, opts.abs_gap / factor

    def level_of(value):
        return level_above(value / factor, rel, gap, tables.slack)

    target = level_of(best)  # on the tables' scale
    if lp is not None:
        lp.deadline = deadline
    search = LevelSearch(tables, inside, exclude, lp=lp)
    t_setup = time.perf_counter() - t0
    found_set, found_value = None, -math.inf
    nodes, every, next_read = 200, KERNEL_SECONDS, t0 + LEVEL_EVERY
    code = None
    while True:
        before, t1 = search.nodes, time.perf_counter()
        left = deadline - t1
        if left <= 0:
            break
        code = search.run(target, max(1, min(nodes, int(nodes * left / every) + 1)))
        spent = time.perf_counter() - t1
        done = search.nodes - before
        if done > 0 and spent > 0:
            nodes = int(min(max(done / spent * every, 1), 4 * nodes + 1))
        if code == EXHAUSTED:
            break
        if code == FOUND:
            sel = np.sort(search.found.copy())
            value = problem.margin(sel)
            polished, swaps = polish_indices(problem, sel, stop=lambda: time.perf_counter() >= deadline)
            if swaps and problem.margin(polished) > value:
                sel, value = np.sort(np.asarray(polished, dtype=np.int64)), problem.margin(polished)
            if value > found_value:
                found_set, found_value = sel, value
            if value > best:
                best = value
                target = max(target, level_of(best))
        now = time.perf_counter()
        if now >= next_read:
            next_read = now + LEVEL_EVERY
            shared = read_level(level_name, best)
            if shared > best:
                best = shared
                target = max(target, level_of(best))
    t_search = time.perf_counter() - t0 - t_setup
    fields: dict[str, Any] = {"outcome": "searched", "nodes": search.nodes, "setup": t_setup, "search": t_search,
                              "lp_r": lp.lp_r if lp is not None and lp.checks else None, "node_lp": asked,
                              "level": best}
    if found_set is not None:
        fields.update(selected=found_set, margin=found_value)
    if code == EXHAUSTED:
        # nothing left in the subtree reaches the level, and what was searched before the
        # level last rose was below a lower one
        return finish(status=Status.OPTIMAL.value, bound=min(target * factor, trivial), **fields)
    explored = target * factor
    open_bound = max(target, search.open_bound()) * factor
    nodes_kept, settled = settle(tables, frontier(search), target)
    fields["nodes"] += int(settled)
    fields.update(status=Status.TIME_LIMIT.value, bound=min(open_bound, trivial), explored=min(explored, trivial),
                  frontier=[(np.asarray(inc, dtype=np.int64), _free(problem.n_candidates, inc, exc),
                             min(float(b) * factor, trivial)) for inc, exc, b in nodes_kept])
    return finish(**fields)


def _free(n, include, exclude):
    """The free columns of a node given by its fixings."""
    free = np.ones(n, dtype=bool)
    free[np.asarray(include, dtype=np.int64)] = False
    free[np.asarray(exclude, dtype=np.int64)] = False
    return np.flatnonzero(free)
