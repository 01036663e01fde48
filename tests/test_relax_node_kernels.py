"""The compiled node steps of method "bnb" (milpgrasp.solvers.relax._node_kernels) against the
NumPy forms they replace, ties and infinities included, and the compiled LP's weights against
the formulas of its solution."""

from types import SimpleNamespace

import numpy as np
import pytest

from bank import brute_optimum, random_table, tol
from milpgrasp.solvers.bnb import branch_and_bound
from milpgrasp.solvers.bnb.branching import StrongBranching
from milpgrasp.solvers.bnb.search import _Search
from milpgrasp.solvers.relax import forced_bounds, lagrangian_bound, lp_rounding
from milpgrasp.solvers.relax import _node_kernels as nk
from milpgrasp.solvers.relax.lp import CompiledLP
from milpgrasp.solvers.relax.rows import _most_violated, row_family


def numpy_search(inc, abs_gap=0.0, rel_gap=1e-3):
    """What `_Search.prunable_many` reads, on its NumPy path."""
    return SimpleNamespace(compiled_node=False, incumbent=None if inc is None else np.zeros(1),
                           inc_value=-np.inf if inc is None else inc, abs_gap=abs_gap, rel_gap=rel_gap,
                           pruned_max=-np.inf)


def random_state(rng, n, k):
    """A node state holding k-sets: some GOOD, some BAD, the rest FREE (int8, as the searches')."""
    while True:
        state = (rng.integers(0, 3, n) * (rng.random(n) < 0.5)).astype(np.int8)
        good, free = (state == 1).sum(), (state == 0).sum()
        if good <= k <= good + free:
            return state


def test_the_prune_mask_is_prunable_many():
    rng = np.random.default_rng(0)
    for trial in range(200):
        bounds = rng.normal(size=int(rng.integers(1, 30)))
        bounds[rng.random(bounds.size) < 0.2] = -np.inf
        bounds[rng.random(bounds.size) < 0.1] = np.inf  # no bound: never pruned
        inc = None if trial % 7 == 0 else float(rng.normal())
        bounds[rng.random(bounds.size) < 0.3] = (inc or 0.0) + 1e-4 * rng.random()  # within the tolerance
        ref = numpy_search(inc, abs_gap=float(rng.choice([0.0, 1e-3])))
        want = _Search.prunable_many(ref, bounds)
        out = np.empty(bounds.size, dtype=bool)
        top = nk.prune_mask(bounds, inc is not None, ref.inc_value, ref.abs_gap, ref.rel_gap, out)
        np.testing.assert_array_equal(out, want)
        assert max(top, -np.inf) == ref.pruned_max
        one = numpy_search(inc, abs_gap=ref.abs_gap)  # the scalar test of a node, bound by bound
        np.testing.assert_array_equal([_Search.prunable(one, float(b)) for b in bounds], want)
        assert one.pruned_max == ref.pruned_max


def test_the_compiled_rounding_and_lagrangian_bounds_are_the_numpy_ones():
    rng = np.random.default_rng(1)
    for _ in range(200):
        n = int(rng.integers(2, 30))
        k = int(rng.integers(1, n))
        state = random_state(rng, n, k)
        z = np.round(rng.random(n), 1)  # ties in z, broken by g and then by index
        g = np.round(rng.normal(size=n), 1)
        sel = np.empty(max(n, k), dtype=np.int64)
        got = sel[: nk.lp_rounding_into(state, z, g, k, sel)]
        np.testing.assert_array_equal(got, lp_rounding(state, z, g, k))
        good, free = state == 1, state == 0
        for kk in (k, k + n):  # and a k the node cannot reach: -inf
            want = lagrangian_bound(g, 0.3, good, free, kk - int(good.sum()))
            assert nk.lagrangian_state(g, 0.3, state, kk, np.empty(n)) == pytest.approx(want, abs=1e-12)
        g_all = rng.normal(size=(3, n))
        lam_b = rng.normal(size=3)
        want = min(lagrangian_bound(g_all[i], lam_b[i], good, free, k - int(good.sum())) for i in range(3))
        assert nk.root_duals_min(g_all, lam_b, state, k, np.empty(n)) == pytest.approx(want, abs=1e-12)


def test_the_compiled_fixing_step_fixes_what_the_numpy_bounds_prune():
    rng = np.random.default_rng(2)
    seen = {-1: 0, 0: 0, "fixed": 0}
    for trial in range(300):
        n = int(rng.integers(2, 25))
        k = int(rng.integers(1, n))
        state = random_state(rng, n, k)
        g = np.round(rng.normal(size=n), 1)
        good, free = state == 1, state == 0
        r = k - int(good.sum())
        b_in, b_out = np.empty(n), np.empty(n)  # the compiled bounds (numpy's to 1e-12, test_relax_simplex)
        nk.forced_bounds_into(g, 0.2, good, free, r, b_in, b_out)
        np.testing.assert_allclose(np.stack([b_in, b_out]), np.stack(forced_bounds(g, 0.2, good, free, r)), atol=1e-12)
        fidx = np.flatnonzero(free)
        values = np.concatenate([b_in[fidx], b_out[fidx], [0.0]])
        inc = float(np.quantile(values[np.isfinite(values)], rng.random()))
        ref = numpy_search(None if trial % 11 == 0 else inc)
        dead_in = _Search.prunable_many(ref, b_in[fidx])
        dead_out = _Search.prunable_many(ref, b_out[fidx])
        got_state = state.copy()
        fixed, top = nk.fix_by_bounds(g, 0.2, got_state, k, ref.incumbent is not None, ref.inc_value, 0.0, 1e-3,
                                      np.empty(n), np.empty(n), np.empty(n, dtype=bool))
        assert max(top, -np.inf) == ref.pruned_max
        if np.any(dead_in & dead_out):
            assert fixed == -1
            np.testing.assert_array_equal(got_state, state)
            seen[-1] += 1
            continue
        want = state.copy()
        want[fidx[dead_in]] = 2
        want[fidx[dead_out]] = 1
        np.testing.assert_array_equal(got_state, want)
        assert fixed == int(dead_in.sum() + dead_out.sum())
        seen[0 if fixed == 0 else "fixed"] += 1
    assert min(seen.values()) > 10  # every outcome was exercised


def test_the_compiled_lps_weights_and_the_separation_scan():
    rng = np.random.default_rng(3)
    problem = random_table(3, n_directions=60, n_candidates=12, k=4, offset_scale=0.3)
    lp = CompiledLP(12, 4)
    lp.add_rows(problem.support[:15], problem.offset[:15])
    sol = lp.solve()
    assert sol.ok
    a, b = lp._a[: lp.n_rows], lp._b[: lp.n_rows]
    dual = np.maximum(lp._y[: lp.n_rows], 0.0)
    np.testing.assert_allclose(sol.lam, dual / dual.sum(), rtol=0, atol=1e-15)
    np.testing.assert_allclose(sol.g, sol.lam @ a, rtol=0, atol=1e-12)
    assert sol.lam_b == pytest.approx(float(sol.lam @ b), abs=1e-12)
    np.testing.assert_array_equal(sol.z, np.clip(lp._x[:12], 0.0, 1.0))
    family = row_family(problem.support, problem.offset, "qinf", compiled=True)
    for _ in range(20):
        z = np.where(rng.random(12) < 0.5, 0.0, rng.random(12))
        values = problem.support @ z - problem.offset
        level = float(np.quantile(values, rng.random()))
        fresh = row_family(problem.support, problem.offset, "qinf", compiled=True)
        minv, ids = fresh.most_violated(z, level, 1e-9, 5)
        want_min, want_ids = _most_violated(values, level, 1e-9, 5)
        assert minv == pytest.approx(want_min, abs=1e-12)
        np.testing.assert_array_equal(np.sort(ids), np.sort(want_ids))
        np.testing.assert_allclose(family.values(z), values, rtol=0, atol=1e-12)


def test_the_compiled_pseudocost_scores_and_order_are_the_numpy_ones():
    rng = np.random.default_rng(4)
    for _ in range(200):
        n = int(rng.integers(2, 30))
        state = random_state(rng, n, 1)
        z = np.where(rng.random(n) < 0.4, rng.integers(0, 2, n).astype(float), np.round(rng.random(n), 1))
        g = np.round(rng.normal(size=n), 1)
        rule = StrongBranching(n, reliability=2)
        rule.pseudocosts[:] = rng.random((4, n)) * (rng.random((4, n)) < 0.6)
        rule.pseudocosts[[1, 3]] = np.round(3 * rule.pseudocosts[[1, 3]])
        eps = 1e-9
        cand, scores, reliable = np.empty(n, dtype=np.int64), np.empty(n), np.empty(n, dtype=bool)
        nc = nk.pseudocost_scores(state, z, rule.pseudocosts, 2.0, 1e-6, eps, cand, scores, reliable)
        want_cand = np.flatnonzero((state == 0) & (z > 1e-6) & (z < 1.0 - 1e-6))
        np.testing.assert_array_equal(cand[:nc], want_cand)
        want_scores, want_reliable = rule.estimates(want_cand, z[want_cand], eps)
        np.testing.assert_allclose(scores[:nc], want_scores, rtol=1e-12, atol=0)
        np.testing.assert_array_equal(reliable[:nc], want_reliable)
        scores = np.round(scores[:nc], 1)  # ties, in cand's order
        others = state == 0
        others[want_cand] = False
        rest = np.flatnonzero(others)
        want = np.concatenate([want_cand[np.argsort(-scores, kind="stable")],
                               rest[np.lexsort((-g[rest], -z[rest]))]])
        maybe = np.empty(n, dtype=np.int64)
        np.testing.assert_array_equal(maybe[: nk.branching_order(state, z, g, want_cand, scores, maybe)], want)


@pytest.mark.parametrize("seed", range(3))
def test_bnb_with_the_compiled_node_steps_proves_the_brute_optimum(seed):
    """Q-inf with the compiled LP takes every compiled node step (with strong branching, the
    default): the brute-force optimum and a bound above it."""
    problem = random_table(10 + seed, n_directions=60, n_candidates=16, k=5, offset_scale=0.3)
    best = brute_optimum(problem)
    options = dict(race=None, engine="lp", handoff=None, rel_gap=0.0, heuristics=False)
    res = branch_and_bound(problem, lp_solver="compiled", **options)
    assert res.optimal and res.grid_margin == pytest.approx(best, abs=tol(best))
    assert res.bound >= best - tol(best)


def test_a_sets_margin_over_the_lps_rows_bounds_its_margin_to_the_last_bit():
    """`rows_upper` (the skip of a rounding's full margin) is `set_margin` over the LP's rows: at
    least the margin over all rows, and equal to it when the LP holds the set's weakest row."""
    from milpgrasp.solvers.relax._simplex_kernel import set_margin

    rng = np.random.default_rng(5)
    problem = random_table(5, n_directions=80, n_candidates=15, k=5, offset_scale=0.3)
    h, c = problem.support, problem.offset
    support_t = np.ascontiguousarray(h.T)
    for _ in range(50):
        sel = np.sort(rng.choice(15, int(rng.integers(1, 8)), replace=False))
        rows = rng.choice(80, int(rng.integers(1, 80)), replace=False)
        lp = CompiledLP(15, 5)
        lp.add_rows(h[rows], c[rows])
        got = nk.rows_upper(lp._a, lp._b, lp.n_rows, sel)
        assert got == set_margin(np.ascontiguousarray(h[rows].T), c[rows], sel, np.empty(rows.size))
        full = set_margin(support_t, c, sel, np.empty(80))
        assert got >= full
        if int(np.argmin(h[:, sel].sum(axis=1) - c)) in rows:
            assert got == full
