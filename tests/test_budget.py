"""The budget of one solve (milpgrasp.solvers._budget): limits read in one place."""

import math
import time
from types import SimpleNamespace

import pytest

from milpgrasp.result import Status
from milpgrasp.solvers._budget import STOP_WORDS, Budget, stop_words
from milpgrasp.solvers._highs_run import SolveGuard


def test_without_limits_nothing_stops():
    b = Budget()
    assert b.remaining() is None and b.left() == math.inf and not b.expired()
    assert b.nodes_left(10**9) is None and not b.out_of_nodes(10**9) and b.stop_status(10**9) is None


def test_the_deadline_and_the_node_limit():
    b = Budget(10.0, 50, start=time.perf_counter() - 4.0)
    assert 5.0 < b.remaining() <= 6.0 and b.left() == pytest.approx(b.remaining(), abs=0.1)
    assert b.nodes_left(20) == 30 and b.nodes_left(80) == 1
    assert b.stop_status(49) is None and b.stop_status(50) is Status.NODE_LIMIT
    late = Budget(1.0, start=time.perf_counter() - 2.0)
    assert late.expired() and late.remaining() == 0.0 and late.left() < -0.9
    assert late.stop_status() is Status.TIME_LIMIT


def test_ctrl_c_comes_first():
    catcher = SimpleNamespace(pressed=False)
    b = Budget(1.0, start=time.perf_counter() - 2.0, catcher=catcher)
    assert b.stop_status() is Status.TIME_LIMIT
    catcher.pressed = True
    assert b.interrupted() and b.stop_status() is Status.INTERRUPTED


def test_the_rest_and_a_part():
    b = Budget(10.0, 100, start=time.perf_counter() - 4.0)
    rest = b.rest(nodes_used=30)
    assert rest.node_limit == 70 and rest.deadline == pytest.approx(b.deadline, abs=0.05)
    assert Budget(1.0, 5, start=time.perf_counter() - 2.0).rest(9).time_limit == pytest.approx(1e-3)
    part = b.within(2.0)
    assert part.node_limit is None and part.time_limit == 2.0
    assert b.within(100.0).deadline == pytest.approx(b.deadline, abs=0.05)
    assert Budget(1.0, start=time.perf_counter() - 2.0).within(5.0) is None
    assert Budget().within(3.0).time_limit == 3.0


def test_the_stop_words_and_the_guard():
    assert stop_words(Status.TIME_LIMIT) == STOP_WORDS[Status.TIME_LIMIT] == "time limit reached"
    assert stop_words(Status.MEMORY_LIMIT) == Status.MEMORY_LIMIT.value  # HiGHS's words: none of its own
    guard = SolveGuard(1.0, start=time.perf_counter() - 2.0)
    assert guard.remaining() == 0.0 and guard.stop_reason() is Status.TIME_LIMIT
    guard.pressed = True
    assert guard.stop_reason() is Status.INTERRUPTED
