"""The recorded task tree of a cluster solve, scheduled on a virtual clock for any number of workers.

A cluster solve with ``ClusterOptions(record=[...])`` appends one dict per finished task:
its id, the task whose result made its subtree (``parent``; None for the subtrees of the
first split), its priority (the subtree's bound when it was queued), its cost on the worker
(wall seconds), its submission and finish time on the driver's clock, its start on the
worker's. :func:`replay` schedules the same tasks with the same costs and dependencies
(a child is ready when its parent's result has come back) on ``workers`` virtual workers
as the driver does: list scheduling, a free worker takes the ready task of largest
priority (ties: the earlier task). The predicted time is the driver's set-up before the
first task, plus the makespan, plus its tail after the last result.

What it does not model: on more workers the incumbent would be found at another moment,
so other subtrees could be pruned (or not) and the tree itself would differ; the replay
keeps the recorded tree. Tasks lost with a worker are left out.
"""

from __future__ import annotations

import heapq
import statistics
from collections.abc import Sequence
from typing import Any

__all__ = ["replay", "dispatch_latency", "critical_path"]


def dispatch_latency(records: Sequence[dict[str, Any]]) -> float:
    """The median time from a task's end on its worker to its result on the driver (seconds)."""
    gaps = [r["finished"] - (r["start"] + r["cost"]) for r in records if r.get("cost") is not None]
    return max(0.0, statistics.median(gaps)) if gaps else 0.0


def _tasks(records, key="cost"):
    done = [r for r in records if r.get("outcome") != "lost" and r.get("cost") is not None]
    if key != "cost":
        if any(r.get(key) is None for r in done):
            raise ValueError(f"`cost` {key!r}: not every task record has it")
        done = [{**r, "cost": float(r[key])} for r in done]
    ids = {r["task"] for r in done}
    return done, ids


def critical_path(records: Sequence[dict[str, Any]], *, latency: float | None = None, cost: str = "cost") -> float:
    """The longest chain of costs (plus one latency per task) from a first task to a leaf:
    no number of workers finishes sooner. `cost` as in :func:`replay`."""
    done, ids = _tasks(records, cost)
    lat = dispatch_latency(records) if latency is None else latency
    by_id = {r["task"]: r for r in done}
    memo: dict[int, float] = {}

    def finish(task):
        if task not in memo:
            r = by_id[task]
            parent = r["parent"] if r["parent"] in ids else None
            memo[task] = (0.0 if parent is None else finish(parent)) + r["cost"] + lat
        return memo[task]

    return max((finish(t) for t in by_id), default=0.0)


def replay(records: Sequence[dict[str, Any]], workers: int, *, latency: float | None = None,
           setup: float | None = None, tail: float = 0.0, cost: str = "cost") -> float:
    """Predicted wall seconds of the recorded solve on `workers` workers (module docstring).

    Parameters
    ----------
    records : sequence of dict
        A cluster solve's task records (``ClusterOptions.record``).
    workers : int
        Virtual workers (one task at a time each).
    latency : float, optional
        Seconds between a task's end and its children's readiness (default: the recorded
        median, :func:`dispatch_latency`).
    setup : float, optional
        The driver's seconds before the first task (default: the first submission recorded).
    tail : float, default 0.0
        Seconds after the last result (making the result).
    cost : {"cost", "cpu"}, default "cost"
        A task's cost: its wall seconds on its worker, or its CPU seconds (what it takes on
        a core of its own: the replay of a tree recorded on a loaded machine).

    Returns
    -------
    float
        The predicted time of the whole solve.
    """
    if workers < 1:
        raise ValueError(f"`workers` must be at least 1, got {workers!r}")
    done, ids = _tasks(records, cost)
    if not done:
        return 0.0 if setup is None else float(setup)
    lat = dispatch_latency(records) if latency is None else float(latency)
    start = min(r["submitted"] for r in done) if setup is None else float(setup)
    children: dict[int | None, list[dict[str, Any]]] = {}
    for r in done:
        parent = r["parent"] if r["parent"] in ids else None
        children.setdefault(parent, []).append(r)
    ready: list[tuple[float, int, dict[str, Any]]] = []
    for r in children.get(None, []):
        heapq.heappush(ready, (-r["priority"], r["task"], r))
    free = [start] * workers  # each worker's next free moment
    heapq.heapify(free)
    events: list[tuple[float, int]] = []  # (moment a task's children become ready, task id)
    now = start
    end = start
    while ready or events:
        # release every task whose parent's result is back by the time a worker is free
        t_free = free[0]
        while events and (not ready or events[0][0] <= max(t_free, now)):
            moment, task = heapq.heappop(events)
            now = max(now, moment)
            for child in children.get(task, []):
                heapq.heappush(ready, (-child["priority"], child["task"], child))
        if not ready:
            continue
        t_free = heapq.heappop(free)
        now = max(now, t_free)
        _, task, r = heapq.heappop(ready)
        finish = now + r["cost"]
        heapq.heappush(free, finish)
        heapq.heappush(events, (finish + lat, task))
        end = max(end, finish + lat)
    return end + tail
