"""Fault injection into bnb: Ctrl-C at every kind of moment, and time limits on large tables.

Whatever the moment of a SIGINT, the result must be a certificate: its bound is never
below the brute-force optimum, nor below the margin of the set it returns; the status is
INTERRUPTED (or OPTIMAL when the solve was done first). Two ways in:

- deterministic: the search's check points are counted (``CtrlC.checks``) and a real
  SIGINT is raised at the n-th one (``signal.raise_signal`` runs the handler before it
  returns), for n spread over the whole solve, nested searches included;
- by the clock: a ``threading.Timer`` calls ``os.kill`` at seeded random moments spread
  from 0 to the solve's length, race on and off, through the public entry point.
"""

import os
import signal
import threading
import time

import numpy as np
import pytest

from bank import SigintAt, bank, brute_optimum, tol
from milpgrasp.instances import problem_from_model
from milpgrasp.result import Status
from milpgrasp.solvers.bnb import BnbOptions, _Search, branch_and_bound, race
from milpgrasp.solvers.dsearch import loader

# seconds from a SIGINT to the return: the target is 1 s; the margin is for a loaded CI machine
LATENCY = 1.5
# the set the tester found on brain (100 faces, seed 0), k = 7, Q-inf: margin 0.52384
BRAIN_SET = [8, 20, 31, 44, 63, 80, 96]




@pytest.fixture(scope="module")
def brain7():
    return problem_from_model("brain", k=7)


def _small_problems():
    """Small real problems brute force can solve: bank tables and mesh-derived ones."""
    chosen = bank()[::8]
    for n, k, model in [(12, 4, "brain"), (14, 5, "brain"), (16, 5, "random-table"), (14, 4, "brain")]:
        metric = "q1" if n == 14 and k == 4 else "qinf"
        chosen.append((f"{model}-{n}-k{k}-{metric}", problem_from_model(model, k=k, n_candidates=n, resolution=2,
                                                                         metric=metric)))
    return chosen


SMALL = _small_problems()
SMALL_IDS = [name for name, _ in SMALL]


def _run_search(problem, options, at):
    ctrl_c = SigintAt(at)
    with ctrl_c:
        search = _Search(problem, options, ctrl_c)
        status, bound = search.run()
    return search, status, bound, ctrl_c


def _check_certificate(problem, selected, status, bound, optimum, where):
    selected = np.asarray(selected)
    assert selected.size == problem.k and np.unique(selected).size == problem.k, where
    assert status in (Status.INTERRUPTED, Status.OPTIMAL), where
    assert bound >= optimum - tol(optimum), f"{where}: bound {bound!r} below the optimum {optimum!r}"
    margin = problem.margin(selected)
    assert bound >= margin - tol(margin), f"{where}: bound {bound!r} below the set's margin {margin!r}"


@pytest.mark.parametrize("name, problem", SMALL, ids=SMALL_IDS)
def test_sigint_at_check_points_leaves_a_certificate(name, problem, default_sigint):
    optimum = brute_optimum(problem)
    options = BnbOptions(rel_gap=0.0, race=None)
    _, status, bound, counted = _run_search(problem, options, None)
    assert status is Status.OPTIMAL and counted.checks > 0
    rng = np.random.default_rng(17)
    # the heuristics' time share makes the count vary a little from run to run: a late
    # point may come after the proof (status OPTIMAL)
    points = np.unique(np.concatenate([[1, 2, 3], rng.integers(1, counted.checks + 1, size=6)]))
    interrupted = 0
    for at in points:
        search, status, bound, ctrl_c = _run_search(problem, options, int(at))
        assert ctrl_c.pressed == (status is Status.INTERRUPTED), (name, at)
        interrupted += ctrl_c.pressed
        _check_certificate(problem, search.incumbent, status, bound, optimum, f"{name} at check {at}")
    assert interrupted >= 3
    # the signal handler is given back
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_sigint_at_every_third_check_point_of_one_solve(default_sigint):
    """Check points all through one solve, nested sub-searches and strong branching included."""
    name, problem = next(item for item in SMALL if item[0].startswith("brain-12"))
    optimum = brute_optimum(problem)
    options = BnbOptions(rel_gap=0.0, race=None)
    _, _, _, counted = _run_search(problem, options, None)
    for at in range(1, counted.checks + 1, 3):
        search, status, bound, _ = _run_search(problem, options, at)
        _check_certificate(problem, search.incumbent, status, bound, optimum, f"{name} at check {at}")


def test_brain_k7_interrupted_in_the_root_phase_keeps_a_valid_bound(brain7, default_sigint):
    """The issue's wrong certificate: interrupted 0.12 s in, bound 0.40432 = its incumbent,
    while BRAIN_SET has margin 0.52384. Interrupts at check points through the SATURATE
    seed, the root row generation, the root polish and the nested search."""
    known = brain7.margin(BRAIN_SET)
    assert known == pytest.approx(0.52384, abs=1e-5)
    options = BnbOptions(time_limit=8, race=None)
    for at in (1, 2, 4, 8, 12, 16, 24, 32, 48, 64, 96, 128):
        search, status, bound, ctrl_c = _run_search(brain7, options, at)
        assert status is Status.INTERRUPTED, at
        assert bound >= known - tol(known), f"at check {at}: bound {bound!r} below {known!r}"
        assert bound >= search.inc_value - tol(bound)
        assert search.elapsed() < 5.0  # stopped at the check point, not at the limit


def _sigint_solve(problem, delay, **options):
    """``branch_and_bound`` with a SIGINT from another thread after `delay` seconds.

    Returns ``(result or None, seconds from the signal to the return or None)``; None when
    the signal landed outside bnb (before it took Ctrl-C over or after it gave it back),
    where Python's default handler raises KeyboardInterrupt.
    """
    fired = []

    def fire():
        fired.append(time.perf_counter())
        os.kill(os.getpid(), signal.SIGINT)

    timer = threading.Timer(delay, fire)
    result = None
    try:
        try:
            timer.start()
            result = branch_and_bound(problem, **options)
            done = time.perf_counter()
        finally:
            timer.cancel()
            timer.join()
            time.sleep(0.002)  # a signal already sent is handled here, not in the next trial
    except KeyboardInterrupt:
        if result is None:
            return None, None
    return result, (done - fired[0]) if fired and fired[0] <= done else None


@pytest.mark.parametrize("race_on", [False, True], ids=["alone", "raced"])
def test_sigint_at_random_moments(race_on, default_sigint):
    rng = np.random.default_rng(2011)
    options = dict(rel_gap=0.0, race="auto" if race_on else None, race_delay=0.0)
    outcomes = {"interrupted": 0, "finished": 0, "outside": 0}
    problems = SMALL[-2:] if race_on else SMALL[::2]
    for name, problem in problems:
        optimum = brute_optimum(problem)
        t0 = time.perf_counter()
        branch_and_bound(problem, **options)
        length = time.perf_counter() - t0
        for delay in rng.uniform(0.0, 1.2 * length, size=5 if race_on else 8):
            res, latency = _sigint_solve(problem, float(delay), **options)
            if res is None:
                outcomes["outside"] += 1
                continue
            outcomes["interrupted" if res.status is Status.INTERRUPTED else "finished"] += 1
            _check_certificate(problem, res.selected, res.status, res.bound, optimum, f"{name} after {delay:.4f} s")
            if latency is not None:
                assert latency < LATENCY, (name, delay, latency)
    assert outcomes["interrupted"] >= (3 if race_on else 10), outcomes


@pytest.mark.skipif(not race.available(), reason="the raced search needs POSIX")
def test_brain_k7_sigint_stops_within_a_second_with_a_valid_bound(brain7, default_sigint):
    """Ctrl-C early in a 60 s solve: during the SATURATE seed, the root, the nested search
    and the race's start (the raced search is still importing), race on and off."""
    known = brain7.margin(BRAIN_SET)
    for delay, race_choice in [(0.05, None), (0.3, None), (0.12, "auto"), (0.5, "auto"), (1.5, "auto")]:
        res, latency = _sigint_solve(brain7, delay, time_limit=60, race=race_choice, race_delay=0.0)
        assert res is not None and res.status is Status.INTERRUPTED, (delay, race_choice)
        assert res.bound >= known - tol(known), (delay, race_choice, res.bound)
        assert latency is not None and latency < LATENCY, (delay, race_choice, latency)
        assert "ended without a report" not in res.message


@pytest.mark.parametrize(
    "model, n_candidates, metric, limit, engine",
    [("brain", 400, "q1", 2.0, "auto"), ("random-table", 2000, "qinf", 2.0, "auto"),
     ("random-table", 2000, "qinf", 1.0, "directions"), ("random-table", 2000, "qinf", 3.0, "directions")],
)
def test_time_limit_holds_on_large_tables(model, n_candidates, metric, limit, engine):
    """The clock is read inside the root loops and the heuristics (it was 8 s for 3 s on
    brain at 400 candidates, Q1, spent in strong branching and the root row generation),
    and in the direction search's seed, table build, LP checks, polish and second process
    (a switch to it with 0.3 s left, its LP check and its bound ran 2 s over a 2 s limit;
    at 1 s the seed alone takes longer, at 3 s the search starts)."""
    problem = problem_from_model(model, k=7, n_candidates=n_candidates, metric=metric)
    loader.wait()  # numba's start in this process (1-2 s, a compile on a fresh install) is not the search's
    t0 = time.perf_counter()
    res = branch_and_bound(problem, time_limit=limit, engine=engine)
    wall = time.perf_counter() - t0
    assert res.status in (Status.TIME_LIMIT, Status.OPTIMAL)
    assert wall <= limit + 2.0, wall  # generous: a shared CI machine
    assert res.bound >= problem.margin(res.selected) - tol(res.bound)


def test_sigint_ignored_stays_ignored():
    """A background job ignores SIGINT: bnb must not take it over (nor give back another)."""
    name, problem = SMALL[-1]
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        timer = threading.Timer(0.01, os.kill, args=(os.getpid(), signal.SIGINT))
        timer.start()
        res = branch_and_bound(problem, rel_gap=0.0, race=None, node_limit=10**6)
        timer.join()
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, previous)
    assert res.status is Status.OPTIMAL, name
    optimum = brute_optimum(problem)
    assert problem.margin(res.selected) == pytest.approx(optimum, abs=tol(optimum))  # the table's value
