"""One cell's steps, shared by both cell searches: the NumPy loop of :mod:`.cells` and the driver of
the compiled loop, :mod:`.fast_cells` (which :mod:`.cells` calls, so they stand below both).

A cell is a box ``[lo, hi]`` of one cube face ``(axis, sign)``: its geometry (linear bounds of
``|y|``, its corner rays), the linear-fractional bounds of ``min phi`` over it, its closing by
enumerating its facet normals, and one cell programme in a limited search's finish.
"""

import time

import numpy as np

from .bounds import _corner_signs

_LOCAL_SUBSETS = 3000  # a cell whose active edges have at most this many (dim-1)-subsets is enumerated

#: The message of :func:`_cells` when it stopped early at `stop_below` (not an effort limit).
STOPPED = "stopped early"


def _cell_geometry(axis, sign, lo, hi, dim):
    """(over, under, centre direction) of a cell: linear ``D >= |y|`` and ``D <= |y|`` on its cone."""
    u0 = 0.5 * (lo + hi)
    half = 0.5 * (hi - lo)
    f0 = np.sqrt(1.0 + u0 @ u0)
    grad = u0 / f0
    corners = u0 + half * _corner_signs(dim - 1)
    excess = np.sqrt(1.0 + np.einsum("ij,ij->i", corners, corners)) - (f0 + (corners - u0) @ grad)
    delta = max(float(excess.max()), 0.0) * (1.0 + 1e-12) + 1e-15
    others = [b for b in range(dim) if b != axis]
    over = np.zeros(dim)
    # D(tau (s e_a + u)) = tau (f0 - grad . u0 + delta + grad . u), tau = s y_a
    over[axis] = sign * (f0 - grad @ u0 + delta)
    over[others] = grad
    centre = np.zeros(dim)
    centre[axis] = sign
    centre[others] = u0
    centre /= np.sqrt(centre @ centre)
    return over, centre, corners


def _corner_directions(axis, sign, corners, dim):
    others = [b for b in range(dim) if b != axis]
    v = np.empty((corners.shape[0], dim))
    v[:, axis] = sign
    v[:, others] = corners
    return v


def _cheap_bound(x0, over, centre, corner_dirs):
    """``min phi / |y|`` >= the linear-fractional minimum of ``x0 . y`` over the cell's corners."""
    num = corner_dirs @ x0
    return float(np.minimum(num / (corner_dirs @ over), num / (corner_dirs @ centre)).min())


def _linear_minimum(num, corner_dirs, over, centre):
    """``min x . y / |y|`` over a cell, from ``num = corner_dirs @ x`` (corners, points): per point.

    Where ``x . c > 0`` at every corner ray ``c`` the minimum is the least ``x . c / |c|``, exact:
    ``{y : x . y >= m |y|}`` is a convex cone for ``m >= 0``, so holding every corner it holds the
    cell. Otherwise the linear-fractional bound of :func:`_cheap_bound`.
    """
    lengths = np.sqrt(np.einsum("ij,ij->i", corner_dirs, corner_dirs))[:, None]
    exact = (num / lengths).min(axis=0)
    d_over = (corner_dirs @ over)[:, None]
    d_under = (corner_dirs @ centre)[:, None]
    loose = np.minimum(num / d_over, num / d_under).min(axis=0)
    return np.where(exact > 0.0, np.maximum(exact, loose), loose)


def _cheap_bound_many(points, over, centre, corner_dirs):
    """``min phi(y) / |y|`` over a cell >= the best linear bound ``x . y`` over the rows ``x`` of
    `points` (points of ``K - x_c``), each with the exact normalisation of :func:`_linear_minimum`."""
    return float(_linear_minimum(corner_dirs @ points.T, corner_dirs, over, centre).max())


def _over_estimate(axis, sign, u0, half, signs):
    """The corners of `n` cells of one face (centres `u0`, half widths `half`), the norms of their
    rays ``(1, corner)`` and a linear over-estimate ``over . y >= |y|`` on each cell.

    ``|(1, u)| = f(u)`` is convex: its tangent at the centre plus the largest excess of ``f`` over
    the tangent at a corner (a convex function's excess over a linear one is largest at a
    corner of the box) bounds it from above on the whole cell; returns ``(corners (n, c, dim-1),
    corner norms (n, c), over (n, dim))``.
    """
    n, d1 = u0.shape
    others = [b for b in range(d1 + 1) if b != axis]
    f0 = np.sqrt(1.0 + np.einsum("ij,ij->i", u0, u0))
    grad = u0 / f0[:, None]
    corners = u0[:, None, :] + half[:, None, :] * signs[None]
    cnorm = np.sqrt(1.0 + np.einsum("nmj,nmj->nm", corners, corners))
    excess = cnorm - (f0[:, None] + np.einsum("nmj,nj->nm", corners - u0[:, None, :], grad))
    delta = np.maximum(excess.max(axis=1), 0.0) * (1.0 + 1e-12) + 1e-15
    over = np.empty((n, d1 + 1))
    over[:, axis] = sign * (f0 - np.einsum("ij,ij->i", grad, u0) + delta)
    over[:, others] = grad
    return corners, cnorm, over


def _close_cell(sets, bounds, edges, axis, sign, lo, hi, deadline=None):
    """The least ``phi_poly`` over the facet normals in a cell (inf when it holds none).

    None when the deadline passed before every normal was seen (the cell is not closed:
    its least value may lie among the normals not enumerated).
    """
    from ..metrics import _zonotope_normals

    dim = sets.dim
    if edges.shape[0] < dim - 1:
        return np.inf
    others = [b for b in range(dim) if b != axis]
    least = np.inf
    slack = 1e-9
    for normals in _zonotope_normals(edges):
        if deadline is not None and time.perf_counter() > deadline:
            return None
        both = np.vstack([normals, -normals])
        values = bounds.observe(both)
        lead = both[:, axis] * sign
        ok = lead > 0
        u = both[ok][:, others] / lead[ok, None]
        inside = np.all((u >= lo - slack) & (u <= hi + slack), axis=1)
        if inside.any():
            least = min(least, float(values[ok][inside].min()))
    return least


def _programme_open_cell(lp, bounds, axis, sign, lo, hi, lb):
    """The cell programme of an open cell of bound `lb`, in a limited search's finish.

    Returns ``(closed, kept)``: the cell's bound when it reaches the threshold (else inf), and
    the cells to keep open as ``(bound, lo, hi)``: the cell at the programme's bound when that
    rose, else its two halves at `lb` (no progress: the next cell gets its turn).
    """
    over, centre, corners = _cell_geometry(axis, sign, lo, hi, lo.size + 1)
    value, y = lp.bound(axis, sign, lo, hi, over, centre, _corner_directions(axis, sign, corners, lo.size + 1))
    if y is not None and np.linalg.norm(y) > 0:
        bounds.observe((y / np.linalg.norm(y))[None, :])
    if value is not None and value >= bounds.threshold():
        return max(value, lb), []
    if value is not None and value > lb:
        return np.inf, [(value, lo, hi)]
    j = int(np.argmax(hi - lo))
    mid = 0.5 * (lo[j] + hi[j])
    lo2, hi1 = lo.copy(), hi.copy()
    hi1[j] = mid
    lo2[j] = mid
    return np.inf, [(lb, lo, hi1), (lb, lo2, hi)]
