"""The pooled cell searches (cones, soft fingers, pyramids) on the compiled cell loop of :mod:`._cell_kernels`.

:func:`_kernel_cells` is the part of :func:`.cells._cells` after its descents when the kernels are
available: the cube faces' cells are split best first on the cheap bounds in compiled code
(microseconds a cell), the upper end lowered by the exact ``phi`` at every cell centre; only the
ancestors (cells narrow enough for a programme) below which the cheap cells already cost as much as
a programme (a kink of ``phi`` the linear bounds follow slowly: the vase's torque about its axis)
come back here for a cell programme (the cones' SOCP, the pyramids' LP, compiled too:
:func:`._cell_kernels.cell_lp_bound`, or the pyramids' exact closing by enumeration), whose bound
and dual point then hold for every cell below them. A cone ancestor first gets the compiled cell LP
of polytopes inscribed in its cones (:data:`CONE_LP`); only a narrow one that LP leaves open comes back
(:data:`BACK_LOSS`). A programme's price in cheap cells is measured as the search goes (for the cell
LPs of the compiled loop, by their arithmetic against a cheap cell's: :func:`_lp_price`, the same on every
run, so that a search, and the sets a solve chooses by it, do not change with the machine's load). When an
effort limit stops the programmes, the compiled loop alone refines the open cells for half the
rest of the limit, then the programmes of the lowest open cells (the anytime lower end). Every
bound is certified, so the least bound over the open and pruned cells is a certified lower end.
The first cells are dealt to the sides of :mod:`.cell_sides`, which search on two cores in epochs
merged in a fixed order (the same search on one core or two).

A search's cells are kept when it returns (the latest :data:`_KEPT` sets'): the same set asked again with
the same tolerances (a look an effort limit cut short, then the final effort's certificate of that set; a
look stopped below the incumbent, then a full one) resumes the search where it stopped. Its open cells,
pruned bounds, ancestors and pool are all certified for the set whatever the caller asks next: a resumed
search's threshold can only fall (the upper end only falls), so a cell pruned before stays pruned.
"""

import itertools
import time

import numpy as np

from .._interrupt import import_deferred
from .._jit import available
from .bounds import _corner_signs
from .cell_lp import _KERNELS, _MAX_PIVOTS
from .cell_steps import _LOCAL_SUBSETS

#: Cells bounded per call of the compiled loop (the deadline is looked at between calls).
_CHUNK = 1024
#: A programme's time in cheap cells to start with (then measured as the search goes).
_COST = 200.0
#: The cheap cells an ancestor may spend before its programme, in programmes' worth, at most (the
#: classic rent-or-buy rule; :meth:`_KernelCells.rent` lowers it where programmes keep winning).
_RENT = 1.0
#: Below a programmed ancestor, the cells this many splits down become ancestors of their own (each
#: child the cheap bounds leave open gets its own rent, then its programme, as the NumPy path gives
#: every such child a programme).
_NEST = 1
#: Points of ``K - x_c`` (the latest programmes' dual points) every cell's cheap bound tries.
_POOL = 8
#: Cheap cells per cell of the `max_cells` budget (the compiled loop's own effort limit).
_CHEAP_PER_CELL = 200
#: Off: the NumPy path of :mod:`.cells` always (the benchmarks' baseline in the same process).
ENABLED = True
#: Cones: a bought ancestor first tries, in the compiled loop, the cell LP of polytopes inscribed in the
#: cones (:func:`._cell_lp_kernels.cone_rim_verts`); only one it does not prune goes back for its cone programme.
CONE_LP = True
#: The rim points of those polytopes at least this far apart (unit tangential directions; any spacing is
#: certified, the points being on the cones: 0.2 halves the LP's time on the vase's k = 8 certificates, at
#: the same number of LPs as 0.005).
RIM_SPACING = 0.2
#: Cones: an ancestor that LP leaves open goes back for its cone programme only when it is this narrow at
#: least (``1 / cos(radius) - 1``); a wider one is split, its LP's bound and dual point kept for its cells.
BACK_LOSS = 0.05
#: The compiled loop's cell LPs (the cones' inscribed polytopes, the pyramids) stop once their certified
#: bound prunes the cell with this relative margin to spare (:func:`._cell_lp_kernels.weighted_lp_bound`),
#: not at their optimum; negative: at their optimum always.
LP_SPARE = 0.0


#: The searches kept for a resume (the latest sets'; see the module docstring). A vase k = 8 certificate's
#: state is about 1.2 MB; in its solve the same set came back up to 15 oracle calls later.
_KEPT = 16
_kept = {}  # key (:func:`_resume_key`) -> (_KernelCells, spent, pruned, directions): oldest first


def _resume_key(sets, lp_in, tol_abs, tol_rel, max_loss, n0):
    """What a kept search must share with a new one to be resumed by it: the set (its contacts' wrench bases
    in any order, friction model, centre and metric) and the search's tolerances and cells."""
    bases = np.ascontiguousarray(sets.bases, dtype=np.float64)
    contacts = tuple(sorted(b.tobytes() for b in bases))
    center = np.asarray(sets.center, dtype=np.float64).tobytes()
    return (sets.metric, repr(sets.friction), bases.shape, contacts, center, bool(lp_in), float(tol_abs),
            float(tol_rel), float(max_loss), int(n0))


def _keep_search(key, record):
    _kept.pop(key, None)
    _kept[key] = record
    while len(_kept) > _KEPT:
        del _kept[next(iter(_kept))]


def _copy(a):
    return None if a is None else a.copy()


def forget():
    """Drop the kept searches (the benchmarks' fresh start; tests)."""
    _kept.clear()


def _kernels():
    return import_deferred(_KERNELS)


#: Seconds the first search of a process takes to load the compiled loop from the cache (about 1 s):
#: a search with less time than this left takes the NumPy path until one with more has loaded it.
_LOAD_SECONDS = 2.0
_loaded = [False]


_loader = []


def kernels_ready(deadline=None):
    """Whether the compiled cell loop can be called now (else the NumPy path of :mod:`.cells`):
    its kernels compiled, and loaded in this process or time enough before `deadline` to load them
    (else a thread loads them, once, and the NumPy path serves meanwhile)."""
    if not (ENABLED and available(_KERNELS)):
        return False
    if _loaded[0] or deadline is None or deadline - time.perf_counter() >= _LOAD_SECONDS:
        return True
    if not _loader:
        import threading

        _loader.append(threading.Thread(target=_load_quietly, name="milpgrasp-cell-kernels", daemon=True))
        _loader[0].start()
    return False


def _load_quietly():
    try:
        warm()
    except Exception:  # (the NumPy path goes on serving; a search with time enough loads them itself)
        pass


def _writable(a):
    """A C-ordered float64 copy of `a`, writable: numba compiles a read-only array (a problem's centre)
    as a type of its own, a specialisation the background warm has not cached (a compile in the caller)."""
    return np.array(a, dtype=np.float64, order="C")


class _KernelCells:
    """The open cells of a compiled search and their ancestors (arrays grown as needed), and its pool."""

    def __init__(self, sets, cap=4096, count=1, lp_cols=None):
        k = _kernels()
        self.k = k
        dim = sets.dim
        self.dim = dim
        self.cone = bool(sets.cone)
        if self.cone:
            self.axs, self.tb = _writable(sets.axis), _writable(sets.tb)
            self.verts = np.zeros((1, 1, dim))
        else:
            self.axs, self.tb = np.zeros((1, dim)), np.zeros((1, dim, 1))
            self.verts = _writable(sets.verts)
        self.center = _writable(sets.center)
        self.qinf = sets.metric == "qinf"
        self.signs = np.ascontiguousarray(_corner_signs(dim - 1))
        self.lo = np.empty((cap, dim - 1))
        self.hi = np.empty((cap, dim - 1))
        self.face = np.empty(cap, dtype=np.int64)
        self.anc = np.full(cap, -1, dtype=np.int64)
        self.age = np.zeros(cap, dtype=np.int64)
        self.hkey = np.empty(cap)
        self.hid = np.empty(cap, dtype=np.int64)
        self.free = np.empty(cap, dtype=np.int64)
        acap = 1024
        self.anc_lo = np.empty((acap, dim - 1))
        self.anc_hi = np.empty((acap, dim - 1))
        self.anc_face = np.empty(acap, dtype=np.int64)
        self.anc_spent = np.zeros(acap, dtype=np.int64)
        self.anc_bound = np.empty(acap)
        self.anc_state = np.zeros(acap, dtype=np.int64)
        self.anc_point = np.full(acap, -1, dtype=np.int64)
        self.anc_live = np.zeros(acap, dtype=np.int64)
        self.ist = np.zeros(11, dtype=np.int64)
        # polytopes with `lp_cols` (the groups' columns of the cell LP): ancestors bound in the compiled loop
        self.lp_in = lp_cols is not None
        self.lp_cols = np.ascontiguousarray(lp_cols) if self.lp_in else np.zeros((1, 2, dim))
        self.fst = np.array([np.inf, np.inf, 0.0])  # (upper end, least pruned bound, the cell LPs' work)
        self.top_vals = np.full(max(1, count), np.inf)
        self.top_dirs = np.zeros((max(1, count), dim))
        self.stalled = np.empty(1, dtype=np.int64)
        self.pts = np.zeros((64, dim))
        self.cost = _COST
        self.cone_lp = self.cone and CONE_LP

    def converged(self, tol_abs, tol_rel):
        """Whether no open cell can lower the upper end by more than the tolerance (its least key,
        a lower bound of its cell's, at least the threshold): the search is complete."""
        n = int(self.ist[0])
        if not n:
            return True
        upper = float(self.fst[0])
        return float(self.hkey[0]) >= upper - max(tol_abs * max(1.0, abs(upper)), tol_rel * abs(upper))

    def recount(self, count):
        """Keep the lowest `count` directions from now on (a resumed search asked for another count)."""
        count = max(1, int(count))
        if count == self.top_vals.shape[0]:
            return
        held = min(int(self.ist[self.k.I_KEPT]), count)
        vals, dirs = np.full(count, np.inf), np.zeros((count, self.dim))
        vals[:held], dirs[:held] = self.top_vals[:held], self.top_dirs[:held]
        self.top_vals, self.top_dirs = vals, dirs
        self.ist[self.k.I_KEPT] = held

    @property
    def n_pts(self):
        """Points held in :attr:`pts`."""
        return int(self.ist[self.k.I_NPTS])

    _CELLS = ("lo", "hi", "face", "anc", "age", "hkey", "hid", "free")
    _ANCESTORS = ("anc_lo", "anc_hi", "anc_face", "anc_spent", "anc_bound", "anc_state", "anc_point", "anc_live")

    def grow(self, cells=None):
        """Double the capacity of what the compiled loop found full (its :data:`FULL`): the cells, the
        ancestors, the points (each on its own, so that the points a long search accumulates do not double
        the cells' arrays too); `cells` True: the cells (:meth:`add_cell`, :meth:`seed`)."""
        ist = self.ist
        if cells is None:
            cap = self.lo.shape[0]
            cells = ist[0] + 2 > cap or (ist[2] == 0 and ist[1] + 1 > cap)
            ancestors = ist[6] + 2 > self.anc_lo.shape[0]
            points = ist[self.k.I_NPTS] + 1 > self.pts.shape[0]
            if not (cells or ancestors or points):
                cells = ancestors = points = True
        else:
            ancestors = points = False
        if points:
            self.pts = np.vstack([self.pts, np.zeros_like(self.pts)])
        for names, full in ((self._CELLS, cells), (self._ANCESTORS, ancestors)):
            if full:
                self.double(names)

    def double(self, names):
        """Double the capacity of the arrays `names` (:attr:`_CELLS` or :attr:`_ANCESTORS`)."""
        for name in names:
            old = getattr(self, name)
            new = np.empty((2 * old.shape[0],) + old.shape[1:], dtype=old.dtype)
            new[:old.shape[0]] = old
            setattr(self, name, new)

    def add_point(self, point):
        """Store a point of ``K - x_c``; its index."""
        n = self.n_pts
        if n == self.pts.shape[0]:
            self.pts = np.vstack([self.pts, np.zeros_like(self.pts)])
        self.pts[n] = point
        self.ist[self.k.I_NPTS] = n + 1
        return n

    def add_cell(self, face, lo, hi, bound):
        """A new cell with no ancestor, on the heap with `bound`."""
        ist = self.ist
        if ist[1] == self.lo.shape[0] or ist[0] + 1 >= self.hkey.shape[0]:
            self.grow(cells=True)
        cid = int(ist[1])
        ist[1] += 1
        self.lo[cid], self.hi[cid], self.face[cid] = lo, hi, face
        self.anc[cid] = -1
        self.age[cid] = 0
        self.k.heap_push(self.hkey, self.hid, self.ist, float(bound), cid)

    def seed(self, face, lo, hi, bound):
        """The first cells (`face` (n,), boxes `lo`, `hi` (n, dim - 1), no ancestor) on the empty heap
        with `bound` (n,), at once: sorted by bound, the keys are a binary heap already."""
        n = face.shape[0]
        while self.lo.shape[0] < n + 2:
            self.grow(cells=True)
        order = np.argsort(bound, kind="stable")
        self.lo[:n], self.hi[:n], self.face[:n] = lo, hi, face
        self.anc[:n] = -1
        self.age[:n] = 0
        self.hkey[:n], self.hid[:n] = bound[order], order
        self.ist[0] = self.ist[1] = n

    def bounds_of(self, axis, sign, lo, hi):
        """(bounds, phi at the centres, unit centres) of cells of one face (no parent)."""
        lo_p, hi_p = self._pool()
        return self.k.cell_bounds(self.cone, self.axs, self.tb, self.verts, self.center, self.qinf, self.signs,
                                  self.pts, lo_p, hi_p, np.full(lo.shape[0], -1, dtype=np.int64), int(axis),
                                  float(sign), np.ascontiguousarray(lo), np.ascontiguousarray(hi))

    def _pool(self):
        return max(0, self.n_pts - _POOL), self.n_pts

    def search(self, *, tol_abs, tol_rel, max_evals, allow_stall, max_loss, stop_below, want):
        lo_p, hi_p = self._pool()
        return int(self.k.search(
            self.cone, self.axs, self.tb, self.verts, self.center, self.qinf, self.signs, self.pts, lo_p, hi_p,
            self.lo, self.hi, self.face, self.anc, self.age, self.hkey, self.hid, self.free,
            self.anc_lo, self.anc_hi, self.anc_face, self.anc_spent, self.anc_bound, self.anc_state, self.anc_point,
            self.anc_live, self.ist, self.fst, self.top_vals, self.top_dirs, self.stalled,
            float(tol_abs), float(tol_rel), int(max_evals), float(max_loss), bool(allow_stall),
            float(self.rent() * self.cost), int(_NEST),
            float(stop_below), int(want), self.lp_cols, self.lp_in, int(_MAX_PIVOTS), int(_POOL),
            int(_LOCAL_SUBSETS), self.cone_lp, float(RIM_SPACING), 1.0 / (1.0 + BACK_LOSS), float(LP_SPARE),
            int(min(self.cost, _CHUNK))))

    def pop(self):
        """``(bound, id)`` of the lowest open cell, its ancestor's bound counted (its slot still held:
        :meth:`release` it), or None when its ancestor was closed (the cell is gone). The heap must
        not be empty."""
        key, cid = self.k._heap_pop(self.hkey, self.hid, self.ist)
        a = int(self.anc[cid])
        if a >= 0:
            if self.anc_state[a] == self.k.A_CLOSED:
                self.release(cid)
                return None
            key = max(float(key), float(self.anc_bound[a]))
        return float(key), int(cid)

    def release(self, cid):
        """Free the slot of cell `cid` (off the heap)."""
        self.free[self.ist[2]] = cid
        self.ist[2] += 1

    def rent(self):
        """The fraction of a programme's worth of cheap cells an ancestor may spend first: at most
        :data:`_RENT`, less as the ancestors bought outnumber those the cheap bounds pruned alone
        (Laplace's estimate of the chance that renting wins, floored at a tenth of it)."""
        won, bought = int(self.ist[7]), int(self.ist[8])
        return _RENT * max((won + 1.0) / (won + bought + 2.0), 0.1)

    def open_lower(self):
        """The least bound of the open cells (their ancestors' programmes counted; closed ones left out)."""
        n = int(self.ist[0])
        if not n:
            return np.inf
        ids = self.hid[:n]
        keys = self.hkey[:n].copy()
        a = self.anc[ids]
        has = a >= 0
        keys[has] = np.maximum(keys[has], self.anc_bound[a[has]])
        keep = ~has | (self.anc_state[np.where(has, a, 0)] != self.k.A_CLOSED)
        return float(keys[keep].min()) if keep.any() else np.inf


#: Floors of a point over a cell (``c dim`` multiply-adds each, ``c`` corners) in a cheap cell's bound besides
#: one per contact: its pooled point, its parent's, the pool's and the corner ascent's, as many as an
#: average cell reaches before one of them prunes it (:func:`._cell_kernels._bound`).
_CELL_FLOORS = 8
#: How many times cheaper an LP's multiply-add is than a cheap cell's: the LP's dense rows vectorise, a cell's
#: corner loops are short and branch (its floors stop where one prunes). Calibrated once, as the median ratio
#: of the price by arithmetic to the price a least-squares fit of the loop's measured CPU seconds gave on the
#: same searches (1.6-4, median 3.2, on cones and pyramids at k = 4-8, bundled and held-out meshes).
_LP_SPEEDUP = 3.0


def _lp_price(state):
    """A compiled cell LP's price in cheap cells: the multiply-adds of the LPs solved so far (``fst[2]``,
    :func:`._cell_lp_kernels.lp_work`) per LP over a cheap cell's (its geometry, the contacts' supporting
    points and :data:`_CELL_FLOORS` floors besides one per contact), over :data:`_LP_SPEEDUP`; the current
    price before any LP.
    Arithmetic, not seconds: a price fitted on measured times moved with the load and the search with it, so
    that two runs of one solve chose different sets (vase, k = 8: 91 and 101 rounds)."""
    lps = int(state.ist[state.k.I_LPS])
    if not lps:
        return state.cost
    nc, dim = state.signs.shape[0], state.dim
    contacts = state.axs.shape[0] * dim * (state.tb.shape[2] + 1) if state.cone else state.verts.size
    n_contacts = state.axs.shape[0] if state.cone else state.verts.shape[0]
    cell = nc * dim * (3.0 + n_contacts + _CELL_FLOORS) + contacts
    return float(state.fst[2]) / lps / cell / _LP_SPEEDUP


def _kernel_cells(sets, bounds, lp, *, deadline, final, max_cells, n_cells, max_loss, tol_abs, tol_rel, stopped,
                  stop_below, want, n0):
    """The pooled cell search on the compiled loop (see the module docstring), its cells dealt to the
    sides of :mod:`.cell_sides`.

    `tol_abs`, `tol_rel`: the compiled loop prunes at ``upper - max(tol_abs max(1, |upper|),
    tol_rel |upper|)`` (the caller's tolerance); `n0` cells a side per face to start with.
    Returns ``(lower, n_cells, message)`` as :func:`.cells._cells` does (`n_cells` counts the cell
    programmes and descents; `message` None, :data:`.cell_steps.STOPPED` or the effort limit).
    """
    from . import cell_sides
    from .cell_steps import STOPPED

    k = _kernels()
    dim = sets.dim
    count = bounds.true_best.count
    # pyramids: the cell LPs in the compiled loop too (the closings by enumeration come back here)
    lp_cols = lp.cols if getattr(lp, "fast", False) else None
    resume_key = _resume_key(sets, lp_cols is not None, tol_abs, tol_rel, max_loss, n0)
    # a search of this set kept from an earlier call: resumed (taken out while it runs: a search an
    # exception stopped half-way is not kept)
    kept = _kept.pop(resume_key, None)
    point_bound = getattr(lp, "point_bound", False)
    if kept is not None:
        sides, pruned, found = kept
        for side in sides:
            side.state.recount(count)
        if found is not None:
            bounds.observe(found)
    else:
        pruned = np.inf
        # the dual points of the programmes already solved (the descents'): every side's first pool
        points = getattr(lp, "points", None)
        points = None if points is None else np.array(points, dtype=np.float64)
        states = [_KernelCells(sets, count=count, lp_cols=lp_cols) for _ in range(max(1, cell_sides.SIDES))]
        for state in states:
            for p in points if points is not None else ():
                state.add_point(p)
        edges = np.linspace(-1.0, 1.0, n0 + 1)
        boxes = np.array(list(itertools.product(range(n0), repeat=dim - 1)))
        lo, hi = edges[boxes], edges[boxes + 1]
        first = [states[0].bounds_of(axis, sign, lo, hi) for axis in range(dim) for sign in (1.0, -1.0)]
        bounds.observe(np.concatenate([c[np.argsort(p)[:count]] for _, p, c in first]))  # each face's lowest
        faces = np.repeat(np.arange(2 * dim), lo.shape[0])
        los, his = np.tile(lo, (2 * dim, 1)), np.tile(hi, (2 * dim, 1))
        first_bounds = np.concatenate([f[0] for f in first])
        for state, idx in zip(states, cell_sides.deal(first_bounds, len(states))):
            state.seed(faces[idx], los[idx], his[idx], first_bounds[idx])
        sides = [cell_sides.Side(sets, state, lp, i == 0, points) for i, state in enumerate(states)]

    def sync():  # every side's upper end the least of all (after a merge)
        upper = min([bounds.true_best.value] + [float(side.state.fst[0]) for side in sides])
        for side in sides:
            side.state.fst[0] = upper

    asked = dict(kernel_stop=stop_below, want=0)  # (what every side's compiled loop is asked, epoch by epoch)

    def epoch(side):
        # a side's epoch (cell_sides): the compiled loop in chunks and the programmes it hands back
        state, work = side.state, 0.0
        side.code = None
        while True:
            before, lps = int(state.ist[k.I_EVALS]), int(state.ist[k.I_LPS])
            t0 = time.thread_time()
            code = state.search(tol_abs=tol_abs, tol_rel=tol_rel, allow_stall=True, max_loss=max_loss,
                                max_evals=int(min(_CHUNK, max(2.0, cell_sides.EPOCH - work))),
                                stop_below=asked["kernel_stop"], want=asked["want"])
            side.spent[0] += time.thread_time() - t0
            side.spent[1] += int(state.ist[k.I_EVALS]) - before
            lps = int(state.ist[k.I_LPS]) - lps
            side.n_cells += lps
            if lps and (state.lp_in or state.cone_lp):
                state.cost = _lp_price(state)
            work += int(state.ist[k.I_EVALS]) - before + lps * state.cost
            if code == k.STALLED:
                side.programme(k, deadline, point_bound)
                work += state.cost
            elif code == k.FULL:
                state.grow()
            elif code != k.CHUNK:
                side.code = code
                side.done = code in (k.DONE, k.OUTSIDE)
                return
            if (work >= cell_sides.EPOCH or side.n_cells >= side.cell_limit
                    or int(state.ist[k.I_EVALS]) >= side.cheap_limit
                    or (deadline is not None and time.perf_counter() > deadline)):
                return  # (past an effort limit: the caller says which)

    sync()
    message = None
    cheap_budget = _CHEAP_PER_CELL * max_cells + sum(int(side.state.ist[k.I_EVALS]) for side in sides)
    while True:
        if bounds.true_best.value <= 0.0:
            break  # the centre is not inside: the projection answers (the caller's "outside")
        if stopped():
            message = STOPPED
            break
        now = time.perf_counter()
        if (deadline is not None and now > deadline) or n_cells >= max_cells \
                or sum(int(side.state.ist[k.I_EVALS]) for side in sides) >= cheap_budget:
            if not all(side.state.converged(tol_abs, tol_rel) for side in sides):  # (a resumed one may be complete)
                message = ("time limit" if deadline is not None and now > deadline
                           else f"cell limit ({max_cells})")
            break
        live = [side for side in sides if not side.done]
        if not live:
            break
        asked["want"] = max(0, min(want, count) - bounds.true_best.values.size)
        # each live side's share of what is left of the effort limits (programmes, cheap cells)
        cells_left = -(-(max_cells - n_cells) // len(live))
        cheap_left = -(-(cheap_budget - sum(int(side.state.ist[k.I_EVALS]) for side in sides)) // len(live))
        for side in live:
            side.begin(bounds)
            side.cell_limit, side.cheap_limit = cells_left, int(side.state.ist[k.I_EVALS]) + cheap_left
        cell_sides.run(live, epoch)
        for side in live:  # (in a fixed order: the same search at once or one after the other)
            n_cells += side.n_cells
            side.merge(bounds)
        sync()
        cell_sides.rebalance(sides)
        if any(side.code == k.STOPPED for side in live) and not stopped():
            asked["kernel_stop"] = -np.inf  # (rounding between the kernel's phi and NumPy's): no early stop here
    if message == STOPPED:
        _keep_search(resume_key, (sides, pruned, _copy(bounds.true_best.dirs)))
        return -np.inf, n_cells, STOPPED
    if message is not None and any(side.state.ist[0] for side in sides):
        pruned = _finish(sides, sets, bounds, lp, final, pruned, sync, tol_abs=tol_abs, tol_rel=tol_rel,
                         max_loss=max_loss)
    _loaded[0] = True
    _keep_search(resume_key, (sides, pruned, _copy(bounds.true_best.dirs)))
    for side in sides:
        pruned = min(pruned, side.pruned, float(side.state.fst[1]))
    lower = min([bounds.true_best.value, pruned] + [side.state.open_lower() for side in sides])
    return lower, n_cells, message


def _finish(sides, sets, bounds, lp, final, pruned, sync, **search):
    """A search an effort limit stopped: for half the rest of it the compiled loop alone raises the open
    cells' bounds (side by side, in turn), then the programmes of the lowest open cells (wide cells, or
    kinks, whose cheap bounds say little), as the NumPy path's finish does. Returns `pruned` lowered."""
    from .cell_steps import _programme_open_cell

    k = _kernels()
    now = time.perf_counter()
    until = now + 0.01 if final is None else max(final, now + 0.005)
    cheap_until = now + 0.5 * (until - now)
    open_sides = [side for side in sides if side.state.ist[0]]
    while open_sides and time.perf_counter() < cheap_until:
        for side in list(open_sides):
            code = side.state.search(max_evals=_CHUNK, allow_stall=False, stop_below=-np.inf, want=0, **search)
            side.merge(bounds)
            sync()
            if code == k.FULL:
                side.state.grow()
            elif code != k.CHUNK or not side.state.ist[0]:
                open_sides.remove(side)
    while time.perf_counter() < until:
        open_sides = [side for side in sides if side.state.ist[0]]
        if not open_sides:
            break
        state = min(open_sides, key=lambda side: float(side.state.hkey[0])).state
        popped = state.pop()
        if popped is None:
            continue
        key, cid = popped
        f = int(state.face[cid])
        axis, sign = f // 2, (-1.0 if f % 2 else 1.0)
        lo, hi = state.lo[cid].copy(), state.hi[cid].copy()
        state.release(cid)
        if key >= bounds.threshold():
            pruned = min(pruned, key)
            break  # the lowest open cell is high enough: every open cell is
        closed, kept = _programme_open_cell(lp, bounds, axis, sign, lo, hi, key)
        pruned = min(pruned, closed)
        for bound, lo_c, hi_c in kept:
            state.add_cell(f, lo_c, hi_c, bound)
    return pruned


def warm():
    """Compile the cell loop (cones and polytopes, both metrics: the specialisations the oracle uses,
    the pyramids' cell LP of the descents among them)."""
    _run_tiny(("coulomb", "pyramid"), ("qinf", "q1"))
    _loaded[0] = True


def load(cone, metric="qinf"):
    """Load the compiled cell loop of one kind of set (`cone`: cones, else polytopes) into this
    process now, when its kernels are compiled (True) or not (False: the NumPy path serves).

    A caller that limits its first search (a heuristic's first look, in CPU seconds) loads the loop
    first, so that the load (most of a second) is not the search's, and the search's short limit
    does not send it to the NumPy path (:func:`kernels_ready`).
    """
    if not (ENABLED and available(_KERNELS)):
        return False
    key = (bool(cone), metric)
    if key not in _kinds:
        _run_tiny(("coulomb" if cone else "pyramid",), (metric,))
        _kinds.add(key)
    _loaded[0] = True  # (as after any compiled search: kernels_ready no longer waits for a load)
    return True


_kinds = set()  # the (cone, metric) kinds :func:`load` ran


def _run_tiny(frictions, metrics):
    """A tiny search of each friction model and metric (compiles, or loads from the cache, what it calls)."""
    from ..friction import friction_model
    from .sets import _make_sets

    rng = np.random.default_rng(0)
    bases = rng.normal(size=(3, 6, 3))
    for friction in frictions:
        for metric in metrics:
            model = friction_model(friction, mu=0.5)
            sets = _make_sets(bases, model, np.zeros(6), metric)
            lp_cols = None
            if friction == "pyramid":
                from .cell_lp import _CellLP
                from .cell_steps import _cell_geometry, _corner_directions

                lp = _CellLP(sets)
                lp.use_compiled()
                lp_cols = lp.cols
                over, centre, corners = _cell_geometry(0, 1.0, -np.ones(5), np.ones(5), 6)
                lp.bound(0, 1.0, -np.ones(5), np.ones(5), over, centre, _corner_directions(0, 1.0, corners, 6))
            state = _KernelCells(sets, cap=64, lp_cols=lp_cols)
            lo, hi = -np.ones((1, 5)), np.ones((1, 5))
            b, _, _ = state.bounds_of(0, 1.0, lo, hi)
            state.add_cell(0, lo[0], hi[0], b[0])
            state.search(tol_abs=1e-9, tol_rel=1e-3, max_evals=4, allow_stall=True, max_loss=0.5, stop_below=-np.inf,
                         want=0)
            if state.ist[0]:
                state.pop()
