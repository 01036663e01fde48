"""milpgrasp: choose where to touch an object so that it is held as securely as possible.

Contact selection for grasping, fixturing and towing, after Schulman, Goldberg and
Abbeel, *Grasping and Fixturing as Submodular Coverage Problems* (ISRR 2011), with the
paper's errata corrected (see ``docs/errata.md``).

Every solver takes a :class:`SelectionProblem` (a support table of shape
``(n_directions, n_candidates)``, an offset, ``k`` and a metric) and returns a
:class:`SelectionResult`. Geometric front ends (meshes, polygons, towing vehicles)
produce the table.

The public names are loaded lazily, so that ``import milpgrasp`` stays cheap and the
heavy modelling layers (cvxpy, pyomo) are imported only when used.
"""

from importlib import import_module

from . import _logging  # noqa: F401  (the package logger and its NullHandler)

__version__ = "0.1.0"

# public name -> module that defines it
_LAZY = {
    # directions and the natural norm
    "sphere_directions": "milpgrasp.sphere",
    "covering_angle": "milpgrasp.sphere",
    "random_directions": "milpgrasp.sphere",
    "fibonacci_directions": "milpgrasp.sphere",
    "min_volume_ellipsoid": "milpgrasp.ellipsoid",
    "as_directions": "milpgrasp.sphere",
    # friction models
    "Frictionless": "milpgrasp.friction",
    "Coulomb": "milpgrasp.friction",
    "PyramidFriction": "milpgrasp.friction",
    "SoftFinger": "milpgrasp.friction",
    "friction_model": "milpgrasp.friction",
    # quality metrics
    "quality": "milpgrasp.metrics",
    "certified_quality": "milpgrasp.metrics",
    "quality_report": "milpgrasp.metrics",
    "QualityReport": "milpgrasp.metrics",
    "true_quality": "milpgrasp.oracle",
    "exact_quality": "milpgrasp.report",
    "TrueQuality": "milpgrasp.oracle",
    "OracleLimitWarning": "milpgrasp.oracle",
    # scoring given grasps, robustness
    "score_grasps": "milpgrasp.scoring",
    "GraspScores": "milpgrasp.scoring",
    "robust_quality": "milpgrasp.robust",
    "RobustScores": "milpgrasp.robust",
    "critical_mu": "milpgrasp.robust",
    "robust_problem": "milpgrasp.robust",
    # objects and contacts
    "RigidObject": "milpgrasp.objects",
    "load_object": "milpgrasp.objects",
    "planar_object": "milpgrasp.objects",
    "bundled_models": "milpgrasp.objects",
    "mesh_object": "milpgrasp.objects",
    "MeshWarning": "milpgrasp.objects",
    "PointCloudWarning": "milpgrasp.objects",
    "point_cloud_object": "milpgrasp.objects",
    "ContactSet": "milpgrasp.contacts",
    "sample_contacts": "milpgrasp.contacts",
    # the table and the solvers
    "SelectionProblem": "milpgrasp.problem",
    "ProblemGeometry": "milpgrasp.problem",
    "plot_selection": "milpgrasp.plotting",
    "Status": "milpgrasp.result",
    "SelectionResult": "milpgrasp.result",
    "Tolerances": "milpgrasp.tolerances",
    "solve": "milpgrasp.solvers",
    "methods": "milpgrasp.solvers",
    "problem_from_model": "milpgrasp.instances",
    # subpackages and modules
    "metrics": "milpgrasp.metrics",
    "modeling": "milpgrasp.modeling",
    "towing": "milpgrasp.towing",
    "sweeps": "milpgrasp.sweeps",
    "figures": "milpgrasp.figures",
}

__all__ = sorted(_LAZY) + ["__version__"]


def __getattr__(name):
    try:
        module_name = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'milpgrasp' has no attribute {name!r}") from None
    module = import_module(module_name)
    value = module if module_name.rsplit(".", 1)[-1] == name else getattr(module, name)
    globals()[name] = value
    return value


def __dir__():
    return __all__
