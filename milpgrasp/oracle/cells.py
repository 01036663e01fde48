"""Branch-and-bound over cells of directions, each bounded by a linear programme (method ``"cells"``)."""

import heapq
import itertools
import time

import numpy as np

from .bounds import _contact_bound, _corner_signs, _refine_open
from .cell_lp import _CellLP
from .cell_steps import (_LOCAL_SUBSETS, STOPPED, _cell_geometry, _cheap_bound, _cheap_bound_many, _close_cell,
                         _corner_directions, _linear_minimum, _over_estimate, _programme_open_cell)

_DEFAULT_MAX_CELLS = 20_000
_LP_MAX_LOSS = 0.05  # cells wider than this relative norm loss are split without an LP
_POOLED_MAX_LOSS = 0.5  # the same for the pooled searches (cones and pyramids)
_DESCENTS = 4  # local descents from the best seed directions before the branch-and-bound
_BATCH = 16  # open cells split and bounded together (pooled searches: cones and pyramids)


def _batch_cheap(sets, lp, axis, sign, lo, hi, parents, parent_points):
    """Cell geometry and pooled cheap bounds of `n` cells of one face at once.

    Returns ``(cheap (n,), over (n, dim), centre (n, dim), corner directions (n, 2^(dim-1), dim),
    loss (n,))`` with ``loss = 1 / cos(radius) - 1``; the bound of each cell is the best of
    :func:`_linear_minimum` over its centre's supporting point, the solver's pool and its
    parent's point, and its parent's bound.
    """
    n, d1 = lo.shape
    dim = d1 + 1
    others = [b for b in range(dim) if b != axis]
    signs = _corner_signs(d1)
    u0, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    corners, cnorm, over = _over_estimate(axis, sign, u0, half, signs)
    centre = np.empty((n, dim))
    centre[:, axis] = sign
    centre[:, others] = u0
    centre /= np.sqrt(np.einsum("ij,ij->i", centre, centre))[:, None]
    cdirs = np.empty((n, signs.shape[0], dim))
    cdirs[:, :, axis] = sign
    cdirs[:, :, others] = corners
    x0 = sets.subgradients(centre)
    own = np.stack([x0[i] if p is None else p for i, p in enumerate(parent_points)])
    pts = np.concatenate([x0[:, None, :], own[:, None, :], np.broadcast_to(lp.points, (n,) + lp.points.shape)],
                         axis=1)
    num = np.einsum("ncd,npd->ncp", cdirs, pts)
    exact = (num / cnorm[:, :, None]).min(axis=1)
    d_over = np.einsum("ncd,nd->nc", cdirs, over)[:, :, None]
    d_under = np.einsum("ncd,nd->nc", cdirs, centre)
    loose = np.minimum(num / d_over, num / d_under[:, :, None]).min(axis=1)
    lin = np.where(exact > 0.0, np.maximum(exact, loose), loose).max(axis=1)
    cheap = np.maximum(lin, parents)
    loss = (cnorm / d_under).max(axis=1) - 1.0
    return cheap, over, centre, cdirs, loss, np.einsum("nd,nd->n", x0, centre)


def _face_coordinates(y):
    axis = int(np.argmax(np.abs(y)))
    sign = 1.0 if y[axis] > 0 else -1.0
    others = [b for b in range(y.size) if b != axis]
    return axis, sign, y[others] / abs(y[axis])


class _Bounds:
    """Upper bounds of a cell search: ``phi_poly`` at every direction seen, and for cones also the
    true ``phi`` (then cells are pruned against the true value, to the cone's wider tolerance)."""

    def __init__(self, sets, best, tol, true_best=None, true_tol=None):
        self.sets, self.best, self.tol = sets, best, tol
        self.true_best = true_best if true_best is not None else best
        self.true_tol = true_tol if true_tol is not None else tol
        self.cone = true_best is not None

    def observe(self, dirs, poly_values=None):
        values = self.sets.phi_poly(dirs) if poly_values is None else poly_values
        self.best.add(values, dirs)
        if self.cone:
            self.true_best.add(self.sets.phi(dirs), dirs)
        return values

    def threshold(self):
        """Cells whose lower bound reaches this cannot matter."""
        return self.true_best.value - self.true_tol(self.true_best.value)

    def converged(self, lower):
        """Whether no cell can lower ``phi_poly``'s minimum any more (the polytope is solved)."""
        return lower >= self.best.value - self.tol(self.best.value)


def _descend(lp, sets, y, best, *, half=0.25, min_half=1e-7, max_steps=60, min_gain=0.0, deadline=None):
    """Local descent on ``phi_poly`` by LPs on small cells around the current direction.

    Each LP's minimiser is a vertex of the piecewise-linear ``phi`` (a facet normal of the set,
    or a cell corner): move there while it improves, halve the cell when it does not (or, with
    `min_gain`, when it improves by less than that fraction: cones' minima are smooth, and the
    normalisation's tilt makes a wide cell's minimiser creep towards them).
    Returns the number of LPs solved.
    """
    dim = sets.dim
    current = float(best.observe(y[None, :])[0])
    steps = 0
    while half > min_half and steps < max_steps:
        if deadline is not None and time.perf_counter() > deadline:
            break
        steps += 1
        axis, sign, u = _face_coordinates(y)
        lo = np.maximum(u - half, -1.0)
        hi = np.minimum(u + half, 1.0)
        over, centre, corners = _cell_geometry(axis, sign, lo, hi, dim)
        _, y_lp = lp.bound(axis, sign, lo, hi, over, centre, _corner_directions(axis, sign, corners, dim))
        if y_lp is None or np.linalg.norm(y_lp) == 0.0:
            break
        y_lp = y_lp / np.linalg.norm(y_lp)
        value = float(best.observe(y_lp[None, :])[0])
        gain = current - value
        if gain > 1e-15 * max(1.0, abs(current)):
            y, current = y_lp, value
        if gain <= max(min_gain, 1e-15) * max(1.0, abs(current)):
            half *= 0.5
    return steps


def _coarse_cells(sets, bounds, axis, sign, lo, hi, *, deadline, exact_norm=False, max_loss=_LP_MAX_LOSS):
    """Refine the cells of one cube face on the cheap bound alone, all at once, until they are
    narrow enough for an LP (or pruned).

    Returns ``(fine, pending, least)``: the cells for the LP and the cells left when the
    deadline passed, as ``(bound, lo, hi)``, and the least bound of a pruned cell.
    """
    dim = sets.dim
    others = [b for b in range(dim) if b != axis]
    signs = _corner_signs(dim - 1)
    parent = np.full(lo.shape[0], -np.inf)
    fine, pending = [], []
    least = np.inf
    while lo.shape[0]:
        # past the deadline, one last pass bounds the cells left (so that each has a finite bound)
        late = deadline is not None and time.perf_counter() > deadline
        keep_lo, keep_hi, keep_lb = [], [], []
        for start in range(0, lo.shape[0], 2048):
            l, h, par = lo[start:start + 2048], hi[start:start + 2048], parent[start:start + 2048]
            n = l.shape[0]
            u0, half = 0.5 * (l + h), 0.5 * (h - l)
            centre = np.empty((n, dim))
            centre[:, axis] = sign
            centre[:, others] = u0
            centre /= np.linalg.norm(centre, axis=1, keepdims=True)
            bounds.observe(centre)
            corners, corner_norm, over = _over_estimate(axis, sign, u0, half, signs)
            cdirs = np.empty((n, signs.shape[0], dim))
            cdirs[:, :, axis] = sign
            cdirs[:, :, others] = corners
            x0 = sets.subgradients(centre)
            num = np.einsum("nmd,nd->nm", cdirs, x0)
            d_under = np.einsum("nmd,nd->nm", cdirs, centre)
            cheap = np.minimum(num / np.einsum("nmd,nd->nm", cdirs, over), num / d_under).min(axis=1)
            if exact_norm:  # the exact minimum of x0 . y / |y| where it is positive (_linear_minimum)
                exact = (num / corner_norm).min(axis=1)
                cheap = np.where(exact > 0.0, np.maximum(exact, cheap), cheap)
            if late:  # the per-contact bound as well: these cells are the anytime lower end
                cheap = np.maximum(cheap, _contact_bound(sets, centre, cdirs, corner_norm))
            cheap = np.maximum(cheap, par)
            gone = cheap >= bounds.threshold()
            if gone.any():
                least = min(least, float(cheap[gone].min()))
            if late:
                pending.extend((float(cheap[j]), l[j].copy(), h[j].copy()) for j in np.flatnonzero(~gone))
                continue
            narrow = (corner_norm / d_under).max(axis=1) - 1.0 <= max_loss  # 1 / cos(radius) - 1
            for j in np.flatnonzero(~gone & narrow):
                fine.append((float(cheap[j]), l[j].copy(), h[j].copy()))
            split = ~gone & ~narrow
            keep_lo.append(l[split])
            keep_hi.append(h[split])
            keep_lb.append(cheap[split])
        if late:
            break
        lo, hi, lbs = np.vstack(keep_lo), np.vstack(keep_hi), np.concatenate(keep_lb)
        rows = np.arange(lo.shape[0])
        j = np.argmax(hi - lo, axis=1)
        mid = 0.5 * (lo[rows, j] + hi[rows, j])
        lo1, hi1, lo2, hi2 = lo.copy(), hi.copy(), lo.copy(), hi.copy()
        hi1[rows, j] = mid
        lo2[rows, j] = mid
        lo, hi, parent = np.vstack([lo1, lo2]), np.vstack([hi1, hi2]), np.concatenate([lbs, lbs])
    return fine, pending, least


def _cells(sets, best, *, deadline, max_cells, tol, seed_dirs, true_best=None, true_tol=None, solver=None,
           stop_below=-np.inf, want=1, rel_width=0.0, compiled=None):
    """Branch-and-bound over cube-face cells; returns (lower, n_cells, limit message or None).

    With `true_best` (inscribed polytopes of cones), cells are pruned against the true ``phi``'s
    best value less `true_tol`, and the search also stops once ``phi_poly`` itself is solved to
    `tol`. `solver` builds the per-cell bound (default the LP of :class:`_CellLP`; the cones' SOCP
    is :class:`.cones._CellSOCP`). The search stops early (message :data:`STOPPED`, the lower end
    then only that of the cells closed so far) once it holds `want` directions and the lowest
    value is at most `stop_below`.

    The pooled searches (cones, pyramids; not `true_best`) run on the compiled cell loop of
    :mod:`.fast_cells` when its kernels are available (`compiled` None) or when `compiled` says
    so; `rel_width` is then the relative part of `tol` (``tol(v) = max(1e-9 max(1, |v|),
    rel_width |v|)``).
    """
    # the last 10% of a time limit is kept for raising the open cells' bounds should it stop the
    # search, and the local descents get at most 30% of it (the cells then have time to be bounded)
    final = descent_deadline = deadline
    if deadline is not None:
        now = time.perf_counter()
        deadline = deadline - 0.1 * max(deadline - now, 0.0)
        descent_deadline = now + 0.3 * max(final - now, 0.0)
    dim = sets.dim
    bounds = _Bounds(sets, best, tol, true_best, true_tol)
    lp = (solver or _CellLP)(sets)
    n0 = 2 if dim > 3 else 4
    edges = np.linspace(-1.0, 1.0, n0 + 1)
    heap = []
    counter = itertools.count()
    if seed_dirs is not None:
        seed_values = bounds.observe(seed_dirs)
    n_cells = 0
    message = None
    pruned = [np.inf]  # the least lower bound of a discarded cell

    pooled = getattr(lp, "points", None) is not None
    # pooled searches (cones, pyramids) solve programmes on wider cells: on sets that are long in
    # one direction (the vase's friction torque about its axis) the cheap bounds prune little, and
    # refining every cell to a 5% loss first ran out of time before its first programme
    max_loss = _POOLED_MAX_LOSS if pooled else _LP_MAX_LOSS
    parent_points = {}

    def bound(axis, sign, lo, hi, parent=-np.inf, parent_point=None):
        over, centre, corners = _cell_geometry(axis, sign, lo, hi, dim)
        cdirs = _corner_directions(axis, sign, corners, dim)
        x0 = sets.subgradients(centre[None, :])[0]
        if pooled:
            # phi(y) >= x . y for every point x of K - x_c: the centre's subgradient, and the
            # optimal dual points of the cone programmes solved so far (the parent's first)
            pts = lp.pool(x0, parent_point)
            cheap = max(_cheap_bound_many(pts, over, centre, cdirs), parent)
        else:
            cheap = max(_cheap_bound(x0, over, centre, cdirs), parent)
        if cheap >= bounds.threshold():
            pruned[0] = min(pruned[0], cheap)
            return
        spread = float((cdirs @ centre / np.linalg.norm(cdirs, axis=1)).min())  # cos of the cell's radius
        examine(axis, sign, lo, hi, cheap, over, centre, cdirs, 1.0 / spread - 1.0)

    def examine(axis, sign, lo, hi, cheap, over, centre, cdirs, loss):
        """A cell whose cheap bound did not prune it: split it later, close it, or bound it by a programme."""
        nonlocal n_cells
        out_of_effort = n_cells >= max_cells or (deadline is not None and time.perf_counter() > deadline)
        if out_of_effort or loss > max_loss:
            # too wide for the LP's linear normalisation to prune: split on the cheap bound
            heapq.heappush(heap, (cheap, next(counter), axis, sign, lo, hi))
            return
        n_cells += 1
        local = lp.local_edges(cdirs, _LOCAL_SUBSETS)
        if local is not None:
            # few edges can be active here: the cell's facet normals, enumerated, close it
            least = _close_cell(sets, bounds, local, axis, sign, lo, hi, deadline)
            if least is None:  # out of time in the enumeration: the cell stays open
                heapq.heappush(heap, (cheap, next(counter), axis, sign, lo, hi))
            else:
                pruned[0] = min(pruned[0], least)
            return
        value, y = lp.bound(axis, sign, lo, hi, over, centre, cdirs)
        if pooled and value is not None and lp.last_point is not None and not getattr(lp, "point_bound", False):
            # the programme's dual point, with the exact normalisation, may say more than its value
            value = max(value, float(_linear_minimum((cdirs @ lp.last_point)[:, None], cdirs, over, centre)[0]))
        lb = cheap if value is None else max(value, cheap)
        if y is not None and np.linalg.norm(y) > 0:
            bounds.observe((y / np.linalg.norm(y))[None, :])
        if lb < bounds.threshold():
            cid = next(counter)
            if pooled and value is not None:
                parent_points[cid] = lp.last_point
            heapq.heappush(heap, (lb, cid, axis, sign, lo, hi))
        else:
            pruned[0] = min(pruned[0], lb)

    def batch_step():
        """Pop up to ``_BATCH`` open cells, split each in two, and bound the children together."""
        groups = {}
        while heap and len(groups.get("n", ())) < _BATCH:
            lb, cid, axis, sign, lo, hi = heap[0]
            if lb >= bounds.threshold() or bounds.converged(lb):
                break
            heapq.heappop(heap)
            point = parent_points.pop(cid, None)
            j = int(np.argmax(hi - lo))
            mid = 0.5 * (lo[j] + hi[j])
            lo1, hi1, lo2, hi2 = lo.copy(), hi.copy(), lo.copy(), hi.copy()
            hi1[j] = mid
            lo2[j] = mid
            face = groups.setdefault((axis, sign), ([], [], [], []))
            face[0].extend((lo1, lo2))
            face[1].extend((hi1, hi2))
            face[2].extend((lb, lb))
            face[3].extend((point, point))
            groups.setdefault("n", []).append(cid)
        groups.pop("n", None)
        for (axis, sign), (los, his, parents, points) in groups.items():
            lo_a, hi_a = np.array(los), np.array(his)
            cheap, over, centre, cdirs, loss, at_centre = _batch_cheap(sets, lp, axis, sign, lo_a, hi_a,
                                                                       np.array(parents), points)
            bounds.observe(centre, at_centre)
            threshold = bounds.threshold()
            for i in range(lo_a.shape[0]):
                if cheap[i] >= threshold:
                    pruned[0] = min(pruned[0], float(cheap[i]))
                    continue
                examine(axis, sign, lo_a[i], hi_a[i], float(cheap[i]), over[i], centre[i], cdirs[i], float(loss[i]))
                threshold = bounds.threshold()

    def stopped():
        found = bounds.true_best
        return found.value <= stop_below and found.values.size >= min(want, found.count)

    use_kernel = False
    if pooled and not bounds.cone:
        from .fast_cells import _kernel_cells, kernels_ready

        use_kernel = compiled if compiled is not None else kernels_ready(final)
        if use_kernel:
            lp.use_compiled()  # the pyramids' cell LPs compiled too (cell_lp._CellLP.bound)
    if seed_dirs is not None and not (use_kernel and sets.cone):
        # a good upper bound first: descend from the best seeds (cells prune against it; the
        # compiled loop on cones finds it at its cells' centres sooner than the cone programmes)
        descent = dict(getattr(lp, "descent", {}))
        steps = descent.pop("max_steps", 60)
        for j in np.argsort(seed_values)[:descent.pop("count", _DESCENTS)]:
            if stopped():
                break
            n_cells += _descend(lp, sets, seed_dirs[j], bounds, max_steps=min(steps, max(max_cells - n_cells, 0)),
                                deadline=descent_deadline,
                                **descent)
    if stopped():
        return -np.inf, n_cells, STOPPED
    if use_kernel:
        from .result import EXACT_WIDTH

        return _kernel_cells(sets, bounds, lp, deadline=deadline, final=final, max_cells=max_cells, n_cells=n_cells,
                             max_loss=max_loss, tol_abs=EXACT_WIDTH, tol_rel=rel_width, stopped=stopped,
                             stop_below=stop_below, want=want, n0=n0)
    boxes = np.array(list(itertools.product(range(n0), repeat=dim - 1)))
    # every face refined on the cheap bounds first, then the programmes of all faces' cells, the
    # lowest cheap bound first: a limit then leaves open the cells already known to be highest
    # (an anytime lower end), not whole faces never looked at
    fine_all = []
    for axis in range(dim):
        for sign in (1.0, -1.0):
            fine, pending, least = _coarse_cells(sets, bounds, axis, sign, edges[boxes], edges[boxes + 1],
                                                 deadline=deadline, exact_norm=pooled, max_loss=max_loss)
            pruned[0] = min(pruned[0], least)
            for lb, lo, hi in pending:
                heapq.heappush(heap, (lb, next(counter), axis, sign, lo, hi))
            fine_all.extend((lb, axis, sign, lo, hi) for lb, lo, hi in fine)
    fine_all.sort(key=lambda cell: cell[0])
    for n_fine, (lb, axis, sign, lo, hi) in enumerate(fine_all):
        if pooled and bounds.true_best.value <= 0.0:
            break
        if stopped():
            message = STOPPED
            break
        if deadline is not None and time.perf_counter() > deadline:
            # out of time: the cells left stay open with their coarse bounds (raised below)
            for lb2, axis2, sign2, lo2, hi2 in fine_all[n_fine:]:
                heapq.heappush(heap, (lb2, next(counter), axis2, sign2, lo2, hi2))
            break
        bound(axis, sign, lo, hi, lb)
    while heap and message is None:
        lb, cid, axis, sign, lo, hi = heap[0]
        if lb >= bounds.threshold() or bounds.converged(lb):
            break
        if pooled and bounds.true_best.value <= 0.0:
            break  # the centre is not inside: the projection answers (the caller's "outside")
        if stopped():
            message = STOPPED
            break
        if (deadline is not None and time.perf_counter() > deadline) or n_cells >= max_cells:
            message = "time limit" if n_cells < max_cells else f"cell limit ({max_cells})"
            break
        if pooled:
            batch_step()
            continue
        heapq.heappop(heap)
        point = parent_points.pop(cid, None)
        j = int(np.argmax(hi - lo))
        mid = 0.5 * (lo[j] + hi[j])
        for a, b in ((lo[j], mid), (mid, hi[j])):
            lo2, hi2 = lo.copy(), hi.copy()
            lo2[j], hi2[j] = a, b
            bound(axis, sign, lo2, hi2, lb, point)
    if message == STOPPED:
        return -np.inf, n_cells, STOPPED
    if message is not None and heap:
        # stopped by a limit: the open cells' bounds are the certified lower end; raise the lowest
        # by splitting them on the per-contact bound alone (microseconds a cell) for a short while
        now = time.perf_counter()
        until = now + 0.01 if final is None else max(final, now + 0.005)
        work, least = _refine_open(sets, heap, bounds.threshold(), now + 0.5 * (until - now))
        # then the cell programmes of the lowest open cells (wide cells whose cheap bounds say 0)
        while work and time.perf_counter() < until:
            lb, _, axis, sign, lo, hi = heapq.heappop(work)
            closed, kept = _programme_open_cell(lp, bounds, axis, sign, lo, hi, lb)
            least = min(least, closed)
            for cell in kept:
                heapq.heappush(work, (cell[0], next(counter), axis, sign, cell[1], cell[2]))
        open_lower = work[0][0] if work else np.inf
        pruned[0] = min(pruned[0], least)
    else:
        open_lower = heap[0][0] if heap else np.inf
    lower = min(best.value, pruned[0], open_lower)
    return lower, n_cells, message


