"""The driver of method "dsearch": incumbent, levels, limits, Ctrl-C.

The search proves levels: with the incumbent at value ``v`` the level is
``T = level_above(v)``, the smallest value above ``v`` that :func:`gap_closed` accepts as a
bound for ``v``. A set found at ``T`` becomes the incumbent and ``T`` rises; the part of
the search already done stays proven (it was below a lower level). When the search of
``T`` is exhausted no set reaches ``T``, so ``T`` is the bound.

With ``workers=2`` the levels are searched by two processes (:mod:`.parallel`).
"""

import time

import numpy as np

from ..._interrupt import Sticky
from ..._logging import get_logger, progress
from ...report import table_results
from ...result import Status, gap_closed
from ..relax import root_bound
from .._memory import capped_by_trivial
from .codes import EXHAUSTED, FOUND
from . import loader
from .kicks import Kicker, kicks_apply
from .nodelp import make_node_lp
from .parallel import ParallelRun
from .search import LevelSearch, Tables, rounding_slack

__all__ = ["Driver", "level_above"]

_log = get_logger(__name__)

SLICE_SECONDS = 0.05  # one kernel call, at most about this long (Ctrl-C, clocks, messages)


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


class Driver(ParallelRun):
    """One solve: the incumbent, the level, the searches, the history."""

    def __init__(self, problem, options, budget):
        self.problem = problem
        self.k = problem.k
        self.options = options  # a DsearchOptions, checked against the problem
        self.budget = budget  # the time and node limits (a Budget)
        self.nodelp = None  # the NodeLP of this process, built with the tables
        self.start = budget.start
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
        self.slice_nodes = 200  # nodes of the next kernel call (`adapt`)
        self.slice_seconds = SLICE_SECONDS
        self.lp_bound = np.inf  # the root LP relaxation's bound, computed once half the time is gone
        self.lp_tried = False
        self.last_print = self.start
        self.note = ""
        self.phase = "in the SATURATE seed"  # where a stop before the search lands (`run`, `load`)
        self.ctrl_c = None  # the Sticky catcher while `run` runs
        self.stopped_search = None  # the one-process search a stop left unfinished (its frontier: .frontier)
        self.kicker = Kicker(problem) if kicks_apply(problem, options) else None  # (:mod:`.kicks`)

    # -- bookkeeping ---------------------------------------------------------------------
    def elapsed(self):
        return time.perf_counter() - self.start

    def nodes(self, search=None):
        return self.nodes_done + self.peer_nodes + (0 if search is None else search.nodes)

    def out_of_nodes(self, search=None):
        return self.budget.out_of_nodes(self.nodes(search))

    def limit_reached(self, search=None):
        """TIME_LIMIT or NODE_LIMIT once a limit has run out, else None (a Ctrl-C is the check
        points' to raise)."""
        if self.budget.expired():
            return Status.TIME_LIMIT
        return Status.NODE_LIMIT if self.out_of_nodes(search) else None

    def slice_budget(self, search):
        """Nodes of the next kernel call: about `slice_seconds` of them, within the limits."""
        nodes = self.slice_nodes
        left = self.budget.nodes_left(self.nodes(search))
        if left is not None:
            nodes = min(nodes, left)
        if self.budget.deadline is not None:
            nodes = min(nodes, max(1, int(self.slice_nodes * max(self.budget.left(), 0.0) / self.slice_seconds)))
        return nodes

    def adapt(self, nodes, seconds):
        """Aim each kernel call at `slice_seconds` from the last call's speed."""
        if nodes > 0 and seconds > 0:
            rate = nodes / seconds
            self.slice_nodes = int(min(max(rate * self.slice_seconds, 1), 4 * self.slice_nodes + 1))

    def progress(self, bound, force=False):
        if not self.options.verbose:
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
        limit spends a quarter of the time left at most (0.3 s on the suite) on the root
        LP of the relaxation kit (:func:`~milpgrasp.solvers.relax.root_bound`: rows
        generated, Lagrangian bound), a valid bound for every set. True when that bound
        closes the gap.
        """
        limit = self.budget.time_limit
        if self.lp_tried or limit is None or self.budget.elapsed() < 0.5 * limit:
            return False
        self.lp_tried = True
        t = self.tables
        until = time.perf_counter() + max(0.25 * self.budget.left(), 0.05)
        bound, _ = root_bound(t.rows, t.offset, self.k, t.metric, stop=lambda: time.perf_counter() >= until)
        if np.isfinite(bound):
            self.lp_bound = max(bound, self.inc_value)
            self.note += f"; root LP bound {bound:.6g}"
        else:  # its share of the time ran out before the first bound (a loaded machine)
            self.note += "; root LP stopped before a bound"
        return gap_closed(self.inc_value, self.lp_bound, self.options.rel_gap, self.options.abs_gap)

    # -- incumbents ----------------------------------------------------------------------
    def kick(self):
        """One kick (:mod:`.kicks`) when one is due: True when it raised the incumbent."""
        kicker = self.kicker
        if kicker is None or self.incumbent is None or not kicker.due(self.elapsed()):
            return False
        sel = kicker.kick(self.incumbent, self.inc_value, stop=self.budget.expired)
        return sel is not None and self.offer(sel)

    def certify(self, sel):
        """The set's margin after the separator has revealed its missing rows (true-metric mode)."""
        margin = self.tables.margin(sel)
        if self.options.separate is None:
            return margin
        # the rows of every separator call on this set are appended at once (a grow copies the
        # table: one per set, not one per call)
        added_rows, added_offset = [], []
        for _ in range(100):
            out = self.options.separate(np.array(sel, dtype=np.int64))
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
            added_rows.append(new_rows)
            added_offset.append(new_offset)
            block = new_rows[:, sel]
            lower = min(margin, float(((block.max(axis=1) if self.tables.q1 else block.sum(axis=1)) - new_offset).min()))
            if not lower < margin:
                break  # rows that do not lower the set: its value is known
            margin = lower
        if added_rows:
            new_rows = np.vstack(added_rows)
            self.tables = self.tables.grow(new_rows, np.concatenate(added_offset))
            self.rows_added += new_rows.shape[0]
            for s in self.searches():
                s.retable(self.tables)  # and the NodeLP with them (a new search retables it too)
            margin = self.tables.margin(sel)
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
            self.level = max(self.level, level_above(value, self.options.rel_gap, self.options.abs_gap, self.slack))
            self.history.append((self.elapsed(), value, max(self.root_bound, value)))
            return True
        return False

    def found(self, sel):
        """A set the search accepted: offered, then swap-polished and offered again."""
        improved = self.offer(sel)
        if improved and self.options.separate is None:
            from ..polish import polish_indices

            polished, swaps = polish_indices(self.problem, self.incumbent, stop=self.budget.expired)
            if swaps:
                self.offer(polished)
        return improved

    def seed(self):
        """The starting set: the caller's, or SATURATE + swap polish on this table."""
        if self.options.incumbent is not None:
            return self.problem.check_selection(self.options.incumbent)
        from ..saturate import stoppable_saturate_polish

        with table_results():  # a seed on this table: no true-metric loop, no oracle
            return stoppable_saturate_polish(self.problem, stop=self.stopped).selected

    def load(self, sel):
        """Wait for the compiled kernels (:mod:`.loader`), then build the tables and offer
        the seed `sel`. False when the time limit ran out first (a Ctrl-C raises)."""
        if self.budget.expired():  # in the seed
            return False
        self.phase = "while the compiled kernels loaded"
        if not loader.wait(self.stopped):
            return False
        self.phase = "while its tables were built"
        directions = getattr(self.problem.geometry, "directions", None)
        tables = Tables(self.problem.support, self.problem.offset, self.k, self.problem.metric,
                        pairs=self.options.pairs, directions=directions, slots=self.options.slots())
        if self.budget.expired():  # a big table (1 s at 2,000 x 3,000): the seed stands
            return False
        self.tables = tables
        self.slack = self.tables.slack
        self.nodelp = make_node_lp(self.tables, self.options.node_lp)
        if self.nodelp is not None:
            self.nodelp.deadline = self.budget.deadline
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
        bound = capped_by_trivial(self.problem, min(self.root_bound, self.lp_bound))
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
        return self.budget.expired()

    def _run(self):
        self.current = None
        loader.start()
        status = None
        try:
            sel = self.seed()
            self.incumbent, self.inc_value = np.sort(sel), self.problem.margin(sel)  # until `load` certifies it
            self.level = level_above(self.inc_value, self.options.rel_gap, self.options.abs_gap, self.slack)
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
        if self.options.workers >= 2:
            status, bound = self.run_tasks()
            if status is not Status.OPTIMAL or gap_closed(self.inc_value, bound, self.options.rel_gap, self.options.abs_gap):
                return status, bound
            # true-metric mode: rows revealed later lowered the incumbent below the value the
            # level was raised for (an inexact separator); the level stays proven, search below it
            self.proven_level = bound
            self.level = level_above(self.inc_value, self.options.rel_gap, self.options.abs_gap, self.tables.slack)
        return self.run_single()

    def run_single(self):
        status = None
        self.current = LevelSearch(self.tables, lp=self.nodelp)
        try:
            while status is None:
                self.checkpoint()
                status = self.limit_reached(self.current)
                if status is not None:
                    break
                if self.root_lp():
                    status = Status.OPTIMAL
                    self.proven_level = min(self.proven_level, self.lp_bound) if self.proven_level > -np.inf \
                        else self.lp_bound
                    break
                self.kick()
                before, t0 = self.current.nodes, time.perf_counter()
                code = self.current.run(self.level, self.slice_budget(self.current))
                self.adapt(self.current.nodes - before, time.perf_counter() - t0)
                if code == FOUND:
                    self.found(self.current.found.copy())
                elif code == EXHAUSTED:
                    self.proven_level = max(self.proven_level, self.level)
                    if gap_closed(self.inc_value, self.proven_level, self.options.rel_gap, self.options.abs_gap):
                        status = Status.OPTIMAL
                        break
                    # rows revealed by the separator lowered a set below the level it was
                    # accepted at: search again, from the level above the incumbent
                    self.nodes_done += self.current.nodes
                    self.level = level_above(self.inc_value, self.options.rel_gap, self.options.abs_gap, self.tables.slack)
                    self.current = LevelSearch(self.tables, lp=self.nodelp)
                if self.options.verbose:  # the open bound costs a pass over the table
                    self.progress(self.bound_single())
        except KeyboardInterrupt:
            status = Status.INTERRUPTED
        bound = self.proven_level if status is Status.OPTIMAL else self.bound_single()
        self.pair_cuts += self.current.pair_cuts
        self.nodes_done += self.current.nodes
        self.stopped_search = None if status is Status.OPTIMAL else self.current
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
