"""The pooled cell searches (cones, soft fingers, pyramids) on the compiled cell loop of :mod:`._cell_kernels`.

:func:`_kernel_cells` is the part of :func:`.cells._cells` after its descents when the kernels are
available: the cube faces' cells are split best first on the cheap bounds in compiled code
(microseconds a cell), the upper end lowered by the exact ``phi`` at every cell centre; only the
cells whose cheap bound stopped improving under splitting (a kink of ``phi`` the linear bounds
follow slowly, the vase's torque about its axis) come back here for a cell programme (the cones'
SOCP, the pyramids' LP, or the pyramids' exact closing by enumeration), whose bound and dual point
go back with them into the compiled heap. When an effort limit stops the programmes, the compiled
loop alone refines the open cells for the rest of the limit (the anytime lower end). Every bound
is certified, so the least bound over the open and pruned cells is a certified lower end.
"""

import itertools
import time

import numpy as np

from .._interrupt import import_deferred
from .._jit import available
from .bounds import _corner_signs

_KERNELS = "milpgrasp.oracle._cell_kernels"
#: Cells bounded per call of the compiled loop (the deadline is looked at between calls).
_CHUNK = 4096
#: Stalled cells handed back per call.
_STALLED = 32
#: A cell stalls when a full round of ``dim - 1`` splits left its gap to the threshold above this
#: fraction of the gap a round before (a smooth minimum's bounds close it about 4x a round, a
#: kink's 2x).
_STALL = 0.4
#: Below a programme's cell, a child stalls when its cheap bound closed less than 10% of the gap.
_STALL_CHILD = 0.9
#: A cell that first becomes narrow enough for a programme gets one when its centre's ``phi`` is
#: at least this many times as far above the threshold as its cheap bound is below (a kink there).
_ENTRY = 3.0
#: A programme that closed at least this fraction of its cell's gap to the threshold pays: the
#: cell's descendants get programmes whenever their cheap bounds fall behind (_STALL_CHILD).
_PAYS = 0.5
#: Points of ``K - x_c`` (the latest programmes' dual points) every cell's cheap bound tries.
_POOL = 8
#: Cheap cells per cell of the `max_cells` budget (the compiled loop's own effort limit).
_CHEAP_PER_CELL = 200


def _kernels():
    return import_deferred(_KERNELS)


def kernels_ready():
    """Whether the compiled cell loop can be called now (else the NumPy path of :mod:`.cells`)."""
    return available(_KERNELS)


class _KernelCells:
    """The open cells of a compiled search (arrays grown as needed) and its pool of points."""

    def __init__(self, sets, cap=4096, count=1):
        k = _kernels()
        self.k = k
        self.sets = sets
        dim = sets.dim
        self.dim = dim
        self.cone = bool(sets.cone)
        if self.cone:
            self.axs, self.tb = np.ascontiguousarray(sets.axis), np.ascontiguousarray(sets.tb)
            self.verts = np.zeros((1, 1, dim))
        else:
            self.axs, self.tb = np.zeros((1, dim)), np.zeros((1, dim, 1))
            self.verts = np.ascontiguousarray(sets.verts)
        self.center = np.ascontiguousarray(sets.center, dtype=np.float64)
        self.qinf = sets.metric == "qinf"
        self.signs = np.ascontiguousarray(_corner_signs(dim - 1))
        self.lo = np.empty((cap, dim - 1))
        self.hi = np.empty((cap, dim - 1))
        self.face = np.empty(cap, dtype=np.int64)
        self.ref = np.empty(cap)
        self.age = np.zeros(cap, dtype=np.int64)
        self.pidx = np.full(cap, -1, dtype=np.int64)
        self.flag = np.zeros(cap, dtype=np.int8)
        self.hkey = np.empty(cap)
        self.hid = np.empty(cap, dtype=np.int64)
        self.free = np.empty(cap, dtype=np.int64)
        self.ist = np.zeros(6, dtype=np.int64)
        self.fst = np.array([np.inf, np.inf])
        self.top_vals = np.full(max(1, count), np.inf)
        self.top_dirs = np.zeros((max(1, count), dim))
        self.stalled = np.empty(_STALLED, dtype=np.int64)
        self.stalled_key = np.empty(_STALLED)
        self.pts = np.zeros((64, dim))
        self.n_pts = 0

    def grow(self):
        """Double the cells' capacity."""
        cap = self.lo.shape[0]
        for name in ("lo", "hi", "face", "ref", "age", "pidx", "flag", "hkey", "hid", "free"):
            old = getattr(self, name)
            new = np.empty((2 * cap,) + old.shape[1:], dtype=old.dtype)
            new[:cap] = old
            setattr(self, name, new)

    def add_point(self, point):
        """Store a point of ``K - x_c``; its index."""
        if self.n_pts == self.pts.shape[0]:
            self.pts = np.vstack([self.pts, np.zeros_like(self.pts)])
        self.pts[self.n_pts] = point
        self.n_pts += 1
        return self.n_pts - 1

    def new_cell(self, face, lo, hi):
        """A cell in a free slot (not yet on the heap); its id."""
        ist = self.ist
        if ist[2] > 0:
            cid = int(self.free[ist[2] - 1])
            ist[2] -= 1
        else:
            if ist[1] == self.lo.shape[0]:
                self.grow()
            cid = int(ist[1])
            ist[1] += 1
        self.lo[cid], self.hi[cid], self.face[cid] = lo, hi, face
        self.pidx[cid] = -1
        self.age[cid] = 0
        self.flag[cid] = 0
        return cid

    def push(self, cid, bound, point=-1, programmed=False):
        """Put cell `cid` on the heap with `bound` (a new stall round starts from it; `programmed`:
        bounded by a programme, its descendants stall as soon as their cheap bounds fall behind)."""
        if self.ist[0] + 1 >= self.hkey.shape[0]:
            self.grow()
        self.ref[cid] = bound
        self.age[cid] = 0
        self.flag[cid] = (self.flag[cid] & 6) | (2 if programmed else 0)
        if point >= 0:
            self.pidx[cid] = point
        self.k.heap_push(self.hkey, self.hid, self.ist, float(bound), int(cid))

    def release(self, cid):
        self.free[self.ist[2]] = cid
        self.ist[2] += 1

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
            self.lo, self.hi, self.face, self.ref, self.age, self.pidx, self.flag, self.hkey, self.hid, self.free,
            self.ist, self.fst, self.top_vals, self.top_dirs, self.stalled, self.stalled_key,
            float(tol_abs), float(tol_rel), int(max_evals), _STALL, _STALL_CHILD, float(max_loss), bool(allow_stall), float(_ENTRY),
            float(stop_below), int(want)))

    def open_lower(self):
        return float(self.hkey[0]) if self.ist[0] else np.inf


def _kernel_cells(sets, bounds, lp, *, deadline, final, max_cells, n_cells, max_loss, tol_abs, tol_rel, stopped,
                  stop_below, want, n0):
    """The pooled cell search on the compiled loop (see the module docstring).

    `tol_abs`, `tol_rel`: the compiled loop prunes at ``upper - max(tol_abs max(1, |upper|),
    tol_rel |upper|)`` (the caller's tolerance); `n0` cells a side per face to start with.
    Returns ``(lower, n_cells, message)`` as :func:`.cells._cells` does (`n_cells` counts the cell
    programmes and descents; `message` None, :data:`.cells.STOPPED` or the effort limit).
    """
    from .cells import _LOCAL_SUBSETS, STOPPED, _cell_geometry, _close_cell, _corner_directions, _linear_minimum

    k = _kernels()
    dim = sets.dim
    count = bounds.true_best.count
    state = _KernelCells(sets, count=count)
    pruned = np.inf
    point_bound = getattr(lp, "point_bound", False)
    # the dual points of the programmes already solved (the descents'): the first pool
    for p in getattr(lp, "points", np.zeros((0, dim)))[-_POOL:]:
        state.add_point(p)
    edges = np.linspace(-1.0, 1.0, n0 + 1)
    boxes = np.array(list(itertools.product(range(n0), repeat=dim - 1)))
    for axis in range(dim):
        for sign in (1.0, -1.0):
            lo, hi = edges[boxes], edges[boxes + 1]
            b, phis, centres = state.bounds_of(axis, sign, lo, hi)
            bounds.observe(centres[np.argsort(phis)[:count]])
            face = 2 * axis + (1 if sign < 0 else 0)
            for i in range(lo.shape[0]):
                state.push(state.new_cell(face, lo[i], hi[i]), b[i])
    # the directions the kernel found join the caller's best (their phi recomputed)
    def harvest():
        held = int(state.ist[5])
        if held:
            bounds.observe(state.top_dirs[:held].copy())
        state.fst[0] = min(state.fst[0], bounds.true_best.value)

    def threshold():
        return bounds.threshold()

    state.fst[0] = bounds.true_best.value
    message = None
    cheap_budget = _CHEAP_PER_CELL * max_cells
    kernel_stop = stop_below
    while True:
        if bounds.true_best.value <= 0.0:
            break  # the centre is not inside: the projection answers (the caller's "outside")
        if stopped():
            message = STOPPED
            break
        now = time.perf_counter()
        if (deadline is not None and now > deadline) or n_cells >= max_cells or state.ist[3] >= cheap_budget:
            message = ("time limit" if deadline is not None and now > deadline
                       else f"cell limit ({max_cells})")
            break
        want_more = max(0, min(want, count) - bounds.true_best.values.size)
        code = state.search(tol_abs=tol_abs, tol_rel=tol_rel, max_evals=_CHUNK, allow_stall=True, max_loss=max_loss,
                            stop_below=kernel_stop, want=want_more)
        harvest()
        n_stalled = int(state.ist[4])
        # the stalled cells: a programme each (or the exact closing of a pyramid's cell)
        for s in range(n_stalled):
            cid, key = int(state.stalled[s]), float(state.stalled_key[s])
            out_of_effort = n_cells >= max_cells or (deadline is not None and time.perf_counter() > deadline)
            if out_of_effort or key >= threshold():
                if key >= threshold():
                    pruned = min(pruned, key)
                    state.release(cid)
                else:
                    state.push(cid, key)
                continue
            f = int(state.face[cid])
            axis, sign = f // 2, (-1.0 if f % 2 else 1.0)
            lo, hi = state.lo[cid].copy(), state.hi[cid].copy()
            over, centre, corners = _cell_geometry(axis, sign, lo, hi, dim)
            cdirs = _corner_directions(axis, sign, corners, dim)
            n_cells += 1
            local = lp.local_edges(cdirs, _LOCAL_SUBSETS)
            if local is not None:
                least = _close_cell(sets, bounds, local, axis, sign, lo, hi, deadline)
                if least is None:
                    state.push(cid, key)
                else:
                    pruned = min(pruned, least)
                    state.release(cid)
                continue
            value, y = lp.solve(axis, sign, lo, hi, over, centre, cdirs)
            if value is not None and lp.last_point is not None and not point_bound:
                value = max(value, float(_linear_minimum((cdirs @ lp.last_point)[:, None], cdirs, over, centre)[0]))
            lb = key if value is None else max(value, key)
            if y is not None and np.linalg.norm(y) > 0:
                bounds.observe((y / np.linalg.norm(y))[None, :])
                state.fst[0] = min(state.fst[0], bounds.true_best.value)
            if lb < threshold():
                point = state.add_point(lp.last_point) if value is not None and lp.last_point is not None else -1
                pays = lb - key >= _PAYS * (threshold() - key)
                state.push(cid, lb, point, programmed=pays)
            else:
                pruned = min(pruned, lb)
                state.release(cid)
        if code == k.DONE and state.ist[4] == 0 and (not state.ist[0] or state.hkey[0] >= threshold()):
            break
        if code == k.OUTSIDE:
            continue  # the check at the top
        if code == k.STOPPED and not stopped():
            kernel_stop = -np.inf  # (rounding between the kernel's phi and NumPy's): no early stop here
        if code == k.FULL:
            state.grow()
    if message == STOPPED:
        return -np.inf, n_cells, STOPPED
    if message is not None and state.ist[0]:
        # stopped by a limit: the compiled loop alone raises the open cells' bounds for the rest of it
        now = time.perf_counter()
        until = now + 0.01 if final is None else max(final, now + 0.005)
        while state.ist[0] and time.perf_counter() < until:
            code = state.search(tol_abs=tol_abs, tol_rel=tol_rel, max_evals=_CHUNK, allow_stall=False,
                                max_loss=max_loss, stop_below=-np.inf, want=0)
            harvest()
            if code == k.FULL:
                state.grow()
            elif code != k.CHUNK:
                break
    pruned = min(pruned, float(state.fst[1]))
    lower = min(bounds.true_best.value, pruned, state.open_lower())
    return lower, n_cells, message


def warm():
    """Compile the cell loop (cones and polytopes, both metrics: the specialisations the oracle uses)."""
    from ..friction import friction_model
    from .sets import _make_sets

    rng = np.random.default_rng(0)
    bases = rng.normal(size=(3, 6, 3))
    for friction in ("coulomb", "pyramid"):
        for metric in ("qinf", "q1"):
            model = friction_model(friction, mu=0.5)
            sets = _make_sets(bases, model, np.zeros(6), metric)
            state = _KernelCells(sets, cap=64)
            lo, hi = -np.ones((1, 5)), np.ones((1, 5))
            b, _, _ = state.bounds_of(0, 1.0, lo, hi)
            state.push(state.new_cell(0, lo[0], hi[0]), b[0])
            state.search(tol_abs=1e-9, tol_rel=1e-3, max_evals=4, allow_stall=True, max_loss=0.5, stop_below=-np.inf,
                         want=0)
