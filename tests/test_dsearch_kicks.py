"""The direction search's kicks (milpgrasp.solvers.dsearch.kicks): better incumbents beside the search.

* a kick returns only a set above the value it is given, a valid k-set; the first is the
  incumbent's 2-swap polish (checked against enumeration of its 1- and 2-swaps);
* the kicks' clock: a share of the elapsed time, and they stop after a stall;
* when they apply (``"qinf"``, no conflicts, no separator; by default when the search seeds itself);
* the search with and without kicks proves the brute-force optimum, on one and two processes.
"""

import itertools
import time

import numpy as np
import pytest

from milpgrasp.problem import SelectionProblem
from milpgrasp.solvers import brute, solve
from milpgrasp.solvers.dsearch import direction_search, kicks
from milpgrasp.solvers.dsearch.kicks import Kicker, kicks_apply
from milpgrasp.solvers.dsearch.options import DsearchOptions


def _problem(seed, n=13, m=40, k=4, metric="qinf"):
    rng = np.random.default_rng(seed)
    return SelectionProblem.from_table(rng.random((m, n)) - 0.25, k, metric=metric, offset=rng.random(m) * 0.1)


def _worst_set(problem):
    return min((list(c) for c in itertools.combinations(range(problem.n_candidates), problem.k)), key=problem.margin)


def _improving_swaps(problem, sel, size, tol):
    rest = [i for i in range(problem.n_candidates) if i not in sel]
    own = problem.margin(sel)
    return [(o, i) for o in itertools.combinations(sel, size) for i in itertools.combinations(rest, size)
            if problem.margin(sorted(set(sel) - set(o) | set(i))) > own + tol]


def _kernels_loaded():
    deadline = time.perf_counter() + 120.0
    while not kicks.polish_ready():
        assert time.perf_counter() < deadline
        time.sleep(0.01)


def test_a_kick_returns_only_better_k_sets_the_first_a_two_swap_local_optimum():
    _kernels_loaded()  # (loaded in a thread: a kick before that returns None)
    for seed in range(2):
        problem = _problem(seed)
        start = _worst_set(problem)
        value = problem.margin(start)
        kicker = Kicker(problem)
        first = kicker.kick(start, value)
        assert first is not None  # the worst set is never a 2-swap local optimum here
        first = [int(i) for i in first]
        assert problem.margin(first) > value
        tol = 1e-9 * max(1.0, float(np.abs(problem.support).max()))
        assert not _improving_swaps(problem, first, 1, tol) and not _improving_swaps(problem, first, 2, tol)
        value = problem.margin(first)
        for _ in range(30):
            got = kicker.kick(first, value)
            if got is not None:
                assert len(set(got.tolist())) == problem.k and 0 <= got.min() and got.max() < problem.n_candidates
                assert problem.margin(got) > value
                value = problem.margin(got)
        assert kicker.kicks == 31 and 1 <= kicker.found <= 31


def test_the_kicks_clock_is_a_share_of_the_time_and_a_stall_stops_them():
    kicker = Kicker(_problem(0))
    assert kicker.due(0.0)
    kicker.seconds = kicks.KICK_HEAD + kicks.KICK_SHARE * 10.0 + 1e-6
    assert not kicker.due(10.0) and kicker.due(20.0)
    kicker.stall = kicks.KICK_STALL
    assert kicker.done and not kicker.due(1e9)
    assert "kicks" in kicker.note()


def test_when_the_kicks_apply():
    problem = _problem(0)
    assert kicks_apply(problem, DsearchOptions())
    assert not kicks_apply(problem, DsearchOptions(kicks=False))
    assert not kicks_apply(problem, DsearchOptions(incumbent=[0, 1, 2, 3]))  # a caller's start: off by default
    assert kicks_apply(problem, DsearchOptions(incumbent=[0, 1, 2, 3], kicks=True))
    assert not kicks_apply(problem, DsearchOptions(separate=lambda sel: None))
    assert not kicks_apply(_problem(0, metric="q1"), DsearchOptions())
    with pytest.raises(TypeError, match="`kicks`"):
        DsearchOptions(kicks=1)


def test_the_search_with_kicks_proves_the_brute_force_optimum():
    for seed in range(3):
        problem = _problem(10 + seed, n=16, m=60, k=5)
        best = brute.brute_force(problem).margin
        # two processes once (a second interpreter's start costs seconds under load)
        for flag, workers in ((True, 1), (False, 1)) + (((True, 2),) if seed == 0 else ()):
            res = direction_search(problem, workers=workers, rel_gap=0.0, kicks=flag, spawn_delay=0.0)
            assert res.optimal and abs(res.margin - best) <= 1e-12, (seed, flag, workers)
            assert ("kicks (" in res.message) == flag


def test_bnb_hands_the_kicks_to_the_direction_search():
    problem = _problem(3, n=16, m=60, k=5)
    out = solve(problem, "bnb", engine="directions", race=None, rel_gap=0.0)
    assert out.optimal and abs(out.margin - brute.brute_force(problem).margin) <= 1e-12
    assert "kicks (" in out.message
