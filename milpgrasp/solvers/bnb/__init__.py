"""Method "bnb": exact contact selection by branch-and-bound (the paper's Algorithm 3, corrected).

A node is a pair (GOOD, BAD) of candidates forced in and out; it is bounded by the LP
relaxation of the max-min model and by Lagrangian bounds from its duals, and branched as
in Algorithm 3 (its children partition the node's k-sets for any order of its free
candidates). The package, one concept per module:

- :mod:`.options`: :class:`BnbOptions`, every option named and checked once;
- the LP relaxation (the LP, its rows, the Lagrangian bounds, the node-LP loop) is the
  kit shared with method "dsearch", :mod:`milpgrasp.solvers.relax`;
- :mod:`.branching`: the branching rules ``"strong"``, ``"lp"`` and ``"row"``;
- :mod:`.node`: the node type; :mod:`.heuristics`: the incumbent heuristics;
- :mod:`.search`: the search loop;
- :mod:`.race`: the second search in a subprocess (racing the other rule, or from
  ``split_k`` on searching a share of the same tree), :mod:`.worker` its process;
- :mod:`.stopping`: Ctrl-C as a flag, and the check points where a search stops.

Engines (option ``engine``): ``"lp"`` is the LP search above, handing nodes with few
contacts left to choose to the direction search of method "dsearch" (option ``handoff``,
:mod:`.search`); ``"directions"`` runs the direction search on the whole problem (its own
driver, both cores); ``"auto"`` (the default) solves the LP search's root and continues
with the direction search when the root bound is more than ``auto_threshold(k)``
(relative; ``AUTO_ROOT_GAP`` up to k = ``AUTO_K``, growing with k above) above the
incumbent -- the LP relaxation is weak there, typically at small k -- else with the LP
search. The result's message says which engine ran.
"""

import inspect
import time

import numpy as np

from ..._logging import get_logger, progress
from ...problem import SelectionProblem
from ...report import make_result
from ...result import Status, gap_closed, relative_gap
from .._memory import memory_safe
from .._scale import scale_free
from .._budget import STOP_WORDS, Budget
from ..relax import child_bounds, forced_bounds, lagrangian_bound
from .node import BAD, FREE, GOOD  # noqa: F401  (re-exported: the tests build nodes)
from .options import BnbOptions, public_fields
from ..relax.rows import _Q1Rows  # noqa: F401  (re-exported for the tests)
from .search import _Search
from .stopping import CtrlC

__all__ = ["branch_and_bound", "BnbOptions", "AUTO_ROOT_GAP", "AUTO_K", "auto_threshold", "auto_rule",
           "lagrangian_bound", "child_bounds", "forced_bounds"]

_log = get_logger(__name__)

@memory_safe("bnb")  # outermost: a MemoryError while rescaling is a result too
@scale_free
def branch_and_bound(problem, **options):
    """Exact selection by branch-and-bound: the paper's Algorithm 3, corrected and fast.

    Parameters
    ----------
    problem : SelectionProblem
        The table, either metric.
    rel_gap : float, default 1e-4
        Stop when ``relative_gap(incumbent, bound) <= rel_gap`` (the HiGHS default).
    abs_gap : float, default 0.0
        ... or when ``bound - incumbent <= abs_gap`` (0.01 reproduces the paper's runs).
    time_limit : float, optional
        Seconds from the call, read inside the root loops and the heuristics too; on
        expiry the result has status TIME_LIMIT, the incumbent and a proven global bound.
        Ctrl-C (SIGINT, in the main thread) likewise stops the search at its next check
        point, within about a second, with status INTERRUPTED (module :mod:`.stopping`).
    node_limit : int, optional
        Nodes; on expiry the status is NODE_LIMIT.
    verbose : bool, default False
        Print one progress line about every second (nodes, open nodes, incumbent,
        bound, gap, elapsed).
    fix_lp_integral : bool, default False
        HEURISTIC: fix every free candidate the node's LP leaves at 0 or 1, as the
        published code did (errata 8: this can cut off every optimum). The result then
        has status HEURISTIC and no bound.
    heuristic_share : float, default 0.1
        Fraction of the run time that SATURATE + polish may take after the root.
    rows_per_round : int, default 25
        Most violated rows added per row-generation round.
    initial_rows : int, default 20
        Rows the LP starts from (the tightest at the uniform point and at the incumbent).
    dive : bool, default True
        Dive depth-first into the first surviving child; otherwise pure best-bound.
    warm_start_bases : bool, default True
        Store each branched node's basis and restore it for children taken from the queue.
    heuristics : bool, default True
        Run SATURATE + polish; False keeps only the rounding of the LP solutions (for
        studying the search itself).
    lazy_children : bool, default True
        Create Algorithm 3's children one at a time: the first surviving child, plus one
        *remainder* node standing for all later children (the same partition), whose
        own LP bounds them together before any is created. False pushes every surviving
        child at once, bounded only by the parent's duals.
    inherit_order : bool, default False
        True: a remainder node (above) branches in the order its parent chose, restricted
        to what is still free (so under ``"strong"`` only half the nodes were
        strong-branched, the rest took a stale order). False (the default) orders it
        afresh by its own LP and the branching rule like any other node: the split is
        then the binary one of a MILP solver, ``MAYBE_1`` in or out, with the candidate
        chosen again at every node. Either way the children partition the node.
        ``"row"`` reorders every node with an LP point either way. Measured in section
        "bnb_large" of ``docs/benchmarks.md``.
    branching : {"strong", "lp", "row"}, default "strong"
        How a node orders MAYBE. ``"lp"`` is the paper's order: the node's LP solution,
        largest ``z`` first (ties by the dual weight ``g``). ``"strong"`` puts first the
        fractional candidates ranked by strong branching -- the product of the LP bound
        decreases of forcing each in and out, solved or estimated from pseudocosts as
        `reliability` and `strong_fix_rate` say -- and then the rest in the paper's
        order; a strong-branching LP within the tolerance also fixes its candidate
        (valid).
        ``"row"`` takes, among the 32 rows tightest at the LP point, the one whose
        single-row bounds leave the fewest children alive, and orders MAYBE by its
        coefficients (decreasing); those bounds also prune the children. Either way the
        children partition the node as Algorithm 3's do. ``"row"`` is much faster on some
        suite instances and much slower on others (section "bnb_options" of
        ``docs/benchmarks.md``), so the default stays ``"strong"`` and races ``"row"``
        (`race`).
    strong_candidates : int, default 12
        Fractional candidates strong-branched per node, at most (with a lookahead of 4
        candidates without improvement).
    reliability : int or None, default 2
        Strong-branch a candidate only until it has this many samples each way, then use
        its pseudocosts (reliability branching); None always strong-branches.
    strong_fix_rate : float or None, default None
        Keep strong-branching every fractional candidate, reliable or not, while at least
        this fraction of the strong-branched candidates (after 20) had a side within the
        tolerance and were fixed (section "bnb_options" of ``docs/benchmarks.md``; it was
        0.1 by default). None (the default) disables it: at k = 15-23 the rule kept
        every node strong-branched, about 30 ms a node instead of 3 (shark k = 15), and
        the bound rose more slowly per CPU second; at k = 7 and 39 the proofs took
        about the same CPU time either way (section "bnb_large").
    max_rows : int, optional
        Largest number of direction rows kept in the LP: past it, the rows whose duals
        have been zero longest are deleted (they return through row generation when
        violated again), down to half of it; the LP re-solves get several times faster
        (section "bnb_options" of ``docs/benchmarks.md``). None never deletes.
    lp_solver : {"auto", "compiled", "highs"}, default "auto"
        What solves the node LPs: the compiled dual simplex of
        :mod:`milpgrasp.solvers.relax._simplex_kernel` (``"compiled"``: a few
        microseconds a pivot on this LP's small basis kernel, where a highspy call costs
        0.25 ms or more even without a pivot; a failed solve is finished by HiGHS), or
        HiGHS (``"highs"``). ``"auto"`` takes the compiled one when its kernels are in the
        cache, HiGHS otherwise (their compile then starts in the background). Either
        way every bound is the Lagrangian bound of the duals, a proof whatever the LP
        returned (section "bnb_large" of ``docs/benchmarks.md``).
    race : {"auto", "strong", "lp", "row"} or None, default "auto"
        Branching of a second search raced in a subprocess (module :mod:`.race`) once the
        solve has run `race_delay` seconds: ``"auto"`` is ``"row"``, or ``"strong"``
        when `branching` is ``"row"``; None searches alone. The two searches share every
        new incumbent (re-evaluated from the table on arrival) and their proven bounds;
        the first proof ends both, and the result has the best incumbent, the smaller
        of the two bounds (each is a proof) and both searches' nodes. The raced search
        gets the remaining `time_limit` and its own `node_limit`. Ignored with
        ``fix_lp_integral=True`` and off POSIX systems. It must differ from `branching`.
    race_delay : float, default 0.25
        Seconds before the raced search starts, so that quick solves never start a
        process (0 starts it at once).
    split_k : int or None, default 12
        From this k up, the second process (when `race` is not None) searches a *share of
        the same tree* instead of racing the other rule over the whole tree (module
        :mod:`.race`): after `race_delay`, once two nodes are open, the main search hands
        it every other open node in bound order, with its global fixings, root duals and LP
        rows; it searches them with `branching`, and either side asks the other for half of
        its open nodes when it runs dry or the other side's bound is clearly above its own
        best. The bound stays a proof: a node sent stays in the sender's bound until the
        receiver acknowledges it, and the reported bound is the larger of the two sides'.
        A subprocess lost mid-run leaves the main search to finish alone, searching every
        node it had sent again. At k = 15-23 the raced search's bound equals the main
        search's (it only duplicates the tree); measured in section "bnb_split" of
        ``docs/benchmarks.md``. None always races; the time and node limits are the main
        search's (`node_limit` counts its own nodes).
    engine : {"auto", "lp", "directions"}, default "auto"
        ``"lp"``: the LP-based search described here (with the hand-off below).
        ``"directions"``: the direction search of method "dsearch" on the whole problem
        (its own two processes, one with ``race=None``; the LP options are then unused). ``"auto"``: the LP
        search's root first (SATURATE, root LP, fixing), then the direction search from
        the root's incumbent when the relative gap between the root bound and the
        incumbent exceeds ``auto_threshold(k)`` (0.13 up to k = 11, ``0.13 k / 11``
        above), or with `separate` whenever the root has not closed (:func:`auto_rule`),
        else the LP search goes on; the bound
        is then the smaller of the two proofs. The message names the engine that ran.
        ``fix_lp_integral=True`` always runs ``"lp"``.
    handoff : int or None, default 4
        The starting threshold for handing a node with ``r = k - |GOOD| <= handoff``
        contacts left to choose to the direction search at the level just above the
        incumbent (:mod:`.search`): proven, the node is pruned; a better set found becomes
        the incumbent; out of `handoff_nodes`, LP branching goes on there. Whether a node
        is handed off is decided by measured time, per ``r``: the first nodes at each
        ``r`` alternate between the hand-off and LP branching, then the faster of the two
        takes the nodes at that ``r`` (the slower one keeps a tenth of the time as a
        check), and the threshold moves down where LP branching is faster and up where the
        hand-off is twice as fast. At k >= 15 the LP settles a node at r = 4 in 3-6 ms
        against 30-90 ms for a hand-off (gun 15, brain 27, shark 27), so hand-offs there
        are rare; at airplane k = 11, 169 ms against 44 ms, they stay. Hand-offs start
        once numba's kernels have loaded in the background (1-2 s in a fresh process).
        None never hands off (the LP search alone, as before the hybrid).
    handoff_nodes : int, default 5000
        Direction-search nodes per hand-off, at most.
    incumbent : (k,) int, optional
        A starting set, offered before SATURATE's (the direction search starts from the
        best of them).
    separate : callable, optional
        True-metric mode (what ``solve(..., directions="true")`` passes): the separator of
        method "dsearch" (``separate(selected) -> (rows, offsets)`` or None), used by the
        direction search when it runs (engine ``"directions"``, or ``"auto"`` when it
        takes over), which then adds the rows inside its search and returns a result over
        the grown table, starting from `incumbent` when given (the caller's set has a
        certified value; the LP root's has only its value on the table). The LP search
        solves the table as given; the true-metric loop adds its rows between rounds.

    Returns
    -------
    SelectionResult
        ``bound`` is the largest of the incumbent, the open nodes' bounds and the bounds
        of regions discarded within the gap tolerance: a proof that no k-set beats it.
    """

    branch_and_bound.__signature__.bind(problem, **options)  # an unknown or internal option: TypeError
    if not isinstance(problem, SelectionProblem):
        raise TypeError(f"`problem` must be a SelectionProblem, got {type(problem).__name__}")
    if options.get("incumbent") is not None:
        try:
            options["incumbent"] = problem.check_selection(options["incumbent"])
        except ValueError as exc:
            raise ValueError(f"`incumbent` is not a k-set of this problem: {exc}") from None
    opts = BnbOptions(**options)
    budget = Budget(opts.time_limit, opts.node_limit)  # the solve's limits, from here on
    engine = "lp" if opts.fix_lp_integral else opts.engine
    if engine == "directions":
        return _directions(problem, opts, budget, None, None)
    # Ctrl-C is a flag read at the search's check points (module .stopping) until the
    # result is made: a KeyboardInterrupt landing anywhere could leave a bound that a set beats
    search = None
    try:
        with CtrlC() as ctrl_c:
            budget.catcher = ctrl_c
            search = _Search(problem, opts, ctrl_c, after_root=auto_rule if engine == "auto" else None, budget=budget)
            status, ub = search.run()
            if status is None and ctrl_c.pressed:  # after the root's last check point
                status = Status.INTERRUPTED
            if status is not None:
                return _result(problem, opts, search, status, ub, engine)
        # engine "auto" chose the direction search, which catches KeyboardInterrupt itself
        budget.catcher = None
        return _directions(problem, opts, budget, search, ub)
    except KeyboardInterrupt:  # between the two searches: the root's result
        if search is None or not search.handed_over:
            raise
        return _root_interrupted(problem, search, ub)


#: engine "auto": the direction search takes over after the root when the root bound is
#: more than this relative gap above the incumbent. Measured on the suite (airplane, gun,
#: shark; k = 7, 11, 15, 23; 15 s and 45 s, `python -m benchmarks dsearch --root-gap`):
#: every k = 7 instance has a root gap of 0.26 or more, and there the direction search
#: proves (gun 13.9 s) what the LP search with hand-off cannot (gap 0.45 left). At k = 11
#: (root gaps 0.09-0.18) the direction search proved shark, brain and gun in 31-55 s at
#: 60 s (section "dsearch" of docs/benchmarks.md) where the LP search with hand-off had not
#: at 45 s, while airplane k = 11 (0.092) and every k >= 15 (0.124 and below: gun 15,
#: gun 23 0.105) did better with the LP search and its hand-off.
AUTO_ROOT_GAP = 0.13
#: ... and above this k the threshold grows in proportion to k (``auto_threshold``): the
#: direction search's tree grows with k, so it needs a weaker LP bound to pay off. At
#: k = 15 the direction search proved nothing in 60 s on the suite (gaps 0.051-0.13 left);
#: vase 15, root gap 0.135, left 0.12 with it against 0.087 with the LP search alone
#: (section "dsearch" of docs/benchmarks.md, 2026-12-21), and goes to the LP search under
#: the threshold 0.13 * 15 / 11 = 0.177. k <= 11 keeps 0.13.
AUTO_K = 11
#: ... and only with at least this many seconds of the time limit left: the direction search
#: first builds its tables (sorted rows, antipodal pairs: 0.6-1 s on a 2,000 x 3,000 table)
#: and, in a fresh process, loads its compiled code; a switch with 0.3 s left ran 0.7 s over
#: a 2 s limit. With less left the LP search goes on to the limit.
AUTO_MIN_SECONDS = 1.0


def auto_threshold(k):
    """The root relative gap above which engine "auto" runs the direction search at `k`:
    ``AUTO_ROOT_GAP * max(1, k / AUTO_K)``."""
    return AUTO_ROOT_GAP * max(1.0, k / AUTO_K)


def auto_rule(search, root_bound):
    """Engine "auto" after the root: True hands the problem to the direction search.

    The LP bound is weak when the relative gap between the root bound and the incumbent
    is large (small k); the direction search then proves what the LP search cannot. The
    gap must exceed :func:`auto_threshold` of the problem's k, and at least
    :data:`AUTO_MIN_SECONDS` of the time limit must be left.

    In true-metric mode (option ``separate``) the direction search takes over whenever the
    root has not closed the problem: it adds the separator's rows inside one search, while
    the LP search solves a fixed table, so every true-metric round restarts it. Measured
    (true metric, 60 s, 2026-12-21, load 4): airplane k = 11, 15, 27 (root gaps 0.06,
    0.021, 0.009) proven by the direction search in 10, 7 and 5 s, by the LP search in
    -, 32 and 12 s; where neither proves, the LP search leaves a somewhat smaller gap
    (gun 15: 0.17 against 0.21; shark 19: 0.058 against 0.076).
    """
    if search.incumbent is None:
        return False
    search.root_gap = relative_gap(search.inc_value, root_bound)
    if search.budget.left() < AUTO_MIN_SECONDS:
        search.root_gap_late = True
        return False
    return search.options.separate is not None or search.root_gap > auto_threshold(search.k)


def _auto_reason(search):
    """Why engine "auto" chose the direction search, for the messages."""
    if search.options.separate is not None:
        return f"relative gap {search.root_gap:.3g}; true-metric mode"
    return f"relative gap {search.root_gap:.3g} > {auto_threshold(search.k):.3g}"


def _directions(problem, opts, budget, search, lp_bound):
    """The direction search of method "dsearch" on the whole problem, as a "bnb" result.

    After the LP search's root (engine "auto"; `search` and its bound `lp_bound`), it
    starts from the root's incumbent with the time and nodes left of `budget`, and the bound is the
    smaller of the two proofs. With `separate` (true-metric mode) the direction search
    grows its table, and the result is over the grown table: the LP bound of the table
    given is a bound there too (more rows only lower margins).
    """
    from ..dsearch import DsearchOptions, search_and_table

    start = budget.start
    lp_nodes = 0 if search is None else search.nodes
    incumbent = opts.incumbent if search is None else search.incumbent
    if opts.separate is not None and opts.incumbent is not None:
        # true-metric mode: the caller's set has a certified value, the root's only its value on
        # this table (which over-estimates until the separator has cut it): the search starts
        # from the caller's, whose level is then never below what is known (a better set the
        # root found is found again by the search)
        incumbent = opts.incumbent
    if search is not None and opts.verbose:
        progress(_log, f"bnb: root bound {lp_bound:.6g}, incumbent {search.inc_value:.6g} ({_auto_reason(search)}): "
                       "the direction search takes over", verbose=True)
    try:
        rest = budget.rest(lp_nodes)  # what the LP search left, from now
        ds_options = DsearchOptions(time_limit=rest.time_limit, node_limit=rest.node_limit, rel_gap=opts.rel_gap,
                                    abs_gap=opts.abs_gap, verbose=opts.verbose, incumbent=incumbent,
                                    separate=opts.separate, workers=1 if opts.race is None else None,
                                    kicks=True)  # (the root's incumbent: the kicks look for better sets)
        res, table = search_and_table(problem, ds_options, rest)
    except KeyboardInterrupt:  # before the direction search had a result: the root's
        if search is None:
            raise
        return _root_interrupted(problem, search, lp_bound)
    if search is None:
        return make_result(table, res.selected, method="bnb", status=res.status, start_time=start, bound=res.bound,
                           message=f"engine 'directions' (the direction search of method dsearch): {res.message}",
                           nodes=res.nodes, history=res.history)
    # both bounds are proofs for this table: keep the smaller, never below the set found
    value = table.margin(res.selected)
    bound = max(min(res.bound, lp_bound), value)
    status = res.status
    if status is not Status.OPTIMAL and gap_closed(value, bound, opts.rel_gap, opts.abs_gap):
        status = Status.OPTIMAL
    shift = (time.perf_counter() - start) - res.wall_time  # the direction search's start, on this clock
    history = list(search.history) + [(t + shift, v, max(min(b, lp_bound), v)) for t, v, b in res.history]
    message = (f"engine 'auto' chose the direction search: root LP bound {lp_bound:.6g} over incumbent "
               f"{search.inc_value:.6g} ({_auto_reason(search)}) after {search.nodes} LP nodes; dsearch: {res.message}")
    return make_result(table, res.selected, method="bnb", status=status, start_time=start, bound=bound,
                       message=message, nodes=search.nodes + res.nodes, history=history)


def _root_interrupted(problem, search, lp_bound):
    """The result of engine "auto" stopped by Ctrl-C after the LP root: its incumbent and bound."""
    ub = max(lp_bound, search.inc_value)
    return make_result(problem, search.incumbent, method="bnb", status=Status.INTERRUPTED, start_time=search.start,
                       bound=ub, message="interrupted; engine 'auto' had chosen the direction search after the "
                       f"LP root (bound {lp_bound:.6g}, {search.nodes} LP nodes)", nodes=search.nodes,
                       history=list(search.history) + [(search.elapsed(), search.inc_value, ub)])


def _engine_note(search, engine):
    if engine != "auto":
        return ""
    gap = search.root_gap
    if gap is None:
        return "engine 'auto' made no choice (the search ended in its root); "
    if search.root_gap_late:
        return (f"engine 'auto' kept the LP search (root relative gap {gap:.3g}; less than {AUTO_MIN_SECONDS:g} s "
                "of the time limit left for the direction search); ")
    return f"engine 'auto' kept the LP search (root relative gap {gap:.3g} <= {auto_threshold(search.k):.3g}); "


def _result(problem, opts, search, status, ub, engine="lp"):
    """The SelectionResult of a finished search."""
    pool = search.rows
    detail = (
        _engine_note(search, engine)
        + f"{search.nodes} nodes, {pool.solves} LP solves ({pool.iterations} simplex iterations), "
        f"{pool.lp.n_rows} of {pool.family.n_total} rows in the LP ({pool.deleted} deleted), "
        f"{search.lp_reused} parent LPs reused, "
        f"{search.branching.strong_solves} strong-branching LPs, {search.sub_searches} nested sub-searches"
        + (f", {search.handoffs} nodes handed to the direction search ({search.handoff_proofs} proven, "
           f"{search.handoff_found} sets found, {search.handoff_budget_outs} out of budget, "
           f"{search.handoff_nodes} of its nodes in {search.handoff_time:.1f} s, threshold r <= {search.handoff} "
           "at the end; trials "
           f"{search.trials_note() or 'none'})" if search.handoff else "")
        + f"{search.race.note}"
    )
    if pool.failures:
        detail += f", {pool.failures} LP failures recovered"
    if opts.fix_lp_integral:
        return make_result(
            problem,
            search.incumbent,
            method="bnb",
            status=Status.HEURISTIC,
            start_time=search.start,
            bound=None,
            message="heuristic search fixing LP-integral components (fix_lp_integral=True; no proof); " + detail,
            nodes=search.nodes,
            history=[(t, v, np.inf) for t, v, _ in search.history],
        )
    if status is Status.OPTIMAL:
        if not gap_closed(search.inc_value, ub, opts.rel_gap, opts.abs_gap):
            raise RuntimeError(f"bnb: search closed with an unproven gap {relative_gap(search.inc_value, ub)!r}")  # pragma: no cover
    return make_result(
        problem,
        search.incumbent,
        method="bnb",
        status=status,
        start_time=search.start,
        bound=ub,
        message=f"{STOP_WORDS[status]}; {detail}",
        nodes=search.nodes + search.race.nodes,
        history=search.history,
    )


# the options are named once, in BnbOptions: the signature (read by `method_options`,
# `solve` and help()) is built from its public fields
branch_and_bound.__signature__ = inspect.Signature(
    [inspect.Parameter("problem", inspect.Parameter.POSITIONAL_OR_KEYWORD)]
    + [inspect.Parameter(f.name, inspect.Parameter.KEYWORD_ONLY, default=f.default) for f in public_fields()]
)
