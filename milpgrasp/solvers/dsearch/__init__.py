"""Method "dsearch": exact selection by a depth-first search that branches on directions.

The search proves levels
------------------------
With the incumbent's margin at ``v`` (first from SATURATE + swap polish) the search fixes
the level ``T`` just above it (the smallest step that :func:`~milpgrasp.result.gap_closed`
accepts, see :func:`.driver.level_above`) and decides whether some k-set has margin
``>= T``. If one is found it becomes the incumbent and ``T`` rises above it (the part
already searched stays proven, it was below a lower level); when the search is exhausted
no set reaches ``T``, so ``T`` is a proven bound within the gap of the incumbent.

A node is a set of selected and of excluded candidates, ``r`` contacts still to choose.
Q∞: direction ``j`` needs ``need_j = T + offset_j - sum of its selected entries`` from
the ``r`` contacts to come. A node dies when some row's ``r`` largest free entries
cannot meet its need (the directions that pruned recently are tried first), or when the
joint test of an antipodal pair fails (below). Otherwise it branches on the most
constrained direction: among the eight rows with the least slack, the one with the
fewest live children. Its children are that row's free candidates in decreasing value;
child ``p`` takes ``p`` and excludes those before it, so the children partition the
node's sets, and a child lives only if its entry plus the next ``r - 1`` free entries
meet the need (the later children's sets cannot do better). A node with one contact left
(``r = 1``) is decided on its complete sets instead: the recent killer rows, then each free
candidate's column on every row; its children are the candidates that complete a set
reaching the level (the per-row top-1 test reads one scattered entry of every row, most of
the search's time on tables of thousands of rows; the columns are contiguous).

Q1: direction ``j`` is met once a selected candidate has ``support[j, i] >= T +
offset_j``. A node dies when an unmet direction has no free such candidate, or when more
than ``r`` unmet directions have pairwise disjoint sets of them (each needs its own
contact); it branches on the unmet direction with the fewest, its children being those
candidates in decreasing value (a hitting-set search). When every direction is met, any
completion reaches the level.

Antipodal pairs (Q∞)
--------------------
For frictionless contacts ``support = max(0, y . w)``, so the rows of ``d`` and ``-d``
have disjoint positive supports: of the ``r`` contacts to come, the ``q`` that add to
row ``d`` add nothing to row ``-d``. The node lives only if for some ``q``,
``top_q(row d) >= need_d`` and ``top_{r-q}(row -d) >= need_{-d}`` (free entries). The
pairs are read off the table (:func:`.kernels.disjoint_partners`: each row's disjoint
partner covering the most candidates, kept when the choice is mutual), so the test is
valid for any table, with or without geometry. With friction there is no analogue:
a cone's support in ``y`` and ``-y`` are both positive for every contact that can push
or pull sideways (their sum is the set's width along ``y``), the supports are never
disjoint and no split of the contacts between the two rows exists; the only joint
statement left, that the sum of the two rows must meet the sum of the needs, is a
single-row test on an aggregated row and is weaker than the two tests it replaces, so
friction tables simply find no pairs.

Bounds
------
When the level is proven the bound is ``T``. On a stop (limits, Ctrl-C) it is the
largest of ``T`` (everything searched is below it), the upper bound of the part not yet
searched (at each level of the depth-first stack, the node with the children taken so
far excluded: selected entries plus the ``r`` largest free ones, minimised over
directions) and of the root's children not yet started; never more than the root's
bound. Kernel tests carry a slack above the rounding error of a sum of ``k`` entries
(:func:`.search.rounding_slack`), so rounding never prunes a set that reaches the level.

Compiled code
-------------
The per-node work is numba (``@njit(cache=True)``: a fresh install compiles once, some
tens of seconds, then loads the cache). The kernel runs in slices of about 0.05 s of nodes,
so the time limit, Ctrl-C and the messages of the second process are checked between
slices. A fresh process pays numba's start before its first node (1-2 s to import numba
and load the cached kernels, more on a loaded machine; the time limit counts it): it runs
in a background thread (:mod:`.loader`) while SATURATE seeds the incumbent, and a Ctrl-C
or the time limit while it runs returns the seed with the root bound at once. The tests run the
same kernel source interpreted (``NUMBA_DISABLE_JIT=1`` in a
subprocess) as the reference path and compare it with the compiled one, node for node.

Modules: :mod:`.kernels` (numba), :mod:`.codes` (their constants), :mod:`.loader` (their
load in the background), :mod:`.search` (tables, the resumable search of one
sub-problem, :func:`prove_level` for a hybrid), :mod:`.driver` (levels, limits),
:mod:`.parallel` (the two processes), :mod:`.worker` (the second process), :mod:`.kicks`
(better incumbents beside the search), :mod:`.options`
(:class:`DsearchOptions`, every option named and checked once).
"""

import inspect

import numpy as np

from ..._validation import check_bool, check_int, check_real
from ...problem import SelectionProblem
from ...report import make_result
from ...result import Status, gap_closed, relative_gap
from .._budget import STOP_WORDS, Budget
from .._memory import memory_safe
from .._scale import scale_free
from .driver import Driver, level_above
from .options import DsearchOptions, public_fields
from .search import LevelOutcome, LevelSearch, Tables, node_upper_bound
from .search import prove_level as _prove_level

__all__ = ["DsearchOptions", "LevelOutcome", "LevelSearch", "Tables", "direction_search", "level_above", "node_upper_bound",
           "prove_level", "search_and_table", "search_frontier", "search_table_and_depth"]


def _check_problem(problem):
    if not isinstance(problem, SelectionProblem):
        raise TypeError(f"`problem` must be a SelectionProblem, got {type(problem).__name__}")


def _check_limits(time_limit, node_limit):
    if time_limit is not None:
        time_limit = check_real(time_limit, "time_limit", low=0.0, low_open=True)
    if node_limit is not None:
        node_limit = check_int(node_limit, "node_limit", low=1)
    return time_limit, node_limit


def _index_array(values, name, n):
    if values is None:
        return np.zeros(0, dtype=np.int64)
    arr = np.asarray(values)
    if arr.ndim != 1 or (arr.size and not np.issubdtype(arr.dtype, np.integer)):
        raise ValueError(f"`{name}` must be a 1-D sequence of candidate indices, got {values!r}")
    arr = arr.astype(np.int64)
    if arr.size and (arr.min() < 0 or arr.max() >= n):
        raise ValueError(f"`{name}` indices must lie in [0, {n - 1}], got {arr.tolist()}")
    if np.unique(arr).size != arr.size:
        raise ValueError(f"`{name}` indices must be distinct, got {arr.tolist()}")
    return arr


def _check_prove_level(problem, level, include, exclude, node_limit, time_limit, pairs):
    _check_problem(problem)
    level = check_real(level, "level")
    n = problem.n_candidates
    include = _index_array(include, "include", n)
    exclude = _index_array(exclude, "exclude", n)
    if np.intersect1d(include, exclude).size:
        raise ValueError(f"`include` and `exclude` share candidates {np.intersect1d(include, exclude).tolist()}")
    if include.size > problem.k:
        raise ValueError(f"`include` holds {include.size} candidates, more than k={problem.k}")
    time_limit, node_limit = _check_limits(time_limit, node_limit)
    return level, include, exclude, node_limit, time_limit, check_bool(pairs, "pairs")


def prove_level(problem, level, *, include=None, exclude=None, node_limit=None, time_limit=None, pairs=True):
    """Decide whether a set of a sub-problem reaches `level` (the hybrid's entry point).

    The direction search of the k-sets that contain every candidate of `include` and
    none of `exclude` (a branch-and-bound node's GOOD and BAD sets), at a fixed level,
    within a node budget. Stops at the first set found.

    Parameters
    ----------
    problem : SelectionProblem
    level : float
        The margin to reach (a caller proving its incumbent optimal passes
        ``level_above(incumbent, rel_gap, abs_gap)``).
    include : (n_in,) int, optional
        Candidates forced into every set (at most ``k``).
    exclude : (n_out,) int, optional
        Candidates no set contains.
    node_limit : int, optional
        Node evaluations at most.
    time_limit : float, optional
        Seconds at most (checked every 2,000 nodes).
    pairs : bool, default True
        Use the joint test of antipodal rows (Q∞).

    Returns
    -------
    LevelOutcome
        ``proven`` (no set of the sub-problem reaches `level`), ``selected`` (a set that
        does, or None), ``bound`` (an upper bound on every margin in the sub-problem:
        `level` when proven) and ``nodes``.

    Examples
    --------
    >>> import numpy as np
    >>> from milpgrasp import SelectionProblem
    >>> p = SelectionProblem.from_table(np.array([[1.0, 0.0, 0.5], [0.0, 1.0, 0.5]]), 2)
    >>> prove_level(p, 1.0).selected
    array([0, 1])
    >>> prove_level(p, 1.0, exclude=[0]).proven
    True
    """
    level, include, exclude, node_limit, time_limit, pairs = _check_prove_level(
        problem, level, include, exclude, node_limit, time_limit, pairs)
    return _prove_level(problem, level, include=include, exclude=exclude, node_limit=node_limit,
                        time_limit=time_limit, pairs=pairs)


@memory_safe("dsearch")  # outermost: a MemoryError while rescaling is a result too
@scale_free
def direction_search(problem, **options):
    """Exact selection by a depth-first search that branches on directions (method "dsearch").

    See the module docstring for the search. Both metrics, any offsets.

    Parameters
    ----------
    problem : SelectionProblem
    time_limit : float, optional
        Seconds; on expiry the status is TIME_LIMIT with a proven bound (held to within
        about 0.1 s).
    node_limit : int, optional
        Node evaluations (both processes together); status NODE_LIMIT past it.
    rel_gap : float, default 1e-4
        Prove the incumbent within this relative gap (:func:`~milpgrasp.result.gap_closed`).
    abs_gap : float, default 0.0
        ... or within this absolute gap.
    verbose : bool, default False
        One progress line a second.
    workers : {1, 2}, optional
        Processes: 2 (default when there are two cores, POSIX) hands the root's children
        out one at a time to this process and to a second interpreter started after
        `spawn_delay`, sharing incumbents (an idle side takes the untried siblings of the
        other's current search); 1 searches here alone. With `separate` the callable
        stays in this process: the second one sends every set it finds here to be
        certified and receives the rows added (:class:`.parallel.WorkerProcess`).
    incumbent : (k,) int, optional
        A starting set instead of SATURATE + swap polish.
    separate : callable, optional
        True-metric mode: ``separate(selected) -> (rows, offsets)`` with shapes
        ``(n_new, n_candidates)`` and ``(n_new,)`` -- directions on which `selected` is
        lower than on the table -- or None when its table value is its true value. Called
        on the first incumbent and on every set the search accepts; the rows are appended
        to the table (the search continues: more rows only lower margins, so what was
        proven stays proven) and a set that falls below its level is rejected. The
        result is then over the grown table (its margin is the true value of the set).
    pairs : bool, default True
        The joint test of antipodal rows (Q∞; rows with disjoint supports).
    spawn_delay : float, default 0.5
        Seconds before the second process starts (quick solves never start one).
    node_lp : bool or int, default True
        LP relaxations at the top levels of the tree (:mod:`.nodelp`): a node with at
        least ``lp_r`` contacts left to choose is pruned when its LP bound is below the
        level, and its LP point, rounded, is offered as an incumbent. True tunes ``lp_r``
        as the search runs; an int in ``[1, k]`` fixes it; False solves no LP below the
        root.
    surrogate_rows : int, default 16
        Lagrangian rows of the latest node LPs kept in slots of the table (:mod:`.surrogate`).
    kicks : bool, optional
        Look for better incumbents beside the search (:mod:`.kicks`: 2-swap polishes and
        random kicks on the table, ``"qinf"`` without conflicts or `separate`, at most
        :data:`.kicks.KICK_SHARE` of the time). Default: when the search seeds itself (no
        `incumbent`).

    Returns
    -------
    SelectionResult
        ``bound`` is the proven level, or on a stop the bound of the part not searched.
    """
    direction_search.__signature__.bind(problem, **options)  # an unknown option: TypeError
    _check_problem(problem)
    return search_and_table(problem, DsearchOptions(**options))[0]


def search_and_table(problem, options, budget=None):
    """:func:`direction_search` with its `options` (a :class:`DsearchOptions`) and the table
    its result is about.

    The table is `problem` itself, or with `separate` the problem with every row the
    separator added (the result's margins and bound are over it). Method "bnb" hands its
    problem over through this, so that its result is about the same table, with what is
    left of its `budget` (:class:`~.._budget.Budget`; default: the options' limits from now).
    """
    result, table, _ = search_table_and_depth(problem, options, budget)
    return result, table


def search_table_and_depth(problem, options, budget=None):
    """:func:`search_and_table`, and the node-LP depth the search ended with (``lp_r``, None when
    it checked no node LP): what a cluster's later tasks take as their fixed ``node_lp``."""
    result, table, driver = _search(problem, options, budget)
    return result, table, _lp_depth(driver)


def search_frontier(problem, options, *, settle_nodes=None):
    """:func:`search_table_and_depth` on `problem` itself, and the open frontier of a stopped
    search (what a cluster task hands back instead of its whole subtree).

    Returns
    -------
    result : SelectionResult
    lp_r : int or None
        The node-LP depth the search ended with.
    frontier : (explored, nodes, settled) or None
        None when the search proved its level, or stopped before it searched, or ran in
        two processes. Else every k-set of `problem` lies either in the part searched,
        where no margin exceeds ``explored`` (the level reached, at most the result's
        bound), or in exactly one of the ``nodes``: ``(include, exclude, bound)``
        (:func:`.frontier.frontier`, each bound capped by the result's), after a short
        search of each at the same level (:func:`.frontier.settle`, `settle_nodes`
        evaluations each, default :data:`.frontier.SETTLE_NODES`: ``settled`` node
        evaluations, beyond the result's ``nodes``).
    """
    from .frontier import SETTLE_NODES, frontier, settle

    result, _, driver = _search(problem, options, None)
    search = driver.stopped_search
    if search is None or driver.rows_added or result.status is Status.OPTIMAL or search.exhausted:
        return result, _lp_depth(driver), None
    cap = float(result.bound)
    level = float(driver.level)
    explored = min(max(level, float(driver.inc_value)), cap)
    nodes, settled = settle(search.tables, frontier(search), level,
                            budget=SETTLE_NODES if settle_nodes is None else settle_nodes)
    return result, _lp_depth(driver), (explored, [(inc, exc, min(float(b), cap)) for inc, exc, b in nodes], settled)


def _lp_depth(driver):
    lp = driver.nodelp
    return lp.lp_r if lp is not None and lp.checks else None


def _search(problem, options, budget):
    """The search: ``(result, the table it is about, the Driver)``."""
    _check_problem(problem)
    options = options.for_problem(problem)
    if budget is None:
        budget = Budget(options.time_limit, options.node_limit)
    start = budget.start
    driver = Driver(problem, options, budget)
    status, bound = driver.run()
    result_problem = problem
    if driver.rows_added:
        rows, offset = driver.tables.table_rows()
        result_problem = SelectionProblem(rows, problem.k, metric=problem.metric, offset=offset,
                                          geometry=problem.geometry)
    if status is Status.OPTIMAL and not gap_closed(driver.inc_value, bound, options.rel_gap, options.abs_gap):
        raise RuntimeError(f"dsearch: closed with an unproven gap {relative_gap(driver.inc_value, bound)!r}")  # pragma: no cover
    if driver.tables is None:
        pairs_note = f"stopped {driver.phase}"
    elif driver.tables.use_pairs:
        pairs_note = (f"{int((driver.tables.partner >= 0).sum()) // 2} antipodal row pairs "
                      f"({driver.pair_cuts} nodes cut by them alone)")
    else:
        pairs_note = "no row pairs"
    rows_note = f", {driver.rows_added} rows added by `separate`" if options.separate is not None else ""
    lp = driver.nodelp
    if lp is not None and lp.checks:
        rows_note += (f", {lp.checks} node LPs ({lp.cuts} pruned, {lp.slot_cuts} of them by Lagrangian rows; "
                      f"{lp.seconds:.1f} s; "
                      f"checked from {lp.lp_r} contacts left)")
    result = make_result(
        result_problem,
        driver.incumbent,
        method="dsearch",
        status=status,
        start_time=start,
        bound=bound,
        message=f"{STOP_WORDS[status]}; {driver.nodes()} nodes, level {driver.level:.9g}, {pairs_note}{rows_note}"
                f"{driver.note}{'' if driver.kicker is None else driver.kicker.note()}",
        nodes=driver.nodes(),
        history=driver.history,
    )
    return result, result_problem, driver


# the options are named once, in DsearchOptions: the signature (read by `method_options`,
# `solve` and help()) is built from its fields
direction_search.__signature__ = inspect.Signature(
    [inspect.Parameter("problem", inspect.Parameter.POSITIONAL_OR_KEYWORD)]
    + [inspect.Parameter(f.name, inspect.Parameter.KEYWORD_ONLY, default=f.default) for f in public_fields()]
)
