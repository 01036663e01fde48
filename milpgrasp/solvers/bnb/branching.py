"""The branching rules of bnb: how a node orders MAYBE, its free candidates.

Whatever the order, Algorithm 3's children partition the node: child ``i`` adds
``MAYBE_i`` to GOOD and ``MAYBE_1 .. MAYBE_{i-1}`` to BAD. A rule's :meth:`branch`
returns a :class:`Branch` (the order, and any bounds on the children it computed on the
way), a :class:`Fixing` (candidates it proved can be fixed; the node is then processed
again) or None (it proved the node holds no better k-set).

- ``"lp"`` (:class:`LpOrder`): the paper's order, the node's LP solution largest ``z``
  first, ties by the dual weight ``g``;
- ``"strong"`` (:class:`StrongBranching`, the default): reliability branching on the
  fractional candidates, then the rest in the paper's order;
- ``"row"`` (:class:`RowOrder`): one tight row's coefficients.

A *remainder* node is ordered like any other node by default; under ``inherit_order=True``
it keeps its parent's order (restricted to what is still free), except under ``"row"``,
which orders every node with an LP point by its own row.
"""

from typing import NamedTuple

import numpy as np

from ...tolerances import TOL
from ..relax.node import lp_order
from .node import BAD, FREE, GOOD

__all__ = ["Branch", "Fixing", "LpOrder", "RowOrder", "StrongBranching", "branching_rule"]


class Branch(NamedTuple):
    """How to branch a node.

    Attributes
    ----------
    maybe : (m,) int
        The node's free candidates in branching order.
    bounds : (m,) float or None
        Valid bounds on the children (child ``i`` forces ``maybe[i]`` in and
        ``maybe[:i]`` out), from the rule, or None.
    solved : dict or None
        The strong-branching LPs: ``(candidate, GOOD or BAD) -> (bound, z, g, lam_b)`` of
        the node with that candidate forced in or out (None unless strong-branched).
    """

    maybe: np.ndarray
    bounds: np.ndarray | None = None
    solved: dict | None = None


class Fixing(NamedTuple):
    """Free candidates proven fixable in (``fix_in``) and out (``fix_out``)."""

    fix_in: np.ndarray
    fix_out: np.ndarray


class LpOrder:
    """``branching="lp"``: Algorithm 3's order."""

    name = "lp"
    strong_solves = 0

    def branch(self, search, state, z, g, bound, r, order, converged):
        return Branch(lp_order(state, z, g, order))


class RowOrder:
    """``branching="row"``: branch on the row that leaves the fewest children.

    For a row ``t <= a . z - b`` and the free candidates in decreasing ``a``, child ``i``
    (forcing the ``i``-th in and the earlier ones out) can reach at most
    ``a(GOOD) + a_i + (the next r - 1 values) - b`` in that row: a valid bound on the
    child, which prunes every child past some position. Among the `candidates` rows
    tightest at the LP point, the one with the fewest surviving children gives MAYBE; the
    row bounds come with it.
    """

    name = "row"
    strong_solves = 0

    def __init__(self, candidates=32):
        self.candidates = candidates

    def branch(self, search, state, z, g, bound, r, order, converged):
        if z is None:
            return Branch(lp_order(state, z, g, order))
        return Branch(*self.order(search, state, z, r))

    def order(self, search, state, z, r):
        """``(maybe, bounds)``: MAYBE by the chosen row, and that row's child bounds."""
        good = state == GOOD
        fidx = np.flatnonzero(state == FREE)
        values = search.rows.family.values(z)
        n_cand = min(self.candidates, values.size)
        ids = np.argpartition(values, n_cand - 1)[:n_cand]
        a, b = search.rows.family.rows(ids)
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
        alive = ~search.prunable_many(bounds.ravel()).reshape(bounds.shape)
        count = alive.sum(axis=1)
        best = int(np.argmin(count))
        return fidx[order[best]], bounds[best]


class StrongBranching:
    """``branching="strong"``: reliability branching over the fractional free candidates.

    A candidate's branches are scored by the LP bounds of forcing it in and out: solved
    (strong branching) until its pseudocosts -- the average bound decrease per unit
    change of ``z`` -- rest on `reliability` samples each way, estimated from them
    afterwards; while at least `fix_rate` of the strong-branched candidates (after 20)
    had a side within the tolerance, every fractional candidate is solved. At most
    `candidates` are solved per node, with a lookahead of 4 without improvement. A solved
    side within the tolerance of the incumbent fixes the candidate the other way.
    Only a node of Algorithm 3 whose LP converged is strong-branched; the others take
    :func:`lp_order`.
    """

    name = "strong"

    def __init__(self, n_candidates, *, candidates=12, reliability=None, fix_rate=None):
        self.candidates = candidates
        self.reliability = np.inf if reliability is None else reliability
        self.fix_rate = fix_rate
        self.lookahead = 4
        self.solved_first = True
        self.pseudocosts = np.zeros((4, n_candidates))  # sum/count of "in" and "out" bound drops per unit
        self.tried = self.fixed = 0  # strong-branched candidates, and those fixed
        self.strong_solves = 0
        self.lps = {}

    def branch(self, search, state, z, g, bound, r, order, converged):
        if order is not None or z is None or not converged:
            return Branch(lp_order(state, z, g, order))
        out = self.score(search, state, z, bound)
        if out is None:
            return None
        fix_in, fix_out, cand, scores = out
        if fix_in.size or fix_out.size:
            return Fixing(fix_in, fix_out)
        if search.kernels is not None:
            maybe = np.empty(state.size, dtype=np.int64)
            maybe = maybe[: search.kernels.branching_order(state, z, g, cand, scores, maybe)]
            return Branch(maybe, solved=self.lps)
        others = state == FREE
        others[cand] = False
        rest = np.flatnonzero(others)
        rest = rest[np.lexsort((-g[rest], -z[rest]))]
        maybe = np.concatenate([cand[np.argsort(-scores, kind="stable")], rest])
        return Branch(maybe, solved=self.lps)

    def estimates(self, cand, zc, eps):
        """The pseudocost scores of the candidates `cand` (at ``z = zc``) and whether they are
        reliable (:func:`~..relax._node_kernels.pseudocost_scores` compiles the same)."""
        pc = self.pseudocosts
        seen_in, seen_out = pc[1, cand] > 0, pc[3, cand] > 0
        mean_in = pc[0, cand] / np.maximum(pc[1, cand], 1)
        mean_out = pc[2, cand] / np.maximum(pc[3, cand], 1)
        avg_in = mean_in[seen_in].mean() if seen_in.any() else 1.0
        avg_out = mean_out[seen_out].mean() if seen_out.any() else 1.0
        est_in = np.where(seen_in, mean_in, avg_in) * (1.0 - zc)
        est_out = np.where(seen_out, mean_out, avg_out) * zc
        scores = np.maximum(est_in, eps) * np.maximum(est_out, eps)
        reliable = (pc[1, cand] >= self.reliability) & (pc[3, cand] >= self.reliability)
        return scores, reliable

    def score(self, search, state, z, bound):
        """Strong-branch and score the fractional candidates.

        Returns ``(fix_in, fix_out, candidates, scores)`` -- candidates whose solved "out"
        (resp. "in") branch is within the tolerance of the incumbent, and the product
        score of the bound decreases -- or None when both solved branches of one
        candidate are.
        """
        self.lps = {}
        eps = 1e-9 * max(1.0, abs(bound))
        pc = self.pseudocosts
        if search.kernels is not None:
            n = state.size
            cand, scores, reliable = np.empty(n, dtype=np.int64), np.empty(n), np.empty(n, dtype=bool)
            nc = search.kernels.pseudocost_scores(state, z, pc, float(self.reliability), TOL.integrality, eps,
                                                  cand, scores, reliable)
            cand, scores, reliable = cand[:nc], scores[:nc], reliable[:nc]
        else:
            cand = np.flatnonzero((state == FREE) & (z > TOL.integrality) & (z < 1.0 - TOL.integrality))
            scores, reliable = self.estimates(cand, z[cand], eps)
        none = np.zeros(0, np.int64)
        if cand.size == 0:
            return none, none, cand, np.zeros(0)
        if self.fix_rate is not None and self.tried >= 20:
            if self.fixed >= self.fix_rate * self.tried:
                reliable[:] = False  # strong branching keeps fixing candidates: keep solving it
        # strong-branch the unreliable candidates, most promising first
        todo = np.flatnonzero(~reliable)
        if todo.size == 0:  # every candidate reliable (most nodes): nothing solved, nothing fixed
            return none, none, cand, -1.0 / (1.0 + np.maximum(scores, 0.0)) if self.solved_first else scores
        lp = search.rows.lp
        zc = z[cand]
        todo = todo[np.argsort(-scores[todo], kind="stable")][: self.candidates]
        basis = lp.get_basis() if todo.size else None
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
                lp.set_basis(basis)
                out = search.solve_node_lp(child, bound)
                res.append(-np.inf if out is None else out[0])
                if out is not None and out[4]:
                    self.lps[(int(i), forced)] = (out[0], out[1], out[2], out[3])
            self.strong_solves += 2
            b_in, b_out = res
            dead_in[pos] = b_in == -np.inf or search.prunable(b_in)
            dead_out[pos] = b_out == -np.inf or search.prunable(b_out)
            self.tried += 1
            self.fixed += bool(dead_in[pos] or dead_out[pos])
            if dead_in[pos] and dead_out[pos]:
                lp.set_basis(basis)
                return None
            d_in = max(bound - b_in, 0.0) if np.isfinite(b_in) else max(bound - search.inc_value, 0.0)
            d_out = max(bound - b_out, 0.0) if np.isfinite(b_out) else max(bound - search.inc_value, 0.0)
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
            lp.set_basis(basis)
        if self.solved_first:
            # rank the candidates whose branches were solved ahead of mere estimates
            scores = np.where(solved, scores, -1.0 / (1.0 + np.maximum(scores, 0.0)))
        return cand[dead_out], cand[dead_in], cand, scores


def branching_rule(options, n_candidates):
    """The rule ``options.branching`` names, for a search over `n_candidates`."""
    if options.branching == "strong":
        return StrongBranching(
            n_candidates,
            candidates=options.strong_candidates,
            reliability=options.reliability,
            fix_rate=options.strong_fix_rate,
        )
    return RowOrder() if options.branching == "row" else LpOrder()
