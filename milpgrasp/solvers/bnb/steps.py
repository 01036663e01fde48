"""The bound tests and the small steps of a node of method "bnb" (mixed into ``search._Search``).

With the compiled node LP (Q-inf), each step is one call of :mod:`..relax._node_kernels` (through
``search.kernels``, the kernel module, None otherwise), which computes the formulas of its NumPy
form here (``tests/test_relax_node_kernels.py`` holds them side by side): the prune tests, the LP
rounding, the children's Lagrangian bounds, the fixing step, and the margin of a set.
"""

import numpy as np

from ..relax import child_bounds, forced_bounds, lp_rounding
from .heuristics import margin_of
from .node import BAD, FREE, GOOD

__all__ = ["NodeSteps"]


class NodeSteps:
    """Reads the search's ``incumbent``, ``inc_value``, gaps, ``k``, ``n``, the table, ``kernels``
    and ``compiled_node``; raises ``pruned_max`` to cover what it prunes within the tolerance."""

    def tolerance(self, bound):
        inc = self.inc_value
        scale = max(abs(bound), abs(inc))
        return max(self.abs_gap, self.rel_gap * scale, 1e-10 * max(1.0, scale))

    def prunable(self, bound):
        """True when a region with this bound cannot beat the incumbent by the gap tolerance."""
        if self.incumbent is None:
            return bound == -np.inf
        inc = self.inc_value
        if bound <= inc:
            return True
        if bound == np.inf:  # no bound (the tolerance below would be inf too): as prunable_many
            return False
        # the tolerance (:meth:`tolerance`) inline: this runs several times a node
        scale = max(abs(bound), abs(inc))
        if bound - inc <= max(self.abs_gap, self.rel_gap * scale, 1e-10 * max(1.0, scale)):
            self.pruned_max = max(self.pruned_max, bound)
            return True
        return False

    def prunable_many(self, bounds):
        """:meth:`prunable` of each of `bounds` (compiled with the compiled LP)."""
        if self.compiled_node:
            out = np.empty(bounds.size, dtype=bool)
            top = self.kernels.prune_mask(np.ascontiguousarray(bounds, dtype=np.float64), self.incumbent is not None,
                                          float(self.inc_value), float(self.abs_gap), float(self.rel_gap), out)
            if top > self.pruned_max:
                self.pruned_max = float(top)
            return out
        if self.incumbent is None:
            return bounds == -np.inf
        inc = self.inc_value
        out = bounds <= inc
        finite = np.isfinite(bounds)
        scale = np.maximum(np.abs(np.where(finite, bounds, 0.0)), abs(inc))
        tol = np.maximum(np.maximum(self.abs_gap, self.rel_gap * scale), 1e-10 * np.maximum(1.0, scale))
        out |= finite & (bounds - inc <= tol)
        above = out & (bounds > inc)
        if above.any():
            self.pruned_max = max(self.pruned_max, float(bounds[above].max()))
        return out

    def margin(self, sel):
        """The table margin of the set `sel` (:func:`~.heuristics.margin_of`; by the compiled
        :func:`~..relax._simplex_kernel.set_margin`, the same to the last bit, with the
        compiled LP)."""
        if not self.compiled_node:
            return margin_of(self.support_t, self.offset, self.metric, sel)
        return float(self.kernels.set_margin(self.support_t, self.offset, sel, self.margin_work))

    def children(self, g, lam_b, good_sum, maybe, r):
        """:func:`~..relax.child_bounds` (compiled with the compiled LP)."""
        if not self.compiled_node:
            return child_bounds(g, lam_b, good_sum, maybe, r)
        out = np.empty(maybe.size)
        self.kernels.child_bounds_into(g, float(lam_b), good_sum, np.ascontiguousarray(maybe, dtype=np.int64), r, out)
        return out

    def rounding(self, state, z, g):
        """:func:`~..relax.lp_rounding` (compiled with the compiled LP)."""
        if not self.compiled_node:
            return lp_rounding(state, z, g, self.k)
        sel = np.empty(max(self.k, self.n), dtype=np.int64)
        return sel[: self.kernels.lp_rounding_into(state, z, g, self.k, sel)]

    def fix_step(self, g, lam_b, state):
        """The fixing step of a node by the Lagrangian bounds of its duals: a free candidate
        whose "in" region is within the gap tolerance of the incumbent is fixed out, one whose
        "out" region is, fixed in (`state` changed in place). Returns the number fixed, or -1
        when some candidate's both regions are (the node holds no better set)."""
        if self.compiled_node:
            n = self.n
            fixed, top = self.kernels.fix_by_bounds(g, float(lam_b), state, self.k, self.incumbent is not None,
                                                    float(self.inc_value), float(self.abs_gap), float(self.rel_gap),
                                                    np.empty(n), np.empty(n), np.empty(n, dtype=bool))
            if top > self.pruned_max:
                self.pruned_max = float(top)
            return fixed
        good = state == GOOD
        free = state == FREE
        r = self.k - int(good.sum())
        b_in, b_out = forced_bounds(g, lam_b, good, free, r)
        fidx = np.flatnonzero(free)
        dead_in = self.prunable_many(b_in[fidx])
        dead_out = self.prunable_many(b_out[fidx])
        if np.any(dead_in & dead_out):
            return -1  # every k-set of the node is within the tolerance
        state[fidx[dead_in]] = BAD
        state[fidx[dead_out]] = GOOD
        return int(dead_in.sum() + dead_out.sum())
