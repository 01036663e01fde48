"""Exact methods against brute force on the shared bank, limits as results, refusals."""

import itertools

import numpy as np
import pytest

from bank import bank, random_table
from milpgrasp import solvers as registry
from milpgrasp.problem import SelectionProblem
from milpgrasp.report import make_result
from milpgrasp.result import Status
from milpgrasp.solvers import solve
from milpgrasp.solvers import _highs
from milpgrasp.solvers.brute import brute_force
from milpgrasp.solvers._highs_common import trivial_bound

BANK = bank()
BANK_IDS = [name for name, _ in BANK]
AGREE = 1e-7
# exact answers: HiGHS asked for a zero relative gap (its 1e-4 default may stop early)
# and an absolute gap below the agreement tolerance
EXACT = {"rel_gap": 0.0, "abs_gap": 1e-8}
ONE_PROCESS = {"bnb": {"race": None}, "dsearch": {"workers": 1}}  # a second process per tiny solve costs its start-up


def exact_options(method):
    """The zero-gap options `method` accepts (its signature, through the registry), plus
    :data:`ONE_PROCESS`."""
    accepted = registry.method_options(method)
    return {**{k: v for k, v in EXACT.items() if k in accepted}, **ONE_PROCESS.get(method, {})}
REFERENCE = "brute"  # the enumeration every other exact method is checked against


def exact_methods():
    """The registry's exact methods (:class:`MethodInfo` ``exact``), the reference excluded:
    a method registered as exact is checked against brute force without naming it here."""
    return [info for info in registry._REGISTRY.values() if info.exact and info.name != REFERENCE]


def agreement_cases():
    """``(method, name, problem)`` for each exact method and each bank instance it accepts
    (its metrics; conflicts only where it honours them)."""
    return [
        pytest.param(info.name, name, p, id=f"{name}-{info.name}")
        for info in exact_methods()
        for name, p in BANK
        if p.metric in info.metrics and (info.conflicts or not p.has_conflicts)
    ]


@pytest.fixture(scope="module")
def optima():
    return {name: brute_force(p) for name, p in BANK}


def test_bank_is_large_and_varied():
    assert len(BANK) >= 50
    metrics = {p.metric for _, p in BANK}
    assert metrics == {"qinf", "q1"}
    margins = [brute_force(p).margin for _, p in BANK]
    assert min(margins) < 0 < max(margins)  # both reachable and unreachable centres
    assert any(name.startswith("geom") and "coulomb" in name for name in BANK_IDS)


def test_brute_force_is_the_optimum_by_plain_enumeration():
    # an independent loop over itertools.combinations on a few instances
    for name, p in BANK[::9]:
        best = max(p.margin(list(c)) for c in itertools.combinations(range(p.n_candidates), p.k))
        r = brute_force(p)
        assert r.margin == pytest.approx(best, abs=1e-12), name
        assert r.status is Status.OPTIMAL and r.bound == r.margin


@pytest.mark.parametrize("method, name, problem", agreement_cases())
def test_exact_methods_agree_with_brute_force(method, name, problem, optima):
    best = optima[name]
    r = solve(problem, method, **exact_options(method))
    assert r.method == method
    assert r.status is Status.OPTIMAL, r.message
    assert abs(r.margin - best.margin) <= AGREE, (r.margin, best.margin, r.message)
    assert r.margin == pytest.approx(problem.margin(r.selected), abs=0)
    # the bound is proven: never below the optimum, and closed on it
    assert r.bound >= best.margin - AGREE
    assert r.bound - best.margin <= 1e-6 * max(1.0, abs(best.margin))
    assert len(r.selected) == problem.k


def toy_enumeration(problem, *, time_limit=None):
    """A toy exact method: every conflict-free k-set by itertools, the best one with its
    margin as the bound."""
    import time

    start = time.perf_counter()
    sets = (list(c) for c in itertools.combinations(range(problem.n_candidates), problem.k) if problem.feasible(list(c)))
    best = max(sets, key=problem.margin)
    return make_result(problem, best, method="toy", status=Status.OPTIMAL, start_time=start,
                       bound=problem.margin(best), message="enumerated")


def test_a_registered_exact_method_is_checked_against_brute_force(optima):
    # docs/architecture.md, "A new exact method": one module and one registry line
    assert "toy" not in registry._REGISTRY
    registry._REGISTRY["toy"] = registry.MethodInfo("toy", f"{__name__}:toy_enumeration", exact=True)
    try:
        cases = agreement_cases()
        toy = [c.values[1] for c in cases if c.values[0] == "toy"]
        assert toy == BANK_IDS  # every bank instance: both metrics, conflicts honoured
        assert {c.values[0] for c in cases} >= {"bnb", "dsearch", "milp", "cover", "toy"}
        assert REFERENCE not in {c.values[0] for c in cases}
        assert "time_limit" in registry.method_options("toy")
        for name, p in BANK[::17]:  # what the parametrised test runs on it, on a few instances
            test_exact_methods_agree_with_brute_force("toy", name, p, optima)
    finally:
        del registry._REGISTRY["toy"]
        registry.method_options.cache_clear()
    assert "toy" not in {c.values[0] for c in agreement_cases()}


def test_milp_default_gap_is_within_tolerance():
    for name, p in BANK[::11]:
        r = solve(p, "milp")
        best = brute_force(p).margin
        assert r.status is Status.OPTIMAL
        assert best - r.margin <= 1e-4 * max(abs(best), abs(r.bound)) + 1e-9, name


def test_milp_without_warm_start_and_with_threads():
    name, p = BANK[3]
    best = brute_force(p).margin
    for options in ({"warm_start": False}, {"threads": 1}, {"threads": 2}, {"threads": 1}):
        r = solve(p, "milp", rel_gap=0.0, **options)
        assert r.optimal and abs(r.margin - best) <= AGREE, options


def test_milp_history_is_monotone():
    for _, p in BANK[::14]:
        r = solve(p, "milp", rel_gap=0.0)
        h = np.array(r.history)
        assert h.shape[1] == 3 and len(h) >= 2
        assert np.all(np.diff(h[:, 0]) >= 0)
        assert np.all(np.diff(h[:, 1]) >= 0)  # incumbent never worsens
        assert np.all(np.diff(h[:, 2]) <= 1e-12)  # bound never loosens
        assert np.all(h[:, 2] >= h[:, 1])
        assert h[-1, 1] == r.margin


# -- limits are results ----------------------------------------------------------------
@pytest.fixture(scope="module")
def hard_qinf():
    # HiGHS needs well over 2 s to close this one (gap ~10% after 2 s on the dev machine)
    return random_table(7, n_directions=400, n_candidates=60, k=8, metric="qinf")


@pytest.fixture(scope="module")
def hard_q1():
    # the assignment model is large (24,000 u variables): no node done in 2 s
    return random_table(7, n_directions=400, n_candidates=60, k=8, metric="q1")




def _check_limited(problem, r, best_known):
    assert r.status is Status.TIME_LIMIT, r.message
    assert r.bound is not None and np.isfinite(r.bound)
    assert r.bound >= best_known - AGREE  # a valid bound is above every feasible margin
    assert r.bound <= trivial_bound(problem) + 1e-12
    assert r.gap > 0
    assert len(r.selected) == problem.k


@pytest.mark.parametrize("method", ["milp", "cvxpy", "pyomo"])
def test_time_limit_returns_incumbent_and_bound(method, hard_qinf):
    known = solve(hard_qinf, "saturate+polish").margin
    r = solve(hard_qinf, method, time_limit=0.3)
    _check_limited(hard_qinf, r, known)
    assert r.wall_time < 5.0
    assert "time limit" in r.message  # HiGHS's own clock (kTimeLimit) or milpgrasp's


def test_time_limit_zero_gives_the_warm_start_and_the_trivial_bound(hard_qinf, hard_q1):
    for p in (hard_qinf, hard_q1):
        r = solve(p, "milp", time_limit=0.0)
        _check_limited(p, r, solve(p, "saturate").margin)
        assert r.bound == pytest.approx(trivial_bound(p))
        assert r.margin >= solve(p, "saturate").margin - 1e-12


def test_q1_milp_time_limit_and_cover_solves_it(hard_q1):
    r = solve(hard_q1, "milp", time_limit=0.5)
    c = solve(hard_q1, "cover")
    assert c.status is Status.OPTIMAL and c.bound == c.margin
    _check_limited(hard_q1, r, c.margin)
    assert r.margin <= c.margin + AGREE


def test_cover_time_limit(hard_q1):
    r = solve(hard_q1, "cover", time_limit=0.0)
    _check_limited(hard_q1, r, solve(hard_q1, "saturate").margin)


def test_trivial_bound_is_valid(optima):
    for name, p in BANK:
        assert trivial_bound(p) >= optima[name].margin - 1e-12, name


# -- refusals and option checks --------------------------------------------------------
def test_brute_refuses_large_instances():
    p = random_table(0, n_directions=5, n_candidates=40, k=10)
    with pytest.raises(ValueError, match=r"C\(40, 10\) = 847660528 subsets, more than `max_subsets`=2000000"):
        solve(p, "brute")
    small = random_table(0, n_directions=5, n_candidates=10, k=3)  # 120 subsets
    with pytest.raises(ValueError, match="more than `max_subsets`=100"):
        solve(small, "brute", max_subsets=100)
    assert solve(small, "brute", max_subsets=120).optimal
    with pytest.raises(ValueError, match="`max_subsets` must be >= 1"):
        solve(small, "brute", max_subsets=0)


def test_cover_refuses_qinf():
    p = random_table(0, k=3, metric="qinf")
    with pytest.raises(ValueError, match="method 'cover' solves the 'q1' metric only; `problem.metric` is 'qinf'"):
        solve(p, "cover")


@pytest.mark.parametrize("method", ["milp", "cvxpy", "pyomo", "cover"])
def test_option_errors(method):
    p = random_table(0, k=3, metric="q1")
    with pytest.raises(ValueError, match="`time_limit` must be >= 0.0"):
        solve(p, method, time_limit=-1)
    with pytest.raises(TypeError, match="`verbose` must be True or False"):
        solve(p, method, verbose="yes")
    if method != "cover":
        with pytest.raises(ValueError, match="`rel_gap` must be >= 0.0"):
            solve(p, method, rel_gap=-0.1)
        with pytest.raises(ValueError, match="`abs_gap` must be >= 0.0"):
            solve(p, method, abs_gap=-1.0)
    if method in ("milp", "cover"):
        with pytest.raises(ValueError, match="`threads` must be >= 1"):
            solve(p, method, threads=0)
        with pytest.raises(TypeError, match="`warm_start` must be True or False"):
            solve(p, method, warm_start=1)


# -- the HiGHS status table ------------------------------------------------------------
def test_every_highs_status_is_in_the_table():
    for name, member in _highs.highspy.HighsModelStatus.__members__.items():
        status, message = _highs.map_status(member)
        assert member in _highs.STATUS_TABLE, name
        assert message.startswith(f"HiGHS {name}: ")
        assert status is None or isinstance(status, Status)
    assert _highs.map_status(_highs.highspy.HighsModelStatus.kOptimal)[0] is Status.OPTIMAL
    assert _highs.map_status(_highs.highspy.HighsModelStatus.kTimeLimit)[0] is Status.TIME_LIMIT
    assert _highs.map_status(_highs.highspy.HighsModelStatus.kInfeasible)[0] is None
    assert _highs.is_infeasible(_highs.highspy.HighsModelStatus.kInfeasible)


def test_highs_refuses_a_bad_option():
    with pytest.raises(ValueError, match="HiGHS refused option no_such_option=1"):
        _highs.new_highs(no_such_option=1)


def test_solvers_print_nothing(capfd):
    p = SelectionProblem.from_table(np.array([[1.0, 0.0, 0.5], [0.0, 1.0, 0.5]]), 2, metric="q1")
    for method in ("milp", "cvxpy", "pyomo", "cover", "brute"):
        solve(p, method)
    out, err = capfd.readouterr()
    assert out == "" and err == ""


def test_milp_stops_when_the_warm_start_meets_the_trivial_bound():
    p = SelectionProblem.from_table(np.eye(3), 3, metric="q1")  # every row reaches 1
    r = solve(p, "milp")
    assert r.optimal and r.margin == r.bound == 1.0 and r.nodes == 0
    assert "HiGHS not needed" in r.message


def test_ctrl_c_interrupts_milp_with_incumbent_and_bound(hard_qinf, default_sigint):
    import os
    import signal
    import threading

    timer = threading.Timer(0.5, os.kill, args=(os.getpid(), signal.SIGINT))
    timer.start()
    try:
        r = solve(hard_qinf, "milp", time_limit=20.0)  # the limit is only a safety net
    finally:
        timer.cancel()
    assert r.status is Status.INTERRUPTED, r.message
    assert "interrupt" in r.message  # HiGHS kInterrupt, or a run left to stop by itself
    assert r.wall_time < 10.0
    assert r.bound >= solve(hard_qinf, "saturate").margin - AGREE
    assert r.bound >= r.margin and np.isfinite(r.bound)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored


def test_an_ignored_sigint_stays_ignored(hard_qinf):
    import os
    import signal
    import threading

    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)  # as in a background job
    timer = threading.Timer(0.2, os.kill, args=(os.getpid(), signal.SIGINT))
    timer.start()
    try:
        r = solve(hard_qinf, "milp", time_limit=1.0)
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, previous)
    assert r.status is Status.TIME_LIMIT, r.message  # not INTERRUPTED


def test_ctrl_c_interrupts_cover(hard_q1, default_sigint):
    import os
    import signal
    import threading

    p = hard_q1.with_k(4)  # hard set-cover levels: over 20 s on the dev machine
    timer = threading.Timer(0.5, os.kill, args=(os.getpid(), signal.SIGINT))
    timer.start()
    try:
        r = solve(p, "cover", time_limit=30.0)  # the limit is only a safety net
    finally:
        timer.cancel()
    assert r.status is Status.INTERRUPTED, r.message
    assert r.wall_time < 10.0
    assert r.bound > r.margin >= solve(p, "saturate").margin
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored


@pytest.mark.parametrize("method", ["milp", "cvxpy", "pyomo"])
@pytest.mark.parametrize("scale", [1e20, 1e-20, 1e300])
def test_tables_outside_highs_range_are_solved_exactly(method, scale):
    name, p = BANK[0]
    optimum = brute_force(p)
    scaled = SelectionProblem.from_table(p.support * scale, p.k, metric=p.metric, offset=p.offset * scale)
    r = solve(scaled, method, rel_gap=0.0, abs_gap=0.0)
    assert r.status is Status.OPTIMAL, r.message
    assert r.margin == pytest.approx(optimum.margin * scale, rel=1e-9)
    assert r.bound >= brute_force(scaled).margin
    assert "divided by 2**" in r.message


@pytest.mark.parametrize("method", ["milp", "cvxpy", "pyomo"])
def test_a_tight_relative_gap_is_proven_by_every_highs_route(method):
    # HiGHS's relative gap divides by max(1, |objective|): with margins below 1 it is
    # looser than milpgrasp's, and a HiGHS "optimal" must still be OPTIMAL here
    for name, p in BANK[:12]:
        r = solve(p, method, rel_gap=1e-9, abs_gap=0.0)
        assert r.status is Status.OPTIMAL, (name, r.message)
        assert r.bound >= brute_force(p).margin - AGREE
