"""The client side of a cluster solve: the open subtrees, the queue, the proof.

The driver holds every open subtree (module :mod:`.subtree`). The root is the first
task (a solve shorter than a slice is one task); when its slice runs out the driver
splits it, then the piece of largest bound, until there are ``subtrees`` pieces (four per
worker thread by default), and keeps at most two tasks per worker thread in flight on the
cluster and the rest in its own queue, best bound first: a worker that finishes takes the
next subtree there (the cluster's own work stealing moves tasks queued on a busy worker to
an idle one). A task searches its subtree for one slice (``slice_seconds``); what it
returns decides the subtree's fate:

* proven within the gap of the best margin known (or pruned by its trivial bound): closed,
  its bound kept;
* proven at a level that the best margin has since overtaken: searched again from its
  best set (its bound stays);
* stopped by the slice, ``dsearch``: the part it searched is closed at the level it
  reached, and its open frontier (the untaken siblings along its depth-first path, each a
  subtree, :mod:`milpgrasp.solvers.dsearch.frontier`) is queued in its place, so that no
  node is explored twice; the frontier's top-level rest (nothing more IN) is split at once
  (:data:`REST_PIECES`), and queued subtrees (never searched) are split while fewer than
  ``subtrees`` are open, so that idle workers find pieces;
* stopped by the slice, ``bnb`` (or a ``dsearch`` task whose level the best margin
  overtook): split into pieces on its most constrained row, each with the smaller of its
  parent's proven bound and its own row bound, searched from scratch (the slice's work
  is lost).

A ``dsearch`` task searches its subtree on its worker's tables of the whole problem, built
once per solve and worker process (:mod:`.tables`). Every improvement of the best margin is
written to a :class:`distributed.Variable` that tasks read when they start (``dsearch``
tasks about every second after). A task lost with its worker (``KilledWorker``, a cancelled
future after ``client.restart()``) leaves its subtree open: it is submitted again, and
nothing it had proven was counted before its result arrived. The bound, at any moment and
at the end, is the largest of the best margin, the closed subtrees' bounds and the open
(queued or running) subtrees' bounds: a proof, since the subtrees, closed and open,
partition the k-sets. The time limit and Ctrl-C (in the main thread) stop the loop within
a quarter of a second: the running tasks are cancelled and the result carries that bound.
"""

from __future__ import annotations

import heapq
import itertools
import math
import time
import uuid
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..._interrupt import SigintCatcher
from ..._logging import get_logger, progress
from ...problem import SelectionProblem
from ...report import make_result, table_results
from ...result import SelectionResult, Status, gap_closed
from .subtree import Subtree, in_subtree, run_subtree, sub_problem
from .tables import build_tables, search_subtree, task_slots

_log = get_logger(__name__)

__all__ = ["ClusterOptions", "cluster_solve"]

#: a subtree whose slice ran out is split in this many pieces (its first children, one
#: each, and the rest together), or one per idle worker thread when there are more: in
#: two pieces, the rest is hardly easier than the subtree (gun k = 7: 44 of 48 tasks ran
#: out of their slice)
PIECES = 8

#: a stopped dsearch task's frontier holds its top-level rest: its subtree less the first
#: children its search took, nothing more IN, most of what it left. Queued whole it comes
#: back as the rest of the rest, slice after slice: the critical path of the solve (vase k = 9,
#: the 1-worker record of the frontier hand-back: a chain of six 4 s tasks, 99 -> 83 free
#: columns, 27 s of 78 CPU s, so that 8-128 workers replayed to 27 s). It is split at once
#: into this many pieces (its first children one each, the rest together; more when worker
#: threads are idle); 1 queues it whole.
REST_PIECES = 8

#: a task's slice is ``slice_seconds`` of CPU: on workers that share their cores (other jobs,
#: more worker processes than cores) its wall slice grows by the CPU share the last
#: ``SHARE_TASKS`` tasks got (their process CPU over wall seconds, at least ``MIN_SHARE``).
#: With wall slices, gun k = 11 on 2 workers under load 6 split 17 times against 4 on one
#: worker, each split losing its slice's work: 161 tasks and 62.7 CPU-s against 57 and 29.3
SHARE_TASKS = 8
MIN_SHARE = 0.1

#: the least default slice of the root task (``ClusterOptions.root_seconds``)
ROOT_SECONDS = 0.5

#: dsearch tunes the depth of its node LPs as it runs (``node_lp=True``), starting from
#: checks at every node: a task of its own would pay that again on every subtree. The
#: first task that tunes it (the root) hands its final depth to all later tasks, fixed
#: (``node_lp=<depth>``), unless the caller set ``node_lp``. gun k = 7, the 32 pieces of
#: the first split at the optimum's level, one process: 9.7 CPU s tuned per task, 4.9
#: at the root's depth (5), 3.8 with no LPs; gun k = 11: 13.5, 13.4 (depth 6), 23.5.

#: what a task reports beyond its outcome, copied into the record (:func:`.subtree.run_subtree`)
TASK_FIELDS = ("cpu", "children_cpu", "setup", "search", "read_level", "threads", "lp_r", "node_lp", "built")

#: options the driver applies itself; the rest go to each task's method call
OWN = ("time_limit", "node_limit", "incumbent", "verbose", "race", "workers", "separate")


@dataclass
class ClusterOptions:
    """Where and how a cluster solve runs (``solve(..., cluster=ClusterOptions(...))``).

    Attributes
    ----------
    scheduler : str or distributed.Client
        A scheduler address (``"tcp://host:8786"``) or a connected client.
    slice_seconds : float, default 4.0
        A task's CPU time on its subtree before the subtree is split: its wall limit is
        this over the CPU share the last tasks got (:data:`SHARE_TASKS`; this on workers
        that have their cores to themselves).
    subtrees : int, optional
        Pieces the root is split into when its own first slice runs out, and (``dsearch``)
        the open subtrees the driver keeps at least, splitting queued ones when the tasks'
        frontiers give fewer (default: four per worker thread, at least 4).
    record : list, optional
        Each finished task appends a dict (its id, parent, subtree, cost, start, worker,
        outcome; see :mod:`.replay`) here: the task tree the scaling replay schedules.
    verbose : bool, default False
        One progress line a second.
    root_seconds : float, optional
        The root task's CPU seconds (the first task, alone on the cluster while the
        other workers wait): default ``slice_seconds`` over the worker threads, at least
        :data:`ROOT_SECONDS`.
    worker_tables : bool, default True
        ``dsearch``: each worker process builds the whole problem's tables once per solve
        and searches every subtree as fixings on them (:mod:`.tables`); False: each task
        builds the tables of its sub-problem (:func:`.subtree.run_subtree`, the way
        ``bnb`` tasks run).
    """

    scheduler: Any
    slice_seconds: float = 4.0
    subtrees: int | None = None
    record: list[dict[str, Any]] | None = None
    verbose: bool = False
    root_seconds: float | None = None
    worker_tables: bool = True


@dataclass(order=True)
class _Queued:
    priority: float
    order: int
    tree: Subtree = field(compare=False)


class _Driver:
    def __init__(self, problem, method, options, spec, client):
        self.problem = problem
        self.method = method
        self.spec = spec
        self.client = client
        self.start = time.perf_counter()
        self.epoch = time.time()
        self.time_limit = options.get("time_limit")
        self.node_limit = options.get("node_limit")
        self.rel_gap = float(options.get("rel_gap", 1e-4))
        self.abs_gap = float(options.get("abs_gap", 0.0))
        self.task_options = {n: v for n, v in options.items() if n not in OWN}
        self.scale = float(np.abs(problem.support).max()) if problem.support.size else 1.0
        self.queue: list[_Queued] = []
        self.counter = itertools.count()
        self.task_ids = itertools.count()
        self.running: dict[Any, tuple[int, Subtree, float]] = {}  # future -> (task id, subtree, submitted)
        self.closed_bound = -math.inf
        self.nodes = 0
        self.tasks = 0
        self.lost = 0
        self.splits = 0
        self.handed = 0  # tasks that handed back their open frontier
        self.spreads = 0  # queued subtrees split (never searched: nothing lost) for idle workers
        self.rest_splits = 0  # handed-back top-level rests split at once (:data:`REST_PIECES`)
        self.history: list[tuple[float, float, float]] = []
        self.last_print = self.start
        self.level_name = f"milpgrasp-level-{uuid.uuid4().hex}"
        self.level_var = None
        self.data = None
        self.best_set = np.zeros(0, dtype=np.int64)
        self.best = -math.inf
        self.n_threads = 1
        self.status = None
        self.lp_r = None  # dsearch: the node-LP depth the first tuned task ended with (NODE_LP)
        self.shares: list[float] = []  # the CPU share of the last tasks (their CPU seconds over wall)
        self.prebuilds: list[Any] = []  # the tasks building each worker's tables (dsearch, :mod:`.tables`)

    # -- the incumbent --------------------------------------------------------------------
    def elapsed(self):
        return time.perf_counter() - self.start

    def offer(self, selected):
        margin = self.problem.margin(selected)
        if margin > self.best:
            self.best_set, self.best = np.sort(np.asarray(selected, dtype=np.int64)), float(margin)
            self.history.append((self.elapsed(), self.best, self.bound()))
            if self.level_var is not None:
                self.level_var.set(self.best)
            return True
        return False

    def closed(self, bound):
        return gap_closed(self.best, bound, self.rel_gap, self.abs_gap, scale=self.scale)

    def bound(self):
        open_bounds = [q.tree.bound for q in self.queue] + [t.bound for _, t, _ in self.running.values()]
        return max([self.best, self.closed_bound] + open_bounds)

    # -- subtrees -------------------------------------------------------------------------
    def trivial(self, tree):
        """The subtree's trivial bound, or its exact value when it holds a single set (None: empty)."""
        k_left = self.problem.k - tree.inside.size
        if k_left < 0 or tree.cols.size < k_left:
            return None
        if k_left == 0 or tree.cols.size == k_left:
            only = np.concatenate([tree.inside, tree.cols]) if k_left else tree.inside
            self.offer(only)
            return -math.inf  # settled: its one set is offered
        return sub_problem(self.problem, tree.inside, tree.cols).trivial_bound()

    def push(self, tree):
        """Queue `tree` unless its bound closes it (then its bound counts as closed)."""
        value = self.trivial(tree)
        if value is None:
            return
        tree.bound = min(tree.bound, value)
        if value == -math.inf or self.closed(tree.bound):
            if value != -math.inf:
                self.closed_bound = max(self.closed_bound, tree.bound)
            return
        heapq.heappush(self.queue, _Queued(-tree.bound, next(self.counter), tree))

    def row_values(self, tree):
        """Each row's bound on the subtree (its trivial bound is their minimum), the sub-table's
        rows ordered as the problem's."""
        k_left = self.problem.k - tree.inside.size
        sub = sub_problem(self.problem, tree.inside, tree.cols)
        if self.problem.metric == "qinf":
            top = np.partition(sub.support, sub.support.shape[1] - k_left, axis=1)[:, -k_left:].sum(axis=1)
        else:
            top = sub.support.max(axis=1)
        return sub, top - sub.offset

    def split(self, tree, parent, pieces=2):
        """Split `tree` on its most constrained row, as the direction search branches.

        The row ``j`` of smallest bound orders the free columns by ``support[j]``,
        decreasing: ``c_1, c_2, ...``; child ``t`` holds the sets whose first column in that
        order is ``c_t`` (``c_t`` IN, ``c_1 .. c_{t-1}`` OUT). The children partition the
        subtree's sets, and their bound on row ``j`` does not increase with ``t``: once it
        is within the gap of the best margin, that child and every later one are closed by
        it. The first ``pieces - 1`` children become subtrees of their own, the rest one
        subtree together (``c_1 .. c_{pieces-1}`` OUT, nothing more IN): few, coarse tasks,
        each split again only when its slice runs out.
        """
        sub, values = self.row_values(tree)
        j = int(np.argmin(values))
        k_left = self.problem.k - tree.inside.size
        row = sub.support[j]
        order = tree.cols[np.argsort(-row, kind="stable")]
        ranked = np.sort(row)[::-1]
        fixed = values[j] - ranked[:k_left].sum() if self.problem.metric == "qinf" else None
        last = order.size - k_left  # the last child's t
        for t in range(last + 1):
            if self.problem.metric == "qinf":
                row_bound = fixed + ranked[t:t + k_left].sum()
            else:
                row_bound = ranked[t] - (ranked[0] - values[j])  # the clamped row's entry less its offset
            bound = min(tree.bound, float(row_bound))
            if self.closed(bound):
                self.closed_bound = max(self.closed_bound, bound)
                return
            if t == pieces - 1 and t < last:  # children t.. together: c_1 .. c_t OUT
                inside, cols = tree.inside, np.sort(order[t:])
            else:
                inside, cols = np.sort(np.append(tree.inside, order[t])), np.sort(order[t + 1:])
            best = tree.best if tree.best is not None and in_subtree(tree.best, inside, cols) is not None else None
            self.push(Subtree(inside, cols, bound=bound, best=best, depth=tree.depth + 1, parent=parent))
            if t == pieces - 1:
                return

    def hand_back(self, tree, task, out):
        """A dsearch task stopped by its slice with the part it searched closed: that part's bound
        counts as closed, and its open frontier (the untaken siblings along its path, each a
        subtree) is queued in its place, so that nothing it explored is explored again. Then,
        while fewer than ``subtrees`` are open (queued and running; four per worker thread by
        default), the queued subtree of largest bound (not yet searched: splitting it loses
        nothing) is split: the workers, and a replay of the record on more of them, find pieces."""
        self.closed_bound = max(self.closed_bound, float(out["explored"]))
        self.handed += 1
        for inside, cols, bound in out["frontier"]:
            best = tree.best if tree.best is not None and in_subtree(tree.best, inside, cols) is not None else None
            piece = Subtree(inside, cols, bound=min(tree.bound, float(bound)), best=best, depth=tree.depth + 1,
                            parent=task)
            if REST_PIECES > 1 and inside.size == tree.inside.size and cols.size > self.problem.k - inside.size:
                # the task's top-level rest (nothing more IN): most of what it left, which would
                # otherwise come back as the rest of the rest, a chain of slices one after another
                idle = self.n_threads - len(self.running) - len(self.queue)
                self.split(piece, task, pieces=max(REST_PIECES, idle + 1))
                self.rest_splits += 1
            else:
                self.push(piece)
        want = self.spec.subtrees or max(4, 4 * self.n_threads)
        while self.queue and len(self.queue) + len(self.running) < want:
            self.split(heapq.heappop(self.queue).tree, task)
            self.spreads += 1

    def first_split(self, root, parent):
        """The root's slice ran out: split it, then the piece of largest bound, until there
        are ``subtrees`` pieces (the root itself is the first task, so that a solve shorter
        than a slice is one task)."""
        count = self.spec.subtrees or max(4, 4 * self.n_threads)
        self.split(root, parent)
        while self.queue and len(self.queue) < count:
            tree = heapq.heappop(self.queue).tree
            self.split(tree, parent)

    # -- tasks ----------------------------------------------------------------------------
    def threads(self):
        try:
            return max(1, sum(self.client.nthreads().values()))
        except Exception:
            return 1

    def share(self):
        """The CPU share the workers' tasks get (median of the last tasks' CPU over wall; 1 before any)."""
        if not self.shares:
            return 1.0
        return max(MIN_SHARE, float(np.median(self.shares)))

    def wall_slice(self, tree=None):
        """A task's wall seconds: ``slice_seconds`` of CPU at the share the tasks get
        (the root's: ``root_seconds``)."""
        seconds = self.spec.slice_seconds
        if tree is not None and tree.depth == 0 and tree.reruns == 0:
            seconds = self.spec.root_seconds
            if seconds is None:
                seconds = max(ROOT_SECONDS, self.spec.slice_seconds / max(self.n_threads, 1))
        return seconds / self.share()

    def seconds_left(self):
        if self.time_limit is None:
            return math.inf
        return self.time_limit - self.elapsed()

    def submit(self, tree):
        seed = None
        for candidate in (tree.best, self.best_set):
            if candidate is not None and in_subtree(candidate, tree.inside, tree.cols) is not None:
                if seed is None or self.problem.margin(candidate) > self.problem.margin(seed):
                    seed = candidate
        seconds = min(self.wall_slice(tree), max(self.seconds_left(), 0.05))
        task = next(self.task_ids)
        options = self.task_options
        if self.lp_r is not None and "node_lp" not in options:
            options = {**options, "node_lp": self.lp_r}
        key = f"milpgrasp-subtree-{self.level_name[-8:]}-{task}"
        if self.shared_tables():
            future = self.client.submit(
                search_subtree, self.data, tree.inside, tree.cols, token=self.level_name, options=options,
                seconds=seconds, level=self.best, level_name=self.level_name, pure=False, key=key,
            )
        else:
            future = self.client.submit(
                run_subtree, self.data, tree.inside, tree.cols, method=self.method, options=options,
                seconds=seconds, level=self.best, level_name=self.level_name, seed=seed, pure=False, key=key,
            )
        self.running[future] = (task, tree, self.elapsed())
        self.tasks += 1

    def fill(self):
        room = 2 * self.threads() - len(self.running)
        while room > 0 and self.queue:
            tree = heapq.heappop(self.queue).tree
            if self.closed(tree.bound):  # the best margin rose while it waited
                self.closed_bound = max(self.closed_bound, tree.bound)
                continue
            self.submit(tree)
            room -= 1

    def shared_tables(self):
        return self.method == "dsearch" and self.spec.worker_tables

    def scatter(self):
        self.data = self.client.scatter(self.problem, broadcast=True, hash=False)

    def prebuild(self):
        """Build the whole problem's tables on every worker while the root task runs (module
        :mod:`.tables`; a worker that joins or restarts later builds them at its first task)."""
        if not self.shared_tables():
            return
        options = {n: v for n, v in self.task_options.items() if n in ("pairs", "node_lp")}
        options["slots"] = task_slots(self.task_options)
        try:
            workers = list(self.client.nthreads())
        except Exception:
            return
        self.prebuilds = [self.client.submit(build_tables, self.data, token=self.level_name, workers=[w],
                                             pure=False, key=f"milpgrasp-tables-{self.level_name[-8:]}-{i}",
                                             **options)
                          for i, w in enumerate(workers)]

    def record(self, task, tree, submitted, out, outcome, parent=None):
        if self.spec.record is None:
            return
        self.spec.record.append({
            "task": task, "parent": tree.parent if parent is None else parent, "depth": tree.depth,
            "inside": int(tree.inside.size),
            "free": int(tree.cols.size), "priority": float(tree.bound), "submitted": submitted,
            "start": None if out is None else out["start"] - self.epoch,
            "cost": None if out is None else out["cost"],
            "finished": self.elapsed(), "worker": None if out is None else out["worker"],
            "outcome": outcome, "status": None if out is None else out["status"],
            "bound": None if out is None else float(out["bound"]),
            "nodes": 0 if out is None else out["nodes"],
            "level": None if out is None else float(out["level"]),
            "margin": None if out is None or out["selected"] is None else float(out["margin"]),
            "best": self.best,
            "frontier": None if out is None or out.get("frontier") is None else len(out["frontier"]),
            **({} if out is None else {name: out[name] for name in TASK_FIELDS if name in out}),
        })

    def lost_task(self, future, task, tree, submitted):
        self.lost += 1
        tree.lost += 1
        self.record(task, tree, submitted, None, "lost")
        if tree.lost > 20:
            raise RuntimeError(f"a subtree's task was lost {tree.lost} times: the cluster keeps losing workers")
        if self.data is None or self.data.status != "finished":
            self.scatter()  # the workers holding the problem went (client.restart())
        heapq.heappush(self.queue, _Queued(-tree.bound, next(self.counter), tree))

    def take(self, future):
        task, tree, submitted = self.running.pop(future)
        parent = tree.parent
        try:
            out = future.result()
        except Exception as exc:
            if _is_lost(exc):
                self.lost_task(future, task, tree, submitted)
                return
            raise
        self.nodes += int(out["nodes"])
        if self.method == "dsearch" and self.lp_r is None and out.get("lp_r") is not None:
            self.lp_r = int(out["lp_r"])
        if out.get("cpu") is not None and out["cost"] >= 0.1:
            self.shares = (self.shares + [min(1.0, float(out["cpu"]) / float(out["cost"]))])[-SHARE_TASKS:]
        if out["selected"] is not None:
            self.offer(out["selected"])
            if tree.best is None or self.problem.margin(out["selected"]) >= self.problem.margin(tree.best):
                tree.best = out["selected"]
        tree.bound = min(tree.bound, float(out["bound"]))
        if self.closed(tree.bound):
            self.closed_bound = max(self.closed_bound, tree.bound)
            outcome = out["outcome"] if out["outcome"] == "pruned" else "closed"
        elif out["status"] == Status.OPTIMAL.value and tree.reruns < 3:
            tree.reruns += 1  # proven at a level the best margin has overtaken: search on from its best set
            tree.parent = task
            heapq.heappush(self.queue, _Queued(-tree.bound, next(self.counter), tree))
            outcome = "rerun"
        elif out.get("frontier") is not None and self.closed(float(out["explored"])):
            self.hand_back(tree, task, out)
            outcome = "frontier"
        else:
            self.splits += 1  # the slice's work is lost: its pieces are searched from scratch
            if tree.depth == 0:
                self.first_split(tree, task)
            else:
                idle = self.n_threads - len(self.running) - len(self.queue)
                self.split(tree, task, pieces=max(PIECES, idle + 1))
            outcome = "split"
        self.record(task, tree, submitted, out, outcome, parent=parent)

    def progress(self, force=False):
        now = time.perf_counter()
        if not force and now - self.last_print < 1.0:
            return
        self.last_print = now
        # the package's progress lines (stderr or the user's logging: stdout is the result's)
        progress(_log, f"cluster: {self.tasks} tasks, {len(self.running)} running, {len(self.queue)} queued, "
                       f"best {self.best:.6g}, bound {self.bound():.6g}, {self.elapsed():.1f} s",
                 verbose=self.spec.verbose)

    # -- the loop -------------------------------------------------------------------------
    def seed(self, incumbent):
        from ..saturate import saturate_polish

        if incumbent is not None:
            self.offer(self.problem.check_selection(incumbent))
        with table_results():
            self.offer(saturate_polish(self.problem).selected)

    def run(self, incumbent):
        from distributed import Variable

        self.seed(incumbent)
        self.level_var = Variable(self.level_name, client=self.client)
        self.level_var.set(self.best)
        self.scatter()
        self.n_threads = self.threads()
        self.prebuild()
        self.push(Subtree(np.zeros(0, dtype=np.int64), np.arange(self.problem.n_candidates), best=self.best_set))
        catcher = SigintCatcher()
        try:
            self.loop(catcher)
        except BaseException:  # a task's own error (not a lost worker): stop the others first
            if self.running:
                self.client.cancel(list(self.running))
            raise
        status = self.status
        bound = self.bound()
        if self.running:
            self.client.cancel(list(self.running))
        if status is None:
            status = Status.OPTIMAL if self.closed(bound) else Status.TIME_LIMIT
        self.history.append((self.elapsed(), self.best, bound))
        self.progress(force=True)
        return status, bound

    def loop(self, catcher):
        """Submit, wait, take results, until every subtree is closed or a stop (``self.status``)."""
        from distributed import wait

        status = None
        with catcher:
            while self.queue or self.running:
                self.fill()
                if catcher.pressed:
                    status = Status.INTERRUPTED
                    break
                if self.seconds_left() <= 0:
                    status = Status.TIME_LIMIT
                    break
                if self.node_limit is not None and self.nodes >= self.node_limit:
                    status = Status.NODE_LIMIT
                    break
                if not self.running:
                    continue
                try:
                    done, _ = wait(list(self.running), timeout=0.25, return_when="FIRST_COMPLETED")
                except TimeoutError:
                    done = set()
                except Exception:  # a cancelled future (client.restart()) makes the wait raise
                    done = {f for f in self.running if f.status != "pending"}
                    if not done:
                        raise
                for future in done:
                    self.take(future)
                self.progress()
        self.status = status

    def close(self):
        if self.prebuilds:
            try:
                self.client.cancel(self.prebuilds)
            except Exception:
                pass
        if self.level_var is not None:
            try:
                self.level_var.delete()
            except Exception:
                pass


def _is_lost(exc):
    """A task that died with its worker (or was cancelled by a restart), not a failure of its own."""
    from concurrent.futures import CancelledError

    names = {type(exc).__name__} | {c.__name__ for c in type(exc).__mro__}
    return isinstance(exc, CancelledError) or bool(names & {"KilledWorker", "CommClosedError", "CancelledError",
                                                              "FutureCancelledError"})


def cluster_solve(problem: SelectionProblem, method: str, options: dict[str, Any],
                  spec: ClusterOptions) -> SelectionResult:
    """One exact solve of `problem` by `method` ("bnb" or "dsearch") spread over a Dask cluster.

    Parameters
    ----------
    problem : SelectionProblem
        Without conflicts (:func:`milpgrasp.solve` runs a problem with conflicts through
        :mod:`milpgrasp.solvers.conflicts`, whose sub-problems come here).
    method : {"bnb", "dsearch"}
    options : dict
        The method's options: ``time_limit``, ``node_limit`` (the tasks' nodes, summed),
        ``incumbent``, ``rel_gap`` and ``abs_gap`` apply to the whole solve; the rest go to
        each task's call (``race`` and ``workers`` are set to one core per task).
    spec : ClusterOptions

    Returns
    -------
    SelectionResult
        OPTIMAL when every subtree was closed; else the status of the stop, with the bound
        of module :mod:`.driver`.
    """
    from ..._dask import dask_client

    client, own = dask_client(spec.scheduler, name="cluster", purpose="an exact solve on a Dask cluster")
    driver = _Driver(problem, method, options, spec, client)
    try:
        status, bound = driver.run(options.get("incumbent"))
    finally:
        driver.close()
        if own:
            client.close()
    message = (f"cluster: {driver.tasks} task(s) of {method} on {driver.n_threads} worker thread(s), "
               f"{driver.handed} frontier(s) handed back ({driver.spreads} queued subtree(s) split), "
               f"{driver.rest_splits} rest(s) split, {driver.splits} split(s) of searched subtrees, "
               f"{driver.lost} lost and run again")
    if status is not Status.OPTIMAL:
        message += f"; stopped ({status.value}) with {len(driver.queue) + len(driver.running)} subtree(s) open"
    return make_result(problem, driver.best_set, method=method, status=status, start_time=driver.start,
                       bound=bound, message=message, nodes=driver.nodes, history=driver.history)
