"""The direction search on one table: tables, one resumable level search, node bounds.

:class:`Tables` holds the arrays the kernel reads (built once per table; rebuilt when
rows are added); :class:`LevelSearch` is the search of one sub-problem (some candidates
forced in, some excluded) at a level, resumable in node-budget slices; it is both the
unit of work of the driver and the entry point for a hybrid (:func:`prove_level`).
"""

import time
from dataclasses import dataclass

import numpy as np

from . import codes, loader
from .codes import BUDGET, EXCLUDED, EXHAUSTED, FOUND, FREE, LPCHECK, SELECTED

__all__ = ["LevelOutcome", "LevelSearch", "Tables", "node_upper_bound", "prove_level", "rounding_slack"]

EPS = np.finfo(float).eps


def rounding_slack(support, offset, k):
    """An absolute slack above the rounding error of any sum of ``k`` table entries and an offset.

    A test ``value >= need`` in the kernel passes whenever ``value >= need - slack``, so a
    set whose exact margin reaches the level is never pruned by rounding.
    """
    return _slack(float(np.abs(support).max(initial=0.0)), float(np.abs(offset).max(initial=0.0)), k)


def _slack(support_max, offset_max, k):
    """:func:`rounding_slack` from the largest ``|entry|`` and ``|offset|`` (a grown table's
    slack from its parts' maxima, without a pass over the whole table)."""
    return 8.0 * (k + 2) * EPS * (k * support_max + offset_max + 1.0)


class Tables:
    """The arrays of one table for the kernel.

    Parameters
    ----------
    support : (n_directions, n_candidates) float
    offset : (n_directions,) float
    k : int
    metric : {"qinf", "q1"}
    pairs : bool
        Detect rows with disjoint positive supports (antipodal directions of frictionless
        contacts) for the joint test (Q∞ only).
    directions : (n_directions, dim) float, optional
        The rows' directions: each row is paired with its antipode where their supports
        are disjoint; without them (or for rows left unpaired) the pairs are read off
        the table (:func:`.kernels.disjoint_partners`).
    slots : int, default 0
        Rows reserved after the table's own for the Lagrangian rows of node LPs
        (:mod:`.surrogate`; Q∞ only): ``slot_start`` is the first, ``n_slots`` their count.
        Each repeats the first row until written. :meth:`table_rows` is the table without them.
    """

    def __init__(self, support, offset, k, metric, *, pairs=True, directions=None, slots=0):
        # a fresh writeable copy: numba compiles (and caches) one specialisation per array
        # type, and a read-only table would make a second one
        support = np.asarray(support, dtype=np.float64)
        offset = np.asarray(offset, dtype=np.float64)
        self.k = int(k)
        self.metric = metric
        self.q1 = metric == "q1"
        m = support.shape[0]
        self.slot_start = m
        self.n_slots = int(slots) if slots and not self.q1 and m else 0
        if self.n_slots:  # one copy of the table, the slots (copies of its first row) appended
            support = np.vstack([support, np.repeat(support[:1], self.n_slots, axis=0)])
            offset = np.concatenate([offset, np.repeat(offset[:1], self.n_slots)])
        self.rows = support if self.n_slots else np.array(support, dtype=np.float64, order="C", copy=True)
        self.cols = np.ascontiguousarray(self.rows.T)
        self.offset = offset if self.n_slots else np.array(offset, dtype=np.float64, order="C", copy=True)
        self.order = loader.kernels().sort_rows(self.rows)
        self.nonneg = self.rows.min(axis=1) >= 0.0
        self.use_pairs = bool(pairs) and not self.q1
        self.partner = np.full(self.rows.shape[0], -1, dtype=np.int64)  # the slots have none
        if self.use_pairs:
            self.partner[:m] = loader.kernels().disjoint_partners(self.rows[:m], 0.0)
            if directions is not None and len(directions) == m:
                self._antipodes(np.asarray(directions, dtype=np.float64))
            self.use_pairs = bool((self.partner >= 0).any())
        self.maxima = (float(np.abs(self.rows).max(initial=0.0)), float(np.abs(self.offset).max(initial=0.0)))
        self.slack = _slack(*self.maxima, self.k)

    def table_rows(self):
        """``(rows, offset)`` of the table without the Lagrangian slots (the rows of the
        problem and those a separator added)."""
        if self.n_slots == 0:
            return self.rows, self.offset
        keep = np.r_[0:self.slot_start, self.slot_start + self.n_slots:self.rows.shape[0]]
        return self.rows[keep], self.offset[keep]

    def _antipodes(self, directions):
        keys = {tuple(np.round(d, 9)): j for j, d in enumerate(directions)}
        for j, d in enumerate(directions):
            jp = keys.get(tuple(np.round(-d, 9)))
            if jp is None or jp == j:
                continue
            if np.all(np.minimum(self.rows[j], self.rows[jp]) <= 0.0):
                for a in (j, jp):  # drop the table's own choice for either row
                    other = self.partner[a]
                    if other >= 0:
                        self.partner[other] = -1
                self.partner[j], self.partner[jp] = jp, j

    @property
    def n_directions(self):
        return self.rows.shape[0]

    @property
    def n_candidates(self):
        return self.rows.shape[1]

    def margin(self, selected):
        sel = np.asarray(selected, dtype=np.int64)
        block = self.rows[:, sel]
        agg = block.max(axis=1) if self.q1 else block.sum(axis=1)
        return float((agg - self.offset).min())

    def grow(self, new_rows, new_offset):
        """The same table with rows appended (true-metric mode).

        Only the new rows are sorted; they get no antipodal partner (the pair test is a cut,
        valid for any set of disjoint pairs), so a grow costs a copy, not a rebuild (which
        searched every pair of rows again: 0.003 s a grow at 3,000 rows, hundreds of grows).
        """
        new_rows = np.array(np.atleast_2d(new_rows), dtype=np.float64, order="C")
        new_offset = np.array(np.atleast_1d(new_offset), dtype=np.float64)
        grown = object.__new__(Tables)
        grown.rows = np.vstack([self.rows, new_rows])
        grown.cols = np.ascontiguousarray(grown.rows.T)
        grown.offset = np.concatenate([self.offset, new_offset])
        grown.k, grown.metric, grown.q1 = self.k, self.metric, self.q1
        grown.order = np.vstack([self.order, loader.kernels().sort_rows(new_rows)])
        grown.nonneg = np.concatenate([self.nonneg, new_rows.min(axis=1) >= 0.0])
        grown.use_pairs = self.use_pairs
        grown.partner = np.concatenate([self.partner, np.full(new_rows.shape[0], -1, dtype=np.int64)])
        grown.maxima = (max(self.maxima[0], float(np.abs(new_rows).max(initial=0.0))),
                        max(self.maxima[1], float(np.abs(new_offset).max(initial=0.0))))
        grown.slack = _slack(*grown.maxima, grown.k)  # = rounding_slack(grown.rows, grown.offset, k)
        grown.slot_start, grown.n_slots = self.slot_start, self.n_slots
        return grown


def node_upper_bound(tables, status):
    """An upper bound on the margin of every k-set of a node (``status``: FREE/SELECTED/EXCLUDED).

    Q∞: ``min_j (sum of the selected entries + the r largest free ones - offset)``; Q1:
    ``min_j (largest selected or free entry - offset)``. ``-inf`` for an empty node.
    Compiled (:func:`.kernels.node_bound`): it walks each row's sorted order, 0.2 ms on a
    2,000 x 3,000 table where a partition of the rows took 0.24 s (and a stopped search's
    bound needs one per level of its stack).
    """
    status = np.ascontiguousarray(status, dtype=np.int8)
    return float(loader.kernels().node_bound(tables.rows, tables.order, tables.offset, tables.k, tables.q1, status))


class LevelSearch:
    """A resumable depth-first direction search of one sub-problem.

    Parameters
    ----------
    tables : Tables
    include : (n_in,) int, optional
        Candidates forced into every set.
    exclude : (n_out,) int, optional
        Candidates excluded from every set.
    lp : NodeLP, optional
        LP verdicts on the nodes with at least ``lp.lp_r`` contacts left to choose
        (:mod:`.nodelp`); without it the search solves no LP.
    """

    def __init__(self, tables, include=(), exclude=(), *, lp=None):
        self.lp = lp
        if lp is not None:
            lp.retable(tables)
        self.include = np.unique(np.asarray(include, dtype=np.int64))
        self.exclude = np.unique(np.asarray(exclude, dtype=np.int64))
        self._allocate(tables)
        self.status[:] = FREE
        self.status[self.exclude] = EXCLUDED
        self.status[self.include] = SELECTED
        self.ist[:] = 0
        self.ist[codes.I_EXPAND] = 1
        self.ist[codes.I_NSEL] = self.include.size
        if self.include.size > tables.k:
            self.ist[codes.I_EXPAND] = 0  # an empty sub-problem

    def _allocate(self, tables):
        self.tables = tables
        m, n, k = tables.n_directions, tables.n_candidates, tables.k
        if not hasattr(self, "status"):
            self.status = np.zeros(n, dtype=np.int8)
            self.brow = np.zeros(k + 1, dtype=np.int64)
            self.nch = np.zeros(k + 1, dtype=np.int64)
            self.chi = np.zeros(k + 1, dtype=np.int64)
            self.children = np.zeros((k + 1, n), dtype=np.int64)
            self.stamp = np.zeros(n + 1, dtype=np.int64)
            self.ist = np.zeros(codes.N_IST, dtype=np.int64)
            self.found = np.zeros(k, dtype=np.int64)
        self.killers = np.full(codes.N_KILLERS, -1, dtype=np.int64)
        self.cur = np.zeros(m)
        self.metc = np.zeros(m, dtype=np.int64)
        self.thr = np.zeros(m)
        self.prefix = np.zeros((m + 1, max(k + 1, n)))  # the last row: scratch
        self.wsize = np.zeros(m, dtype=np.int64)
        self.rcount = np.zeros(k + 1, dtype=np.int64)  # nodes evaluated per contacts left (without an LP)

    def retable(self, tables):
        """Continue on a table with rows appended (the explored part stays proven: more rows
        only lower the margins)."""
        self._allocate(tables)

    @property
    def nodes(self):
        return int(self.ist[codes.I_NODES])

    @property
    def pair_cuts(self):
        return int(self.ist[codes.I_PAIR_CUTS])

    @property
    def lp_cuts(self):
        return int(self.ist[codes.I_LP_CUTS])

    @property
    def exhausted(self):
        return self.ist[codes.I_SP] == 0 and self.ist[codes.I_EXPAND] == 0

    def run(self, level, budget):
        """Search at `level` for at most `budget` nodes: EXHAUSTED, FOUND (``self.found``) or BUDGET.

        With an LP (`lp`), the nodes with at least ``lp.lp_r`` contacts left are checked
        before the kernel evaluates them: pruned when their LP bound is below the level,
        and their LP point rounded to a set, returned as FOUND when it reaches the level.
        A node is one node whether the LP prunes it or the kernel evaluates it after its
        check: ``run(level, 1)`` settles the node it is on and stops before the next.
        """
        t = self.tables
        ist = self.ist
        lp = self.lp
        left = int(budget)
        while True:
            before, t0 = self.nodes, time.perf_counter()
            code = int(loader.kernels().search_slice(
                t.rows, t.cols, t.order, t.partner, t.offset, t.k, t.q1, float(level), t.slack, left,
                self.status, self.cur, self.metc, self.thr, self.prefix, self.killers, self.brow, self.nch, self.chi,
                self.children, self.stamp, ist, self.found, t.use_pairs, t.nonneg, self.wsize,
                t.k + 1 if lp is None else lp.lp_r, self.rcount if lp is None else lp.rcount))
            left -= self.nodes - before
            if lp is not None:
                lp.kernel_time(self.nodes - before, time.perf_counter() - t0)
            if code != LPCHECK:
                return code
            if left <= 0:
                return BUDGET  # the node awaits its check
            pruned, rounded = lp.check(self.status, level, t.slack)
            lp.tune()
            if pruned:  # a node settled; the next kernel call backtracks from it, even with no budget left
                ist[codes.I_EXPAND] = 0
                ist[codes.I_NODES] += 1
                ist[codes.I_LP_CUTS] += 1
                left -= 1
            elif rounded is not None and t.margin(rounded) >= level:
                self.found[:] = rounded
                return FOUND  # the node is checked again at the caller's next level
            else:
                ist[codes.I_LPOK] = 1

    def split(self):
        """Hand over the untaken children of the shallowest level that has some, as sub-problems.

        Returns a list of ``(include, exclude)``; this search then stops after the child it
        is on at that level. The handed-over children and what this search keeps still
        partition the sub-problem.
        """
        include = list(self.include)
        exclude = list(self.exclude)
        sp = int(self.ist[codes.I_SP])
        for d in range(sp):
            c = int(self.chi[d])
            n_kids = int(self.nch[d])
            kids = self.children[d, :n_kids]
            if c + 1 < n_kids and c >= 0:
                out = [
                    (np.array(include + [int(kids[t])], dtype=np.int64),
                     np.array(exclude + [int(i) for i in kids[:t]], dtype=np.int64))
                    for t in range(c + 1, n_kids)
                ]
                self.nch[d] = c + 1
                return out
            if c < 0:
                return []
            exclude.extend(int(i) for i in kids[:c])
            include.append(int(kids[c]))
        return []

    def open_bound(self):
        """An upper bound on the margin of every set this search has not yet ruled out.

        The unexplored part is the current node when it awaits evaluation, plus at each
        stack level the later children (the level's node with the children up to the
        current one excluded); ``-inf`` when nothing is left.
        """
        if self.exhausted:
            return -np.inf
        status = np.full(self.tables.n_candidates, FREE, dtype=np.int8)
        status[self.exclude] = EXCLUDED
        status[self.include] = SELECTED
        best = -np.inf
        sp = int(self.ist[codes.I_SP])
        for d in range(sp):
            c = int(self.chi[d])
            kids = self.children[d, : int(self.nch[d])]
            if c + 1 < kids.size:
                rest = status.copy()
                rest[kids[: c + 1]] = EXCLUDED
                best = max(best, node_upper_bound(self.tables, rest))
            status[kids[:c]] = EXCLUDED
            if c >= 0:
                status[kids[c]] = SELECTED
        if self.ist[codes.I_EXPAND] == 1:
            best = max(best, node_upper_bound(self.tables, status))
        return best


@dataclass(frozen=True)
class LevelOutcome:
    """What :func:`prove_level` established.

    Attributes
    ----------
    proven : bool
        True when no set of the sub-problem reaches the level.
    selected : (k,) int ndarray or None
        A set of the sub-problem reaching the level (when one was found first).
    bound : float
        An upper bound on every margin of the sub-problem: below `level` when proven
        (reported as `level`), else the bound of the part not yet searched (at least the
        found set's margin when one was found).
    nodes : int
    """

    proven: bool
    selected: object
    bound: float
    nodes: int


def prove_level(problem, level, *, include=None, exclude=None, node_limit=None, time_limit=None, pairs=True,
                tables=None):
    """Decide whether some set of a sub-problem reaches `level`, within a node budget.

    The entry point for a hybrid search: a branch-and-bound node (``include`` = GOOD,
    ``exclude`` = BAD) is handed to the direction search with ``level`` = incumbent plus
    the gap tolerance.

    Parameters
    ----------
    problem : SelectionProblem
    level : float
        The margin to reach.
    include, exclude : (n,) int, optional
        Candidates forced in and out.
    node_limit : int, optional
        Node evaluations at most (``proven`` False and a valid ``bound`` past it).
    time_limit : float, optional
        Seconds at most (checked every few thousand nodes).
    pairs : bool, default True
        Use the joint test of rows with disjoint supports (Q∞).
    tables : Tables, optional
        The problem's prepared arrays, to reuse across calls.

    Returns
    -------
    LevelOutcome
    """
    start = time.perf_counter()
    if tables is None:
        tables = Tables(problem.support, problem.offset, problem.k, problem.metric, pairs=pairs)
    inc = () if include is None else include
    exc = () if exclude is None else exclude
    search = LevelSearch(tables, inc, exc)
    budget = 2000
    while True:
        step = budget if node_limit is None else min(budget, node_limit - search.nodes)
        if step <= 0:
            return LevelOutcome(False, None, max(level, search.open_bound()), search.nodes)
        code = search.run(level, step)
        if code == EXHAUSTED:
            return LevelOutcome(True, None, float(level), search.nodes)
        if code == FOUND:
            sel = np.sort(search.found.copy())
            return LevelOutcome(False, sel, max(level, search.open_bound(), tables.margin(sel)), search.nodes)
        if time_limit is not None and time.perf_counter() - start >= time_limit:
            return LevelOutcome(False, None, max(level, search.open_bound()), search.nodes)



def _warm_kernels():
    """Every specialisation the search calls, on a 2 x 2 table of both metrics (run by the loader)."""
    for metric in ("qinf", "q1"):
        tables = Tables(np.array([[1.0, 0.0], [0.0, 1.0]]), np.zeros(2), 1, metric, pairs=True)
        LevelSearch(tables).run(0.5, 100)
        node_upper_bound(tables, np.zeros(2, dtype=np.int8))


loader.set_warm(_warm_kernels)
