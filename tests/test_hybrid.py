"""Method "bnb" with its engines: the LP search handing small nodes to the direction search
(``engine="lp"``, ``handoff``), the direction search for the whole problem
(``engine="directions"``) and the rule choosing between them after the root
(``engine="auto"``), all against brute force; limits and Ctrl-C leave valid bounds."""

import os
import signal
import threading
import time

import numpy as np
import pytest

from bank import SigintAt, bank, brute_optimum, random_table, tol
from milpgrasp.problem import SelectionProblem
from milpgrasp.result import Status
from milpgrasp.solvers import solve
from milpgrasp.solvers._budget import Budget
from milpgrasp.solvers.bnb import (AUTO_K, AUTO_MIN_SECONDS, AUTO_ROOT_GAP, BnbOptions, _Search, _engine_note, auto_rule,
                                  auto_threshold, branch_and_bound)
from milpgrasp.solvers.bnb.search import HANDOFF_ARM, HANDOFF_EXPLORE, HANDOFF_TRIALS, LP_ARM
from milpgrasp.solvers.dsearch import loader


@pytest.fixture(scope="module", autouse=True)
def kernels_loaded():
    """The hand-off only starts once numba has loaded (it never waits for it): load it first."""
    loader.wait()


def _tables(metric, count, seed0, n=12):
    """Random tables, every other one with an offset; k from 2 to 6."""
    out = []
    for s in range(count):
        k = 2 + s % 5
        out.append(random_table(seed0 + s, n_directions=40, n_candidates=n, k=k, metric=metric,
                                offset_scale=0.3 if s % 2 else 0.0, ties=s % 7 == 3))
    return out


def _check(problem, res, best, where):
    assert res.status is Status.OPTIMAL, f"{where}: {res.message}"
    assert res.method == "bnb"
    assert res.margin == pytest.approx(best, abs=tol(best)), where
    assert res.bound >= best - tol(best), where
    assert len(res.selected) == problem.k
    assert res.margin == problem.margin(res.selected)


def _search(problem, **options):
    base = dict(rel_gap=0.0, race=None, engine="lp")
    base.update(options)
    search = _Search(problem, BnbOptions(**base))
    status, bound = search.run()
    return search, status, bound


@pytest.mark.parametrize("metric", ["qinf", "q1"])
def test_hand_off_matches_brute_force(metric):
    """Every node with r <= k - 1 may go to the direction search (and its budget): the
    trials at each r alternate the hand-off with LP branching before either wins."""
    handed = proven = 0
    for i, problem in enumerate(_tables(metric, 40, 1000)):
        best = brute_optimum(problem)
        search, status, bound = _search(problem, handoff=max(1, problem.k - 1), heuristics=i % 3 != 0)
        where = f"{metric} table {i} (k={problem.k})"
        assert status is Status.OPTIMAL, where
        assert search.inc_value == pytest.approx(best, abs=tol(best)), where
        assert bound >= best - tol(best), where
        assert bound >= search.inc_value
        # every hand-off is a trial's node or the descendant of one out of budget
        decided = sum(arms[HANDOFF_ARM][1] for arms in search.handoff_trials.values())
        assert decided <= search.handoffs <= decided + search.handoff_budget_outs * problem.n_candidates, where
        assert all(arms[arm][0] >= 0.0 for arms in search.handoff_trials.values() for arm in (0, 1)), where
        handed += search.handoffs
        proven += search.handoff_proofs
    assert handed >= 20 and proven >= 10, (handed, proven)  # the hand-off was exercised


@pytest.mark.parametrize("metric", ["qinf", "q1"])
def test_hand_off_out_of_budget_goes_on_with_lp_branching(metric):
    """A budget of one node: every hand-off runs out and the node is branched (bound lowered)."""
    handed = 0
    for i, problem in enumerate(_tables(metric, 24, 2000)):
        best = brute_optimum(problem)
        search, status, bound = _search(problem, handoff=max(1, problem.k - 1), handoff_nodes=1, heuristics=False)
        assert status is Status.OPTIMAL
        assert search.inc_value == pytest.approx(best, abs=tol(best)), i
        assert bound >= best - tol(best), i
        handed += search.handoffs
    assert handed >= 10


@pytest.mark.parametrize("engine", ["auto", "directions", "lp"])
def test_engines_match_brute_force_on_the_shared_bank(engine):
    for name, problem in bank():
        best = brute_optimum(problem)
        res = branch_and_bound(problem, engine=engine, rel_gap=0.0, race=None)
        _check(problem, res, best, f"{engine} on {name}")
        if engine == "directions":
            assert "engine 'directions'" in res.message
        elif engine == "auto":
            assert "engine 'auto'" in res.message, res.message


@pytest.mark.parametrize("metric", ["qinf", "q1"])
def test_auto_matches_brute_force_on_random_tables(metric):
    chosen = {"directions": 0, "lp": 0}
    for i, problem in enumerate(_tables(metric, 30, 3000, n=13)):
        best = brute_optimum(problem)
        res = solve(problem, "bnb", rel_gap=0.0, race=None)
        _check(problem, res, best, f"{metric} table {i}")
        chosen["directions" if "chose the direction search" in res.message else "lp"] += 1
    assert chosen["directions"] > 0  # small k: the root gap is large


def test_auto_chooses_by_the_root_gap():
    """The rule: the direction search exactly when the root's relative gap exceeds AUTO_ROOT_GAP."""
    from milpgrasp.result import relative_gap

    seen = set()
    for i, problem in enumerate(_tables("qinf", 12, 4000, n=14)):
        decided = {}

        def spy(search, root_bound):
            from milpgrasp.solvers.bnb import auto_rule

            decided["gap"] = relative_gap(search.inc_value, root_bound)
            decided["choice"] = auto_rule(search, root_bound)
            return decided["choice"]

        search = _Search(problem, BnbOptions(rel_gap=0.0, race=None), after_root=spy)
        search.run()
        if "gap" in decided:
            assert decided["choice"] == (decided["gap"] > auto_threshold(problem.k)), i
            seen.add(decided["choice"])
    assert seen == {True, False}


def test_auto_threshold_grows_with_k_above_auto_k():
    """vase k = 15 (root gap 0.135) did better with the LP search: above AUTO_K the gap
    must be larger in proportion to k; at k <= AUTO_K the threshold is AUTO_ROOT_GAP."""
    from types import SimpleNamespace

    assert auto_threshold(7) == auto_threshold(AUTO_K) == AUTO_ROOT_GAP
    assert auto_threshold(15) == pytest.approx(AUTO_ROOT_GAP * 15 / AUTO_K)
    assert auto_threshold(39) > auto_threshold(27) > auto_threshold(15)
    from milpgrasp.result import relative_gap

    inc, root = 1.0, 1.16  # a relative gap between 0.13 and 0.13 * 15 / 11
    gap = relative_gap(inc, root)
    assert AUTO_ROOT_GAP < gap < auto_threshold(15)
    for k, chosen in ((11, True), (15, False), (7, True)):
        search = SimpleNamespace(incumbent=np.arange(k), inc_value=inc, k=k, root_gap=None, options=BnbOptions(),
                                 budget=Budget())
        assert auto_rule(search, root) is chosen, k
        assert search.root_gap == pytest.approx(gap)
        # true-metric mode: the direction search takes over whatever the gap
        lazy = SimpleNamespace(incumbent=np.arange(k), inc_value=inc, k=k, root_gap=None,
                               options=BnbOptions(separate=lambda sel: None), budget=Budget())
        assert auto_rule(lazy, 1.001) is True and auto_rule(lazy, root) is True, k
    search = SimpleNamespace(incumbent=None, inc_value=-np.inf, k=11, root_gap=None, options=BnbOptions(),
                             budget=Budget())
    assert auto_rule(search, root) is False


def test_auto_keeps_the_lp_search_with_too_little_time_left():
    """A switch needs the direction search's tables and kernels: with less than
    AUTO_MIN_SECONDS of the limit left the LP search goes on (a switch with 0.3 s left ran
    0.7 s over a 2 s limit on a 2,000-candidate table), and the message says why."""
    from types import SimpleNamespace

    def root_search(elapsed):
        return SimpleNamespace(incumbent=np.arange(7), inc_value=1.0, k=7, root_gap=None, root_gap_late=False,
                               options=BnbOptions(time_limit=10.0),
                               budget=Budget(10.0, start=time.perf_counter() - elapsed))

    early, late = root_search(1.0), root_search(10.0 - 0.5 * AUTO_MIN_SECONDS)
    assert auto_rule(early, 2.0) is True and not early.root_gap_late
    assert auto_rule(late, 2.0) is False and late.root_gap_late
    assert "less than" in _engine_note(late, "auto") and "kept the LP search" in _engine_note(late, "auto")


def _arm_search(k=6, handoff=3):
    problem = random_table(7, n_directions=30, n_candidates=12, k=k, metric="qinf")
    return _Search(problem, BnbOptions(rel_gap=0.0, race=None, engine="lp", handoff=handoff))


def test_choose_arm_alternates_then_takes_the_faster_and_explores():
    search = _arm_search()
    # the trials: hand-off first, alternating until each arm has HANDOFF_TRIALS nodes
    arms = [search.choose_arm(2) for _ in range(2 * HANDOFF_TRIALS)]
    assert arms == [HANDOFF_ARM, LP_ARM] * HANDOFF_TRIALS
    trials = search.handoff_trials[2]
    # the LP arm is ten times slower per node: the hand-off wins ...
    trials[LP_ARM][0], trials[HANDOFF_ARM][0] = 1.0, 0.1
    assert search.choose_arm(2) == HANDOFF_ARM
    # ... until the LP's total time falls under HANDOFF_EXPLORE of the hand-off's: a check
    trials[HANDOFF_ARM][0] = 1.01 / HANDOFF_EXPLORE * trials[LP_ARM][0]
    trials[HANDOFF_ARM][1] = 10_000  # still the faster per node
    assert search.choose_arm(2) == LP_ARM
    # the LP faster per node: it wins
    search.handoff_trials[2] = [[0.1, 5], [1.0, 5]]
    assert search.choose_arm(2) == LP_ARM


def test_threshold_follows_the_arms_times():
    search = _arm_search(handoff=3)
    search.handoff_trials[3] = [[0.3, HANDOFF_TRIALS], [0.6, HANDOFF_TRIALS]]  # the LP faster at r = 3
    search.adapt_handoff()
    assert search.handoff == 2
    search.handoff_trials[2] = [[0.3, HANDOFF_TRIALS], [0.6, HANDOFF_TRIALS]]
    search.adapt_handoff()
    assert search.handoff == 2  # never below 2
    search.handoff_trials[2] = [[0.3, HANDOFF_TRIALS], [0.1, HANDOFF_TRIALS]]  # the hand-off 3 x faster
    search.adapt_handoff()
    assert search.handoff == 2  # but the LP was faster at r = 3, the threshold above
    search.handoff_trials[3] = [[0.3, HANDOFF_TRIALS], [0.1, HANDOFF_TRIALS]]
    search.adapt_handoff()
    assert search.handoff == 3
    search.handoff_trials[4] = [[0.1, HANDOFF_TRIALS], [0.3, HANDOFF_TRIALS]]
    search.adapt_handoff()
    assert search.handoff == 3  # the LP faster at r = 4
    search.handoff_trials[4] = [[0.3, HANDOFF_TRIALS], [0.1, HANDOFF_TRIALS]]
    search.adapt_handoff()
    assert search.handoff == 4
    search.handoff_trials[4] = [[0.3, HANDOFF_TRIALS], [0.2, HANDOFF_TRIALS]]  # faster, not twice
    search.adapt_handoff()
    assert search.handoff == 4
    search.handoff_trials[4] = [[0.3, HANDOFF_TRIALS - 1], [0.001, HANDOFF_TRIALS]]  # trials not done
    search.adapt_handoff()
    assert search.handoff == 4
    search.handoff = 5  # k - 1: never above
    search.handoff_trials[5] = [[0.3, HANDOFF_TRIALS], [0.1, HANDOFF_TRIALS]]
    search.adapt_handoff()
    assert search.handoff == 5


def test_limits_return_valid_bounds():
    for i, problem in enumerate(_tables("qinf", 8, 5000, n=14) + _tables("q1", 8, 5100, n=14)):
        best = brute_optimum(problem)
        for engine in ("auto", "lp", "directions"):
            for limits in ({"node_limit": 1}, {"node_limit": 3}, {"time_limit": 1e-3}):
                res = branch_and_bound(problem, engine=engine, rel_gap=0.0, race=None,
                                       handoff=max(1, problem.k - 1), **limits)
                where = f"table {i}, {engine}, {limits}: {res.message}"
                assert res.status in (Status.OPTIMAL, Status.NODE_LIMIT, Status.TIME_LIMIT), where
                assert res.bound >= best - tol(best), where
                assert res.bound >= res.margin, where
                assert res.bound <= problem.trivial_bound() + 1e-9, where
                assert res.margin <= best + tol(best)


@pytest.mark.parametrize("metric", ["qinf", "q1"])
def test_sigint_at_check_points_of_the_hand_off_leaves_a_certificate(metric, default_sigint):
    interrupted = 0
    for i, problem in enumerate(_tables(metric, 6, 6000, n=14)):
        best = brute_optimum(problem)
        options = BnbOptions(rel_gap=0.0, race=None, engine="lp", handoff=max(1, problem.k - 1), handoff_nodes=50)
        counted = SigintAt()
        with counted:
            _Search(problem, options, counted).run()
        for at in range(1, counted.checks + 1, max(1, counted.checks // 12)):
            ctrl_c = SigintAt(at)
            with ctrl_c:
                search = _Search(problem, options, ctrl_c)
                status, bound = search.run()
            where = f"{metric} table {i}, SIGINT at check {at} of {counted.checks}"
            assert status in (Status.INTERRUPTED, Status.OPTIMAL), where
            interrupted += status is Status.INTERRUPTED
            assert bound >= best - tol(best), where
            assert bound >= search.inc_value, where
            assert len(search.incumbent) == problem.k
    assert interrupted >= 10


@pytest.fixture(scope="module")
def gun():
    """Suite tables: k = 7 and 11 (root gaps 0.57 and 0.18, engine "auto" takes the direction
    search) and k = 23 (root gap 0.105, it keeps the LP search)."""
    import milpgrasp

    contacts = milpgrasp.sample_contacts(milpgrasp.load_object("gun"), 100, rng=0)
    return {k: SelectionProblem.from_contacts(contacts, k, resolution=3) for k in (7, 11, 23)}


# k = 11, not 7, for the direction search: an idle machine proves gun k = 7 in about 2 s (6-12 s for
# k = 11 on two cores), so a 2 s limit on k = 7 stopped only a slower machine's search
@pytest.mark.parametrize("k,engine,chosen", [(11, "auto", "chose the direction search"),
                                             (23, "auto", "kept the LP search"), (23, "lp", "handed")])
def test_time_limit_holds_on_a_hard_problem(gun, k, engine, chosen):
    problem = gun[k]
    known = solve(problem, "saturate+polish", directions="grid").grid_margin
    res = solve(problem, "bnb", directions="grid", engine=engine, time_limit=2.0)
    assert res.status is Status.TIME_LIMIT, res.message
    assert chosen in res.message
    assert res.wall_time < 2.0 + 1.5  # slack for a loaded machine
    assert res.bound >= max(known, res.grid_margin) - 1e-9 and np.isfinite(res.bound)
    assert res.bound <= problem.trivial_bound() + 1e-9


@pytest.mark.parametrize("k,engine,delay", [(23, "auto", 0.1), (23, "auto", 1.5), (23, "lp", 1.5), (7, "auto", 0.4),
                                            (7, "auto", 1.5), (7, "directions", 0.8)])
def test_ctrl_c_returns_a_valid_bound_within_a_second(gun, default_sigint, k, engine, delay):
    problem = gun[k]
    known = solve(problem, "saturate+polish", directions="grid").grid_margin
    fired = []

    def fire():
        fired.append(time.perf_counter())
        os.kill(os.getpid(), signal.SIGINT)

    timer = threading.Timer(delay, fire)
    timer.start()
    try:
        res = branch_and_bound(problem, engine=engine, time_limit=30.0)
        done = time.perf_counter()
    finally:
        timer.cancel()
        timer.join()
    assert res.status is Status.INTERRUPTED, res.message
    assert fired and done - fired[0] < 1.5, done - fired[0]
    assert res.bound >= max(known, problem.margin(res.selected)) - 1e-9
    assert res.bound <= problem.trivial_bound() + 1e-9
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


@pytest.mark.parametrize(
    "options, error, match",
    [
        ({"engine": "simplex"}, ValueError, "`engine`"),
        ({"engine": 3}, (TypeError, ValueError), "`engine`"),
        ({"handoff": 0}, ValueError, "`handoff`"),
        ({"handoff": 2.5}, TypeError, "`handoff`"),
        ({"handoff_nodes": 0}, ValueError, "`handoff_nodes`"),
        ({"engine": "directions", "fix_lp_integral": True}, ValueError, "`fix_lp_integral=True`"),
    ],
)
def test_validation(options, error, match):
    problem = random_table(1, k=3)
    with pytest.raises(error, match=match):
        branch_and_bound(problem, **options)


def test_options_are_public():
    from milpgrasp.solvers import method_options

    for name in ("engine", "handoff", "handoff_nodes"):
        assert name in method_options("bnb")
