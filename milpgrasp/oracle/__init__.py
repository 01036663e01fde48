"""The true quality of a selected set: the minimum over the whole sphere, with the worst direction.

For a selected set ``S`` with wrench sets ``W_i`` (each containing the origin) and the
disturbance centre ``x_c``, the per-direction objective is

    ``phi(y) = agg_{i in S} h_{W_i}(y) - y . x_c``,   ``agg`` = sum (``"qinf"``) or max (``"q1"``),

the support function of ``K - x_c`` with ``K`` the Minkowski sum of the ``W_i`` (Q∞) or the hull
of the origin and the ``W_i`` (Q1). The *true margin* is ``min_{|y| = 1} phi(y)``; a table of
sampled directions only ever gives an upper bound on it. Two facts make it computable:

* when ``x_c`` lies inside ``K`` the minimum is the distance from ``x_c`` to the boundary, attained
  at a facet normal of ``K``; for polytopes this is a finite search (facet enumeration), or a
  branch-and-bound over cones of directions whose per-cell bound is a linear programme;
* when ``x_c`` lies outside, the minimum is ``-dist(x_c, K)``, attained at the unit vector from
  the nearest point of ``K`` to ``x_c``: a convex (second-order cone) projection, for polytopes
  and Coulomb or soft-finger cones alike. Any feasible point of ``K`` gives a lower bound and the
  exact ``phi`` at the direction it defines an upper bound, so the answer is a certified bracket.

Methods (:attr:`TrueQuality.method`):

``"facets"``
    Q∞ of polytopes with known edges: every facet of a Minkowski sum is orthogonal to
    ``dim - 1`` independent edge directions of the summands, so ``phi`` at the normals of all
    ``(dim-1)``-subsets of edge directions (both signs) contains its minimum. Used while the
    number of subsets is moderate.
``"hull"``
    Q1 of polytopes: the facets of ``ConvexHull(0, vertices)`` (Qhull).
``"cells"``
    Branch-and-bound over the faces of the cube ``[-1, 1]^dim``: a cell is a box on one face, a
    polyhedral cone of directions; on it ``min phi(y) / |y|`` is bounded below by the convex
    programme ``min phi(y)`` subject to ``D(y) = 1`` with ``D`` a linear over-estimate of ``|y|``
    on the cone (an under-estimate for negative values): a linear programme for polytopes
    (HiGHS), a second-order cone programme for Coulomb and soft-finger cones (Clarabel,
    :mod:`.cones`). Any point ``x`` of ``K - x_c`` gives ``phi(y) >= x . y``, whose minimum over
    a cell is exact at its corners where positive: the supporting points found so far (the
    cone programmes' dual points) bound most cells without a programme. The programmes'
    minimisers, normalised, give upper bounds; cells are split until the bounds meet to
    ``1e-9`` (polytopes) or ``rel_tol`` of the value (cones).
``"projection"``
    ``x_c`` outside (or on the boundary of) ``K``: the projection described above.
``"inner"``
    The former method for cones (only on request, ``set_true_quality(..., method="inner")``):
    ``phi`` of polytopes inscribed in the cones is below the true ``phi`` everywhere, so its exact
    minimum is a lower bound, and the true ``phi`` at its minimiser an upper bound; the
    inscribed polytopes are refined at the current worst direction until the bracket is
    narrower than ``rel_tol`` of the value, or the effort runs out.

What a wrench set is comes from its friction model (:meth:`milpgrasp.friction.FrictionModel.wrench_sets`):
a new model is one class in :mod:`milpgrasp.friction`. An effort limit (`time_limit`,
`max_cells`) leaves a certified bracket, flagged by :attr:`TrueQuality.limited`, the message
and an :class:`OracleLimitWarning`; :attr:`TrueQuality.quality` is always the certified lower end.

The table rows of new directions are ``friction.support(bases, y)`` with offsets ``y . x_c``
(:func:`direction_rows`), so a solver can append the worst directions of a set as lazy rows.
"""

from ..problem import direction_rows
from .api import set_true_quality, true_quality, worst_directions
from .result import OracleLimitWarning, TrueQuality

__all__ = ["TrueQuality", "OracleLimitWarning", "true_quality", "set_true_quality", "worst_directions",
           "direction_rows"]
