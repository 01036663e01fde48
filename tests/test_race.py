"""Tests of bnb's raced search (module ``bnb.race``): a second search in a subprocess."""

import dataclasses
import socket
import time
from multiprocessing.connection import Connection

import numpy as np
import pytest

from bank import SEARCH, all_margins, bank, brute_optimum, random_table, tol
from milpgrasp.result import Status
from milpgrasp.solvers.bnb import _Search, branch_and_bound, race
from milpgrasp.solvers.bnb.race import Bound, Incumbent, Result, Stop

pytestmark = pytest.mark.skipif(not race.available(), reason="the raced search needs POSIX")

BANK = bank()[::3]
IDS = [name for name, _ in BANK]


BASE = dataclasses.replace(SEARCH, heuristic_share=0.1)


def _search(problem, **options):
    return _Search(problem, dataclasses.replace(BASE, **options))


@pytest.mark.parametrize("branching", ["strong", "row"])
@pytest.mark.parametrize("name, problem", BANK, ids=IDS)
def test_raced_search_matches_brute_force(name, problem, branching):
    """The race starts at once (race_delay=0), so even the bank's small problems use it."""
    opt = brute_optimum(problem)
    res = branch_and_bound(problem, rel_gap=0.0, branching=branching, race_delay=0.0, engine="lp")
    assert res.status is Status.OPTIMAL
    assert abs(res.margin - opt) <= tol(opt), name
    assert res.bound >= opt - tol(opt)
    other = "row" if branching == "strong" else "strong"
    assert f"raced a branching={other!r} search" in res.message
    assert "ended without a report" not in res.message


@pytest.mark.parametrize("metric", ["qinf", "q1"])
def test_raced_search_under_a_node_limit_keeps_a_proof(metric):
    problem = random_table(21, n_directions=80, n_candidates=16, k=6, metric=metric, offset_scale=0.2)
    opt = brute_optimum(problem)
    res = branch_and_bound(problem, rel_gap=0.0, node_limit=2, heuristics=False, race_delay=0.0, engine="lp")
    assert res.status in (Status.NODE_LIMIT, Status.OPTIMAL)
    assert res.margin <= opt + tol(opt)
    assert res.bound >= opt - tol(opt)
    assert "raced a branching='row' search" in res.message


def test_race_none_and_the_heuristic_mode_search_alone():
    problem = random_table(5, n_directions=50, n_candidates=12, k=4)
    for options in (dict(race=None), dict(fix_lp_integral=True)):
        res = branch_and_bound(problem, race_delay=0.0, **options)
        assert "raced" not in res.message


def test_a_dead_raced_search_leaves_the_main_search_alone():
    """A subprocess that fails (here: an option it does not know) is reported, not fatal.

    The subprocess is given time to fail before the search starts: this small problem is
    proven in less time than a fresh interpreter needs to read its options, and a proven
    search stops its raced search at once, whatever it would have reported.
    """
    problem = random_table(8, n_directions=60, n_candidates=14, k=5)
    peer = race.Peer(problem, dict(no_such_option=1), None)
    peer.proc.wait(timeout=60.0)
    search = _search(problem)
    search.race.peer = search.race.link = peer
    status, bound = search.run()
    opt = brute_optimum(problem)
    assert status is Status.OPTIMAL
    assert abs(search.inc_value - opt) <= tol(opt)
    assert bound >= opt - tol(opt)
    assert "ended without a report" in search.race.note
    assert "no_such_option" in search.race.note


def test_shared_incumbents_are_re_evaluated_and_shared_bounds_recorded():
    problem = random_table(9, n_directions=60, n_candidates=14, k=5)
    search = _search(problem)
    sel = np.array([4, 0, 7, 2, 9])
    search.race.receive([Incumbent(sel)])
    assert search.inc_value == problem.margin(sel)  # from the table, not from the message
    assert search.incumbent.tolist() == sorted(sel.tolist())
    opt = brute_optimum(problem)
    search.current_bound = opt + 5.0  # as if a node with a weak bound were open
    search.race.receive([Bound(opt, 17)])
    assert search.race.nodes == 17
    assert search.global_bound() == opt
    # a larger bound from the other side never loosens a smaller one
    search.race.receive([Bound(opt + 1.0, 20)])
    assert search.race.bound == opt
    # once the other side's bound is within the tolerance, the regions dropped are bounded by it
    search.race.receive([Incumbent(np.array(max(all_margins(problem))[1]))])
    assert search.race.closes()
    assert search.pruned_max >= opt


def test_stop_request_ends_a_search_with_its_bound():
    problem = random_table(10, n_directions=60, n_candidates=14, k=5)
    search = _search(problem)
    search.race.receive([Stop()])
    status, bound = search.run()
    assert status is Status.INTERRUPTED
    assert bound >= brute_optimum(problem) - tol(bound)


def test_a_raced_search_whose_main_search_vanished_stops():
    """The subprocess's side: when the channel to the main search closes, it stops."""
    problem = random_table(12, n_directions=80, n_candidates=18, k=6)
    search = _search(problem, heuristics=False)
    ours, theirs = socket.socketpair()
    search.race.link = race.Link(Connection(ours.detach()))
    theirs.close()
    status, bound = search.run()
    assert status is Status.INTERRUPTED
    assert search.nodes == 0
    assert bound >= brute_optimum(problem) - tol(bound)


def test_the_subprocess_proves_and_its_result_closes_the_main_search():
    """End to end through a real subprocess: its report is a proof the main search accepts."""
    problem = random_table(13, n_directions=60, n_candidates=14, k=5, offset_scale=0.2)
    opt = brute_optimum(problem)
    peer = race.Peer(problem, dataclasses.asdict(dataclasses.replace(BASE, branching="row")), None)
    msgs = []
    deadline = time.monotonic() + 60.0
    while not any(isinstance(m, Result) for m in msgs) and peer.alive and time.monotonic() < deadline:
        msgs += peer.poll(0.1)
    peer.finish(msgs.extend, lambda: True, timeout=0.0)
    (result,) = [m for m in msgs if isinstance(m, Result)]
    assert result.status == "OPTIMAL"
    assert result.bound >= opt - tol(opt)
    assert problem.margin(result.selected) == pytest.approx(opt, abs=tol(opt))
    search = _search(problem, heuristics=False)
    search.race.receive(msgs)
    status, bound = search.run()
    assert status is Status.OPTIMAL
    assert search.nodes == 0  # closed by the other search's bound before branching
    assert abs(search.inc_value - opt) <= tol(opt)
    assert bound >= opt - tol(opt)
