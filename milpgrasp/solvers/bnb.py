"""Method "bnb": exact contact selection by branch-and-bound (the paper's Algorithm 3, corrected).

The search
----------
A node is a pair (GOOD, BAD) of candidates forced in and out; the others are free and
``r = k - |GOOD|`` of them remain to be chosen. A node is bounded by the LP relaxation of
the max-min model (one persistent highspy LP per solve, :mod:`._highs_lp`) and branched
as in Algorithm 3: with the free candidates in an order MAYBE, child ``i`` adds
``MAYBE_i`` to GOOD and ``MAYBE_1 .. MAYBE_{i-1}`` to BAD, so the children partition the
node's k-sets (for any order). The paper orders MAYBE by the node's LP solution, largest
``z`` first (``branching="lp"``); the default ``branching="strong"`` puts first the
fractional candidates ranked by reliability branching (the LP bounds of forcing each in
and out, solved until a candidate has two samples each way and estimated from
pseudocosts afterwards, unless strong branching keeps fixing candidates; a solved side
within the tolerance fixes the candidate) and then the rest in the paper's order;
``branching="row"`` orders MAYBE by one tight row's coefficients.

The children are created lazily: the first surviving child, plus one *remainder* node
standing for all later children ``(GOOD, BAD + MAYBE_1..MAYBE_i)`` with the inherited
order, which the LP bounds as a whole before any of those children exists. Nodes are
searched best-bound first with depth-first dives into the first surviving child (its LP
warm-starts from the current basis, and is skipped outright when the child forces in a
candidate the parent's LP already had at 1); a node taken from the queue warm-starts
from its parent's stored basis.

Bounds
------
Every bound the search trusts is a *Lagrangian bound* (see :func:`lagrangian_bound`):
for rows ``t <= a_r . z - b_r`` and any ``lam >= 0`` with ``sum lam = 1``,

    max over the node's k-sets S of  min_r (a_r(S) - b_r)
        <=  sum_{i in GOOD} g_i + (sum of the r largest g_i over the free candidates) - lam . b,

with ``g = lam^T A``. The node's LP duals give the lam that makes this equal to the LP
bound; the same lam bounds every child *before its LP is solved* and drives the variable
fixing (``forced_bounds``). Because the bound is recomputed from lam and the table, an
inexact LP or an incomplete set of generated rows can weaken it but never make it invalid.

Rows are generated: the LP starts from a few directions, and after every solve the LP
point is checked against EVERY direction; the most violated ones are added until none is
violated (only then does the LP value equal the full relaxation; the Lagrangian bound is
valid at every stage). Past ``max_rows`` rows, the rows whose duals have stayed zero
longest are deleted again (only rows with basic slacks, so the basis stays optimal): a
HiGHS re-solve is several times cheaper at 100 dense rows than at 500, even when nothing
changed (``docs/benchmarks.md``, section "bnb_options").

For Q1 the same machinery runs on *virtual rows* ``(j, nu)``: for any ``nu``,
``max_{i in S} H[j, i] <= nu + sum_{i in S} (H[j, i] - nu)^+``, with equality at
``nu = max_{i in S} H[j, i]``, so Q1 is exactly the Q∞ problem over the rows
``a_i = (H[j, i] - H[j, l])^+, b = h_c[j] - H[j, l]`` (one per direction ``j`` and
breakpoint ``l``), whose LP relaxation is the LP relaxation of the assignment model.

Two searches
------------
No ordering of MAYBE wins everywhere, so a solve still running after ``race_delay``
starts a second search with the other ordering in a subprocess (``race="auto"``, module
:mod:`._race`); the two exchange incumbents and proven bounds, the first proof ends both,
and the smaller of the two bounds is reported.

Fixing (errata 8)
-----------------
Exact mode never fixes a candidate because the LP left it at 0 or 1. A free candidate is
fixed out (in) only when the Lagrangian bound of the region that forces it in (out) is
within the gap tolerance of the incumbent; that region's bound is recorded so that the
reported global bound stays a proof. The paper's published fixing of LP-integral
components is available as the heuristic option ``fix_lp_integral=True``, whose result
has status HEURISTIC and no bound.

Incumbents
----------
Errata 3: the greatest lower bound is kept (``if Q_lower > Q_glb``). Incumbents come from
SATURATE + swap polish on the sub-problem that fixes the LP's integral components (a
heuristic seed, as in Algorithm 3, which is safe), run at the root and then within a time
share, and from rounding every LP solution (GOOD plus the top-r free ``z``); a rounding
within 10% of the incumbent is also swap-polished (each distinct set once, within the
same time share).
"""

import heapq
import time

import numpy as np

from . import _race
from .._validation import check_bool, check_choice, check_int, check_real
from ..problem import SelectionProblem
from ..result import Status, gap_closed, make_result, relative_gap

__all__ = ["branch_and_bound", "lagrangian_bound", "child_bounds", "forced_bounds"]

FREE, GOOD, BAD = 0, 1, 2


# ---------------------------------------------------------------------------------------
# Lagrangian bounds
# ---------------------------------------------------------------------------------------
def _top_sum(values, r):
    if r <= 0:
        return 0.0
    if r >= values.size:
        return float(values.sum())
    return float(np.partition(values, values.size - r)[values.size - r :].sum())


def lagrangian_bound(g, lam_b, good, free, r):
    """The Lagrangian bound of a node from row weights ``lam``.

    Parameters
    ----------
    g : (n_candidates,) float
        ``lam^T A``, the weighted column sums of the rows ``t <= A z - b``.
    lam_b : float
        ``lam . b``.
    good : (n_candidates,) bool
        Candidates forced in.
    free : (n_candidates,) bool
        Candidates neither forced in nor out.
    r : int
        Number of free candidates still to choose, ``k - |GOOD|``.

    Returns
    -------
    float
        An upper bound on ``min_r (A z - b)_r`` over every 0/1 ``z`` with ``z = 1`` on
        GOOD, ``z = 0`` off GOOD and free, and ``r`` ones among the free candidates.

    Notes
    -----
    Proof. For such a ``z`` and any ``lam >= 0`` with ``sum lam = 1``, a minimum is at
    most a weighted mean: ``min_r (A z - b)_r <= lam^T (A z - b) = g . z - lam . b``,
    and ``g . z = sum_{GOOD} g_i + sum_{chosen free} g_i`` is at most the GOOD part plus
    the ``r`` largest free ``g_i``. By LP duality the smallest such bound over ``lam`` is
    the LP relaxation (the cardinality polytope is integral), attained at the LP's row
    duals; the bound holds for every ``lam``, in particular for the parent's duals at a
    child, and for duals of a restricted row set (zero weight on the others).
    """
    if r < 0 or r > int(free.sum()):
        return -np.inf
    return float(g[good].sum()) + _top_sum(g[free], r) - lam_b


def child_bounds(g, lam_b, good_sum, maybe, r):
    """Lagrangian bounds of Algorithm 3's children, before any of their LPs is solved.

    Parameters
    ----------
    g : (n_candidates,) float
        ``lam^T A`` for the parent's row duals ``lam``.
    lam_b : float
        ``lam . b``.
    good_sum : float
        ``sum_{i in GOOD} g_i``.
    maybe : (m,) int
        The parent's free candidates in branching order; child ``i`` forces
        ``maybe[i]`` in and ``maybe[:i]`` out.
    r : int
        Candidates still to choose at the parent (``>= 1``).

    Returns
    -------
    (m,) float
        ``good_sum + g[maybe[i]] + top_{r-1}(g[maybe[i+1:]]) - lam_b`` for every child
        (the bound of :func:`lagrangian_bound` at the child), ``-inf`` for children with
        fewer than ``r - 1`` free candidates left (they hold no k-set).
    """
    gm = g[maybe]
    m = gm.size
    out = np.full(m, -np.inf)
    need = r - 1
    heap = []
    total = 0.0
    # walk from the end: `total` is the sum of the `need` largest of gm[i+1:]
    for i in range(m - 1, -1, -1):
        if len(heap) >= need:
            out[i] = gm[i] + total
        v = gm[i]
        if need > 0:
            if len(heap) < need:
                heapq.heappush(heap, v)
                total += v
            elif v > heap[0]:
                total += v - heapq.heapreplace(heap, v)
    return out + (good_sum - lam_b)


def forced_bounds(g, lam_b, good, free, r):
    """Lagrangian bounds of forcing each free candidate in, and out.

    Returns
    -------
    bound_in, bound_out : (n_candidates,) float
        For free ``i``: the bound of the node with ``i`` added to GOOD, and with ``i``
        added to BAD (``-inf`` when that region holds no k-set); ``nan`` elsewhere.
        A region whose bound is below the incumbent holds no better set, so the
        candidate can be fixed the other way (reduced-cost fixing in Lagrangian form).
    """
    n = g.size
    bound_in = np.full(n, np.nan)
    bound_out = np.full(n, np.nan)
    idx = np.flatnonzero(free)
    m = idx.size
    if m == 0:
        return bound_in, bound_out
    gf = g[idx]
    order = np.argsort(-gf, kind="stable")
    gs = gf[order]
    base = float(g[good].sum()) - lam_b
    top_r = float(gs[:r].sum()) if r > 0 else 0.0
    rank = np.empty(m, dtype=np.int64)
    rank[order] = np.arange(m)
    in_top = rank < r
    # forced in: i plus the r-1 best of the others
    if r >= 1:
        b_in = np.where(in_top, base + top_r, base + top_r - gs[r - 1] + gf)
    else:
        b_in = np.full(m, -np.inf)
    # forced out: the r best of the others
    if m > r:
        b_out = np.where(in_top, base + top_r - gf + gs[r] if r < m else -np.inf, base + top_r)
    else:
        b_out = np.full(m, -np.inf)
    bound_in[idx] = b_in
    bound_out[idx] = b_out
    return bound_in, bound_out


# ---------------------------------------------------------------------------------------
# Rows: the directions (Q∞) or the virtual (direction, breakpoint) rows (Q1)
# ---------------------------------------------------------------------------------------
def _most_violated(values, level, tol, limit):
    """The smallest row value and the indices of the (at most `limit`) most violated rows below ``level - tol``."""
    minv = float(values.min())
    if minv >= level - tol:
        return minv, np.zeros(0, dtype=np.int64)
    viol = np.flatnonzero(values < level - tol)
    if viol.size > limit:
        viol = viol[np.argpartition(values[viol], limit)[:limit]]
    return minv, viol


class _Rows:
    """What both row families share: the values of every row at ``z``, kept for the last
    ``z`` seen (row generation and ``branching="row"`` read the same LP point; LP points
    are fresh arrays, never changed in place)."""

    _last = (None, None)

    def values(self, z):
        last_z, last_values = self._last
        if z is not last_z:
            last_values = self._values(z)
            self._last = (z, last_values)
        return last_values


class _QinfRows(_Rows):
    """Rows ``t <= H[j] . z - h_c[j]``, one per direction."""

    def __init__(self, problem):
        self.support = np.ascontiguousarray(problem.support)
        self.offset = problem.offset
        self.n_total = self.support.shape[0]

    def _values(self, z):
        return self.support @ z - self.offset

    def most_violated(self, z, level, tol, limit):
        return _most_violated(self.values(z), level, tol, limit)

    def rows(self, ids):
        return self.support[ids], self.offset[ids]


class _Q1Rows(_Rows):
    """Virtual rows ``t <= sum_i (H[j,i] - nu)^+ z_i - (h_c[j] - nu)``, ``nu = H[j, l]``."""

    def __init__(self, problem):
        h = np.ascontiguousarray(problem.support)
        self.support = h
        self.offset = problem.offset
        self.n_dir, self.n = h.shape
        self.order = np.argsort(-h, axis=1, kind="stable")
        self.sorted = np.take_along_axis(h, self.order, axis=1)
        self.n_total = self.n_dir * self.n

    def _values(self, z):
        """Values of every virtual row, shape ``(n_directions * n_candidates,)``."""
        zs = z[self.order]
        zh = zs * self.sorted
        cz = np.cumsum(zs, axis=1) - zs
        czh = np.cumsum(zh, axis=1) - zh
        nu = self.sorted
        return (nu + czh - nu * cz - self.offset[:, None]).ravel()

    def most_violated(self, z, level, tol, limit):
        v = self.values(z).reshape(self.n_dir, self.n)
        per_dir = v.argmin(axis=1)  # the most violated breakpoint of each direction
        vmin = v[np.arange(self.n_dir), per_dir]
        minv, viol = _most_violated(vmin, level, tol, limit)
        return minv, viol * self.n + per_dir[viol]

    def rows(self, ids):
        j, l = np.divmod(np.asarray(ids, dtype=np.int64), self.n)
        nu = self.sorted[j, l]
        a = np.maximum(self.support[j] - nu[:, None], 0.0)
        return a, self.offset[j] - nu


# ---------------------------------------------------------------------------------------
# Incumbent heuristics
# ---------------------------------------------------------------------------------------
def _margin_of(support_t, offset, metric, sel):
    cols = support_t[sel]
    agg = cols.sum(axis=0) if metric == "qinf" else cols.max(axis=0)
    return float((agg - offset).min())


def _saturate_heuristic(problem, include, exclude):
    """SATURATE + polish on a sub-problem (the shared :func:`saturate_indices`)."""
    from .saturate import saturate_indices

    sel = saturate_indices(problem, include=include, exclude=exclude, n_iter=10, polish=True)
    return np.sort(np.asarray(sel, dtype=np.int64))


def _polish(problem, sel):
    """Swap local search from `sel` over all candidates (the shared :func:`polish_indices`)."""
    from .polish import polish_indices

    out, _ = polish_indices(problem, sel)
    return np.sort(np.asarray(out, dtype=np.int64))


# ---------------------------------------------------------------------------------------
# The search
# ---------------------------------------------------------------------------------------
class _Search:
    def __init__(self, problem, *, rel_gap, abs_gap, time_limit, node_limit, verbose, fix_lp_integral,
                 heuristic_share, rows_per_round, initial_rows, dive, warm_start_bases, heuristics=True,
                 lazy_children=True, branching="strong", strong_candidates=12, reliability=None,
                 nested=False, max_rows=None, strong_fix_rate=None, race=None, race_delay=0.25):
        from ._highs_lp import CardinalityLP

        self.problem = problem
        self.k = problem.k
        self.n = problem.n_candidates
        self.metric = problem.metric
        self.support_t = np.ascontiguousarray(problem.support.T)
        self.offset = problem.offset
        self.rel_gap = rel_gap
        self.abs_gap = abs_gap
        self.time_limit = time_limit
        self.node_limit = node_limit
        self.verbose = verbose
        self.fix_lp_integral = fix_lp_integral
        self.heuristic_share = heuristic_share
        self.heuristics = heuristics
        self.lazy_children = lazy_children
        self.nested = nested
        self.sub_searches = 0
        self.branch_order = branching
        self.strong_candidates = strong_candidates
        self.strong_solves = 0
        self.reliability = np.inf if reliability is None else reliability
        self.lookahead = 4
        self.solved_first = True
        self.sub_budget = 2.0
        self.pseudocosts = np.zeros((4, self.n))  # sum/count of "in" and "out" bound drops per unit
        self.rows_per_round = rows_per_round
        self.initial_rows = initial_rows
        self.dive = dive
        self.warm_start_bases = warm_start_bases
        self.rows = _QinfRows(problem) if self.metric == "qinf" else _Q1Rows(problem)
        self.lp = CardinalityLP(self.n, self.k)
        self.active = np.zeros(self.rows.n_total, dtype=bool)
        self.a = np.zeros((0, self.n))
        self.b = np.zeros(0)
        self.row_ids = np.zeros(0, dtype=np.int64)  # the row behind each LP row
        self.row_used = np.zeros(0, dtype=np.int64)  # LP solve that last gave it a positive dual
        self.max_rows = max_rows
        self.rows_deleted = 0
        self.incumbent = None
        self.inc_value = -np.inf
        self.pruned_max = -np.inf  # largest bound of a region discarded within the gap tolerance
        self.heap = []
        self.seq = 0
        self.nodes = 0
        self.lp_solves = 0
        self.lp_iterations = 0
        self.heuristic_time = 0.0
        self.history = []
        self.start = time.perf_counter()
        self.last_print = self.start
        self.lp_failures = 0
        self.lp_reused = 0
        self.strong_lps = {}
        self.gstate = np.zeros(self.n, dtype=np.int8)  # global fixings (valid for every node)
        self.pool = []  # (g, lam_b) of root LPs: their Lagrangian bounds hold at every node
        self.in_global_fix = False
        self.closed = False
        self.current_bound = None  # bound of the node being processed (not in the heap)
        self.root_rounds = 30
        self.row_candidates = 32
        self.strong_tried = self.strong_fixed = 0  # strong-branched candidates, and those fixed
        self.strong_fix_rate = strong_fix_rate
        self.polish_window = 0.1  # polish LP roundings within 10% of the incumbent
        self.polished = set()
        self.pool_size = 8
        # the raced search (module ``_race``): `link` is the channel, `peer` its process
        self.race = race
        self.race_delay = race_delay
        self.options = None  # _Search keyword arguments, for the raced search
        self.link = None
        self.peer = None
        self.peer_bound = np.inf
        self.peer_nodes = 0
        self.peer_result = None
        self.race_note = ""
        self.stop_requested = False
        self.last_share = -np.inf

    # -- bookkeeping ----------------------------------------------------------------------
    def elapsed(self):
        return time.perf_counter() - self.start

    def tolerance(self, bound):
        inc = self.inc_value
        scale = max(abs(bound), abs(inc))
        return max(self.abs_gap, self.rel_gap * scale, 1e-10 * max(1.0, scale))

    def prunable(self, bound):
        """True when a region with this bound cannot beat the incumbent by the gap tolerance."""
        if self.incumbent is None:
            return bound == -np.inf
        if bound <= self.inc_value:
            return True
        if bound - self.inc_value <= self.tolerance(bound):
            self.pruned_max = max(self.pruned_max, bound)
            return True
        return False

    def prunable_many(self, bounds):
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

    def offer(self, sel, value=None, shared=False):
        """Errata 3: keep the GREATEST lower bound (``if Q_lower > Q_glb``).

        A new incumbent goes to the raced search, unless it came from there (`shared`).
        """
        sel = np.sort(np.asarray(sel, dtype=np.int64))
        if value is None:
            value = _margin_of(self.support_t, self.offset, self.metric, sel)
        if value > self.inc_value:
            self.inc_value = value
            self.incumbent = sel
            self.history.append((self.elapsed(), value, self.global_bound()))
            if self.link is not None and not shared:
                self.link.send(("inc", sel))
            self.global_fix()
            return True
        return False

    # -- the raced search (module ``_race``) ----------------------------------------------
    def receive(self, msgs):
        """Take in the other search's messages: incumbents (re-evaluated from the table,
        never trusted), proven bounds, its result, a request to stop."""
        for msg in msgs:
            kind = msg[0]
            if kind == "inc":
                self.offer(msg[1], shared=True)
            elif kind in ("bound", "result"):
                bound, nodes = (msg[1], msg[2]) if kind == "bound" else (msg[2], msg[4])
                self.peer_bound = min(self.peer_bound, float(bound))
                self.peer_nodes = int(nodes)
                if kind == "result":
                    self.peer_result = msg
                    if msg[3] is not None:
                        self.offer(msg[3], shared=True)
            elif kind == "stop":
                self.stop_requested = True

    def sync(self):
        """Start the raced search when due; exchange messages with it."""
        if self.race is not None and self.elapsed() >= self.race_delay:
            self.start_peer()
        if self.link is None:
            return
        self.receive(self.link.poll())
        if not self.link.alive and self.peer is None:
            self.stop_requested = True  # the raced search lost its main search: stop, never orphan
        now = self.elapsed()
        if now - self.last_share >= _race.SHARE_EVERY:
            self.last_share = now
            self.link.send(("bound", self.own_bound(), self.nodes))

    def start_peer(self):
        options = dict(self.options, branching=self.race, verbose=False)
        self.race = None  # once
        if self.time_limit is not None:
            options["time_limit"] = self.time_limit - self.elapsed()
            if options["time_limit"] <= 0:
                return
        try:
            self.peer = _race.Peer(self.problem, options, self.incumbent)
        except (OSError, ValueError) as exc:
            self.race_note = f"; the raced search could not start ({exc})"
            return
        self.link = self.peer
        self.race_note = f"; raced a branching={options['branching']!r} search from {self.elapsed():.2f} s"

    def finish_peer(self, proven):
        """Stop the raced search and take in its last incumbent and bound.

        After a proof only its node count is missing, so it is not waited for long; after
        a limit its final bound may be the better one (it stops within a node or two).
        """
        if self.peer is None:
            return
        self.peer.finish(self.receive, lambda: self.peer_result is not None, timeout=0.1 if proven else 5.0)
        self.link = None
        result = self.peer_result
        if result is not None:
            self.race_note += f" ({self.peer_nodes} nodes, bound {self.peer_bound:.6g}, {result[1].lower()})"
        elif self.peer.killed or self.peer.proc.returncode == 0:
            self.race_note += f" (stopped after {self.peer_nodes} nodes)"
        else:
            err = self.peer.error_text
            self.race_note += " (it ended without a report" + (f": {err}" if err else "") + ")"

    def peer_closes(self):
        """True when the raced search's bound is within the tolerance of the incumbent;
        the regions this search then drops are recorded as bounded by it."""
        if self.incumbent is None or not np.isfinite(self.peer_bound):
            return False
        if self.peer_bound - self.inc_value > self.tolerance(self.peer_bound):
            return False
        self.pruned_max = max(self.pruned_max, self.peer_bound)
        return True

    def global_fix(self):
        """Fix candidates for the whole search with the root duals against the incumbent.

        Every k-set lies in the root region, so a root Lagrangian bound of forcing a
        candidate in (out) that is within the tolerance of the incumbent excludes (includes)
        it everywhere; the discarded regions' bounds are recorded in ``pruned_max``.
        """
        if self.in_global_fix or self.fix_lp_integral or not self.pool or self.incumbent is None:
            return 0
        self.in_global_fix = True
        total = 0
        try:
            changed = True
            while changed:
                changed = False
                for g, lam_b in self.pool:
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

    def pool_bound(self, state, bound):
        good = state == GOOD
        free = state == FREE
        r = self.k - int(good.sum())
        for g, lam_b in self.pool:
            bound = min(bound, lagrangian_bound(g, lam_b, good, free, r))
        return bound

    def global_bound(self, current=None):
        """The proven bound: this search's, or the raced search's where that is smaller."""
        ub = self.own_bound(current)
        if self.peer_bound < ub:
            ub = max(self.peer_bound, self.inc_value)
        return ub

    def own_bound(self, current=None):
        ub = max(self.inc_value, self.pruned_max)
        if self.current_bound is not None:
            ub = max(ub, self.current_bound)
        if self.heap:
            ub = max(ub, -self.heap[0][0])
        if current is not None:
            ub = max(ub, current)
        return ub

    def progress(self, current_bound, force=False):
        now = time.perf_counter()
        if self.verbose and (force or now - self.last_print >= 1.0):
            self.last_print = now
            ub = self.global_bound(current_bound)
            gap = relative_gap(self.inc_value, ub) if self.incumbent is not None else float("inf")
            print(
                f"bnb: nodes {self.nodes + self.peer_nodes:8d}  open {len(self.heap):7d}  incumbent {self.inc_value:.6g}  "
                f"bound {ub:.6g}  gap {gap:.3g}  rows {self.lp.n_rows}  elapsed {now - self.start:.1f}s",
                flush=True,
            )

    # -- rows -----------------------------------------------------------------------------
    def add_rows(self, ids):
        ids = np.asarray(ids, dtype=np.int64)
        ids = ids[~self.active[ids]]
        if ids.size == 0:
            return 0
        self.active[ids] = True
        a, b = self.rows.rows(ids)
        self.lp.add_rows(a, b)
        self.a = np.vstack([self.a, a])
        self.b = np.concatenate([self.b, b])
        self.row_ids = np.concatenate([self.row_ids, ids])
        self.row_used = np.concatenate([self.row_used, np.full(ids.size, self.lp_solves)])
        return ids.size

    def purge_rows(self):
        """Keep the LP small: past `max_rows`, delete the rows idle longest.

        A row is idle while its dual stays zero; only rows with basic slacks are deleted,
        so the current basis stays optimal. A deleted row returns through row generation
        when the LP violates it again, and every bound is checked against every row
        before it is trusted, so deleting rows changes only speed.
        """
        if self.max_rows is None or self.lp.n_rows <= self.max_rows:
            return 0
        keep = self.max_rows // 2
        candidates = np.flatnonzero(self.lp.basic_rows())
        n_del = min(self.lp.n_rows - keep, candidates.size)
        if n_del <= 0:
            return 0
        drop = candidates[np.argsort(self.row_used[candidates], kind="stable")[:n_del]]
        self.lp.delete_rows(drop)
        mask = np.ones(self.a.shape[0], dtype=bool)
        mask[drop] = False
        self.active[self.row_ids[drop]] = False
        self.a, self.b = self.a[mask], self.b[mask]
        self.row_ids, self.row_used = self.row_ids[mask], self.row_used[mask]
        self.rows_deleted += drop.size
        return drop.size

    # -- heuristics -----------------------------------------------------------------------
    def timed_heuristic(self, find, force=False):
        """Offer ``find()``'s set, within the heuristics' time share unless `force`."""
        if not self.heuristics:
            return
        if not force and self.heuristic_time > self.heuristic_share * self.elapsed():
            return
        t0 = time.perf_counter()
        try:
            self.offer(find())
        finally:
            self.heuristic_time += time.perf_counter() - t0

    def run_heuristic(self, include, exclude, force=False):
        self.timed_heuristic(lambda: _saturate_heuristic(self.problem, sorted(include), sorted(exclude)), force)

    def sub_search(self, include, exclude, budget):
        """Incumbent heuristic: solve the sub-problem fixing `include` in and `exclude` out
        with a short, nested search (Q∞ only; like a sub-MIP, it is only a seed)."""
        if not self.heuristics or self.metric != "qinf" or self.nested or budget <= 0:
            return
        include = np.asarray(include, dtype=np.int64)
        allowed = np.setdiff1d(np.arange(self.n), np.union1d(include, exclude))
        r = self.k - include.size
        if r <= 1 or allowed.size <= r:
            return
        t0 = time.perf_counter()
        try:
            h = self.problem.support
            sub = SelectionProblem.from_table(
                h[:, allowed], r, offset=self.offset - h[:, include].sum(axis=1)
            )
            inner = _Search(
                sub, rel_gap=self.rel_gap, abs_gap=self.abs_gap, time_limit=budget, node_limit=None,
                verbose=False, fix_lp_integral=False, heuristic_share=self.heuristic_share,
                rows_per_round=self.rows_per_round, initial_rows=self.initial_rows, dive=True,
                warm_start_bases=self.warm_start_bases, heuristics=True, lazy_children=True,
                branching=self.branch_order, strong_candidates=self.strong_candidates,
                reliability=None if not np.isfinite(self.reliability) else int(self.reliability),
                nested=True, max_rows=self.max_rows, strong_fix_rate=self.strong_fix_rate,
            )
            inner.run()
            if inner.incumbent is not None:
                self.offer(np.concatenate([include, allowed[inner.incumbent]]))
            self.sub_searches += 1
        finally:
            self.heuristic_time += time.perf_counter() - t0

    def polish(self, sel, force=False):
        self.timed_heuristic(lambda: _polish(self.problem, sel), force)

    # -- the node -------------------------------------------------------------------------
    def push(self, bound, state, depth, basis, order=None, reuse=None):
        self.seq += 1
        heapq.heappush(self.heap, (-bound, self.seq, state, depth, basis, order, reuse))

    def solve_node_lp(self, state, bound):
        """Row-generated LP of a node. Returns (bound, z, g, lam_b, converged) or None if pruned."""
        good = state == GOOD
        free = state == FREE
        r = self.k - int(good.sum())
        lower = good.astype(np.float64)
        upper = (state != BAD).astype(np.float64)
        self.lp.set_bounds(lower, upper)
        z = g = None
        lam_b = 0.0
        converged = False
        for _ in range(200):
            sol = self.lp.solve()
            self.lp_solves += 1
            self.lp_iterations += sol.iterations
            if not sol.ok:
                self.lp_failures += 1
                self.lp.reset()
                sol = self.lp.solve()
                self.lp_solves += 1
                if not sol.ok:
                    break
            z = sol.z
            g = sol.lam @ self.a
            self.row_used[sol.lam > 0] = self.lp_solves
            lam_b = float(sol.lam @ self.b)
            bound = min(bound, lagrangian_bound(g, lam_b, good, free, r))
            # rounding: GOOD plus the r free candidates with the largest z (ties by g)
            if r > 0:
                fidx = np.flatnonzero(free)
                key = np.lexsort((-g[fidx], -z[fidx]))
                sel = np.concatenate([np.flatnonzero(good), fidx[key[:r]]])
            else:
                sel = np.flatnonzero(good)
            sel = np.sort(sel)
            value = _margin_of(self.support_t, self.offset, self.metric, sel)
            self.offer(sel, value)
            if value >= self.inc_value - self.polish_window * abs(self.inc_value):
                key = sel.tobytes()
                if key not in self.polished:
                    self.polished.add(key)
                    self.polish(sel)
            if self.prunable(bound):
                return None
            tol = 1e-9 * max(1.0, abs(sol.value))
            _, ids = self.rows.most_violated(z, sol.value, tol, self.rows_per_round)
            if ids.size == 0 or self.add_rows(ids) == 0:
                converged = True
                break
        if z is None:
            return bound, None, None, 0.0, False
        return bound, z, g, lam_b, converged

    def process(self, bound, state, depth, basis, reuse=None, order=None):
        """Bound, fix and branch one node; returns the child to dive into (or None).

        ``order`` is None for a node of Algorithm 3 (its MAYBE order comes from its own LP)
        and the inherited MAYBE order for a *remainder*: the union of a node's children
        ``i, i+1, ...`` (GOOD, BAD + MAYBE_1..MAYBE_{i-1}), bounded by one LP before any of
        those children is created.
        """
        self.nodes += 1
        state = self.apply_global(state)
        if state is None or self.closed:
            return None
        if self.pool:
            bound = self.pool_bound(state, bound)
            if self.prunable(bound):
                return None
        n_good = int((state == GOOD).sum())
        r = self.k - n_good
        free = state == FREE
        n_free = int(free.sum())
        if r == 0 or n_free == r:
            sel = np.flatnonzero(state != BAD) if r else np.flatnonzero(state == GOOD)
            self.offer(sel)
            return None
        if r == 1:
            # the children are single k-sets: evaluate them all exactly
            good_idx = np.flatnonzero(state == GOOD)
            fidx = np.flatnonzero(free)
            cols = self.support_t[good_idx]
            if self.metric == "qinf":
                base = cols.sum(axis=0)
                vals = (base[None, :] + self.support_t[fidx] - self.offset).min(axis=1)
            else:
                base = cols.max(axis=0) if good_idx.size else np.full(self.offset.size, -np.inf)
                vals = (np.maximum(base[None, :], self.support_t[fidx]) - self.offset).min(axis=1)
            j = int(np.argmax(vals))
            self.offer(np.concatenate([good_idx, [fidx[j]]]), float(vals[j]))
            return None
        if basis is not None and self.warm_start_bases:
            self.lp.set_basis(basis)
        converged = reuse is not None
        for _round in range(4):
            if reuse is not None and _round == 0:
                # this node's LP was already solved: by the parent (a first child forcing in
                # a candidate the parent's LP had at 1, whose LP point stays optimal) or by
                # the parent's strong branching (the same bounds)
                z, g, lam_b = reuse
                good = state == GOOD
                bound = min(bound, lagrangian_bound(g, lam_b, good, state == FREE, self.k - int(good.sum())))
                if self.prunable(bound):
                    return None
                self.lp_reused += 1
            else:
                out = self.solve_node_lp(state, bound)
                if out is None:
                    return None
                bound, z, g, lam_b, converged = out
                self.purge_rows()
            if z is None:
                break
            if self.fix_lp_integral:
                fr = state == FREE
                state[fr & (z >= 1.0 - 1e-6)] = GOOD
                state[fr & (z <= 1e-6)] = BAD
                break
            good = state == GOOD
            free = state == FREE
            r = self.k - int(good.sum())
            b_in, b_out = forced_bounds(g, lam_b, good, free, r)
            fidx = np.flatnonzero(free)
            fix_out = fidx[self.prunable_many(b_in[fidx])]
            fix_in = fidx[self.prunable_many(b_out[fidx])]
            both = np.intersect1d(fix_in, fix_out)
            if both.size:
                return None  # every k-set of the node is within the tolerance
            if fix_out.size == 0 and fix_in.size == 0:
                break
            state[fix_out] = BAD
            state[fix_in] = GOOD
            n_good = int((state == GOOD).sum())
            r = self.k - n_good
            n_free = int((state == FREE).sum())
            if r < 0 or n_free < r:
                return None  # cannot happen with exact fixing; guard anyway
            if r == 0 or n_free == r or r == 1:
                return self.process_fixed(bound, state, depth)
        good = state == GOOD
        free = state == FREE
        n_good = int(good.sum())
        r = self.k - n_good
        n_free = int(free.sum())
        if r == 0 or n_free == r or r == 1:
            return self.process_fixed(bound, state, depth)
        # strong branching: LP bounds of forcing each fractional candidate in and out;
        # a branch within the tolerance fixes the candidate the other way (valid)
        strong = None
        row_branch = self.row_order(state, z, r) if self.branch_order == "row" and z is not None else None
        if self.branch_order == "strong" and order is None and z is not None and converged:
            strong = self.strong_branching(state, z, bound)
            if strong is None:
                return None
            fix_in, fix_out, strong = strong
            if fix_in.size or fix_out.size:
                state = state.copy()
                state[fix_in] = GOOD
                state[fix_out] = BAD
                self.nodes -= 1
                return self.process(bound, state, depth, None)
        # heuristic seed on the sub-problem fixing the LP's integral components (safe)
        if z is not None:
            include = np.flatnonzero(good | (free & (z >= 1.0 - 1e-6)))
            exclude = np.flatnonzero((state == BAD) | (free & (z <= 1e-6)))
            if include.size <= self.k and self.n - exclude.size >= self.k:
                self.run_heuristic(include, exclude, force=self.nodes == 1)
                if self.nodes % 64 == 0 and self.heuristic_time <= self.heuristic_share * self.elapsed():
                    self.sub_search(include, exclude, 0.25 * self.sub_budget)
        # branch (Algorithm 3): MAYBE ordered by the LP solution, largest z first
        fidx = np.flatnonzero(free)
        row_cb = None
        if row_branch is not None:
            maybe, row_cb = row_branch
        elif order is not None:
            # a remainder keeps its parent's order, restricted to what is still free
            maybe = order[state[order] == FREE]
        elif strong is not None:
            cand, scores = strong
            rest = np.setdiff1d(fidx, cand)
            rest = rest[np.lexsort((-g[rest], -z[rest]))]
            maybe = np.concatenate([cand[np.argsort(-scores, kind="stable")], rest])
        elif z is not None:
            maybe = fidx[np.lexsort((-g[fidx], -z[fidx]))]
        else:
            maybe = fidx
        if z is not None:
            cb = child_bounds(g, lam_b, float(g[good].sum()), maybe, r)
            cb = np.minimum(cb, bound)
            if row_cb is not None:
                cb = np.minimum(cb, row_cb)
        else:
            cb = np.full(maybe.size, bound)
            cb[maybe.size - r + 1 :] = -np.inf
        sb_out = None
        if strong is not None and self.strong_lps:
            # the strong-branching LPs bound the children exactly: "i in" bounds the child
            # that forces i in, "i out" every region that excludes i
            sb_out = np.full(maybe.size, np.inf)
            for pos, i in enumerate(maybe):
                got_in = self.strong_lps.get((int(i), GOOD))
                got_out = self.strong_lps.get((int(i), BAD))
                if got_in is not None:
                    cb[pos] = min(cb[pos], got_in[0])
                if got_out is not None:
                    sb_out[pos] = got_out[0]
            sb_out = np.minimum.accumulate(sb_out)
        keep = ~self.prunable_many(cb)
        if not keep.any():
            return None
        stored = self.lp.get_basis() if self.warm_start_bases else None
        kept = np.flatnonzero(keep)
        if self.lazy_children:
            # the first surviving child, and one remainder node for all later children
            j = int(kept[0])
            child = state.copy()
            child[maybe[:j]] = BAD
            child[maybe[j]] = GOOD
            later = kept[1:]
            if later.size:
                rem = state.copy()
                rem[maybe[: j + 1]] = BAD
                rem_order = maybe[j + 1 :].astype(np.int16)
                rem_bound = float(cb[later].max())
                rem_reuse = None
                if sb_out is not None:
                    rem_bound = min(rem_bound, float(sb_out[j]))
                    if j == 0 and (int(maybe[0]), BAD) in self.strong_lps:
                        # the remainder excludes exactly maybe[0]: its LP was solved
                        rem_reuse = self.strong_lps[(int(maybe[0]), BAD)][1:]
                if not self.prunable(rem_bound):
                    self.push(rem_bound, rem.tobytes(), depth, stored, rem_order.tobytes(), rem_reuse)
            reuse = None
            if j == 0 and converged and z is not None and z[maybe[0]] >= 1.0 - 1e-9 and not self.fix_lp_integral:
                reuse = (z, g, lam_b)
            elif j == 0 and strong is not None and (int(maybe[0]), GOOD) in self.strong_lps:
                reuse = self.strong_lps[(int(maybe[0]), GOOD)][1:]
            if self.dive:
                return (float(cb[j]), child, depth + 1, None, reuse, None)
            self.push(float(cb[j]), child.tobytes(), depth + 1, stored)
            return None
        m = maybe.size
        # child i: maybe[i] in, maybe[:i] out (vectorised over the kept children)
        states = np.repeat(state[None, :], kept.size, axis=0)
        earlier = np.arange(m)[None, :] < kept[:, None]
        block = states[:, maybe]
        block[earlier] = BAD
        block[np.arange(kept.size), kept] = GOOD
        states[:, maybe] = block
        dive_child = None
        start = 0
        if self.dive:
            reuse = None
            if kept[0] == 0 and converged and z is not None and z[maybe[0]] >= 1.0 - 1e-9 and not self.fix_lp_integral:
                reuse = (z, g, lam_b)
            dive_child = (float(cb[kept[0]]), states[0], depth + 1, None, reuse, None)
            start = 1
        buf = states.tobytes()
        n = self.n
        for row in range(start, kept.size):
            self.push(float(cb[kept[row]]), buf[row * n : (row + 1) * n], depth + 1, stored)
        return dive_child

    def row_order(self, state, z, r):
        """Branch on the row that leaves the fewest children (``branching="row"``).

        For a row ``t <= a . z - b`` and the free candidates in decreasing ``a``, child
        ``i`` (forcing the ``i``-th in and the earlier ones out) can reach at most
        ``a(GOOD) + a_i + (the next r - 1 values) - b`` in that row: a valid bound on the
        child, which prunes every child past some position. Among the rows tightest at
        the LP point, the one with the fewest surviving children gives MAYBE; the row
        bounds are returned with it.
        """
        good = state == GOOD
        fidx = np.flatnonzero(state == FREE)
        values = self.rows.values(z)
        n_cand = min(self.row_candidates, values.size)
        ids = np.argpartition(values, n_cand - 1)[:n_cand]
        a, b = self.rows.rows(ids)
        base = a[:, good].sum(axis=1) - b
        af = a[:, fidx]
        order = np.argsort(-af, axis=1, kind="stable")
        sa = np.take_along_axis(af, order, axis=1)
        m = fidx.size
        csum = np.zeros((n_cand, m + r))
        np.cumsum(sa, axis=1, out=csum[:, 1 : m + 1])
        csum[:, m + 1 :] = csum[:, m : m + 1]
        pos = np.arange(m)
        bounds = base[:, None] + csum[:, pos + r] - csum[:, pos]
        bounds[:, m - r + 1 :] = -np.inf  # fewer than r candidates left
        alive = ~self.prunable_many(bounds.ravel()).reshape(bounds.shape)
        count = alive.sum(axis=1)
        best = int(np.argmin(count))
        return fidx[order[best]], bounds[best]

    def strong_branching(self, state, z, bound):
        """Reliability branching over the fractional free candidates.

        A candidate's branches are scored by the LP bounds of forcing it in and out:
        solved (strong branching) until its pseudocosts -- the average bound decrease
        per unit change of ``z`` -- rest on ``reliability`` samples each way, estimated
        from them afterwards. Returns ``(fix_in, fix_out, (candidates, scores))`` --
        candidates whose solved "out" (resp. "in") branch is within the tolerance of the
        incumbent, and the product score of the bound decreases -- or None when both
        solved branches of one candidate are.
        """
        free = state == FREE
        self.strong_lps = {}
        cand = np.flatnonzero(free & (z > 1e-6) & (z < 1.0 - 1e-6))
        if cand.size == 0:
            return np.zeros(0, np.int64), np.zeros(0, np.int64), (cand, np.zeros(0))
        zc = z[cand]
        eps = 1e-9 * max(1.0, abs(bound))
        pc = self.pseudocosts
        mean_in = np.where(pc[1, cand] > 0, pc[0, cand] / np.maximum(pc[1, cand], 1), np.nan)
        mean_out = np.where(pc[3, cand] > 0, pc[2, cand] / np.maximum(pc[3, cand], 1), np.nan)
        avg_in = np.nanmean(mean_in) if np.any(pc[1, cand] > 0) else 1.0
        avg_out = np.nanmean(mean_out) if np.any(pc[3, cand] > 0) else 1.0
        est_in = np.where(np.isnan(mean_in), avg_in, mean_in) * (1.0 - zc)
        est_out = np.where(np.isnan(mean_out), avg_out, mean_out) * zc
        scores = np.maximum(est_in, eps) * np.maximum(est_out, eps)
        reliable = (pc[1, cand] >= self.reliability) & (pc[3, cand] >= self.reliability)
        if self.strong_fix_rate is not None and self.strong_tried >= 20:
            if self.strong_fixed >= self.strong_fix_rate * self.strong_tried:
                reliable[:] = False  # strong branching keeps fixing candidates: keep solving it
        # strong-branch the unreliable candidates, most promising first
        todo = np.flatnonzero(~reliable)
        todo = todo[np.argsort(-scores[todo], kind="stable")][: self.strong_candidates]
        basis = self.lp.get_basis() if todo.size else None
        dead_in = np.zeros(cand.size, dtype=bool)
        dead_out = np.zeros(cand.size, dtype=bool)
        best, stall = -np.inf, 0
        solved = np.zeros(cand.size, dtype=bool)
        for pos in todo:
            i = cand[pos]
            solved[pos] = True
            res = []
            for forced in (GOOD, BAD):
                child = state.copy()
                child[i] = forced
                self.lp.set_basis(basis)
                out = self.solve_node_lp(child, bound)
                res.append(-np.inf if out is None else out[0])
                if out is not None and out[4]:
                    self.strong_lps[(int(i), forced)] = (out[0], out[1], out[2], out[3])
            self.strong_solves += 2
            b_in, b_out = res
            dead_in[pos] = b_in == -np.inf or self.prunable(b_in)
            dead_out[pos] = b_out == -np.inf or self.prunable(b_out)
            self.strong_tried += 1
            self.strong_fixed += bool(dead_in[pos] or dead_out[pos])
            if dead_in[pos] and dead_out[pos]:
                self.lp.set_basis(basis)
                return None
            d_in = max(bound - b_in, 0.0) if np.isfinite(b_in) else max(bound - self.inc_value, 0.0)
            d_out = max(bound - b_out, 0.0) if np.isfinite(b_out) else max(bound - self.inc_value, 0.0)
            pc[0, i] += d_in / max(1.0 - zc[pos], 1e-6)
            pc[1, i] += 1
            pc[2, i] += d_out / max(zc[pos], 1e-6)
            pc[3, i] += 1
            scores[pos] = max(d_in, eps) * max(d_out, eps)
            if dead_in[pos] or dead_out[pos]:
                scores[pos] = np.inf
            if scores[pos] > best:
                best, stall = scores[pos], 0
            else:
                stall += 1
                if stall >= self.lookahead:
                    break
        if basis is not None:
            self.lp.set_basis(basis)
        if self.solved_first:
            # rank the candidates whose branches were solved ahead of mere estimates
            scores = np.where(solved, scores, -1.0 / (1.0 + np.maximum(scores, 0.0)))
        return cand[dead_out], cand[dead_in], (cand, scores)

    def process_fixed(self, bound, state, depth):
        """A node whose fixings left it a leaf or a last-choice node: count it once."""
        self.nodes -= 1
        return self.process(bound, state, depth, None)  # leaves and last choices need no LP

    # -- main loop ------------------------------------------------------------------------
    def initial(self):
        problem = self.problem
        k = self.k
        # the per-direction bound (lam a unit vector) is a valid root bound
        h = problem.support
        if self.metric == "qinf":
            top = np.partition(h, h.shape[1] - k, axis=1)[:, h.shape[1] - k :].sum(axis=1)
        else:
            top = h.max(axis=1)
        root_bound = float((top - problem.offset).min())
        self.current_bound = root_bound
        self.run_heuristic([], [], force=True)
        # initial rows: the tightest rows of the incumbent and of the uniform point
        z0 = np.full(self.n, k / self.n)
        v0 = self.rows.values(z0)
        ids = [np.argsort(v0, kind="stable")[: self.initial_rows]]
        if self.incumbent is not None:
            zi = np.zeros(self.n)
            zi[self.incumbent] = 1.0
            vi = self.rows.values(zi)
            ids.append(np.argsort(vi, kind="stable")[: self.initial_rows])
        self.add_rows(np.unique(np.concatenate(ids)))
        return root_bound

    def root_phase(self, bound):
        """Root LP, incumbent seeds, global fixing; re-solve until the fixing stops."""
        for round_ in range(self.root_rounds):
            if round_ and self.time_limit is not None and self.elapsed() >= self.time_limit:
                break
            before = self.gstate.copy()
            out = self.solve_node_lp(self.gstate, bound)
            if out is None:
                self.closed = True
                return bound
            bound, z, g, lam_b, _ = out
            if z is None:
                return bound
            self.pool.append((g, lam_b))
            del self.pool[: -self.pool_size]
            good = self.gstate == GOOD
            free = self.gstate == FREE
            r = self.k - int(good.sum())
            fidx = np.flatnonzero(free)
            sel = np.concatenate([np.flatnonzero(good), fidx[np.lexsort((-g[fidx], -z[fidx]))[:r]]])
            self.polish(sel, force=round_ < 2)
            include = np.flatnonzero(good | (free & (z >= 1.0 - 1e-6)))
            exclude = np.flatnonzero((self.gstate == BAD) | (free & (z <= 1e-6)))
            self.run_heuristic(include, exclude, force=round_ < 2)
            if round_ == 0:
                budget = self.sub_budget if self.time_limit is None else min(self.sub_budget, 0.05 * self.time_limit)
                self.sub_search(include, exclude, budget)
            self.global_fix()
            if self.closed or np.array_equal(before, self.gstate):
                break
        return bound

    def run(self):
        root_bound = self.initial()
        self.history.append((self.elapsed(), self.inc_value, root_bound))
        status = Status.OPTIMAL
        current = None
        try:
            root_bound = self.root_phase(root_bound)
            self.current_bound = root_bound
            if not self.closed:
                current = (root_bound, self.gstate.copy(), 0, None, None, None)
            while True:
                self.sync()
                if self.closed or self.peer_closes():
                    self.heap.clear()
                    current = None
                    break
                if self.stop_requested:
                    status = Status.INTERRUPTED
                    break
                if current is None:
                    while self.heap:
                        negb, _, state_bytes, depth, basis, order, reuse = heapq.heappop(self.heap)
                        if self.prunable(-negb):
                            continue
                        if order is not None:
                            order = np.frombuffer(order, dtype=np.int16).astype(np.int64)
                        current = (-negb, np.frombuffer(state_bytes, dtype=np.int8), depth, basis, reuse, order)
                        break
                    if current is None:
                        break
                if self.time_limit is not None and self.elapsed() >= self.time_limit:
                    status = Status.TIME_LIMIT
                    break
                if self.node_limit is not None and self.nodes >= self.node_limit:
                    status = Status.NODE_LIMIT
                    break
                bound = current[0]
                if self.prunable(bound):
                    current = None
                    continue
                self.current_bound = bound
                self.progress(bound)
                current = self.process(*current)
                self.current_bound = None if current is None else current[0]
        except KeyboardInterrupt:
            status = Status.INTERRUPTED
        finally:
            self.finish_peer(status is Status.OPTIMAL)
        if status is not Status.OPTIMAL and self.peer_closes():
            status = Status.OPTIMAL  # the raced search's last bound closes the gap
        self.current_bound = None
        open_bound = current[0] if current is not None else None
        if status is not Status.OPTIMAL and current is not None:
            order = None if current[5] is None else current[5].astype(np.int16).tobytes()
            self.push(current[0], current[1].tobytes(), current[2], None, order)
        ub = self.global_bound(open_bound)
        self.history.append((self.elapsed(), self.inc_value, ub))
        self.progress(open_bound, force=True)
        return status, ub


def branch_and_bound(
    problem,
    *,
    rel_gap=1e-4,
    abs_gap=0.0,
    time_limit=None,
    node_limit=None,
    verbose=False,
    fix_lp_integral=False,
    heuristic_share=0.1,
    rows_per_round=25,
    initial_rows=20,
    dive=True,
    warm_start_bases=True,
    heuristics=True,
    lazy_children=True,
    branching="strong",
    strong_candidates=12,
    reliability=2,
    strong_fix_rate=0.1,
    max_rows=200,
    race="auto",
    race_delay=0.25,
):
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
        Seconds; on expiry the result has status TIME_LIMIT, the incumbent and a proven
        global bound.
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
    strong_fix_rate : float or None, default 0.1
        Keep strong-branching every fractional candidate, reliable or not, while at least
        this fraction of the strong-branched candidates (after 20) had a side within the
        tolerance and were fixed: near a small gap strong branching pays for itself by
        fixing (measured in section "bnb_options" of ``docs/benchmarks.md``). None
        disables it.
    max_rows : int, optional
        Largest number of direction rows kept in the LP: past it, the rows whose duals
        have been zero longest are deleted (they return through row generation when
        violated again), down to half of it; the LP re-solves get several times faster
        (section "bnb_options" of ``docs/benchmarks.md``). None never deletes.
    race : {"auto", "strong", "lp", "row"} or None, default "auto"
        Branching of a second search raced in a subprocess (module ``_race``) once the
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

    Returns
    -------
    SelectionResult
        ``bound`` is the largest of the incumbent, the open nodes' bounds and the bounds
        of regions discarded within the gap tolerance: a proof that no k-set beats it.
    """

    if not isinstance(problem, SelectionProblem):
        raise TypeError(f"`problem` must be a SelectionProblem, got {type(problem).__name__}")
    rel_gap = check_real(rel_gap, "rel_gap", low=0.0)
    abs_gap = check_real(abs_gap, "abs_gap", low=0.0)
    if time_limit is not None:
        time_limit = check_real(time_limit, "time_limit", low=0.0, low_open=True)
    if node_limit is not None:
        node_limit = check_int(node_limit, "node_limit", low=1)
    verbose = check_bool(verbose, "verbose")
    fix_lp_integral = check_bool(fix_lp_integral, "fix_lp_integral")
    heuristic_share = check_real(heuristic_share, "heuristic_share", low=0.0, high=1.0)
    rows_per_round = check_int(rows_per_round, "rows_per_round", low=1)
    initial_rows = check_int(initial_rows, "initial_rows", low=1)
    dive = check_bool(dive, "dive")
    warm_start_bases = check_bool(warm_start_bases, "warm_start_bases")
    heuristics = check_bool(heuristics, "heuristics")
    lazy_children = check_bool(lazy_children, "lazy_children")
    branching = check_choice(branching, "branching", ("strong", "lp", "row"))
    strong_candidates = check_int(strong_candidates, "strong_candidates", low=1)
    if reliability is not None:
        reliability = check_int(reliability, "reliability", low=1)
    if max_rows is not None:
        max_rows = check_int(max_rows, "max_rows", low=2)
    if strong_fix_rate is not None:
        strong_fix_rate = check_real(strong_fix_rate, "strong_fix_rate", low=0.0, high=1.0)
    if race is not None:
        race = check_choice(race, "race", ("auto", "strong", "lp", "row"))
        if race == branching:
            raise ValueError(f"`race` must differ from `branching` (both are {race!r}); None searches alone")
    race_delay = check_real(race_delay, "race_delay", low=0.0)

    options = dict(
        rel_gap=rel_gap,
        abs_gap=abs_gap,
        time_limit=time_limit,
        node_limit=node_limit,
        verbose=verbose,
        fix_lp_integral=fix_lp_integral,
        heuristic_share=heuristic_share,
        rows_per_round=rows_per_round,
        initial_rows=initial_rows,
        dive=dive,
        warm_start_bases=warm_start_bases,
        heuristics=heuristics,
        lazy_children=lazy_children,
        branching=branching,
        strong_candidates=strong_candidates,
        reliability=reliability,
        max_rows=max_rows,
        strong_fix_rate=strong_fix_rate,
    )
    if race == "auto":
        race = "strong" if branching == "row" else "row"
    if fix_lp_integral or not _race.available():
        race = None
    search = _Search(problem, **options, race=race, race_delay=race_delay)
    search.options = options
    status, ub = search.run()
    detail = (
        f"{search.nodes} nodes, {search.lp_solves} LP solves ({search.lp_iterations} simplex iterations), "
        f"{search.lp.n_rows} of {search.rows.n_total} rows in the LP ({search.rows_deleted} deleted), "
        f"{search.lp_reused} parent LPs reused, "
        f"{search.strong_solves} strong-branching LPs, {search.sub_searches} nested sub-searches"
        f"{search.race_note}"
    )
    if search.lp_failures:
        detail += f", {search.lp_failures} LP failures recovered"
    if fix_lp_integral:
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
    messages = {
        Status.OPTIMAL: "optimal within the gap tolerance",
        Status.TIME_LIMIT: "time limit reached",
        Status.NODE_LIMIT: "node limit reached",
        Status.INTERRUPTED: "interrupted",
    }
    if status is Status.OPTIMAL:
        if not gap_closed(search.inc_value, ub, rel_gap, abs_gap):
            raise RuntimeError(f"bnb: search closed with an unproven gap {relative_gap(search.inc_value, ub)!r}")  # pragma: no cover
    return make_result(
        problem,
        search.incumbent,
        method="bnb",
        status=status,
        start_time=search.start,
        bound=ub,
        message=f"{messages[status]}; {detail}",
        nodes=search.nodes + search.peer_nodes,
        history=search.history,
    )
