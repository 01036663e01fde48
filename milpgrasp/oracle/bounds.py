"""Cheap bounds per contact, and the anytime finish of a cell search stopped by a limit.

:func:`_contact_bound` bounds ``min phi`` over many cells at once from each contact's supporting
point at the cell's centre (microseconds a cell, against milliseconds for a cell programme);
:func:`_refine_open` spends the end of a time limit splitting the lowest open cells on it, so
that the certified lower end a limit leaves is the least bound over cells that were looked at.
"""

import functools
import heapq
import itertools
import time

import numpy as np


@functools.lru_cache(maxsize=16)
def _corner_signs(n):
    """(2^n, n) the signs of a box's corners about its centre (read-only, cached)."""
    signs = np.array(list(itertools.product((-1.0, 1.0), repeat=n)))
    signs.flags.writeable = False
    return signs


def _floor_over_cell(values, cos_max):
    """``min f(y)`` over the unit directions of a cell, from below, for a linear ``f`` known at the
    cell's unit corner rays: `values` (..., c) there, `cos_max` (...) the least cosine between the
    cell's unit centre and a corner ray.

    A unit ``y`` of the cell is ``s / |s|`` with ``s`` a convex combination of the unit corners, and
    ``cos_max <= centre . s <= |s| <= 1``; ``f(s) >= m = min(values)``, so ``f(y) = f(s) / |s|`` is
    ``>= m`` when ``m >= 0`` (exact: attained at a corner) and ``>= m / cos_max`` otherwise.
    """
    m = values.min(axis=-1)
    return np.where(m >= 0.0, m, np.where(cos_max > 0.0, m / np.maximum(cos_max, 1e-300), -np.inf))


def _contact_bound(sets, centre, cdirs, cnorm):
    """Per-contact cheap bounds of ``min phi`` over `n` cells: (n,) lower bounds.

    `centre` (n, dim) unit centres, `cdirs` (n, c, dim) corner rays, `cnorm` (n, c) their norms.

    Every support is ``h_i(y) = max_{g in W_i} g . y >= max(0, g . y)`` for any point ``g`` of
    ``W_i`` (which holds the origin). The point used per contact is its supporting point ``g_i(c)``
    at the cell's centre (:meth:`.sets._Sets.contact_points`; the corners' points were tried and
    added nothing); the least ``g . y`` over the cell is bounded by :func:`_floor_over_cell` (exact
    where positive). So per contact ``b_i = max(0, floor(g_i(c)))`` bounds ``h_i`` on the whole
    cell, and

    - Q∞: ``phi(y) = sum_i h_i(y) - x_c . y >= sum_i b_i + floor(-x_c)``; and also, keeping
      together the contacts ``S`` whose centre point is positive at every corner (so that their
      first-order variations cancel as in the pooled bound), ``phi(y) >= floor(sum_{i in S} g_i(c)
      - x_c) + sum_{i not in S} b_i``: both sums of lower bounds of the summands over the cell.
    - Q1: ``phi(y) = max_i h_i(y) - x_c . y >= max_i b_i + floor(-x_c)``.

    The ``max(0, .)`` kept per contact is what the pooled point of the whole set (one linear
    function) cannot say: far from the minimum, where some contacts push nothing, it is much
    stronger.
    """
    n, c, dim = cdirs.shape
    unit = cdirs / cnorm[:, :, None]
    cos_max = np.einsum("ncd,nd->nc", unit, centre).min(axis=1)
    pts = sets.contact_points(centre)  # (n, k, dim)
    floors = _floor_over_cell(np.matmul(pts, unit.transpose(0, 2, 1)), cos_max[:, None])  # (n, k)
    best = np.maximum(floors, 0.0)
    xterm = _floor_over_cell(-(unit @ sets.center), cos_max)
    if sets.metric != "qinf":
        return best.max(axis=1) + xterm
    sep = best.sum(axis=1) + xterm
    together = floors > 0.0
    g = np.einsum("nk,nkd->nd", together.astype(float), pts) - sets.center
    grouped = _floor_over_cell(np.einsum("ncd,nd->nc", unit, g), cos_max) + np.where(together, 0.0, best).sum(axis=1)
    return np.maximum(sep, grouped)


def _cell_batch_geometry(axis, sign, lo, hi):
    """(unit centres (n, dim), corner rays (n, c, dim), their norms (n, c)) of `n` cells of one face."""
    n, d1 = lo.shape
    dim = d1 + 1
    others = [b for b in range(dim) if b != axis]
    u0, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    corners = u0[:, None, :] + half[:, None, :] * _corner_signs(d1)[None]
    centre = np.empty((n, dim))
    centre[:, axis] = sign
    centre[:, others] = u0
    centre /= np.sqrt(np.einsum("ij,ij->i", centre, centre))[:, None]
    cdirs = np.empty((n, corners.shape[1], dim))
    cdirs[:, :, axis] = sign
    cdirs[:, :, others] = corners
    return centre, cdirs, np.sqrt(np.einsum("nmj,nmj->nm", cdirs, cdirs))


def _refine_open(sets, heap, threshold, until, batch=256, bound=None):
    """Raise the least bound of the open cells of `heap` (consumed) by splitting the lowest cells on
    the per-contact bound (:func:`_contact_bound`, or the parent's bound if higher) until `until`.

    `bound`, if given, replaces the per-contact bound: ``bound(sets, axis, sign, lo, hi)`` gives
    certified lower bounds of `n` cells of one face (``lo``, ``hi`` of shape ``(n, dim - 1)``).

    Returns ``(open cells, least bound of a cell pruned here)``, the open cells as a heap of
    ``(bound, id, axis, sign, lo, hi)``: every direction of the sphere lies in an open or a pruned
    cell, so the least of their bounds (and the upper end) is a certified lower end of the search
    that an effort limit stopped. One round always runs.
    """
    least_pruned = np.inf
    counter = itertools.count()
    work = [(lb, next(counter), axis, sign, lo, hi) for lb, _, axis, sign, lo, hi in heap]
    heapq.heapify(work)
    first = True
    while work and (first or time.perf_counter() < until):
        first = False
        faces = {}
        for _ in range(min(batch, len(work))):
            lb, _, axis, sign, lo, hi = heapq.heappop(work)
            j = int(np.argmax(hi - lo))
            mid = 0.5 * (lo[j] + hi[j])
            lo1, hi1, lo2, hi2 = lo.copy(), hi.copy(), lo.copy(), hi.copy()
            hi1[j] = mid
            lo2[j] = mid
            face = faces.setdefault((axis, sign), ([], [], []))
            face[0].extend((lo1, lo2))
            face[1].extend((hi1, hi2))
            face[2].extend((lb, lb))
        for (axis, sign), (los, his, lbs) in faces.items():
            los, his = np.array(los), np.array(his)
            if bound is None:
                centre, cdirs, cnorm = _cell_batch_geometry(axis, sign, los, his)
                cheap = _contact_bound(sets, centre, cdirs, cnorm)
            else:
                cheap = bound(sets, axis, sign, los, his)
            child = np.maximum(np.array(lbs), cheap)
            for i in range(child.size):
                if child[i] >= threshold:
                    least_pruned = min(least_pruned, float(child[i]))
                else:
                    heapq.heappush(work, (float(child[i]), next(counter), axis, sign, los[i], his[i]))
    return work, least_pruned


def _cheap_cell_bound(sets, axis, sign, lo, hi, points=None):
    """(n,) certified lower bounds of ``min phi`` over `n` cells of one face from cheap bounds alone:
    the pooled supporting point of the whole set at each cell's centre
    (:meth:`.sets._Sets.subgradients`), the rows of `points` ((m, dim) points of ``K - x_c``, e.g.
    dual points of cell programmes; or (n, m, dim), per cell), each bounded over the cell by
    :func:`_floor_over_cell`, and the per-contact bound :func:`_contact_bound`.

    The NumPy statement of the compiled bound of :mod:`._cell_kernels` (which the tests compare).
    """
    centre, cdirs, cnorm = _cell_batch_geometry(axis, sign, lo, hi)
    unit = cdirs / cnorm[:, :, None]
    cos_max = np.einsum("ncd,nd->nc", unit, centre).min(axis=1)
    pooled = _floor_over_cell(np.einsum("ncd,nd->nc", unit, sets.subgradients(centre)), cos_max)
    if points is not None and len(points):
        pts = np.broadcast_to(points, (lo.shape[0],) + np.shape(points)[-2:])
        per = _floor_over_cell(np.einsum("ncd,npd->npc", unit, pts), cos_max[:, None])
        pooled = np.maximum(pooled, per.max(axis=1))
    return np.maximum(pooled, _contact_bound(sets, centre, cdirs, cnorm))
