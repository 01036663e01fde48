"""The 2-swap neighbourhood of the true-metric loop (milpgrasp.solvers._pair_swap).

* the best 2-swap (compiled and NumPy) against brute force over every 2-swap, on random tables
  with ties and plateaus;
* the loop's kicks end on a set no 2-swap beats on the table (above the incumbent's value);
* the default solve with friction reaches the proven optimum of a small held-out instance where
  the 1-swap polish alone ends in a local optimum.
"""

import itertools
import time

import numpy as np
import pytest

import milpgrasp as mg
from milpgrasp.problem import SelectionProblem
from milpgrasp.solvers import _pair_swap, lazy
from milpgrasp.solvers._pair_swap import best_pair_swap, pair_polish


def _brute_pairs(problem, selected, bar):
    """The best 2-swap by enumeration, the first in the kernel's order on a tie: ``(margin, swap)``."""
    sel = sorted(int(i) for i in selected)
    rest = [i for i in range(problem.n_candidates) if i not in sel]
    best, choice = -np.inf, None
    for outs in itertools.combinations(sel, 2):
        for ins in itertools.combinations(rest, 2):
            margin = problem.margin(sorted(set(sel) - set(outs) | set(ins)))
            if margin > max(bar, best):
                best, choice = margin, (*outs, *ins)
    return best, choice


def _random_case(rng, ties):
    n_rows, n = int(rng.integers(3, 150)), int(rng.integers(4, 13))
    k = int(rng.integers(2, min(5, n - 1)))
    support = rng.random((n_rows, n)) - 0.3
    if ties:
        support = np.round(4 * support) / 4
    problem = SelectionProblem.from_table(support, k, offset=rng.random(n_rows) * 0.2)
    return problem, np.sort(rng.choice(n, k, replace=False))


@pytest.mark.parametrize("compiled", [False, True])
def test_the_best_pair_swap_is_the_brute_force_one(compiled):
    rng = np.random.default_rng(3)
    for trial in range(60):
        problem, sel = _random_case(rng, ties=trial % 3 == 0)
        own = problem.margin(sel)
        for bar in (own, own - 0.5, own + 0.05):
            want = _brute_pairs(problem, sel, bar)
            got = best_pair_swap(problem, sel, bar=bar, compiled=compiled)
            assert got[1] == want[1], (trial, bar)
            assert got[0] == want[0] or abs(got[0] - want[0]) <= 1e-12, (trial, bar)


def test_the_best_pair_swap_on_a_tall_table_uses_the_numpy_screen_and_the_kernels_rows():
    """More rows than the NumPy screen and the kernel's small copy: both still find the best."""
    rng = np.random.default_rng(5)
    problem = SelectionProblem.from_table(rng.random((400, 11)) - 0.2, 4, offset=np.zeros(400))
    sel = np.array([0, 3, 5, 9])
    want = _brute_pairs(problem, sel, problem.margin(sel))
    assert want[1] is not None
    for compiled in (False, True):
        margin, swap = best_pair_swap(problem, sel, compiled=compiled)
        assert swap == want[1] and abs(margin - want[0]) <= 1e-12


def test_the_loops_table_by_candidate_follows_its_growing_table():
    """`PairKicks.table_columns`: the loop's table by candidate as rows are appended (only the new
    ones copied into a buffer wider than the table), copied anew for a table that is not a growth of
    the one seen; the compiled 2-swap on that buffer makes the brute force's choice."""
    problem = mg.problem_from_model("gun", k=3, n_candidates=12, friction=mg.Coulomb(0.5), resolution=2, seed=1)
    loop = lazy._Loop(problem, time.perf_counter(), None)
    rng = np.random.default_rng(2)
    sel = np.array([0, 4, 9])
    for _ in range(3):
        columns = loop.table_columns()
        n_rows = loop.current.n_directions
        assert columns.shape[0] == problem.n_candidates and columns.shape[1] >= n_rows
        assert np.array_equal(columns[:, :n_rows], loop.current.support.T)
        bar = loop.current.margin(sel) - 0.2
        assert best_pair_swap(loop.current, sel, bar=bar, compiled=True, columns=columns)[1] == \
            _brute_pairs(loop.current, sel, bar)[1]
        loop.current = loop.current.with_directions(rng.standard_normal((5, problem.geometry.dim)))
    other = mg.problem_from_model("gun", k=3, n_candidates=12, friction=mg.Coulomb(0.3), resolution=2, seed=1)
    loop.current = other  # as many rows as a table seen before, other values: not a growth
    assert np.array_equal(loop.table_columns()[:, :other.n_directions], other.support.T)


def test_the_best_pair_swap_checks_its_columns():
    problem = SelectionProblem.from_table(np.ones((3, 5)), 2)
    with pytest.raises(ValueError, match=r"`columns` must have shape \(5, m >= 3\)"):
        best_pair_swap(problem, [0, 1], compiled=True, columns=np.ones((5, 2)))


def test_the_best_pair_swap_checks_its_metric():
    problem = SelectionProblem.from_table(np.ones((3, 5)), 2, metric="q1")
    with pytest.raises(ValueError, match="`problem` must have metric 'qinf'"):
        best_pair_swap(problem, [0, 1])


def _brute_single(problem, selected):
    """The best 1-swap's margin by enumeration."""
    sel = sorted(int(i) for i in selected)
    rest = [i for i in range(problem.n_candidates) if i not in sel]
    return max(problem.margin(sorted(set(sel) - {o} | {i})) for o in sel for i in rest)


@pytest.mark.parametrize("compiled", [False, True])
def test_pair_polish_ends_on_a_set_no_swap_or_pair_swap_beats(compiled):
    """The 2-swap polish ends where no 1-swap and no 2-swap raises the margin (by enumeration),
    never below its start; a floor above every 2-swap takes none."""
    rng = np.random.default_rng(11)
    for trial in range(25):
        problem, sel = _random_case(rng, ties=trial % 3 == 0)
        got, pairs = pair_polish(problem, sel, compiled=compiled)
        margin = problem.margin(got)
        tol = 1e-9 * max(1.0, float(np.abs(problem.support).max()))
        assert margin >= problem.margin(sel) - 1e-12
        assert _brute_single(problem, got) <= margin + tol, trial
        assert _brute_pairs(problem, got, margin + tol)[1] is None, trial
        capped, none = pair_polish(problem, sel, floor=np.inf, compiled=compiled)
        assert none == 0 and problem.margin(capped) <= margin + 1e-12


def test_the_kicks_end_on_a_set_no_pair_swap_beats_on_the_table(monkeypatch):
    """After the heuristic with the kicks, no 2-swap of the incumbent has a table value above
    the level a set needs to be looked at (the incumbent's certified value, plus the near tie)."""
    problem = mg.problem_from_model("gun", k=3, n_candidates=14, friction=mg.Coulomb(0.5), resolution=2, seed=1)
    loop = lazy._Loop(problem, time.perf_counter(), None)
    loop.pairs = True  # (as a heuristic solve with friction)
    monkeypatch.setattr(_pair_swap, "_KICK_CPU", 1e9)  # (no effort limit: the kicks end by themselves)
    loop.heuristic(None, {}, polish=True, starts=lazy._saturate_starts({}))
    assert loop.kicking
    level = loop.beat_level()
    best, swap = _brute_pairs(loop.current, loop.best[0], level)
    # none, or one the kicks gave already (its value known: the final effort decides between them)
    assert swap is None or tuple(_pair_swap._swapped(loop.best[0], swap)) in loop.kicks_given


def test_the_default_solve_reaches_a_held_out_optimum_the_swap_polish_alone_misses(tmp_path, monkeypatch):
    """A torus exported from trimesh, pyramid friction, k = 3 of 16 candidates: the 1-swap polish
    (the 2-swaps switched off) ends below the optimum proven by the exact method; the default
    solve reaches it."""
    trimesh = pytest.importorskip("trimesh")
    path = str(tmp_path / "torus.ply")
    trimesh.creation.torus(1.0, 0.3, 32, 16).export(path)  # (the 24 x 12 torus of 0.35 lost its case when tied
    # normals got one frame at any scale, and seed 1 when the cell searches went two-sided: the path of a
    # polish follows the rows its looks find; seed 11's 1-swap polish ends at 0.28 of the optimum)
    problem = mg.problem_from_model(path, k=3, n_candidates=16, friction=mg.PyramidFriction(0.5, 4), resolution=2,
                                    seed=11)
    proven = mg.solve(problem, "bnb", time_limit=60)
    assert proven.status is mg.Status.OPTIMAL
    tol = 1e-6 * max(1.0, abs(proven.margin))
    assert mg.solve(problem).margin >= proven.margin - tol
    monkeypatch.setattr(_pair_swap, "PAIR_MAX_K", 0)  # the 1-swap polish alone (the code before the 2-swaps)
    assert mg.solve(problem).margin < proven.margin - 0.02 * abs(proven.margin)
