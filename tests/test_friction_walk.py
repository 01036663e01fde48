"""The heuristic walk of the true-metric loop with friction: creeping cuts and the walk's budget
(solvers/_lazy_cheap.py ``CheapLooks._cut``, solvers/_walk.py).

Independent references: the model's exact support values (a row the loop appends must be the
support of its direction, computed here by :func:`milpgrasp.oracle.direction_rows`), the oracle's
certified brackets, and dense random sampling (no certified lower end above a sampled value).
"""

import math
import time

import numpy as np

import milpgrasp as mg
from milpgrasp.oracle import direction_rows, true_quality
from milpgrasp.solvers import _lazy_cheap, _walk, lazy
from milpgrasp.tolerances import TOL


def _problem(k=3, n=10):
    return mg.problem_from_model("gun", k=k, n_candidates=n, friction=mg.Coulomb(0.5), resolution=2, seed=1)


def _phi(problem, sel, y):
    support, offset = direction_rows(problem, np.atleast_2d(y))
    return float(support[0, sel].sum() - offset[0])


def _between(problem, sel, start, end, target):
    """A unit direction on the arc from `start` to `end` where the set's exact value is `target`
    (bisection on a continuous function whose value at `start` is above it and at `end` below)."""
    lo, hi = 0.0, 1.0
    y = start
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        y = (1 - mid) * start + mid * end
        y = y / np.linalg.norm(y)
        if _phi(problem, sel, y) > target:
            lo = mid
        else:
            hi = mid
    y = (1 - hi) * start + hi * end
    return y / np.linalg.norm(y)


def _dense_min(problem, sel):
    sampled = np.random.default_rng(3).standard_normal((20_000, problem.geometry.dim))
    support, offset = direction_rows(problem, sampled)
    return float((support[:, sel].sum(axis=1) - offset).min())


def _grid_best(problem):
    import itertools

    return np.array(max(itertools.combinations(range(problem.n_candidates), problem.k), key=problem.margin))


def test_a_creeping_cut_skips_that_cheap_look_next_and_the_oracle_then_decides():
    """A cheap cut smaller than _CREEP of the set's table value (a descent creeping down a kink):
    its row is kept (the exact support), the set's next look skips the quick look, a second such
    cut by the deep look skips that too, and the oracle answers; a deep cut is not creeping."""
    problem = _problem()
    sel = _grid_best(problem)
    values = problem.values(sel)
    margin = float(values.min())
    truth = true_quality(problem, sel)
    assert truth.upper < margin * (1 - 10 * _lazy_cheap._CREEP)  # the grid overstates the set well beyond a creep
    start = problem.geometry.directions[int(np.argmin(values))]
    worst = truth.directions[0]
    tiny = _between(problem, sel, start, worst, margin * (1 - 0.25 * _lazy_cheap._CREEP))
    assert margin - 0.5 * _lazy_cheap._CREEP * margin < _phi(problem, sel, tiny) < margin - TOL.bound * margin

    loop = lazy._Loop(problem, time.perf_counter(), None)
    asked = []
    answers = [tiny[None]]

    def probe(table, selected, deep=False):
        asked.append(deep)
        return answers.pop(0) if answers else None

    loop.probe = probe
    key = tuple(int(i) for i in sel)
    assert loop.local_cut(sel) and loop.creeping[key] == 1
    support, offset = direction_rows(problem, tiny[None])
    np.testing.assert_array_equal(loop.current.support[-1], support[0])
    np.testing.assert_array_equal(loop.current.offset[-1], offset[0])
    assert not loop.local_cut(sel) and asked == [False]  # the quick look is skipped: no probe
    # the deep look still runs; a creeping deep cut marks it too
    m1 = float(loop.current.values(sel).min())
    tiny2 = _between(problem, sel, tiny, worst, m1 * (1 - 0.25 * _lazy_cheap._CREEP))
    answers.append(tiny2[None])
    assert loop.deep_cut(sel) and loop.creeping[key] == 2 and asked == [False, True]
    assert not loop.deep_cut(sel) and asked == [False, True]
    # what is left is the oracle: it cuts or certifies the set, never below its certified value
    cut = not loop.advance(sel, polish=False)
    assert asked == [False, True]
    upper, lower, _, _ = loop.known[key]
    assert upper <= m1 and (cut or math.isfinite(lower))
    assert lower <= _dense_min(problem, sel) + 1e-9
    added = loop.current.support[problem.n_directions:]
    assert float((added[:, sel].sum(axis=1) - loop.current.offset[problem.n_directions:]).min()) >= truth.lower - 1e-9

    # a cut deeper than _CREEP is an ordinary one
    fresh = lazy._Loop(problem, time.perf_counter(), None)
    fresh.probe = lambda table, selected, deep=False: worst[None]
    assert fresh.local_cut(sel) and not fresh.creeping


def test_the_walk_budget_applies_to_heuristic_starts_with_friction_above_the_kicks_k():
    loop = lazy._Loop(_problem(k=7, n=12), time.perf_counter(), None)
    assert loop.walk_budget(np.arange(7)) is None  # not a heuristic with friction (an exact method's start)
    loop.may_shorten = True
    assert loop.walk_budget(np.arange(7)) == _walk.WALK_ROUNDS
    assert loop.walk_budget(np.arange(6)) is None  # k <= KICK_MAX_K: the kicks follow, the walks stay whole
    loop.kicking = True
    assert loop.walk_budget(np.arange(7)) is None  # a kick has its own budget
    budget = _walk.WALK_ROUNDS
    assert not loop.walk_over(None, 10**6) and not loop.walk_over(budget, budget) and loop.walks_cut == 0
    # past the budget: the oracle's looks only, for WALK_ORACLE_ROUNDS rounds, then the walk ends
    assert not loop.walk_over(budget, budget + 1) and loop.oracle_only and loop.walks_cut == 1
    assert [loop.walk_over(budget, budget + 2 + i) for i in range(_walk.WALK_ORACLE_ROUNDS + 1)] == \
        [False] * _walk.WALK_ORACLE_ROUNDS + [True]
    loop.walk_budget(np.arange(7))
    assert not loop.oracle_only  # a new walk has every look again


def test_the_walk_budget_counts_rounds_so_a_solve_is_the_same_at_any_speed(monkeypatch):
    """The same problem gives the same set whether the walks' looks are slow or fast (a budget of
    rounds, not seconds: a CPU budget let a sweep's row and the same solve run beside it differ)."""
    monkeypatch.setattr(_walk, "WALK_ROUNDS", 2)
    problem = _problem(k=7, n=14)
    fast = mg.solve(problem)
    slow_advance = lazy._Loop.advance

    def slow(self, selected, polish):
        time.sleep(0.02)
        return slow_advance(self, selected, polish)

    monkeypatch.setattr(lazy._Loop, "advance", slow)
    slow_res = mg.solve(problem)
    assert "walked past their budget" in fast.message
    assert fast.selected.tolist() == slow_res.selected.tolist() and fast.margin == slow_res.margin


def test_a_walk_past_its_budget_asks_no_cheap_look(monkeypatch):
    """With oracle_only, a round's look is the oracle's: neither the quick nor the deep look runs."""
    problem = _problem()
    loop = lazy._Loop(problem, time.perf_counter(), None)
    loop.oracle_only = True
    asked = []
    loop.probe = lambda table, selected, deep=False: asked.append(deep)
    sel = _grid_best(problem)
    loop.advance(sel, polish=False)
    assert asked == [] and tuple(int(i) for i in sel) in loop.known


def test_a_solve_whose_walks_end_at_their_budget_is_still_certified_and_below_a_dense_sample(monkeypatch):
    """Every start's walk past its budget after its first round (a zero budget): the answer is still the
    best certified set, its bracket to the oracle's width, its lower end below a dense sample."""
    monkeypatch.setattr(_walk, "WALK_ROUNDS", 0)
    problem = _problem(k=7, n=14)
    res = mg.solve(problem)
    assert res.objective == "true"
    assert "walked past their budget" in res.message
    assert res.margin_upper - res.margin <= lazy.REL_TOL * abs(res.margin_upper) + 1e-9
    assert res.margin <= _dense_min(problem, res.selected) + 1e-9
    assert res.margin > 0



def test_a_heuristic_solve_with_friction_is_the_same_on_every_run():
    """The same solve three times from scratch (no kept oracle search) returns the same set, bracket and
    rounds: the oracle's cell LPs are priced by arithmetic, not by measured seconds (with a price fitted on
    CPU seconds, this solve took 147, 138 and 138 rounds in three runs)."""
    from milpgrasp.oracle import fast_cells

    problem = mg.problem_from_model("brain", k=4, n_candidates=100, friction="coulomb", mu=0.5, seed=0)
    runs = []
    for _ in range(3):
        fast_cells.forget()
        res = mg.solve(problem)
        runs.append((res.selected.tolist(), res.quality, res.margin_upper, res.message))
    assert runs[1] == runs[0] and runs[2] == runs[0]


def test_walks_take_2_swaps_in_every_round_where_kicks_follow(monkeypatch):
    """k <= KICK_MAX_K: every round of a start's walk polishes with 2-swaps (:meth:`pair_polish`), not only its
    first; above it, only the first polish of each start does."""
    from milpgrasp.solvers._pair_swap import KICK_MAX_K

    calls = []
    pair_polish = lazy._Loop.pair_polish

    def counted(self, selected, compiled, scale):
        calls.append(self.kicking)
        return pair_polish(self, selected, compiled, scale)

    monkeypatch.setattr(lazy._Loop, "pair_polish", counted)
    for k in (KICK_MAX_K - 2, KICK_MAX_K + 1):
        calls.clear()
        problem = mg.problem_from_model("gun", k=k, n_candidates=30, friction="coulomb", mu=0.5, seed=0)
        res = mg.solve(problem, "saturate+polish", n_starts=2)
        rounds = int(res.message.split("true metric: ")[1].split(" round")[0])
        in_walks = calls.count(False)  # (the kicks' polish: kicking True)
        if k <= KICK_MAX_K:
            assert in_walks > 2 and rounds > 2
        else:
            assert in_walks <= 2
