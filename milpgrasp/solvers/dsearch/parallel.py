"""The two-process run of method "dsearch" (``workers=2``).

The root's children (split once more when there are few of them) are tasks handed out one
at a time to this process and to a fresh interpreter (:mod:`.worker`), which share every
new incumbent; the bound on a stop is the largest of the level, the open bounds of the two
searches in progress and the bounds of the tasks nobody started.
"""

import collections
import dataclasses
import tempfile
import time

import numpy as np

from ...result import Status
from .._link import THREAD_VARS, WorkerLink
from .codes import EXCLUDED, EXHAUSTED, FOUND, SELECTED
from .messages import Candidate, Gift, Incumbent, Nodes, Split, Start, Stop, Stopped, Table, Task, Want
from .search import LevelSearch, node_upper_bound

__all__ = ["ParallelRun", "WorkerProcess"]

#: ... in true-metric mode with a second process, which waits for this one to certify each
#: set it finds: the messages are read between calls (0.05 s made it 4x slower than one process)
LAZY_SLICE_SECONDS = 0.005
MIN_TASKS_PER_WORKER = 6
#: The second process is started only with at least this many seconds left: starting it
#: writes the table to a file (0.3 s for a 2,000 x 3,000 table; a start at the limit ran that
#: much over a 2 s limit), and it searches nothing before its own start (1-2 s).
WORKER_MIN_SECONDS = 0.5


class ParallelRun:
    """The two-process run of a :class:`~.driver.Driver` (mixed into it): its levels, tasks
    and messages with the second process (:class:`WorkerProcess`)."""

    def send_table(self, peer, peer_rows, verdict=False):
        """True-metric mode: the rows the worker lacks and the level (above the certified
        incumbent: the worker's own table would over-estimate it); `verdict` when this answers
        the worker's set. Returns the worker's row count."""
        t = self.tables
        peer.send(Table(t.rows[peer_rows:], t.offset[peer_rows:], self.level, verdict))
        return t.n_directions

    def make_tasks(self):
        """The root's children (and their children when there are few) as (include, exclude) pairs."""
        frontier = [(np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))]
        for depth in range(2):
            nxt = []
            for pos, (include, exclude) in enumerate(frontier):
                if self.out_of_nodes():
                    return nxt + frontier[pos:]  # the rest unsplit: the tasks still cover the root
                search = LevelSearch(self.tables, include, exclude, lp=self.nodelp)
                while True:
                    self.checkpoint()
                    before = search.nodes
                    code = search.run(self.level, 1)  # the node's LP check, if any, and the node
                    self.nodes_done += search.nodes - before
                    if code == FOUND:
                        tables = self.tables
                        self.found(search.found.copy())
                        if self.tables is not tables:  # the separator added rows
                            search.retable(self.tables)
                        continue
                    break
                if code == EXHAUSTED:
                    continue
                kids = search.children[0, : int(search.nch[0])].copy()
                for t, p in enumerate(kids):
                    nxt.append((np.append(include, p), np.concatenate([exclude, kids[:t]])))
            frontier = nxt
            if len(frontier) >= MIN_TASKS_PER_WORKER * self.options.workers:
                break
        return frontier

    def task(self, include, exclude):
        # a task's bound tightens the bound reported at a stop; +inf leaves it to the root's
        # (valid: every task is a part of the root). Compiled, it costs 0.2 ms on a 2,000 x
        # 3,000 table (a partition of the table took 50 ms, and the root has a task per
        # candidate: a 2 s limit took 60 s); still skipped once the time is up
        if self.budget.expired():
            return (include, exclude, np.inf)
        status = np.zeros(self.tables.n_candidates, dtype=np.int8)
        status[exclude] = EXCLUDED
        status[include] = SELECTED
        return (include, exclude, node_upper_bound(self.tables, status))

    def run_tasks(self):
        status = None
        peer = None
        peer_rows = 0  # rows of the worker's table (true-metric mode)
        worker_task = None  # the task the worker is on (its bound covers what it gives back)
        worker_idle = False
        split_asked = False
        peer_bound = None
        gifts_late = []
        self.current = None
        tasks = None

        def open_bound(*parts):
            """The largest bound of what is not yet ruled out, capped by the root's."""
            found = max(self.level, self.inc_value, *parts, *(t[2] for t in tasks))
            return min(found, max(min(self.root_bound, self.lp_bound), self.inc_value))

        alone = False  # (the second process could not be started: the search goes on in this one)
        try:
            tasks = collections.deque(self.task(i, e) for i, e in self.make_tasks())
            while status is None:
                self.checkpoint()
                # never started past the limit: budget.left() >= WORKER_MIN_SECONDS
                if (peer is None and not alone and self.elapsed() >= self.options.spawn_delay
                        and self.budget.left() >= WORKER_MIN_SECONDS and (tasks or self.current is not None)):
                    try:
                        peer = WorkerProcess(self.tables, self.k, self.options, self.incumbent,
                                             getattr(self.problem.geometry, "directions", None),
                                             lazy_level=self.level if self.options.separate is not None else None)
                        peer_rows = self.tables.n_directions
                        if self.options.separate is not None:
                            self.slice_seconds = LAZY_SLICE_SECONDS
                        self.note = "; two processes"
                    except OSError as exc:  # its table not written (a full disk, a quota) or no process: one
                        alone = True
                        self.note = f"; one process (the second could not be started: {exc})"
                if peer is not None:
                    for msg in peer.poll():
                        if isinstance(msg, Incumbent):
                            self.offer(msg.selected)
                        elif isinstance(msg, Candidate):  # true-metric mode: certify it, answer with the verdict
                            self.found(msg.selected)
                            peer_rows = self.send_table(peer, peer_rows, verdict=True)
                        elif isinstance(msg, Nodes):
                            self.peer_nodes = max(self.peer_nodes, msg.nodes)
                        elif isinstance(msg, Want):
                            self.peer_nodes = max(self.peer_nodes, msg.nodes)
                            worker_task = None
                            worker_idle = True
                        elif isinstance(msg, Gift):
                            split_asked = False
                            tasks.extend(self.task(i, e) for i, e in msg.tasks)
                    if not peer.alive and not worker_idle:
                        if worker_task is not None:
                            tasks.appendleft(worker_task)  # the worker died: its task comes back
                            worker_task = None
                        worker_idle = True
                    if worker_idle and peer.alive:
                        if not tasks and self.current is not None:
                            tasks.extend(self.task(i, e) for i, e in self.current.split())
                        if tasks:
                            worker_task = tasks.popleft()
                            peer.send(Task(worker_task[0], worker_task[1]))
                            worker_idle = False
                if self.current is None:
                    if tasks:
                        include, exclude, _ = tasks.popleft()
                        self.current = LevelSearch(self.tables, include, exclude, lp=self.nodelp)
                    elif peer is None or worker_idle:
                        status = Status.OPTIMAL
                        break
                    else:
                        if not split_asked:
                            peer.send(Split())
                            split_asked = True
                        for msg in peer.poll(0.01):
                            peer.pending.append(msg)
                        status = self.limit_reached()
                        continue
                status = self.limit_reached(self.current)
                if status is not None:
                    break
                if self.root_lp():
                    status = Status.OPTIMAL
                    break
                if self.kick() and peer is not None:
                    peer.send(Incumbent(self.incumbent))
                before, t0 = self.current.nodes, time.perf_counter()
                code = self.current.run(self.level, self.slice_budget(self.current))
                self.adapt(self.current.nodes - before, time.perf_counter() - t0)
                if code == FOUND:
                    rows_before = self.tables.n_directions
                    improved = self.found(self.current.found.copy())
                    if peer is not None and self.options.separate is not None:
                        if improved or self.tables.n_directions > rows_before:
                            peer_rows = self.send_table(peer, peer_rows)
                    elif improved and peer is not None:
                        peer.send(Incumbent(self.incumbent))
                elif code == EXHAUSTED:
                    self.nodes_done += self.current.nodes
                    self.pair_cuts += self.current.pair_cuts
                    self.current = None
                if self.options.verbose:  # the same bound a stop would report (the open bound costs a pass)
                    own = self.current.open_bound() if self.current is not None else -np.inf
                    self.progress(open_bound(own, worker_task[2] if worker_task is not None else -np.inf))
        except KeyboardInterrupt:
            status = Status.INTERRUPTED
        finally:
            if peer is not None:
                peer_bound, peer_nodes, late = peer.finish(status is Status.OPTIMAL)
                self.peer_nodes = max(self.peer_nodes, peer_nodes)
                self.note = self.note.replace("; two processes", f"; two processes ({self.peer_nodes} nodes in the second)"
                                              + peer.error_note())
                for msg in late:
                    if isinstance(msg, (Incumbent, Candidate)):
                        self.offer(msg.selected)
                    elif isinstance(msg, Gift):
                        gifts_late.extend(self.task(i, e) for i, e in msg.tasks)
        if status is Status.OPTIMAL:
            bound = min(self.level, self.lp_bound)
        elif tasks is None:
            bound = max(min(self.root_bound, self.lp_bound), self.inc_value)  # stopped before the root was split
        else:
            own = -np.inf
            if self.current is not None:
                own = self.current.open_bound()
                self.nodes_done += self.current.nodes
                self.current = None
            peer_part = -np.inf if worker_task is None else worker_task[2] if peer_bound is None else peer_bound
            bound = open_bound(own, peer_part, *(t[2] for t in gifts_late))
        self.history.append((self.elapsed(), self.inc_value, bound))
        self.progress(bound, force=True)
        return status, bound


class WorkerProcess(WorkerLink):
    """The second search: a fresh interpreter (``python -m milpgrasp.solvers.dsearch.worker FD``).

    Never a fork: a forked HiGHS thread pool can deadlock. Messages (named tuples of
    :mod:`.messages` over a socket pair; the table itself in a temporary ``.npz`` file): to
    the worker ``Start``, ``Task(include, exclude)``, ``Incumbent(selected)``, ``Split()``,
    ``Stop()``; from it ``Want(nodes)`` (ready for a task; the previous one is exhausted),
    ``Incumbent(selected)``, ``Nodes(nodes)``, ``Gift(tasks)`` and, after a stop,
    ``Stopped(open_bound, nodes)``.

    True-metric mode (``lazy_level``, the driver has a separator): the worker never trusts its
    own table's value of a set, and searches at the driver's level (``lazy_level`` at the
    start). It sends a set it finds as ``Candidate(selected)`` and waits for ``Table(rows,
    offsets, level, True)``: the rows the separator added since its last table (appended to
    its own; its search goes on over them) and the driver's level, above the certified
    incumbent. The driver sends the same message with False (not the verdict on a set of
    the worker's) whenever its own finds grow the table or raise the level. A worker's table is always a subset of the driver's rows, so its proofs
    and bounds hold on the driver's.
    """

    def __init__(self, tables, k, options, incumbent, directions=None, *, lazy_level=None):
        # the table goes through a file (a 2 MB message would block this process in the send
        # until the worker, still importing, reads it): an anonymous one, unlinked from the
        # start and handed over as a descriptor, so that a killed process (this one or the
        # worker) leaves nothing in the temporary directory (a named file of up to 47 MB
        # stayed there after each killed parent); its space is freed when both have closed it
        self.table_file = tempfile.TemporaryFile(prefix="dsearch-", suffix=".npz")  # noqa: SIM115
        self.pending = []
        self.spoke = False
        try:
            super().__init__("milpgrasp.solvers.dsearch.worker", pass_fds=(self.table_file.fileno(),),
                             thread_vars=THREAD_VARS + ("NUMBA_NUM_THREADS",))
        except BaseException:
            self.table_file.close()
            raise
        try:
            rows, offset = tables.table_rows()  # the worker reserves its own Lagrangian slots
            arrays = {"rows": rows, "offset": offset}
            if directions is not None:
                arrays["directions"] = np.asarray(directions)
            np.savez(self.table_file, **arrays)
            self.table_file.flush()
            table_fd = self.table_file.fileno()  # the same number in the worker (pass_fds)
        except OSError:  # (a full disk or a quota: the worker, never started on a table, is stopped)
            self.close()
            self.reap(0.5)
            raise
        finally:
            self.table_file.close()  # the worker's descriptor keeps the file until it has read it
        # the options the worker reads (`separate`, a callable of this process, stays here)
        options = dataclasses.replace(options, incumbent=None, separate=None, verbose=False, time_limit=None,
                                      node_limit=None)
        self.send(Start(table_fd, k, tables.metric, tables.use_pairs or not tables.q1, options, incumbent, lazy_level))

    def poll(self, timeout=0.0):
        out, self.pending = self.pending, []
        got = super().poll(timeout)
        self.spoke = self.spoke or bool(got)
        return out + got

    def finish(self, proven, timeout=0.3):
        """Stop the worker: ``(open bound of its task or None, its nodes, other messages)``; the
        process is reaped."""
        bound, nodes, late = None, 0, []
        self.send(Stop())
        # a worker that never spoke is still importing: no bound to wait for
        deadline = time.perf_counter() + (0.05 if proven or not self.spoke else timeout)
        while self.alive and time.perf_counter() < deadline:
            for msg in self.poll(0.02):
                if isinstance(msg, Stopped):
                    bound, nodes = msg.bound, msg.nodes
                    deadline = 0.0
                elif isinstance(msg, (Nodes, Want)):
                    nodes = max(nodes, msg.nodes)
                else:
                    late.append(msg)
        self.close()
        self.reap(0.2)
        late.extend(self.pending)
        return bound, nodes, late

    def error_note(self):
        text = self.stderr_tail(300)
        return f" (its error output: {text})" if text else ""
