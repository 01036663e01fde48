"""The driver of method "dsearch": incumbent, levels, limits, Ctrl-C, the second process.

The search proves levels: with the incumbent at value ``v`` the level is
``T = level_above(v)``, the smallest value above ``v`` that :func:`gap_closed` accepts as a
bound for ``v``. A set found at ``T`` becomes the incumbent and ``T`` rises; the part of
the search already done stays proven (it was below a lower level). When the search of
``T`` is exhausted no set reaches ``T``, so ``T`` is the bound.

With ``workers=2`` the root's children (split once more when there are few of them) are
tasks handed out one at a time to this process and to a fresh interpreter
(:mod:`.worker`), which share every new incumbent; the bound on a stop is the largest of
the level, the open bounds of the two searches in progress and the bounds of the tasks
nobody started.
"""

import collections
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from multiprocessing.connection import Connection

import numpy as np

from ..._interrupt import Sticky
from ..._logging import get_logger, progress
from ...result import Status, gap_closed, table_results
from .._link import Link
from .codes import EXCLUDED, EXHAUSTED, FOUND, SELECTED
from . import loader
from .nodelp import make_node_lp
from .search import LevelSearch, Tables, node_upper_bound, rounding_slack

__all__ = ["Driver", "level_above"]

_log = get_logger(__name__)

SLICE_SECONDS = 0.05  # one kernel call, at most about this long (Ctrl-C, clocks, messages)
#: ... in true-metric mode with a second process, which waits for this one to certify each
#: set it finds: the messages are read between calls (0.05 s made it 4x slower than one process)
LAZY_SLICE_SECONDS = 0.005
MIN_TASKS_PER_WORKER = 6
#: The second process is started only with at least this many seconds left: starting it
#: writes the table to a file (0.3 s for a 2,000 x 3,000 table; a start at the limit ran that
#: much over a 2 s limit), and it searches nothing before its own start (1-2 s).
WORKER_MIN_SECONDS = 0.5


def level_above(value, rel_gap, abs_gap, slack=0.0):
    """The level to prove next when the incumbent's value is `value`.

    The largest step ``g`` such that ``gap_closed(value, value + g, rel_gap, abs_gap)``
    holds (halved until it does), but at least four rounding slacks, so that a set the
    kernel accepts at the level is strictly better than the incumbent.
    """
    step = max(abs_gap, rel_gap * abs(value), 1e-10 * max(1.0, abs(value)))
    for _ in range(200):
        if gap_closed(value, value + step, rel_gap, abs_gap):
            break
        step *= 0.5
    return value + max(step, 4.0 * slack)


class Driver:
    """One solve: the incumbent, the level, the searches, the history."""

    def __init__(self, problem, *, time_limit, node_limit, rel_gap, abs_gap, verbose, workers, incumbent, separate,
                 pairs, spawn_delay, node_lp=True):
        self.problem = problem
        self.k = problem.k
        self.time_limit = time_limit
        self.node_limit = node_limit
        self.rel_gap = rel_gap
        self.abs_gap = abs_gap
        self.verbose = verbose
        self.workers = workers
        self.separate = separate
        self.pairs = pairs
        self.spawn_delay = spawn_delay
        self.node_lp = node_lp  # True (tuned), an int (fixed lp_r) or False
        self.nodelp = None  # the NodeLP of this process, built with the tables
        self.start = time.perf_counter()
        self.tables = None  # built once the kernels are loaded (`load`)
        self.slack = rounding_slack(problem.support, problem.offset, problem.k)
        self.rows_added = 0
        self.history = []
        self.nodes_done = 0  # nodes of finished searches (this process)
        self.peer_nodes = 0
        self.pair_cuts = 0
        self.incumbent = None
        self.inc_value = -np.inf
        self.level = -np.inf
        self.proven_level = -np.inf  # a level no set reaches (a restart keeps it)
        self.root_bound = problem.trivial_bound()  # the root's node_upper_bound
        self.initial_incumbent = incumbent
        self.budget = 200
        self.slice_seconds = SLICE_SECONDS
        self.lp_bound = np.inf  # the root LP relaxation's bound, computed once half the time is gone
        self.lp_tried = False
        self.last_print = self.start
        self.note = ""
        self.phase = "in the SATURATE seed"  # where a stop before the search lands (`run`, `load`)
        self.ctrl_c = None  # the Sticky catcher while `run` runs

    # -- bookkeeping ---------------------------------------------------------------------
    def elapsed(self):
        return time.perf_counter() - self.start

    def out_of_time(self):
        return self.time_limit is not None and self.elapsed() >= self.time_limit

    def time_left(self):
        return np.inf if self.time_limit is None else self.time_limit - self.elapsed()

    def nodes(self, search=None):
        return self.nodes_done + self.peer_nodes + (0 if search is None else search.nodes)

    def out_of_nodes(self, search=None):
        return self.node_limit is not None and self.nodes(search) >= self.node_limit

    def slice_budget(self, search):
        budget = self.budget
        if self.node_limit is not None:
            budget = min(budget, max(1, self.node_limit - self.nodes(search)))
        if self.time_limit is not None:
            budget = min(budget, max(1, int(self.budget * max(self.time_left(), 0.0) / self.slice_seconds)))
        return budget

    def adapt(self, nodes, seconds):
        """Aim each kernel call at `slice_seconds` from the last call's speed."""
        if nodes > 0 and seconds > 0:
            rate = nodes / seconds
            self.budget = int(min(max(rate * self.slice_seconds, 1), 4 * self.budget + 1))

    def progress(self, bound, force=False):
        if not self.verbose:
            return
        now = time.perf_counter()
        if force or now - self.last_print >= 1.0:
            self.last_print = now
            progress(_log, f"dsearch: {self.nodes(self.current):>10d} nodes  incumbent {self.inc_value:.6g}  "
                     f"level {self.level:.6g}  bound {bound:.6g}  {self.elapsed():.1f} s", verbose=True)

    def root_lp(self):
        """Once half of the time limit is gone, bound the whole problem by its LP relaxation.

        The level search proves nothing until a level is exhausted, and the bound of its
        unsearched part (top-r sums) is weak near the root; a search likely to hit its
        limit spends about 0.3 s on the root LP of "bnb" (rows generated, Lagrangian
        bound), a valid bound for every set. True when that bound closes the gap.
        """
        if self.lp_tried or self.time_limit is None or self.elapsed() < 0.5 * self.time_limit:
            return False
        self.lp_tried = True
        from ..bnb import branch_and_bound

        left = self.time_left()
        with table_results():  # the LP of this table: not solve(), whose default is the true-metric loop
            lp = branch_and_bound(self.problem, node_limit=1, race=None, heuristics=False, engine="lp", handoff=None,
                                  time_limit=max(0.25 * left, 0.05))
        if lp.status is Status.INTERRUPTED:
            raise KeyboardInterrupt  # bnb took this search's Ctrl-C: hand it on
        if lp.bound is not None:
            self.lp_bound = max(float(lp.bound), self.inc_value)
            self.note += f"; root LP bound {lp.bound:.6g}"
        return gap_closed(self.inc_value, self.lp_bound, self.rel_gap, self.abs_gap)

    # -- incumbents ----------------------------------------------------------------------
    def certify(self, sel):
        """The set's margin after the separator has revealed its missing rows (true-metric mode)."""
        margin = self.tables.margin(sel)
        if self.separate is None:
            return margin
        for _ in range(100):
            out = self.separate(np.array(sel, dtype=np.int64))
            if out is None:
                break
            new_rows, new_offset = out
            new_rows = np.atleast_2d(np.asarray(new_rows, dtype=np.float64))
            new_offset = np.atleast_1d(np.asarray(new_offset, dtype=np.float64))
            if new_rows.shape != (new_offset.size, self.tables.n_candidates) or new_rows.shape[0] == 0:
                raise ValueError(
                    f"`separate` must return None or (rows, offsets) of shapes (n_new, {self.tables.n_candidates}) "
                    f"and (n_new,), got {new_rows.shape} and {new_offset.shape}"
                )
            self.tables = self.tables.grow(new_rows, new_offset)
            self.rows_added += new_rows.shape[0]
            for s in self.searches():
                s.retable(self.tables)  # and the NodeLP with them (a new search retables it too)
            lower = self.tables.margin(sel)
            if not lower < margin:
                margin = lower
                break  # rows that do not lower the set: its value is known
            margin = lower
        if self.incumbent is not None:
            self.inc_value = min(self.inc_value, self.tables.margin(self.incumbent))
        return margin

    def searches(self):
        return [] if self.current is None else [self.current]

    def offer(self, sel, value=None):
        """Keep the better set; the level rises above it. True when it is the new incumbent."""
        sel = np.sort(np.asarray(sel, dtype=np.int64))
        if value is None:
            value = self.certify(sel)
        if value > self.inc_value:
            self.incumbent = sel
            self.inc_value = value
            self.level = max(self.level, level_above(value, self.rel_gap, self.abs_gap, self.slack))
            self.history.append((self.elapsed(), value, max(self.root_bound, value)))
            return True
        return False

    def found(self, sel):
        """A set the search accepted: offered, then swap-polished and offered again."""
        improved = self.offer(sel)
        if improved and self.separate is None:
            from ..polish import polish_indices

            polished, swaps = polish_indices(self.problem, self.incumbent, stop=self.out_of_time)
            if swaps:
                self.offer(polished)
        return improved

    def seed(self):
        """The starting set: the caller's, or SATURATE + swap polish on this table."""
        if self.initial_incumbent is not None:
            return self.problem.check_selection(self.initial_incumbent)
        from ..saturate import stoppable_saturate_polish

        with table_results():  # a seed on this table: no true-metric loop, no oracle
            return stoppable_saturate_polish(self.problem, stop=self.stopped).selected

    def load(self, sel):
        """Wait for the compiled kernels (:mod:`.loader`), then build the tables and offer
        the seed `sel`. False when the time limit ran out first (a Ctrl-C raises)."""
        if self.out_of_time():  # in the seed
            return False
        self.phase = "while the compiled kernels loaded"
        if not loader.wait(self.stopped):
            return False
        self.phase = "while its tables were built"
        directions = getattr(self.problem.geometry, "directions", None)
        tables = Tables(self.problem.support, self.problem.offset, self.k, self.problem.metric,
                        pairs=self.pairs, directions=directions)
        if self.out_of_time():  # a big table (1 s at 2,000 x 3,000): the seed stands
            return False
        self.tables = tables
        self.slack = self.tables.slack
        self.nodelp = make_node_lp(self.tables, self.node_lp)
        if self.nodelp is not None and self.time_limit is not None:
            self.nodelp.deadline = self.start + self.time_limit
        # the seed again, now certified by the separator (true-metric mode)
        self.incumbent, self.inc_value, self.level = None, -np.inf, -np.inf
        self.offer(sel)
        self.history[-1] = (self.elapsed(), self.inc_value, self.root_bound)
        return True

    # -- the search ----------------------------------------------------------------------
    def run(self):
        """Search until proven or stopped: ``(status, bound)``.

        The kernels load in the background (:mod:`.loader`) while SATURATE seeds the
        incumbent; a Ctrl-C or the time limit while they load (1-2 s in a fresh process)
        returns the seed with the root bound. A Ctrl-C raises KeyboardInterrupt where it
        lands and is remembered (:class:`~milpgrasp._interrupt.Sticky`): the check points
        (:meth:`checkpoint`) raise it again when a finalizer swallowed it.
        """
        with Sticky() as self.ctrl_c:
            try:
                return self._run()
            except MemoryError:
                return self.out_of_memory()

    def out_of_memory(self):
        """``(MEMORY_LIMIT, bound)`` after a MemoryError anywhere in the search.

        The incumbent stays (the k columns of largest sum when there is none yet). The
        bound is what was proven before, whatever the search's state: the root bound, the
        root LP's bound, a level an earlier search exhausted; never the open bound of a
        search that the error may have left half updated.
        """
        self.current = None  # its arrays are the likeliest garbage: let them go first
        if self.incumbent is None:
            self.incumbent = self.problem.largest_columns()
            self.inc_value = self.problem.margin(self.incumbent)
        bound = min(self.root_bound, self.lp_bound)
        if self.proven_level > -np.inf:
            bound = min(bound, self.proven_level)
        bound = max(bound, self.inc_value)
        self.note += "; out of memory (MemoryError): the bound proven before it"
        self.history.append((self.elapsed(), self.inc_value, bound))
        return Status.MEMORY_LIMIT, bound

    def checkpoint(self):
        """Raise a Ctrl-C that landed where Python swallows exceptions (a finalizer)."""
        if self.ctrl_c is not None:
            self.ctrl_c.check()

    def stopped(self):
        """The stop test of the seed and of the wait for the kernels: the clock (a
        remembered Ctrl-C raises)."""
        self.checkpoint()
        return self.out_of_time()

    def _run(self):
        self.current = None
        loader.start()
        status = None
        try:
            sel = self.seed()
            self.incumbent, self.inc_value = np.sort(sel), self.problem.margin(sel)  # until `load` certifies it
            self.level = level_above(self.inc_value, self.rel_gap, self.abs_gap, self.slack)
            self.history.append((self.elapsed(), self.inc_value, self.root_bound))
            if not self.load(sel):
                status = Status.TIME_LIMIT
        except KeyboardInterrupt:
            status = Status.INTERRUPTED
        if status is not None:
            if self.incumbent is None:  # stopped inside the heuristic: the k columns of largest sum
                self.incumbent = self.problem.largest_columns()
                self.inc_value = self.problem.margin(self.incumbent)
            bound = max(self.root_bound, self.inc_value)
            self.history.append((self.elapsed(), self.inc_value, bound))
            return status, bound
        if self.workers >= 2:
            status, bound = self.run_tasks()
            if status is not Status.OPTIMAL or gap_closed(self.inc_value, bound, self.rel_gap, self.abs_gap):
                return status, bound
            # true-metric mode: rows revealed later lowered the incumbent below the value the
            # level was raised for (an inexact separator); the level stays proven, search below it
            self.proven_level = bound
            self.level = level_above(self.inc_value, self.rel_gap, self.abs_gap, self.tables.slack)
        return self.run_single()

    def run_single(self):
        status = None
        self.current = LevelSearch(self.tables, lp=self.nodelp)
        try:
            while status is None:
                self.checkpoint()
                if self.out_of_time():
                    status = Status.TIME_LIMIT
                    break
                if self.out_of_nodes(self.current):
                    status = Status.NODE_LIMIT
                    break
                if self.root_lp():
                    status = Status.OPTIMAL
                    self.proven_level = min(self.proven_level, self.lp_bound) if self.proven_level > -np.inf \
                        else self.lp_bound
                    break
                before, t0 = self.current.nodes, time.perf_counter()
                code = self.current.run(self.level, self.slice_budget(self.current))
                self.adapt(self.current.nodes - before, time.perf_counter() - t0)
                if code == FOUND:
                    self.found(self.current.found.copy())
                elif code == EXHAUSTED:
                    self.proven_level = max(self.proven_level, self.level)
                    if gap_closed(self.inc_value, self.proven_level, self.rel_gap, self.abs_gap):
                        status = Status.OPTIMAL
                        break
                    # rows revealed by the separator lowered a set below the level it was
                    # accepted at: search again, from the level above the incumbent
                    self.nodes_done += self.current.nodes
                    self.level = level_above(self.inc_value, self.rel_gap, self.abs_gap, self.tables.slack)
                    self.current = LevelSearch(self.tables, lp=self.nodelp)
                if self.verbose:  # the open bound costs a pass over the table
                    self.progress(self.bound_single())
        except KeyboardInterrupt:
            status = Status.INTERRUPTED
        bound = self.proven_level if status is Status.OPTIMAL else self.bound_single()
        self.pair_cuts += self.current.pair_cuts
        self.nodes_done += self.current.nodes
        self.current = None
        self.history.append((self.elapsed(), self.inc_value, bound))
        self.progress(bound, force=True)
        return status, bound

    def bound_single(self):
        """Everything searched is below the level; the rest is below the search's open bound."""
        open_bound = self.current.open_bound() if self.current is not None else -np.inf
        bound = max(self.level, open_bound, self.inc_value)
        if self.proven_level > -np.inf:
            bound = min(bound, self.proven_level)  # an earlier search's proof (after a restart)
        return min(bound, max(min(self.root_bound, self.lp_bound), self.inc_value))

    # -- two processes -------------------------------------------------------------------
    def send_table(self, peer, peer_rows, verdict=False):
        """True-metric mode: the rows the worker lacks and the level (above the certified
        incumbent: the worker's own table would over-estimate it); `verdict` when this answers
        the worker's set. Returns the worker's row count."""
        t = self.tables
        peer.send(("table", t.rows[peer_rows:], t.offset[peer_rows:], self.level, verdict))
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
            if len(frontier) >= MIN_TASKS_PER_WORKER * self.workers:
                break
        return frontier

    def task(self, include, exclude):
        # a task's bound tightens the bound reported at a stop; +inf leaves it to the root's
        # (valid: every task is a part of the root). Compiled, it costs 0.2 ms on a 2,000 x
        # 3,000 table (a partition of the table took 50 ms, and the root has a task per
        # candidate: a 2 s limit took 60 s); still skipped once the time is up
        if self.out_of_time():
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
        try:
            tasks = collections.deque(self.task(i, e) for i, e in self.make_tasks())
            while status is None:
                self.checkpoint()
                # never started past the limit: time_left() >= WORKER_MIN_SECONDS
                if (peer is None and self.elapsed() >= self.spawn_delay and self.time_left() >= WORKER_MIN_SECONDS
                        and (tasks or self.current is not None)):
                    peer = WorkerProcess(self.tables, self.k, self.rel_gap, self.abs_gap, self.incumbent,
                                         getattr(self.problem.geometry, "directions", None),
                                         lazy_level=self.level if self.separate is not None else None,
                                         node_lp=self.node_lp)
                    peer_rows = self.tables.n_directions
                    if self.separate is not None:
                        self.slice_seconds = LAZY_SLICE_SECONDS
                    self.note = "; two processes"
                if peer is not None:
                    for msg in peer.poll():
                        kind = msg[0]
                        if kind == "inc":
                            self.offer(msg[1])
                        elif kind == "cand":  # true-metric mode: certify it, answer with the verdict
                            self.found(msg[1])
                            peer_rows = self.send_table(peer, peer_rows, verdict=True)
                        elif kind == "nodes":
                            self.peer_nodes = max(self.peer_nodes, msg[1])
                        elif kind == "want":
                            self.peer_nodes = max(self.peer_nodes, msg[1])
                            worker_task = None
                            worker_idle = True
                        elif kind == "gift":
                            split_asked = False
                            tasks.extend(self.task(i, e) for i, e in msg[1])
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
                            peer.send(("task", worker_task[0], worker_task[1]))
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
                            peer.send(("split",))
                            split_asked = True
                        for msg in peer.poll(0.01):
                            peer.pending.append(msg)
                        if self.out_of_time():
                            status = Status.TIME_LIMIT
                        elif self.out_of_nodes():
                            status = Status.NODE_LIMIT
                        continue
                if self.out_of_time():
                    status = Status.TIME_LIMIT
                    break
                if self.out_of_nodes(self.current):
                    status = Status.NODE_LIMIT
                    break
                if self.root_lp():
                    status = Status.OPTIMAL
                    break
                before, t0 = self.current.nodes, time.perf_counter()
                code = self.current.run(self.level, self.slice_budget(self.current))
                self.adapt(self.current.nodes - before, time.perf_counter() - t0)
                if code == FOUND:
                    rows_before = self.tables.n_directions
                    improved = self.found(self.current.found.copy())
                    if peer is not None and self.separate is not None:
                        if improved or self.tables.n_directions > rows_before:
                            peer_rows = self.send_table(peer, peer_rows)
                    elif improved and peer is not None:
                        peer.send(("inc", self.incumbent))
                elif code == EXHAUSTED:
                    self.nodes_done += self.current.nodes
                    self.pair_cuts += self.current.pair_cuts
                    self.current = None
                self.progress(self.level)
        except KeyboardInterrupt:
            status = Status.INTERRUPTED
        finally:
            if peer is not None:
                peer_bound, peer_nodes, late = peer.finish(status is Status.OPTIMAL)
                self.peer_nodes = max(self.peer_nodes, peer_nodes)
                self.note = self.note.replace("; two processes", f"; two processes ({self.peer_nodes} nodes in the second)"
                                              + peer.error_note())
                for msg in late:
                    if msg[0] in ("inc", "cand"):
                        self.offer(msg[1])
                    elif msg[0] == "gift":
                        gifts_late.extend(self.task(i, e) for i, e in msg[1])
        if status is Status.OPTIMAL:
            bound = min(self.level, self.lp_bound)
        elif tasks is None:
            bound = max(min(self.root_bound, self.lp_bound), self.inc_value)  # stopped before the root was split
        else:
            parts = [self.level, self.inc_value]
            if self.current is not None:
                parts.append(self.current.open_bound())
                self.nodes_done += self.current.nodes
                self.current = None
            if worker_task is not None:
                parts.append(worker_task[2] if peer_bound is None else peer_bound)
            parts.extend(t[2] for t in tasks)
            parts.extend(t[2] for t in gifts_late)
            bound = min(max(parts), max(min(self.root_bound, self.lp_bound), self.inc_value))
        self.history.append((self.elapsed(), self.inc_value, bound))
        self.progress(bound, force=True)
        return status, bound


class WorkerProcess(Link):
    """The second search: a fresh interpreter (``python -m milpgrasp.solvers.dsearch.worker FD``).

    Never a fork: a forked HiGHS thread pool can deadlock. Messages (pickled tuples over a
    socket pair; the table itself in a temporary ``.npz`` file): to the worker
    ``("start", path, ...)``, ``("task", include, exclude)``, ``("inc", selected)``,
    ``("stop",)``; from it ``("want", nodes)`` (ready for a task; the previous one is
    exhausted), ``("inc", selected)``, ``("nodes", nodes)`` and, after a stop,
    ``("stopped", open_bound, nodes)``.

    True-metric mode (``lazy_level``, the driver has a separator): the worker never trusts its
    own table's value of a set, and searches at the driver's level (``lazy_level`` at the
    start). It sends a set it finds as ``("cand", selected)`` and waits for ``("table", rows,
    offsets, level, True)``: the rows the separator added since its last table (appended to
    its own; its search goes on over them) and the driver's level, above the certified
    incumbent. The driver sends the same message with False (not the verdict on a set of
    the worker's) whenever its own finds grow the table or raise the level. A worker's table is always a subset of the driver's rows, so its proofs
    and bounds hold on the driver's.
    """

    def __init__(self, tables, k, rel_gap, abs_gap, incumbent, directions=None, *, lazy_level=None, node_lp=True):
        ours, theirs = socket.socketpair()
        env = dict(os.environ)
        root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
        env["PYTHONPATH"] = os.pathsep.join([root] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
        for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
            env.setdefault(var, "1")
        self.stderr = tempfile.TemporaryFile()  # noqa: SIM115  (read and closed in error_note)
        # the table goes through a file (a 2 MB message would block this process in the send
        # until the worker, still importing, reads it): an anonymous one, unlinked from the
        # start and handed over as a descriptor, so that a killed process (this one or the
        # worker) leaves nothing in the temporary directory (a named file of up to 47 MB
        # stayed there after each killed parent); its space is freed when both have closed it
        self.table_file = tempfile.TemporaryFile(prefix="dsearch-", suffix=".npz")  # noqa: SIM115
        self.pending = []
        self.alive = True
        self.spoke = False
        try:
            self.proc = subprocess.Popen(
                [sys.executable, "-m", "milpgrasp.solvers.dsearch.worker", str(theirs.fileno())],
                pass_fds=(theirs.fileno(), self.table_file.fileno()), stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                stderr=self.stderr, env=env,
            )
        except BaseException:
            ours.close()
            self.stderr.close()
            self.table_file.close()
            raise
        finally:
            theirs.close()
        Link.__init__(self, Connection(ours.detach()))
        try:
            arrays = {"rows": tables.rows, "offset": tables.offset}
            if directions is not None:
                arrays["directions"] = np.asarray(directions)
            np.savez(self.table_file, **arrays)
            self.table_file.flush()
            table_fd = self.table_file.fileno()  # the same number in the worker (pass_fds)
        finally:
            self.table_file.close()  # the worker's descriptor keeps the file until it has read it
        self.send(("start", table_fd, k, tables.metric, tables.use_pairs or not tables.q1, rel_gap, abs_gap,
                   incumbent, lazy_level, node_lp))

    def poll(self, timeout=0.0):
        out, self.pending = self.pending, []
        got = super().poll(timeout)
        self.spoke = self.spoke or bool(got)
        return out + got

    def finish(self, proven, timeout=0.3):
        """Stop the worker: ``(open bound of its task or None, its nodes, other messages)``; the
        process is reaped."""
        bound, nodes, late = None, 0, []
        self.send(("stop",))
        # a worker that never spoke is still importing: no bound to wait for
        deadline = time.perf_counter() + (0.05 if proven or not self.spoke else timeout)
        while self.alive and time.perf_counter() < deadline:
            for msg in self.poll(0.02):
                if msg[0] == "stopped":
                    bound, nodes = msg[1], msg[2]
                    deadline = 0.0
                elif msg[0] in ("nodes", "want"):
                    nodes = max(nodes, msg[1])
                else:
                    late.append(msg)
        self.alive = False
        self.conn.close()
        try:
            self.proc.wait(timeout=0.2)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        late.extend(self.pending)
        return bound, nodes, late

    def error_note(self):
        try:
            self.stderr.seek(0)
            text = self.stderr.read().decode("utf-8", "replace").strip()
        except (OSError, ValueError):
            text = ""
        finally:
            self.stderr.close()
        return f" (its error output: {text[-300:]})" if text else ""


def _ignore_sigint():
    signal.signal(signal.SIGINT, signal.SIG_IGN)
