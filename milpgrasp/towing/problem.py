"""The towing selection table: a :class:`~milpgrasp.SelectionProblem` over candidate positions.

The natural norm is the minimum-volume ellipsoid ``||A (w - center)|| <= 1`` of the
expected disturbance wrenches. In normalised coordinates ``x = A w`` a vehicle's set is
``A W`` with ``h_{A W}(y) = h_W(A^T y)``, and the centre is ``x_c = A center``. The table
is ``support[j, i] = h_{A W_i}(y_j)`` with ``offset[j] = y_j . x_c`` and the metric is
``"qinf"`` (each vehicle has its own thrust budget: a Minkowski sum).

With a minimum separation ``d`` the pairs of candidate positions closer than ``d`` are
the problem's conflicts (:attr:`SelectionProblem.conflicts`): no two vehicles of a plan
are then closer than ``d``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import as_float_array, check_bool, check_int, check_real
from ..tolerances import TOL
from .loads import _as_load, disturbance_wrenches
from .positions import _as_positions, candidate_positions, elevation_angles
from .ropes import _DEFAULT_SIZE, _as_points, attachment_points
from .support import vehicle_support

if TYPE_CHECKING:
    from ..problem import SelectionProblem

__all__ = ["TowingGeometry", "towing_problem", "separation_conflicts"]


@dataclass(frozen=True)
class TowingGeometry:
    """Where a towing table came from (kept on ``SelectionProblem.geometry``).

    Attributes
    ----------
    points : (R, 3) float
        Attachment points (payload frame, origin at the centre of mass).
    positions : (n_candidates, 3) float
        Candidate vehicle positions.
    directions : (n_directions, 6) float
        Unit directions of the table (normalised wrench coordinates).
    A : (6, 6) float
        Shape matrix of the natural norm, ``x = A w``.
    center : (6,) float
        Centre of the disturbance ellipsoid (physical wrench), ``||A (w - center)|| <= 1``.
    load : (6,) float
        The load wrench the vehicles must supply.
    disturbances : (n_disturbances, 6) float
        The expected disturbance wrenches the ellipsoid encloses.
    payload_size : (3,) float or None
        Edge lengths of the payload box (for pictures), None when unknown.
    min_rope_elevation : float
        The taut-rope threshold used (radians).
    min_separation : float or None
        The minimum distance between two vehicles the table's conflicts enforce (None:
        no minimum).
    """

    points: NDArray[np.float64]
    positions: NDArray[np.float64]
    directions: NDArray[np.float64]
    A: NDArray[np.float64]
    center: NDArray[np.float64]
    load: NDArray[np.float64]
    disturbances: NDArray[np.float64]
    payload_size: NDArray[np.float64] | None = None
    min_rope_elevation: float = 0.0
    min_separation: float | None = None

    @property
    def x_c(self) -> NDArray[np.float64]:
        """The disturbance centre in normalised coordinates, ``A @ center``."""
        return self.A @ self.center

    @property
    def elevations(self) -> NDArray[np.float64]:
        """Elevation angles (radians) of the candidate positions about the centre of mass."""
        return elevation_angles(self.positions)


def separation_conflicts(positions: ArrayLike, min_separation: float) -> NDArray[np.int64]:
    """The pairs of `positions` closer than `min_separation`: ``(m, 2)`` int, ``i < j``.

    Parameters
    ----------
    positions : (n, 3) float
    min_separation : float
        A distance ``>= 0``; pairs at exactly this distance are allowed.

    Examples
    --------
    >>> separation_conflicts([[0, 0, 1], [0.5, 0, 1], [3, 0, 1]], 1.0).tolist()
    [[0, 1]]
    """
    pos = as_float_array(positions, "positions", shape=(None, 3))
    d = check_min_separation(min_separation)
    diff = pos[:, None, :] - pos[None, :, :]
    dist = np.sqrt((diff**2).sum(axis=2))
    i, j = np.nonzero(np.triu(dist < d, k=1))
    return np.stack([i, j], axis=1).astype(np.int64).reshape(-1, 2)


def check_min_separation(min_separation: object) -> float:
    """`min_separation` as a float: finite and non-negative (ValueError/TypeError otherwise)."""
    value = check_real(min_separation, "min_separation", low=0.0)
    if not np.isfinite(value):
        raise ValueError(f"`min_separation` must be finite, got {min_separation!r}")
    return float(value)


def towing_problem(payload_points: ArrayLike | str, n_vehicles: int, *, load: ArrayLike = 1.0,
                   disturbances: ArrayLike | None = None, force_scale: float = 0.5, torque_scale: float = 0.5,
                   positions: ArrayLike | None = None, n_candidates: int = 60, radius: float = 4.0,
                   min_elevation: float = np.radians(20.0), directions: int | ArrayLike = 2,
                   axis_directions: bool = True, support_method: str = "exact", min_rope_elevation: float = 0.0,
                   payload_size: ArrayLike | None = None, min_separation: float | None = None) -> SelectionProblem:
    """The towing :class:`~milpgrasp.SelectionProblem`: choose ``n_vehicles`` positions.

    Parameters
    ----------
    payload_points : (R, 3) float or str
        Attachment points, or a layout name of :func:`attachment_points` (then
        `payload_size` gives the box, default (2.0, 1.2, 0.8)).
    n_vehicles : int
        Number of vehicles ``k`` to place.
    load : float or (6,) float, default 1.0
        The payload's weight in units of one vehicle's thrust, or the load wrench
        (:func:`load_wrench`).
    disturbances : (n_disturbances, 6) float, optional
        Expected disturbance wrenches; by default :func:`disturbance_wrenches` of the load.
    force_scale, torque_scale : float, default 0.5
        Sizes of the default disturbances (ignored with explicit `disturbances`).
    positions : (n_candidates, 3) float, optional
        Candidate positions; by default :func:`candidate_positions` with `n_candidates`,
        `radius` and `min_elevation`.
    n_candidates : int, default 60
    radius : float, default 4.0
    min_elevation : float, default 20 degrees (radians)
    directions : int or (n_directions, 6) float, default 2
        A grid resolution for :func:`milpgrasp.sphere_directions` (2 gives 384
        directions, 3 gives 2916) or explicit directions.
    axis_directions : bool, default True
        Append the 12 coordinate directions ``+-e_i`` (those not already sampled). The
        cell-centred grid misses them for ``n >= 2``
        (its nearest direction to ``e_z`` is 48 degrees away for ``n = 2``), and ``+e_z``
        is the direction that decides whether the vehicles can lift the load at all.
    support_method : {"exact", "nnls", "conic"}, default "exact"
        How the table is computed (:func:`rope_support`).
    min_rope_elevation : float, default 0.0
        See :func:`rope_directions`.
    payload_size : (3,) float, optional
        Edge lengths of the payload box, for layouts and pictures.
    min_separation : float, optional
        No two vehicles closer than this (same units as `radius`): the pairs of candidate
        positions closer than it become the problem's conflicts
        (:func:`separation_conflicts`). None (default) or 0: no minimum.

    Returns
    -------
    SelectionProblem
        Metric ``"qinf"``, ``support[j, i] = h_{A W_i}(y_j)``, ``offset[j] = y_j . A center``,
        ``geometry`` a :class:`TowingGeometry` and, with `min_separation`, ``conflicts``.
    """
    from ..ellipsoid import min_volume_ellipsoid
    from ..problem import SelectionProblem
    from ..sphere import as_directions

    if isinstance(payload_points, str):
        size = np.array(_DEFAULT_SIZE if payload_size is None else payload_size, dtype=float)
        pts = attachment_points(payload_points, size=size)
        payload_size = size
    else:
        pts = _as_points(payload_points, "payload_points")
        if payload_size is not None:
            payload_size = as_float_array(payload_size, "payload_size", shape=(3,))
    if positions is None:
        positions = candidate_positions(n_candidates, radius=radius, min_elevation=min_elevation)
    pos = _as_positions(positions, "positions")
    n_vehicles = check_int(n_vehicles, "n_vehicles", low=1, high=pos.shape[0])
    conflicts = None
    if min_separation is not None:
        min_separation = check_min_separation(min_separation)
        conflicts = separation_conflicts(pos, min_separation)
    w_load = _as_load(load)
    if disturbances is None:
        dist = disturbance_wrenches(w_load, force_scale=force_scale, torque_scale=torque_scale)
    else:
        dist = as_float_array(disturbances, "disturbances", shape=(None, 6))
        if dist.shape[0] < 7:
            raise ValueError(
                f"`disturbances` must hold at least 7 wrenches spanning the 6-D wrench space, got {dist.shape[0]}"
            )
    A, center = min_volume_ellipsoid(dist)
    y = as_directions(directions, 6, name="directions")
    if check_bool(axis_directions, "axis_directions"):
        axes = np.vstack([np.eye(6), -np.eye(6)])
        missing = (y @ axes.T).max(axis=0) < 1 - TOL.sampled_direction
        y = np.vstack([y, axes[missing]])
    support = vehicle_support(y, pos, pts, A=A, method=support_method, min_rope_elevation=min_rope_elevation)
    offset = y @ (A @ center)
    geometry = TowingGeometry(
        points=pts, positions=pos, directions=y, A=np.asarray(A), center=np.asarray(center), load=w_load,
        disturbances=dist, payload_size=payload_size, min_rope_elevation=float(min_rope_elevation),
        min_separation=min_separation,
    )
    return SelectionProblem(support, n_vehicles, metric="qinf", offset=offset, geometry=geometry,
                            conflicts=conflicts)
