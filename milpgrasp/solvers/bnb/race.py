"""The second search of a bnb solve, in a subprocess: a raced rule or a share of the tree.

No single branching rule wins on the paper-like suite: ordering MAYBE by a tight row
(``branching="row"``) proves some instances ten times sooner than reliability branching
and others six times later (``docs/benchmarks.md``, section "bnb_options"). HiGHS MILP
uses both cores of a two-core machine; ``bnb`` uses the second one in one of two ways, by k
(option ``split_k``):

- **race** (k below ``split_k``): a solve still running after ``race_delay`` starts a second
  search of the whole tree with the other rule; the first proof ends both.
- **split** (k at least ``split_k``): at k = 15-23 the raced search's bound equals the main
  search's, so it only duplicates the tree. Instead, once the solve has run ``race_delay``
  and has two open nodes, the main search hands the subprocess every other open node (in
  bound order) with its global fixings, root duals and LP rows; the subprocess searches
  those nodes with the same rule, and either side that runs dry asks the other for half of
  its open nodes (:class:`Hungry`, answered by :class:`Nodes`).

The two searches talk over a private socket pair, one message type per kind:

- :class:`Start`: the problem, the second search's options, the current incumbent, and
  in a split its seed (the first nodes);
- :class:`Incumbent`: a new incumbent (the receiver re-evaluates it from its table);
- :class:`Bound`: the sender's proven bound, about four times a second;
- :class:`Nodes`: a batch of open nodes handed over (split);
- :class:`Hungry`: the sender has no open node left (split);
- :class:`Result`: the subprocess's last word;
- :class:`Stop`: the main search is done, the subprocess reports and exits.

Bounds. In a race both bounds are proofs for the same table, so their minimum is one too;
the first proof ends both, and the smaller of the two bounds is reported. In a split each
side's :class:`Bound` covers only its own regions -- its open nodes, the node it is
processing, what it discarded within the tolerance, and every batch it has sent that the
other side has not yet acknowledged -- so the proof is the *maximum* of the two. A batch is
acknowledged by the ``acked`` field of the receiver's next :class:`Bound` (the highest batch
number it has taken into its queue); the socket keeps messages in order, so a receiver never
needs the sender's acknowledgement: every :class:`Bound` it read before a batch covers that
batch. Only the main search ends a split (its own queue empty, nothing in flight, and the
subprocess's last bound within the tolerance of the incumbent); the subprocess waits for
more nodes or a :class:`Stop`.

A lost subprocess (killed, crashed: the channel closes without a :class:`Result`) leaves
the main search alone: every node it ever sent goes back into its queue with its bound and
is searched again (the descendants the subprocess had are subsets of those nodes); so
does one that ended by itself with its part still open (its own time limit, one second
after the main search's). After a :class:`Result` that closes its part, only the batches
it never acknowledged come back. The main side's copies of what it sent forget the nodes the
incumbent prunes (:meth:`Race.compact`), and a batch holds at most ``BATCH_BYTES`` of states,
so that it always fits in the socket's buffer (two batches crossing never block both senders).

The subprocess is a fresh interpreter (:mod:`.worker`), never a fork: a forked HiGHS
thread pool can deadlock, and spawning through :mod:`multiprocessing` would re-import the
caller's main module. POSIX only (it passes a descriptor to the child).
"""

import dataclasses
import os
import threading
import time
from typing import NamedTuple

from .._link import Incumbent, Link, Stop, WorkerLink

import numpy as np

__all__ = ["available", "raced_branching", "Link", "Peer", "Race", "Start", "Incumbent", "Bound", "Nodes", "Hungry",
           "Result", "Stop"]

SHARE_EVERY = 0.25  # seconds between bound messages
POLL_EVERY = 0.05  # seconds between the raced search's looks for a Stop at its check points
# seconds the main search waits for the raced search's result: after its proof only the
# node count is missing; after a limit or Ctrl-C, the result must come within the second
# the caller allows for stopping (the last Bound received is a proof anyway)
FINISH_WAIT = {True: 0.1, False: 0.3}
IDLE_WAIT = 0.02  # seconds a split search with no open node waits for a message at a time
# a split side asks for nodes (at most every REBALANCE_EVERY seconds) when the other side's
# reported bound is above its own best open bound by more than REBALANCE_MARGIN of the gap:
# both sides then work on the best nodes of the whole tree, which is what lowers the bound
REBALANCE_EVERY = 0.5
REBALANCE_MARGIN = 0.02
# bytes of node states in one batch, at most: a batch then always fits in the socket's buffer
# (about 200 kB), so that two batches crossing each other never block both senders
BATCH_BYTES = 48_000
COMPACT_EVERY = 32  # batches sent between two compactions of the main side's copies (`Race.compact`)


class Start(NamedTuple):
    """The main search's first message: what to solve, how, and its incumbent so far."""

    problem: object  # SelectionProblem
    options: dict  # BnbOptions fields, rebuilt (and checked) by the subprocess
    incumbent: np.ndarray | None
    #: a split's seed (None: a race): ``nodes`` (a :class:`Nodes`, batch 0), ``gstate`` (the
    #: global fixings), ``root_duals`` (list of (g, lam_b)) and ``rows`` (family row ids)
    seed: dict | None = None


class Bound(NamedTuple):
    """The sender's proven bound and its node count so far.

    In a race the bound covers the whole tree; in a split only the sender's regions,
    batches it sent and has not seen acknowledged included. `acked` is the highest
    :class:`Nodes` batch number of the other side that the sender has taken in (-1: none).
    """

    bound: float
    nodes: int
    acked: int = -1


class Nodes(NamedTuple):
    """A batch of open nodes handed to the other search of a split (one row per node)."""

    seq: int  # the batch number (the sender's, from 0)
    bounds: np.ndarray  # (m,) float: each node's proven bound
    states: np.ndarray  # (m, n_candidates) int8: FREE, GOOD or BAD
    depths: np.ndarray  # (m,) int


class Hungry(NamedTuple):
    """The sender of a split has no open node left: the receiver hands it half of its own."""


class Result(NamedTuple):
    """The subprocess's last word: its status (a ``Status`` name), bound, incumbent, nodes."""

    status: str
    bound: float
    selected: np.ndarray | None
    nodes: int
    acked: int = -1  # as in Bound (a split)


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
    seed : dict or None
        A split's seed (:attr:`Start.seed`); None races.

    The Start message is sent from a thread: the socket takes only a part of a large
    table before the subprocess reads it, which is after its imports (a second or
    more), and the main search must not wait for that. Until the Start is through,
    the newest Incumbent is held back and Bound messages are dropped.
    """

    def __init__(self, problem, options, incumbent, seed=None):
        self.error_text = ""  # the tail of its standard error, once it has ended
        self.killed = False  # True when `finish` had to kill it
        super().__init__("milpgrasp.solvers.bnb.worker")
        self.held = None  # the newest Incumbent, while the Start is being sent
        self.starting = threading.Thread(
            target=Link.send, args=(self, Start(problem, options, incumbent, seed)), name="bnb-race-start", daemon=True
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
    """A search's side of the second search: starts it when due, exchanges messages.

    Parameters
    ----------
    search : _Search
        This side's search (its incumbent, bounds, queue and tolerance are read and offered to).
    branching : str or None
        The second search's branching (:func:`raced_branching`, or this search's own rule in
        a split); None searches alone, as does the subprocess's own side (its `link` is set
        by the worker, and :meth:`adopt` makes it a split's).
    delay : float
        Seconds of `search` before the second search starts.
    split : bool, default False
        Start a split (a share of this search's tree) instead of a race.

    Attributes
    ----------
    bound : float
        A race: the smallest proven bound received (``inf`` before any).
    peer_bound : float
        A split: the other side's last reported bound over its regions (``-inf`` before any).
    nodes : int
        The other search's node count, last reported.
    note : str
        What happened, for the result message (empty when alone).
    stop_requested : bool
        The other side asked this search to stop, or vanished.
    splitting : bool
        Nodes are exchanged with a live other side.
    """

    def __init__(self, search, branching, delay, split=False):
        self.search = search
        self.branching = branching
        self.delay = delay
        self.split = split  # a split (main side: once started; the subprocess: once adopted)
        self.starts = branching is not None  # this side starts the second search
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
        # -- a split
        self.splitting = False
        self.peer_bound = -np.inf
        self.out_seq = -1  # the last batch number sent
        self.outbox = {}  # batch number -> Nodes, until the other side acknowledges it
        self.outbox_max = -np.inf  # the largest bound in the outbox
        self.sent = []  # main side: every batch sent (searched again if the subprocess is lost)
        self.acked = -1  # the highest batch number of the other side taken in
        self.ack_due = False  # a batch was taken in: acknowledge it at once
        self.hungry_sent = False  # this side asked for nodes and has not had any since
        self.peer_hungry = False  # the other side asked for nodes
        self.given = 0  # nodes handed over
        self.taken = 0  # nodes received
        self.lost = False  # the subprocess vanished mid-split (its nodes were taken back)
        self.last_ask = -np.inf  # when this side last asked for nodes to rebalance
        self.asked = 0  # requests for nodes to rebalance

    @property
    def is_main(self):
        """The main search's side: it starts (or has started) the second search."""
        return self.starts or self.peer is not None

    def share(self, selected):
        """Send a new incumbent of this search to the other one."""
        if self.link is not None:
            self.link.send(Incumbent(selected))

    def receive(self, msgs):
        """Take in the other search's messages: incumbents (re-evaluated from the table,
        never trusted), proven bounds, nodes handed over, requests for nodes, its result, a
        request to stop."""
        for msg in msgs:
            if isinstance(msg, Incumbent):
                self.search.offer(msg.selected, shared=True)
            elif isinstance(msg, (Bound, Result)):
                self.nodes = int(msg.nodes)
                if self.split:
                    self.peer_bound = float(msg.bound)
                    self.acknowledged(int(msg.acked))
                else:
                    self.bound = min(self.bound, float(msg.bound))
                if isinstance(msg, Result):
                    self.result = msg
                    if msg.selected is not None:
                        self.search.offer(msg.selected, shared=True)
            elif isinstance(msg, Nodes):
                self.take(msg)
            elif isinstance(msg, Hungry):
                self.peer_hungry = True
            elif isinstance(msg, Stop):
                self.stop_requested = True

    # -- a split's nodes ----------------------------------------------------------------
    def acknowledged(self, acked):
        """Drop the batches up to `acked` from the outbox: the other side's bound covers them."""
        if not self.outbox or acked < min(self.outbox):
            return
        for seq in [s for s in self.outbox if s <= acked]:
            del self.outbox[seq]
        self.outbox_max = max((float(b.bounds.max()) for b in self.outbox.values()), default=-np.inf)

    def take(self, batch):
        """Push a batch of the other side's nodes into this search's queue (acknowledged in
        the next Bound, sent at once)."""
        from .node import Node

        for bound, state, depth in zip(batch.bounds, batch.states, batch.depths):
            self.search.push(Node(float(bound), state.copy(), int(depth)))
        self.acked = max(self.acked, int(batch.seq))
        self.taken += int(batch.bounds.size)
        self.hungry_sent = False
        self.ack_due = True

    def give(self):
        """Take every other open node (in bound order, the best kept) out of the queue, or the
        only one; returns them as the next :class:`Nodes` batch, recorded in the outbox (None
        when the queue is empty). A batch holds at most `BATCH_BYTES` of states: every other
        node among the best ones."""
        heap = self.search.heap
        if not heap:
            return None
        heap.sort()  # (-bound, seq, node): a sorted list is a heap
        if len(heap) == 1:
            out, heap[:] = heap[:], []
        else:
            most = max(1, BATCH_BYTES // (self.search.n + 16))
            out = heap[1 : 2 * most : 2]
            heap[:] = heap[0 : 2 * most : 2] + heap[2 * most :]  # still sorted: still a heap
        nodes = [entry[2] for entry in out]
        self.out_seq += 1
        batch = Nodes(self.out_seq, np.array([nd.bound for nd in nodes], dtype=np.float64),
                      np.stack([nd.state for nd in nodes]).astype(np.int8, copy=False),
                      np.array([nd.depth for nd in nodes], dtype=np.int64))
        self.outbox[batch.seq] = batch
        self.outbox_max = max(self.outbox_max, float(batch.bounds.max()))
        if self.is_main:
            self.sent.append(batch)
            if len(self.sent) % COMPACT_EVERY == 0:
                self.compact()
        self.given += len(nodes)
        return batch

    def compact(self):
        """Forget the sent nodes the incumbent now prunes (their bounds recorded as pruned
        ones): searched again after a loss, they would be dropped at once. What stays is
        at most `BATCH_BYTES` a batch sent."""
        search = self.search
        kept = []
        for batch in self.sent:
            alive = ~search.prunable_many(batch.bounds)
            if alive.all():
                kept.append(batch)
            elif alive.any():
                kept.append(Nodes(batch.seq, batch.bounds[alive], batch.states[alive], batch.depths[alive]))
        self.sent = kept

    def take_back(self, batches):
        """Push `batches` (sent before) into this search's own queue again."""
        from .node import Node

        for batch in batches:
            for bound, state, depth in zip(batch.bounds, batch.states, batch.depths):
                self.search.push(Node(float(bound), state.copy(), int(depth)))

    def lose(self):
        """The subprocess is gone mid-split: its regions come back to this search.

        Without its Result, or with one whose bound is not within the tolerance of the
        incumbent, every batch ever sent is searched again (the subprocess's open nodes all
        lie in them); after a Result that closes its part, only the batches it never
        acknowledged (its reported bound covers the rest).
        """
        search = self.search
        proven = (self.result is not None and search.incumbent is not None
                  and self.peer_bound - search.inc_value <= search.tolerance(self.peer_bound))
        if not proven:
            # no Result, or one with open regions (its own limit, say): what it had is searched here
            self.take_back(self.sent)
            self.peer_bound = -np.inf
            self.lost = True
            self.note += (f"; the split's second search ended after {self.nodes} nodes with its part open: the "
                          f"{self.given} nodes sent are searched again here")
        else:
            self.take_back(self.outbox.values())
        self.outbox.clear()
        self.outbox_max = -np.inf
        self.sent = []
        self.splitting = False

    def adopt(self, seed):
        """The subprocess's side: start from a split's seed (the main search's fixings,
        root duals, LP rows and first nodes) instead of a root of its own."""
        search = self.search
        self.split = self.splitting = True
        search.gstate = np.asarray(seed["gstate"], dtype=np.int8).copy()
        search.root_duals = [(np.asarray(g, dtype=np.float64), float(lb)) for g, lb in seed["root_duals"]]
        rows = np.asarray(seed["rows"], dtype=np.int64)
        rows = rows[(rows >= 0) & (rows < search.rows.family.n_total)]
        if rows.size:
            search.rows.add(np.unique(rows))
        search.current_bound = None
        self.take(seed["nodes"])

    def idle(self):
        """A split search with no open node: ask for nodes and wait for messages; False when
        the search is over (main side: nothing in flight and the other side's bound within the
        tolerance of the incumbent; either side: the other side is gone).

        Every region of this side is then in ``pruned_max`` or the outbox, so the stop that
        :meth:`_Search.checkpoint` may raise here reports a proof.
        """
        if not self.splitting or self.link is None:
            return False
        search = self.search
        search.current_bound = None  # no node in process (the last one popped was pruned)
        if self.is_main and not self.outbox and search.incumbent is not None:
            if self.peer_bound - search.inc_value <= search.tolerance(self.peer_bound):
                search.pruned_max = max(search.pruned_max, self.peer_bound)
                return False
        if not self.hungry_sent and not self.starting():
            self.hungry_sent = True
            self.link.send(Hungry())
            self.send_bound()
        backlog, self.backlog = self.backlog, []
        self.receive(backlog + self.link.poll(IDLE_WAIT))
        search.checkpoint()
        if not self.link.alive:
            if not self.is_main:
                return False
            self.lose()
        return True

    def send_bound(self):
        self.last_share = self.search.elapsed()
        self.ack_due = False
        self.link.send(Bound(self.search.own_bound(outbox=False), self.search.nodes, self.acked))

    # -- the exchange -------------------------------------------------------------------
    def sync(self):
        """Start the second search when due; exchange messages with it."""
        search = self.search
        if self.branching is not None and search.elapsed() >= self.delay and (not self.split or len(search.heap) >= 2):
            self.start()
        if self.link is None:
            return
        backlog, self.backlog = self.backlog, []
        self.receive(backlog + self.link.poll())
        if not self.link.alive:
            if not self.is_main:
                self.stop_requested = True  # the second search lost its main search: stop, never orphan
            elif self.splitting:
                self.lose()
                return
        if self.splitting and self.peer_hungry and search.heap and self.link.alive and not self.starting():
            self.peer_hungry = False
            batch = self.give()
            if batch is not None:
                self.link.send(batch)
        if self.splitting and not self.hungry_sent and self.link.alive and not self.starting():
            self.rebalance()
        if self.ack_due or search.elapsed() - self.last_share >= SHARE_EVERY:
            self.send_bound()

    def rebalance(self):
        """Ask for nodes when the other side holds the better ones (see `REBALANCE_MARGIN`)."""
        search = self.search
        now = search.elapsed()
        if now - self.last_ask < REBALANCE_EVERY or search.incumbent is None:
            return
        top = -search.heap[0][0] if search.heap else -np.inf
        if search.current_bound is not None:
            top = max(top, search.current_bound)
        if self.peer_bound - top > REBALANCE_MARGIN * (self.peer_bound - search.inc_value):
            self.last_ask = now
            self.hungry_sent = True
            self.asked += 1
            self.link.send(Hungry())

    def starting(self):
        """True while the Start message is still being sent (nothing else gets through)."""
        return self.peer is not None and self.peer.starting.is_alive()

    def stop_due(self):
        """True when the other side asked this search to stop (or vanished).

        The second search looks at its channel every `POLL_EVERY` seconds from its check
        points, so a Stop reaches it inside long root loops and heuristics too; what it
        reads there waits in the backlog for the next :meth:`sync`.
        """
        if self.stop_requested or self.is_main or self.link is None:
            return self.stop_requested
        now = time.perf_counter()
        if now - self.last_poll >= POLL_EVERY:
            self.last_poll = now
            msgs = self.link.poll()
            if any(isinstance(msg, Stop) for msg in msgs) or not self.link.alive:
                self.stop_requested = True
            self.backlog.extend(msg for msg in msgs if not isinstance(msg, Stop))
        return self.stop_requested

    def seed(self):
        """A split's seed: the first batch (every other open node) and what the subprocess
        needs to search it as this search would (global fixings, root duals, LP rows)."""
        search = self.search
        return dict(nodes=self.give(), gstate=search.gstate.copy(), root_duals=list(search.root_duals),
                    rows=np.asarray(search.rows.row_ids, dtype=np.int64).copy())

    def start(self):
        search = self.search
        # the second search gets the current incumbent; `separate` (a callable of this process)
        # is the direction search's, which never runs there
        options = dataclasses.replace(search.options, branching=self.branching, race=None, verbose=False,
                                      incumbent=None, separate=None)
        self.branching = None  # once
        remaining = search.budget.remaining()
        if remaining is not None:
            if remaining <= 0:
                return
            options = dataclasses.replace(options, time_limit=remaining)
        if self.split:
            # the main search decides when the split ends (its own limits): the subprocess's
            # limit is a second later, for a main search stuck in a long step
            options = dataclasses.replace(options, node_limit=None,
                                          time_limit=None if remaining is None else remaining + 1.0)
        seed = self.seed() if self.split else None
        try:
            self.peer = Peer(search.problem, dataclasses.asdict(options), search.incumbent, seed)
        except (OSError, ValueError) as exc:
            self.note = f"; the second search could not start ({exc})"
            if seed is not None:
                self.take_back([seed["nodes"]])
                self.outbox.clear()
                self.outbox_max = -np.inf
                self.given = 0
            return
        self.link = self.peer
        if self.split:
            self.splitting = True
            self.note = f"; split the tree with a second search from {search.elapsed():.2f} s"
        else:
            self.note = f"; raced a branching={options.branching!r} search from {search.elapsed():.2f} s"

    def finish(self, proven):
        """Stop the second search and take in its last incumbent and bound.

        After a proof only its node count is missing, so it is not waited for long; after
        a limit or Ctrl-C its final bound may be the better one (it stops at its next
        check point), but it is waited for at most `FINISH_WAIT` seconds. In a split, its
        last bound received (or its Result's) keeps covering its regions, and the batches
        it never acknowledged stay in this side's outbox.
        """
        if self.peer is None:
            return
        self.peer.finish(self.receive, lambda: self.result is not None, timeout=FINISH_WAIT[bool(proven)])
        self.link = None
        split = (f" ({self.given} nodes handed over, {self.taken} received, {self.asked} rebalancing requests)"
                 if self.split else "")
        if self.result is not None:
            bound = self.result.bound if self.split else self.bound
            self.note += f"{split} ({self.nodes} nodes, bound {bound:.6g}, {self.result.status.lower()})"
        elif self.lost:
            pass
        elif self.peer.killed or self.peer.proc.returncode == 0:
            self.note += f"{split} (stopped after {self.nodes} nodes)"
        else:
            err = self.peer.error_text
            self.note += split + " (it ended without a report" + (f": {err}" if err else "") + ")"

    def closes(self):
        """A race: True when the other search's bound is within the tolerance of the
        incumbent; the regions this search then drops are recorded as bounded by it.
        (A split ends in :meth:`idle`.)"""
        search = self.search
        if self.split or search.incumbent is None or not np.isfinite(self.bound):
            return False
        if self.bound - search.inc_value > search.tolerance(self.bound):
            return False
        search.pruned_max = max(search.pruned_max, self.bound)
        return True
