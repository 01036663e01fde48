"""One table per worker (milpgrasp.solvers.cluster.tables): a dsearch task searches its subtree as
fixings on the whole problem's tables, built once per solve and process. Checked against brute
force on the subtree, in this process; then two solves in a row on one cluster."""

import itertools
import os

import numpy as np
import pytest

from milpgrasp.problem import SelectionProblem
from milpgrasp.result import Status
from milpgrasp.solvers import solve
from milpgrasp.solvers.cluster import tables as wt

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _table(seed, n=12, k=4, metric="qinf", rows=40):
    rng = np.random.default_rng(seed)
    return SelectionProblem.from_table(rng.standard_normal((rows, n)), k, metric=metric,
                                       offset=0.3 * rng.standard_normal(rows))


def _subtree_max(problem, inside, cols):
    """The largest margin of a k-set of the subtree, by enumeration."""
    k_left = problem.k - inside.size
    sets = np.array([np.concatenate([inside, c]) for c in itertools.combinations(cols, k_left)], dtype=np.int64)
    block = problem.support[:, sets]  # (rows, sets, k)
    agg = block.max(axis=2) if problem.metric == "q1" else block.sum(axis=2)
    return float((agg - problem.offset[:, None]).min(axis=0).max())


def _a_subtree(problem, rng):
    n = problem.n_candidates
    perm = rng.permutation(n)
    n_in = int(rng.integers(0, 3))
    n_out = int(rng.integers(0, 4))
    return np.sort(perm[:n_in]), np.sort(perm[n_in + n_out:])


def _task(problem, inside, cols, level, seconds=5.0, token="test"):
    return wt.search_subtree(problem, inside, cols, token=token, options={}, seconds=seconds, level=level,
                             level_name=None)


@pytest.mark.parametrize("metric", ["qinf", "q1"])
def test_a_task_on_the_worker_tables_agrees_with_brute_force(metric):
    rng = np.random.default_rng(7)
    for seed in range(6):
        problem = _table(seed, metric=metric)
        inside, cols = _a_subtree(problem, rng)
        truth = _subtree_max(problem, inside, cols)
        # a level below the subtree's best: the task finds a set beating it, and proves the subtree
        out = _task(problem, inside, cols, level=truth - 0.05, token=f"bf-{metric}-{seed}")
        assert out["status"] == "optimal"
        assert out["selected"] is not None and out["margin"] >= truth - 1e-9  # (polished: maybe outside)
        assert out["bound"] >= truth - 1e-9
        # a level above it: nothing found, the bound still valid
        out = _task(problem, inside, cols, level=truth + 0.05, token=f"bf-{metric}-{seed}")
        assert out["selected"] is None and out["bound"] >= truth - 1e-9


def test_a_stopped_task_hands_back_a_frontier_that_covers_the_rest():
    """Stopped at once (a slice of a microsecond: one kernel call), the part searched is below
    ``explored`` and every other k-set of the subtree lies in one of the frontier's subtrees,
    each bound valid: the subtree's best is reached by one of them."""
    stopped = 0
    for seed in range(4):
        problem = _table(10 + seed, n=16, k=5, rows=60)
        inside, cols = np.zeros(0, dtype=np.int64), np.arange(16)
        truth = _subtree_max(problem, inside, cols)
        out = _task(problem, inside, cols, level=truth - 0.3, seconds=1e-6, token=f"fr-{seed}")
        if out["status"] == "optimal":  # one kernel call finished it
            continue
        stopped += 1
        covered = [out["explored"]] + [_subtree_max(problem, i, c) for i, c, _ in out["frontier"]
                                       if problem.k - i.size <= c.size]
        assert max(covered) >= truth - 1e-9
        for i, c, b in out["frontier"]:
            if problem.k - i.size <= c.size:
                assert b >= _subtree_max(problem, i, c) - 1e-9
    assert stopped  # the test saw frontiers


def test_the_cache_keeps_one_table_per_solve_and_never_mixes_them():
    a, b = _table(1), _table(2)  # the same shape, other entries
    wt._CACHE.clear()
    ta, _, _, built_a = wt.worker_tables(a, "solve-1")
    again, _, _, built_again = wt.worker_tables(a, "solve-1")
    assert built_a and not built_again and again is ta  # once per solve
    tb, _, _, built_b = wt.worker_tables(b, "solve-2")
    assert built_b and np.array_equal(tb.rows, b.support)
    # the token of another solve asked for with another table: rebuilt, not the stale one
    tc, _, _, built_c = wt.worker_tables(b, "solve-1")
    assert built_c and np.array_equal(tc.rows, b.support)
    for i in range(wt.CACHE_SOLVES + 2):
        wt.worker_tables(a, f"more-{i}")
    assert len(wt.cache_info()["tokens"]) == wt.CACHE_SOLVES
    # an empty cache (a restarted worker's process) builds the tables again from the problem
    wt._CACHE.clear()
    inside, cols = np.zeros(0, dtype=np.int64), np.arange(a.n_candidates)
    truth = solve(a, "brute").margin
    out = _task(a, inside, cols, level=truth - 0.05, token="solve-1")
    assert out["built"] and out["margin"] >= truth - 1e-9 and out["bound"] >= truth - 1e-9


def test_two_solves_in_a_row_on_one_cluster_keep_their_tables_apart():
    distributed = pytest.importorskip("distributed")
    os.environ["PYTHONPATH"] = ROOT + os.pathsep + os.environ.get("PYTHONPATH", "")
    from milpgrasp.solvers.cluster import ClusterOptions

    cluster = distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None)
    client = distributed.Client(cluster)
    try:
        wt._CACHE.clear()  # a thread worker: this process's cache is the worker's
        for seed in (4, 5):  # the same shape, other tables
            problem = _table(seed, n=14, k=4, rows=50)
            truth = solve(problem, "brute")
            record = []
            res = solve(problem, "dsearch", cluster=ClusterOptions(client, slice_seconds=0.05, root_seconds=0.01,
                                                                   subtrees=6, record=record))
            assert res.status is Status.OPTIMAL
            assert res.margin == pytest.approx(truth.margin, abs=1e-9)
            assert truth.margin - 1e-9 <= res.bound <= truth.margin + 1e-4 * max(1.0, abs(truth.margin))
            searched = [r for r in record if r.get("built") is not None]
            assert searched and not any(r["built"] for r in searched[1:])  # built once, by the first
        assert wt.cache_info()["builds"] >= 2 and len(wt.cache_info()["tokens"]) == 2
    finally:
        client.close()
        cluster.close()


def test_tables_with_lagrangian_slots_are_one_per_thread():
    """The node LPs write their rows into the slots as a task searches: two threads of a worker
    never share such tables (without slots they do), and the cache still counts solves."""
    import threading

    a = _table(3)
    wt._CACHE.clear()
    got = {}
    both = threading.Barrier(2)  # both threads alive while they build (a thread's id is reused once it ends)

    def build(name, slots):
        both.wait()
        got[name] = wt.worker_tables(a, "solve-s", slots=slots)[0]
        both.wait()

    for slots in (0, 4):
        threads = [threading.Thread(target=build, args=((t, slots), slots)) for t in range(2)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    assert got[(0, 0)] is got[(1, 0)] and got[(0, 4)] is not got[(1, 4)]
    assert got[(0, 4)].n_slots == 4 and np.array_equal(got[(0, 4)].table_rows()[0], a.support)
    assert wt.cache_info()["tokens"] == ["solve-s"]
