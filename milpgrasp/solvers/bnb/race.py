"""A second branch-and-bound search raced in a subprocess (``bnb``'s ``race`` option).

No single branching rule wins on the paper-like suite: ordering MAYBE by a tight row
(``branching="row"``) proves some instances ten times sooner than reliability branching
and others six times later (``docs/benchmarks.md``, section "bnb_options"). HiGHS MILP
uses both cores of a two-core machine; ``bnb`` uses the second one for the other rule:
a solve still running after ``race_delay`` starts a second search with the other rule.

The two searches solve the same problem and talk over a private socket pair, one
message type per kind:

- :class:`Start`: the problem, the raced search's options and the current incumbent;
- :class:`Incumbent`: a new incumbent (the receiver re-evaluates it from its table);
- :class:`Bound`: the sender's proven global bound, about four times a second;
- :class:`Result`: the subprocess's last word;
- :class:`Stop`: the main search is done, the subprocess reports and exits.

Each side prunes against the better incumbent and may close on the other's bound: both
bounds are proofs for the same table, so their minimum is one too; the first proof ends
both, and the smaller of the two bounds is reported. The subprocess is a fresh
interpreter (:mod:`.worker`), never a fork: a forked HiGHS thread pool can deadlock, and
spawning through :mod:`multiprocessing` would re-import the caller's main module. POSIX
only (it passes a descriptor to the child).
"""

import dataclasses
import os
import threading
import time
from typing import NamedTuple

from .._link import Incumbent, Link, Stop, WorkerLink

import numpy as np

__all__ = ["available", "raced_branching", "Link", "Peer", "Race", "Start", "Incumbent", "Bound", "Result", "Stop"]

SHARE_EVERY = 0.25  # seconds between bound messages
POLL_EVERY = 0.05  # seconds between the raced search's looks for a Stop at its check points
# seconds the main search waits for the raced search's result: after its proof only the
# node count is missing; after a limit or Ctrl-C, the result must come within the second
# the caller allows for stopping (the last Bound received is a proof anyway)
FINISH_WAIT = {True: 0.1, False: 0.3}


class Start(NamedTuple):
    """The main search's first message: what to solve, how, and its incumbent so far."""

    problem: object  # SelectionProblem
    options: dict  # BnbOptions fields, rebuilt (and checked) by the subprocess
    incumbent: np.ndarray | None


class Bound(NamedTuple):
    """The sender's proven global bound and its node count so far."""

    bound: float
    nodes: int


class Result(NamedTuple):
    """The subprocess's last word: its status (a ``Status`` name), bound, incumbent, nodes."""

    status: str
    bound: float
    selected: np.ndarray | None
    nodes: int


def available():
    """True where a raced search can run (POSIX: a descriptor is passed to the child)."""
    return os.name == "posix"


def raced_branching(options):
    """The branching of the search to race (``options.race`` resolved), or None."""
    if options.race is None or options.fix_lp_integral or not available():
        return None
    if options.race == "auto":
        return "strong" if options.branching == "row" else "row"
    return options.race


class Peer(WorkerLink):
    """The main search's end: starts the subprocess and stops it again.

    Parameters
    ----------
    problem : SelectionProblem
    options : dict
        The raced search's ``BnbOptions`` fields (branching included).
    incumbent : (k,) int ndarray or None
        The main search's incumbent, handed over at the start.

    The Start message is sent from a thread: the socket takes only a part of a large
    table before the subprocess reads it, which is after its imports (a second or
    more), and the main search must not wait for that. Until the Start is through,
    the newest Incumbent is held back and Bound messages are dropped.
    """

    def __init__(self, problem, options, incumbent):
        self.error_text = ""  # the tail of its standard error, once it has ended
        self.killed = False  # True when `finish` had to kill it
        super().__init__("milpgrasp.solvers.bnb.worker")
        self.held = None  # the newest Incumbent, while the Start is being sent
        self.starting = threading.Thread(
            target=Link.send, args=(self, Start(problem, options, incumbent)), name="bnb-race-start", daemon=True
        )
        self.starting.start()

    def send(self, msg):
        if self.starting.is_alive():
            if isinstance(msg, Incumbent):
                self.held = msg
            return
        if self.held is not None:
            held, self.held = self.held, None
            super().send(held)
        super().send(msg)

    def finish(self, handle, done, timeout):
        """Ask the subprocess to stop, pass its messages (lists) to `handle` until `done()`
        (its result has arrived), the channel closes or `timeout` seconds have passed,
        and reap the process (killed if it has not exited by then)."""
        if self.starting.is_alive():
            # it has not read its problem yet: nothing to wait for; killing it ends the
            # sending thread's write (a broken pipe) before the socket is closed under it
            self.proc.kill()
            self.killed = True
            self.starting.join(timeout=2.0)
        else:
            self.send(Stop())
            deadline = time.perf_counter() + timeout
            while not done() and self.alive and time.perf_counter() < deadline:
                handle(self.poll(0.05))
        self.close()
        # after its result it exits at once; without one it is stuck (a long LP, its
        # imports): it is killed, not waited for
        if self.reap(0.2 if done() else 0.0):
            self.killed = True
        self.error_text = self.stderr_tail(400)


class Race:
    """A search's side of the race: starts the raced search when due, exchanges messages.

    Parameters
    ----------
    search : _Search
        This side's search (its incumbent, bounds and tolerance are read and offered to).
    branching : str or None
        The raced search's branching (:func:`raced_branching`); None searches alone, as
        does the subprocess's own side (its `link` is set by the worker).
    delay : float
        Seconds of `search` before the raced search starts.

    Attributes
    ----------
    bound : float
        The smallest proven bound received (``inf`` before any).
    nodes : int
        The other search's node count, last reported.
    note : str
        What happened, for the result message (empty when alone).
    stop_requested : bool
        The other side asked this search to stop, or vanished.
    """

    def __init__(self, search, branching, delay):
        self.search = search
        self.branching = branching
        self.delay = delay
        self.link = None  # the channel
        self.peer = None  # the subprocess (main side only)
        self.bound = np.inf
        self.nodes = 0
        self.result = None
        self.note = ""
        self.stop_requested = False
        self.last_share = -np.inf
        self.last_poll = -np.inf
        self.backlog = []  # messages read at a check point, taken in at the next sync

    def share(self, selected):
        """Send a new incumbent of this search to the other one."""
        if self.link is not None:
            self.link.send(Incumbent(selected))

    def receive(self, msgs):
        """Take in the other search's messages: incumbents (re-evaluated from the table,
        never trusted), proven bounds, its result, a request to stop."""
        for msg in msgs:
            if isinstance(msg, Incumbent):
                self.search.offer(msg.selected, shared=True)
            elif isinstance(msg, (Bound, Result)):
                self.bound = min(self.bound, float(msg.bound))
                self.nodes = int(msg.nodes)
                if isinstance(msg, Result):
                    self.result = msg
                    if msg.selected is not None:
                        self.search.offer(msg.selected, shared=True)
            elif isinstance(msg, Stop):
                self.stop_requested = True

    def sync(self):
        """Start the raced search when due; exchange messages with it."""
        search = self.search
        if self.branching is not None and search.elapsed() >= self.delay:
            self.start()
        if self.link is None:
            return
        backlog, self.backlog = self.backlog, []
        self.receive(backlog + self.link.poll())
        if not self.link.alive and self.peer is None:
            self.stop_requested = True  # the raced search lost its main search: stop, never orphan
        now = search.elapsed()
        if now - self.last_share >= SHARE_EVERY:
            self.last_share = now
            self.link.send(Bound(search.own_bound(), search.nodes))

    def stop_due(self):
        """True when the other side asked this search to stop (or vanished).

        The raced search looks at its channel every `POLL_EVERY` seconds from its check
        points, so a Stop reaches it inside long root loops and heuristics too; what it
        reads there waits in the backlog for the next :meth:`sync`.
        """
        if self.stop_requested or self.peer is not None or self.link is None:
            return self.stop_requested
        now = time.perf_counter()
        if now - self.last_poll >= POLL_EVERY:
            self.last_poll = now
            msgs = self.link.poll()
            if any(isinstance(msg, Stop) for msg in msgs) or not self.link.alive:
                self.stop_requested = True
            self.backlog.extend(msg for msg in msgs if not isinstance(msg, Stop))
        return self.stop_requested

    def start(self):
        search = self.search
        # the raced search gets the current incumbent; `separate` (a callable of this process)
        # is the direction search's, which never runs there
        options = dataclasses.replace(search.options, branching=self.branching, race=None, verbose=False,
                                      incumbent=None, separate=None)
        self.branching = None  # once
        remaining = search.budget.remaining()
        if remaining is not None:
            if remaining <= 0:
                return
            options = dataclasses.replace(options, time_limit=remaining)
        try:
            self.peer = Peer(search.problem, dataclasses.asdict(options), search.incumbent)
        except (OSError, ValueError) as exc:
            self.note = f"; the raced search could not start ({exc})"
            return
        self.link = self.peer
        self.note = f"; raced a branching={options.branching!r} search from {search.elapsed():.2f} s"

    def finish(self, proven):
        """Stop the raced search and take in its last incumbent and bound.

        After a proof only its node count is missing, so it is not waited for long; after
        a limit or Ctrl-C its final bound may be the better one (it stops at its next
        check point), but it is waited for at most `FINISH_WAIT` seconds.
        """
        if self.peer is None:
            return
        self.peer.finish(self.receive, lambda: self.result is not None, timeout=FINISH_WAIT[bool(proven)])
        self.link = None
        if self.result is not None:
            self.note += f" ({self.nodes} nodes, bound {self.bound:.6g}, {self.result.status.lower()})"
        elif self.peer.killed or self.peer.proc.returncode == 0:
            self.note += f" (stopped after {self.nodes} nodes)"
        else:
            err = self.peer.error_text
            self.note += " (it ended without a report" + (f": {err}" if err else "") + ")"

    def closes(self):
        """True when the other search's bound is within the tolerance of the incumbent;
        the regions this search then drops are recorded as bounded by it."""
        search = self.search
        if search.incumbent is None or not np.isfinite(self.bound):
            return False
        if self.bound - search.inc_value > search.tolerance(self.bound):
            return False
        search.pruned_max = max(search.pruned_max, self.bound)
        return True
