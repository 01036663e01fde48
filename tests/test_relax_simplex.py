"""The compiled dual simplex of the node LP (milpgrasp.solvers.relax.lp.CompiledLP) against
HiGHS (CardinalityLP, solved from scratch on the same rows and bounds), and method "bnb"
with it against brute force."""

import numpy as np
import pytest

from bank import brute_optimum, random_table, tol
from milpgrasp.solvers.bnb import branch_and_bound
from milpgrasp.solvers.relax import lagrangian_bound
from milpgrasp.solvers.relax.lp import CardinalityLP, CompiledLP


def highs_value(lp, lo, hi):
    """The same LP as `lp`'s (its rows, these bounds) by HiGHS from scratch."""
    ref = CardinalityLP(lp.n, lp.k)
    ref.add_rows(lp._a[: lp.n_rows], lp._b[: lp.n_rows])
    ref.set_bounds(lo, hi)
    sol = ref.solve()
    assert sol.ok
    return sol.value


def random_node(rng, n, k):
    """Bounds of a random node with at least one choice left: some z fixed at 1, some at 0."""
    while True:
        state = rng.integers(0, 3, n) * (rng.random(n) < 0.4)
        lo, hi = (state == 1).astype(float), (state != 2).astype(float)
        if lo.sum() <= k <= hi.sum() and (lo < hi).any():
            return lo, hi


def check_solution(lp, sol, lo, hi):
    """The point is feasible, its value is t, and the duals' Lagrangian bound equals it."""
    a, b = lp._a[: lp.n_rows], lp._b[: lp.n_rows]
    z = sol.z
    assert np.all(z >= lo - 1e-9) and np.all(z <= hi + 1e-9)
    assert z.sum() == pytest.approx(lp.k, abs=1e-8)
    assert (a @ z - b).min() == pytest.approx(sol.value, abs=1e-8)
    assert sol.lam.shape == (lp.n_rows,) and np.all(sol.lam >= 0) and sol.lam.sum() == pytest.approx(1.0)
    good, free = lo == 1, lo < hi
    bound = lagrangian_bound(sol.lam @ a, float(sol.lam @ b), good, free, lp.k - int(good.sum()))
    assert bound == pytest.approx(sol.value, abs=1e-8)


@pytest.mark.parametrize("seed", range(4))
def test_warm_node_sequences_match_highs(seed):
    """Nodes, rows added and idle rows deleted, as a search does, each solve warm from the last
    or from a stored basis: the value is HiGHS's and the solution checks out."""
    rng = np.random.default_rng(seed)
    for _ in range(15):
        n = int(rng.integers(3, 40))
        k = int(rng.integers(1, n))
        m = int(rng.integers(2, 80))
        a = rng.random((m, n)) - 0.3 * rng.random()
        b = 0.5 * rng.random(m)
        lp = CompiledLP(n, k)
        lp.add_rows(a[: m // 2], b[: m // 2])
        stored = None
        for step in range(8):
            if step == 3:
                lp.add_rows(a[m // 2 :], b[m // 2 :])
            if step == 5:
                lp.delete_rows(np.flatnonzero(lp.basic_rows())[:3])
            if step == 6 and stored is not None:
                lp.set_basis(stored)
            lo, hi = random_node(rng, n, k) if step else (np.zeros(n), np.ones(n))
            lp.set_bounds(lo, hi)
            sol = lp.solve()
            assert sol.ok
            assert sol.value == pytest.approx(highs_value(lp, lo, hi), abs=1e-8)
            check_solution(lp, sol, lo, hi)
            if step == 2:
                stored = lp.get_basis()
        assert lp.fallbacks == 0


def test_a_stored_basis_whose_tight_row_was_deleted_is_refused():
    rng = np.random.default_rng(7)
    n, k = 12, 4
    lp = CompiledLP(n, k)
    lp.add_rows(rng.random((30, n)), 0.3 * rng.random(30))
    lp.set_bounds(np.zeros(n), np.ones(n))
    lp.solve()
    stored = lp.get_basis()
    tight = np.flatnonzero(~lp.basic_rows())
    assert lp.set_basis(stored)
    lo, hi = np.zeros(n), np.ones(n)
    for _ in range(50):  # nodes until one of the stored tight rows is slack, then delete it
        lo, hi = random_node(rng, n, k)
        lp.set_bounds(lo, hi)
        lp.solve()
        slack = tight[lp.basic_rows()[tight]]
        if slack.size:
            break
    assert slack.size
    lp.delete_rows(slack[:1])
    assert not lp.set_basis(stored)
    sol = lp.solve()  # from the current basis
    assert sol.value == pytest.approx(highs_value(lp, lo, hi), abs=1e-8)


def test_deleting_a_tight_row_is_refused():
    lp = CompiledLP(5, 2)
    lp.add_rows(np.random.default_rng(0).random((6, 5)), np.zeros(6))
    lp.set_bounds(np.zeros(5), np.ones(5))
    lp.solve()
    with pytest.raises(ValueError, match="`rows` must have basic slacks"):
        lp.delete_rows(np.flatnonzero(~lp.basic_rows())[:1])
    with pytest.raises(ValueError, match="`rows` must lie in"):
        lp.delete_rows([6])


def test_the_highs_fallback_hands_its_basis_to_the_kernel():
    """The fallback's answer is HiGHS's, and its basis is optimal for the kernel at once."""
    rng = np.random.default_rng(3)
    n, k = 15, 5
    lp = CompiledLP(n, k)
    lp.add_rows(rng.random((40, n)), 0.3 * rng.random(40))
    lo, hi = random_node(rng, n, k)
    lp.set_bounds(lo, hi)
    sol = lp._highs(0)
    assert lp.fallbacks == 1 and sol.ok
    again = lp.solve()
    assert again.iterations == 0 and again.value == pytest.approx(sol.value, abs=1e-9)
    check_solution(lp, again, lo, hi)


@pytest.mark.parametrize("seed", range(3))
def test_bnb_with_the_compiled_lp_proves_the_brute_optimum(seed):
    problem = random_table(seed, n_directions=50, n_candidates=14, k=4, offset_scale=0.3)
    best = brute_optimum(problem)
    for lp_solver in ("compiled", "highs"):
        res = branch_and_bound(problem, lp_solver=lp_solver, race=None, engine="lp", handoff=None,
                               rel_gap=0.0)
        assert res.optimal
        assert res.grid_margin == pytest.approx(best, abs=tol(best))
        assert res.bound >= best - tol(best)


def test_the_compiled_row_values_and_set_margins_match_numpy():
    """The separation's row values (over the nonzero z) agree with the matrix product, and the
    set margin is numpy's axis-0 sum to the last bit (an incumbent's value never depends on the LP
    solver)."""
    from milpgrasp.solvers.bnb.heuristics import margin_of
    from milpgrasp.solvers.relax._simplex_kernel import set_margin
    from milpgrasp.solvers.relax.rows import row_family

    problem = random_table(5, n_directions=70, n_candidates=16, k=5, offset_scale=0.3)
    h, c = problem.support, problem.offset
    compiled = row_family(h, c, "qinf", compiled=True)
    rng = np.random.default_rng(0)
    support_t = np.ascontiguousarray(h.T)
    for _ in range(20):
        z = np.where(rng.random(16) < 0.5, 0.0, rng.random(16))
        np.testing.assert_allclose(compiled.values(z), h @ z - c, rtol=0, atol=1e-12)
        sel = np.sort(rng.choice(16, int(rng.integers(1, 8)), replace=False))
        assert set_margin(support_t, c, sel, np.empty(c.size)) == margin_of(support_t, c, "qinf", sel)


def test_the_compiled_fixing_and_child_bounds_match_numpy():
    """The compiled forms of forced_bounds and child_bounds (used with the compiled LP) give the
    numpy formulas' values, the same infinities and nans, ties included."""
    from milpgrasp.solvers.relax import child_bounds, forced_bounds
    from milpgrasp.solvers.relax._simplex_kernel import child_bounds_into, forced_bounds_into

    rng = np.random.default_rng(0)
    for _ in range(300):
        n = int(rng.integers(1, 40))
        g = rng.normal(size=n)
        if rng.random() < 0.3:
            g = np.round(g, 1)  # ties
        state = rng.integers(0, 3, n)
        good, free = state == 1, state == 0
        r = int(rng.integers(0, free.sum() + 1))
        got_in, got_out = np.empty(n), np.empty(n)
        forced_bounds_into(g, 0.3, good, free, r, got_in, got_out)
        for want, got in zip(forced_bounds(g, 0.3, good, free, r), (got_in, got_out)):
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)  # nan and inf where numpy has them
        maybe = rng.permutation(n)[: int(rng.integers(1, n + 1))]
        rr = int(rng.integers(1, maybe.size + 2))
        got = np.empty(maybe.size)
        child_bounds_into(g, 0.3, 1.5, maybe, rr, got)
        np.testing.assert_allclose(got, child_bounds(g, 0.3, 1.5, maybe, rr), rtol=0, atol=1e-12)
