"""Solving for the true metric: directions generated on demand (lazy rows).

A problem's table samples the sphere of directions, so the table value of a set (its
*grid margin*) over-estimates its true margin, the minimum over the whole sphere. Any
finite direction set over-estimates every set at once, so the optimum of any table is an
upper bound on the true optimum. This loop turns every method into one for the true
metric:

1. solve the current table with the method (a heuristic, or an exact method, within what
   is left of the time and node limits);
2. ask the oracle (:func:`milpgrasp.true_quality`) for the true margin of the set found and
   the directions where it is weakest;
3. if the set's table value equals its true value (cones: lies inside the oracle's
   certified bracket), stop: for an exact method the table's proven bound then bounds the
   true optimum, and the status is ``optimal`` when that bound is within the gap of the
   certified *lower* end of the set's true margin; otherwise append those directions as
   rows (:meth:`SelectionProblem.with_directions`) and go back to 1.

Every friction model works the same way: any direction's exact support values form a valid
row (frictionless, pyramid, Coulomb and soft-finger contacts). For cones the oracle gives a
bracket ``[lower, upper]`` to :data:`REL_TOL` of the value (an exact method asks half its
gap, :func:`exact_rel_tol`); the rows added are its directions at the upper end and near
the minimum, and the incumbent is the set with the best certified lower end.

The incumbent is the best set by true value over all rounds and the reported bound the
smallest round bound, so the result's bound is a proof for the true metric whenever the
method gives one; a limit reached between or within rounds returns both with the limit's
status. The rows only grow: each round's table is a superset of the previous one.

Cheap looks (every model but small frictionless sets, whose facet scan is as cheap): before
the oracle, a local descent of the exact ``phi`` on the sphere from the set's weakest rows
(:mod:`._probe`) looks for any direction below the set's table margin; its directions are
valid rows, and the oracle is asked only when it finds none (it alone may declare a set
converged, and only its values rank the incumbents). When that quick look finds nothing, a
deep one (many more of the weakest rows, random starts, longer descents; compiled) comes
first: a set whose table already knows its weak directions is often violated far from its
weakest rows, and the deep look costs tens of milliseconds where a cone's oracle call costs
about a second. So the certified oracle is asked, in practice, only of sets that have
converged on the table (and could still beat the incumbent: :meth:`CheapLooks.passed_over`).

Oracle economy: every model's look goes through the thresholded
:func:`milpgrasp.oracle.separation.separate` (stopped once the set is shown below the incumbent);
a set whose look an effort limit cut short is not asked again at the same effort during the
polish (the final effort, :meth:`_Loop.settle`, decides between such sets); inside an exact
method's search (:meth:`_Loop.separator`) a set whose table value is at most the incumbent's
certified lower end, or whose value the oracle has already given, costs no oracle call, and
cones are bracketed to :data:`REL_TOL` there (only the method's final set to the proof's
width).

Short looks (a heuristic solve with friction: the default solve of every cone and pyramid
model): certifying a good set of a cone model costs the oracle a second or more (thousands of
cone programmes at k = 8), while a table that overstates a set by a few per cent is shown to
do so within a few cells. So a heuristic's look stops at the first directions
:data:`_LOOK_CUT` below the set's table value (:meth:`_Loop.cut_level`; they are its rows, and
the polish goes on) or after :data:`_CUT_LOOK_CPU` CPU seconds, which leaves the set with an
effort-limited bracket: taken as converged on the table, its upper end the provisional value.
A set is certified during the polish only when a short look completes its bracket (an
easy set); the final effort (:meth:`_Loop.settle`) certifies the
sets that could be best, highest upper end first, until the next cannot beat the certified
lower end of the best so far (usually one call; a rival only until shown below it). The limits
are CPU seconds (:meth:`_Loop.cpu_seconds`), so a loaded machine does the same work. The looks are shortened
only once a full one after the first has cost :data:`_SHORTEN_AFTER` CPU seconds, or the first
was cut at :data:`_FIRST_LOOK_CPU` (where certifying is cheap, the
certified incumbent ranks the sets better and passes more of them over), and an exact
method's start keeps the full looks (its incumbent's certified value prunes its search).

Small ``k`` with friction (a heuristic solve): the starts' first polish (``k <= 8``) and kicks after
them (``k <= 6``, at most a CPU second) search the 2-swaps too (:mod:`._pair_swap`); where no
kicks follow (``k > 6``), each start's walk gets a budget of rounds (:mod:`._walk`). A cheap cut
smaller than the cones' width is a descent creeping down a kink: the set's next look skips that
kind of cheap look (:meth:`CheapLooks._cut`).

Speed (Q∞ of polytopes, where the oracle enumerates facets): a heuristic round's look asks
only what the loop needs (:func:`milpgrasp.oracle.separation.separate`): the compiled scan
abandons every facet whose value cannot go below the set's table margin, and stops once it
holds a few violated facets and the set is shown not to beat the incumbent (its exact value
could not change the incumbent, so it is not computed); every set that is kept, and every
converged one, still has its exact true value. Between looks, cheap cuts from facets near the
table's weakest rows (:func:`_near_facets`), and the polish runs compiled. A set whose exact
value is known is not scanned again, and a heuristic's set that the cheap cuts leave alone
while its table value is already at most the incumbent's true value ends its polish without
the full scan (it could not become the incumbent; :meth:`CheapLooks.passed_over`).
"""

import inspect
import itertools
import math
import time

import numpy as np

from .._interrupt import Sticky
from .._jit import available
from .._validation import check_choice
from ..report import make_result, table_results
from ..result import Status, gap_closed, relative_gap
from ..tolerances import TOL
from ._budget import Budget, CpuShare
from ._lazy_cheap import _ROWS_PER_ROUND, CheapLooks
from ._pair_swap import KICK_MAX_K, PairKicks
from ._probe import _table_values
from ._walk import Walks
from ._lazy_exact import REL_TOL, ExactRounds, _converged, exact_rel_tol

__all__ = ["DIRECTIONS", "REL_TOL", "choose_directions", "exact_rel_tol", "solve_true_metric"]

#: Values of ``solve(..., directions=...)``.
DIRECTIONS = ("true", "grid")

# with friction, a heuristic's look stops once it finds a direction this much (relative) below
# the set's table margin (:meth:`_Loop.cut_level`): a set whose table overstates its truth by more
# is only cut (its rows added, a few cells of the oracle), not certified (a second or so); the
# oracle certifies only sets whose table value is already within this of their truth
_LOOK_CUT = 1e-2
# ... and, in a heuristic solve (not an exact method's start), it is given this many CPU seconds
# (as wall seconds at the share of a core the solve has had so far: :meth:`_Loop.cut_budget`); one
# that finds no cut by then is taken as converged on the table, its value provisional (the upper
# end found), and the final effort (:meth:`_Loop.settle`) certifies the best such sets only
_CUT_LOOK_CPU = 0.2
# the short looks start once a full look after the first (which certifies the set when it may beat the
# incumbent) has cost this many CPU seconds (it is cut short there): until then certifying is cheap, and
# the certified incumbent ranks the sets and passes over those that cannot beat it (a quarter of 2 s)
_SHORTEN_AFTER = 0.5
# ... and the first full look gets this many at most (half the target): a set whose certificate alone
# costs more (the vase at k = 8: 1.2-1.6 CPU s) starts the short looks at once
_FIRST_LOOK_CPU = 1.0

# a set the oracle has not looked at: see _Loop.known
_UNKNOWN = (math.inf, -math.inf, False, False)

# heuristics stop after this many rounds even if the set's table value is still above its truth;
# seconds of oracle effort per heuristic round, and for the reported value of the final set
_HEURISTIC_ROUNDS = 200
_HEURISTIC_ORACLE_BUDGET = _FINAL_ORACLE_BUDGET = 5.0
# the kernel module the loop calls when it is compiled (milpgrasp._jit.available)
_POLISH = "milpgrasp.solvers._polish_kernel"


def choose_directions(problem, directions):
    """``"true"`` or ``"grid"`` for `problem`, checking an explicit choice.

    The default (None) is ``"true"`` for every wrench-set model of a problem with geometry
    (frictionless, pyramid, Coulomb and soft-finger contacts: any direction's exact support
    values form a valid row; for cones the set's true quality is a certified bracket and a
    set is converged when its table value lies inside it), and ``"grid"`` for a bare table
    (which is the whole problem).
    """
    if directions is None:
        if not problem.has_geometry:
            return "grid"
        return "true"
    directions = check_choice(directions, "directions", DIRECTIONS)
    if directions == "true" and not problem.has_geometry:
        raise ValueError(
            "`directions` 'true' needs a problem built by SelectionProblem.from_contacts "
            "(a bare table has no sphere of directions behind it); use directions='grid'"
        )
    return directions


def _defaults(func):
    params = inspect.signature(func).parameters
    return {n: p.default for n, p in params.items() if p.kind is inspect.Parameter.KEYWORD_ONLY}


class _Loop(ExactRounds, CheapLooks, PairKicks, Walks, CpuShare):
    """The state of one true-metric solve: the grown table, the incumbent, the bound."""

    def __init__(self, problem, start, time_limit):
        self.problem = problem
        self.current = problem
        self.start = start
        self.budget = Budget(time_limit, start=start)  # the loop's clock (:mod:`._budget`)
        self.best = None  # (selected, truth), by certified true margin
        self.bound = math.inf
        self.nodes = 0
        self.rounds = 0
        self.history = []
        self.last_message = ""
        self.exact_rounds = 0
        self.cheap_cuts = 0  # rounds whose rows came from the local searches, not the oracle
        self.limited_looks = 0  # heuristic looks whose bracket the budget cut short
        self.oracle_dirs = []  # the worst directions the oracle found, extra starts of the cheap look
        # what the oracle has shown of each set it looked at (a set's truth does not depend on the
        # table): the smallest upper end and the largest certified lower end of its true value over
        # the looks, whether one was exact, and whether an effort limit cut one short
        self.known = {}
        self._scale = (0, 1.0)  # (rows read, max(1, |entry|) over them): see table_scale
        self.ctrl_c = None  # the Sticky catcher of the loop (`expired` raises what it remembers)
        self.rel_tol = REL_TOL  # the cones' bracket width asked of the oracle (tightened by `exact`)
        self.rng = np.random.default_rng(0)  # the deep look's random starts (_probe.violated_directions)
        self.deep_cuts = 0  # rounds whose rows came from the deep look (each an oracle call saved)
        self.creeping = {}  # sets whose cheap cuts crept (CheapLooks._cut): their next looks skip them
        self.deferred = 0  # sets an exact method's separator took at their table value (ExactRounds.defer)
        self.defer_failed = False  # a round ended on a set a deferral had wrongly taken (ExactRounds.exact)
        self.oracle_seconds = []  # wall time of each oracle call on a set (ExactRounds.defer reads them)
        # a heuristic solve with friction may shorten its looks (`may_shorten`), and does once a
        # full look has cost _SHORTEN_AFTER CPU seconds (`short_looks`: see `cut_level`)
        self.may_shorten = False
        self.short_looks = False
        self.full_looks = 0  # the looks of a heuristic with `may_shorten` before the short ones
        self.cpu_start = time.process_time()

    def remaining(self):
        return self.budget.remaining()

    def expired(self):
        """The loop's check point: the clock, and a Ctrl-C a finalizer swallowed (raised again)."""
        if self.ctrl_c is not None:
            self.ctrl_c.check()
        return self.budget.expired()

    def oracle_limit(self, budget):
        """Seconds for one oracle call: `budget` and what is left of the limit (None: no limit)."""
        left = self.remaining()
        return budget if left is None else (left if budget is None else min(budget, left))

    def truth(self, selected, budget, rel_tol=None, count=_ROWS_PER_ROUND):
        """The oracle on `selected`, within `budget` seconds and what is left of the limit.

        Cones are bracketed to `rel_tol` of the value (default: the loop's, :data:`REL_TOL`
        or tighter for an exact method's proof); polytopes are exact whatever it is. `count`:
        the directions asked (the rows a look adds; the final effort needs none but the worst,
        and the oracle's search keeps the lowest `count` as it goes, which costs).
        """
        from ..oracle import true_quality

        started = time.perf_counter()
        truth = true_quality(self.problem, selected, count=count, time_limit=self.oracle_limit(budget),
                             rel_tol=self.rel_tol if rel_tol is None else rel_tol, warn=False)
        self._clock_oracle(started, truth)
        return truth

    def _clock_oracle(self, started, truth):
        """Record the wall time of an oracle call on a set (:attr:`oracle_seconds`); one that an
        effort limit cut short counts as infinitely slow (it would have taken longer)."""
        self.oracle_seconds.append(math.inf if truth.limited else time.perf_counter() - started)

    def keep(self, selected, truth):
        """Make `selected` the incumbent when its certified true margin is the best yet."""
        key = tuple(int(i) for i in selected)
        upper, lower, exact, limited = self.known.get(key, _UNKNOWN)
        self.known[key] = (min(upper, float(truth.upper)), max(lower, float(truth.lower)), exact or bool(truth.exact),
                           limited or bool(truth.limited))
        # by certified lower end; on a tie (e.g. two brackets an effort limit left at the same
        # floor) the higher upper end
        if self.best is None or (truth.lower, truth.upper) > (self.best[1].lower, self.best[1].upper):
            self.best = (selected, truth)

    def settle(self, budget):
        """Spend the final oracle effort on the sets that could still be the best.

        A look's bracket may be cut short by its budget (a slow oracle on a hard set, or the
        short looks of a heuristic with friction), and the incumbent is ranked by certified
        lower ends: a set whose upper bound is above the incumbent's lower end may be better.
        Up to three such sets, the incumbent among them while its bracket is incomplete, get
        `budget` seconds each (None: what is left of the limit), the highest upper bound first
        (the oracle's upper end, or the set's value on the grown table, whose rows are all valid,
        when lower); a set whose upper bound is by then at most the incumbent's certified lower end is
        skipped (it cannot beat it), and the best certified lower end wins. A rival (at the
        oracle's own width) is asked only until a direction shows it at most the incumbent's
        certified lower end (:meth:`threshold_truth`); only one that may win is bracketed. A set a look only
        cut (stopped early, no limit reached) is not one: the polish went on from its rows,
        and its truth is at most the value found. When that still certifies nothing above 0,
        the incumbent gets one more try with four times `budget`.
        """
        done = set()
        while not self.expired():
            selected, truth = self.best
            incumbent = tuple(int(i) for i in selected)
            # the incumbent is always bracketed (if its bracket is incomplete), up to three sets in all
            cap = lambda key, upper: min(float(upper), float(_table_values(self.current, np.array(key)).min()))
            todo = [] if self.complete(truth) or incumbent in done else [(cap(incumbent, truth.upper), incumbent)]
            if len(done) < 3:
                todo += [(cap(key, known[0]), key) for key, known in self.known.items()
                         if key not in done and key != incumbent and not self.known_complete(known)
                         and known[0] > truth.lower and (known[3] or math.isfinite(known[1]))]
            todo = sorted(((c, key) for c, key in todo if key == incumbent or c > truth.lower), reverse=True)
            if not todo:
                break
            key = todo[0][1]
            done.add(key)
            sel = np.array(key)
            if key == incumbent or self.rel_tol < REL_TOL:  # (an exact method's proof: the narrower bracket)
                final = self.truth(sel, budget, count=1)  # (no rows are added after it)
            else:  # a rival: stopped once shown at most the incumbent's certified lower end
                final = self.threshold_truth(sel, _table_values(self.current, sel), budget, count=1)
            if key == incumbent:
                if final.upper - final.lower < truth.upper - truth.lower:
                    self.best = (selected, final)  # the same set, a narrower bracket
                    self.keep(selected, final)
            else:
                self.keep(np.array(key), final)
        selected, truth = self.best
        if budget is not None and not self.complete(truth) and truth.lower <= 0.0 < truth.upper and not self.expired():
            # nothing certified yet (a bracket from the floor): a last, longer try on the incumbent
            final = self.truth(selected, 4.0 * budget, count=1)
            if final.upper - final.lower < truth.upper - truth.lower:
                self.best = (selected, final)
                self.keep(selected, final)

    def look_budget(self, budget):
        """A heuristic look's oracle budget: `budget`, or a tenth of it (at least 0.25 s) once
        two looks were cut short by it. Such a look still yields valid rows (the directions
        found, at its upper end) but no ranking (its lower end is the floor); the final effort
        (:meth:`settle`) goes to the sets that matter."""
        if budget is None or self.limited_looks < 2:
            return budget
        return max(0.1 * budget, 0.25)

    def complete(self, truth):
        """Whether `truth` is what the loop asks of the oracle: exact (polytopes), or for cones a
        bracket within the loop's `rel_tol` (not one an effort limit cut short)."""
        return self.known_complete((truth.upper, truth.lower, truth.exact, truth.limited))

    def known_complete(self, known, rel_tol=None):
        """:meth:`complete` of a record of :attr:`known` ``(upper, lower, exact, limited)``, to
        `rel_tol` (default the loop's)."""
        upper, lower, exact, _ = known
        if exact:
            return True
        if self.problem.geometry.friction.polyhedral or not math.isfinite(lower):
            return False
        tol = self.rel_tol if rel_tol is None else rel_tol
        return upper - lower <= tol * abs(upper) + TOL.bound * max(1.0, abs(upper))

    def threshold_truth(self, selected, values, budget, *, table=None, tight=True, cut=-np.inf,
                        count=_ROWS_PER_ROUND):
        """The oracle on `selected` as far as the loop needs it (:func:`milpgrasp.oracle.separation.separate`).

        `values` are the set's rows on `table` (default `current`). Only what can go below the set's table margin
        is examined, and the search stops early once the set is shown not to beat the
        incumbent (its value is then only bounded above, ``lower = -inf``, and :meth:`keep`
        passes it over, as it would the exact value). Every wrench-set model goes through
        `separate` (which answers by :func:`milpgrasp.true_quality` where it has no
        thresholded search). Cones: its bracket is the oracle's default width (:data:`REL_TOL`);
        an exact method's proof asks a narrower one (`rel_tol`), so with `tight` a converged
        set whose bracket is wider than that is asked again by :meth:`truth` (within what is
        left of `budget`). `cut`: the search also stops early once it holds a direction at most
        this value (:meth:`cut_level`; -inf: only at the incumbent's certified lower end).
        `count`: the directions asked (the rows of a look; the final effort asks one).
        """
        from ..oracle.separation import separate

        started = time.perf_counter()
        j = int(np.argmin(values))
        stop_below = max(self.best[1].lower if self.best is not None else -np.inf, cut)
        truth = separate(self.problem, selected, threshold=float(values[j]),
                         direction=(self.current if table is None else table).geometry.directions[j],
                         stop_below=stop_below, count=count, time_limit=self.oracle_limit(budget))
        if math.isfinite(truth.lower):  # a full look (not one stopped below the incumbent)
            self._clock_oracle(started, truth)
        if (tight and not self.problem.geometry.friction.polyhedral and math.isfinite(truth.lower) and not truth.limited
                and not self.complete(truth) and _converged(float(values[j]), truth) and not self.expired()):
            left = None if budget is None else max(budget - (time.perf_counter() - started), 0.1)
            tight = self.truth(selected, left, count=count)
            if tight.upper - tight.lower < truth.upper - truth.lower:
                truth = tight
        return truth

    def look(self, selected, budget, table_margin=None):
        """Evaluate `selected`, keep it if best, grow the table; True when it has converged.

        `table_margin` is the set's value on the table the method solved, when that is not
        `current` (a method that grew its own table through `separate`).
        """
        if table_margin is None:
            values = _table_values(self.current, selected)
            table_margin = float(values.min())
            known = self.known.get(tuple(int(i) for i in selected), _UNKNOWN)
            upper, exact = known[0], self.known_complete(known)
            if exact and table_margin <= upper + TOL.bound * max(1.0, abs(upper)):
                return True  # its exact value is known (and kept or passed over) and the table has it
            self.rounds += 1
            cut = self.cut_level(table_margin)
            short = math.isfinite(cut)
            if short:
                effort = self.cut_budget(budget)
            elif self.may_shorten:
                # a full look: the first (the oracle's compiled loop loaded before its clock) at most
                # _FIRST_LOOK_CPU CPU s, later ones _SHORTEN_AFTER; a look cut there starts the short ones
                if not self.full_looks:
                    self.load_oracle(selected)
                effort = self.cpu_seconds(_SHORTEN_AFTER if self.full_looks else _FIRST_LOOK_CPU)
                effort = effort if budget is None else min(self.look_budget(budget), effort)
            else:
                effort = self.look_budget(budget)
            cpu = time.process_time()
            truth = self.threshold_truth(selected, values, effort, cut=cut, tight=not short)
            if self.may_shorten and not short:
                if truth.limited or (self.full_looks and time.process_time() - cpu > _SHORTEN_AFTER):
                    self.short_looks = True
                self.full_looks += 1
        else:
            if self.best is not None and np.array_equal(np.sort(selected), np.sort(self.best[0])) \
                    and self.complete(self.best[1]) and _converged(table_margin, self.best[1]):
                # the method's set is the incumbent, whose value the oracle has given to the width
                # asked (polytopes: exact), and the method's table holds it: asking again would give
                # the same (a table above it goes on to the oracle, whose directions are its rows)
                return True
            self.rounds += 1
            truth = self.truth(selected, budget)
        if budget is not None and truth.limited and not short:
            self.limited_looks += 1
        self.oracle_dirs.extend(truth.directions[:2])
        self.keep(selected, truth)
        self.history.append((time.perf_counter() - self.start, self.best[1].lower, self.bound))
        if _converged(table_margin, truth):
            return True
        if truth.directions.size:
            self.current = self.current.with_directions(truth.directions)
        return False

    def cut_level(self, table_margin):
        """Where a heuristic look at a set of table value `table_margin` stops early (-inf: never
        above the incumbent's certified lower end).

        With :attr:`short_looks` (a heuristic solve with friction, once a full look after the
        first has cost :data:`_SHORTEN_AFTER` CPU seconds; an exact method's start keeps the full looks),
        :data:`_LOOK_CUT` below the table value: the oracle's best-first cell
        search finds such a direction within a few cells when the table overstates the set by
        more than that (tens of ms), where certifying the set costs about a second; the rows
        it found are appended as any look's are, and only a set whose table value is within
        the cut of its truth is certified. Frictionless sets: -inf (their facet scan is exact
        and cheap; its worst facets are the best rows).
        """
        if not self.short_looks or self.problem.geometry.friction.name == "frictionless" \
                or not math.isfinite(table_margin):
            return -np.inf
        return table_margin - _LOOK_CUT * abs(table_margin)

    def cut_budget(self, budget):
        """The wall seconds of a short look (:attr:`short_looks`): :data:`_CUT_LOOK_CPU` CPU
        seconds (:meth:`cpu_seconds`), at most `budget`."""
        seconds = self.cpu_seconds(_CUT_LOOK_CPU)
        return seconds if budget is None else min(budget, seconds)

    def settled(self, selected, table=None, *, limited=False, rel_tol=None):
        """Whether `table` (default `current`) already holds a row as low as the lowest value
        the oracle found for `selected`, and that value is exact (or a bracket complete to
        `rel_tol`, default the loop's), so no look can cut the set further; with `limited`,
        also when an effort limit cut a look at it short (another look of the same effort
        would most likely add nothing: the heuristic leaves such a set to the final effort,
        :meth:`settle`)."""
        known = self.known.get(tuple(int(i) for i in selected), _UNKNOWN)
        if not (self.known_complete(known, rel_tol) or (limited and known[3])):
            return False
        upper = known[0]
        margin = float(_table_values(self.current if table is None else table, selected).min())
        return margin <= upper + TOL.bound * max(1.0, abs(upper))

    def advance(self, selected, polish):
        """One heuristic round's looks at `selected`; True when the heuristic goes on (rows were added).

        The quick look (:meth:`local_cut`); when it finds nothing, the set is done if it cannot
        beat the incumbent (:meth:`passed_over`, with `polish`) or its value is known
        (:meth:`settled`); otherwise the deep look, and only when that finds nothing too the
        oracle (:meth:`look`).
        """
        if not self.oracle_only and self.local_cut(selected):  # (oracle_only: a walk past its budget, _walk)
            return True
        if (polish and self.passed_over(selected)) or self.settled(selected, limited=True):
            return False
        if not self.oracle_only and self.deep_cut(selected):
            return True
        return not self.look(selected, _HEURISTIC_ORACLE_BUDGET)

    def table_scale(self):
        """``max(1, |entry|)`` over `current` (the polish's tolerance scale), kept up to date
        as rows are appended: only the rows added since the last call are read."""
        support = self.current.support
        seen, scale = self._scale
        if seen > support.shape[0]:  # not a growth of the table seen (cannot happen in the loop)
            seen, scale = 0, 1.0
        if support.shape[0] > seen:
            new = support[seen:]
            scale = max(scale, float(new.max()), -float(new.min()))
        self._scale = (support.shape[0], scale)
        return scale

    def heuristic(self, first, options, *, polish, starts=None):
        """Rounds of a heuristic: `first` on the table, then polish (or re-run) on the grown one.

        With `polish`, the swap search continues from the set on the grown table until the
        set's table value meets its truth (a local optimum of the true metric); `starts`
        (a function of the table giving several sets, e.g. SATURATE's best levels) runs that
        from each set in turn on the same, growing table, which makes the later ones cheap.
        Each start is polished on the current table before its first look (the later ones
        then begin from a table that knows the weak directions of the earlier ones), and
        with `polish` a start ends early when :meth:`passed_over`. With :attr:`pairs` (friction,
        small k) the starts' first polish takes 2-swaps too (every round where kicks follow the starts,
        :meth:`pair_kicks`: the vase's k = 4 start walked to 0.93 of the optimum on 1-swaps).
        """
        from .polish import polish_indices

        def polished(selected, pairs=False):  # compiled once the kernels are (NumPy while they compile: _jit)
            compiled = available(_POLISH)
            scale = self.table_scale() if compiled else None
            if self.kicking or (pairs and self.pairs_apply(selected)):  # (the 2-swaps too: PairKicks.pair_kicks)
                return self.pair_polish(selected, compiled, scale)
            return polish_indices(self.current, selected, compiled=compiled, scale=scale)[0]

        if starts is not None:
            with table_results():
                queue = list(starts(self.current))
        else:
            with table_results():
                queue = [first(self.current, **options).selected]
        note = ""
        kicks = self.pair_kicks(lambda: available(_POLISH)) if polish else ()
        for selected in itertools.chain(queue, kicks):  # the starts, then 2-swaps of the incumbent (small k)
            if polish:
                selected = polished(selected, pairs=True)
            rounds = 0
            walk_budget = self.walk_budget(selected)  # (k > 6 with friction: _walk.WALK_ROUNDS)
            while self.advance(selected, polish):
                rounds += 1
                if rounds >= _HEURISTIC_ROUNDS or self.expired():
                    note = f"stopped after {self.rounds} rounds with a set's table value above its true value"
                    break
                if self.walk_over(walk_budget, rounds):
                    break
                if self.kicks_over():  # (the incumbent is certified as ever: the final effort)
                    break
                previous = selected
                if polish:
                    selected = polished(selected, pairs=len(selected) <= KICK_MAX_K)
                else:
                    with table_results():
                        selected = first(self.current, **options).selected
                    if np.array_equal(previous, selected):
                        note = "the method's set no longer changes as directions are added"
                        break
            if self.expired():
                break
        self.oracle_only = False  # (the walks are over: every look again, e.g. for an exact method's rounds)
        if self.best is None:  # only cheap cuts so far: the answer still needs its true value
            self.look(selected, _HEURISTIC_ORACLE_BUDGET)
        return note


def _saturate_starts(options):
    """SATURATE's `n_starts` best sets on a table (saturate+polish's starting points)."""
    from .saturate import saturate_starts

    keep = {n: options[n] for n in ("n_iter", "tol", "lazy") if n in options}
    return lambda table: saturate_starts(table, options.get("n_starts", 3), **keep)[1]


def solve_true_metric(problem, method, func, options, *, exact, polish=False):
    """Run `func` (a registry method) in the lazy-row loop of the module docstring.

    Exact methods start from the table and the incumbent of a ``saturate+polish`` loop (a
    second or so): its rows are the directions where good sets are weak, which the exact
    rounds would otherwise have to discover one solve at a time.

    Parameters
    ----------
    problem : SelectionProblem
        With geometry (:meth:`SelectionProblem.from_contacts`).
    method : str
        The registry name (for the result).
    func : callable
        ``func(problem, **options) -> SelectionResult``.
    options : dict
        The method's options, already checked against its signature.
    exact : bool
        Whether the method returns proven bounds.
    polish : bool
        For heuristics: after the first round, continue with the swap local search from
        the incumbent on the grown table (the polish then compares candidates by the
        table as it learns the true metric) instead of re-running the method.

    Returns
    -------
    SelectionResult
        ``objective="true"``: `quality` and `margin` are the true values of the set,
        `bound` (exact methods) a proven upper bound on the true optimum.
    """
    defaults = _defaults(func)
    accepted = set(defaults)
    time_limit = options.get("time_limit", defaults.get("time_limit"))
    node_limit = options.get("node_limit", defaults.get("node_limit"))
    rel_gap = options.get("rel_gap", defaults.get("rel_gap", 1e-4))
    abs_gap = options.get("abs_gap", defaults.get("abs_gap", 0.0))
    start = time.perf_counter()
    loop = _Loop(problem, start, time_limit)
    notes = []
    status, converged = Status.HEURISTIC, False
    with Sticky() as loop.ctrl_c:  # Ctrl-C raises, and is remembered: see `_Loop.expired`
        try:
            if exact:
                notes.append(loop.heuristic(None, {}, polish=True, starts=_saturate_starts({})))
                if not loop.expired():
                    status, converged = loop.exact(func, options, accepted, node_limit, rel_gap, abs_gap)
                else:
                    status = Status.TIME_LIMIT
            else:
                starts = _saturate_starts(options) if method == "saturate+polish" else None
                # (with friction only: a frictionless look's facet scan is exact and cheap)
                loop.may_shorten = loop.pairs = problem.geometry.friction.name != "frictionless"
                notes.append(loop.heuristic(func, options, polish=polish, starts=starts))
        except KeyboardInterrupt:
            status = Status.INTERRUPTED
            if loop.best is None:
                # interrupted before any set: the k columns of largest sum stand in, so that a
                # Ctrl-C at any moment still returns a set and (exact methods) a valid bound
                first = problem.largest_columns()
                loop.best = (first, loop.truth(first, 0.1))

    if status is not Status.INTERRUPTED:
        # (a heuristic's final effort in CPU seconds, as its short looks are)
        loop.settle(None if exact else loop.cpu_seconds(_FINAL_ORACLE_BUDGET) if loop.may_shorten else _FINAL_ORACLE_BUDGET)
    selected, truth = loop.best
    added = loop.current.n_directions - problem.n_directions
    notes.insert(0, f"true metric: {loop.rounds} round(s), {added} direction(s) added to the "
                    f"{problem.n_directions} of the grid")
    if not truth.exact:
        notes.append(truth.message)
    notes.extend(loop.search_notes() + loop.walk_notes())
    if exact and loop.last_message:
        notes.append(f"last round: {loop.last_message}")
    bound = loop.bound
    if exact and not loop.exact_rounds:
        bound = loop.current.trivial_bound()  # no round finished: any table bounds the true optimum
    if exact:
        slack = TOL.bound * max(1.0, abs(truth.upper))  # the table and the oracle agree to this
        closed = math.isfinite(bound) and gap_closed(truth.lower, bound, rel_gap, abs_gap + slack)
        if status is Status.OPTIMAL and not closed:
            # the table is solved but the oracle's bracket (cones) leaves the gap open
            status = Status.HEURISTIC
            notes.append(f"not proven: the table's bound {bound:.6g} is above the certified lower end "
                         f"{truth.lower:.6g} of the set's bracket [{truth.lower:.6g}, {truth.upper:.6g}] by more "
                         f"than the gap (relative gap {relative_gap(truth.lower, bound):.3g} against rel_gap "
                         f"{rel_gap:g}): the bracket is too wide to certify")
        elif closed and converged:
            status = Status.OPTIMAL
    return make_result(
        problem,
        selected,
        method=method,
        status=status if exact or status is Status.INTERRUPTED else Status.HEURISTIC,
        start_time=start,
        bound=bound if exact and math.isfinite(bound) else None,
        message="; ".join(n for n in notes if n),
        nodes=loop.nodes,
        history=loop.history,
        truth=truth,
        objective="true",
    )
