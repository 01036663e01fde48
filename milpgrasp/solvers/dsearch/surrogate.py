"""Lagrangian rows of the node LPs, kept in the table for the nodes below them.

A node LP (:mod:`.nodelp`) ends with row weights ``lam >= 0``, ``sum lam = 1``; for every
k-set ``S`` the margin is at most the weighted mean of its rows,

    min_j (A_j(S) - b_j)  <=  sum_{i in S} g_i - lam . b,     g = lam^T A,

so ``(g, lam . b)`` is one more row of the table: it lowers no set's margin (a mean is at
least the minimum), and the kernel's top-r test on it is the node's Lagrangian bound
(:func:`~milpgrasp.solvers.relax.lagrangian_bound`) for those weights -- at the node where
the LP was solved, its LP bound. The weights of a node hold, nearly as tight, at its
children and its siblings, which share most of its fixings; the kernel tests every row at
every node, so the rows of recent LPs bound the nodes below the LP depth, where an LP of
their own costs more than it saves. Before its LP, a node is tested on these rows
(:meth:`SurrogateRows.prunes`, a few tens of microseconds against milliseconds for an LP).

The rows live in ``slots`` rows of the :class:`~.search.Tables` (the rows after the
table's own, before any row a separator adds), filled round robin as LPs are solved;
until filled a slot repeats the table's first row. Their offset is lowered by a margin far
above the rounding of ``lam^T A`` (:func:`install_margin`), so a slot never rejects a set
its exact weighted mean admits. Measured in section "dsearch_slots" of ``docs/benchmarks.md``.
"""

import numpy as np

__all__ = ["SurrogateRows", "install_margin"]


def install_margin(tables):
    """How far a slot's offset is lowered below ``lam . b``: 1e-9 of the largest row value
    (``k`` times the largest entry, plus the largest offset), far above the rounding of a
    weighted mean of 10^4 rows (about 1e-12 of it) and far below any gap a proof closes."""
    support_max, offset_max = tables.maxima
    return 1e-9 * (tables.k * support_max + offset_max + 1.0)


class SurrogateRows:
    """The Lagrangian slots of one :class:`~.search.Tables` (see the module docstring).

    Parameters
    ----------
    tables : Tables
        With ``tables.n_slots > 0`` rows reserved (``tables.slot_start`` the first).

    Attributes
    ----------
    installed : int
        Rows written so far.
    cuts : int
        Nodes :meth:`prunes` pruned.
    """

    def __init__(self, tables):
        self.tables = tables
        self.installed = 0
        self.cuts = 0
        self.filled = 0  # slots holding a row of weights (the rest repeat the table's first row)

    def retable(self, tables):
        """Continue on a grown table (its slots are copies of these)."""
        self.tables = tables

    def install(self, g, lam_b):
        """Write the row ``(g, lam_b)`` of an LP's weights into the next slot, round robin."""
        t = self.tables
        g = np.asarray(g, dtype=np.float64)
        if t.n_slots == 0 or g.shape != (t.n_candidates,) or not (np.all(np.isfinite(g)) and np.isfinite(lam_b)):
            return
        j = t.slot_start + self.installed % t.n_slots
        self.installed += 1
        self.filled = min(self.filled + 1, t.n_slots)
        t.rows[j] = g
        t.cols[:, j] = g
        t.order[j] = np.argsort(-g, kind="mergesort").astype(t.order.dtype)
        t.offset[j] = float(lam_b) - install_margin(t)
        t.nonneg[j] = bool(g.min() >= 0.0)

    def prunes(self, selected, free, r, level, slack):
        """True when a filled slot's top-r test fails at the node (no set of it reaches `level`).

        `selected` and `free` are the node's boolean masks, ``r`` the contacts left.
        """
        if self.filled == 0 or r < 0:
            return False
        t = self.tables
        n_free = int(free.sum())
        if r > n_free:
            return True
        block = t.rows[t.slot_start: t.slot_start + self.filled]
        value = block[:, selected].sum(axis=1) - t.offset[t.slot_start: t.slot_start + self.filled]
        if r > 0:
            fr = block[:, free]
            value = value + (fr.sum(axis=1) if r == n_free else
                             np.partition(fr, n_free - r, axis=1)[:, n_free - r:].sum(axis=1))
        if bool((value < level - slack).any()):
            self.cuts += 1
            return True
        return False
