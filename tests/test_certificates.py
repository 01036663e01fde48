"""Certificates at the edges (issue 29): scales, memory, temporary files, unclear answers.

Every exact method of the registry against brute force on tables from ``1e-12`` to
``1e12``: no ``optimal`` that is not optimal within the requested gap, no bound below the
optimum. Out of memory (``RLIMIT_AS`` in a subprocess), ``milp``, ``dsearch`` and ``bnb``
return their incumbent with status ``memory_limit`` and a bound that is a proof. A killed
``dsearch`` parent leaves nothing in its temporary directory.
"""

import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np
import pytest

import milpgrasp as mg
from milpgrasp.result import SelectionResult, Status, gap_closed, relative_gap
from milpgrasp.solvers import EXACT_METHODS, method_info
from milpgrasp.solvers import _highs
from milpgrasp.solvers.milp import finish_highs_result

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
REL_GAP = 1e-4  # every exact method's default


def _env(**extra):
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([ROOT] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    env.update(extra)
    return env


def _check_certificate(result, optimum, rel_gap=REL_GAP):
    """The claims of `result` against the brute-force `optimum` (both in the table's units)."""
    scale = abs(optimum)
    if result.bound is not None:
        assert result.bound >= optimum - 1e-9 * scale, (result.method, result.bound, optimum)
        assert result.bound >= result.margin
    if result.status is Status.OPTIMAL:
        # optimal within the requested relative gap, with 1e-9 relative slack for rounding
        assert relative_gap(result.margin, optimum) <= rel_gap * (1 + 1e-6) + 1e-9, (result.method, result, optimum)


# ------------------------------------------------------------------------------- scales
SCALES = [(1e-12, "qinf", 0), (1e-12, "q1", 1), (1e-6, "q1", 2), (1e12, "qinf", 3), (1e12, "q1", 4)]


@pytest.mark.parametrize("scale, metric, seed", SCALES)
def test_every_exact_method_is_a_proof_at_every_scale(scale, metric, seed):
    table = np.random.default_rng(seed).random((10, 8))
    problem = mg.SelectionProblem.from_table(table * scale, 3, metric=metric)
    optimum = mg.solve(problem, "brute").margin
    for method in EXACT_METHODS:
        if metric not in method_info(method).metrics:
            continue
        options = {} if method == "brute" else {"time_limit": 20.0}
        result = mg.solve(problem, method, **options)
        _check_certificate(result, optimum)
        assert result.status is Status.OPTIMAL, (method, result.message)  # small tables: proven
        # the same set as on the table at scale 1 (the rescaling is exact)
        assert problem.margin(result.selected) == result.margin


@pytest.mark.parametrize("big, metric", [(1e5, "qinf"), (1e9, "qinf"), (1e7, "q1")])
def test_every_exact_method_is_a_proof_on_rows_of_very_different_scales(big, metric):
    """A third of the rows `big` times the rest: HiGHS's MILP said ``optimal`` with a set 3% (1e5)
    to 5.5% (1e9) below the optimum, its tolerances absolute on the model scaled to its largest
    entry. The entries no set's margin can feel are cut first (:func:`_scale.bounded_support`):
    every set's margin on the cut table is its margin on the table, by brute force over all sets."""
    from itertools import combinations

    from milpgrasp.solvers._scale import bounded_support

    rng = np.random.default_rng(int(math.log10(big)))
    table = rng.random((60, 12))
    table[:20] *= big
    table[20:25, :3] *= big  # rows with a few entries that dwarf the rest
    problem = mg.SelectionProblem.from_table(table, 3, metric=metric, offset=rng.random(60) * 0.1)
    cut = mg.SelectionProblem.from_table(bounded_support(problem), 3, metric=metric, offset=problem.offset)
    assert np.abs(cut.support).max() < 10.0  # (the range HiGHS needs)
    for s in combinations(range(12), 3):
        assert cut.margin(list(s)) == pytest.approx(problem.margin(list(s)), rel=1e-12, abs=1e-12)
    optimum = mg.solve(problem, "brute").margin
    for method in EXACT_METHODS:
        if metric not in method_info(method).metrics:
            continue
        result = mg.solve(problem, method, **({} if method == "brute" else {"time_limit": 20.0}))
        _check_certificate(result, optimum)
        assert result.status is Status.OPTIMAL, (method, result.message)


def test_the_issue_instance_at_1e_12():
    # issue 29: brute force 1.4075e-12; dsearch, bnb and milp returned "optimal" at 1.3868e-12
    table = np.random.default_rng(5).random((50, 15))
    problem = mg.SelectionProblem.from_table(table * 1e-12, 4)
    optimum = mg.solve(problem, "brute").margin
    assert optimum == pytest.approx(1.4075e-12, rel=1e-4)
    for method in ("dsearch", "bnb", "milp"):
        result = mg.solve(problem, method, time_limit=20.0)
        _check_certificate(result, optimum)
        assert result.status is Status.OPTIMAL and result.gap <= REL_GAP * (1 + 1e-9), result


def test_conflicts_wrapper_at_1e_12():
    table = np.random.default_rng(6).random((12, 9))
    problem = mg.SelectionProblem.from_table(table * 1e-12, 3, conflicts=[[0, 1], [2, 3], [4, 5]])
    optimum = mg.solve(problem, "brute").margin
    for method in ("bnb", "dsearch"):  # the methods run through the conflicts wrapper
        result = mg.solve(problem, method, time_limit=20.0)
        _check_certificate(result, optimum)
        assert problem.feasible(result.selected)


@pytest.mark.parametrize("scale", [1e-15, 1e-12, 1.0, 1e12])
def test_the_gap_helpers_are_relative_at_every_scale(scale):
    # 1.5% apart: a gap at every scale (the absolute floors made it 0 below 1e-10)
    assert relative_gap(0.985 * scale, scale) == pytest.approx(0.015)
    # the round-off floor is relative to the table's size (1 for the normalised tables solved)
    assert not gap_closed(0.985 * scale, scale, REL_GAP, 0.0, scale=scale)
    assert gap_closed(0.99999 * scale, scale, REL_GAP, 0.0, scale=scale)
    assert gap_closed(scale * (1 - 1e-11), scale, 0.0, 0.0, scale=scale)  # equal up to rounding
    assert relative_gap(scale, 0.5 * scale) == 0.0  # a bound below: nothing left to close
    assert relative_gap(scale, None) == math.inf
    assert relative_gap(scale, math.inf) == math.inf  # not nan


# ------------------------------------------------------------------------ status table
def test_every_highs_status_maps_to_a_proven_or_absent_bound():
    members = [getattr(_highs.highspy.HighsModelStatus, n) for n in dir(_highs.highspy.HighsModelStatus)
               if n.startswith("k")]
    for member in members:
        status, text, proven = _highs.STATUS_TABLE[member]
        assert proven == _highs.bound_proven(member)
        if proven:  # the runs whose dual bound HiGHS has proven
            assert status in (Status.OPTIMAL, Status.TIME_LIMIT, Status.NODE_LIMIT, Status.INTERRUPTED), member
    assert _highs.map_status(_highs.highspy.HighsModelStatus.kMemoryLimit)[0] is Status.MEMORY_LIMIT
    assert not _highs.bound_proven(_highs.highspy.HighsModelStatus.kMemoryLimit)
    assert not _highs.bound_proven(_highs.highspy.HighsModelStatus.kUnknown)
    assert _highs.PROVEN_STATUSES == {Status.OPTIMAL, Status.TIME_LIMIT, Status.NODE_LIMIT, Status.INTERRUPTED}


@pytest.mark.parametrize("status", [Status.MEMORY_LIMIT, Status.HEURISTIC, None])
def test_the_modelling_layers_finisher_never_reads_an_unproven_bound(status):
    # what cvxpy and pyomo hand over after kMemoryLimit (bound 0.0), an objective target or an error
    problem = mg.SelectionProblem.from_table(np.random.default_rng(7).random((12, 9)), 3)
    optimum = mg.solve(problem, "brute").margin
    result = finish_highs_result(problem, None, 0.0, status, "HiGHS kMemoryLimit: memory limit reached",
                                 method="cvxpy", start_time=time.perf_counter(), rel_gap=REL_GAP, abs_gap=0.0)
    assert result.bound == pytest.approx(problem.trivial_bound())
    assert result.bound >= optimum
    assert result.status is (Status.MEMORY_LIMIT if status is Status.MEMORY_LIMIT else Status.HEURISTIC)


# ------------------------------------------------------------------------------- memory
MEMORY_CASES = {
    # method, n_directions, n_candidates, k, metric, MB above the present size
    "milp": ["milp", 300, 400, 30, "q1", 60],  # HiGHS's kMemoryLimit in its search
    "dsearch": ["dsearch", 1000, 2000, 6, "qinf", 10],  # numpy's MemoryError
    "bnb": ["bnb", 1000, 2000, 6, "qinf", 10],
}


@pytest.fixture(scope="module")
def memory_runs():
    procs = {name: subprocess.Popen([sys.executable, os.path.join(ROOT, "tests", "_memory_child.py"),
                                     json.dumps([case])], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                    text=True, env=_env())
             for name, case in MEMORY_CASES.items()}  # in parallel: most of each is imports
    out = {}
    for name, proc in procs.items():
        stdout, stderr = proc.communicate(timeout=180)
        assert proc.returncode == 0, (name, proc.returncode, stderr[-2000:])
        out[name] = json.loads(stdout.strip().splitlines()[-1])
    return out


@pytest.mark.parametrize("method", sorted(MEMORY_CASES))
def test_out_of_memory_returns_the_incumbent_and_a_proven_bound(memory_runs, method):
    run = memory_runs[method]
    assert "error" not in run, run["error"]
    result = SelectionResult.from_dict(run["result"])
    assert result.status is Status.MEMORY_LIMIT, result.message
    assert "memory" in result.message
    assert result.margin == run["margin_check"]
    assert result.bound is not None and result.margin <= result.bound <= run["trivial"] * (1 + 1e-12)


def test_memory_limit_round_trips_and_is_documented():
    problem = mg.SelectionProblem.from_table(np.eye(3), 2)
    r = mg.solve(problem, "brute")
    d = r.to_dict()
    d["status"] = "memory_limit"
    assert SelectionResult.from_dict(json.loads(json.dumps(d))).status is Status.MEMORY_LIMIT
    assert "MEMORY_LIMIT" in Status.__doc__


# ------------------------------------------------------------------------ temp files
KILLED_PARENT = r"""
import os, signal, sys, threading, time
import milpgrasp as mg
from milpgrasp.solvers.dsearch import direction_search

def children():
    kids = []
    for tid in os.listdir("/proc/self/task"):
        try:
            with open(f"/proc/self/task/{tid}/children") as fh:
                kids += fh.read().split()
        except OSError:
            pass
    return kids

def killer():
    while True:
        kids = children()
        if kids:
            time.sleep(float(sys.argv[1]))
            print(" ".join(kids), flush=True)
            os.kill(os.getpid(), signal.SIGKILL)
        time.sleep(0.02)

q = mg.problem_from_model("brain", k=7, n_candidates=200)
p = mg.SelectionProblem.from_table(q.support, 7, offset=q.offset)
threading.Thread(target=killer, daemon=True).start()
direction_search(p, time_limit=60, spawn_delay=0.0, workers=2)
print("finished", flush=True)
"""


def test_a_killed_dsearch_parent_leaves_no_temporary_file():
    # killed 1 s after the worker started (the named table file of before was still there)
    with tempfile.TemporaryDirectory() as tmp:
        proc = subprocess.run([sys.executable, "-c", KILLED_PARENT, "1.0"], capture_output=True, text=True,
                              timeout=120, env=_env(TMPDIR=tmp))
        assert proc.returncode == -signal.SIGKILL, proc.stderr[-2000:]
        workers = [int(pid) for pid in proc.stdout.split()]
        assert workers, "the second process never started"
        deadline = time.monotonic() + 15.0
        while time.monotonic() < deadline and any(_alive(pid) for pid in workers):
            time.sleep(0.1)  # the orphaned worker sees its socket close and ends
        assert not any(_alive(pid) for pid in workers), "the worker outlived its parent"
        left = os.listdir(tmp)
        assert not [f for f in left if f.startswith("dsearch-") or f.endswith(".npz")], left


def _alive(pid):
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split(") ")[-1][0] != "Z"
    except OSError:
        return False


# ----------------------------------------------------------------------- unclear answers
def test_a_table_whose_sums_overflow_is_refused():
    table = np.random.default_rng(0).random((8, 6))
    with pytest.raises(ValueError, match=r"`support` and `offset` are too large for float64"):
        mg.SelectionProblem.from_table(table * 1e308, 3)
    with pytest.raises(ValueError, match=r"`support` and `offset` are too large for float64"):
        mg.SelectionProblem.from_table(table, 3, offset=np.full(8, 1.7e308))
    # below the overflow the answer is correct: the same set as at scale 1, gap 0 or proven
    big = mg.SelectionProblem.from_table(table * 1e300, 3)
    small = mg.SelectionProblem.from_table(table, 3)
    for method in ("milp", "bnb"):
        r = mg.solve(big, method)
        assert r.status is Status.OPTIMAL and np.isfinite(r.gap) and np.isfinite(r.bound)
        assert r.margin == pytest.approx(mg.solve(small, "brute").margin * 1e300, rel=1e-12)


def test_a_masked_table_is_refused():
    table = np.ma.masked_array(np.eye(3), mask=np.eye(3, dtype=bool))
    with pytest.raises(ValueError, match=r"`support` is a masked array with 3 masked entries"):
        mg.SelectionProblem.from_table(table, 2)
    with pytest.raises(ValueError, match=r"`offset` is a masked array with 1 masked entries"):
        mg.SelectionProblem.from_table(np.eye(3), 2, offset=np.ma.masked_array(np.zeros(3), mask=[0, 1, 0]))
    # nothing masked: the data as they are
    assert mg.SelectionProblem.from_table(np.ma.masked_array(np.eye(3)), 2).margin([0, 1]) == 0.0


def _result_dict():
    return mg.solve(mg.SelectionProblem.from_table(np.eye(3), 2), "brute").to_dict()


@pytest.mark.parametrize("key, value, match", [
    ("margin", float("nan"), r"`data\['margin'\]` must be a number, got NaN"),
    ("quality", "high", r"`data\['quality'\]` must be a number, got 'high'"),
    ("bound", float("nan"), r"`data\['bound'\]` must be a number, got NaN"),
    ("selected", [[0, 1]], r"`data\['selected'\]` must be a non-empty 1-D list of candidate indices, got shape \(1, 2\)"),
    ("selected", [], r"`data\['selected'\]` must be a non-empty 1-D list"),
    ("selected", [0.5, 1.0], r"`data\['selected'\]` must hold integers"),
    ("selected", [1, 1], r"`data\['selected'\]` must hold distinct non-negative indices"),
    ("history", [[0.0, 1.0]], r"`data\['history'\]` must be a list of \[seconds, incumbent, bound\] triples"),
])
def test_from_dict_refuses_what_no_result_can_be(key, value, match):
    data = _result_dict()
    data[key] = value
    with pytest.raises(ValueError, match=match):
        SelectionResult.from_dict(data)


def test_from_dict_reads_the_command_lines_json(tmp_path, capsys):
    from milpgrasp.cli import main

    out = tmp_path / "out.json"
    # `python -m milpgrasp select brain -k 7 --candidates 20 --json out.json`, in this process
    assert main(["select", "brain", "-k", "7", "--candidates", "20", "--json", str(out)]) == 0
    capsys.readouterr()
    with open(out) as fh:
        doc = json.load(fh)
    result = SelectionResult.from_dict(doc)  # the whole document, as written
    assert result.selected.tolist() == doc["selected"]
    assert result.status.value == doc["status"] and result.margin == doc["margin"]
    assert result == SelectionResult.from_dict(doc["result"])


def _dsearch_workers():
    kids = []
    for tid in os.listdir("/proc/self/task"):
        try:
            with open(f"/proc/self/task/{tid}/children") as fh:
                kids += [int(pid) for pid in fh.read().split()]
        except OSError:
            pass
    out = []
    for pid in kids:
        try:
            with open(f"/proc/{pid}/cmdline", "rb") as fh:
                if b"milpgrasp.solvers.dsearch.worker" in fh.read():
                    out.append(pid)
        except OSError:
            pass
    return out


def test_a_second_process_killed_by_sigabrt_loses_nothing():
    # what std::bad_alloc in the worker's compiled code does: SIGABRT; the parent takes its task
    # back and returns its own incumbent and a valid bound
    import threading

    from milpgrasp.solvers.dsearch import direction_search, loader

    loader.start()
    loader.wait()  # the kernels loaded before the clock starts (1-2 s in a fresh process)

    q = mg.problem_from_model("brain", k=7, n_candidates=120)
    problem = mg.SelectionProblem.from_table(q.support, 7, offset=q.offset)
    seed = mg.solve(problem, "saturate+polish")
    killed = []
    done = threading.Event()

    def kill_the_worker():
        while not done.is_set() and not killed:
            for pid in _dsearch_workers():
                time.sleep(0.5)
                os.kill(pid, signal.SIGABRT)
                killed.append(pid)
                break
            time.sleep(0.02)

    thread = threading.Thread(target=kill_the_worker, daemon=True)
    thread.start()
    try:
        r = direction_search(problem, time_limit=4.0, workers=2, spawn_delay=0.0, incumbent=seed.selected)
    finally:
        done.set()
        thread.join()
    assert killed, "the second process never started"
    assert r.status in (Status.TIME_LIMIT, Status.OPTIMAL), r.message
    assert r.margin >= seed.margin and r.bound >= r.margin
    assert r.bound <= problem.trivial_bound() * (1 + 1e-12)


def test_out_of_memory_before_the_root_bound_reports_the_trivial_bound(monkeypatch):
    # a MemoryError that lands before bnb has bounded its root left the bound inf (seen once in
    # the RLIMIT_AS run above); the trivial bound is a proof whatever the search's state
    from milpgrasp.problem import SelectionProblem

    problem = SelectionProblem.from_table(np.random.default_rng(7).random((30, 12)), 4)
    trivial = problem.trivial_bound()
    calls = []
    original = SelectionProblem.trivial_bound

    def first_call_out_of_memory(self):
        calls.append(1)
        if len(calls) == 1:
            raise MemoryError
        return original(self)

    monkeypatch.setattr(SelectionProblem, "trivial_bound", first_call_out_of_memory)
    result = mg.solve(problem, "bnb", race=None)
    assert len(calls) >= 2, "the root bound did not ask for the trivial bound"
    assert result.status is Status.MEMORY_LIMIT
    assert result.bound is not None and result.margin <= result.bound <= trivial * (1 + 1e-12)


@pytest.mark.parametrize("metric", ["qinf", "q1"])
@pytest.mark.parametrize("k", [3, 2000])
def test_the_trivial_bound_by_blocks_of_rows_equals_the_whole_table_formula(metric, k):
    # computed a block of rows at a time (it must be computable where memory is short): the same
    # number as the formula over the whole table, here over 4 blocks
    rng = np.random.default_rng(4)
    support, offset = rng.random((200, 2000)), rng.normal(size=200)
    problem = mg.SelectionProblem.from_table(support, k, metric=metric, offset=offset)
    if metric == "qinf":
        per_row = np.sort(support, axis=1)[:, -k:].sum(axis=1)
    else:
        per_row = support.max(axis=1)
    assert problem.trivial_bound() == pytest.approx(float((per_row - offset).min()), rel=1e-13, abs=0)


def test_an_import_or_fork_refused_for_memory_is_out_of_memory():
    """Under an address-space limit a lazy import of an extension module fails in the dynamic loader
    (``ImportError: ... failed to map segment``; seen for ``highspy`` in ``bnb`` with 2-30 MB left) and a
    fork with ``ENOMEM``: both a ``memory_limit`` result with a proven bound; other import and OS errors
    are raised as they are."""
    import errno

    from milpgrasp.solvers._memory import memory_safe

    problem = mg.SelectionProblem.from_table(np.random.default_rng(2).random((30, 9)), 3)
    raised = []

    @memory_safe("bnb")
    def method(problem, **options):
        raise raised[-1]

    for exc in (ImportError("/venv/highspy/_core.so: failed to map segment from shared object"),
                OSError(errno.ENOMEM, "Cannot allocate memory"), RuntimeError("can't start new thread")):
        raised.append(exc)
        result = method(problem)
        assert result.status is Status.MEMORY_LIMIT and type(exc).__name__ in result.message
        assert problem.margin(result.selected) <= result.bound <= problem.trivial_bound() * (1 + 1e-12)
    for exc in (ImportError("No module named 'gurobipy'"), OSError(errno.ENOENT, "No such file"),
                RuntimeError("something else")):
        raised.append(exc)
        with pytest.raises(type(exc)):
            method(problem)
