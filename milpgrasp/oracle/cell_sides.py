"""The sides of a compiled cell search (:func:`.fast_cells._kernel_cells`), run side by side on two cores.

The sphere's first cells are dealt to :data:`SIDES` sides (by rank of their bound, so that the cells
near the least ``phi`` go to every side), and each side searches its own: its own cells, ancestors and
pool (:class:`.fast_cells._KernelCells`), its own programme solver (a twin of the caller's) and its own
upper end. A side runs an *epoch* on its own: the compiled loop in chunks and the programmes it hands
back, until about :data:`EPOCH` cheap cells' work is done (its cheap cells, and its cell LPs and
programmes at their price), keeping every direction it evaluates in order. Between epochs the sides
are merged in a fixed order: their directions join the caller's best, and every side's upper end
becomes the least of them all. Nothing a side reads during an epoch is written by another, so a
search is the same whether its sides run one after the other or at once (two cores or more:
:mod:`milpgrasp._threads`), at any load: the solves that choose sets by it give the same answer on any
machine.

Each side's bounds are certified for its own cells, and the sides' cells cover the sphere, so the
least bound of every side's open and pruned cells is a certified lower end, as one search's is.
"""

import time

import numpy as np

from .._threads import each as run  # (the sides of an epoch at once, on two cores)

#: The sides a compiled search deals its first cells to (1: one search, as before sides).
SIDES = 2
#: A side's work between merges, in cheap cells (its cell LPs and programmes counted at their price).
EPOCH = 4096


class Side:
    """One side of a search: its kernel `state`, the caller's programme solver (`lp`, twinned on first
    use by a side that does not own it), and what it found in the current epoch."""

    def __init__(self, sets, state, lp, own_lp, points):
        self.sets, self.state = sets, state
        self._lp = lp if own_lp else None
        self._source, self._points = lp, points
        self.spent = [0.0, 0, 0.0, 0]  # thread CPU s and cells of its compiled loop, of its programmes and count
        self.pruned = np.inf  # the least bound of the cells its programmes closed or pruned
        self.done = False
        self.code = None
        self.found = []  # (directions, phi_poly values) evaluated in the epoch, in order
        self.value = np.inf  # its upper end in the epoch (the merged one, lowered by its own finds)
        self.seen = None  # the kernel's kept values at the last merge
        self.n_cells = 0  # programmes and in-kernel LPs of the epoch
        self.cell_limit = self.cheap_limit = 0  # its share of the effort limits left (set by the caller)
        self.true_tol = None

    @property
    def lp(self):
        if self._lp is None:
            self._lp = twin(self._source, self.sets, self._points)
        return self._lp

    # the interface of the search's bounds that the programmes use (:func:`.cell_steps._close_cell`)
    def observe(self, dirs, poly_values=None):
        values = self.sets.phi_poly(dirs) if poly_values is None else poly_values
        self.found.append((dirs, values))
        if values.size:
            self.value = min(self.value, float(values.min()))
        return values

    def threshold(self):
        return self.value - self.true_tol(self.value)

    def begin(self, bounds):
        """Start an epoch from the merged upper end of `bounds` (the caller's, after the last merge)."""
        self.true_tol = bounds.true_tol
        self.found = []
        self.value = min(float(self.state.fst[0]), bounds.true_best.value)
        self.state.fst[0] = self.value
        self.n_cells = 0

    def merge(self, bounds):
        """Add the epoch's directions to `bounds` (in the order found), then the kernel's kept ones when new."""
        for dirs, values in self.found:
            bounds.observe(dirs, values)
        self.found = []
        state = self.state
        held = int(state.ist[5])
        if held and not (self.seen is not None and np.array_equal(self.seen, state.top_vals[:held])):
            self.seen = state.top_vals[:held].copy()
            bounds.observe(state.top_dirs[:held].copy())

    def programme(self, k, deadline, point_bound):
        """The programme of the ancestor the side's compiled loop handed back (:data:`._cell_kernels.STALLED`):
        its cone programme (or a pyramid's exact closing), with the side's own solver and bounds; `k` the
        kernels' module."""
        from .cell_steps import _LOCAL_SUBSETS, _close_cell, _linear_minimum

        sets = self.sets
        state, lp, dim = self.state, self.lp, sets.dim
        a = int(state.stalled[0])
        f = int(state.anc_face[a])
        axis, sign = f // 2, (-1.0 if f % 2 else 1.0)
        lo, hi = state.anc_lo[a].copy(), state.anc_hi[a].copy()
        # the cell's geometry (:func:`.cell_steps._cell_geometry`, compiled: a hand-back's Python is its cost)
        over, centre, cdirs = np.empty(dim), np.empty(dim), np.empty((state.signs.shape[0], dim))
        k._lp_geometry(axis, sign, lo, hi, state.signs, over, centre, cdirs)
        self.n_cells += 1
        local = lp.local_edges(cdirs, _LOCAL_SUBSETS)
        t0 = time.thread_time()
        if local is not None:
            least = _close_cell(sets, self, local, axis, sign, lo, hi, deadline)
            if least is not None:
                self.pruned = min(self.pruned, least)
                state.anc_state[a] = k.A_CLOSED
            else:
                state.anc_state[a] = k.A_DONE
        else:
            value, y = lp.bound(axis, sign, lo, hi, over, centre, cdirs)
            if value is not None and lp.last_point is not None and not point_bound:
                value = max(value, float(_linear_minimum((cdirs @ lp.last_point)[:, None], cdirs, over, centre)[0]))
            ny = 0.0 if y is None else float(np.sqrt(y @ y))
            if ny > 0.0:
                self.observe((y / ny)[None, :])
            if value is not None:
                state.anc_bound[a] = max(float(state.anc_bound[a]), value)
                if lp.last_point is not None:
                    state.anc_point[a] = state.add_point(lp.last_point)
            state.anc_state[a] = k.A_DONE
        self.spent[2] += time.thread_time() - t0
        self.spent[3] += 1
        spent = self.spent
        if spent[1] >= 1000 and spent[3] >= 4 and not (state.lp_in or state.cone_lp):
            # a programme's time in cheap cells, as measured here (the price of the rule; for cones the
            # compiled loop's time holds their inscribed LPs: an LP that prunes makes buying cheaper)
            state.cost = (spent[2] / spent[3]) / (spent[0] / spent[1])
        state.fst[0] = min(state.fst[0], self.value)


def twin(lp, sets, points):
    """A programme solver of the same kind as `lp` for the same set, its pool `points` (``lp``'s when the
    search began, or None): a side's own, never shared between threads."""
    other = type(lp)(sets)
    if getattr(lp, "fast", False):
        other.use_compiled()
    if points is not None and getattr(other, "points", None) is not None:
        other.points = points.copy()
    return other


def deal(bound, n_sides):
    """The first cells' indices of each side: by rank of `bound`, round robin."""
    order = np.argsort(bound, kind="stable")
    return [order[i::n_sides] for i in range(n_sides)]


#: A side done with its own cells takes half of another's when that one holds at least this many open.
SHARE_MIN = 64


def rebalance(sides):
    """Between epochs: a side done with its cells takes every other open cell (by bound) of the live side
    holding the most, when that one holds at least :data:`SHARE_MIN` (the region left to search is often
    below one first cell, hence one side's: the other would wait)."""
    idle = [side for side in sides if side.done]
    for taker in idle:
        live = [side for side in sides if not side.done]
        if not live:
            return
        giver = max(live, key=lambda side: int(side.state.ist[0]))
        if int(giver.state.ist[0]) < SHARE_MIN:
            return
        _share(giver.state, taker.state)
        taker.done = False


def _share(g, t):
    """Every other open cell of kernel state `g` by bound, with copies of their ancestors (and the
    ancestors' points), to kernel state `t`."""
    n = int(g.ist[0])
    order = np.argsort(g.hkey[:n], kind="stable")
    keys, ids = g.hkey[:n][order], g.hid[:n][order]
    g.hkey[:n - n // 2], g.hid[:n - n // 2] = keys[0::2], ids[0::2]  # (sorted: still a heap)
    g.ist[0] = n - n // 2
    mk, mi = keys[1::2], ids[1::2]
    m = mi.shape[0]
    # the moved cells' ancestors, copied (their points appended to the taker's)
    anc = g.anc[mi]
    has = anc >= 0
    uniq, inverse = np.unique(anc[has], return_inverse=True)
    counts = np.bincount(inverse, minlength=uniq.shape[0])
    while int(t.ist[6]) + uniq.shape[0] + 2 > t.anc_lo.shape[0]:
        t.double(t._ANCESTORS)
    na = int(t.ist[6]) + np.arange(uniq.shape[0])
    t.ist[6] += uniq.shape[0]
    for name in ("anc_lo", "anc_hi", "anc_face", "anc_spent", "anc_bound", "anc_state"):
        getattr(t, name)[na] = getattr(g, name)[uniq]
    t.anc_live[na] = counts
    g.anc_live[uniq] -= counts
    points = g.anc_point[uniq]
    t.anc_point[na] = -1
    for j in np.flatnonzero(points >= 0):
        t.anc_point[na[j]] = t.add_point(g.pts[points[j]])
    new_anc = np.full(m, -1, dtype=np.int64)
    new_anc[has] = na[inverse]
    # their slots: the taker's free ones first
    while int(t.ist[0]) + m + 2 > t.lo.shape[0] or int(t.ist[1]) + m + 1 > t.lo.shape[0]:
        t.double(t._CELLS)
    free_n = int(t.ist[2])
    use = min(free_n, m)
    slots = np.concatenate([t.free[free_n - use:free_n], int(t.ist[1]) + np.arange(m - use)]).astype(np.int64)
    t.ist[2] = free_n - use
    t.ist[1] += m - use
    for name in ("lo", "hi", "face", "age"):
        getattr(t, name)[slots] = getattr(g, name)[mi]
    t.anc[slots] = new_anc
    g.free[int(g.ist[2]):int(g.ist[2]) + m] = mi
    g.ist[2] += m
    nt = int(t.ist[0])
    keys = np.concatenate([t.hkey[:nt], mk])
    ids = np.concatenate([t.hid[:nt], slots])
    order = np.argsort(keys, kind="stable")
    t.hkey[:nt + m], t.hid[:nt + m] = keys[order], ids[order]
    t.ist[0] = nt + m

