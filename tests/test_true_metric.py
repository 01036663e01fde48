"""Solving for the true metric (directions added on demand) against brute force over exact values.

The independent oracle here is enumeration: every k-subset of a small set of real contacts,
each evaluated by the exact oracle (facets or hulls), gives the true optimum; every method
run with ``directions="true"`` must report a set that reaches it (exact methods, proven) and
never a quality above its set's true quality.
"""

import itertools
import math
import signal
import threading
import time

import numpy as np
import pytest

import milpgrasp as mg
from milpgrasp.oracle import true_quality
from milpgrasp.result import Status

EXACT = ["brute", "milp", "bnb", "cvxpy", "pyomo", "dsearch", "bnb-directions"]
# a name of EXACT that is not a method: (method, options)
VARIANTS = {"bnb-directions": ("bnb", {"engine": "directions"})}
HEURISTICS = ["saturate", "saturate+polish", "greedy"]


def _planar(k, metric="qinf", friction=None, n=9, seed=0, gravity=None):
    # an irregular hexagon: no symmetry, so optima are unique enough to compare
    obj = mg.planar_object([[0, 0], [3, 0], [4, 1.5], [3, 3.2], [0.5, 2.8], [-0.8, 1.2]])
    contacts = mg.sample_contacts(obj, n, scheme="surface", rng=seed)
    return mg.SelectionProblem.from_contacts(contacts, k, metric=metric, friction=friction, resolution=2,
                                             gravity=gravity)


def _spatial(k, metric="qinf", n=11):
    return mg.problem_from_model("airplane", k=k, n_candidates=n, metric=metric, resolution=2, seed=2)


def true_optimum(problem):
    """The best true margin over all k-subsets, each evaluated exactly."""
    best = -np.inf
    for sel in itertools.combinations(range(problem.n_candidates), problem.k):
        t = true_quality(problem, sel)
        assert t.exact
        best = max(best, t.margin)
    return best


CASES = {
    "planar-qinf": lambda: _planar(4),
    "planar-q1": lambda: _planar(4, metric="q1"),
    "planar-qinf-gravity": lambda: _planar(5, gravity=0.4),
    "planar-pyramid-qinf": lambda: _planar(2, friction="pyramid"),
    "spatial-qinf": lambda: _spatial(7),
}
OPTIMA = {}


def _case(name):
    problem = CASES[name]()
    if name not in OPTIMA:
        OPTIMA[name] = true_optimum(problem)
    return problem, OPTIMA[name]


@pytest.mark.parametrize("method", EXACT)
@pytest.mark.parametrize("name", list(CASES))
def test_exact_methods_prove_the_true_optimum(name, method):
    problem, opt = _case(name)
    method, options = VARIANTS.get(method, (method, {}))
    res = mg.solve(problem, method, directions="true", **options, **({} if method == "brute" else {"time_limit": 60}))
    assert res.objective == "true" and res.exact
    assert res.status is Status.OPTIMAL, res.message
    assert res.margin == pytest.approx(opt, abs=1e-7), res.message
    assert res.bound >= opt - 1e-7
    # the reported value is the set's exact value, and the grid never under-estimates it
    assert res.margin == pytest.approx(true_quality(problem, res.selected).margin, abs=1e-9)
    assert res.grid_margin == pytest.approx(problem.margin(res.selected)) and res.grid_margin >= res.margin - 1e-9


def test_the_separators_calls_are_reported_for_the_methods_that_take_it():
    import re

    problem, _ = _case("spatial-qinf")
    res = mg.solve(problem, "dsearch", directions="true", time_limit=60, workers=1)
    calls = re.search(r"separator: (\d+) call\(s\) from the method's search, [0-9.]+ s", res.message)
    assert calls is not None and int(calls.group(1)) >= 1, res.message  # at least the seed, certified
    res = mg.solve(problem, "milp", directions="true", time_limit=60)  # rounds on a fixed table: no separator
    assert "separator:" not in res.message, res.message


@pytest.mark.parametrize("method", HEURISTICS)
@pytest.mark.parametrize("name", list(CASES))
def test_heuristics_report_their_sets_true_quality(name, method):
    problem, opt = _case(name)
    res = mg.solve(problem, method, directions="true")
    truth = true_quality(problem, res.selected)
    assert res.status is Status.HEURISTIC and res.bound is None and res.objective == "true"
    assert res.quality <= truth.quality + 1e-12 and res.quality == pytest.approx(truth.quality, abs=1e-9)
    assert res.margin <= opt + 1e-9


@pytest.mark.parametrize("name", ["planar-qinf", "spatial-qinf"])
def test_grid_mode_optimises_the_grid_and_reports_the_truth(name):
    problem, opt = _case(name)
    res = mg.solve(problem, "brute", directions="grid")
    assert res.objective == "grid" and res.status is Status.OPTIMAL
    assert res.grid_margin == pytest.approx(max(problem.margin(s) for s in
                                                itertools.combinations(range(problem.n_candidates), problem.k)))
    assert res.margin == pytest.approx(true_quality(problem, res.selected).margin, abs=1e-9)
    assert res.margin <= opt + 1e-9 and res.bound >= res.grid_margin - 1e-12


def test_the_default_is_the_true_metric_for_every_friction_model():
    assert mg.solve(_planar(4), "saturate").objective == "true"
    coulomb = _planar(3, friction="coulomb")
    res = mg.solve(coulomb, "saturate")
    assert res.objective == "true"  # cones too: the set's table value lies in its certified bracket
    lower, upper = res.quality_bracket
    assert lower <= upper <= max(res.grid_margin, 0.0) + 1e-12
    grid = mg.solve(coulomb, "saturate", directions="grid")  # the paper's setting stays
    assert grid.objective == "grid" and grid.margin <= res.margin + 1e-9


@pytest.mark.parametrize("limit", [{"node_limit": 1}, {"time_limit": 0.0}])
def test_a_limit_in_the_loop_keeps_a_valid_bound(limit):
    problem, opt = _case("spatial-qinf")
    res = mg.solve(problem, "bnb", directions="true", race=None, **limit)
    assert res.bound is not None and res.bound >= opt - 1e-7
    assert res.margin <= opt + 1e-9


def test_bad_directions_are_refused():
    table = mg.SelectionProblem.from_table(np.eye(3), 2)
    with pytest.raises(ValueError, match="`directions` 'true' needs a problem built by"):
        mg.solve(table, "saturate", directions="true")
    with pytest.raises(ValueError, match="`directions` must be one of"):
        mg.solve(_planar(4), "saturate", directions="sphere")
    assert mg.solve(table, "saturate").objective == "table"


def test_no_force_closure_is_warned_before_solving():
    with pytest.warns(mg.solvers.QualityWarning, match="force closure needs at least 4"):
        res = mg.solve(_planar(3), "saturate")
    assert res.force_closure is False and res.quality == 0.0


def test_the_spatial_case_is_not_degenerate():
    assert _case("spatial-qinf")[1] > 0.1  # a force-closure optimum, so the comparisons mean something


@pytest.mark.parametrize("method", ["greedy", "saturate+polish"])
def test_large_sets_take_cheap_local_cuts_and_still_report_the_truth(method):
    # k = 27 frictionless: C(27, 5) facet subsets, above the threshold of the local search
    from milpgrasp.solvers import _lazy_cheap

    problem = mg.problem_from_model("airplane", k=27, n_candidates=60)
    assert math.comb(27, 5) > _lazy_cheap._CHEAP_FACETS
    res = mg.solve(problem, method)
    truth = true_quality(problem, res.selected)
    assert res.quality <= truth.quality + 1e-12
    assert truth.lower - 1e-9 <= res.margin <= truth.upper + 1e-9
    assert res.grid_margin >= res.margin - 1e-9


def test_the_heuristic_loop_keeps_the_best_exactly_evaluated_set():
    """saturate+polish's loop at k = 27 (cheap cuts, sets passed over without the full scan):
    every value it recorded as exact is the oracle's, every recorded upper end bounds the
    truth, and the incumbent is the best set it evaluated exactly."""
    import time

    from milpgrasp.solvers import lazy

    problem = mg.problem_from_model("airplane", k=27, n_candidates=60)
    loop = lazy._Loop(problem, time.perf_counter(), None)
    loop.heuristic(None, {}, polish=True, starts=lazy._saturate_starts({}))
    assert loop.best is not None and loop.best[1].exact
    exact_values = []
    for key, (upper, _, exact, _) in loop.known.items():
        truth = true_quality(problem, list(key))
        slack = 1e-9 * max(1.0, abs(truth.margin))
        assert truth.margin <= upper + slack
        if exact:
            assert abs(truth.margin - upper) <= slack
            exact_values.append(upper)
    assert loop.best[1].lower >= max(exact_values) - 1e-12
    # the polish's tolerance scale, kept up to date row block by row block, is the table's
    support = loop.current.support
    assert loop.table_scale() == max(1.0, float(support.max()), -float(support.min()))
    # the incumbent's table value is its true value: it converged
    assert loop.current.margin(loop.best[0]) <= loop.best[1].upper + 1e-9 * max(1.0, loop.best[1].upper)


def test_ctrl_c_during_the_true_metric_direction_search_keeps_a_valid_bound(monkeypatch):
    """gun k = 7 (100 faces, seed 0): its true optimum 0.284355 is proven (section
    "dsearch_true" of docs/benchmarks.md, 11 s); a Ctrl-C 1 s into the direction search on
    both cores (the separator in this process, the second one certifying through it) returns
    at once with a set and a bound that is still above that optimum."""
    from milpgrasp.solvers.dsearch import driver

    run_tasks = driver.Driver.run_tasks
    sent = {}

    def ctrl_c_after_a_second(self):
        assert self.options.separate is not None  # the true-metric mode of the direction search
        sent["timer"] = threading.Timer(1.0, signal.raise_signal, args=(signal.SIGINT,))
        sent["timer"].start()
        sent["at"] = time.perf_counter() + 1.0
        return run_tasks(self)

    monkeypatch.setattr(driver.Driver, "run_tasks", ctrl_c_after_a_second)
    problem = mg.problem_from_model("gun", k=7, n_candidates=100, seed=0)
    try:
        res = mg.solve(problem, "bnb", directions="true", time_limit=120)
    finally:
        if "timer" in sent:
            sent["timer"].cancel()
    assert "at" in sent, res.message
    assert res.status is Status.INTERRUPTED, res.message
    assert "dsearch: interrupted" in res.message, res.message
    assert time.perf_counter() - sent["at"] < 3.0
    assert res.margin <= 0.284355 + 1e-6 <= res.bound + 2e-6
    assert res.margin == pytest.approx(true_quality(problem, res.selected).margin, abs=1e-9)


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
def test_a_ctrl_c_swallowed_by_a_finalizer_still_stops_the_true_metric_loop(default_sigint, monkeypatch):
    """The loop remembers a Ctrl-C whose KeyboardInterrupt Python swallowed (it landed in
    a finalizer) and stops at its next check point with a set and a valid bound."""
    from bank import SigintInAFinalizer

    from milpgrasp.solvers import lazy

    local_cut = lazy._Loop.local_cut
    calls = []

    def cut_then_collect(self, selected):
        calls.append(1)
        if len(calls) == 1:  # the loop's own SATURATE rounds, before any method's catcher
            SigintInAFinalizer()  # dropped at once: its __del__ runs here
        return local_cut(self, selected)

    monkeypatch.setattr(lazy._Loop, "local_cut", cut_then_collect)
    SigintInAFinalizer.ran = SigintInAFinalizer.missed = False
    problem = mg.problem_from_model("gun", k=7, n_candidates=100, seed=0)
    res = mg.solve(problem, "bnb", directions="true", time_limit=60)
    assert SigintInAFinalizer.ran and not SigintInAFinalizer.missed
    assert res.status is Status.INTERRUPTED, res.message
    assert res.margin <= 0.284355 + 1e-6 <= res.bound + 2e-6



_BAD_LIMITS = [
    ({"node_limit": -1}, ValueError, "`node_limit` must be >= 1"),
    ({"node_limit": 1.5}, TypeError, "`node_limit` must be an integer"),
    ({"node_limit": "3"}, TypeError, "`node_limit` must be an integer"),
    ({"node_limit": float("nan")}, TypeError, "`node_limit` must be an integer"),
    ({"time_limit": -1}, ValueError, "`time_limit` must be >= 0"),
    ({"time_limit": "5"}, TypeError, "`time_limit` must be a real number"),
    ({"rel_gap": -0.1}, ValueError, "`rel_gap` must be >= 0"),
]


@pytest.mark.parametrize("method, option, error, match", [
    (m, *bad) for m in ("bnb", "dsearch", "milp") for bad in _BAD_LIMITS if m != "milp" or "node_limit" not in bad[0]])
def test_an_exact_method_on_the_true_metric_checks_its_limits_as_on_a_bare_table(method, option, error, match):
    """The true-metric loop reads the limits before the method does: they are refused naming the parameter, as a
    bare table's method refuses them (a node_limit of -1, 1.5 or "3" went through, and nan raised Python's own)."""
    problem = mg.problem_from_model("gun", k=3, n_candidates=12, friction="coulomb", resolution=2, seed=0)
    with pytest.raises(error, match=match):
        mg.solve(problem, method, **option)
