"""Numerical tolerances, in one place."""

from dataclasses import dataclass

__all__ = ["Tolerances", "TOL"]


@dataclass(frozen=True)
class Tolerances:
    """Tolerances shared by the geometry and the solvers.

    Attributes
    ----------
    feasibility : float
        Slack allowed on a linear constraint (LP/MILP rows, ellipsoid containment).
    integrality : float
        Distance from 0 or 1 below which an LP value counts as integral.
    rank : float
        Relative singular-value threshold below which a wrench set is rank deficient.
    bound : float
        Absolute slack allowed when comparing a reported bound with a re-evaluated value.
    zero : float
        Values with absolute value below this are treated as zero.
    coincident_points : float
        Towing: relative distance (to ``max(1, largest coordinate)``) at or below which two
        vehicle positions, or a vehicle and an attachment point, coincide.
    slack_rope : float
        Towing: margin above ``sin(min_rope_elevation)`` that a rope direction's vertical
        component must exceed for the rope to count as taut.
    unit_rope : float
        Towing: largest allowed deviation of a rope direction's norm from 1.
    support_feasibility : float
        Towing: relative slack (times ``1 + max |g|``) on ``F^T u >= g`` in the exact
        enumeration of the support function.
    support_rank : float
        Towing: smallest singular value of a usable active set of unit rope directions in
        the exact enumeration.
    ldp_residual : float
        Towing: residual norm of the Lawson-Hanson NNLS at or below which the
        least-distance constraints are inconsistent (the wrench set is unbounded).
    round_off : float
        Towing: coordinates of unit candidate positions below this are set to exactly 0
        (``cos(pi / 2)`` leaves about 6e-17).
    sampled_direction : float
        Towing: a unit direction whose cosine with a direction of the table exceeds
        ``1 - sampled_direction`` is already sampled (axis and cutting directions).
    lift : float
        Towing: a lift capacity of at least ``1 - lift`` times the load holds the load.
    """

    feasibility: float = 1e-9
    integrality: float = 1e-6
    rank: float = 1e-9
    bound: float = 1e-7
    zero: float = 1e-12
    coincident_points: float = 1e-12
    slack_rope: float = 1e-12
    unit_rope: float = 1e-9
    support_feasibility: float = 1e-9
    support_rank: float = 1e-9
    ldp_residual: float = 1e-12
    round_off: float = 1e-15
    sampled_direction: float = 1e-12
    lift: float = 1e-7


TOL = Tolerances()
