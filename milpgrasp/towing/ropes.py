"""The payload's attachment points, the rope directions and the wrenches a rope applies.

A vehicle hovering at position ``q`` is tied by ``R`` taut ropes to attachment points
``r_i`` of the payload (payload frame, origin at the payload's centre of mass). Rope ``i``
pulls the payload towards the vehicle along the unit direction
``f_i = (q - r_i) / ||q - r_i||`` and a unit tension in it applies the wrench
``w_i = (f_i, r_i x f_i)`` (force, torque about the centre of mass; the paper prints
``f_i x r_i``, the opposite sign of the moment).

**Taut configurations.** A configuration is *taut* when the vehicle is strictly above
every attachment point it is tied to, by a rope elevation angle
``asin(f_i . e_z) > min_rope_elevation`` (default 0): a hovering vehicle can keep such a
rope taut by pulling, while a vehicle level with or below a point could only hold it taut
by pulling down or sideways. Taut configurations have bounded wrench sets (every ``f_i``
has a positive vertical component). Anything else is refused with a ValueError.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import as_float_array, check_choice, check_real
from ..tolerances import TOL
from .positions import _as_positions

__all__ = ["LAYOUTS", "attachment_points", "rope_directions", "rope_wrenches"]

LAYOUTS: tuple[str, ...] = ("corners", "center", "pair", "triangle")

_DEFAULT_SIZE = (2.0, 1.2, 0.8)


def attachment_points(layout: str = "corners", *, size: ArrayLike = _DEFAULT_SIZE) -> NDArray[np.float64]:
    """Attachment points on the top face of a box-shaped payload centred at its COM.

    Parameters
    ----------
    layout : {"corners", "center", "pair", "triangle"}, default "corners"
        ``"corners"``: the four top corners; ``"center"``: the centre of the top face (one
        rope per vehicle); ``"pair"``: the midpoints of the two short top edges;
        ``"triangle"``: three points, one at the middle of a long top edge and two at the
        opposite corners.
    size : (3,) float, default (2.0, 1.2, 0.8)
        Edge lengths of the box along x, y, z.

    Returns
    -------
    points : (R, 3) float
        Attachment points in the payload frame (origin at the centre of mass).

    Examples
    --------
    >>> attachment_points("pair", size=(2.0, 1.0, 1.0)).tolist()
    [[-1.0, 0.0, 0.5], [1.0, 0.0, 0.5]]
    """
    layout = check_choice(layout, "layout", LAYOUTS)
    size = as_float_array(size, "size", shape=(3,))
    if np.any(size <= 0):
        raise ValueError(f"`size` must hold three positive edge lengths, got {size.tolist()}")
    a, b, c = size / 2
    if layout == "corners":
        pts = [[-a, -b, c], [a, -b, c], [a, b, c], [-a, b, c]]
    elif layout == "center":
        pts = [[0.0, 0.0, c]]
    elif layout == "pair":
        pts = [[-a, 0.0, c], [a, 0.0, c]]
    else:
        pts = [[0.0, b, c], [-a, -b, c], [a, -b, c]]
    return np.array(pts, dtype=np.float64)


def _as_points(points: ArrayLike, name: str = "points") -> NDArray[np.float64]:
    pts = as_float_array(points, name, ndim=2)
    if pts.shape[1] != 3:
        raise ValueError(f"`{name}` must have shape (R, 3), got {pts.shape}")
    if pts.shape[0] == 0:
        raise ValueError(f"`{name}` must hold at least one attachment point (zero ropes), got shape {pts.shape}")
    return pts


def rope_directions(
    positions: ArrayLike, points: ArrayLike, *, min_rope_elevation: float = 0.0
) -> NDArray[np.float64]:
    """Unit rope directions ``f_i = (q - r_i) / ||q - r_i||`` for every vehicle and rope.

    Parameters
    ----------
    positions : (n_vehicles, 3) float
        Vehicle positions (a single ``(3,)`` position is accepted).
    points : (R, 3) float
        Attachment points, each tied by one rope to every vehicle.
    min_rope_elevation : float, default 0.0
        Smallest allowed rope elevation angle (radians) above the horizontal. A rope at or
        below it is slack: the vehicle is not strictly above that attachment point.

    Returns
    -------
    forces : (n_vehicles, 3, R) float
        Column ``i`` of ``forces[v]`` is the unit pull of rope ``i`` of vehicle ``v``.

    Raises
    ------
    ValueError
        When a vehicle coincides with an attachment point or some rope is slack.
    """
    pos = _as_positions(positions, distinct=False)
    pts = _as_points(points)
    min_rope_elevation = check_real(min_rope_elevation, "min_rope_elevation", low=0.0, high=np.pi / 2, high_open=True)
    d = pos[:, None, :] - pts[None, :, :]  # (n, R, 3)
    length = np.linalg.norm(d, axis=2)
    scale = max(1.0, float(np.abs(pos).max()), float(np.abs(pts).max()))
    if np.any(length <= TOL.coincident_points * scale):
        v, i = np.argwhere(length <= TOL.coincident_points * scale)[0]
        raise ValueError(f"`positions` row {v} coincides with attachment point {i} of `points`: the rope has no direction")
    f = d / length[:, :, None]
    sin_min = np.sin(min_rope_elevation)
    slack = f[:, :, 2] <= sin_min + TOL.slack_rope
    if np.any(slack):
        v, i = np.argwhere(slack)[0]
        elev = np.degrees(np.arcsin(np.clip(f[v, i, 2], -1, 1)))
        raise ValueError(
            f"`positions` row {v} {pos[v].tolist()} is slack: rope {i} to attachment point {pts[i].tolist()} "
            f"rises at {elev:.3g} deg, not above `min_rope_elevation`={np.degrees(min_rope_elevation):.3g} deg "
            "(a vehicle must be strictly above every attachment point it is tied to)"
        )
    return np.ascontiguousarray(f.transpose(0, 2, 1))


def rope_wrenches(
    positions: ArrayLike, points: ArrayLike, *, min_rope_elevation: float = 0.0
) -> NDArray[np.float64]:
    """Wrenches per unit tension ``w_i = (f_i, r_i x f_i)`` about the centre of mass.

    Parameters
    ----------
    positions : (n_vehicles, 3) float
    points : (R, 3) float
    min_rope_elevation : float, default 0.0
        See :func:`rope_directions`.

    Returns
    -------
    wrenches : (n_vehicles, 6, R) float
        Column ``i`` of ``wrenches[v]`` is ``(f_i, r_i x f_i)`` (force then torque). The
        paper prints ``f_i x r_i``, the opposite sign of the moment.

    Examples
    --------
    >>> w = rope_wrenches([[1.0, 0.0, 5.0]], [[1.0, 0.0, 0.0]])
    >>> w[0, :, 0].round(6).tolist()
    [0.0, 0.0, 1.0, 0.0, -1.0, 0.0]
    """
    pts = _as_points(points)
    f = rope_directions(positions, pts, min_rope_elevation=min_rope_elevation)  # (n, 3, R)
    torque = np.cross(pts[None, :, :], f.transpose(0, 2, 1)).transpose(0, 2, 1)
    return np.concatenate([f, torque], axis=1)
