"""Tests of the branch-and-bound method "bnb" (Algorithm 3, errata 3 and 8 corrected)."""

import re
from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import linprog

from bank import SEARCH, all_margins, bank, brute_optimum, random_table, tol
from milpgrasp.problem import SelectionProblem
from milpgrasp.result import Status
from milpgrasp.solvers import solve
from milpgrasp.solvers.relax import CardinalityLP
from milpgrasp.solvers.bnb import (
    BAD,
    BnbOptions,
    FREE,
    GOOD,
    _Q1Rows,
    _Search,
    branch_and_bound,
    child_bounds,
    forced_bounds,
    lagrangian_bound,
)

BANK = bank()
IDS = [name for name, _ in BANK]


def root_lp(problem):
    """The Q∞ LP relaxation (eq. 27) solved from scratch with scipy, for the errata-8 premise."""
    h, c, k = problem.support, problem.offset, problem.k
    m, n = h.shape
    res = linprog(
        np.r_[np.zeros(n), -1.0],
        A_ub=np.hstack([-h, np.ones((m, 1))]),
        b_ub=-c,
        A_eq=np.r_[np.ones(n), 0.0][None],
        b_eq=[k],
        bounds=[(0, 1)] * n + [(None, None)],
        method="highs",
    )
    assert res.status == 0
    return res.x[:n], -res.fun




# -- agreement with brute force and with HiGHS MILP ----------------------------------------
@pytest.mark.parametrize("branching", ["strong", "lp", "row"])
@pytest.mark.parametrize("name, problem", BANK, ids=IDS)
def test_bank_matches_brute_force(name, problem, branching):
    opt = brute_optimum(problem)
    res = branch_and_bound(problem, rel_gap=0.0, branching=branching)
    assert res.status is Status.OPTIMAL
    assert res.method == "bnb"
    assert abs(res.margin - opt) <= tol(opt), name
    assert res.bound >= opt - tol(opt)  # the bound is a proof: never below the optimum
    assert res.bound - res.margin <= 1e-9 * max(1.0, abs(opt))


@pytest.mark.parametrize("name, problem", BANK[::3], ids=IDS[::3])
def test_bank_matches_milp(name, problem):
    ours = solve(problem, "bnb", rel_gap=1e-9)
    theirs = solve(problem, "milp", rel_gap=1e-9)
    assert theirs.status is Status.OPTIMAL
    assert ours.margin == pytest.approx(theirs.margin, rel=1e-6, abs=1e-6)


@pytest.mark.parametrize("metric", ["qinf", "q1"])
def test_default_rel_gap_certificate(metric):
    problem = random_table(7, n_directions=60, n_candidates=14, k=5, metric=metric, offset_scale=0.2)
    opt = brute_optimum(problem)
    res = solve(problem, "bnb")
    assert res.status is Status.OPTIMAL
    assert res.gap <= 1e-4
    assert res.bound >= opt - tol(opt)
    assert res.margin >= opt - 1e-4 * abs(opt) - tol(opt)


def test_paper_absolute_gap():
    problem = random_table(11, n_directions=60, n_candidates=16, k=5)
    opt = brute_optimum(problem)
    res = branch_and_bound(problem, rel_gap=0.0, abs_gap=0.01)
    assert res.status is Status.OPTIMAL
    assert res.margin >= opt - 0.01 - tol(opt)
    assert res.bound >= opt - tol(opt)
    assert res.bound - res.margin <= 0.01 + tol(opt)


@pytest.mark.parametrize("options", [dict(dive=False), dict(warm_start_bases=False), dict(heuristics=False),
                                     dict(rows_per_round=1, initial_rows=1), dict(branching="lp"),
                                     dict(lazy_children=False), dict(branching="lp", lazy_children=False),
                                     dict(reliability=1), dict(reliability=None), dict(strong_candidates=1),
                                     dict(max_rows=4), dict(max_rows=None), dict(strong_fix_rate=0.1),
                                     dict(strong_fix_rate=0.0), dict(inherit_order=True),
                                     dict(inherit_order=True, branching="lp")])
def test_search_variants_agree(options):
    for seed in (3, 4):
        problem = random_table(seed, n_directions=50, n_candidates=13, k=4)
        opt = brute_optimum(problem)
        res = branch_and_bound(problem, rel_gap=0.0, **options)
        assert res.status is Status.OPTIMAL
        assert abs(res.margin - opt) <= tol(opt)


# -- the Lagrangian bounds -----------------------------------------------------------------
def _random_node(rng, n, k):
    state = np.zeros(n, dtype=np.int8)
    perm = rng.permutation(n)
    n_good = rng.integers(0, k)
    n_bad = rng.integers(0, n - k + 1)
    state[perm[:n_good]] = GOOD
    state[perm[n_good : n_good + n_bad]] = BAD
    return state


def test_child_bounds_match_their_definition(rng, monkeypatch):
    """The (m, m) path and the heap path of child_bounds both give
    ``good_sum + g[maybe[i]] + top_{r-1}(g[maybe[i+1:]]) - lam_b``, -inf with too few left."""
    from milpgrasp.solvers.relax import bounds

    for trial in range(60):
        n = int(rng.integers(1, 14))
        g = rng.normal(size=n)
        maybe = rng.permutation(n)[: int(rng.integers(1, n + 1))]
        r = int(rng.integers(0, maybe.size + 3))
        expect = np.full(maybe.size, -np.inf)
        for i in range(maybe.size):
            rest = np.sort(g[maybe[i + 1 :]])[::-1]
            if rest.size >= r - 1:
                expect[i] = 0.3 + g[maybe[i]] + rest[: max(r - 1, 0)].sum() - 0.1
        for limit in (256, 0):
            monkeypatch.setattr(bounds, "_VECTOR_CHILDREN", limit)
            got = bounds.child_bounds(g, 0.1, 0.3, maybe, r)
            np.testing.assert_allclose(got, expect, rtol=0, atol=1e-12)


def test_lagrangian_bounds_are_valid(rng):
    """Every bound is >= the brute-force optimum of its region, for random weights lam."""
    for trial in range(40):
        problem = random_table(trial, n_directions=30, n_candidates=9, k=int(rng.integers(2, 6)), offset_scale=0.3)
        h, c, k, n = problem.support, problem.offset, problem.k, problem.n_candidates
        lam = rng.dirichlet(np.full(h.shape[0], 0.3))
        g, lam_b = lam @ h, float(lam @ c)
        state = _random_node(rng, n, k)
        good, free = state == GOOD, state == FREE
        r = k - int(good.sum())
        region = [v for v, s in all_margins(problem) if all(state[i] != BAD for i in s) and good[list(s)].sum() == good.sum()]
        node_bound = lagrangian_bound(g, lam_b, good, free, r)
        if region:
            assert node_bound >= max(region) - 1e-12
            # with lam the node's own LP duals, the bound equals the LP value; here any lam works
        else:
            assert node_bound == -np.inf
        # children of Algorithm 3 before their LPs: maybe in a random order
        maybe = rng.permutation(np.flatnonzero(free))
        if r >= 1:
            cb = child_bounds(g, lam_b, float(g[good].sum()), maybe, r)
            for i, b in enumerate(cb):
                child = state.copy()
                child[maybe[i]] = GOOD
                child[maybe[:i]] = BAD
                vals = [v for v, s in all_margins(problem) if all(child[j] != BAD for j in s) and all(j in s for j in np.flatnonzero(child == GOOD))]
                if vals:
                    assert b >= max(vals) - 1e-12
                else:
                    assert b == -np.inf
        b_in, b_out = forced_bounds(g, lam_b, good, free, r)
        for i in np.flatnonzero(free):
            for forced, b in ((GOOD, b_in[i]), (BAD, b_out[i])):
                child = state.copy()
                child[i] = forced
                vals = [v for v, s in all_margins(problem) if all(child[j] != BAD for j in s) and all(j in s for j in np.flatnonzero(child == GOOD))]
                if vals:
                    assert b >= max(vals) - 1e-12
                else:
                    assert b == -np.inf


def test_row_order_bounds_hold_for_every_child(rng):
    checked = 0
    for seed in range(6):
        problem = random_table(30 + seed, n_directions=50, n_candidates=11, k=4, offset_scale=0.3)
        search = _Search(problem, replace(SEARCH, branching="row"))
        search.offer(np.arange(problem.k))  # an incumbent, so that some children are pruned
        state = _random_node(rng, problem.n_candidates, problem.k)
        r = problem.k - int((state == GOOD).sum())
        free = np.flatnonzero(state == FREE)
        if r < 1 or free.size < r:
            continue
        z = np.zeros(problem.n_candidates)
        z[state == GOOD] = 1.0
        z[free] = r / free.size
        maybe, bounds = search.branching.order(search, state, z, r)
        assert sorted(maybe.tolist()) == free.tolist()
        margins = all_margins(problem)
        for i, b in enumerate(bounds):
            inside = [v for v, sel in margins
                      if set(np.flatnonzero(state == GOOD)) | {maybe[i]} <= set(sel)
                      and not set(maybe[:i]) & set(sel) and not set(np.flatnonzero(state == BAD)) & set(sel)]
            if inside:
                assert b >= max(inside) - 1e-9
                checked += 1
            else:
                assert b == -np.inf
    assert checked >= 10


def test_lagrangian_bound_with_lp_duals_is_the_lp_value():
    problem = random_table(5, n_directions=40, n_candidates=12, k=4)
    _, lp_value = root_lp(problem)
    lp = CardinalityLP(problem.n_candidates, problem.k)
    lp.add_rows(problem.support, problem.offset)
    lp.set_bounds(np.zeros(12), np.ones(12))
    sol = lp.solve()
    assert sol.ok and sol.lam.min() >= 0 and sol.lam.sum() == pytest.approx(1.0)
    g = sol.lam @ problem.support
    bound = lagrangian_bound(g, float(sol.lam @ problem.offset), np.zeros(12, bool), np.ones(12, bool), 4)
    assert bound == pytest.approx(lp_value, abs=1e-7)
    assert sol.value == pytest.approx(lp_value, abs=1e-7)


def test_persistent_lp_basis_survives_added_rows():
    problem = random_table(8, n_directions=60, n_candidates=15, k=5)
    h, c = problem.support, problem.offset
    lp = CardinalityLP(15, 5)
    lp.add_rows(h[:10], c[:10])
    lp.set_bounds(np.zeros(15), np.ones(15))
    lp.solve()
    stored = lp.get_basis()
    lp.add_rows(h[10:], c[10:])
    lower = np.zeros(15)
    lower[3] = 1.0
    lp.set_bounds(lower, np.ones(15))
    lp.set_basis(stored)
    warm = lp.solve()
    fresh = CardinalityLP(15, 5)
    fresh.add_rows(h, c)
    fresh.set_bounds(lower, np.ones(15))
    cold = fresh.solve()
    assert warm.ok and cold.ok
    assert warm.value == pytest.approx(cold.value, abs=1e-8)


def test_deleting_basic_rows_keeps_the_optimal_basis():
    problem = random_table(8, n_directions=60, n_candidates=15, k=5)
    h, c = problem.support, problem.offset
    lp = CardinalityLP(15, 5)
    lp.add_rows(h, c)
    lp.set_bounds(np.zeros(15), np.ones(15))
    before = lp.solve()
    stored = lp.get_basis()
    basic = lp.basic_rows()
    assert basic.sum() > 10 and (~basic).sum() >= 1
    with pytest.raises(ValueError, match="`rows` must have basic slacks"):
        lp.delete_rows(np.flatnonzero(~basic)[:1])
    with pytest.raises(ValueError, match="`rows` must lie in"):
        lp.delete_rows([60])
    lp.delete_rows(np.flatnonzero(basic))
    assert lp.n_rows == int((~basic).sum())
    after = lp.solve()
    assert after.ok and after.iterations == 0
    assert after.value == pytest.approx(before.value, abs=1e-10)
    # a basis stored before the deletion no longer matches the rows: it is not restored
    assert lp.set_basis(stored) is False
    assert lp.set_basis(lp.get_basis()) is True


@pytest.mark.parametrize("name, problem", BANK[::2], ids=IDS[::2])
def test_bank_with_row_deletion_matches_brute_force(name, problem):
    opt = brute_optimum(problem)
    res = branch_and_bound(problem, rel_gap=0.0, max_rows=3)
    assert res.status is Status.OPTIMAL
    assert abs(res.margin - opt) <= tol(opt), name
    assert res.bound >= opt - tol(opt)


def test_row_deletion_happens_on_a_larger_table():
    problem = random_table(21, n_directions=300, n_candidates=20, k=6)
    opt = brute_optimum(problem)
    res = branch_and_bound(problem, rel_gap=0.0, max_rows=10, heuristics=False, engine="lp")
    deleted = int(re.search(r"\((\d+) deleted\)", res.message).group(1))
    assert deleted > 0
    assert abs(res.margin - opt) <= tol(opt)


def test_q1_virtual_rows_reproduce_the_metric(rng):
    """Q1 as Q∞ over rows (j, nu): the minimum over the virtual rows is the Q1 margin."""
    problem = random_table(9, n_directions=25, n_candidates=8, k=3, metric="q1", offset_scale=0.4)
    rows = _Q1Rows(problem.support, problem.offset)
    for _ in range(20):
        sel = rng.choice(8, size=3, replace=False)
        z = np.zeros(8)
        z[sel] = 1.0
        assert rows.values(z).min() == pytest.approx(problem.margin(sel), abs=1e-12)
        a, b = rows.rows(np.arange(rows.n_total))
        assert (a @ z - b).min() == pytest.approx(problem.margin(sel), abs=1e-12)
    # for fractional z every virtual row is a valid upper bound of the assignment value
    z = rng.dirichlet(np.ones(8)) * 3
    z = np.minimum(z, 1.0)
    assert np.all(np.isfinite(rows.values(z)))


# -- errata 3: keep the GREATEST lower bound ------------------------------------------------
def test_incumbent_keeps_the_greatest_lower_bound():
    """The printed test ``if Q_lower < Q_glb`` would keep the worst set offered."""
    problem = random_table(2, n_directions=30, n_candidates=10, k=3)
    margins = sorted(all_margins(problem))
    worst, middle, best = margins[0], margins[len(margins) // 2], margins[-1]
    search = _Search(problem, SEARCH)
    for value, sel in (middle, best, worst):
        search.offer(list(sel))
    assert search.inc_value == pytest.approx(best[0])
    assert tuple(search.incumbent) == best[1]
    # and the whole search: the anytime incumbent only ever increases
    res = branch_and_bound(problem, heuristics=False)
    incumbents = [h[1] for h in res.history]
    assert incumbents == sorted(incumbents)
    assert res.margin == pytest.approx(best[0])


# -- errata 8: never fix a variable because the LP left it at 0 or 1 ----------------------------
def test_lp_integral_fixing_cuts_off_optima_exact_mode_does_not():
    cut_off, unsafe_missed = [], []
    for seed in range(20):
        problem = random_table(seed, n_candidates=12, k=4)
        z, _ = root_lp(problem)
        ones = set(np.flatnonzero(z > 1 - 1e-7).tolist())
        zeros = set(np.flatnonzero(z < 1e-7).tolist())
        margins = all_margins(problem)
        opt = max(v for v, _ in margins)
        optima = [set(s) for v, s in margins if v >= opt - 1e-9]
        if all(not ones <= o or o & zeros for o in optima):
            cut_off.append(seed)
            exact = branch_and_bound(problem, rel_gap=0.0, heuristics=False)
            assert exact.status is Status.OPTIMAL
            assert abs(exact.margin - opt) <= tol(opt), seed
            unsafe = branch_and_bound(problem, rel_gap=0.0, heuristics=False, fix_lp_integral=True)
            assert unsafe.status is Status.HEURISTIC and unsafe.bound is None
            if unsafe.margin < opt - 1e-6:
                unsafe_missed.append(seed)
    # the premise of errata 8 holds on many of these tables, and the unsafe fixing shows it
    assert len(cut_off) >= 5
    assert len(unsafe_missed) >= 3


# -- limits, history, progress ----------------------------------------------------------------------
def _medium():
    return random_table(21, n_directions=120, n_candidates=24, k=6)


def test_node_limit_returns_valid_bound():
    problem = _medium()
    opt = brute_optimum(problem)
    res = branch_and_bound(problem, node_limit=1, heuristics=False, rel_gap=0.0)
    assert res.status is Status.NODE_LIMIT
    assert res.nodes <= 1
    assert res.bound >= opt - tol(opt)
    assert res.margin <= opt + tol(opt)
    assert res.gap > 0


def test_time_limit_returns_valid_bound():
    problem = _medium()
    opt = brute_optimum(problem)
    res = branch_and_bound(problem, time_limit=1e-9, heuristics=False, rel_gap=0.0)
    assert res.status is Status.TIME_LIMIT
    assert res.bound >= opt - tol(opt)
    assert res.selected.size == problem.k


def test_history_is_a_valid_anytime_record():
    problem = _medium()
    opt = brute_optimum(problem)
    res = branch_and_bound(problem)
    assert res.status is Status.OPTIMAL
    times = [h[0] for h in res.history]
    assert times == sorted(times)
    for _, inc, ub in res.history:
        assert inc <= opt + tol(opt)
        assert ub >= inc
    assert res.history[-1][1] == pytest.approx(res.margin)
    assert res.history[0][2] >= opt - tol(opt)


def test_verbose_progress_lines(capsys):
    branch_and_bound(_medium(), verbose=True, engine="lp")
    out, err = capsys.readouterr()  # logging not configured: verbose=True shows the lines on stderr
    assert out == ""
    line = err.strip().splitlines()[-1]
    for word in ("nodes", "open", "incumbent", "bound", "gap", "elapsed"):
        assert word in line


def test_quiet_by_default(capsys):
    branch_and_bound(_medium())
    assert capsys.readouterr().out == ""


# -- input errors -----------------------------------------------------------------------------
@pytest.mark.parametrize(
    "options, exc, match",
    [
        (dict(rel_gap=-1.0), ValueError, "`rel_gap`"),
        (dict(abs_gap=-0.1), ValueError, "`abs_gap`"),
        (dict(time_limit=0.0), ValueError, "`time_limit`"),
        (dict(node_limit=0), ValueError, "`node_limit`"),
        (dict(node_limit=1.5), TypeError, "`node_limit`"),
        (dict(verbose="yes"), TypeError, "`verbose`"),
        (dict(fix_lp_integral=1), TypeError, "`fix_lp_integral`"),
        (dict(heuristic_share=2.0), ValueError, "`heuristic_share`"),
        (dict(rows_per_round=0), ValueError, "`rows_per_round`"),
        (dict(initial_rows=0), ValueError, "`initial_rows`"),
        (dict(dive=None), TypeError, "`dive`"),
        (dict(warm_start_bases="no"), TypeError, "`warm_start_bases`"),
        (dict(heuristics=0), TypeError, "`heuristics`"),
        (dict(lazy_children=1), TypeError, "`lazy_children`"),
        (dict(inherit_order="yes"), TypeError, "`inherit_order`"),
        (dict(branching="best"), ValueError, "`branching`"),
        (dict(strong_candidates=0), ValueError, "`strong_candidates`"),
        (dict(reliability=0), ValueError, "`reliability`"),
        (dict(max_rows=1), ValueError, "`max_rows`"),
        (dict(strong_fix_rate=1.5), ValueError, "`strong_fix_rate`"),
        (dict(max_rows=2.5), TypeError, "`max_rows`"),
        (dict(race="fast"), ValueError, "`race` must be one of"),
        (dict(race="strong"), ValueError, "`race` must differ from `branching`"),
        (dict(branching="row", race="row"), ValueError, "`race` must differ"),
        (dict(race_delay=-1.0), ValueError, "`race_delay`"),
        (dict(lp_solver="cplex"), ValueError, "`lp_solver`"),
        (dict(race_delay="soon"), TypeError, "`race_delay`"),
        (dict(incumbent=[0, 1]), ValueError, "`incumbent` is not a k-set.*exactly k="),
        (dict(incumbent=[0, 99, 2]), ValueError, "`incumbent` is not a k-set.*must lie in"),
        (dict(incumbent=[[0, 1, 2]]), ValueError, "`incumbent`"),
        (dict(separate=3), TypeError, "`separate` must be a callable"),
    ],
)
def test_option_errors(options, exc, match):
    with pytest.raises(exc, match=match):
        branch_and_bound(random_table(0), **options)


def test_options_are_checked_on_replace_and_internal_ones_are_not_public():
    with pytest.raises(ValueError, match="`rel_gap`"):
        replace(BnbOptions(), rel_gap=-1.0)
    with pytest.raises(ValueError, match="`race` must differ"):
        replace(BnbOptions(), branching="row", race="row")
    with pytest.raises(TypeError, match="nested"):
        branch_and_bound(random_table(0), nested=True)


def test_a_given_incumbent_is_kept_when_no_search_beats_it():
    # without it, one node and no heuristics end at a set of margin 0 here (the optimum is 0.93)
    problem = random_table(0, n_candidates=14, k=4)
    best = solve(problem, "brute").selected
    for engine in ("lp", "directions"):
        res = branch_and_bound(problem, incumbent=best[::-1], node_limit=1, heuristics=False, race=None,
                               engine=engine, handoff=None)
        assert res.grid_margin == pytest.approx(problem.margin(best), abs=1e-12), engine
        assert res.bound >= res.grid_margin
    assert BnbOptions(incumbent=np.array([3, 1])).incumbent == (3, 1)  # hashable
    with pytest.raises(ValueError, match="`incumbent` must be a 1-D sequence"):
        BnbOptions(incumbent=[0.5, 1.0])


def test_problem_type_error():
    with pytest.raises(TypeError, match="`problem`"):
        branch_and_bound(np.zeros((3, 3)))


def test_unknown_option_through_solve():
    with pytest.raises(ValueError, match="unknown option"):
        solve(random_table(0), "bnb", gap=0.1)


def test_single_candidate_and_all_candidates():
    table = np.array([[1.0, 0.2, 0.5], [0.0, 1.0, 0.5], [0.3, 0.3, 0.1]])
    for k in (1, 3):
        problem = SelectionProblem.from_table(table, k)
        res = branch_and_bound(problem)
        assert res.status is Status.OPTIMAL
        assert res.margin == pytest.approx(brute_optimum(problem))
