"""The 2-swaps of the true-metric loop at small ``k``: two contacts exchanged at once (``"qinf"``).

The swap polish (:mod:`.polish`) stops at a set no single exchange improves. At small ``k``
such a local optimum is often far from the best set: with friction on the bundled airplane
and vase at ``k = 4`` the loop's sets shared one contact or none with the optima the exact
method proves, and held 78-93% of their true value, whatever SATURATE level they started
from. The neighbourhood ``S - {o1, o2} + {i1, i2}`` has ``C(k, 2) x C(n - k, 2)`` sets (27,360
at ``k = 4``, ``n = 100``); :func:`best_pair_swap` finds its best on a table, each set's margin
``min_j v_j - H[j, o1] - H[j, o2] + H[j, i1] + H[j, i2]`` abandoned at the first row below the
bar (compiled: :func:`._polish_kernel.best_pair_swap`, about a millisecond on the loop's tables,
which reads the table by candidate: the loop keeps its transpose as the table grows,
:meth:`PairKicks.table_columns`; NumPy: a screen on the weakest rows, then every row for the
survivors).

The loop (:class:`PairKicks`, a heuristic solve with friction, ``k <= PAIR_MAX_K``) uses it twice:

- each SATURATE start's first polish alternates the swap polish with the best 2-swap while
  one raises the table margin (:meth:`PairKicks.pair_polish`): on the start's table, which
  knows few of the true metric's weak directions, the 2-swaps reach the region of good sets
  that the 1-swaps miss (airplane, every friction model, k = 4: the proven optimum);
- after the starts (``k <= KICK_MAX_K``), kicks (:meth:`PairKicks.pair_kicks`): the incumbent, then its best 2-swap
  whose table value is above the level a set needs to be looked at (the incumbent's
  certified value plus the near tie): the table over-estimates every set, so no other 2-swap
  could beat the incumbent. Each kick is polished (with the 2-swaps) and looked at as a start
  is, until none qualifies, a kick repeats, or the kicks have spent :data:`_KICK_CPU` CPU
  seconds. The answer is the best certified set, as ever (the final effort, ``_Loop.settle``).
"""

import math
import time

import numpy as np

from .polish import _kernel, _readonly

__all__ = ["KICK_MAX_K", "PAIR_MAX_K", "best_pair_swap", "pair_polish"]

#: The 2-swaps are searched at this ``k`` and below (the neighbourhood grows as ``k^2 n^2 / 4``;
#: the target of the default solve with friction is ``k <= 8``).
PAIR_MAX_K = 8
#: ... and the kicks after the starts at this ``k`` and below: at k = 8 they spent their whole
#: effort on brain and shark for nothing (about 1 CPU s a solve; the starts' 2-swaps stay).
KICK_MAX_K = 6
# rows every pair is checked on (from a small copy) before the survivors are finished on all rows
_HEAD = 32
# 2-swaps taken by one pair_polish at most (each followed by the swap polish)
_MAX_PAIRS = 50
# CPU seconds the kicks may take (as wall seconds at the solve's share of a core: _Loop.cpu_seconds)
_KICK_CPU = 1.0
# the NumPy screen's rows, and the largest block of entering pairs it evaluates at once
_SCREEN_ROWS = 48
_BLOCK = 4096


def _values(support, offset, sel):
    return -offset + support[:, sel].sum(axis=1)


def _best_pair_numpy(support, v, outs, ins, bar):
    """:func:`._polish_kernel.best_pair_swap` in NumPy: ``(margin, (o1, o2, i1, i2))`` of the best
    2-swap above `bar` (ties: the first pair in the kernel's order), or ``(-inf, None)``."""
    n_rows = support.shape[0]
    first, second = np.triu_indices(ins.size, 1)
    best, choice = -math.inf, None
    for a in range(outs.size):
        for b in range(a + 1, outs.size):
            base = v - support[:, outs[a]] - support[:, outs[b]]
            level = max(bar, best)
            rows = np.argpartition(base, _SCREEN_ROWS)[:_SCREEN_ROWS] if n_rows > 2 * _SCREEN_ROWS else None
            for s in range(0, first.size, _BLOCK):
                c, d = first[s:s + _BLOCK], second[s:s + _BLOCK]
                if rows is not None:  # the minimum over a subset of rows bounds the margin from above
                    sub = support[rows]
                    upper = ((base[rows, None] + sub[:, ins[c]]) + sub[:, ins[d]]).min(axis=0)
                    keep = np.flatnonzero(upper > level)
                    c, d = c[keep], d[keep]
                if not c.size:
                    continue
                margins = ((base[:, None] + support[:, ins[c]]) + support[:, ins[d]]).min(axis=0)
                at = int(np.argmax(margins))
                if margins[at] > level:
                    best, level = float(margins[at]), float(margins[at])
                    choice = (int(outs[a]), int(outs[b]), int(ins[c[at]]), int(ins[d[at]]))
    return best, choice


def _transposed(support):
    """The table by candidate, ``(n_candidates, n_rows)`` C-contiguous (the compiled 2-swap's input)."""
    return np.ascontiguousarray(np.asarray(support, dtype=np.float64).T)


def best_pair_swap(problem, selected, *, bar=None, compiled=False, columns=None):
    """The best 2-swap of `selected` on `problem`'s table (``"qinf"``, no conflicts).

    Parameters
    ----------
    problem : SelectionProblem
    selected : (k,) int array_like
        The set; ``k >= 2``.
    bar : float, optional
        Only a set of margin strictly above it counts (default: the set's own margin).
    compiled : bool, default False
        With the compiled kernel (:func:`._polish_kernel.best_pair_swap`; same choice).
    columns : (n_candidates, m) float, optional
        With `compiled`: the table by candidate, ``columns[i, j] == support[j, i]`` for every
        row ``j`` of the table (``m >= n_directions``; e.g. the loop's buffer, grown with its
        table: :meth:`PairKicks.table_columns`). Default: the table transposed here.

    Returns
    -------
    margin : float
        The best 2-swap's table margin, ``-inf`` when none is above `bar`.
    swap : tuple of 4 int or None
        ``(o1, o2, i1, i2)``: the two candidates that leave and the two that enter.
    """
    sel = problem.check_selection(selected)
    if problem.metric != "qinf":
        raise ValueError(f"`problem` must have metric 'qinf' for the 2-swaps, got {problem.metric!r}")
    support = problem.support
    v = _values(support, problem.offset, sel)
    bar = float(v.min()) if bar is None else float(bar)
    in_set = np.zeros(problem.n_candidates, dtype=bool)
    in_set[sel] = True
    ins = np.flatnonzero(~in_set)
    if sel.size < 2 or ins.size < 2:
        return -math.inf, None
    if not compiled:
        return _best_pair_numpy(support, v, sel, ins, bar)
    columns = _transposed(support) if columns is None else columns
    if columns.shape[0] != problem.n_candidates or columns.shape[1] < support.shape[0]:
        raise ValueError(f"`columns` must have shape ({problem.n_candidates}, m >= {support.shape[0]}), "
                         f"got {columns.shape}")
    out = np.empty(4, dtype=np.int64)
    margin = float(_kernel().best_pair_swap(_readonly(columns), _readonly(v), sel.astype(np.int64),
                                            ins.astype(np.int64), bar, _HEAD, out))
    return (margin, tuple(int(x) for x in out)) if out[0] >= 0 else (-math.inf, None)


def pair_polish(problem, selected, *, floor=-math.inf, compiled=False, scale=None, max_pairs=_MAX_PAIRS, stop=None,
                columns=None):
    """The swap polish, then the best 2-swap whose table value is above both the set's and
    `floor`, then the swap polish again, until no 2-swap qualifies (``"qinf"``, no conflicts).

    Parameters
    ----------
    problem : SelectionProblem
    selected : (k,) int array_like
    floor : float, default -inf
        A 2-swap is taken only when its table margin is above this too.
    compiled : bool, default False
        The compiled kernels (:func:`.polish.polish_indices`, :func:`best_pair_swap`).
    scale : float, optional
        As for :func:`.polish.polish_indices` (also the step a 2-swap must gain: ``1e-9 * scale``).
    max_pairs : int, default :data:`_MAX_PAIRS`
        2-swaps taken at most.
    stop : callable, optional
        Called before each 2-swap is searched for; True ends the polish with the set so far.
    columns : (n_candidates, m) float, optional
        As for :func:`best_pair_swap` (default: the table transposed once here, when `compiled`).

    Returns
    -------
    selected : (k,) int ndarray
        Sorted.
    pairs : int
        2-swaps taken.
    """
    from .polish import polish_indices

    sel = polish_indices(problem, selected, compiled=compiled, scale=scale)[0]
    step = 1e-9 * (max(1.0, float(np.abs(problem.support).max())) if scale is None else scale)
    pairs = 0
    for _ in range(max_pairs):
        if stop is not None and stop():
            break
        if compiled and columns is None:
            columns = _transposed(problem.support)
        _, swap = best_pair_swap(problem, sel, bar=max(problem.margin(sel) + step, floor), compiled=compiled,
                                 columns=columns)
        if swap is None:
            break
        sel = polish_indices(problem, _swapped(sel, swap), compiled=compiled, scale=scale)[0]
        pairs += 1
    return sel, pairs


def _swapped(selected, swap):
    """`selected` with ``swap = (o1, o2, i1, i2)`` made, sorted."""
    return np.sort(np.concatenate([np.setdiff1d(selected, swap[:2]), np.asarray(swap[2:], dtype=np.intp)]))


class PairKicks:
    """The 2-swaps of the true-metric loop (:class:`milpgrasp.solvers.lazy._Loop`: a mixin that uses
    its ``current``, ``best``, ``expired``, ``beat_level`` and ``cpu_seconds``)."""

    pairs = False  # the 2-swaps are searched (a heuristic solve with friction: solve_true_metric sets it)
    kicking = False  # the heuristic polishes with pair_polish (from the first kick on)
    kicks_given = frozenset()  # the sets given as kicks (the incumbent's among them)
    kick_deadline = None  # the wall clock (perf_counter) at which the kicks stop
    pair_swaps = 0  # 2-swaps taken by pair_polish
    _columns = None  # (buffer, rows filled): the table by candidate, grown with it (table_columns)

    def pairs_apply(self, selected):
        """Whether the 2-swaps are searched around `selected`: :attr:`pairs`, ``k <= PAIR_MAX_K``,
        a ``"qinf"`` table without conflicts."""
        table = self.current
        return self.pairs and 2 <= len(selected) <= PAIR_MAX_K and table.metric == "qinf" and not table.has_conflicts

    def kicks_over(self):
        """Whether the kicks' effort (:data:`_KICK_CPU`) is spent: the heuristic ends the kick's rounds."""
        return self.kick_deadline is not None and time.perf_counter() > self.kick_deadline

    def table_columns(self):
        """The current table by candidate (``(n_candidates, m)``, ``m`` at least its rows): a buffer
        kept across the loop's rounds, into which only the rows appended since the last call are
        copied (the table only grows; a table that is not a growth of the one seen is copied anew)."""
        support = self.current.support
        n_rows, n_cand = support.shape
        buffer, filled = self._columns if self._columns is not None else (np.empty((n_cand, 0)), 0)
        if (buffer.shape[0] != n_cand or filled > n_rows
                or (filled and not np.array_equal(buffer[:, filled - 1], support[filled - 1]))):
            buffer, filled = np.empty((n_cand, 0)), 0
        if buffer.shape[1] < n_rows:  # (room for the rows of many more rounds)
            grown = np.empty((n_cand, max(2 * n_rows, 1024)))
            grown[:, :filled] = buffer[:, :filled]
            buffer = grown
        if n_rows > filled:
            buffer[:, filled:n_rows] = support[filled:].T
        self._columns = (buffer, n_rows)
        return buffer

    def pair_polish(self, selected, compiled, scale):
        """:func:`pair_polish` on the current table, its 2-swaps above :meth:`beat_level` too
        (once there is an incumbent)."""
        floor = -math.inf if self.best is None else self.beat_level()
        sel, pairs = pair_polish(self.current, selected, floor=floor, compiled=compiled, scale=scale,
                                 columns=self.table_columns() if compiled else None)
        self.pair_swaps += pairs
        return sel

    def pair_kicks(self, compiled):
        """Sets for the heuristic to polish after its starts: the incumbent, then 2-swaps of it that could beat it.

        From the first on, the heuristic polishes with :meth:`pair_polish` (:attr:`kicking`).
        Each later kick is the best 2-swap of the incumbent on the current table whose table
        value is above :meth:`beat_level` (the incumbent's certified value, plus the near-tie
        margin with friction): the table over-estimates every set, so no other 2-swap could
        beat the incumbent. The heuristic polishes and looks at it as at a start (its rows are
        added, or it becomes the incumbent), and the next kick is asked of the grown table and
        the incumbent then. The kicks end when no 2-swap of the incumbent is above the level
        (the incumbent is then a 2-swap local optimum of the true metric, to the near tie),
        when the best one was already given (its value is known: the final effort decides),
        after :data:`_KICK_CPU` CPU seconds (:meth:`kicks_over`), or at the loop's limit.
        `compiled`: a function saying whether to use the compiled kernel now.
        """
        if self.best is None or not self.pairs_apply(self.best[0]) or len(self.best[0]) > KICK_MAX_K:
            return
        self.kicking = True
        self.kick_deadline = time.perf_counter() + self.cpu_seconds(_KICK_CPU)
        given = self.kicks_given = {tuple(int(i) for i in self.best[0])}
        yield self.best[0]
        while self.best is not None and not self.expired() and not self.kicks_over():
            selected = self.best[0]
            fast = compiled()
            _, swap = best_pair_swap(self.current, selected, bar=self.beat_level(), compiled=fast,
                                     columns=self.table_columns() if fast else None)
            if swap is None:
                return
            kick = _swapped(selected, swap)
            key = tuple(int(i) for i in kick)
            if key in given:
                return
            given.add(key)
            yield kick
