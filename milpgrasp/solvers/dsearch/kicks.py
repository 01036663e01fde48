"""Kicks: better incumbents for the direction search, found beside it (``"qinf"``).

The search proves levels just above its incumbent, so the incumbent's value sets how much
of the tree survives; a low one is paid for at every node until the search itself finds
better sets. SATURATE + swap polish leaves mid-k incumbents 4-12% below the optimum on
the suite (vase k = 11: 1.158 against 1.3135; the search alone was still at 1.2604-1.2974
after 60 s). Two cheap local searches on the table close most of it:

- the 2-swap polish (:func:`.._pair_swap.pair_polish`: the swap polish alternated with
  the best exchange of two contacts at once, compiled) of the incumbent and of SATURATE's
  starting sets (one per bisection level): 10-30 ms a set at k = 11, n = 100;
- then an iterated local search: the kicker's current set with :data:`KICK_SIZE` random
  members exchanged for random others, 2-swap polished, taken as the current set when it
  is at least as good (a walk on plateaus too). Measured on the suite at k = 7 and 11
  (``python -m benchmarks dsearch_kicks``): the best value known on 9 of 10 instances
  within 0.6 CPU s, vase k = 11's 1.3135 within 0.4 CPU s
  (brain k = 11 stays at 1.2200 against 1.2415).

The driver gives the kicks a share of its time (:data:`KICK_HEAD` seconds, then
:data:`KICK_SHARE` of the time elapsed; one kick between two search slices), so a quick
solve pays at most that share, and stops them after :data:`KICK_STALL` kicks in a row that
found nothing better. A set the kicks find is offered like one the search finds; the search
goes on at the level above it.
"""

import math
import threading
import time

import numpy as np

__all__ = ["Kicker", "KICK_HEAD", "KICK_SHARE", "KICK_SIZE", "KICK_STALL", "kicks_apply"]

#: Share of the solve's elapsed time the kicks may take (between the search's slices) ...
KICK_SHARE = 0.05
#: ... beyond these first seconds (the first kicks polish the starts: about 0.1-0.3 s at k = 11).
KICK_HEAD = 0.1
#: Members a kick exchanges at random (3 found vase k = 11's best set in 0.1 s, 2 in 3.5 s).
KICK_SIZE = 3
#: Kicks in a row without a better set, after which the kicks stop (on the suite at k = 7 and 11,
#: at most 26 random kicks came between two better sets, on brain k = 7; a kick costs 8-30 ms).
KICK_STALL = 30
#: SATURATE's starting sets 2-swap polished before the random kicks (after the incumbent).
N_STARTS = 10

_POLISH = "milpgrasp.solvers._polish_kernel"
_polish_lock = threading.Lock()
_polish_thread = None
_polish_ready = threading.Event()


def _load_polish():
    """Load the 2-swap polish's compiled kernels (every specialisation a kick calls), in a thread."""
    try:
        from ...problem import SelectionProblem
        from .._pair_swap import pair_polish

        pair_polish(SelectionProblem.from_table(np.array([[1.0, 0.0, 0.5], [0.0, 1.0, 0.5]]), 2), [0, 2],
                    compiled=True)
    except Exception:  # noqa: BLE001  (no kicks in this process: the search goes on without them)
        return
    _polish_ready.set()


def polish_ready():
    """Whether the kicks' compiled kernels are loaded in this process; never waits.

    Once they are cached (:func:`milpgrasp._jit.available`), the first call starts their load
    in a daemon thread, as the search's own kernels load (:mod:`.loader`): loading them in
    the main thread took seconds on a loaded machine, and a Ctrl-C must not land inside it.
    """
    global _polish_thread
    if _polish_ready.is_set():
        return True
    from ..._jit import available

    with _polish_lock:
        if _polish_thread is None and available(_POLISH):
            _polish_thread = threading.Thread(target=_load_polish, name="dsearch-kicks", daemon=True)
            _polish_thread.start()
    return _polish_ready.is_set()


def kicks_apply(problem, options):
    """Whether the driver kicks: option `kicks` (None: when the search seeds itself, no
    `incumbent`), a ``"qinf"`` table of ``k >= 2`` with a candidate to spare, no conflicts,
    no separator (a set's table value is its value)."""
    wanted = options.incumbent is None if options.kicks is None else options.kicks
    return (bool(wanted) and problem.metric == "qinf" and options.separate is None and not problem.has_conflicts
            and 2 <= problem.k < problem.n_candidates - 1)


class Kicker:
    """The kicks of one solve on `problem`'s table, on a clock of their own.

    Parameters
    ----------
    problem : SelectionProblem
        ``"qinf"``, without conflicts.
    seed : int, default 0
        Of the random kicks (``np.random.default_rng``).

    Attributes
    ----------
    kicks : int
        Kicks made (the 2-swap polishes of the starts included).
    found : int
        Kicks that returned a better set.
    seconds : float
        Wall seconds spent in kicks.
    """

    def __init__(self, problem, *, seed=0):
        self.problem = problem
        self.rng = np.random.default_rng(seed)
        self.current = None  # the set the random kicks start from, and its margin
        self.value = -math.inf
        self.starts = None  # the sets still to be 2-swap polished (filled at the first kick)
        self.kicks = 0
        self.found = 0
        self.stall = 0
        self.seconds = 0.0
        self.scale = max(1.0, float(np.abs(problem.support).max()))

    @property
    def done(self):
        """Whether the kicks have stopped (:data:`KICK_STALL` kicks in a row found nothing)."""
        return self.stall >= KICK_STALL

    def due(self, elapsed):
        """Whether a kick is due after `elapsed` seconds of the solve (:data:`KICK_SHARE`,
        :data:`KICK_HEAD`)."""
        return not self.done and self.seconds <= KICK_HEAD + KICK_SHARE * elapsed

    def kick(self, incumbent, value, stop=None):
        """One kick from the better of the kicker's current set and the solve's `incumbent`
        (margin `value`): a better set than `value`, or None.

        The first kicks 2-swap polish the incumbent and SATURATE's starting sets, the later
        ones a random exchange of :data:`KICK_SIZE` members of the current set. None also
        while the compiled kernels are not loaded (:func:`polish_ready`; the NumPy 2-swaps
        cost 100x more).
        `stop` ends a 2-swap polish early (the solve's clock).
        """
        from .._pair_swap import pair_polish

        if not polish_ready():
            return None
        t0 = time.perf_counter()
        try:
            if self.current is None or value > self.value:
                self.current, self.value = np.sort(np.asarray(incumbent, dtype=np.int64)), float(value)
            if self.starts is None:
                from ..saturate import saturate_starts

                self.starts = [self.current] + saturate_starts(self.problem, N_STARTS, stop=stop)[1]
            if self.starts:
                sel = self.starts.pop(0)
            else:
                sel = self._random_kick()
            polished = pair_polish(self.problem, sel, compiled=True, scale=self.scale, stop=stop)[0]
            margin = self.problem.margin(polished)
            self.kicks += 1
            if margin >= self.value:  # the walk goes on from an equal set too
                self.current, self.value = polished, margin
            if margin > value:
                self.found += 1
                self.stall = 0
                return polished
            self.stall += 1
            return None
        finally:
            self.seconds += time.perf_counter() - t0

    def _random_kick(self):
        """The current set with :data:`KICK_SIZE` random members exchanged for random non-members."""
        sel = self.current
        size = min(KICK_SIZE, sel.size - 1, self.problem.n_candidates - sel.size)
        out = self.rng.choice(sel, size, replace=False)
        rest = np.setdiff1d(np.arange(self.problem.n_candidates), sel)
        return np.sort(np.concatenate([np.setdiff1d(sel, out), self.rng.choice(rest, size, replace=False)]))

    def note(self):
        """What the kicks did, for the result's message."""
        return f"; {self.kicks} kicks ({self.found} better sets, {self.seconds:.2f} s)"
