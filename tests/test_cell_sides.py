"""The sides of a compiled cell search on two cores (milpgrasp.oracle.cell_sides, milpgrasp._threads).

A search whose sides run at once is the same search as one whose sides run in turn (its bracket, its
directions, its count of programmes), with and without the cells a done side takes from the other; its
certified lower end never passes a dense sample and meets the bracket of a search on one side. The
probe's descents in two halves are the descents in one. The second core's thread is a daemon (the
command line's fast exit), takes exceptions back to the caller, and leaves the switch interval as it was.
"""

import sys
import threading

import numpy as np
import pytest

import milpgrasp._threads as threads
from milpgrasp.friction import Coulomb, PyramidFriction, SoftFinger
from milpgrasp.oracle import cell_sides, fast_cells, set_true_quality

from bank import random_wrench_sets

MODELS = [Coulomb(0.5), SoftFinger(0.5, 0.2), PyramidFriction(0.5, 8)]


@pytest.fixture(scope="module", autouse=True)
def _compiled():
    fast_cells.warm()


@pytest.fixture
def shares(monkeypatch):
    """The cells one side gave another (the real hand-over, counted)."""
    given = []
    real = cell_sides._share

    def counted(giver, taker):
        given.append(int(giver.ist[0]))
        return real(giver, taker)

    monkeypatch.setattr(cell_sides, "_share", counted)
    return given


def _certify(bases, center, model, metric, **options):
    fast_cells.forget()  # (a fresh search: the oracle resumes a kept one)
    method = "cells" if isinstance(model, PyramidFriction) else None
    return set_true_quality(bases, metric, center=center, friction=model, warn=False, method=method, **options)


def _unit(x):
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


@pytest.mark.parametrize("model", MODELS, ids=lambda m: type(m).__name__)
@pytest.mark.parametrize("metric", ["qinf", "q1"])
def test_two_cores_give_the_search_of_one(model, metric, monkeypatch, shares):
    """Sides at once, sides in turn: the same bracket, directions and programmes, bit for bit; a small
    epoch, so that there are many merges and a done side takes cells from the other."""
    monkeypatch.setattr(cell_sides, "EPOCH", 256)
    monkeypatch.setattr(cell_sides, "SHARE_MIN", 8)
    monkeypatch.setattr(threads, "_cores", [True])  # (the worker thread even on a one-core machine)
    rng = np.random.default_rng(5)
    seen_shares = 0
    for seed in range(3):
        bases, center, sets = random_wrench_sets(model, metric, 300 + seed, k=6)
        runs = []
        for parallel in (True, False):
            monkeypatch.setattr(threads, "PARALLEL", parallel)
            before = len(shares)
            t = _certify(bases, center, model, metric, count=3)
            runs.append((t, len(shares) - before))
        (a, shared_a), (b, shared_b) = runs
        assert (a.lower, a.upper, a.evaluations, a.method) == (b.lower, b.upper, b.evaluations, b.method)
        assert np.array_equal(a.directions, b.directions) and shared_a == shared_b
        seen_shares += shared_a
        if a.method == "projection":
            continue
        dirs = np.vstack([_unit(rng.normal(size=(20_000, sets.dim))), _unit(a.directions[0] + 0.02 *
                                                                          rng.normal(size=(5000, sets.dim)))])
        assert a.lower <= float(sets.phi(dirs).min()) + 1e-12
        monkeypatch.setattr(cell_sides, "SIDES", 1)
        one = _certify(bases, center, model, metric)
        monkeypatch.setattr(cell_sides, "SIDES", 2)
        assert a.lower <= one.upper + 1e-12 and one.lower <= a.upper + 1e-12
    assert seen_shares  # (the hand-over was exercised)


def test_a_share_moves_every_other_open_cell_with_its_ancestor():
    """After a hand-over the two sides' open cells are the giver's before (their boxes, keys and ancestors'
    bounds and points), both heaps are heaps, and no slot is held twice."""
    bases, center, sets = random_wrench_sets(Coulomb(0.5), "qinf", 11, k=5)
    giver = fast_cells._KernelCells(sets, cap=64)
    taker = fast_cells._KernelCells(sets, cap=64)
    rng = np.random.default_rng(3)
    n = 40
    lo = rng.uniform(-1, 0, size=(n, sets.dim - 1))
    for i in range(n):
        giver.add_cell(i % (2 * sets.dim), lo[i], lo[i] + 0.5, float(i % 7))
    # two ancestors, one with a point, hold some of the cells
    giver.ist[6] = 2
    giver.anc_bound[:2] = (2.5, 3.5)
    giver.anc_state[:2] = giver.k.A_DONE
    giver.anc_point[:2] = (giver.add_point(np.arange(sets.dim, dtype=float)), -1)
    giver.anc_live[:2] = 0
    for cid in range(0, n, 3):
        a = cid % 2
        giver.anc[cid] = a
        giver.anc_live[a] += 1
    before = _open(giver)
    taker.add_cell(0, np.zeros(sets.dim - 1), np.ones(sets.dim - 1), 0.25)
    mine = _open(taker)
    cell_sides._share(giver, taker)
    after = _open(giver) + _open(taker)
    assert sorted(after) == sorted(before + mine)
    assert abs(len(_open(giver)) - n / 2) <= 1
    for state in (giver, taker):
        m = int(state.ist[0])
        keys = state.hkey[:m]
        assert all(keys[(i - 1) // 2] <= keys[i] for i in range(1, m))  # a binary heap
        assert len(set(state.hid[:m].tolist())) == m
        assert not set(state.hid[:m].tolist()) & set(state.free[:int(state.ist[2])].tolist())
    live = {}
    for cid in taker.hid[:int(taker.ist[0])]:
        if taker.anc[cid] >= 0:
            live[int(taker.anc[cid])] = live.get(int(taker.anc[cid]), 0) + 1
    assert all(int(taker.anc_live[a]) == c for a, c in live.items())
    assert int(giver.anc_live[:2].sum()) + sum(live.values()) == len(range(0, n, 3))


def _open(state):
    """The open cells of a kernel state: (key, face, box, ancestor's bound, ancestor's point) each."""
    cells = []
    for pos in range(int(state.ist[0])):
        cid = int(state.hid[pos])
        a = int(state.anc[cid])
        point = None if a < 0 or state.anc_point[a] < 0 else tuple(state.pts[state.anc_point[a]])
        cells.append((float(state.hkey[pos]), int(state.face[cid]), tuple(state.lo[cid]), tuple(state.hi[cid]),
                      None if a < 0 else float(state.anc_bound[a]), point))
    return cells


def test_the_descents_in_two_halves_are_the_descents_in_one(monkeypatch):
    from milpgrasp import problem_from_model
    from milpgrasp.solvers._probe import SetModel, descend

    problem = problem_from_model("gun", k=4, friction="coulomb", mu=0.5, n_candidates=30)
    model = SetModel(problem.geometry, np.array([1, 5, 9, 20]), "qinf")
    starts = np.random.default_rng(0).normal(size=(41, problem.geometry.directions.shape[1]))
    monkeypatch.setattr(threads, "_cores", [True])
    out = []
    for parallel in (True, False):
        monkeypatch.setattr(threads, "PARALLEL", parallel)
        out.append(descend(model, starts, compiled=True))
    one = [descend(model, starts[i:i + 1], compiled=True) for i in range(3)]
    assert np.array_equal(out[0][0], out[1][0]) and np.array_equal(out[0][1], out[1][1])
    for i, (d, v) in enumerate(one):
        assert np.array_equal(d[0], out[0][0][i]) and v[0] == out[0][1][i]


def test_the_second_cores_thread_is_a_daemon_and_hands_back_errors(monkeypatch):
    monkeypatch.setattr(threads, "PARALLEL", True)
    monkeypatch.setattr(threads, "_cores", [True])
    interval = sys.getswitchinterval()
    ran, names = [], []

    def job(i):
        names.append(threading.current_thread().name)
        if i == 2:
            raise ValueError("item 2")
        ran.append(i)

    with pytest.raises(ValueError, match="item 2"):
        threads.each([0, 1, 2], job)
    assert sorted(ran) == [0, 1]  # every item ran before the error came back
    assert sys.getswitchinterval() == interval
    worker = threads._the_worker()
    assert worker.thread.daemon and worker.thread.is_alive() and worker.thread.name in names
    # an item that asks for the second core itself runs its items in turn (no wait on its own thread)
    nested = []
    threads.each([0, 1], lambda i: threads.each([10 * i, 10 * i + 1], nested.append) if i else None)
    assert sorted(nested) == [10, 11]


def test_a_forked_child_gets_its_own_second_core_thread(monkeypatch):
    """A child forked after the worker thread started (a process pool of an exact solve) makes its own:
    its two-sided searches do not wait for a thread that the fork left behind."""
    import multiprocessing

    monkeypatch.setattr(threads, "PARALLEL", True)
    monkeypatch.setattr(threads, "_cores", [True])
    threads.each([0, 1], lambda i: None)  # (the parent's worker started)
    context = multiprocessing.get_context("fork")
    with context.Pool(1) as pool:
        done = pool.apply_async(_two_parts).get(timeout=60)
    assert done == [0, 1]


def _two_parts():
    out = []
    threads.each([0, 1], out.append)
    return sorted(out)


def test_one_thread_when_asked(monkeypatch):
    """``MILPGRASP_THREADS=1``: every part in the caller's thread."""
    monkeypatch.setenv("MILPGRASP_THREADS", "1")
    monkeypatch.setattr(threads, "_cores", [])
    names = []
    threads.each([0, 1, 2], lambda i: names.append(threading.current_thread().name))
    assert names == [threading.current_thread().name] * 3
    assert threads._cores == [False]


def test_parts_run_in_turn_where_no_thread_can_start(monkeypatch):
    """Under an address-space limit a thread's stack is refused first: the parts run in the caller's
    thread (the same results), no error."""
    monkeypatch.setattr(threads, "PARALLEL", True)
    monkeypatch.setattr(threads, "_cores", [True])
    monkeypatch.setattr(threads, "_worker", [])

    def refuse(self):
        raise RuntimeError("can't start new thread")

    monkeypatch.setattr(threading.Thread, "start", refuse)
    names = []
    threads.each([0, 1], lambda i: names.append(threading.current_thread().name))
    assert names == [threading.current_thread().name] * 2 and threads._worker == []
