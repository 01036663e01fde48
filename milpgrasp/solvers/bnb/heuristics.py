"""Incumbent heuristics of bnb, and the margin of a set.

Errata 3: the greatest lower bound is kept (``if Q_lower > Q_glb``). Incumbents come from
SATURATE + swap polish (the SATURATE set is offered before it is polished, and both stop
at the search's check points) on the sub-problem that fixes the LP's integral components (a
heuristic seed, as in Algorithm 3, which is safe), run at the root and then within a time
share, from short nested searches on that sub-problem, and from rounding every LP
solution (GOOD plus the top-r free ``z``); a rounding within 10% of the incumbent is also
swap-polished (each distinct set once, within the same time share).
"""

import dataclasses
import time

import numpy as np

from ...problem import SelectionProblem
from ...tolerances import TOL

__all__ = ["margin_of", "saturate_heuristic", "polish_set", "integral_parts", "IncumbentHeuristics"]


def margin_of(support_t, offset, metric, sel):
    cols = support_t[sel]
    agg = cols.sum(axis=0) if metric == "qinf" else cols.max(axis=0)
    return float((agg - offset).min())


def saturate_heuristic(problem, include, exclude, stop=None):
    """SATURATE on a sub-problem (the shared :func:`saturate_indices`), unpolished.

    `stop` is called between bisection steps; True ends SATURATE with its best set so far.
    """
    from ..saturate import saturate_indices

    sel = saturate_indices(problem, include=include, exclude=exclude, n_iter=10, stop=stop)
    return np.sort(np.asarray(sel, dtype=np.int64))


def polish_set(problem, sel, include=(), exclude=(), stop=None):
    """Swap local search from `sel` (the shared :func:`polish_indices`), never moving
    `include` out or `exclude` in.

    `stop` is called before each swap; True ends the polish with the set so far.
    """
    from ..polish import polish_indices

    out, _ = polish_indices(problem, sel, include=include, exclude=exclude, stop=stop)
    return np.sort(np.asarray(out, dtype=np.int64))


def integral_parts(good, free, bad, z):
    """The candidates GOOD or at 1 in the LP, and those BAD or at 0 (the heuristics' sub-problem)."""
    include = np.flatnonzero(good | (free & (z >= 1.0 - TOL.integrality)))
    exclude = np.flatnonzero(bad | (free & (z <= TOL.integrality)))
    return include, exclude


class IncumbentHeuristics:
    """The incumbent heuristics of a search (mixed into ``search._Search``).

    They run within the heuristics' share of the time (``options.heuristic_share``), offer
    what they find through ``offer`` and end at the search's check points.
    """

    def heuristic_due(self):
        """True while the heuristics are within their share of the time (they run then)."""
        return self.options.heuristics and self.heuristic_time <= self.options.heuristic_share * self.elapsed()

    def timed_heuristic(self, find, force=False):
        """Offer ``find()``'s set, within the heuristics' time share unless `force`."""
        if not self.options.heuristics:
            return
        if not force and not self.heuristic_due():
            return
        t0 = time.perf_counter()
        try:
            self.offer(find())
        finally:
            self.heuristic_time += time.perf_counter() - t0
        self.checkpoint()  # the heuristics end early when a stop is due: stop here

    def run_heuristic(self, include, exclude, force=False, until=None):
        """SATURATE + polish on the sub-problem; the polish also ends at `until` seconds."""
        include, exclude = sorted(include), sorted(exclude)

        def polish_stop():
            return self.stopping() or (until is not None and self.elapsed() >= until)

        def find():
            sel = saturate_heuristic(self.problem, include, exclude, stop=self.stopping)
            return polish_set(self.problem, sel, include, exclude, stop=polish_stop)

        self.timed_heuristic(find, force)

    def sub_search(self, include, exclude, budget):
        """Incumbent heuristic: solve the sub-problem fixing `include` in and `exclude` out
        with a short, nested search (Q∞ only; like a sub-MIP, it is only a seed)."""
        if not self.options.heuristics or self.metric != "qinf" or self.options.nested or budget <= 0:
            return
        include = np.asarray(include, dtype=np.int64)
        allowed = np.setdiff1d(np.arange(self.n), np.union1d(include, exclude))
        r = self.k - include.size
        if r <= 1 or allowed.size <= r:
            return
        part = self.budget.within(budget)
        if part is None:
            return
        t0 = time.perf_counter()
        try:
            h = self.problem.support
            sub = SelectionProblem.from_table(
                h[:, allowed], r, offset=self.offset - h[:, include].sum(axis=1)
            )
            options = dataclasses.replace(
                self.options, time_limit=part.time_limit, node_limit=None, verbose=False, fix_lp_integral=False,
                dive=True, heuristics=True, lazy_children=True, race=None, nested=True,
                incumbent=None, separate=None,  # the sub-problem's columns are not the problem's
            )
            inner = type(self)(sub, options, self.ctrl_c, outer=self, budget=part)
            inner.run()  # it stops at its own check points, Ctrl-C included, with a status
            if inner.incumbent is not None:
                self.offer(np.concatenate([include, allowed[inner.incumbent]]))
            self.sub_searches += 1
        finally:
            self.heuristic_time += time.perf_counter() - t0
        self.checkpoint()

    def polish(self, sel, force=False):
        self.timed_heuristic(lambda: polish_set(self.problem, sel, stop=self.stopping), force)
