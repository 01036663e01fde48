"""Choosing where the vehicles fly: selection on the table, tie-breaks and cutting directions.

No rope can push down, so in the straight-down direction every vehicle's support is 0 and
every selection gets the same value: for light loads that row caps every margin alike.
:func:`plan` selects on the rows that tell selections apart (:func:`indifferent_rows`
dropped; an optimum of the reduced table is an optimum of the full one) and re-evaluates on
the full table. It then checks exactly that the chosen vehicles can supply the load
(:func:`~milpgrasp.towing.lift_capacity`); when they cannot, the dual direction separating
the load from their wrench sets is added to the table and the selection repeats. A minimum
separation between vehicles (the table's conflicts) is kept through both steps.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .._validation import check_bool, check_int
from ..result import Status
from ..tolerances import TOL
from .loads import lift_capacity
from .positions import elevation_angles
from .problem import TowingGeometry, towing_problem
from .support import vehicle_support

if TYPE_CHECKING:
    from ..problem import SelectionProblem
    from ..result import SelectionResult

__all__ = ["LiftWarning", "TowingPlan", "plan", "plan_from_problem", "indifferent_rows"]


class LiftWarning(UserWarning):
    """The chosen vehicles cannot hold the load (negative margin or lift capacity below 1)."""


@dataclass(frozen=True)
class TowingPlan:
    """Where to fly: the answer of :func:`plan`.

    Attributes
    ----------
    result : SelectionResult
        The selection (``result.selected`` indexes the candidate positions).
    positions : (k, 3) float
        Chosen vehicle positions.
    elevations : (k,) float
        Their elevation angles (radians) about the payload's centre of mass.
    can_lift : bool
        ``result.margin >= 0`` (the sampled set reaches the disturbance centre) and
        ``lift_ratio >= 1`` (the exact check that the load wrench itself is reachable).
        False comes with a :class:`LiftWarning`.
    lift_ratio : float
        :func:`lift_capacity` of the chosen positions: the largest multiple of the load
        wrench they can supply (``inf`` for a zero load).
    n_cuts : int
        Directions added to the table by the refinement (see :func:`plan_from_problem`).
    problem : SelectionProblem
        The table (its ``geometry`` is a :class:`TowingGeometry`).
    """

    result: SelectionResult
    positions: NDArray[np.float64]
    elevations: NDArray[np.float64]
    can_lift: bool
    lift_ratio: float
    n_cuts: int
    problem: SelectionProblem = field(repr=False)

    @property
    def selected(self) -> NDArray[np.int64]:
        """Indices of the chosen candidate positions."""
        return self.result.selected

    @property
    def margin(self) -> float:
        """The selection's margin (negative when the load cannot be held)."""
        return self.result.margin

    @property
    def mean_elevation(self) -> float:
        """Mean elevation angle (radians) of the chosen positions."""
        return float(np.mean(self.elevations))

    @property
    def geometry(self) -> TowingGeometry:
        """The :class:`TowingGeometry` of the table."""
        return self.problem.geometry

    @property
    def closest_distance(self) -> float:
        """The smallest distance between two chosen vehicles (``inf`` for one vehicle)."""
        if len(self.positions) < 2:
            return float("inf")
        diff = self.positions[:, None, :] - self.positions[None, :, :]
        dist = np.sqrt((diff**2).sum(axis=2))
        return float(dist[np.triu_indices(len(self.positions), k=1)].min())

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dictionary."""
        g = self.geometry
        return {
            "result": self.result.to_dict(),
            "positions": self.positions.tolist(),
            "elevations_deg": np.degrees(self.elevations).tolist(),
            "mean_elevation_deg": float(np.degrees(self.mean_elevation)),
            "can_lift": bool(self.can_lift),
            "lift_ratio": None if not np.isfinite(self.lift_ratio) else float(self.lift_ratio),
            "load": g.load.tolist(),
            "attachment_points": g.points.tolist(),
            "n_candidates": int(g.positions.shape[0]),
            "n_directions": int(g.directions.shape[0]),
            "n_cuts": int(self.n_cuts),
            "min_separation": g.min_separation,
            "closest_distance": None if not np.isfinite(self.closest_distance) else self.closest_distance,
        }


def plan(payload_points: Any, n_vehicles: int, *, load: Any = 1.0, method: str = "saturate+polish",
         disturbances: Any = None, force_scale: float = 0.5, torque_scale: float = 0.5, positions: Any = None,
         n_candidates: int = 60, radius: float = 4.0, min_elevation: float = np.radians(20.0),
         directions: Any = 2, axis_directions: bool = True, support_method: str = "exact",
         min_rope_elevation: float = 0.0, payload_size: Any = None, min_separation: float | None = None,
         tie_break: bool = True, refine: int = 10, **solve_options: Any) -> TowingPlan:
    """Choose where ``n_vehicles`` vehicles should fly to carry a payload.

    Builds :func:`towing_problem` and selects with :func:`milpgrasp.solve`.

    Parameters
    ----------
    payload_points, n_vehicles, load, disturbances, force_scale, torque_scale, positions,
    n_candidates, radius, min_elevation, directions, axis_directions, support_method,
    min_rope_elevation, payload_size, min_separation :
        See :func:`towing_problem` (`min_separation`: no two chosen vehicles closer than
        this; every method honours it).
    method : str, default "saturate+polish"
        Any method of :func:`milpgrasp.methods`.
    tie_break, refine :
        See :func:`plan_from_problem`.
    **solve_options
        Passed to :func:`milpgrasp.solve` (e.g. ``time_limit``, ``rng``); a ``time_limit`` covers
        the whole plan, its refining rounds included.

    Returns
    -------
    TowingPlan
        ``can_lift`` is False (with a :class:`LiftWarning`) when the chosen set's margin is
        negative: no subset found holds the load.

    Examples
    --------
    >>> p = plan("corners", 3, load=1.0, n_candidates=12, directions=1, method="saturate")
    >>> p.positions.shape, p.can_lift
    ((3, 3), True)
    """
    problem = towing_problem(
        payload_points, n_vehicles, load=load, disturbances=disturbances, force_scale=force_scale,
        torque_scale=torque_scale, positions=positions, n_candidates=n_candidates, radius=radius,
        min_elevation=min_elevation, directions=directions, axis_directions=axis_directions,
        support_method=support_method,
        min_rope_elevation=min_rope_elevation, payload_size=payload_size, min_separation=min_separation,
    )
    return _plan(problem, method, tie_break, refine, solve_options, stacklevel=3)


def indifferent_rows(problem: SelectionProblem, *, tol: float = 1e-12) -> NDArray[np.bool_]:
    """Rows of the table on which every candidate has the same support.

    Such a direction contributes the same value ``k h_j - offset_j`` to every selection:
    it caps every margin alike but cannot tell selections apart. For towing these are
    the directions in which no rope can pull (straight down, ``h = 0`` for every
    vehicle): a downward disturbance larger than the payload's weight slackens every rope
    whatever the arrangement, which makes every light-load arrangement tie at the cap.

    Parameters
    ----------
    problem : SelectionProblem
    tol : float, default 1e-12
        Relative spread (``ptp / (1 + max |row|)``) below which a row counts as constant.

    Returns
    -------
    mask : (n_directions,) bool
    """
    h = problem.support
    spread = np.ptp(h, axis=1)
    return spread <= tol * (1.0 + np.abs(h).max(axis=1))


def _select_discriminating(problem: SelectionProblem, method: str, solve_options: dict[str, Any]) -> SelectionResult:
    """Solve on the rows that tell selections apart; report on the full table.

    Every optimum of the reduced table is an optimum of the full one (the dropped rows
    add the same cap ``c`` to every selection: ``min(c, m(S))`` is maximised wherever
    ``m(S)`` is), so this is a tie-break, not a change of objective. The margin is
    re-evaluated on the full table and a bound ``b`` of the reduced problem becomes
    ``min(b, c)``.
    """
    from ..problem import SelectionProblem
    from ..report import make_result
    from ..solvers import solve

    flat = indifferent_rows(problem)
    if not flat.any() or flat.all():
        return solve(problem, method=method, **solve_options)
    keep = ~flat
    reduced = SelectionProblem(problem.support[keep], problem.k, metric=problem.metric,
                               offset=problem.offset[keep], geometry=problem.geometry, conflicts=problem.conflicts)
    res = solve(reduced, method=method, **solve_options)
    full_values = problem.values(res.selected)
    cap = float(full_values[flat].min())
    bound = None if res.bound is None else min(float(res.bound), cap)
    history = [(t, min(a, cap), min(b, cap)) for t, a, b in res.history]
    note = f"solved on the {int(keep.sum())} of {problem.n_directions} directions that discriminate selections"
    return make_result(
        problem, res.selected, method=res.method, status=res.status, start_time=time.perf_counter() - res.wall_time,
        bound=bound, message=(res.message + "; " if res.message else "") + note, nodes=res.nodes, history=history,
    )


def _with_direction(problem: SelectionProblem, y: NDArray[np.float64]) -> SelectionProblem | None:
    """The towing problem with one more table row: the physical direction `y` (normalised)."""
    from dataclasses import replace

    from ..problem import SelectionProblem

    g = problem.geometry
    u = np.linalg.solve(g.A.T, y)  # h_{A W}(u) = h_W(A^T u) = h_W(y)
    u = u / np.linalg.norm(u)
    if np.max(g.directions @ u) > 1 - TOL.sampled_direction:
        return None  # already sampled: no progress possible
    row = vehicle_support(u[None, :], g.positions, g.points, A=g.A, min_rope_elevation=g.min_rope_elevation)
    geometry = replace(g, directions=np.vstack([g.directions, u]))
    return SelectionProblem(np.vstack([problem.support, row]), problem.k, metric=problem.metric,
                            offset=np.append(problem.offset, u @ g.x_c), geometry=geometry,
                            conflicts=problem.conflicts)


def plan_from_problem(problem: Any, *, method: str = "saturate+polish", tie_break: bool = True, refine: int = 10,
                      **solve_options: Any) -> TowingPlan:
    """Select on a towing problem built by :func:`towing_problem` and wrap it in a :class:`TowingPlan`.

    Parameters
    ----------
    problem : SelectionProblem
        From :func:`towing_problem`.
    method : str, default "saturate+polish"
    tie_break : bool, default True
        Solve on the rows that discriminate selections (:func:`indifferent_rows` dropped),
        re-evaluating the result on the full table. Without it, light loads tie at the
        cap set by the downward direction and the method returns any of the tied sets.
    refine : int, default 10
        Cutting-direction rounds: while the chosen set cannot supply the load exactly
        (:func:`lift_capacity` below 1) although the sampled margin says it can, add the
        dual direction that separates the load from the set to the table and select
        again, at most `refine` times. Each added row is one more direction of the sphere
        (the sampled margin can only fall towards the true one).
    **solve_options
        Passed to :func:`milpgrasp.solve`; a ``time_limit`` covers every refining round together.

    Returns
    -------
    TowingPlan
        Its ``problem`` is the (possibly refined) table the answer was selected on.
    """
    return _plan(problem, method, tie_break, refine, solve_options, stacklevel=3)


def _plan(problem: Any, method: str, tie_break: bool, refine: int, solve_options: dict[str, Any], *,
          stacklevel: int) -> TowingPlan:
    if not isinstance(getattr(problem, "geometry", None), TowingGeometry):
        raise TypeError("`problem` must be a SelectionProblem built by towing_problem (its geometry is TowingGeometry)")
    tie_break = check_bool(tie_break, "tie_break")
    refine = check_int(refine, "refine", low=0)
    n_cuts = 0
    # one time limit for the whole plan: each refining round gets what the earlier ones left
    time_limit = solve_options.get("time_limit")
    deadline = None if time_limit is None else time.perf_counter() + float(time_limit)
    while True:
        options = dict(solve_options)
        if deadline is not None:
            options["time_limit"] = max(deadline - time.perf_counter(), 1e-3)
        if tie_break:
            result = _select_discriminating(problem, method, options)
        else:
            from ..solvers import solve

            result = solve(problem, method=method, **options)
        g = problem.geometry
        pos = g.positions[result.selected]
        ratio, y = lift_capacity(pos, g.points, g.load, min_rope_elevation=g.min_rope_elevation,
                                 return_direction=True)
        if ratio >= 1.0 - TOL.lift or result.margin < 0 or n_cuts >= refine or y is None:
            break
        if result.status is Status.INTERRUPTED:  # Ctrl-C ends the planning, not only this round
            break
        if deadline is not None and time.perf_counter() >= deadline:  # no time left for another round
            break
        refined = _with_direction(problem, y)
        if refined is None:
            break
        problem = refined
        n_cuts += 1
    can_lift = bool(result.margin >= 0.0 and ratio >= 1.0 - TOL.lift)
    if not can_lift:
        warnings.warn(
            f"the chosen {problem.k} vehicles cannot hold the load: margin {result.margin:.4g} "
            f"(must be >= 0), lift capacity {ratio:.4g} x the load (must be >= 1), method {result.method!r}; "
            "use more vehicles or a lighter load",
            LiftWarning,
            stacklevel=stacklevel,
        )
    return TowingPlan(result=result, positions=pos, elevations=elevation_angles(pos), can_lift=can_lift,
                      lift_ratio=ratio, n_cuts=n_cuts, problem=problem)
