"""Fault injection into the HiGHS-backed exact methods: SIGINT at random moments, tight limits.

Every trial fires SIGINT (a ``threading.Timer`` calling ``os.kill`` on this process, as a
user's Ctrl-C does) at a seeded random moment between the start of the solve and a
little past its uninterrupted length, and checks what the result claims against brute
force: the bound is never below the optimum, the selection is a k-set whose margin is
the re-evaluated one, the status is INTERRUPTED (or OPTIMAL when the signal came too
late to matter), and the call returned soon after the signal. The time-limit tests use
generous tolerances (a limit plus 2 s): ``benchmarks/`` measures, these only bound.
"""

import os
import signal
import threading
import time

import numpy as np
import pytest

from bank import random_table
from milpgrasp.result import Status
from milpgrasp.solvers import solve
from milpgrasp.solvers.brute import brute_force
from milpgrasp.solvers.milp import trivial_bound

AGREE = 1e-7
# a stop must end the call within 1 s; the slack covers a loaded CI machine
STOP_SLACK = 1.5
TRIALS = 6
# signals land uniformly in [0, SPREAD] s: the build, presolve and the search of these
# problems (uninterrupted on the dev machine: milp 0.8 s and 23 s, cvxpy 0.5 s and 20 s,
# pyomo 0.8 s, cover 0.5 s), and past the end of the shorter ones
SPREAD = 1.5

# small real problems (C(20, 5) = 15,504 sets for brute force)
PROBLEMS = {
    "qinf": random_table(12, n_directions=600, n_candidates=20, k=5, metric="qinf"),
    "q1": random_table(12, n_directions=300, n_candidates=20, k=5, metric="q1"),
}
CASES = [("milp", "qinf"), ("milp", "q1"), ("cover", "q1"), ("cvxpy", "qinf"), ("cvxpy", "q1"), ("pyomo", "qinf")]
EXACT = {"milp": {"rel_gap": 0.0, "abs_gap": 0.0}, "cvxpy": {"rel_gap": 0.0, "abs_gap": 0.0},
         "pyomo": {"rel_gap": 0.0, "abs_gap": 0.0}, "cover": {}}


@pytest.fixture(scope="module")
def optima():
    return {metric: brute_force(p) for metric, p in PROBLEMS.items()}




def _solve_with_sigint_at(problem, method, delay):
    """``(result or None, seconds from the signal to the return, or None)``.

    None for the result when the signal came after the solve had returned (outside its
    handler, as a KeyboardInterrupt): there is then nothing to check.
    """
    fired = {}

    def fire():
        fired["at"] = time.perf_counter()
        os.kill(os.getpid(), signal.SIGINT)

    timer = threading.Timer(delay, fire)
    result = None
    try:
        timer.start()
        result = solve(problem, method, **EXACT[method])
        returned = time.perf_counter()
        timer.cancel()
        timer.join()
        time.sleep(0.01)  # a signal fired just now is handled here, not in the next trial
    except KeyboardInterrupt:
        return None, None
    late = None if "at" not in fired else returned - fired["at"]
    return result, late


@pytest.mark.parametrize("method,metric", CASES)
def test_sigint_at_random_moments_never_gives_a_wrong_certificate(method, metric, optima, default_sigint):
    problem, optimum = PROBLEMS[metric], optima[metric]
    rng = np.random.default_rng(17)
    delays = np.concatenate([[0.02], rng.uniform(0.0, SPREAD, size=TRIALS - 1)])
    interrupted = 0
    for delay in delays:
        r, late = _solve_with_sigint_at(problem, method, float(delay))
        if r is None:
            continue
        where = f"{method}/{metric}, SIGINT at {delay:.3f} s: {r.message}"
        assert r.status in (Status.INTERRUPTED, Status.OPTIMAL), where
        assert len(r.selected) == problem.k
        assert r.margin == pytest.approx(problem.margin(r.selected), abs=0.0)
        assert r.margin <= optimum.margin + AGREE, where
        assert r.bound >= optimum.margin - AGREE, where  # the certificate holds
        assert r.bound <= trivial_bound(problem) + 1e-12, where
        if r.status is Status.OPTIMAL:
            assert r.margin == pytest.approx(optimum.margin, abs=AGREE), where
        else:
            interrupted += 1
            assert late is not None and late <= STOP_SLACK, f"{where}; returned {late:.2f} s after the signal"
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored
    assert interrupted >= 1  # the spread reached into the solve


def test_an_ignored_sigint_stays_ignored_in_every_route():
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)  # as in a background job
    try:
        for method, metric in [("milp", "qinf"), ("cover", "q1"), ("cvxpy", "qinf"), ("pyomo", "qinf")]:
            timer = threading.Timer(0.05, os.kill, args=(os.getpid(), signal.SIGINT))
            timer.start()
            r = solve(PROBLEMS[metric], method, **EXACT[method])
            timer.join()
            assert r.status is Status.OPTIMAL, (method, r.message)
            assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, previous)


# -- limits that hold, the model build included ------------------------------------------
@pytest.fixture(scope="module")
def big_q1():
    # the assignment model has 180,000 u columns: building, loading and presolving it
    # alone take longer than the limits below
    return random_table(5, n_directions=1800, n_candidates=100, k=7, metric="q1")


@pytest.fixture(scope="module")
def hard_qinf():
    return random_table(7, n_directions=400, n_candidates=60, k=8, metric="qinf")


@pytest.mark.parametrize("method", ["milp", "cvxpy", "pyomo"])
@pytest.mark.parametrize("limit", [0.0, 1.0])
def test_time_limits_hold_on_a_large_q1_model(method, limit, big_q1, capfd):
    known = solve(big_q1, "saturate").margin
    capfd.readouterr()
    t0 = time.perf_counter()
    r = solve(big_q1, method, time_limit=limit)
    elapsed = time.perf_counter() - t0
    # a build stopped on purpose is no error: Pyomo's "ERROR: Rule failed ... Stopped: time
    # limit reached" got through once the guard's words had changed
    err = capfd.readouterr().err
    assert "ERROR" not in err and "Rule failed" not in err, err
    assert elapsed <= limit + 2.0, r.message
    assert r.status is Status.TIME_LIMIT, r.message
    assert r.margin >= known - AGREE  # at least the SATURATE incumbent
    assert known - AGREE <= r.bound <= trivial_bound(big_q1) + 1e-12


@pytest.mark.parametrize("method", ["milp", "cvxpy", "pyomo"])
def test_time_limits_hold_during_the_search(method, hard_qinf):
    t0 = time.perf_counter()
    r = solve(hard_qinf, method, time_limit=1.0)
    assert time.perf_counter() - t0 <= 3.0, r.message
    assert r.status is Status.TIME_LIMIT, r.message
    assert r.bound >= solve(hard_qinf, "saturate+polish").margin - AGREE


def test_sigint_while_the_large_model_is_built_and_presolved(big_q1, default_sigint):
    for method, delay in (("milp", 0.3), ("milp", 1.5), ("cvxpy", 0.3), ("pyomo", 0.5)):
        r, late = _solve_with_sigint_at(big_q1, method, delay)
        assert r is not None, method
        assert r.status is Status.INTERRUPTED, (method, r.message)
        assert late is not None and late <= STOP_SLACK, (method, late, r.message)
        assert r.bound >= solve(big_q1, "saturate").margin - AGREE


# -- the tow command under Ctrl-C ----------------------------------------------------------
@pytest.mark.parametrize("delay", [0.0, 0.6])
def test_tow_ctrl_c_writes_the_plan_and_exits_130_at_once(tmp_path, delay):
    # a heavy load: an arrangement that cannot lift starts a refining round, which Ctrl-C
    # must not (it went on solving for the rest of the rounds)
    import json
    import subprocess
    import sys
    from pathlib import Path

    import milpgrasp

    js = tmp_path / "tow.json"
    env = dict(os.environ, PYTHONPATH=str(Path(milpgrasp.__file__).resolve().parents[1]))
    proc = subprocess.Popen(
        [sys.executable, "-m", "milpgrasp", "tow", "--vehicles", "6", "--load", "5", "--candidates", "200",
         "--directions", "3", "--method", "milp", "--time-limit", "60", "--json", str(js), "-vv"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, start_new_session=True,
    )
    try:
        started = False
        for line in proc.stderr:  # HiGHS's log (-vv): the solve is under way
            if "[milpgrasp.solvers.highs] Presolving model" in line:
                started = True
                break
        time.sleep(delay)
        sent = time.perf_counter()
        os.kill(proc.pid, signal.SIGINT)
        out, err = proc.communicate(timeout=60)
        elapsed = time.perf_counter() - sent
    finally:
        proc.kill()
    assert started
    assert proc.returncode == 130, err[-3000:]
    assert elapsed <= STOP_SLACK + 1.0, f"exited {elapsed:.2f} s after the signal"
    assert "status interrupted" in out and f"wrote {js}" in out
    assert "interrupted: planned 1 of 1 loads" in err
    (plan,) = json.loads(js.read_text())["plans"]
    assert plan["result"]["status"] == "interrupted" and len(plan["result"]["selected"]) == 6


def test_sigint_while_highs_runs_under_pyomo(default_sigint, monkeypatch):
    # Pyomo's solve() ran HiGHS on the calling thread, where Ctrl-C waited for presolve and
    # the root LP (1.4-3.8 s on brain Q1 at 400 candidates); now HiGHS runs on Pyomo's
    # instance under the guard. The signal is sent 1 s after HiGHS starts (the real
    # run_highs, wrapped to see that moment).
    from milpgrasp.solvers import _highs

    problem = random_table(5, n_directions=600, n_candidates=60, k=7, metric="q1")
    real = _highs.run_highs
    sent = {}

    def run_highs(h, guard=None):
        def fire():
            sent["at"] = time.perf_counter()
            os.kill(os.getpid(), signal.SIGINT)

        timer = threading.Timer(1.0, fire)
        timer.start()
        try:
            return real(h, guard)
        finally:
            timer.cancel()  # HiGHS done within the second: no signal outside the solve
            sent["timer"] = timer

    monkeypatch.setattr(_highs, "run_highs", run_highs)
    r = solve(problem, "pyomo", time_limit=120)
    returned = time.perf_counter()
    sent["timer"].join()
    assert "at" in sent, r.message  # HiGHS ran for a second
    assert r.status is Status.INTERRUPTED, r.message
    assert returned - sent["at"] <= STOP_SLACK, (returned - sent["at"], r.message)
    assert r.bound >= solve(problem, "saturate").margin - AGREE
