"""The hand-off of small nodes of method "bnb" to the direction search of method "dsearch".

A node with few contacts left to choose (``r <= handoff``, once numba has loaded in the
background) may be handed to the direction search of method "dsearch"
(:class:`~milpgrasp.solvers.dsearch.LevelSearch` with GOOD forced in and BAD out) at the
level just above the incumbent that the gap tolerance accepts, for at most
``handoff_nodes`` of its nodes (10-60 microseconds each, against about a millisecond per
LP). Exhausted: no set of the node reaches the level, the node is settled and its bound
recorded as at most the level (within the tolerance of the incumbent, so the reported
bound stays a proof). A set found on the way becomes the incumbent and the level rises.
Out of budget: the node is branched by the LP as before, its bound lowered to the larger
of the level and the bound of the part the direction search did not reach.

Whether a node is handed off is decided by measured cost, per ``r``
(:meth:`HandoffPolicy.choose_arm`): the first node at ``r`` on each path decides for its
subtree, and the time of every node (heuristics excluded) is charged to the decisions of
its path, so each arm's mean time to settle a node at ``r`` is known; after three nodes each (alternating), the faster arm
takes the nodes at ``r``, the other one still getting a node while its total time is
under a tenth of the faster's. The threshold ``handoff`` moves with the arms' times at it:
down by one (to 2) where the LP is faster, up by one (to ``k - 1``) where the hand-off is
twice as fast, unless the LP was faster at the threshold above.

Measured (2026-12-21, 30 s, suite of ``benchmarks/dsearch.py``): settling a node at r = 4
took the LP search 2-3 nodes and 3-6 ms at k >= 15 (gun 15, brain 27, shark 27) against
30-90 ms for a hand-off, so the earlier fixed rule (hand off every node at ``r <=
handoff``, the threshold raised after cheap proofs to 6-10) spent 15-65 % of the run in
the direction search and left larger gaps than the LP search alone; at airplane k = 11
the LP took 8 nodes and 169 ms against 44 ms for a hand-off. The measured choice keeps
the hand-off where it pays (airplane 11 proven in 5.8 s against 6.7 s, one run each)
and drops it where it does not.
"""

import time

import numpy as np

from ...result import gap_closed
from .node import BAD, GOOD

HANDOFF_SLICE = 1000  # direction-search nodes between two check points of a hand-off
LP_ARM, HANDOFF_ARM = 0, 1  # the two ways to settle a node at or below the hand-off threshold
HANDOFF_TRIALS = 3  # nodes each arm settles at an r before the two are compared
HANDOFF_EXPLORE = 0.1  # the slower arm still gets a node while its time is below this share of the faster's
HANDOFF_RAISE = 2.0  # the threshold rises when the hand-off is this many times cheaper than the LP

__all__ = ["HANDOFF_ARM", "HANDOFF_EXPLORE", "HANDOFF_RAISE", "HANDOFF_SLICE", "HANDOFF_TRIALS", "LP_ARM", "HandoffPolicy"]


class HandoffPolicy:
    """The hand-off policy of a branch-and-bound search (mixed into its ``_Search``).

    Reads the search's ``problem``, ``k``, ``offset``, ``metric``, ``incumbent``,
    ``inc_value``, ``rel_gap``, ``abs_gap``, ``pruned_max`` and ``options``, and calls its
    ``offer``, ``prunable`` and ``checkpoint``.
    """

    def init_handoff(self, options):
        """The policy's state for a search with `options` (a ``BnbOptions``)."""
        self.handoff = None if options.nested or options.fix_lp_integral else options.handoff
        self.ds_tables = None
        # r -> [[seconds, nodes] of the LP arm, [seconds, nodes] of the hand-off arm] (choose_arm)
        self.handoff_trials = {}
        self.node_trial = None  # the trial of the node being processed
        self.handoffs = self.handoff_proofs = self.handoff_found = self.handoff_nodes = 0
        self.handoff_time = 0.0
        self.handoff_budget_outs = 0

    def try_hand_off(self, state, bound, r):
        """A node at `r` that no ancestor at `r` has decided for takes an arm
        (:meth:`choose_arm`; a remainder shares its node's trial); on the hand-off arm it is
        handed off (:meth:`hand_off`). Returns ``(settled, bound)``."""
        trial = self.node_trial or ()
        if (self.handoff is not None and r <= self.handoff and not (trial and trial[-1][1] == HANDOFF_ARM)
                and all(level != r for level, _ in trial) and self.handoff_ready()):
            self.node_trial = trial + ((r, self.choose_arm(r)),)
        if self.node_trial and self.node_trial[-1][1] == HANDOFF_ARM:
            return self.hand_off(state, bound)
        return False, bound

    def handoff_ready(self):
        """True when a hand-off can run: an incumbent, numba loaded, a level the kernel can test."""
        from ..dsearch import Tables, level_above, loader

        if self.incumbent is None or not loader.ready():
            return False
        if self.ds_tables is None:
            self.ds_tables = Tables(self.problem.support, self.offset, self.k, self.metric, pairs=True,
                                    directions=getattr(self.problem.geometry, "directions", None))
        level = level_above(self.inc_value, self.rel_gap, self.abs_gap, self.ds_tables.slack)
        return gap_closed(self.inc_value, level, self.rel_gap, self.abs_gap)

    def choose_arm(self, r):
        """The arm for a node with ``r <= handoff`` contacts left: LP_ARM or HANDOFF_ARM.

        The two arms are compared per ``r`` on the time they take to settle a node at
        ``r``: the hand-off arm's node and its descendants (the hand-off, and the LP
        branching after a budget run out), the LP arm's node and its descendants (whose
        own nodes at smaller ``r`` choose again); heuristics excluded. Each arm first
        settles ``HANDOFF_TRIALS`` nodes (alternating, the hand-off first); then the arm
        with the smaller mean time wins, the other still getting a node while its total
        time is below ``HANDOFF_EXPLORE`` of the winner's. The threshold itself moves
        first (:meth:`adapt_handoff`).
        """
        self.adapt_handoff()
        arms = self.handoff_trials.setdefault(r, [[0.0, 0], [0.0, 0]])
        means = self.arm_means(r)
        if means is None:
            arm = HANDOFF_ARM if arms[HANDOFF_ARM][1] <= arms[LP_ARM][1] else LP_ARM
        else:
            best = HANDOFF_ARM if means[HANDOFF_ARM] <= means[LP_ARM] else LP_ARM
            other = 1 - best
            arm = other if arms[other][0] < HANDOFF_EXPLORE * arms[best][0] else best
        arms[arm][1] += 1
        return arm

    def charge(self, trial, seconds):
        """Add the processing time of a node to every trial of its chain."""
        for r, arm in trial:
            self.handoff_trials[r][arm][0] += seconds

    def trials_note(self):
        """The trials per ``r``, for the result's message."""
        return "; ".join(f"r = {r}: LP {lp[1]} in {lp[0]:.2f} s, hand-off {ho[1]} in {ho[0]:.2f} s"
                         for r, (lp, ho) in sorted(self.handoff_trials.items()))

    def arm_means(self, r):
        """``(LP, hand-off)`` mean seconds per node settled at `r`, or None before both arms
        have their trials there."""
        arms = self.handoff_trials.get(r)
        if arms is None or min(arms[0][1], arms[1][1]) < HANDOFF_TRIALS:
            return None
        return arms[0][0] / arms[0][1], arms[1][0] / arms[1][1]

    def hand_off(self, state, bound):
        """Decide the node by the direction search at the level above the incumbent.

        Returns ``(settled, bound)``. The level search of the node's k-sets (GOOD in,
        BAD out) runs for at most ``handoff_nodes`` nodes: exhausted, no set of the node
        reaches the level, which is within the gap tolerance of the incumbent, so the node
        is settled and its bound recorded as ``min(level, bound)``; a set found on the way
        is offered and the level rises above it (the part searched stays below the old
        level); out of budget, the node goes on to LP branching with its bound lowered to
        that of the part not searched (or the level). Before numba has loaded
        (:mod:`~milpgrasp.solvers.dsearch.loader`), nothing is handed off.
        """
        from ..dsearch import LevelSearch, level_above
        from ..dsearch.codes import EXHAUSTED, FOUND

        if not self.handoff_ready():
            return False, bound  # or the gap asked for is below the kernel's rounding slack
        tables = self.ds_tables
        level = level_above(self.inc_value, self.rel_gap, self.abs_gap, tables.slack)
        self.handoffs += 1
        t0 = time.perf_counter()
        search = LevelSearch(tables, np.flatnonzero(state == GOOD), np.flatnonzero(state == BAD))
        budget = self.options.handoff_nodes
        try:
            while search.nodes < budget:
                code = search.run(level, min(HANDOFF_SLICE, budget - search.nodes))
                if code == EXHAUSTED:
                    self.handoff_proofs += 1
                    if bound > self.inc_value:
                        self.pruned_max = max(self.pruned_max, min(level, bound))
                    return True, bound
                if code == FOUND:
                    self.handoff_found += 1
                    self.offer(search.found.copy())
                    if self.prunable(bound):
                        return True, bound
                    level = max(level, level_above(self.inc_value, self.rel_gap, self.abs_gap, tables.slack))
                self.checkpoint()  # a stop leaves the node in `current_bound` at its bound
        finally:
            self.handoff_nodes += search.nodes
            self.handoff_time += time.perf_counter() - t0
        self.handoff_budget_outs += 1
        return False, min(bound, max(level, search.open_bound()))

    def adapt_handoff(self):
        """The hand-off threshold follows the two arms' times at it: down by one (to 2 at
        least) where the LP settles a node faster than the hand-off, up by one (to
        ``k - 1`` at most) where the hand-off is ``HANDOFF_RAISE`` times faster, unless the
        LP was the faster one at the threshold above."""
        h = self.handoff
        means = self.arm_means(h)
        if means is None:
            return
        lp, ho = means
        if lp < ho and h > 2:
            self.handoff = h - 1
        elif ho * HANDOFF_RAISE <= lp and h < self.k - 1:
            above = self.arm_means(h + 1)
            if above is None or above[1] <= above[0]:
                self.handoff = h + 1
