"""Method "dsearch": the direction search against brute force, limits, Ctrl-C, both processes."""

import itertools
import os
import signal
import threading
import re
import time

import numpy as np
import pytest
from bank import SigintInAFinalizer, bank, random_table

import milpgrasp
from milpgrasp.problem import SelectionProblem
from milpgrasp.result import Status
from milpgrasp.solvers import method_options, solve
from milpgrasp.solvers.dsearch import (
    LevelSearch,
    Tables,
    direction_search,
    level_above,
    node_upper_bound,
    prove_level,
)
from milpgrasp.solvers.dsearch.codes import EXCLUDED, FREE, SELECTED
from milpgrasp.solvers.dsearch.kernels import EXHAUSTED, FOUND, disjoint_partners
from milpgrasp.solvers.dsearch.loader import POLL_SECONDS

AGREE = 1e-9


def _table(seed, *, metric, n=9, m=24, k=None, offset_scale=0.0, ties=False, negative=False):
    rng = np.random.default_rng(seed)
    y = rng.normal(size=(m, 4))
    y /= np.linalg.norm(y, axis=1, keepdims=True)
    support = y @ rng.normal(size=(4, n))
    if not negative:
        support = np.maximum(support, 0.0)
    if ties:
        support = np.round(support, 1)
        support[:, 1] = support[:, 0]
    offset = offset_scale * (y @ rng.normal(size=4))
    k = int(rng.integers(1, n + 1)) if k is None else k
    return SelectionProblem.from_table(support, k, metric=metric, offset=offset)


def _random_tables(metric, count, seed0):
    out = []
    for s in range(count):
        seed = seed0 + s
        kind = s % 5
        k = 1 if s % 17 == 0 else (9 if s % 19 == 0 else None)  # k = 1 and k = n now and then
        out.append(_table(seed, metric=metric, k=k, offset_scale=0.0 if kind < 2 else 0.4, ties=kind == 1,
                          negative=kind == 4))
    return out


def _check_optimal(problem, result, best):
    assert result.status is Status.OPTIMAL, result.message
    # dsearch proves the optimum of the table it is given (its grid margin; equal to the
    # margin for a bare table)
    assert result.grid_margin == pytest.approx(best, abs=AGREE)
    assert result.bound >= best - AGREE
    assert len(result.selected) == problem.k


@pytest.mark.parametrize("metric", ["qinf", "q1"])
def test_matches_brute_force_on_random_tables(metric):
    for problem in _random_tables(metric, 150, 1000 if metric == "qinf" else 5000):
        best = solve(problem, "brute", directions="grid").grid_margin
        _check_optimal(problem, direction_search(problem, workers=1, rel_gap=0.0), best)


@pytest.mark.parametrize("metric", ["qinf", "q1"])
def test_matches_brute_force_from_a_poor_start(metric):
    # starting from the worst single set makes the search climb through many levels
    for problem in _random_tables(metric, 40, 9000):
        brute = solve(problem, "brute")
        worst = np.argsort(problem.support.sum(axis=0))[: problem.k]
        _check_optimal(problem, direction_search(problem, workers=1, rel_gap=0.0, incumbent=worst), brute.margin)


def test_matches_brute_force_on_the_shared_bank():
    for name, problem in bank():
        best = solve(problem, "brute", directions="grid").grid_margin
        result = direction_search(problem, workers=1)
        assert result.status is Status.OPTIMAL, name
        assert result.margin >= best - 1e-4 * max(1.0, abs(best)), name  # within rel_gap 1e-4
        assert result.bound >= best - AGREE, name


@pytest.fixture(scope="module")
def contact_problems():
    """Frictionless tables on the direction grid (antipodal rows) from a few mesh contacts."""
    out = []
    for name, n, k in [("gun", 11, 4), ("airplane", 12, 5), ("vase", 11, 7), ("shark", 12, 6)]:
        mesh = milpgrasp.load_object(name)
        for seed in range(20):  # a few samples have flat normal wrenches (no ellipsoid norm)
            contacts = milpgrasp.sample_contacts(mesh, n, rng=seed)
            try:
                tables = [SelectionProblem.from_contacts(contacts, k, metric=metric, resolution=2)
                          for metric in ("qinf", "q1")]
            except ValueError:
                continue
            out.extend(tables)
            out.append(SelectionProblem.from_contacts(contacts, k, resolution=2, gravity=0.3))
            break
    assert len(out) == 12
    return out


@pytest.mark.filterwarnings("ignore:k=\\d+ frictionless contacts cannot hold")  # (the grid value is what these test)
def test_matches_brute_force_on_antipodal_contact_tables(contact_problems):
    for problem in contact_problems:
        best = solve(problem, "brute", directions="grid").grid_margin
        result = direction_search(problem, workers=1, rel_gap=0.0)
        _check_optimal(problem, result, best)
        if problem.metric == "qinf":
            assert "antipodal row pairs" in result.message and "no row pairs" not in result.message
            without = direction_search(problem, workers=1, rel_gap=0.0, pairs=False)
            _check_optimal(problem, without, best)
            assert result.nodes <= without.nodes


def test_partners_are_antipodal_directions_for_frictionless_rows(contact_problems):
    problem = contact_problems[0]
    dirs = problem.geometry.directions
    partner = Tables(problem.support, problem.offset, problem.k, "qinf", directions=dirs).partner
    from_table = disjoint_partners(np.array(problem.support), 0.0)
    ok = from_table >= 0
    assert ok.any() and np.all(np.minimum(problem.support[ok], problem.support[from_table[ok]]) <= 0.0)
    paired = np.flatnonzero(partner >= 0)
    assert paired.size == len(dirs)  # every grid direction has its antipode
    assert np.all(partner[partner[paired]] == paired)  # symmetric
    sup = problem.support
    assert np.all(np.minimum(sup[paired], sup[partner[paired]]) <= 0.0)  # disjoint supports
    antipodal = np.isclose(dirs[paired] @ dirs[partner[paired]].T, -1.0).diagonal()
    assert antipodal.all()


_REFERENCE_SCRIPT = """
import sys, json
import numpy as np
from milpgrasp.solvers.dsearch.search import LevelSearch, Tables
cases = json.loads(sys.stdin.read())
out = []
for c in cases:
    tables = Tables(np.array(c["support"]), np.array(c["offset"]), c["k"], c["metric"])
    search = LevelSearch(tables)
    codes = []
    while True:
        code = search.run(c["level"], 7)
        codes.append([code, sorted(int(i) for i in search.found) if code == 1 else []])
        if code != 2:
            break
    out.append([codes, search.nodes, search.pair_cuts])
print(json.dumps(out))
"""


def _level_runs(cases):
    out = []
    for c in cases:
        tables = Tables(np.array(c["support"]), np.array(c["offset"]), c["k"], c["metric"])
        search = LevelSearch(tables)
        codes = []
        while True:
            code = search.run(c["level"], 7)
            codes.append([code, sorted(int(i) for i in search.found) if code == FOUND else []])
            if code != 2:
                break
        out.append([codes, search.nodes, search.pair_cuts])
    return out


def test_compiled_kernel_agrees_with_its_interpreted_source():
    """The same kernels run by CPython (NUMBA_DISABLE_JIT=1): same answers, same nodes."""
    import json
    import subprocess
    import sys

    cases = []
    for metric in ("qinf", "q1"):
        for problem in _random_tables(metric, 10, 700):
            brute = solve(problem, "brute", directions="grid").grid_margin
            slack = Tables(problem.support, problem.offset, problem.k, metric).slack
            for level in (brute, level_above(brute, 0.0, 0.0, slack), brute - 0.05):
                cases.append({"support": problem.support.tolist(), "offset": problem.offset.tolist(),
                              "k": problem.k, "metric": metric, "level": level, "brute": brute})
    compiled = _level_runs(cases)
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    env["PYTHONPATH"] = os.pathsep.join([os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                                         env.get("PYTHONPATH", "")])
    proc = subprocess.run([sys.executable, "-c", _REFERENCE_SCRIPT], input=json.dumps(cases), env=env,
                          capture_output=True, text=True, timeout=120, check=True)
    reference = json.loads(proc.stdout)
    assert compiled == reference
    for case, (codes, nodes, _) in zip(cases, compiled):
        assert (codes[-1][0] == EXHAUSTED) == (case["level"] > case["brute"] + 1e-12)
        assert nodes >= 1


def _random_fixings(rng, n, s):
    """Case `s`'s fixings of `n` candidates: ``s % 3`` IN, ``s % 4`` OUT (a permutation of `rng`),
    and the node's status array."""
    perm = rng.permutation(n)
    include, exclude = perm[: s % 3], perm[3: 3 + s % 4]
    status = np.full(n, FREE, dtype=np.int8)
    status[exclude] = EXCLUDED
    status[include] = SELECTED
    return include, exclude, status


def _best_restricted(problem, include, exclude):
    n, k = problem.n_candidates, problem.k
    pool = [i for i in range(n) if i not in set(include) | set(exclude)]
    best = -np.inf
    for rest in itertools.combinations(pool, k - len(include)):
        best = max(best, problem.margin(list(include) + list(rest)))
    return best


@pytest.mark.parametrize("metric", ["qinf", "q1"])
def test_prove_level_on_sub_problems(metric):
    rng = np.random.default_rng(3)
    for s in range(40):
        problem = _table(400 + s, metric=metric, n=9, k=4, offset_scale=0.3 * (s % 2))
        include, exclude, _ = _random_fixings(rng, 9, s)
        best = _best_restricted(problem, include, exclude)
        for level in (best, best + 1e-6, best - 0.1):
            out = prove_level(problem, level, include=include, exclude=exclude)
            assert out.proven == (level > best + 1e-12)
            assert out.bound >= best - AGREE
            if out.selected is not None:
                assert set(include) <= set(out.selected) and not set(exclude) & set(out.selected)
                assert problem.margin(out.selected) >= level - 1e-12


def test_nodes_with_one_contact_left_are_decided_on_their_complete_sets():
    # Q∞ nodes with one contact left branch on the free candidates that complete a set at the
    # level (killer rows first, then each column): tables with more rows than the killer ring,
    # the sub-problems' root itself a one-contact node (include k - 1) and whole searches
    rng = np.random.default_rng(11)
    for s in range(30):
        problem = _table(800 + s, metric="qinf", n=12, m=60, k=3, offset_scale=0.3 * (s % 2), negative=s % 3 == 0)
        perm = rng.permutation(12)
        include, exclude = perm[:2], perm[2: 2 + s % 4]
        best = _best_restricted(problem, include, exclude)
        for level in (best, best + 1e-6, best - 0.1):
            out = prove_level(problem, level, include=include, exclude=exclude)
            assert out.proven == (level > best + 1e-12)
            if out.selected is not None:
                assert set(include) <= set(out.selected) and not set(exclude) & set(out.selected)
                assert problem.margin(out.selected) >= level - 1e-12
        brute = solve(problem, "brute", directions="grid").grid_margin
        _check_optimal(problem, direction_search(problem, workers=1, rel_gap=0.0), brute)


def test_node_limit_gives_a_valid_bound():
    for metric in ("qinf", "q1"):
        for s, problem in enumerate(_random_tables(metric, 40, 3000)):
            best = solve(problem, "brute", directions="grid").grid_margin
            worst = np.argsort(problem.support.sum(axis=0))[: problem.k]
            for workers, limit in ((1, 1), (1, 2), (1, 3), (1, 6), (2, 1 + s % 4)) if s < 4 else ((1, 1 + s % 7),):
                r = direction_search(problem, node_limit=limit, workers=workers, spawn_delay=0.0, rel_gap=0.0,
                                     incumbent=worst if s % 2 else None)
                assert r.status in (Status.NODE_LIMIT, Status.OPTIMAL), r.message
                assert r.bound >= best - AGREE
                assert r.bound >= r.margin
                if r.status is Status.OPTIMAL:
                    assert r.margin == pytest.approx(best, abs=AGREE)


@pytest.fixture(scope="module")
def hard_problem():
    """A 100-candidate suite table that takes the search well over a second (gun, k = 11)."""
    contacts = milpgrasp.sample_contacts(milpgrasp.load_object("gun"), 100, rng=0)
    prove_level(random_table(1, k=3), 0.5)  # numba's start in this process (1-2 s) is not the search's
    return SelectionProblem.from_contacts(contacts, 11, resolution=3)


@pytest.mark.parametrize("workers", [1, 2])
def test_time_limit_is_held_with_a_valid_bound(hard_problem, workers):
    start = solve(hard_problem, "saturate+polish").selected  # the heuristic start has no time limit
    r = direction_search(hard_problem, time_limit=1.0, workers=workers, spawn_delay=0.0, incumbent=start)
    assert r.status is Status.TIME_LIMIT, r.message
    assert r.wall_time < 1.0 + 0.8  # about 0.2 s on an idle machine; slack for a loaded one
    assert r.bound >= r.margin and np.isfinite(r.bound)
    assert r.bound <= node_upper_bound_of_root(hard_problem) + 1e-9
    times = [h[0] for h in r.history]
    assert times == sorted(times)
    # half the time gone: the LP relaxation bounds the rest (or says its share ran out on a loaded machine)
    assert "root LP bound" in r.message or "root LP stopped before a bound" in r.message
    if workers == 2:
        assert "two processes" in r.message


def node_upper_bound_of_root(problem):
    top = np.sort(problem.support, axis=1)[:, -problem.k:]
    return float((top.sum(axis=1) - problem.offset).min())




@pytest.mark.parametrize("workers", [1, 2])
def test_ctrl_c_returns_the_incumbent_and_a_valid_bound(default_sigint, hard_problem, workers):
    known = solve(hard_problem, "saturate+polish").margin
    timer = threading.Timer(1.2, os.kill, args=(os.getpid(), signal.SIGINT))
    timer.start()
    try:
        r = direction_search(hard_problem, workers=workers, spawn_delay=0.0, time_limit=30.0)
    finally:
        timer.cancel()
    assert r.status is Status.INTERRUPTED, r.message
    assert r.bound >= max(known, r.margin) and np.isfinite(r.bound)
    assert r.bound <= node_upper_bound_of_root(hard_problem) + 1e-9
    assert r.wall_time < 1.2 + 0.8  # about 0.2 s on an idle machine; slack for a loaded one
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
@pytest.mark.parametrize("workers", [1, 2])
def test_a_ctrl_c_swallowed_by_a_finalizer_still_stops_the_search(default_sigint, hard_problem, monkeypatch,
                                                                  workers):
    """A Ctrl-C 1 s into a dsearch solve landed in a weakref callback of a garbage
    collection and the solve ran 29 s to its limit; the search remembers it and its check
    points raise it again."""
    from milpgrasp.solvers.dsearch.driver import Driver

    adapt = Driver.adapt
    start = time.perf_counter()

    def adapt_then_collect(self, nodes, seconds):
        adapt(self, nodes, seconds)
        if time.perf_counter() - start > 0.3 and not SigintInAFinalizer.ran:
            SigintInAFinalizer()  # dropped at once: its __del__ runs here, in the main thread

    monkeypatch.setattr(Driver, "adapt", adapt_then_collect)
    SigintInAFinalizer.ran = SigintInAFinalizer.missed = False
    r = direction_search(hard_problem, workers=workers, spawn_delay=0.0, time_limit=10.0)
    assert SigintInAFinalizer.ran and not SigintInAFinalizer.missed  # it was swallowed there
    assert r.status is Status.INTERRUPTED, r.message
    assert r.wall_time < 0.3 + 1.5, r.wall_time  # not the 10 s limit
    assert r.bound >= r.margin and np.isfinite(r.bound)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


@pytest.mark.filterwarnings("ignore:k=\\d+ frictionless contacts cannot hold")  # (the grid value is what these test)
def test_two_processes_match_brute_force(contact_problems):
    for problem in contact_problems[:6]:
        best = solve(problem, "brute", directions="grid").grid_margin
        r = direction_search(problem, workers=2, spawn_delay=0.0, rel_gap=0.0)
        _check_optimal(problem, r, best)


def test_two_processes_share_the_root_children():
    contacts = milpgrasp.sample_contacts(milpgrasp.load_object("shark"), 40, rng=1)
    problem = SelectionProblem.from_contacts(contacts, 7, resolution=2)
    single = direction_search(problem, workers=1)
    double = direction_search(problem, workers=2, spawn_delay=0.0)
    assert single.optimal and double.optimal
    assert double.margin == pytest.approx(single.margin, rel=1e-4)
    assert "two processes" in double.message


def test_a_second_process_whose_table_cannot_be_written_leaves_the_search_to_one(monkeypatch):
    """The table file of the second process cannot be written (a full disk, a quota): the search goes on in
    this process and proves the optimum, saying so (the OSError threw the solve away)."""
    from milpgrasp.solvers.dsearch import parallel

    contacts = milpgrasp.sample_contacts(milpgrasp.load_object("shark"), 40, rng=1)
    problem = SelectionProblem.from_contacts(contacts, 7, resolution=2)
    single = direction_search(problem, workers=1)

    def full(*args, **kwargs):
        raise OSError(27, "File too large")

    monkeypatch.setattr(parallel.np, "savez", full)
    alone = direction_search(problem, workers=2, spawn_delay=0.0)
    assert alone.optimal and alone.margin == pytest.approx(single.margin, rel=1e-4)
    assert "one process (the second could not be started: [Errno 27] File too large)" in alone.message


class _Revealer:
    """A separator that knows the big table: the hidden row most below the set's margin on
    the rows revealed so far, or None."""

    def __init__(self, big, small):
        self.big = big
        self.rows, self.offset = small.support, small.offset
        self.calls = 0

    def __call__(self, selected):
        self.calls += 1
        shown = float(np.min(_agg(self.rows[:, selected], self.big.metric) - self.offset))
        values = self.big.values(selected)
        j = int(np.argmin(values))
        if values[j] >= shown - 1e-12:
            return None
        self.rows = np.vstack([self.rows, self.big.support[[j]]])
        self.offset = np.concatenate([self.offset, self.big.offset[[j]]])
        return self.big.support[[j]], self.big.offset[[j]]


def _hidden_rows_problem(seed, metric):
    big = _table(seed, metric=metric, n=10, m=60, k=4, offset_scale=0.3)
    shown = np.arange(0, 60, 6)  # a tenth of the rows visible
    small = SelectionProblem.from_table(big.support[shown], 4, metric=metric, offset=big.offset[shown])
    return big, small


@pytest.mark.parametrize("workers", [1, 2])
@pytest.mark.parametrize("metric", ["qinf", "q1"])
def test_separate_reveals_rows_lazily_and_finds_the_true_optimum(metric, workers):
    # two workers: the second process sends its sets here to be certified (spawned at once; a
    # subprocess per solve, so fewer seeds)
    for seed in range(12 if workers == 1 else 4):
        big, small = _hidden_rows_problem(600 + seed, metric)
        separate = _Revealer(big, small)
        r = direction_search(small, workers=workers, separate=separate, rel_gap=0.0, spawn_delay=0.0)
        best = solve(big, "brute", directions="grid").grid_margin
        assert r.status is Status.OPTIMAL, r.message
        assert big.margin(r.selected) == pytest.approx(best, abs=AGREE)
        assert r.margin == pytest.approx(best, abs=AGREE)  # the result's table is the grown one
        assert r.bound >= best - AGREE
        assert separate.calls, "the separator was never called"
        assert r.nodes > 0 and "rows added by `separate`" in r.message


@pytest.mark.parametrize("engine", ["directions", "auto"])
@pytest.mark.parametrize("metric", ["qinf", "q1"])
def test_bnb_hands_its_separator_to_the_direction_search(metric, engine, monkeypatch):
    from milpgrasp.solvers import bnb

    monkeypatch.setattr(bnb, "AUTO_ROOT_GAP", -1.0)  # "auto" hands over unless its root closes
    handed = 0
    for seed in range(8):
        big, small = _hidden_rows_problem(700 + seed, metric)
        separate = _Revealer(big, small)
        r = bnb.branch_and_bound(small, engine=engine, race=None, separate=separate, rel_gap=0.0)
        assert r.status is Status.OPTIMAL, r.message
        if engine == "auto" and "chose the direction search" not in r.message:
            # the LP search proved the small table in its root: its result is about that table
            assert r.margin == pytest.approx(solve(small, "brute").grid_margin, abs=AGREE)
            continue
        handed += 1
        best = solve(big, "brute", directions="grid").grid_margin
        assert big.margin(r.selected) == pytest.approx(best, abs=AGREE)
        assert r.margin == pytest.approx(best, abs=AGREE)  # the result is over the grown table
        assert r.bound >= best - AGREE
        assert separate.calls and "rows added by `separate`" in r.message
    assert handed >= (4 if metric == "qinf" or engine == "directions" else 1)


def _agg(block, metric):
    return block.max(axis=1) if metric == "q1" else block.sum(axis=1)


def test_registry_and_options():
    assert "workers" in method_options("dsearch") and "separate" in method_options("dsearch")
    problem = random_table(1, k=3)
    assert solve(problem, "dsearch", workers=1).optimal


@pytest.mark.parametrize(
    "options, error, match",
    [
        ({"time_limit": 0.0}, ValueError, "`time_limit`"),
        ({"node_limit": 0}, ValueError, "`node_limit`"),
        ({"rel_gap": -1.0}, ValueError, "`rel_gap`"),
        ({"workers": 3}, ValueError, "`workers`"),
        ({"separate": 3}, TypeError, "`separate`"),
        ({"incumbent": [0, 1]}, ValueError, "`selected`"),
        ({"verbose": 2}, TypeError, "`verbose`"),
        ({"kicks": "yes"}, TypeError, "`kicks`"),
    ],
)
def test_validation(options, error, match):
    with pytest.raises(error, match=match):
        direction_search(random_table(1, k=3), **options)


@pytest.mark.parametrize(
    "options, match",
    [
        ({"include": [0, 1], "exclude": [1]}, "share"),
        ({"include": [0, 1, 2, 3]}, "more than k"),
        ({"exclude": [99]}, r"`exclude` indices"),
        ({"include": [0.5]}, "`include`"),
    ],
)
def test_prove_level_validation(options, match):
    with pytest.raises(ValueError, match=match):
        prove_level(random_table(1, k=3), 0.5, **options)


def test_direction_search_rejects_a_non_problem():
    with pytest.raises(TypeError, match="`problem`"):
        direction_search(np.ones((3, 3)))


_FIRST_CALL_SCRIPT = r"""
import json, os, signal, sys, threading, time
import numpy as np
from milpgrasp.problem import SelectionProblem
from milpgrasp.solvers import solve
import milpgrasp.solvers.dsearch  # noqa: F401  (imports no numba: the kernels load in the solve)
from milpgrasp.solvers.dsearch import loader

case = json.loads(sys.stdin.read())
problem = SelectionProblem.from_table(np.array(case["support"]), case["k"], metric=case["metric"],
                                      offset=np.array(case["offset"]))
numba_before = "numba" in sys.modules
fired = {}

def fire():
    fired["at"] = time.perf_counter()
    os.kill(os.getpid(), signal.SIGINT)

timer = threading.Timer(case["delay"], fire)
timer.start()
r = solve(problem, "dsearch", time_limit=60.0)
back = time.perf_counter()
timer.join()
loaded_then = loader.ready()
looks = [0]  # the wait's looks at its stop test: one per poll, not a spin (a Ctrl-C broke Thread.join)
t_wait = time.perf_counter()
loader.wait(stop=lambda: looks.__setitem__(0, looks[0] + 1))
waited = time.perf_counter() - t_wait
again = solve(problem, "dsearch", time_limit=60.0)  # the load finished harmlessly
print(json.dumps({"status": r.status.name, "late": back - fired["at"], "bound": r.bound, "margin": r.margin,
                  "k": len(r.selected), "message": r.message, "numba_before": numba_before,
                  "loaded_then": loaded_then, "again": again.status.name, "again_margin": again.grid_margin,
                  "looks": looks[0], "waited": waited}))
"""


@pytest.mark.parametrize("metric", ["qinf", "q1"])
def test_ctrl_c_while_the_kernels_load_returns_within_a_second(metric):
    """SIGINT during the first dsearch call of a fresh process (numba loading its kernels)."""
    import json
    import subprocess
    import sys

    problem = random_table(5, n_directions=60, n_candidates=12, k=4, metric=metric, offset_scale=0.2)
    best = solve(problem, "brute", directions="grid").grid_margin
    case = {"support": problem.support.tolist(), "offset": problem.offset.tolist(), "k": problem.k,
            "metric": metric, "delay": 0.2}
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                                         env.get("PYTHONPATH", "")])
    proc = subprocess.run([sys.executable, "-c", _FIRST_CALL_SCRIPT], input=json.dumps(case), env=env,
                          capture_output=True, text=True, timeout=120, check=True)
    out = json.loads(proc.stdout)
    assert not out["numba_before"]
    assert not out["loaded_then"], "the signal came after the load: the test did not test it"
    assert out["status"] == "INTERRUPTED", out["message"]
    assert out["late"] <= 1.0, f"returned {out['late']:.2f} s after the signal"
    assert out["k"] == problem.k
    assert out["margin"] <= best + AGREE
    assert out["bound"] >= best - AGREE  # the root bound: valid
    assert out["bound"] <= problem.trivial_bound() + 1e-12
    assert out["again"] == "OPTIMAL"
    assert out["again_margin"] == pytest.approx(best, abs=AGREE)
    # after the Ctrl-C the wait sleeps between its looks (it spun, starving the load: 13-17 s)
    assert out["looks"] <= 3 * out["waited"] / POLL_SECONDS + 5, out


def test_time_limit_holds_with_thousands_of_candidates():
    # the root has a task per candidate, and each task has its own bound: when those were
    # partitions of the whole table, at 2,000 candidates they alone took a minute under a
    # 2 s limit (compiled now: 0.2 ms each)
    from milpgrasp.instances import problem_from_model

    problem = problem_from_model("random-table", k=7, n_candidates=2000, metric="qinf")
    t0 = time.perf_counter()
    res = direction_search(problem, time_limit=2.0)
    wall = time.perf_counter() - t0
    assert res.status in (Status.TIME_LIMIT, Status.OPTIMAL)
    assert wall <= 2.0 + 2.0, wall  # generous: a shared machine
    assert res.bound >= problem.margin(res.selected) - 1e-9 and np.isfinite(res.bound)


@pytest.mark.parametrize("metric", ["qinf", "q1"])
def test_node_upper_bound_is_the_top_r_formula_and_bounds_every_set_of_the_node(metric):
    """The compiled bound (each row's sorted order, free entries first found) against the
    formula through a sort of each row, and against brute force over the node's sets;
    ties, negative entries, offsets, empty and full nodes."""
    rng = np.random.default_rng(5)
    seen_empty = 0
    for s in range(300):
        n, k = int(rng.integers(1, 8)), int(rng.integers(1, 5))
        problem = random_table(s, n_directions=int(rng.integers(1, 12)), n_candidates=n, k=min(k, n),
                               metric=metric, offset_scale=0.5 * (s % 3), ties=s % 4 == 0 and n >= 2)
        support = problem.support - (0.3 if s % 5 == 0 else 0.0)  # some negative entries
        tables = Tables(support, problem.offset, problem.k, metric, pairs=False)
        status = rng.integers(0, 3, size=n).astype(np.int8)
        sel, free = np.flatnonzero(status == SELECTED), np.flatnonzero(status == FREE)
        r = problem.k - sel.size
        got = node_upper_bound(tables, status)
        if r < 0 or free.size < r:
            assert got == -np.inf
            seen_empty += 1
            continue
        if metric == "q1":
            pool = np.concatenate([sel, free]) if r > 0 else sel
            want = (support[:, pool].max(axis=1) - problem.offset).min()
        else:
            top = np.sort(support[:, free], axis=1)[:, free.size - r:]
            want = (support[:, sel].sum(axis=1) + top.sum(axis=1) - problem.offset).min()
        assert got == pytest.approx(want, rel=1e-12, abs=1e-12), s
        agg = np.max if metric == "q1" else np.sum
        for extra in itertools.combinations(free, r):
            chosen = np.concatenate([sel, np.array(extra, dtype=np.int64)])
            margin = (agg(support[:, chosen], axis=1) - problem.offset).min()
            assert margin <= got + tables.slack, s
    assert seen_empty > 10


def test_the_progress_bound_of_two_processes_is_the_bound_a_stop_reports(caplog):
    # the progress line printed the level it was testing as "bound" (issue 28: progress and
    # summary disagreed); every bound printed is a bound on what is left, so none is below
    # the bound reported at the stop, which only tightens
    import logging

    problem = milpgrasp.problem_from_model("brain", k=7, n_candidates=60, seed=0)
    with caplog.at_level(logging.INFO, logger="milpgrasp"):
        result = milpgrasp.solve(problem, "dsearch", directions="grid", time_limit=2.5, workers=2, spawn_delay=0.0,
                          verbose=True)
    bounds = [float(m.group(1)) for r in caplog.records
              if (m := re.search(r"dsearch: .* bound (\S+)", r.getMessage()))]
    assert bounds, "no progress line"
    assert result.bound is not None
    # (printed with 6 significant digits: the root LP's bound, when it is the one reported, prints rounded down)
    assert min(bounds) >= result.bound - 5e-6 * max(1.0, abs(result.bound))
