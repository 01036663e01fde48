"""LP bounds at the top levels of the direction search.

The direction search's own tests (each row's top-r sum, antipodal pairs) are cheap and
local; near the root they let through nodes whose LP relaxation is far below the level.
On vase k = 11 at the level 1.5, the LP bound of the nodes the plain search visits was
below the level at all of 60 sampled nodes with 5, 6 or 7 contacts left to choose, at
97% of those with 8 and at 88% of those with 9 left, while such a node roots a subtree of
200-8,000 nodes (``docs/benchmarks.md``, after section "dsearch"). So the search asks for
an LP verdict (:meth:`NodeLP.check`) before it evaluates a node with many contacts left
(the kernel's ``LPCHECK`` return), and prunes the node when the LP bound is below the
level (section "dsearch_lp" measures the effect).

The LP is the relaxation kit's (:mod:`milpgrasp.solvers.relax`, shared with method
"bnb": a :class:`~milpgrasp.solvers.relax.RowPool` of generated rows, idle ones deleted,
warm-started dual simplex, and its one row-generation loop
:func:`~milpgrasp.solvers.relax.solve_node`). The verdict rests on the Lagrangian bound of
the LP's row duals (:func:`~milpgrasp.solvers.relax.lagrangian_bound`), recomputed from
the table: an inexact LP or an unconverged row set can weaken it, never make it invalid. Each check also rounds its LP point to a set (the selected candidates and
the free ones of largest LP value), which the search offers as an incumbent.

Where the LP pays depends on the instance: at k = 7 its bound is weak (the root LP is
1.4x the optimum) and a check costs 2 ms against 10-50 us a node, so checks below the top
levels cost more than they save; at k = 11 they save 2-20x. So the depth is tuned as the
search runs (:meth:`NodeLP.tune`): ``lp_r``, the fewest contacts left at which a node is
checked, starts at 1 and is raised past the lowest checked level, for good, as soon as
the checks there cost more than they save (their cut rate times the mean kernel time of
a subtree there). Starting low matters: the search is depth-first, and levels checked
only later would find most of the tree already searched without them.
"""

import time

import numpy as np

from ..relax import RowPool, lp_rounding, row_family, solve_node
from ..relax.node import BAD, GOOD
from .codes import EXCLUDED, FREE, SELECTED
from .surrogate import SurrogateRows

# a kernel's status array is a node state of the kit as it stands
assert (SELECTED, EXCLUDED) == (GOOD, BAD)

__all__ = ["NodeLP", "make_node_lp"]


def make_node_lp(tables, node_lp):
    """The NodeLP of a search for the option `node_lp` (True: tuned; an int: fixed ``lp_r``;
    False: None, no LP)."""
    if node_lp is False:
        return None
    return NodeLP(tables, lp_r=None if node_lp is True else int(node_lp))


class NodeLP:
    """LP verdicts on direction-search nodes of one table.

    Parameters
    ----------
    tables : Tables
    max_rows : int, default 200
        Rows kept in the LP (the idle ones are deleted past it).
    rows_per_round : int, default 25
        Violated rows added per row-generation round.
    max_rounds : int, default 20
        Row-generation rounds per check at most (the verdict is "keep" past them).
    lp_r : int, optional
        Check the nodes with at least this many contacts left, fixed; default: tuned,
        starting at 1.

    With Lagrangian slots in the table (``tables.n_slots``, :mod:`.surrogate`) each LP's
    row weights are written into one, and a node whose slot rows already rule it out is
    pruned before its LP is solved (a check and a cut, counted in ``slot_cuts`` too).

    Attributes
    ----------
    checks, cuts : int
        Nodes checked and nodes pruned.
    slot_cuts : int
        Of the cuts, those by the slot rows, without an LP.
    seconds : float
        Time spent in checks.
    lp_r : int
        The fewest contacts left at which nodes are checked now.
    rcount : (k + 1,) int64
        Nodes the kernel evaluated with r contacts left (filled by the kernel).
    deadline : float or None
        A :func:`time.perf_counter` time (the solve's time limit) past which a check solves
        no further LP and keeps its node (the kernel evaluates it): one row-generation
        round takes up to 0.05 s on a 2,000 x 3,000 table, a whole check 0.4 s.
    """

    MIN_CHECKS = 10  # checks at a level before its verdict is trusted
    SUBTREE_SHARE = 1.0  # a pruned node's subtree, as a share of the mean subtree of its level

    def __init__(self, tables, *, max_rows=200, rows_per_round=25, max_rounds=20, lp_r=None):
        self.rows_per_round = int(rows_per_round)
        self.max_rounds = int(max_rounds)
        self.tables = tables
        self.pool = RowPool.of(tables.rows, tables.offset, tables.k, tables.metric, max_rows)
        n, k = tables.n_candidates, tables.k
        # initial rows: the tightest at the uniform point
        self.pool.add(self.pool.tightest(np.full(n, k / n), 20))
        self.checks = 0
        self.cuts = 0
        self.seconds = 0.0
        self.fixed = lp_r is not None
        self.lp_r = int(lp_r) if self.fixed else 1
        self.rcount = np.zeros(k + 1, dtype=np.int64)
        self.r_checks = np.zeros(k + 1, dtype=np.int64)
        self.r_cuts = np.zeros(k + 1, dtype=np.int64)
        self.r_seconds = np.zeros(k + 1)
        self.kernel_calls = 0
        self.kernel_nodes = 0
        self.kernel_seconds = 0.0
        self.idle_calls = 0
        self.idle_seconds = 0.0
        self.deadline = None
        self.surrogates = SurrogateRows(tables) if tables.n_slots else None

    @property
    def slot_cuts(self):
        return 0 if self.surrogates is None else self.surrogates.cuts

    def _late(self):
        return self.deadline is not None and time.perf_counter() >= self.deadline

    def retable(self, tables):
        """Continue on a table with rows appended: they join the family the rows are generated from."""
        if tables is self.tables:
            return
        self.pool.grow(row_family(tables.rows, tables.offset, tables.metric))
        self.tables = tables
        if self.surrogates is not None:
            self.surrogates.retable(tables)

    def check(self, status, level, slack):
        """The LP verdict on a node: ``(pruned, rounded)``.

        `pruned` is True when the Lagrangian bound of the node's LP is below
        ``level - slack`` (no set of the node reaches the level); `rounded` is the
        LP point rounded to a k-set of the node (None when no LP was solved). Past the
        `deadline` the check ends after the LP solve it is in, keeping the node unless a
        bound already prunes it.
        """
        if self._late():
            return False, None  # not a check: no LP solved, the node kept
        start = time.perf_counter()
        self.checks += 1
        good = status == SELECTED
        r = self.tables.k - int(good.sum())
        pruned, rounded = False, None
        try:
            free = status == FREE
            if r < 0 or r > int(free.sum()):
                pruned = True
                return pruned, rounded
            if self.surrogates is not None and self.surrogates.prunes(good, free, r, level, slack):
                pruned = True
                return pruned, rounded

            def on_round(rnd):
                return rnd.bound < level - slack or self._late()

            # the first solve and max_rounds rounds of rows, each solve's bound tested
            run = solve_node(self.pool, status, self.tables.k, rows_per_round=self.rows_per_round,
                             max_solves=self.max_rounds + 1, on_round=on_round)
            pruned = run.last is not None and run.last.bound < level - slack
            if run.last is not None and self.surrogates is not None:
                self.surrogates.install(run.last.g, run.last.lam_b)
            if run.last is not None:
                rounded = lp_rounding(status, run.last.sol.z, run.last.g, self.tables.k)  # largest z, ties by g
            self.pool.purge()
            return pruned, rounded
        finally:
            spent = time.perf_counter() - start
            self.seconds += spent
            if 0 <= r <= self.tables.k:
                self.r_checks[r] += 1
                self.r_seconds[r] += spent
                if pruned:
                    self.r_cuts[r] += 1
            if pruned:
                self.cuts += 1

    def kernel_time(self, nodes, seconds):
        """Report the work of a kernel call (for the tuning).

        A call costs a fixed overhead (the arguments, the state rebuilt on entry: tens of
        microseconds on a 3,000-row table) besides its nodes; calls that evaluated no
        node (a check right after backtracking) measure it, and it is taken out of the
        others, so that a search interrupted by checks every few nodes still gets its
        time per node right.
        """
        if nodes <= 0:
            self.idle_calls += 1
            self.idle_seconds += float(seconds)
        else:
            self.kernel_calls += 1
            self.kernel_nodes += int(nodes)
            self.kernel_seconds += float(seconds)

    def call_overhead(self):
        """Seconds a kernel call costs besides its nodes (0 until measured)."""
        return self.idle_seconds / self.idle_calls if self.idle_calls else 0.0

    def node_seconds(self):
        """Kernel seconds per node, the calls' overhead taken out (None until measured)."""
        if self.kernel_nodes <= 0:
            return None
        work = self.kernel_seconds - self.kernel_calls * self.call_overhead()
        return max(work, 0.1 * self.kernel_seconds) / self.kernel_nodes

    def _saving(self, r, cut_rate):
        """Kernel seconds a check at level r is expected to save, at this cut rate."""
        below = int(self.rcount[: r + 1].sum())
        if self.rcount[r] <= 0:  # no node of the level got past its check: no subtree measured
            return np.inf if cut_rate > 0 else 0.0
        per_node = self.node_seconds()
        if per_node is None:
            return np.inf  # no kernel time measured yet: keep checking
        return cut_rate * self.SUBTREE_SHARE * below / self.rcount[r] * per_node

    def tune(self):
        """Raise ``lp_r`` past the lowest checked level if its checks cost more than they save."""
        r0 = self.lp_r
        if self.fixed or r0 > self.tables.k or self.r_checks[r0] < self.MIN_CHECKS:
            return
        cost = self.r_seconds[r0] / self.r_checks[r0] + self.call_overhead()  # a check re-enters the kernel
        if self._saving(r0, self.r_cuts[r0] / self.r_checks[r0]) < cost:
            self.lp_r = r0 + 1
