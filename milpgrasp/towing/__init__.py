"""Towing a payload with aerial vehicles (the paper's Section 8).

A vehicle hovering at position ``q`` is tied by ``R`` taut ropes to attachment points
``r_i`` of the payload (payload frame, origin at the payload's centre of mass). Rope ``i``
pulls the payload towards the vehicle along the unit direction

    f_i = (q - r_i) / ||q - r_i||,

and a unit tension in it applies the wrench (force, torque about the centre of mass)

    w_i = (f_i, r_i x f_i).

The paper prints the torque as ``f_i x r_i``; that is the negative of the moment of the
force about the centre of mass (the virtual power of a force ``f`` at ``r`` under an
angular velocity ``omega`` is ``f . (omega x r) = omega . (r x f)``), so this package uses
``r_i x f_i`` and its tests keep a check that fails on the printed sign.

With tensions ``t >= 0`` and a thrust budget of one per vehicle, the vehicle's wrench set
is (eq. 28-30)

    W = { sum_i t_i w_i : t >= 0, ||sum_i t_i f_i|| <= 1 }.

**Support function.** For a direction ``y`` with gains ``g_i = y . w_i`` and
``F = [f_1 .. f_R]``, ``h_W(y) = max { g^T t : t >= 0, ||F t|| <= 1 }``, which conic duality
turns into the distance from the origin to the polyhedron ``{u : F^T u >= g}`` in R^3.
:func:`rope_support` computes it exactly by enumerating active sets (``method="exact"``),
per entry by NNLS (``"nnls"``) or as a batched SOCP in Clarabel (``"conic"``, the
reference); :mod:`milpgrasp.towing.support` holds the derivation. The set is bounded
exactly when no non-zero ``t >= 0`` has ``F t = 0``.

**Taut configurations.** A configuration is *taut* when the vehicle is strictly above
every attachment point it is tied to, by a rope elevation angle
``asin(f_i . e_z) > min_rope_elevation`` (default 0): a hovering vehicle can keep such a
rope taut by pulling, while a vehicle level with or below a point could only hold it taut
by pulling down or sideways. Taut configurations have bounded wrench sets (every ``f_i``
has a positive vertical component). Anything else is refused with a ValueError.

**Selection.** Candidate positions lie on a hemisphere of radius ``rho`` about the centre
of mass (:func:`candidate_positions`, rings by elevation). The vehicles must supply the
load wrench ``w_load`` (:func:`load_wrench`: the weight ``m g`` lifted at the centre of
mass plus expected inertial loads) and resist disturbances around it. The natural norm is
the minimum-volume ellipsoid ``||A (w - center)|| <= 1`` of the expected disturbance
wrenches (:func:`disturbance_wrenches`: by default the load plus ``+-force_scale`` along
each force axis and ``+-torque_scale`` about each torque axis). In normalised coordinates
``x = A w`` a vehicle's set is ``A W`` with ``h_{A W}(y) = h_W(A^T y)``, i.e. the rope
wrenches become ``A w_i`` while the thrust budget ``||F t|| <= 1`` is unchanged, and the
centre is ``x_c = A center``. The table is ``support[j, i] = h_{A W_i}(y_j)`` with
``offset[j] = y_j . x_c`` and the metric is ``"qinf"`` (each vehicle has its own thrust
budget: a Minkowski sum). :func:`plan` builds it and selects ``k`` vehicles.

**Ties and cuts.** No rope can push down, so in the straight-down direction every vehicle's
support is 0 and every selection gets the same value (the weight over the downward
disturbance): for light loads that row caps every margin alike. :func:`plan` selects on the
rows that tell selections apart (:func:`indifferent_rows` dropped; an optimum of the reduced
table is an optimum of the full one) and re-evaluates on the full table. It then checks
exactly, without direction sampling, that the chosen vehicles can supply the load
(:func:`lift_capacity`); when they cannot, the dual direction separating the load from
their wrench sets is added to the table and the selection repeats.

All forces are in units of one vehicle's maximum thrust: ``k`` vehicles can never lift a
weight above ``k``.

The package, from the bottom layer up (each module imports only from those before it):

- :mod:`~milpgrasp.towing.positions`: candidate vehicle positions and their elevations;
- :mod:`~milpgrasp.towing.ropes`: attachment points, rope directions and rope wrenches;
- :mod:`~milpgrasp.towing.support`: the support function, three back ends;
- :mod:`~milpgrasp.towing.loads`: the load wrench, its disturbances, the exact lift capacity;
- :mod:`~milpgrasp.towing.problem`: the selection table and its :class:`TowingGeometry`;
- :mod:`~milpgrasp.towing.planner`: :func:`plan`, tie-breaks and cutting directions;
- :mod:`~milpgrasp.towing.plot`: pictures of arrangements.
"""

from .loads import disturbance_wrenches, lift_capacity, load_wrench
from .planner import LiftWarning, TowingPlan, indifferent_rows, plan, plan_from_problem
from .plot import plot_arrangements
from .positions import candidate_positions, elevation_angles
from .problem import TowingGeometry, towing_problem
from .ropes import LAYOUTS, attachment_points, rope_directions, rope_wrenches
from .support import SUPPORT_METHODS, rope_support, vehicle_support

__all__ = [
    "LiftWarning",
    "SUPPORT_METHODS",
    "LAYOUTS",
    "attachment_points",
    "rope_directions",
    "rope_wrenches",
    "rope_support",
    "vehicle_support",
    "candidate_positions",
    "elevation_angles",
    "load_wrench",
    "disturbance_wrenches",
    "lift_capacity",
    "TowingGeometry",
    "TowingPlan",
    "towing_problem",
    "plan",
    "plan_from_problem",
    "indifferent_rows",
    "plot_arrangements",
]
