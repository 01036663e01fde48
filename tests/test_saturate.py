"""SATURATE (Algorithm 2), saturate_indices, the alpha-relaxed variant and polish."""

import itertools
import math

import numpy as np
import pytest

from bank import bank, brute_best, random_table
from milpgrasp import SelectionProblem, Status, solve
from milpgrasp.solvers import method_options
from milpgrasp.solvers import saturate as sat
from milpgrasp.solvers.polish import polish_indices, polish_result
from milpgrasp.solvers.saturate import saturate_indices
from milpgrasp.solvers.saturate_relaxed import saturate_relaxed

BANK = bank()
IDS = [name for name, _ in BANK]
PROBLEMS = [p for _, p in BANK]
EMPTY = np.zeros(0, dtype=np.intp)


OPT = {name: brute_best(p)[0] for name, p in BANK}


def wrench_table(seed, n_candidates=40, k=8, n_directions=300, metric="qinf"):
    """Frictionless wrench-like table: unit normals on an ellipsoid, 6-D wrenches."""
    rng = np.random.default_rng(seed)
    axes = np.array([1.0, 0.7, 0.4])
    u = rng.normal(size=(n_candidates, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    p = u * axes
    nrm = -p / axes**2
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    w = np.hstack([nrm, np.cross(p, nrm)])
    y = rng.normal(size=(n_directions, 6))
    y /= np.linalg.norm(y, axis=1, keepdims=True)
    return SelectionProblem.from_table(np.maximum(y @ w.T, 0.0), k, metric=metric)


# -- validity and bounds on the bank ----------------------------------------------------
@pytest.mark.parametrize("method", ["saturate", "saturate+polish"])
@pytest.mark.parametrize("problem", PROBLEMS, ids=IDS)
def test_saturate_valid_and_below_brute_force(problem, method):
    res = solve(problem, method)
    assert res.selected.dtype.kind == "i"
    assert len(res.selected) == problem.k
    assert np.all(np.diff(res.selected) > 0)
    assert res.margin == problem.margin(res.selected)
    assert res.status is Status.HEURISTIC and res.bound is None
    assert res.method == method
    name = IDS[PROBLEMS.index(problem)]
    assert res.margin <= OPT[name] + 1e-12


@pytest.mark.parametrize("problem", PROBLEMS, ids=IDS)
def test_lower_and_upper_values_bracket_the_optimum(problem):
    tab = sat._table(problem)
    ub = tab.upper_value(EMPTY, np.arange(problem.n_candidates), problem.k)
    name = IDS[PROBLEMS.index(problem)]
    assert ub >= OPT[name] - 1e-12
    trace = []
    best, best_margin = sat._saturate_core(problem, EMPTY, EMPTY, 10, None, True, trace=trace)
    assert best_margin == pytest.approx(problem.margin(best), abs=1e-12)
    assert best_margin == max(t.margin for t in trace)


def test_saturate_beats_random_on_average():
    sat_m, rnd_m = [], []
    for seed in range(8):
        p = wrench_table(seed)
        sat_m.append(solve(p, "saturate").margin)
        rnd_m.append(solve(p, "random", rng=seed).margin)
    assert np.mean(sat_m) > np.mean(rnd_m)


def test_same_answer_twice_and_lazy_equals_full():
    for seed in range(6):
        for metric in ("qinf", "q1"):
            p = wrench_table(seed, metric=metric)
            a = solve(p, "saturate")
            b = solve(p, "saturate")
            c = solve(p, "saturate", lazy=False)
            assert a.selected.tolist() == b.selected.tolist()
            assert a.selected.tolist() == c.selected.tolist()


def test_shift_invariance_of_the_empty_set_convention():
    # q1: adding t to every entry and to the offset leaves every f_j unchanged, and with
    # it the choice of f_j(empty); qinf: a uniform offset shift moves every level alike
    for seed in range(4):
        base = random_table(seed, n_directions=60, n_candidates=12, k=4, metric="q1", offset_scale=0.3)
        moved = SelectionProblem.from_table(base.support + 5.0, 4, metric="q1", offset=base.offset + 5.0)
        assert saturate_indices(base).tolist() == saturate_indices(moved).tolist()
        q = random_table(seed, n_directions=60, n_candidates=12, k=4, offset_scale=0.3)
        shifted = SelectionProblem.from_table(q.support, 4, offset=q.offset + 0.75)
        assert saturate_indices(q).tolist() == saturate_indices(shifted).tolist()


def test_negative_entries_table_is_handled():
    # from_table may hold anything: the qinf objective is then neither monotone nor
    # submodular, the greedy falls back to full evaluation and the bounds stay valid
    rng = np.random.default_rng(7)
    for seed in range(5):
        table = rng.normal(size=(30, 9))
        p = SelectionProblem.from_table(table, 3)
        res = solve(p, "saturate")
        opt = brute_best(p)[0]
        assert res.margin <= opt + 1e-12
        tab = sat._table(p)
        assert not tab.submodular
        assert tab.upper_value(EMPTY, np.arange(9), 3) >= opt - 1e-12


# -- errata 6 ------------------------------------------------------------------------------
def test_errata6_best_set_over_levels_not_the_last_one():
    """The printed implementation returned the last greedy set; find cases where that
    set failed to saturate while an earlier one was better, and check we return the best."""
    found = 0
    for seed in range(40):
        p = random_table(seed, n_directions=40, n_candidates=12, k=3 + seed % 3)
        trace = []
        best, best_margin = sat._saturate_core(p, EMPTY, EMPTY, 10, None, True, trace=trace)
        last = trace[-1]
        earlier_success = any(t.saturated for t in trace[1:-1])
        if not last.saturated and earlier_success and last.margin < best_margin - 1e-9:
            found += 1
            res = solve(p, "saturate")
            assert res.margin == pytest.approx(max(t.margin for t in trace), abs=1e-12)
            assert res.margin > p.margin(last.selected)  # the printed answer is worse
    assert found >= 3


# -- include / exclude (the branch-and-bound interface) --------------------------------------
@pytest.mark.parametrize("polish", [False, True])
def test_include_exclude_respected(polish):
    rng = np.random.default_rng(3)
    for name, p in BANK:
        n, k = p.n_candidates, p.k
        perm = rng.permutation(n)
        n_inc = int(rng.integers(0, k + 1))
        n_exc = int(rng.integers(0, n - k + 1))
        inc, exc = perm[:n_inc], perm[n_inc : n_inc + n_exc]
        sel = saturate_indices(p, include=inc, exclude=exc, polish=polish)
        assert sel.tolist() == sorted(set(sel.tolist()))
        assert len(sel) == k
        assert set(inc.tolist()) <= set(sel.tolist())
        assert not set(exc.tolist()) & set(sel.tolist())
        assert p.margin(sel) <= brute_best(p, inc, exc)[0] + 1e-12
        tab = sat._table(p)
        free = np.setdiff1d(np.arange(n), np.concatenate([inc, exc]))
        assert tab.upper_value(np.sort(inc), free, k) >= brute_best(p, inc, exc)[0] - 1e-12


def test_include_everything_returns_it():
    p = BANK[3][1]
    inc = list(range(p.k))
    assert saturate_indices(p, include=inc).tolist() == inc


def test_saturate_indices_matches_saturate_without_constraints():
    for _, p in BANK:
        assert saturate_indices(p).tolist() == solve(p, "saturate").selected.tolist()


# -- bad options -------------------------------------------------------------------------
def test_bad_options():
    p = BANK[0][1]
    with pytest.raises(ValueError, match="`n_iter` must be >= 1"):
        solve(p, "saturate", n_iter=0)
    with pytest.raises(TypeError, match="`n_iter` must be an integer"):
        solve(p, "saturate", n_iter=2.5)
    with pytest.raises(ValueError, match="`tol` must be >= 0"):
        solve(p, "saturate", tol=-1.0)
    with pytest.raises(TypeError, match="`lazy` must be True or False"):
        solve(p, "saturate", lazy="yes")
    with pytest.raises(ValueError, match="`n_iter` must be >= 1"):
        saturate_indices(p, n_iter=0)
    with pytest.raises(ValueError, match="`include` and `exclude` overlap at \\[1\\]"):
        saturate_indices(p, include=[1], exclude=[1, 2])
    with pytest.raises(ValueError, match="`include` holds 3 indices, more than k=2"):
        saturate_indices(p, include=[0, 1, 2])
    with pytest.raises(ValueError, match="`exclude` leaves 1 candidates, fewer than k=2"):
        saturate_indices(p, exclude=list(range(9)))
    with pytest.raises(ValueError, match="`include` indices must lie in"):
        saturate_indices(p, include=[10])
    with pytest.raises(ValueError, match="`exclude` indices must be distinct"):
        saturate_indices(p, exclude=[3, 3])
    with pytest.raises(ValueError, match="`include` must be a 1-D sequence"):
        saturate_indices(p, include=[0.5])
    with pytest.raises(TypeError, match="`polish` must be True or False"):
        saturate_indices(p, polish=1)
    with pytest.raises(TypeError, match="`problem` must be a SelectionProblem"):
        saturate_indices(np.ones((3, 3)))
    with pytest.raises(ValueError, match="`max_swaps` must be >= 0"):
        solve(p, "saturate+polish", max_swaps=-1)
    with pytest.raises(ValueError, match="unknown option"):
        solve(p, "saturate", n_samples=3)


# -- history ----------------------------------------------------------------------------------
def test_history_is_an_increasing_anytime_record():
    p = wrench_table(1)
    for method in ("saturate", "saturate+polish"):
        res = solve(p, method)
        times = [h[0] for h in res.history]
        vals = [h[1] for h in res.history]
        assert res.history and all(math.isinf(h[2]) for h in res.history)
        assert times == sorted(times) and times[-1] <= res.wall_time
        assert all(b > a for a, b in zip(vals, vals[1:]))
        assert vals[-1] == pytest.approx(res.margin, abs=1e-9)


# -- polish ---------------------------------------------------------------------------------
@pytest.mark.parametrize("method", ["saturate", "greedy", "random", "uniform"])
def test_polish_never_lowers_and_reaches_a_swap_local_optimum(method):
    for name, p in BANK:
        opts = {"rng": 5} if method == "random" else {}
        plain = solve(p, method, **opts)
        pol = solve(p, method, polish=True, **opts)
        assert pol.method == method + "+polish"
        assert pol.margin >= plain.margin
        assert pol.margin <= OPT[name] + 1e-12
        # no single exchange raises the margin (checked by enumeration)
        sel = set(pol.selected.tolist())
        for o in sel:
            for i in set(range(p.n_candidates)) - sel:
                assert p.margin(sorted(sel - {o} | {i})) <= pol.margin + 1e-9


def test_polish_improves_a_bad_start_and_respects_fixed_indices():
    p = wrench_table(2, n_candidates=30, k=6)
    start = np.arange(6)
    sel, n_swaps = polish_indices(p, start)
    assert n_swaps > 0 and p.margin(sel) > p.margin(start)
    sel2, _ = polish_indices(p, start, include=[0, 1], exclude=list(range(20, 30)))
    assert {0, 1} <= set(sel2.tolist()) and max(sel2) < 20
    assert p.margin(sel2) >= p.margin(start)
    sel3, n3 = polish_indices(p, start, max_swaps=1)
    assert n3 == 1
    with pytest.raises(ValueError, match="`selected` must contain every index of `include`"):
        polish_indices(p, start, include=[7])


def test_polish_escapes_a_plateau():
    # from {0, 1} both rows sit at the minimum 1 and every single exchange raises only
    # one of them (the margin stays 1): the plain best-improvement rule stops there, the
    # plateau rule (fewer rows at the minimum) walks on to {2, 3} with margin 2
    support = np.array([[0.5, 0.5, 1.5, 0.5], [0.5, 0.5, 0.5, 1.5]])
    p = SelectionProblem.from_table(support, 2)
    for o, i in itertools.product([0, 1], [2, 3]):
        assert p.margin(sorted({0, 1} - {o} | {i})) == 1.0
    sel, n_swaps = polish_indices(p, [0, 1])
    assert sel.tolist() == [2, 3] and n_swaps == 2
    assert p.margin(sel) == brute_best(p)[0] == 2.0


def test_polish_result_checks_its_input():
    p = BANK[0][1]
    with pytest.raises(TypeError, match="`result` must be a SelectionResult"):
        polish_result(p, [0, 1])
    res = solve(p, "saturate")
    from dataclasses import replace

    with pytest.raises(ValueError, match="`result` must be a heuristic result"):
        polish_result(p, replace(res, status=Status.OPTIMAL))
    out = polish_result(p, res)
    assert out.method == "saturate+polish" and "swap" in out.message


# -- the alpha-relaxed variant ----------------------------------------------------------------
@pytest.mark.parametrize("metric", ["qinf", "q1"])
def test_relaxed_guarantee_against_brute_force(metric):
    rng = np.random.default_rng(11)
    for trial in range(25):
        n, d, k = 8, int(rng.integers(2, 7)), int(rng.integers(1, 4))
        table = rng.integers(0, 6, size=(d, n)).astype(float)
        offset = rng.integers(-1, 3, size=d).astype(float) if trial % 2 else None
        p = SelectionProblem.from_table(table, k, metric=metric, offset=offset)
        out = saturate_relaxed(p, scale=1.0)
        opt = brute_best(p)[0]
        assert out.alpha == pytest.approx(1 + math.log(max(table.sum(axis=0).max(), 1)))
        assert len(out.selected) <= math.floor(out.alpha * k)
        assert out.scaled_value >= opt  # integer table: the guarantee is exact
        if len(out.selected):
            assert out.margin == p.margin(out.selected) == out.scaled_value


def test_relaxed_on_wrench_tables_and_errors():
    p = wrench_table(0, n_candidates=20, k=4, n_directions=50)
    out = saturate_relaxed(p)
    assert out.scale == pytest.approx(100.0 / p.support.max())
    assert len(out.selected) <= min(math.floor(out.alpha * 4), 20)
    F = np.rint(p.support * out.scale)
    assert out.scaled_value == int(F[:, out.selected].sum(axis=1).min())
    with pytest.raises(ValueError, match="`problem` must have a non-negative support"):
        saturate_relaxed(SelectionProblem.from_table([[1.0, -1.0]], 1))
    with pytest.raises(ValueError, match="`scale` must be > 0"):
        saturate_relaxed(p, scale=0.0)


@pytest.mark.parametrize("metric", ["qinf", "q1"])
def test_polish_screening_on_many_rows_reaches_a_local_optimum(metric):
    # more rows than the screen (2 x 48): the screened search must still end at a
    # true swap local optimum, checked by enumerating every exchange
    for seed in range(3):
        p = wrench_table(seed, n_candidates=16, k=4, n_directions=300, metric=metric)
        sel, _ = polish_indices(p, np.arange(4))
        m = p.margin(sel)
        s = set(sel.tolist())
        for o in s:
            for i in set(range(16)) - s:
                assert p.margin(sorted(s - {o} | {i})) <= m + 1e-12


def test_saturate_polish_starts():
    for seed in range(4):
        p = wrench_table(seed, n_candidates=30, k=5)
        one = solve(p, "saturate+polish", n_starts=1)
        sat_sel = solve(p, "saturate").selected
        ref, _ = polish_indices(p, sat_sel)
        assert one.selected.tolist() == ref.tolist()
        margins = [solve(p, "saturate+polish", n_starts=n).margin for n in (1, 2, 3, 10)]
        assert margins == sorted(margins)
        assert margins[0] >= solve(p, "saturate").margin
    with pytest.raises(ValueError, match="`n_starts` must be >= 1"):
        solve(p, "saturate+polish", n_starts=0)


def test_saturate_polish_stop_ends_the_work_with_the_best_set_so_far():
    """The direction search's seed on its clock: `stop` is asked before every bisection
    step, every polish and every swap; True at once leaves the start set (the k largest
    column sums) and says so, never True is saturate_polish itself."""
    p = wrench_table(3, n_candidates=30, k=5)
    full = sat.saturate_polish(p)
    never = sat.stoppable_saturate_polish(p, stop=lambda: False)
    assert never.selected.tolist() == full.selected.tolist() and never.message == full.message
    calls = []
    early = sat.stoppable_saturate_polish(p, stop=lambda: calls.append(1) or True)
    assert len(calls) == 1  # asked once: the answer stands for the rest
    start = np.sort(np.argsort(-p.support.sum(axis=0), kind="stable")[: p.k])
    assert early.selected.tolist() == start.tolist()
    assert "0 of its sets polished" in early.message and "stopped early" in early.message
    seen = []
    later = sat.stoppable_saturate_polish(p, stop=lambda: seen.append(1) or len(seen) > 12)
    assert early.margin <= later.margin <= full.margin
    assert "stop" not in method_options("saturate+polish")  # a caller's clock, not a user option
    # polish itself, stopped before its setup, returns its start unchanged
    assert polish_indices(p, start, stop=lambda: True)[1] == 0


@pytest.mark.parametrize("shape", [(1, 1), (7, 6), (48, 6), (300, 13), (2000, 100)])
def test_single_precision_column_sums_match_numpy(shape):
    # chunked BLAS products (the last shape spans several chunks) against numpy's reduction,
    # with RuntimeWarnings from milpgrasp raised as errors (pyproject filterwarnings)
    rng = np.random.default_rng(shape[0])
    m = np.maximum(rng.normal(size=shape), 0.0).astype(np.float32)
    tab = sat._Table(random_table(0, n_directions=shape[0], n_candidates=3, k=1))
    got = tab._column_sums(m)
    assert got.dtype == np.float32
    np.testing.assert_allclose(got, m.astype(np.float64).sum(axis=0), rtol=1e-5, atol=1e-5)
