"""What the vehicles must carry: the load wrench, its expected disturbances and the lift capacity.

The load wrench (:func:`load_wrench`) is the weight ``m g`` lifted at the centre of mass
plus expected inertial loads; :func:`disturbance_wrenches` surrounds it with the default
expected disturbances; :func:`lift_capacity` checks exactly, with a conic programme and no
direction sampling, how large a multiple of the load a set of vehicles can supply.

All forces are in units of one vehicle's maximum thrust.
"""

from __future__ import annotations

from typing import Literal, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import as_float_array, check_bool, check_real
from ..tolerances import TOL
from .ropes import rope_wrenches

__all__ = ["load_wrench", "disturbance_wrenches", "lift_capacity"]


def load_wrench(weight: float, *, acceleration: ArrayLike | None = None, torque: ArrayLike | None = None) -> NDArray[np.float64]:
    """The wrench the vehicles must apply to carry the payload: lift plus inertial loads.

    Parameters
    ----------
    weight : float
        The payload's weight ``m g`` in units of one vehicle's maximum thrust, ``>= 0``.
    acceleration : (3,) float, optional
        Expected acceleration of the payload in units of ``g``; the vehicles then apply
        ``weight * (e_z + acceleration)``.
    torque : (3,) float, optional
        Expected torque about the centre of mass (e.g. ``I alpha`` for an angular
        acceleration), in thrust x length units.

    Returns
    -------
    wrench : (6,) float
        ``(force, torque)`` about the centre of mass; gravity acts at the centre of mass, so
        it adds no torque.

    Examples
    --------
    >>> load_wrench(2.0, acceleration=[0.1, 0.0, 0.0]).tolist()
    [0.2, 0.0, 2.0, 0.0, 0.0, 0.0]
    """
    weight = check_real(weight, "weight", low=0.0)
    acc = np.zeros(3) if acceleration is None else as_float_array(acceleration, "acceleration", shape=(3,))
    tau = np.zeros(3) if torque is None else as_float_array(torque, "torque", shape=(3,))
    force = weight * (np.array([0.0, 0.0, 1.0]) + acc)
    return np.concatenate([force, tau])


def _as_load(load: ArrayLike) -> NDArray[np.float64]:
    if np.ndim(load) == 0:
        if isinstance(load, (bool, np.bool_)) or not isinstance(load, (int, float, np.integer, np.floating)):
            raise TypeError(f"`load` must be a weight (float) or a (6,) wrench, got {type(load).__name__} {load!r}")
        if not np.isfinite(load) or load < 0:
            raise ValueError(f"`load` as a weight must be a finite number >= 0, got {load!r}")
        return load_wrench(float(load))
    return as_float_array(load, "load", shape=(6,))


#: The largest load, in units of the smaller expected disturbance, whose disturbances the float64 ellipsoid
#: fit still tells apart (1e12 failed, 1e11 was planned): a factor of 100 to spare.
_LOAD_OVER_DISTURBANCE = 1e9


def disturbance_wrenches(load: ArrayLike, *, force_scale: float = 0.5, torque_scale: float = 0.5) -> NDArray[np.float64]:
    """The default set of expected disturbance wrenches around the load.

    The load wrench plus ``+-force_scale`` along each force axis and ``+-torque_scale``
    about each torque axis (13 wrenches). Their minimum-volume ellipsoid is the
    axis-aligned ellipsoid centred at the load with semi-axes ``force_scale`` (forces) and
    ``torque_scale`` (torques).

    Parameters
    ----------
    load : float or (6,) float
        A weight (see :func:`load_wrench`) or the load wrench itself.
    force_scale : float, default 0.5
        Expected force disturbance, in units of one vehicle's thrust, ``> 0``.
    torque_scale : float, default 0.5
        Expected torque disturbance (thrust x length), ``> 0``.

    Returns
    -------
    wrenches : (13, 6) float
        The load first.
    """
    w = _as_load(load)
    force_scale = check_real(force_scale, "force_scale", low=0.0, low_open=True)
    torque_scale = check_real(torque_scale, "torque_scale", low=0.0, low_open=True)
    # the disturbances are the load's neighbours: where the load is so large against them that rounding
    # swallows them (a load 1e12 times the disturbance: "all points coincide" from the ellipsoid), refuse it
    size, most = float(np.abs(w).max()), _LOAD_OVER_DISTURBANCE * min(force_scale, torque_scale)
    if size > most:
        raise ValueError(f"`load` {size:.3g} is too large against the expected disturbances (`force_scale` "
                         f"{force_scale:g}, `torque_scale` {torque_scale:g}): at most {most:.3g}, "
                         f"{_LOAD_OVER_DISTURBANCE:g} times the smaller (give the load in vehicle-thrust units, or "
                         "larger disturbances)")
    steps = np.diag([force_scale] * 3 + [torque_scale] * 3)
    return np.vstack([w, w + steps, w - steps])


@overload
def lift_capacity(positions: ArrayLike, points: ArrayLike, load: ArrayLike, *, min_rope_elevation: float = ...,
                  tol: float = ..., return_direction: Literal[False] = ...) -> float: ...
@overload
def lift_capacity(positions: ArrayLike, points: ArrayLike, load: ArrayLike, *, min_rope_elevation: float = ...,
                  tol: float = ..., return_direction: Literal[True]) -> tuple[float, NDArray[np.float64] | None]: ...
@overload
def lift_capacity(positions: ArrayLike, points: ArrayLike, load: ArrayLike, *, min_rope_elevation: float = ...,
                  tol: float = ..., return_direction: bool = ...) -> float | tuple[float, NDArray[np.float64] | None]: ...
def lift_capacity(positions: ArrayLike, points: ArrayLike, load: ArrayLike, *, min_rope_elevation: float = 0.0,
                  tol: float = 1e-9, return_direction: bool = False) -> float | tuple[float, NDArray[np.float64] | None]:
    """The largest multiple of the load wrench that the vehicles can supply together (exact).

    Solves ``max s`` such that ``sum_v W_v t_v = s * load`` with ``t_v >= 0`` and
    ``||F_v t_v|| <= 1`` for every vehicle (a second-order cone programme in Clarabel; no
    direction sampling). The vehicles can hold the load when the value is at least 1.

    Parameters
    ----------
    positions : (k, 3) float
        Vehicle positions.
    points : (R, 3) float
        Attachment points.
    load : float or (6,) float
        A weight (:func:`load_wrench`) or the load wrench.
    min_rope_elevation : float, default 0.0
        See :func:`rope_directions`.
    tol : float, default 1e-9
        Clarabel's gap and feasibility tolerances.
    return_direction : bool, default False
        Also return the dual direction ``y`` (physical wrench coordinates, scaled to
        ``y . load = 1``) that certifies the value: ``sum_v h_{W_v}(y) = capacity``. When the
        capacity is below 1 it separates the load from what the vehicles can supply.

    Returns
    -------
    capacity : float
        ``inf`` for a zero load; 0 when no positive multiple of the load is reachable.
    direction : (6,) float
        Only with `return_direction` (None for a zero load).

    Examples
    --------
    Two vehicles symmetric about one rope point each pull ``3.5 / sqrt(13.25)`` upwards:

    >>> round(lift_capacity([[1, 0, 4.0], [-1, 0, 4.0]], [[0, 0, 0.5]], 1.0), 6)
    1.923048
    """
    import clarabel
    import scipy.sparse as sp

    w_load = _as_load(load)
    tol = check_real(tol, "tol", low=0.0, low_open=True)
    w = rope_wrenches(positions, points, min_rope_elevation=min_rope_elevation)  # (k, 6, R)
    return_direction = check_bool(return_direction, "return_direction")
    if np.linalg.norm(w_load) == 0.0:
        return (float("inf"), None) if return_direction else float("inf")
    k, _, n_ropes = w.shape
    nt = k * n_ropes
    # variables (t_1 .. t_k, s); rows: 6 equalities, nt + 1 sign rows, k SOC(4) blocks
    eq = np.hstack([w.transpose(1, 0, 2).reshape(6, nt), -w_load[:, None]])
    sign = -np.eye(nt + 1)
    soc = np.zeros((4 * k, nt + 1))
    for v in range(k):
        soc[4 * v + 1 : 4 * v + 4, v * n_ropes : (v + 1) * n_ropes] = -w[v, :3, :]
    a_mat = sp.csc_matrix(np.vstack([eq, sign, soc]))
    b = np.zeros(a_mat.shape[0])
    b[6 + nt + 1 + 4 * np.arange(k)] = 1.0
    q = np.zeros(nt + 1)
    q[-1] = -1.0
    cones = [clarabel.ZeroConeT(6), clarabel.NonnegativeConeT(nt + 1)] + [clarabel.SecondOrderConeT(4)] * k
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = tol
    settings.tol_gap_rel = tol
    settings.tol_feas = tol
    sol = clarabel.DefaultSolver(sp.csc_matrix((nt + 1, nt + 1)), q, a_mat, b, cones, settings).solve()
    status = str(sol.status)
    if status not in ("Solved", "AlmostSolved"):
        raise RuntimeError(f"Clarabel did not solve the lift-capacity programme: status {status}")
    ratio = max(float(sol.x[-1]), 0.0)
    if not return_direction:
        return ratio
    # The multiplier of the 6 equalities is the gauge-dual direction: ratio = min over y with
    # y . load = 1 of sum_v h_{W_v}(y); scale it so that y . load = 1.
    y = -np.asarray(sol.z[:6], dtype=np.float64)
    dot = float(y @ w_load)
    if abs(dot) > TOL.zero:
        y = y / dot
    return ratio, y
