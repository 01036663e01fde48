"""The node LP of the exact searches: one row-generated loop, its rounding, and the root bound.

A node is a state per candidate, ``FREE``, ``GOOD`` (forced in) or ``BAD`` (forced out);
``r = k - |GOOD|`` free candidates remain to be chosen. Its LP relaxation is solved over
the rows of a :class:`~.rows.RowPool` by row generation (:func:`solve_node`): solve, read
the Lagrangian bound of the row duals (:func:`~.bounds.lagrangian_bound`, valid at every
round whatever rows are in the LP), add the most violated rows of the family, solve again,
until no row is violated (the full relaxation) or the caller ends it. Method "bnb"
(``_Search.solve_node_lp``: every node, prunes against its incumbent, rounds every round)
and the node checks of method "dsearch" (``NodeLP.check``: prunes below its level) both run
this loop; "dsearch" also bounds the whole problem by :func:`root_bound` before a limit.

The state codes are those of the direction search's kernels (``FREE``, ``SELECTED``,
``EXCLUDED`` of :mod:`milpgrasp.solvers.dsearch.codes`), so a kernel's status array is a
node state as it stands.
"""

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from ...tolerances import TOL
from .lp import LPSolution
from .rows import RowPool

__all__ = ["FREE", "GOOD", "BAD", "NodeRound", "NodeLPRun", "lp_order", "lp_rounding", "solve_node", "root_bound"]

FREE, GOOD, BAD = 0, 1, 2

#: row-generation solves of one node at most (method "bnb"; far more than it ever takes)
MAX_SOLVES = 200


class NodeRound(NamedTuple):
    """One solve of a node's row generation.

    Attributes
    ----------
    sol : LPSolution
        The LP solution (``sol.z`` the LP point, ``sol.value`` its value over the rows in the LP).
    g : (n_candidates,) float
        ``lam^T A`` for the row duals ``lam``.
    lam_b : float
        ``lam . b``.
    bound : float
        The smallest Lagrangian bound of the node so far (and of the caller's `bound`): a proof.
    """

    sol: LPSolution
    g: np.ndarray
    lam_b: float
    bound: float


class NodeLPRun(NamedTuple):
    """The end of a node's row generation.

    Attributes
    ----------
    last : NodeRound or None
        The last successful solve (None when the first one failed twice).
    converged : bool
        No row of the family is violated at the last LP point: its value is the full relaxation's.
    ended : bool
        The caller's `on_round` ended it (a prune, a clock).
    """

    last: NodeRound | None
    converged: bool
    ended: bool


def lp_order(state, z, g, order):
    """The paper's order (largest ``z`` first, ties by ``g``), or the inherited `order`
    of a remainder, restricted to what is still free."""
    if order is not None:
        return order[state[order] == FREE]
    fidx = np.flatnonzero(state == FREE)
    if z is None:
        return fidx
    return fidx[np.lexsort((-g[fidx], -z[fidx]))]


def lp_rounding(state, z, g, k):
    """The LP point rounded to a k-set of the node (sorted indices): GOOD and, for the
    ``r = k - |GOOD|`` still to choose, the first free candidates of :func:`lp_order`."""
    good = np.flatnonzero(state == GOOD)
    r = k - good.size
    if r <= 0:
        return good
    return np.sort(np.concatenate([good, lp_order(state, z, g, None)[:r]]))


def solve_node(pool: RowPool, state, k: int, *, rows_per_round: int, max_solves: int = MAX_SOLVES,
               bound: float = np.inf, before_solve: Callable[[], None] | None = None,
               on_round: Callable[[NodeRound], bool] | None = None) -> NodeLPRun:
    """The row-generated LP of the node `state`: the one loop of both searches.

    Parameters
    ----------
    pool : RowPool
        The rows and the persistent LP (its basis is where the last solve left it).
    state : (n_candidates,) int8
        ``FREE``, ``GOOD`` or ``BAD`` per candidate.
    k : int
    rows_per_round : int
        Most violated rows added after a solve.
    max_solves : int, default MAX_SOLVES
        LP solves at most.
    bound : float, default inf
        A bound the node already has (the rounds' bounds are its minimum with it).
    before_solve : callable, optional
        Called before every solve (a check point that may raise).
    on_round : callable, optional
        ``on_round(NodeRound) -> bool`` after every solve; True ends the loop (the node is
        pruned, or the caller's clock ran out) before rows are added.

    Returns
    -------
    NodeLPRun
    """
    good = state == GOOD
    free = state == FREE
    r = k - int(good.sum())
    lower = good.astype(np.float64)
    upper = (state != BAD).astype(np.float64)
    last = None
    for solve in range(max_solves):
        if before_solve is not None:
            before_solve()
        out = pool.solve(lower, upper) if solve == 0 else pool.resolve()
        if out is None:
            break
        sol, g, lam_b = out
        bound = min(bound, pool.bound_of(g, lam_b, state, good, free, r))
        last = NodeRound(sol, g, lam_b, bound)
        if on_round is not None and on_round(last):
            return NodeLPRun(last, False, True)
        if pool.separate(sol.z, sol.value, rows_per_round) == 0:
            return NodeLPRun(last, True, False)
    return NodeLPRun(last, False, False)


def root_bound(support, offset, k, metric, *, stop: Callable[[], bool] | None = None, max_rows: int = 200,
               rows_per_round: int = 25, initial_rows: int = 20, dichotomies: int = 12) -> tuple[float, int]:
    """An LP bound of the whole problem: its relaxation, tightened by root dichotomies.

    A fresh pool of the table ``support`` (directions x candidates, with `offset`) starts
    from the `initial_rows` rows tightest at the uniform point and generates rows until
    none is violated; the Lagrangian bound of its duals bounds every k-set. Then, for each
    of the `dichotomies` candidates whose LP value is the most fractional, the LPs with it
    forced in and forced out (rows generated too): their k-sets partition the problem's,
    so the larger of the two bounds is a bound, and the smallest over the candidates is
    returned (what one strong-branching step of method "bnb" proves at its root, without
    a search). ``stop()`` is asked after every solve and ends the work with the bound so
    far; every bound on the way is a proof.

    Returns
    -------
    (bound, solves) : (float, int)
        ``inf`` when no LP solve succeeded.
    """
    pool = RowPool.of(support, offset, k, metric, max_rows)
    n = pool.family.n
    pool.add(np.unique(pool.tightest(np.full(n, k / n), initial_rows)))
    stopped = [False]

    def on_round(_):
        stopped[0] = stop is not None and bool(stop())
        return stopped[0]

    def bound_of(state, bound=np.inf):
        run = solve_node(pool, state, k, rows_per_round=rows_per_round, bound=bound, on_round=on_round)
        return bound if run.last is None else run.last.bound, run

    free = np.zeros(n, dtype=np.int8)
    best, run = bound_of(free)
    if run.last is None or stopped[0]:
        return float(best), pool.solves
    z = run.last.sol.z
    frac = np.flatnonzero((z > TOL.integrality) & (z < 1.0 - TOL.integrality))
    for i in frac[np.argsort(np.abs(z[frac] - 0.5), kind="stable")][:dichotomies]:
        state = free.copy()
        state[i] = GOOD
        b_in, _ = bound_of(state, best)
        if stopped[0]:
            break
        if b_in >= best:
            continue
        state[i] = BAD
        b_out, _ = bound_of(state, best)
        if stopped[0]:
            break
        best = min(best, max(b_in, b_out))
    return float(best), pool.solves
