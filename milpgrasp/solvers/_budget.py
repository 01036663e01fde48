"""The budget of one solve: its deadline, its node limit, its Ctrl-C, and the words for a stop.

An exact method makes one :class:`Budget` at its entry from its ``time_limit`` and
``node_limit`` and passes it down: every check of the clock (the searches' check points,
the time left handed to a raced search, to a nested search or to the direction search
after "bnb"'s root, the node LP's deadline) reads it, so a limit is converted between a
deadline and seconds left in one place. A phase that gets what is left of the budget as
its own (the direction search after "bnb"'s root) takes :meth:`Budget.rest`.

The words a result's message gives for a status are :data:`STOP_WORDS`.
"""

import math
import time

from ..result import Status

__all__ = ["Budget", "CpuShare", "STOP_WORDS", "stop_words"]

#: what a result's message says for each way a solve ends (the searches' and HiGHS's)
STOP_WORDS = {
    Status.OPTIMAL: "optimal within the gap tolerance",
    Status.TIME_LIMIT: "time limit reached",
    Status.NODE_LIMIT: "node limit reached",
    Status.INTERRUPTED: "interrupted",
    Status.MEMORY_LIMIT: "out of memory: the incumbent and the bound proven before it",
}


def stop_words(status):
    """The words for why a solve stopped early: "time limit reached", "interrupted", ...
    (a status without words of its own: its value)."""
    if status in (Status.TIME_LIMIT, Status.NODE_LIMIT, Status.INTERRUPTED):
        return STOP_WORDS[status]
    return status.value


class Budget:
    """The limits of one solve, read wherever a search checks them.

    Parameters
    ----------
    time_limit : float or None
        Seconds from `start`; None for no limit.
    node_limit : int or None
        Nodes; None for no limit.
    start : float, optional
        ``time.perf_counter()`` at the start (default: now).
    catcher : object, optional
        The solve's Ctrl-C catcher (anything with a ``pressed`` flag, such as a
        :class:`~milpgrasp._interrupt.SigintCatcher`), read by :meth:`stop_status`.

    Attributes
    ----------
    start, deadline : float
        ``deadline`` is None without a time limit.
    time_limit, node_limit
        As given.
    """

    def __init__(self, time_limit=None, node_limit=None, *, start=None, catcher=None):
        self.start = time.perf_counter() if start is None else float(start)
        self.time_limit = None if time_limit is None else float(time_limit)
        self.deadline = None if time_limit is None else self.start + self.time_limit
        self.node_limit = node_limit
        self.catcher = catcher

    def __repr__(self):
        return f"Budget(time_limit={self.time_limit!r}, node_limit={self.node_limit!r})"

    def elapsed(self):
        """Seconds since the start."""
        return time.perf_counter() - self.start

    def remaining(self):
        """Seconds left (never negative), or None without a time limit."""
        return None if self.deadline is None else max(self.deadline - time.perf_counter(), 0.0)

    def left(self):
        """Seconds left (negative past the deadline), ``inf`` without a time limit."""
        return math.inf if self.deadline is None else self.deadline - time.perf_counter()

    def expired(self):
        """True once the deadline has passed."""
        return self.deadline is not None and time.perf_counter() >= self.deadline

    def out_of_nodes(self, nodes):
        """True once `nodes` reach the node limit."""
        return self.node_limit is not None and nodes >= self.node_limit

    def nodes_left(self, nodes):
        """Nodes left after `nodes` (at least 1), or None without a node limit."""
        return None if self.node_limit is None else max(self.node_limit - nodes, 1)

    def interrupted(self):
        """True once the catcher has caught a Ctrl-C."""
        return self.catcher is not None and bool(self.catcher.pressed)

    def stop_status(self, nodes=None):
        """Why the solve must stop now: INTERRUPTED, TIME_LIMIT, NODE_LIMIT (with `nodes`), or None."""
        if self.interrupted():
            return Status.INTERRUPTED
        if self.expired():
            return Status.TIME_LIMIT
        if nodes is not None and self.out_of_nodes(nodes):
            return Status.NODE_LIMIT
        return None

    def rest(self, nodes_used=0):
        """What is left, as a budget of its own from now: the seconds left (1 ms at least)
        and the nodes left after `nodes_used` (1 at least); the same catcher."""
        left = None if self.deadline is None else max(self.deadline - time.perf_counter(), 1e-3)
        return Budget(left, self.nodes_left(nodes_used), catcher=self.catcher)

    def within(self, seconds):
        """A part of at most `seconds` (and no later than this budget's deadline), without a
        node limit: a nested phase's. None when no time is left."""
        left = self.remaining()
        if left is not None:
            seconds = min(seconds, left)
        return Budget(seconds, catcher=self.catcher) if seconds > 0 else None


class CpuShare:
    """The effort limits of a loop with ``start`` (``perf_counter``) and ``cpu_start``
    (``process_time``) given in CPU seconds (the true-metric loop's looks, kicks and final effort)."""

    def cpu_seconds(self, seconds):
        """Wall seconds worth `seconds` of CPU at the share of a core the solve has had so far
        (at most 10x: a loaded machine gives an effort limit longer, so that it does the same work)."""
        wall = time.perf_counter() - self.start
        share = (time.process_time() - self.cpu_start) / wall if wall > 0.05 else 1.0
        return seconds / min(max(share, 0.1), 1.0)
