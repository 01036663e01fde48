"""Where the vehicles may fly: candidate positions on a hemisphere above the payload.

Positions are in the payload frame (origin at the payload's centre of mass).
:func:`candidate_positions` lays them out in rings by elevation and
:func:`elevation_angles` measures their elevation about a centre.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import as_float_array, check_int, check_real
from ..tolerances import TOL

__all__ = ["candidate_positions", "elevation_angles"]


def _as_positions(positions: ArrayLike, name: str = "positions", *, distinct: bool = True) -> NDArray[np.float64]:
    pos = as_float_array(positions, name, ndim=(1, 2))
    if pos.ndim == 1:
        pos = pos[None, :]
    if pos.shape[1] != 3 or pos.shape[0] == 0:
        raise ValueError(f"`{name}` must have shape (n, 3) with n >= 1, got {pos.shape}")
    if distinct and pos.shape[0] > 1:
        order = np.lexsort(pos.T[::-1])
        srt = pos[order]
        scale = max(1.0, float(np.abs(pos).max()))
        close = np.all(np.abs(np.diff(srt, axis=0)) <= TOL.coincident_points * scale, axis=1)
        if np.any(close):
            first = int(np.flatnonzero(close)[0])
            i, j = sorted((int(order[first]), int(order[first + 1])))
            raise ValueError(f"`{name}` rows {i} and {j} coincide ({pos[i].tolist()}): vehicle positions must be distinct")
    return pos


def candidate_positions(n_candidates: int, *, radius: float = 4.0, min_elevation: float = np.radians(20.0),
                        center: ArrayLike = (0.0, 0.0, 0.0)) -> NDArray[np.float64]:
    """Candidate vehicle positions on a hemisphere above the payload, in rings by elevation.

    The zenith is always a candidate; the other ``n_candidates - 1`` points lie on rings at
    equally spaced elevations from `min_elevation` up (the spacing chosen so that points are
    about as far apart along a ring as the rings are apart), allocated to the rings in
    proportion to their circumference, staggered in azimuth from ring to ring.

    Parameters
    ----------
    n_candidates : int
        Number of positions, ``>= 1``.
    radius : float, default 4.0
        Radius of the hemisphere, ``> 0``.
    min_elevation : float, default 20 degrees
        Elevation (radians) of the lowest ring, in ``[0, pi/2)``.
    center : (3,) float, default the origin
        Centre of the sphere (the payload's centre of mass by default).

    Returns
    -------
    positions : (n_candidates, 3) float
        Ring by ring from the lowest, the zenith last.

    Examples
    --------
    >>> p = candidate_positions(7, radius=2.0, min_elevation=0.0)
    >>> p.shape, p[-1].tolist()
    ((7, 3), [0.0, 0.0, 2.0])
    """
    n_candidates = check_int(n_candidates, "n_candidates", low=1)
    radius = check_real(radius, "radius", low=0.0, low_open=True)
    min_elevation = check_real(min_elevation, "min_elevation", low=0.0, high=np.pi / 2, high_open=True)
    center = as_float_array(center, "center", shape=(3,))
    zenith = np.array([[0.0, 0.0, 1.0]])
    if n_candidates == 1:
        return center + radius * zenith
    rest = n_candidates - 1
    span = np.pi / 2 - min_elevation
    step = np.sqrt(2 * np.pi * (1 - np.sin(min_elevation)) / rest)
    n_rings = int(min(rest, max(1, round(span / step))))
    elev = min_elevation + span * np.arange(n_rings) / n_rings
    weight = np.cos(elev)
    share = rest * weight / weight.sum()
    counts = np.floor(share).astype(int)
    counts[np.argsort(-(share - counts))[: rest - counts.sum()]] += 1
    if np.any(counts == 0):  # every ring gets a point: take from the fullest rings
        for empty in np.flatnonzero(counts == 0):
            counts[np.argmax(counts)] -= 1
            counts[empty] = 1
    rows = []
    for r, (e, c) in enumerate(zip(elev, counts)):
        az = 2 * np.pi * (np.arange(c) + 0.5 * (r % 2)) / c
        rows.append(np.column_stack([np.cos(e) * np.cos(az), np.cos(e) * np.sin(az), np.full(c, np.sin(e))]))
    rows.append(zenith)
    unit = np.vstack(rows)
    unit[np.abs(unit) < TOL.round_off] = 0.0
    return center + radius * unit


def elevation_angles(positions: ArrayLike, *, center: ArrayLike = (0.0, 0.0, 0.0)) -> NDArray[np.float64]:
    """Elevation angles (radians) of positions seen from `center`: ``atan2(z, hypot(x, y))``.

    Parameters
    ----------
    positions : (n, 3) float
    center : (3,) float, default the origin

    Returns
    -------
    elevations : (n,) float
        In ``[-pi/2, pi/2]``; ``pi/2`` is straight above.
    """
    pos = _as_positions(positions, distinct=False)
    d = pos - as_float_array(center, "center", shape=(3,))
    return np.arctan2(d[:, 2], np.hypot(d[:, 0], d[:, 1]))
