"""Tests of bnb's split search (module ``bnb.race``, option ``split_k``): the second process
searches a share of the same tree, and the proven bound covers the nodes in flight."""

import dataclasses
import socket
from multiprocessing.connection import Connection

import numpy as np
import pytest

from bank import SEARCH, brute_optimum, random_table, tol
from milpgrasp.result import Status
from milpgrasp.solvers.bnb import _Search, branch_and_bound, race
from milpgrasp.solvers.bnb.node import FREE, Node
from milpgrasp.solvers.bnb.race import Bound, Hungry, Nodes, Start

pytestmark = pytest.mark.skipif(not race.available(), reason="the split search needs POSIX")

# a split forced at small k (split_k=1), started as soon as two nodes are open
SPLIT = dict(split_k=1, race="auto", race_delay=0.0)


def _search(problem, **options):
    return _Search(problem, dataclasses.replace(SEARCH, **{**SPLIT, **options}))


@pytest.mark.parametrize("seed, metric", [(39, "qinf"), (35, "q1")])
def test_split_search_matches_brute_force(seed, metric):
    problem = random_table(seed, n_directions=120, n_candidates=20, k=6, metric=metric, offset_scale=0.2)
    opt = brute_optimum(problem)
    res = branch_and_bound(problem, rel_gap=0.0, heuristics=False, engine="lp", handoff=None, **SPLIT)
    assert res.status is Status.OPTIMAL
    assert abs(res.margin - opt) <= tol(opt)
    assert res.bound >= opt - tol(opt)
    assert "split the tree with a second search" in res.message
    assert "ended without a report" not in res.message and "searched again" not in res.message


def test_below_split_k_the_second_search_races():
    problem = random_table(34, n_directions=80, n_candidates=16, k=5, offset_scale=0.2)
    res = branch_and_bound(problem, rel_gap=0.0, engine="lp", race_delay=0.0, split_k=6)
    assert "raced a branching='row' search" in res.message
    assert abs(res.margin - brute_optimum(problem)) <= tol(res.margin)


def test_split_under_a_node_limit_keeps_a_proof():
    problem = random_table(35, n_directions=120, n_candidates=20, k=6, offset_scale=0.2)
    opt = brute_optimum(problem)
    res = branch_and_bound(problem, rel_gap=0.0, heuristics=False, engine="lp", handoff=None, node_limit=4, **SPLIT)
    assert res.status in (Status.NODE_LIMIT, Status.OPTIMAL)
    assert res.margin <= opt + tol(opt)
    assert res.bound >= opt - tol(opt)


def _offered(seed):
    """A split search's main side on a small table, its incumbent offered and no node in hand:
    ``(problem, search, incumbent value)``."""
    problem = random_table(seed, n_directions=60, n_candidates=14, k=5)
    search = _search(problem)
    search.offer(np.arange(5))
    search.current_bound = None
    return problem, search, search.inc_value


def _open_nodes(search, bounds):
    for b in bounds:
        search.push(Node(float(b), np.full(search.n, FREE, dtype=np.int8), 1))


def test_nodes_in_flight_stay_in_the_senders_bound_until_acknowledged():
    """The main side's bookkeeping over a socket pair (the other end played by the test)."""
    problem, search, v = _offered(36)
    _open_nodes(search, v + np.arange(1.0, 7.0))  # six open nodes, bounds v+1 .. v+6
    assert search.global_bound() == v + 6.0
    ours, theirs = socket.socketpair()
    other = Connection(theirs.detach())
    r = search.race
    seed = r.seed()
    # started by hand (no subprocess: the test plays it)
    r.link, r.splitting, r.branching = race.Link(Connection(ours.detach())), True, None
    r.link.send(Start(problem, {}, None, seed))
    assert sorted(seed["nodes"].bounds) == [v + 1.0, v + 3.0, v + 5.0]  # every other node, the best kept
    assert search.global_bound() == v + 6.0
    other.recv()
    # a report sent before the batch arrived covers none of it: the batch stays counted here
    search.heap.clear()
    other.send(Bound(v, 0, -1))
    r.sync()
    assert r.peer_bound == v and r.outbox
    assert search.global_bound() == v + 5.0
    # acknowledged: the other side's report covers it now
    other.send(Bound(v + 2.0, 3, 0))
    r.sync()
    assert not r.outbox and r.nodes == 3
    assert search.global_bound() == v + 2.0
    # a request for nodes takes half of the open ones, counted until acknowledged
    _open_nodes(search, [v + 4.0, v + 7.0])
    other.send(Hungry())
    r.sync()
    msgs = []
    while other.poll(1.0):
        msgs.append(other.recv())
        if isinstance(msgs[-1], Nodes):
            break
    (batch,) = [m for m in msgs if isinstance(m, Nodes)]
    assert batch.seq == 1 and batch.bounds.tolist() == [v + 4.0]
    assert [-e[0] for e in search.heap] == [v + 7.0]
    search.heap.clear()
    assert search.global_bound() == v + 4.0
    # the other side vanishes without a Result: every batch ever sent is searched again here
    other.close()
    r.sync()
    assert r.lost and not r.splitting and r.peer_bound == -np.inf
    assert sorted(-e[0] for e in search.heap) == [v + 1.0, v + 3.0, v + 4.0, v + 5.0]
    assert search.global_bound() == v + 5.0


def test_the_receiving_side_acknowledges_and_reports_without_its_outbox():
    problem, main, v = _offered(37)
    _open_nodes(main, v + np.arange(1.0, 5.0))
    seed = main.race.seed()
    worker = _Search(problem, dataclasses.replace(SEARCH, race=None))
    ours, theirs = socket.socketpair()
    other = Connection(theirs.detach())
    worker.race.link = race.Link(Connection(ours.detach()))
    worker.race.adopt(seed)
    assert worker.race.split and not worker.race.is_main and worker.race.acked == 0
    assert sorted(-e[0] for e in worker.heap) == [v + 1.0, v + 3.0]
    worker.offer(np.arange(5), shared=True)
    worker.race.sync()
    (ack,) = [m for m in [other.recv()] if isinstance(m, Bound)]
    assert ack.acked == 0 and ack.bound == v + 3.0
    # what it hands back is in its own bound, not in its reports (the receiver has it first)
    other.send(Hungry())
    worker.race.sync()
    got = other.recv()
    while not isinstance(got, Nodes):
        got = other.recv()
    assert got.bounds.tolist() == [v + 1.0]
    assert worker.global_bound() == v + 3.0
    assert worker.own_bound(outbox=False) == v + 3.0
    worker.heap.clear()
    assert worker.own_bound() == v + 1.0 and worker.own_bound(outbox=False) == v
    other.close()


def test_a_killed_subprocess_leaves_the_main_search_to_finish_alone():
    """The subprocess is killed as soon as it holds nodes of the split: without its Result every node
    sent is searched again here. (Killed after a Result that closed its part, it would leave only
    the unacknowledged batches to search again: that report is a proof.)

    A table whose search alone takes a few hundred nodes: a larger one (20 candidates, k = 6, about
    5,000 nodes) took 1-3 minutes once all its nodes came back."""
    problem = random_table(33, n_directions=120, n_candidates=14, k=5, offset_scale=0.2)
    opt = brute_optimum(problem)
    search = _search(problem, handoff=None)
    sync = search.race.sync

    def sync_and_kill():
        sync()
        r = search.race
        if r.splitting and r.given > 0 and r.peer is not None and r.peer.proc.poll() is None:
            r.peer.proc.kill()
            r.peer.proc.wait()

    search.race.sync = sync_and_kill
    status, bound = search.run()
    assert search.race.lost
    assert "with its part open" in search.race.note
    assert status is Status.OPTIMAL
    assert abs(search.inc_value - opt) <= tol(opt)
    assert bound >= opt - tol(opt)


@pytest.mark.parametrize(
    "value, error, match",
    [(0, ValueError, r"`split_k` must be >= 1"), (2.5, TypeError, "`split_k`"), ("12", TypeError, "`split_k`")],
)
def test_split_k_is_checked(value, error, match):
    with pytest.raises(error, match=match):
        branch_and_bound(random_table(1, k=3), split_k=value)


def test_split_k_is_a_public_option():
    from milpgrasp.solvers import method_options

    assert "split_k" in method_options("bnb")


def test_a_batch_is_capped_to_fit_the_socket_buffer(monkeypatch):
    """Every other node among the best ones, at most `BATCH_BYTES` of states; the rest stay."""
    problem, search, v = _offered(36)
    _open_nodes(search, v + np.arange(1.0, 11.0))
    monkeypatch.setattr(race, "BATCH_BYTES", 3 * (search.n + 16))
    batch = search.race.give()
    assert batch.bounds.tolist() == [v + 9.0, v + 7.0, v + 5.0]
    assert sorted(-e[0] for e in search.heap) == [v + 1.0, v + 2.0, v + 3.0, v + 4.0, v + 6.0, v + 8.0, v + 10.0]
    assert search.own_bound() == v + 10.0 and search.race.outbox_max == v + 9.0


def test_the_copies_of_sent_nodes_forget_what_the_incumbent_prunes():
    problem, search, v = _offered(36)
    tiny = 1e-12 * max(1.0, abs(v))  # within the gap tolerance of the incumbent
    _open_nodes(search, [v + tiny, v + 2.0, v + 3.0, v + 4.0])
    search.race.give()
    (batch,) = search.race.sent
    assert sorted(batch.bounds) == [v + tiny, v + 3.0]
    search.race.compact()
    (batch,) = search.race.sent
    assert batch.bounds.tolist() == [v + 3.0] and batch.states.shape == (1, search.n)
    assert search.pruned_max == v + tiny  # within the tolerance: recorded, the bound stays a proof
