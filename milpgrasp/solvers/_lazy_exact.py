"""The true-metric loop's rounds of an exact method (the part of :class:`.lazy._Loop` they use).

An exact method runs on the loop's table in rounds until its set's table value is its true value
(:meth:`ExactRounds.exact`); a method that grows its own table inside its search (the direction
search) takes the loop's separator (:meth:`ExactRounds.separator`). For cones the proof asks the
incumbent's certified bracket to half of the method's gap (:func:`exact_rel_tol`), before the
method runs. The rounds stop once the smallest round bound is within the gap of the incumbent's
certified lower end (:meth:`ExactRounds.proven`): the table holds valid rows only, so its bound
is a proof for the true metric whether or not the method's set has converged on it. Pyramids
whose oracle is slow defer it inside the search (:meth:`ExactRounds.defer`).
"""

import time

import numpy as np

from ..report import table_results
from ..result import Status, gap_closed
from ..tolerances import TOL
from ._probe import _table_values

#: Relative width of the certified bracket the loop asks of the oracle for cones (Coulomb, soft
#: finger): a set is converged when its table value lies inside it, and the reported quality is
#: its lower end. Exact methods ask the final bracket of their set to half their gap when that
#: is narrower (a proof needs ``bound - lower`` within the gap).
REL_TOL = 1e-3

#: An exact method's separator defers the oracle on pyramid sets (:meth:`ExactRounds.defer`) once
#: the median oracle call of the solve takes at least this long (seconds).
DEFER_SECONDS = 1.0
#: ... and only for a set whose table value is at most this much (relative) above the incumbent's
#: certified lower end (the passing incumbents of gun, pyramid 8, k = 6 were 0.15-0.7% above it).
DEFER_BAND = 0.01


def _converged(table_margin, truth):
    """The set's table value equals its true value (for a bracket: lies inside it)."""
    return table_margin <= truth.upper + TOL.bound * max(1.0, abs(truth.upper))


def exact_rel_tol(rel_gap):
    """The cones' bracket width an exact method's proof asks of the oracle: half of `rel_gap`
    (see :meth:`_Loop.exact`), at most :data:`REL_TOL` and at least ``1e-6``."""
    return max(min(REL_TOL, 0.5 * float(rel_gap)), 1e-6)


class ExactRounds:
    """The exact-method rounds of :class:`milpgrasp.solvers.lazy._Loop` (a mixin: it uses the
    loop's table, incumbent, cheap looks and oracle calls)."""

    #: calls of the separator from the method's search, and their wall seconds (:meth:`separator`)
    separations = 0
    separation_seconds = 0.0

    def search_notes(self):
        """The result message's lines on the method's own search: sets deferred, separator calls."""
        notes = []
        if self.deferred:
            notes.append(f"{self.deferred} set(s) the search found taken at their table value after both cheap "
                         "looks (the final set certified by the oracle)")
        if self.separations:
            notes.append(f"separator: {self.separations} call(s) from the method's search, "
                         f"{self.separation_seconds:.2f} s")
        return notes

    def separator(self):
        """``separate(selected)`` for methods that add rows inside their own search.

        Directions where `selected` is below its value on the method's table, as ``(rows,
        offsets)``, or None when that value is its true value (cones: lies in its bracket) or
        cannot matter: it is at most the certified lower end of the incumbent, so the set
        could not become the method's incumbent whatever its true value (the direction search
        rejects a set whose value does not beat its incumbent's table value, which is at
        least that lower end; its second process sends the sets of its own, lower levels).
        The method's proven bound is over its table, which holds valid rows only, so it
        stays a proof. The method's table is the current one plus every row handed out so
        far, which this keeps in step.

        The rows come from the cheap looks when they find any (:meth:`probe`, quick then
        deep), else from the oracle, thresholded at the set's table value and stopped once
        the set is shown below the incumbent (:meth:`threshold_truth`); cones are bracketed
        to :data:`REL_TOL` here, and the final set of the method to the proof's width
        (:meth:`exact`). Each call is counted in :attr:`separations` and its wall time in
        :attr:`separation_seconds` (the result's message reports both: on the suite the
        separator costs well under 1% of a true-metric search, e.g. brain k = 11: 52 calls,
        0.2 s of 180 s; 0.9 s with the search's table grows after them).
        """
        table = [self.current]

        def separate(selected):
            started = time.perf_counter()
            try:
                return _separate(selected)
            finally:
                self.separations += 1
                self.separation_seconds += time.perf_counter() - started

        def _separate(selected):
            sel = np.sort(np.asarray(selected, dtype=np.intp))
            values = _table_values(table[0], sel)
            margin = float(values.min())
            if self.best is not None and margin <= self.best[1].lower + TOL.bound * max(1.0, abs(margin)):
                return None  # cannot beat the incumbent's certified value: not worth an oracle call
            if self.settled(sel, table[0], rel_tol=REL_TOL):
                return None
            dirs = self.probe(table[0], sel)
            if dirs is None:
                dirs = self.probe(table[0], sel, deep=True)
            if dirs is None and self.defer(sel, margin):
                self.deferred += 1
                return None  # taken at its table value: the method's final set is certified (`look`)
            if dirs is None:
                self.rounds += 1
                truth = self.threshold_truth(sel, values, None, table=table[0], tight=False)
                self.keep(sel, truth)
                truth = self.tighten_found(sel, truth)
                if _converged(margin, truth) or not truth.directions.size:
                    return None
                dirs = truth.directions
            grown = table[0].with_directions(dirs)
            rows = grown.support[table[0].n_directions:]
            offsets = grown.offset[table[0].n_directions:]
            table[0] = self.current = grown  # a superset of `current`: the later rounds keep the rows
            return rows, offsets

        return separate

    def tighten_found(self, selected, truth):
        """Cones: a set of the method's search that has just become the incumbent (`truth`, its
        :data:`REL_TOL` bracket, is the loop's best), bracketed to the proof's width
        (:attr:`rel_tol`) at once; returns the bracket whose directions become its rows.

        The search raises its level just above the set's value on its table, which may lie
        anywhere in a 1e-3 bracket, while the proof asks ``bound - lower`` within the gap
        (1e-4): a search that exhausts that level proves too little, and the next round
        searches the whole tree again (brain, Coulomb 0.5, k = 6, one core: the optimum found
        inside the search at 1.67917 on its table, the level 1.67926 exhausted, its lower end
        1.67904; a second round of 150 s of a 450 s solve). With the narrow bracket's rows the
        set's table value is within the proof's width of its lower end, and so is the level.
        Polytopes are exact: nothing to do.
        """
        if self.best is None or self.best[1] is not truth or self.complete(truth) or self.expired():
            return truth
        tight = self.truth(selected, None)
        if tight.upper - tight.lower < truth.upper - truth.lower:
            self.best = (selected, tight)
            self.keep(selected, tight)
        return tight if tight.directions.size else truth

    def tighten_incumbent(self):
        """Cones: bracket the incumbent to the proof's width (:attr:`rel_tol`) before the method
        runs, not after: its certified lower end is then the floor of the separator's filter,
        and a proof found near the time limit is not lost for want of a last oracle call (vase,
        Coulomb 0.5, k = 6 under load: the table proven at 60 s, the bracket left at 1e-3)."""
        if self.best is None or self.complete(self.best[1]) or self.expired():
            return
        selected, truth = self.best
        tight = self.truth(selected, None)
        if tight.directions.size:  # its weakest directions: the table then holds its value (`settled`)
            self.current = self.current.with_directions(tight.directions)
        if tight.upper - tight.lower < truth.upper - truth.lower:
            self.best = (selected, tight)
            self.keep(selected, tight)

    def proven(self, rel_gap, abs_gap):
        """Whether the smallest round bound is within the gap of the incumbent's certified lower
        end (with the slack to which the table and the oracle agree): the true optimum is then
        proven, as :func:`.lazy.solve_true_metric` reports it."""
        if self.best is None or not np.isfinite(self.bound):
            return False
        truth = self.best[1]
        slack = TOL.bound * max(1.0, abs(truth.upper))
        return gap_closed(truth.lower, self.bound, rel_gap, abs_gap + slack)

    def defer(self, selected, margin):
        """Whether the separator takes `selected` at its table value once both cheap looks found
        nothing, leaving the oracle to the method's final set (:meth:`look` after the round).

        Pyramids (polytopes with friction) whose oracle is slow (a median full look of at least
        :data:`DEFER_SECONDS` so far in this solve): the quick look scans the facets near the
        table's weakest rows and the deep one descends from hundreds of starts, and a set both
        leave alone has, as a rule, its true value on the table (gun, pyramid 8 edges, k = 6:
        five oracle calls of 2-3 s each after both looks, every one confirming the table
        value); most such sets are only passing incumbents of the search, superseded before
        its end. A set deferred wrongly costs a round: the final look finds it below its table
        value, adds the rows and the method searches again (gun, pyramid 4 edges, k = 6: a
        second search of 20 s against oracle calls of 0.1 s, hence the threshold; the proof
        stays the final set's certified value). Cones are not deferred: the descent ends a
        little above their kinks (0.1-0.3% above the oracle's bracket on gun, Coulomb 0.3,
        k = 6), more than an exact method's gap. Frictionless sets have no deep look.

        Only a set whose table value `margin` is within :data:`DEFER_BAND` (relative) of the
        incumbent's certified lower end: one far above it is likelier to be an over-estimate the
        looks missed (vase, pyramid 8, k = 6: a set taken at 1.402 over an incumbent at 1.344
        raised the search's level above the optimum), and a large improvement is worth its
        certificate.
        """
        if self.best is None or margin > self.best[1].lower + DEFER_BAND * abs(self.best[1].lower):
            return False
        return self.may_defer() and self.cheap(selected)

    def may_defer(self):
        """Whether :meth:`defer` may take sets now (pyramids, a slow oracle, no failed deferral)."""
        friction = self.problem.geometry.friction
        if self.defer_failed or not (friction.polyhedral and friction.name != "frictionless" and self.oracle_seconds):
            return False
        return float(np.median(self.oracle_seconds)) >= DEFER_SECONDS

    def final_reserve(self):
        """Seconds of the time limit kept from a round for the oracle on its final set when the
        separator may defer (:meth:`defer`): that set may have no certified value yet, and a
        limit reached inside the search would otherwise leave it none (the incumbent reported
        would be an older, lower set). 1.5 times the median oracle call, at most a quarter of
        what is left."""
        left = self.remaining()
        if not self.may_defer() or left is None:
            return 0.0
        return min(1.5 * float(np.median(self.oracle_seconds)), 0.25 * left)

    def exact(self, func, options, accepted, node_limit, rel_gap, abs_gap):
        """Rounds of an exact method until its set's table value is its true value, or a limit.

        A method that takes `separate` (``dsearch``) adds the rows inside its own search
        and starts from the incumbent so far; one round then suffices.

        Cones: the proof is ``bound - lower <= gap``, with ``bound - lower`` at most the table's
        gap (bound over the set's table value) plus the bracket's width (the converged set's
        table value is at most the bracket's upper end). Each gets half of the gap: the
        method runs with half of `rel_gap` and `abs_gap`, and the oracle brackets to half
        of `rel_gap` (:func:`exact_rel_tol`).
        """
        cone = not self.problem.geometry.friction.polyhedral
        if cone:
            self.rel_tol = exact_rel_tol(rel_gap)
            self.tighten_incumbent()
        while True:
            round_options = dict(options)
            if cone:
                if "rel_gap" in accepted:
                    round_options["rel_gap"] = 0.5 * rel_gap
                if "abs_gap" in accepted:
                    round_options["abs_gap"] = 0.5 * abs_gap
            if self.budget.deadline is not None and "time_limit" in accepted:
                seconds = self.remaining() - self.final_reserve()
                if seconds <= 0.0:  # the heuristic start or the last round used it all (a method takes > 0 only)
                    return Status.TIME_LIMIT, False
                round_options["time_limit"] = seconds
            if node_limit is not None and "node_limit" in accepted:
                round_options["node_limit"] = max(int(node_limit) - self.nodes, 1)
            lazy_rows = "separate" in accepted
            if lazy_rows:
                round_options["separate"] = self.separator()
                if "incumbent" in accepted and self.best is not None and "incumbent" not in options:
                    round_options["incumbent"] = self.best[0]
            with table_results():
                res = func(self.current, **round_options)
            self.last_message = res.message
            self.exact_rounds += 1
            self.nodes += res.nodes
            if res.bound is not None:
                self.bound = min(self.bound, res.bound)
            if not lazy_rows and (self.local_cut(res.selected)
                                  or (not self.settled(res.selected) and self.deep_cut(res.selected))):
                converged = False  # cheap rows cut the set: solve again before asking the oracle
            else:
                converged = self.look(res.selected, None, table_margin=res.grid_margin if lazy_rows else None)
            if self.proven(rel_gap, abs_gap):
                # the table's bound is within the gap of the incumbent's certified lower end: a proof
                # for the true metric whether or not the method's set has converged on the table (its
                # value there may still be a little above its bracket, which another round would fix
                # only to prove what is proven)
                return Status.OPTIMAL, True
            if converged or res.status in (Status.TIME_LIMIT, Status.NODE_LIMIT, Status.INTERRUPTED,
                                           Status.MEMORY_LIMIT):
                return res.status, converged
            if self.deferred:
                self.defer_failed = True  # the final set was (or followed) a wrong deferral: no more of them
            if self.expired():
                return Status.TIME_LIMIT, False
