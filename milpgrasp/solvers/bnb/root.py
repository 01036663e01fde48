"""The root of a bnb search: its first rows and incumbent, the root LP rounds, and the
global fixing by the root duals (mixed into ``search._Search``).

Every k-set lies in the root region, so a root Lagrangian bound of forcing a candidate in
(out) that is within the tolerance of the incumbent excludes (includes) it for the whole
search (:meth:`RootPhase.global_fix`); the root LP is solved again until the fixing stops
(:meth:`RootPhase.root_phase`), its duals kept to bound every later node.
"""

import numpy as np

from ..relax import forced_bounds, lp_rounding
from .heuristics import integral_parts
from .node import BAD, FREE, GOOD

__all__ = ["RootPhase"]


class RootPhase:
    """The root phase and the global fixing of a search (mixed into ``search._Search``).

    Reads and sets the search's ``gstate`` (global fixings), ``root_duals``, ``closed`` and
    ``current_bound``; calls its ``solve_node_lp``, ``offer``, ``prunable_many``, the
    heuristics and ``checkpoint``.
    """

    def global_fix(self):
        """Fix candidates for the whole search with the root duals against the incumbent.

        Every k-set lies in the root region, so a root Lagrangian bound of forcing a
        candidate in (out) that is within the tolerance of the incumbent excludes (includes)
        it everywhere; the discarded regions' bounds are recorded in ``pruned_max``.
        """
        if self.in_global_fix or self.options.fix_lp_integral or not self.root_duals or self.incumbent is None:
            return 0
        self.in_global_fix = True
        total = 0
        try:
            changed = True
            while changed:
                changed = False
                for g, lam_b in self.root_duals:
                    good = self.gstate == GOOD
                    free = self.gstate == FREE
                    r = self.k - int(good.sum())
                    if r <= 0 or int(free.sum()) <= r:
                        return total
                    b_in, b_out = forced_bounds(g, lam_b, good, free, r)
                    fidx = np.flatnonzero(free)
                    fix_out = fidx[self.prunable_many(b_in[fidx])]
                    fix_in = fidx[self.prunable_many(b_out[fidx])]
                    if np.intersect1d(fix_in, fix_out).size:
                        # every remaining k-set is within the tolerance: close the search
                        self.closed = True
                        return total
                    if fix_out.size or fix_in.size:
                        self.gstate[fix_out] = BAD
                        self.gstate[fix_in] = GOOD
                        total += fix_out.size + fix_in.size
                        changed = True
        finally:
            self.in_global_fix = False
        return total

    def apply_global(self, state):
        """The node state with the global fixings, or None if they contradict it."""
        gbad = self.gstate == BAD
        ggood = self.gstate == GOOD
        if np.any(gbad & (state == GOOD)) or np.any(ggood & (state == BAD)):
            return None
        state = state.copy()
        state[gbad] = BAD
        state[ggood] = GOOD
        return state

    def root_duals_bound(self, state, bound):
        """The smallest Lagrangian bound of the node over the kept root duals (all at once:
        :func:`lagrangian_bound` row by row, on the stacked weights)."""
        if self.root_stack is None or self.root_stack[0] is not self.root_duals[-1][0]:
            g_all = np.array([g for g, _ in self.root_duals])
            self.root_stack = (self.root_duals[-1][0], g_all, np.array([lb for _, lb in self.root_duals]))
        _, g_all, lam_b = self.root_stack
        if self.compiled_node:
            return min(bound, float(self.kernels.root_duals_min(g_all, lam_b, state, self.k, np.empty(self.n))))
        good = state == GOOD
        free = state == FREE
        r = self.k - int(good.sum())
        n_free = int(free.sum())
        if r < 0 or r > n_free:
            return -np.inf
        out = g_all[:, good].sum(axis=1) - lam_b
        if r:
            gf = g_all[:, free]
            out += gf.sum(axis=1) if r == n_free else np.partition(gf, n_free - r, axis=1)[:, n_free - r :].sum(axis=1)
        return min(bound, float(out.min()))

    def initial(self):
        k = self.k
        # the per-direction bound (lam a unit vector) is a valid root bound
        root_bound = self.problem.trivial_bound()
        self.current_bound = root_bound
        if self.options.incumbent is not None:  # the caller's starting set
            self.offer(np.asarray(self.options.incumbent, dtype=np.int64))
        # on a large table the first polish can take the whole limit: leave the root LP half
        limit = self.budget.time_limit
        self.run_heuristic([], [], force=True, until=None if limit is None else 0.5 * limit)
        # initial rows: the tightest rows of the incumbent and of the uniform point
        n_rows = self.options.initial_rows
        ids = [self.rows.tightest(np.full(self.n, k / self.n), n_rows)]
        if self.incumbent is not None:
            zi = np.zeros(self.n)
            zi[self.incumbent] = 1.0
            ids.append(self.rows.tightest(zi, n_rows))
        self.rows.add(np.unique(np.concatenate(ids)))
        return root_bound

    def root_phase(self, bound):
        """Root LP, incumbent seeds, global fixing; re-solve until the fixing stops."""
        for round_ in range(self.root_rounds):
            self.checkpoint()
            before = self.gstate.copy()
            out = self.solve_node_lp(self.gstate, bound, current=True)
            if out is None:
                self.closed = True
                return bound
            bound, z, g, lam_b, _ = out
            if z is None:
                return bound
            self.root_duals.append((g, lam_b))
            del self.root_duals[: -self.root_duals_kept]
            good = self.gstate == GOOD
            free = self.gstate == FREE
            sel = lp_rounding(self.gstate, z, g, self.k)
            self.polish(sel, force=round_ < 2)
            include, exclude = integral_parts(good, free, self.gstate == BAD, z)
            self.run_heuristic(include, exclude, force=round_ < 2)
            if round_ == 0:
                limit = self.budget.time_limit
                budget = self.sub_budget if limit is None else min(self.sub_budget, 0.05 * limit)
                self.sub_search(include, exclude, budget)
            self.global_fix()
            if self.closed or np.array_equal(before, self.gstate):
                break
        return bound
