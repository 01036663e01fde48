"""The search of method "bnb": Algorithm 3 of the paper, corrected.

A node (:class:`~.node.Node`) is a pair (GOOD, BAD) of candidates forced in and out; the
others are free and ``r = k - |GOOD|`` of them remain to be chosen. A node is bounded by
the LP relaxation of the max-min model over generated rows (:mod:`.rows`) and by the
Lagrangian bounds of its duals (:mod:`.bounds`), and branched as in Algorithm 3 with the
free candidates in the order of a branching rule (:mod:`.branching`).

The children are created lazily: the first surviving child, plus one *remainder* node
standing for all later children ``(GOOD, BAD + MAYBE_1..MAYBE_i)``, which the LP bounds
as a whole before any of those children exists; it is branched as a node of its own (its
candidates ordered afresh by its LP and the rule), or in the inherited order under
``inherit_order=True``. Nodes are
searched best-bound first with depth-first dives into the first surviving child (its LP
warm-starts from the current basis, and is skipped outright when the child forces in a
candidate the parent's LP already had at 1); a node taken from the queue warm-starts
from its parent's stored basis.

Fixing (errata 8)
-----------------
Exact mode never fixes a candidate because the LP left it at 0 or 1. A free candidate is
fixed out (in) only when the Lagrangian bound of the region that forces it in (out) is
within the gap tolerance of the incumbent; that region's bound is recorded so that the
reported global bound stays a proof. The paper's published fixing of LP-integral
components is available as the heuristic option ``fix_lp_integral=True``, whose result
has status HEURISTIC and no bound.
Incumbents come from :mod:`.heuristics`.

The hand-off of small nodes to the direction search is :mod:`.handoff`.
"""

import heapq
import time

import numpy as np

from ..._logging import get_logger, progress
from ...result import Status, relative_gap
from ...tolerances import TOL
from .._budget import Budget
from .._memory import capped_by_trivial
from ..relax import RowPool, solve_node
from .branching import Fixing, branching_rule
# the policy's constants stay importable from here (tests/test_hybrid.py)
from .handoff import HANDOFF_ARM, HANDOFF_EXPLORE, HANDOFF_TRIALS, LP_ARM, HandoffPolicy  # noqa: F401
from .heuristics import IncumbentHeuristics, integral_parts
from .node import BAD, FREE, GOOD, Node
from .race import Race, raced_branching
from .root import RootPhase
from .steps import NodeSteps
from .stopping import CtrlC, SearchStopped

_log = get_logger(__name__)

__all__ = ["_Search", "compiled_lp"]

#: distinct LP roundings remembered at most (then forgotten all at once)
ROUNDED_KEPT = 200_000


def compiled_lp(lp_solver):
    """True when the node LPs go to the compiled dual simplex (option ``lp_solver``; ``"auto"``:
    when its kernels are cached, which otherwise starts their compile in the background)."""
    if lp_solver == "auto":
        from ..._jit import available
        from ..relax.lp import SIMPLEX_KERNEL

        return available(SIMPLEX_KERNEL)
    return lp_solver == "compiled"


class _Search(RootPhase, IncumbentHeuristics, HandoffPolicy, NodeSteps):
    """One branch-and-bound search of `problem` with `options` (a ``BnbOptions``).

    `ctrl_c` (a :class:`~.stopping.CtrlC`, shared with the nested searches) is read at
    every check point; the caller installs it as the SIGINT handler. A nested search
    has its `outer` search, whose stops (its limit, the raced search's Stop) end it too.
    `budget` (a :class:`~.._budget.Budget`) holds the time and node limits, by default
    those of `options` from now.
    """

    def __init__(self, problem, options, ctrl_c=None, outer=None, after_root=None, budget=None):
        # the clock starts before the row family is built (sorting a large Q1 table takes seconds)
        self.ctrl_c = CtrlC() if ctrl_c is None else ctrl_c
        self.budget = Budget(options.time_limit, options.node_limit, catcher=self.ctrl_c) if budget is None else budget
        self.start = self.budget.start
        self.outer = outer
        self.problem = problem
        self.options = options
        self.k = problem.k
        self.n = problem.n_candidates
        self.metric = problem.metric
        self.support_t = np.ascontiguousarray(problem.support.T, dtype=np.float64)
        self.offset = np.ascontiguousarray(problem.offset, dtype=np.float64)
        self.rel_gap = options.rel_gap
        self.abs_gap = options.abs_gap
        self.sub_searches = 0
        self.sub_budget = 2.0
        self.branching = branching_rule(options, self.n)
        compiled = compiled_lp(options.lp_solver)
        self.rows = RowPool.of(problem.support, problem.offset, problem.k, problem.metric, options.max_rows,
                               compiled=compiled)
        # the node's margins and Lagrangian bounds by compiled kernels (with the compiled LP, Q-inf)
        self.compiled_node = compiled and self.metric == "qinf"
        self.margin_work = np.empty(self.offset.size) if self.compiled_node else None
        self.kernels = None  # the compiled node steps (relax._simplex_kernel, with its part _node_kernels)
        if self.compiled_node:
            from ..relax import _simplex_kernel

            self.kernels = _simplex_kernel
        self.incumbent = None
        self.inc_value = -np.inf
        self.pruned_max = -np.inf  # largest bound of a region discarded within the gap tolerance
        self.heap = []  # (-bound, seq, Node)
        self.seq = 0
        self.nodes = 0
        self.heuristic_time = 0.0
        self.history = []
        self.last_print = self.start
        self.lp_reused = 0
        self.gstate = np.zeros(self.n, dtype=np.int8)  # global fixings (valid for every node)
        self.root_duals = []  # (g, lam_b) of root LPs: their Lagrangian bounds hold at every node
        self.root_duals_kept = 8
        self.root_stack = None  # the root duals stacked for root_duals_bound: (newest g, (d, n) g's, (d,) lam_b's)
        self.in_global_fix = False
        self.closed = False
        # bound of the region being processed, in neither the heap nor pruned_max: the
        # root (unbounded until `initial`), then the node taken from the heap
        self.current_bound = np.inf
        self.root_rounds = 30
        self.polish_window = 0.1  # polish LP roundings within 10% of the incumbent
        self.polished = set()
        self.rounded = set()  # the LP roundings offered (each distinct set is evaluated once)
        # the second process: a race of the other rule, or (k >= split_k) a share of this tree
        other = raced_branching(options)
        split = other is not None and options.split_k is not None and self.k >= options.split_k
        self.race = Race(self, options.branching if split else other, options.race_delay, split=split)
        # `after_root(search, root_bound)`: True stops the search after its root (engine "auto")
        self.after_root = after_root
        self.root_gap = None  # the root's relative gap, once `after_root` has looked at it
        self.root_gap_late = False  # True when `after_root` kept the LP search for lack of time
        self.handed_over = False
        self.init_handoff(options)

    # -- bookkeeping ----------------------------------------------------------------------
    def elapsed(self):
        return time.perf_counter() - self.start

    def stop_due(self):
        """The status of a stop that is due (Ctrl-C, the other search's request, the time
        limit), or None."""
        if self.ctrl_c.check() or self.race.stop_due():
            return Status.INTERRUPTED
        if self.budget.expired():
            return Status.TIME_LIMIT
        return None if self.outer is None else self.outer.stop_due()

    def stopping(self):
        """True if a stop is due (the heuristics' `stop` callback: they end with their set)."""
        return self.stop_due() is not None

    def checkpoint(self):
        """Raise :class:`~.stopping.SearchStopped` if a stop is due.

        Called only where every region not yet searched is in the heap, in
        ``current_bound`` or in ``pruned_max``, so the bound reported after it is a proof.
        """
        status = self.stop_due()
        if status is not None:
            raise SearchStopped(status)

    def offer(self, sel, value=None, shared=False):
        """Errata 3: keep the GREATEST lower bound (``if Q_lower > Q_glb``).

        A new incumbent goes to the raced search, unless it came from there (`shared`).
        """
        sel = np.sort(np.asarray(sel, dtype=np.int64))
        if value is None:
            value = self.margin(sel)
        if value > self.inc_value:
            self.inc_value = value
            self.incumbent = sel
            self.history.append((self.elapsed(), value, self.global_bound()))
            if not shared:
                self.race.share(sel)
            self.global_fix()
            return True
        return False

    def global_bound(self, current=None):
        """The proven bound: this search's, or the raced search's where that is smaller; in a
        split, the larger of this side's and the other side's (each covers its own regions)."""
        ub = self.own_bound(current)
        if self.race.split:
            if self.closed:  # the root duals' fixing closed every k-set: a proof for the whole tree
                return max(self.inc_value, self.pruned_max)
            return max(ub, self.race.peer_bound)
        if self.race.bound < ub:
            ub = max(self.race.bound, self.inc_value)
        return ub

    def own_bound(self, current=None, outbox=True):
        """This search's bound: its incumbent, the regions discarded within the tolerance, the
        node being processed, its queue, and (split, with `outbox`) the nodes sent and not yet
        acknowledged. What a split side reports leaves those out: the other side has read
        every batch sent before the report when it reads the report (the socket keeps the
        order), so they are in its own queue."""
        ub = max(self.inc_value, self.pruned_max)
        if outbox:
            ub = max(ub, self.race.outbox_max)
        if self.current_bound is not None:
            ub = max(ub, self.current_bound)
        if self.heap:
            ub = max(ub, -self.heap[0][0])
        if current is not None:
            ub = max(ub, current)
        return ub

    def progress(self, current_bound, force=False):
        now = time.perf_counter()
        if self.options.verbose and (force or now - self.last_print >= 1.0):
            self.last_print = now
            ub = self.global_bound(current_bound)
            gap = relative_gap(self.inc_value, ub) if self.incumbent is not None else float("inf")
            progress(_log, (
                f"bnb: nodes {self.nodes + self.race.nodes:8d}  open {len(self.heap):7d}  incumbent {self.inc_value:.6g}  "
                f"bound {ub:.6g}  gap {gap:.3g}  rows {self.rows.lp.n_rows}  elapsed {now - self.start:.1f}s"
            ), verbose=self.options.verbose)

    # -- heuristics -----------------------------------------------------------------------
    # -- the node -------------------------------------------------------------------------
    def push(self, node):
        self.seq += 1
        heapq.heappush(self.heap, (-node.bound, self.seq, node))

    def solve_node_lp(self, state, bound, current=False):
        """Row-generated LP of a node (the kit's :func:`~..relax.solve_node`). Returns
        (bound, z, g, lam_b, converged) or None if pruned.

        Every round's LP point is rounded and offered (and polished when close to the
        incumbent). With `current` (the node being processed, not a strong-branching
        child), every round's bound also tightens ``current_bound``, so a stop inside a long
        row generation keeps what it has proven.
        """

        def on_round(rnd):
            if current and self.current_bound is not None:
                self.current_bound = min(self.current_bound, rnd.bound)
            sel = self.rounding(state, rnd.sol.z, rnd.g)  # GOOD and the r free candidates of largest z
            key = sel.tobytes()
            if key in self.rounded:
                # offered before: the incumbent and the polish window have only risen since
                return self.prunable(rnd.bound)
            if len(self.rounded) >= ROUNDED_KEPT:
                self.rounded.clear()
            self.rounded.add(key)
            if self.kernels is not None and self.incumbent is not None and sel.size:
                # the set's margin over the LP's rows bounds its margin over every row: below the
                # polish window it is neither an incumbent nor polished, so its full margin (2,916
                # rows) is not needed (most roundings)
                lp = self.rows.lp
                window = self.inc_value - self.polish_window * abs(self.inc_value)
                if self.kernels.rows_upper(lp._a, lp._b, lp.n_rows, sel) < window:
                    return self.prunable(rnd.bound)
            value = self.margin(sel)
            self.offer(sel, value)
            if value >= self.inc_value - self.polish_window * abs(self.inc_value):
                if key not in self.polished:
                    self.polished.add(key)
                    self.polish(sel)
            return self.prunable(rnd.bound)

        run = solve_node(self.rows, state, self.k, rows_per_round=self.options.rows_per_round, bound=bound,
                         before_solve=self.checkpoint, on_round=on_round)
        if run.ended:
            return None
        if run.last is None:
            return bound, None, None, 0.0, False
        return run.last.bound, run.last.sol.z, run.last.g, run.last.lam_b, run.converged

    def settle(self, state, counts=None):
        """Evaluate a node whose k-sets are few enough to list: a leaf (no choice left)
        or a last choice (``r == 1``, one k-set per free candidate). Returns True if it was one.
        `counts` is ``(r, n_free)`` when the caller has them."""
        if counts is None:
            counts = (self.k - int((state == GOOD).sum()), int((state == FREE).sum()))
        r, n_free = counts
        if r not in (0, 1) and n_free != r:
            return False
        free = state == FREE
        if r == 0 or n_free == r:
            sel = np.flatnonzero(state != BAD) if r else np.flatnonzero(state == GOOD)
            self.offer(sel)
            return True
        if r == 1:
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
            return True
        return False

    def process(self, node):
        """Bound, fix and branch one node; returns the child to dive into (or None)."""
        bound, state, depth, basis, order, reuse, trial = node
        self.node_trial = trial
        self.nodes += 1
        counts = None
        if self.kernels is not None:
            out = np.empty_like(state)
            ok, neg_good, n_free = self.kernels.node_prologue(self.gstate, state, out)
            state = out if ok else None
            counts = (self.k + neg_good, n_free)
        else:
            state = self.apply_global(state)
        if state is None or self.closed:
            return None
        if self.root_duals:
            bound = self.root_duals_bound(state, bound)
            if self.prunable(bound):
                return None
        if self.settle(state, counts):
            return None
        if basis is not None and self.options.warm_start_bases:
            self.rows.lp.set_basis(basis)
        converged = reuse is not None
        for round_ in range(4):
            if reuse is not None and round_ == 0:
                # this node's LP was already solved: by the parent (a first child forcing in
                # a candidate the parent's LP had at 1, whose LP point stays optimal) or by
                # the parent's strong branching (the same bounds)
                z, g, lam_b = reuse
                bound = min(bound, self.rows.bound_of(g, lam_b, state))
                if self.prunable(bound):
                    return None
                self.lp_reused += 1
            else:
                out = self.solve_node_lp(state, bound, current=True)
                if out is None:
                    return None
                bound, z, g, lam_b, converged = out
                self.rows.purge()
            if z is None:
                break
            if self.options.fix_lp_integral:
                fr = state == FREE
                state[fr & (z >= 1.0 - TOL.integrality)] = GOOD
                state[fr & (z <= TOL.integrality)] = BAD
                break
            fixed = self.fix_step(g, lam_b, state)
            if fixed < 0:
                return None  # every k-set of the node is within the tolerance
            if fixed == 0:
                break
            r = self.k - int((state == GOOD).sum())
            n_free = int((state == FREE).sum())
            if r < 0 or n_free < r:
                return None  # cannot happen with exact fixing; guard anyway
            if r == 0 or n_free == r or r == 1:
                return self.process_fixed(bound, state, depth)
        good = state == GOOD
        free = state == FREE
        r = self.k - int(good.sum())
        n_free = int(free.sum())
        if r == 0 or n_free == r or r == 1:
            return self.process_fixed(bound, state, depth)
        settled, bound = self.try_hand_off(state, bound, r)
        if settled:
            return None
        decision = self.branching.branch(self, state, z, g, bound, r, order, converged)
        if decision is None:
            return None
        if isinstance(decision, Fixing):
            # strong branching proved candidates fixable: the node again, with them fixed
            state = state.copy()
            state[decision.fix_in] = GOOD
            state[decision.fix_out] = BAD
            return self.process_fixed(bound, state, depth)
        # heuristic seed on the sub-problem fixing the LP's integral components (safe), while
        # the heuristics are within their time share (the first node's always)
        if z is not None and (self.nodes == 1 or self.heuristic_due()):
            include, exclude = integral_parts(good, free, state == BAD, z)
            if include.size <= self.k and self.n - exclude.size >= self.k:
                self.run_heuristic(include, exclude, force=self.nodes == 1)
                if self.nodes % 64 == 0 and self.heuristic_due():
                    self.sub_search(include, exclude, 0.25 * self.sub_budget)
        return self.branch(bound, state, depth, decision, z, g, lam_b, converged)

    def branch(self, bound, state, depth, decision, z, g, lam_b, converged):
        """Algorithm 3's children of a node in the rule's order (child ``i``: ``maybe[i]``
        in, ``maybe[:i]`` out), bounded and pruned; returns the child to dive into."""
        good = state == GOOD
        r = self.k - int(good.sum())
        maybe, rule_bounds, solved = decision
        if z is not None:
            cb = self.children(g, lam_b, float(g[good].sum()), maybe, r)
            cb = np.minimum(cb, bound)
            if rule_bounds is not None:
                cb = np.minimum(cb, rule_bounds)
        else:
            cb = np.full(maybe.size, bound)
            cb[maybe.size - r + 1 :] = -np.inf
        sb_out = None
        if solved:
            # the strong-branching LPs bound the children exactly: "i in" bounds the child
            # that forces i in, "i out" every region that excludes i
            sb_out = np.full(maybe.size, np.inf)
            for pos, i in enumerate(maybe):
                got_in = solved.get((int(i), GOOD))
                got_out = solved.get((int(i), BAD))
                if got_in is not None:
                    cb[pos] = min(cb[pos], got_in[0])
                if got_out is not None:
                    sb_out[pos] = got_out[0]
            sb_out = np.minimum.accumulate(sb_out)
        keep = ~self.prunable_many(cb)
        if not keep.any():
            return None
        stored = self.rows.lp.get_basis() if self.options.warm_start_bases else None
        kept = np.flatnonzero(keep)
        # the parent's LP point stays optimal for a first child forcing in a candidate at 1
        first_reuse = None
        if kept[0] == 0 and converged and z is not None and z[maybe[0]] >= 1.0 - 1e-9 and not self.options.fix_lp_integral:
            first_reuse = (z, g, lam_b)
        if self.options.lazy_children:
            # the first surviving child, and one remainder node for all later children
            j = int(kept[0])
            child = state.copy()
            child[maybe[:j]] = BAD
            child[maybe[j]] = GOOD
            later = kept[1:]
            if later.size:
                rem = state.copy()
                rem[maybe[: j + 1]] = BAD
                rem_bound = float(cb[later].max())
                rem_reuse = None
                if sb_out is not None:
                    rem_bound = min(rem_bound, float(sb_out[j]))
                    if j == 0 and (int(maybe[0]), BAD) in solved:
                        # the remainder excludes exactly maybe[0]: its LP was solved
                        rem_reuse = solved[(int(maybe[0]), BAD)][1:]
                if not self.prunable(rem_bound):
                    rem_order = maybe[j + 1 :] if self.options.inherit_order else None
                    self.push(Node(rem_bound, rem, depth, stored, rem_order, rem_reuse, self.node_trial))
            reuse = first_reuse
            if reuse is None and j == 0 and solved is not None and (int(maybe[0]), GOOD) in solved:
                reuse = solved[(int(maybe[0]), GOOD)][1:]
            if self.options.dive:
                return Node(float(cb[j]), child, depth + 1, reuse=reuse, trial=self.node_trial)
            self.push(Node(float(cb[j]), child, depth + 1, stored, trial=self.node_trial))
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
        if self.options.dive:
            dive_child = Node(float(cb[kept[0]]), states[0], depth + 1, reuse=first_reuse, trial=self.node_trial)
            start = 1
        for row in range(start, kept.size):
            self.push(Node(float(cb[kept[row]]), states[row], depth + 1, stored, trial=self.node_trial))
        return dive_child

    def process_fixed(self, bound, state, depth):
        """A node whose fixings changed it: processed again as the same node (counted once)."""
        self.nodes -= 1
        return self.process(Node(bound, state, depth, trial=self.node_trial))

    # -- main loop ------------------------------------------------------------------------
    def root_node(self):
        """The root phase; returns the root node to process, None when the root closed the
        search, or False when `after_root` took the problem elsewhere."""
        root_bound = self.initial()
        self.history.append((self.elapsed(), self.inc_value, root_bound))
        root_bound = self.root_phase(root_bound)
        self.current_bound = root_bound
        if self.after_root is not None and not self.closed and self.after_root(self, root_bound):
            self.handed_over = True  # the root region stays in `current_bound`
            return False
        return None if self.closed else Node(root_bound, self.gstate.copy(), 0)

    def run(self):
        """Search until proven, a limit, a stop request or Ctrl-C; returns ``(status, bound)``."""
        status = Status.OPTIMAL
        current = None
        try:
            subprocess = self.race.split and not self.race.is_main
            if subprocess:
                # a split's subprocess: the nodes handed over are in the queue (Race.adopt)
                self.history.append((self.elapsed(), self.inc_value, self.global_bound()))
            else:
                current = self.root_node()
            if current is False:
                return None, self.global_bound()
            if self.handoff is not None and (subprocess or current is not None):
                from ..dsearch import loader

                # numba loads in the background during the first nodes (a solve that
                # ends in its root never imports it)
                loader.start()
            while True:
                self.race.sync()
                if self.closed or self.race.closes():
                    self.heap.clear()
                    current = None
                    break
                if current is None:
                    while self.heap:
                        self.current_bound = -self.heap[0][0]  # the node in transit stays counted
                        negb, _, node = heapq.heappop(self.heap)
                        if self.prunable(-negb):
                            continue
                        current = node
                        break
                    if current is None:
                        if self.race.idle():  # a split: nodes may come from the other side
                            continue
                        break
                self.checkpoint()
                if self.budget.out_of_nodes(self.nodes):
                    status = Status.NODE_LIMIT
                    break
                if self.prunable(current.bound):
                    current = None
                    continue
                self.current_bound = current.bound
                self.progress(current.bound)
                t0, heuristics0 = time.perf_counter(), self.heuristic_time
                current = self.process(current)
                if self.node_trial:
                    # the heuristics run only on LP-branched nodes: not part of either arm's cost
                    self.charge(self.node_trial, time.perf_counter() - t0 - (self.heuristic_time - heuristics0))
                self.current_bound = None if current is None else current.bound
        except SearchStopped as stop:
            status = stop.status
        except KeyboardInterrupt:  # a SIGINT handler other than ours raised it
            status = Status.INTERRUPTED
        except MemoryError:
            # wherever it landed, the node being processed (`current`, or `current_bound` while
            # one is in transit) still covers its region, and the rest is in the heap or in
            # `pruned_max`: the bound below stays a proof, as after a stop at a check point
            status = Status.MEMORY_LIMIT
        finally:
            self.race.finish(status is Status.OPTIMAL)
        if self.incumbent is None:
            # stopped before the first heuristic finished: any k-set is an incumbent
            self.offer(np.argsort(-self.support_t.sum(axis=1), kind="stable")[: self.k])
        if status is not Status.OPTIMAL and self.race.closes():
            status = Status.OPTIMAL  # the raced search's last bound closes the gap
        open_bound = current.bound if current is not None else None
        if status is Status.OPTIMAL:
            self.current_bound = None
        elif current is not None:
            self.push(current._replace(basis=None, reuse=None))
        ub = self.global_bound(open_bound)
        if status is Status.MEMORY_LIMIT:
            ub = capped_by_trivial(self.problem, ub)
        self.history.append((self.elapsed(), self.inc_value, ub))
        self.progress(open_bound, force=True)
        return status, ub
