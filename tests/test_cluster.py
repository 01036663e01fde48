"""One exact solve over a Dask cluster (milpgrasp.solvers.cluster): brute force, the
single-machine search, a worker killed and a restart mid-solve, the time limit, Ctrl-C."""

import os
import re
import signal
import threading
import time

import numpy as np
import pytest

distributed = pytest.importorskip("distributed")
import dask  # noqa: E402

from milpgrasp.problem import SelectionProblem  # noqa: E402
from milpgrasp.result import Status  # noqa: E402
from milpgrasp.solvers import solve  # noqa: E402
from milpgrasp.solvers.cluster import ClusterOptions  # noqa: E402
from milpgrasp.solvers.cluster.replay import critical_path, replay  # noqa: E402
from milpgrasp.solvers.cluster.subtree import sub_problem  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope="module")
def client():
    """Two worker processes of one thread each, created once for the module. A task whose
    worker dies is not retried by the scheduler (``allowed-failures`` 0): its future fails
    with KilledWorker, and the solve itself must submit the subtree again."""
    os.environ["PYTHONPATH"] = ROOT + os.pathsep + os.environ.get("PYTHONPATH", "")
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                           dashboard_address=None)
    client = distributed.Client(cluster)
    client.run(_warm)  # the compiled kernels loaded once per worker, not inside a test's clock
    yield client
    client.close()
    cluster.close()


def _warm():
    problem = _table(0, 8, 3, "qinf")
    solve(problem, "dsearch", workers=1)
    solve(problem, "bnb", race=None)
    return True


def _table(seed, n, k, metric, rows=40):
    rng = np.random.default_rng(seed)
    return SelectionProblem.from_table(rng.standard_normal((rows, n)), k, metric=metric,
                                       offset=0.3 * rng.standard_normal(rows))


def _hard(seed=1):
    """A table whose search takes a few seconds on one core (many subtrees at slices of 0.3 s)."""
    rng = np.random.default_rng(seed)
    return SelectionProblem.from_table(rng.random((200, 30)), 6, offset=np.full(200, 1.5))


@pytest.mark.parametrize("metric", ["qinf", "q1"])
def test_a_subtree_is_the_problem_with_contacts_fixed(metric):
    problem = _table(3, 9, 4, metric)
    inside, cols = np.array([2, 5]), np.array([0, 1, 4, 7, 8])
    sub = sub_problem(problem, inside, cols)
    for rest in ([0, 1], [4, 8], [1, 7]):
        full = np.concatenate([inside, cols[np.searchsorted(cols, rest)]])
        assert sub.margin(np.searchsorted(cols, rest)) == pytest.approx(problem.margin(full), abs=1e-12)


@pytest.mark.parametrize("method", ["bnb", "dsearch"])
@pytest.mark.parametrize("metric", ["qinf", "q1"])
def test_cluster_solve_agrees_with_brute_force(client, method, metric):
    for seed in (0, 1):
        problem = _table(seed, 13, 4, metric)
        truth = solve(problem, "brute")
        res = solve(problem, method, cluster=ClusterOptions(client, subtrees=6))
        assert res.status is Status.OPTIMAL
        assert res.margin == pytest.approx(truth.margin, abs=1e-9)
        assert truth.margin - 1e-9 <= res.bound <= truth.margin + 1e-4 * max(1.0, abs(truth.margin))


def test_cluster_solve_agrees_with_the_single_machine_search(client):
    import milpgrasp as mg

    problem = mg.problem_from_model("brain", k=7, n_candidates=16, resolution=2)
    single = solve(problem, "dsearch", directions="grid", workers=1)
    spread = solve(problem, "dsearch", directions="grid", cluster=client)
    assert single.status is Status.OPTIMAL and spread.status is Status.OPTIMAL
    assert spread.grid_margin == pytest.approx(single.grid_margin, rel=1e-4)
    assert spread.bound >= single.grid_margin * (1 - 1e-9)


def test_a_scheduler_address_and_the_true_metric(client):
    import milpgrasp as mg

    problem = mg.problem_from_model("brain", k=7, n_candidates=12, resolution=2)
    single = solve(problem, "dsearch", workers=1)  # the true metric (the default with geometry)
    spread = solve(problem, "dsearch", cluster=client.scheduler.address)
    assert single.status is Status.OPTIMAL and spread.status is Status.OPTIMAL
    assert spread.margin == pytest.approx(single.margin, rel=1e-3, abs=1e-9)
    assert spread.bound >= single.margin - 1e-3 * max(1.0, abs(single.margin))


def _kill_a_busy_worker(client, done):
    """Kill the process of a worker that is running one of the solve's tasks (os._exit)."""
    while not done.is_set():
        busy = [w for w, keys in client.processing().items() if any("milpgrasp-subtree" in k for k in keys)]
        if busy:
            try:
                client.run(os._exit, 1, workers=busy[:1])
            except Exception:  # the worker died answering
                pass
            return busy[0]
        time.sleep(0.02)
    return None


def test_a_worker_killed_mid_task_loses_no_proof(client):
    problem = _table(5, 20, 5, "qinf", rows=100)
    truth = solve(problem, "brute")
    assert truth.status is Status.OPTIMAL
    done, killed = threading.Event(), []
    killer = threading.Thread(target=lambda: killed.append(_kill_a_busy_worker(client, done)))
    killer.start()
    try:
        res = solve(problem, "dsearch", cluster=ClusterOptions(client, slice_seconds=0.2))
    finally:
        done.set()
        killer.join()
    assert killed and killed[0] is not None  # a worker was killed while it ran a subtree
    lost = int(re.search(r"(\d+) lost and run again", res.message).group(1))
    assert lost >= 1  # its task failed (KilledWorker) and the driver submitted the subtree again
    assert res.status is Status.OPTIMAL
    assert res.margin == pytest.approx(truth.margin, abs=1e-9)
    assert res.bound >= truth.margin - 1e-9


def test_the_time_limit_gives_a_valid_bound(client):
    problem = _hard(3)
    truth = solve(problem, "dsearch", workers=1)
    start = time.perf_counter()
    res = solve(problem, "dsearch", time_limit=0.5, cluster=ClusterOptions(client, slice_seconds=0.2))
    assert time.perf_counter() - start < 30.0  # generous: the limit is honoured, not hung on
    assert res.status in (Status.TIME_LIMIT, Status.OPTIMAL)
    assert res.bound >= truth.margin - 1e-9
    assert res.margin <= truth.margin + 1e-9


@pytest.mark.skipif(os.name != "posix", reason="SIGINT to this process")
def test_ctrl_c_gives_a_valid_bound(client):
    problem = _hard(4)
    truth = solve(problem, "bnb", race=None)
    timer = threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGINT))
    res = None
    timer.start()
    try:
        res = solve(problem, "dsearch", cluster=ClusterOptions(client, slice_seconds=0.2))
        timer.cancel()  # the solve may end before the signal: then it is not sent
        timer.join()
    except KeyboardInterrupt:
        if res is None:
            raise  # the solve let the Ctrl-C escape
        # else: the signal landed after the solve had returned its result
    assert res.status in (Status.INTERRUPTED, Status.OPTIMAL)
    assert res.bound >= truth.margin - 1e-9


def test_cluster_errors_name_the_parameter(client):
    problem = _table(0, 8, 3, "qinf")
    with pytest.raises(ValueError, match="`cluster` applies to the exact searches"):
        solve(problem, "milp", cluster=client)
    with pytest.raises(TypeError, match="`cluster` must be a distributed.Client"):
        solve(problem, "bnb", cluster=42)
    with pytest.raises(ValueError, match="`cluster.subtrees` must be a positive int"):
        solve(problem, "bnb", cluster=ClusterOptions(client, subtrees=0))


def _record(task, parent, cost, priority=1.0):
    return {"task": task, "parent": parent, "cost": cost, "priority": priority, "submitted": 0.0,
            "start": 0.0, "finished": cost, "outcome": "closed"}


def test_the_replay_schedules_the_recorded_tree():
    # two first tasks; task 1's result makes tasks 2 and 3; task 3's makes 4
    records = [_record(0, None, 3.0, 2.0), _record(1, None, 1.0, 1.0), _record(2, 1, 2.0), _record(3, 1, 1.0),
               _record(4, 3, 4.0)]
    assert replay(records, 1, latency=0.0) == pytest.approx(11.0)  # the sum of the costs
    assert replay(records, 64, latency=0.0) == pytest.approx(6.0)  # the chain 1 -> 3 -> 4
    assert critical_path(records, latency=0.0) == pytest.approx(6.0)
    # two workers: 0 on one (0-3), 1 on the other (0-1), then 2 (1-3) and 3 (3-4) and 4 (4-8)
    assert replay(records, 2, latency=0.0) == pytest.approx(8.0)
    assert replay(records, 2, latency=0.5) == pytest.approx(9.0)  # 1.5-3.5, 3-4, 4.5-8.5, +0.5
    lost = dict(_record(5, None, 100.0), outcome="lost")
    assert replay(records + [lost], 1, latency=0.0) == pytest.approx(11.0)


def test_a_task_runs_on_one_core():
    """Inside a task the method's second core is off (``bnb``'s raced search, ``dsearch``'s
    second process), whatever the options say: no child process runs during the task. The
    control, the same search outside a task with its second process on, shows the check
    sees one."""
    from milpgrasp.solvers.cluster.subtree import _children_cpu, run_subtree

    problem = _hard(1)
    everything = np.arange(problem.n_candidates)
    before = _children_cpu()
    control = solve(problem, "dsearch", workers=2, spawn_delay=0.0, time_limit=10.0)
    assert "two processes" in control.message and _children_cpu() > before
    second_core = {"dsearch": {"workers": 2, "spawn_delay": 0.0}, "bnb": {"race": "auto", "race_delay": 0.0}}
    for method, options in second_core.items():
        out = run_subtree(problem, np.zeros(0, dtype=np.int64), everything, method=method, options=options,
                          seconds=1.5, level=-np.inf, level_name=None, seed=None)
        assert out["outcome"] == "searched"
        assert out["children_cpu"] == 0.0, method  # no second process
        assert out["cpu"] <= out["cost"] + 0.05, method  # no busy second thread either


def test_a_task_reads_the_shared_level(client):
    """The best margin the driver publishes (a distributed.Variable) is what a task on a worker
    searches against, not the stale value it was submitted with."""
    from milpgrasp.solvers.cluster.subtree import run_subtree

    problem = _table(2, 12, 4, "qinf")
    truth = solve(problem, "brute").margin
    name = "milpgrasp-level-test"
    level = distributed.Variable(name, client=client)
    level.set(truth)
    try:
        out = client.submit(run_subtree, problem, np.zeros(0, dtype=np.int64), np.arange(12), method="dsearch",
                            options={}, seconds=5.0, level=-1e9, level_name=name, seed=None, pure=False).result()
    finally:
        level.delete()
    assert out["level"] == pytest.approx(truth)
    assert out["bound"] >= truth - 1e-9


def test_the_root_hands_its_node_lp_depth_to_later_tasks(client):
    record = []
    # a search of about a second on one core (130k nodes), so that the root's 0.1 s slice runs out
    # whatever the machine's speed
    rng = np.random.default_rng(1)
    problem = SelectionProblem.from_table(rng.random((200, 36)), 7, offset=np.full(200, 1.5))
    res = solve(problem, "dsearch", cluster=ClusterOptions(client, slice_seconds=0.2, root_seconds=0.1, subtrees=6,
                                                           record=record))
    assert res.status is Status.OPTIMAL
    searched = sorted((r for r in record if r.get("node_lp", "pruned") != "pruned" and r["outcome"] != "lost"),
                      key=lambda r: r["task"])
    # the first result to come back with a tuned depth (by its arrival: on a loaded machine the
    # root may stop before its first node LP, and then its pieces tune, finishing in any order)
    first = min((r for r in searched if r.get("lp_r") is not None), key=lambda r: r["finished"])
    later = [r for r in searched if r["submitted"] > first["finished"]]
    assert first.get("node_lp") is None  # it tuned (the method's default)
    assert later  # the root's slice ran out: its pieces came after it
    for r in later:
        k_left = problem.k - r["inside"]
        assert r["node_lp"] == (first["lp_r"] if first["lp_r"] <= k_left else False)


def test_a_slice_is_cpu_seconds_and_the_root_is_shorter_on_many_workers():
    from milpgrasp.solvers.cluster.driver import MIN_SHARE, ROOT_SECONDS, _Driver
    from milpgrasp.solvers.cluster.subtree import Subtree

    driver = _Driver(_table(0, 8, 3, "qinf"), "dsearch", {}, ClusterOptions(None, slice_seconds=4.0), None)
    root = Subtree(np.zeros(0, dtype=np.int64), np.arange(8))
    piece = Subtree(np.array([1]), np.arange(2, 8), depth=1)
    assert driver.wall_slice(piece) == pytest.approx(4.0)  # no task back yet: a share of 1
    driver.n_threads = 2
    assert driver.wall_slice(root) == pytest.approx(2.0)
    driver.n_threads = 64
    assert driver.wall_slice(root) == pytest.approx(ROOT_SECONDS)
    driver.shares = [0.5] * 8  # the tasks got half a core each
    assert driver.wall_slice(piece) == pytest.approx(8.0)
    driver.shares = [0.01] * 8
    assert driver.wall_slice(piece) == pytest.approx(4.0 / MIN_SHARE)
    driver.spec.root_seconds = 1.0
    driver.shares = []
    assert driver.wall_slice(root) == pytest.approx(1.0)


def test_a_stopped_task_hands_back_its_frontier(client):
    """With slices of a third of the one-core search's time (measured here: the machine's speed
    does not decide whether a task stops) the dsearch tasks stop inside their subtrees and hand
    back their open frontier, which the driver queues in place of the subtree (the part searched
    closed): the solve agrees with brute force and with the single-machine search."""
    rng = np.random.default_rng(2)
    problem = SelectionProblem.from_table(rng.random((150, 24)), 6, offset=np.full(150, 1.5))
    truth = solve(problem, "brute")
    solve(problem, "dsearch", workers=1)  # (its kernels loaded: the next one is timed)
    cpu = time.process_time()
    single = solve(problem, "dsearch", workers=1)
    piece = (time.process_time() - cpu) / 3  # (slices are CPU seconds)
    record = []
    res = solve(problem, "dsearch", cluster=ClusterOptions(client, slice_seconds=piece, root_seconds=piece / 2,
                                                           record=record))
    assert single.status is Status.OPTIMAL and res.status is Status.OPTIMAL
    assert res.margin == pytest.approx(truth.margin, abs=1e-12)
    assert single.margin == pytest.approx(truth.margin, abs=1e-12)
    assert truth.margin - 1e-12 <= res.bound <= truth.margin + 1e-4 * max(1.0, abs(truth.margin))
    handed = [r for r in record if r["outcome"] == "frontier"]
    assert handed  # (a frontier may come back empty: its short searches ruled it all out)
    children = {r["parent"] for r in record}
    assert any(r["task"] in children for r in handed)  # its frontier became tasks of their own
    assert f"{len(handed)} frontier(s) handed back" in res.message
