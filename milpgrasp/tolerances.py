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
    """

    feasibility: float = 1e-9
    integrality: float = 1e-6
    rank: float = 1e-9
    bound: float = 1e-7
    zero: float = 1e-12


TOL = Tolerances()
