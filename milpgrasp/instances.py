"""From a model to a :class:`~milpgrasp.SelectionProblem`: the one builder of named instances.

A *model* is the name of a bundled mesh (:func:`milpgrasp.bundled_models`), a mesh file,
a :class:`~milpgrasp.RigidObject` already loaded, or the synthetic ``"random-table"``.
:func:`problem_from_model` loads the mesh (:func:`milpgrasp.load_object`), samples the
candidate contacts (:func:`milpgrasp.sample_contacts`) and builds the support table
(:meth:`SelectionProblem.from_contacts`); ``milpgrasp select``, the sweeps
(:mod:`milpgrasp.sweeps`), the figures and the repository's ``benchmarks/`` all build their
instances through it, so that one set of settings means one table everywhere.

The model ``"random-table"`` needs no mesh: ``n_candidates`` random frictionless 6-D
wrenches (standard normal) against as many random unit directions as the direction grid of
the given resolution has, with the support ``max(0, y . w)``; a gravity magnitude ``g``
shifts the disturbance centre by ``g`` along +z force (the contacts must push up against a
weight along -z, as in :meth:`SelectionProblem.from_contacts`).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from ._validation import check_choice, check_int, check_real

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from .friction import FrictionModel
    from .objects import RigidObject
    from .problem import SelectionProblem

__all__ = ["problem_from_model", "SYNTHETIC_MODELS"]

SYNTHETIC_MODELS = ("random-table",)


def problem_from_model(
    model: str | os.PathLike[str] | RigidObject,
    *,
    k: int,
    n_candidates: int = 100,
    metric: str = "qinf",
    friction: str | FrictionModel = "frictionless",
    mu: float = 0.5,
    edges: int = 4,
    torsional_mu: float = 0.1,
    gravity: float | Sequence[float] | None = None,
    resolution: int = 3,
    directions: ArrayLike | None = None,
    scheme: str = "faces",
    seed: int | None = 0,
    repair: bool = False,
) -> SelectionProblem:
    """The selection problem of `k` contacts among candidates sampled on a model.

    Parameters
    ----------
    model : str, path-like or RigidObject
        A bundled model name, a mesh file, an object already loaded (to keep it at hand
        for reporting or plotting), or ``"random-table"`` (the synthetic instance of the
        module docstring, frictionless only).
    k : int
        Number of contacts to select, ``1 <= k <= n_candidates``.
    n_candidates : int, default 100
        Candidate contacts to sample.
    metric : {"qinf", "q1"}, default "qinf"
    friction : str or FrictionModel, default "frictionless"
        A friction model, or a name accepted by :func:`milpgrasp.friction_model`
        (``"frictionless"``/``"none"``, ``"coulomb"``, ``"pyramid"``, ``"soft"``), which
        takes `mu`, `edges` and `torsional_mu` where it uses them.
    mu : float, default 0.5
        Friction coefficient of a named model.
    edges : int, default 4
        Pyramid edges of ``friction="pyramid"``.
    torsional_mu : float, default 0.1
        Torsional coefficient of ``friction="soft"``.
    gravity : float or (dim_space,) float, optional
        The object's weight in unit contact forces, a magnitude along -z or a force vector
        (see :meth:`SelectionProblem.from_contacts`); ``"random-table"`` takes a
        magnitude only.
    resolution : int, default 3
        Direction grid resolution ``n`` (``2 dim n^(dim-1)`` directions).
    directions : (n_directions, dim) float, optional
        Explicit directions instead of the grid (meshes only; `resolution` is then unused).
    scheme : {"faces", "surface"}, default "faces"
        Candidate sampling (:func:`milpgrasp.sample_contacts`): distinct face centres
        (the paper's) or area-weighted surface points.
    seed : int, default 0
        Seed of the candidate sample (of the random table for ``"random-table"``).
    repair : bool, default False
        Let :func:`milpgrasp.load_object` drop degenerate and duplicate faces instead of
        refusing the mesh (ignored for an object already loaded).

    Returns
    -------
    SelectionProblem
        Built by :meth:`SelectionProblem.from_contacts`, its sampled contacts in
        ``problem.geometry.contacts``; for ``"random-table"`` by
        :meth:`SelectionProblem.from_table` (no geometry).

    Raises
    ------
    ValueError
        An unknown friction name; friction, a gravity vector or `directions` on
        ``"random-table"``; and the errors of the steps it calls (`k` above `n_candidates`,
        a mesh that cannot be used, ...).
    OSError
        A model that is neither a bundled name nor a mesh file (``FileNotFoundError``).
    TypeError
        A `model` or `friction` of another type.

    Warns
    -----
    MeshWarning
        From :func:`milpgrasp.load_object`, e.g. for a mesh that is not watertight.

    Examples
    --------
    >>> import milpgrasp as mg
    >>> problem = mg.problem_from_model("brain", k=5, n_candidates=30, resolution=2, seed=1)
    >>> problem.support.shape, problem.k, len(problem.geometry.contacts)
    ((384, 30), 5, 30)
    >>> mg.problem_from_model("random-table", k=3, n_candidates=12, resolution=2).support.shape
    (384, 12)
    """
    settings = _check_settings(
        model, k, n_candidates, metric, friction, mu, edges, torsional_mu, gravity, resolution, directions, scheme, seed,
        repair,
    )
    if isinstance(model, str) and model in SYNTHETIC_MODELS:
        return _random_table(settings)
    from .contacts import sample_contacts
    from .friction import friction_model
    from .objects import load_object
    from .problem import SelectionProblem

    obj = load_object(model, repair=settings["repair"]) if isinstance(model, (str, os.PathLike)) else model
    contacts = sample_contacts(obj, settings["n_candidates"], scheme=settings["scheme"], rng=settings["seed"])
    model_of_friction = friction_model(
        settings["friction"], mu=settings["mu"], edges=settings["edges"], torsional_mu=settings["torsional_mu"]
    )
    return SelectionProblem.from_contacts(
        contacts,
        settings["k"],
        metric=settings["metric"],
        friction=model_of_friction,
        gravity=settings["gravity"],
        resolution=settings["resolution"],
        directions=settings["directions"],
    )


def _check_settings(
    model, k, n_candidates, metric, friction, mu, edges, torsional_mu, gravity, resolution, directions, scheme, seed, repair
):
    """The settings of :func:`problem_from_model` as a dict, checked where this function alone reads them.

    The rest is checked where it is used, with the messages users already know:
    :func:`~milpgrasp.load_object` (`repair`, the mesh), :func:`~milpgrasp.sample_contacts`
    (`n_candidates`, `scheme`), the friction models (`mu`, `edges`, `torsional_mu`) and
    :meth:`SelectionProblem.from_contacts` (`k` against the candidates, `metric`,
    `gravity`, `resolution`).
    """
    from .friction import FRICTION_MODELS, FrictionModel, Frictionless
    from .objects import RigidObject

    if not isinstance(model, (str, os.PathLike, RigidObject)):
        raise TypeError(
            f"`model` must be a bundled model name, a mesh path, a RigidObject or 'random-table', "
            f"got {type(model).__name__}"
        )
    if not isinstance(friction, FrictionModel):
        if not isinstance(friction, str):
            raise TypeError(f"`friction` must be a friction model name or a FrictionModel, got {type(friction).__name__}")
        friction = check_choice(friction, "friction", FRICTION_MODELS)
    settings = {
        "k": check_int(k, "k", low=1),
        "n_candidates": n_candidates,
        "metric": metric,
        "friction": friction,
        "mu": mu,
        "edges": edges,
        "torsional_mu": torsional_mu,
        "gravity": gravity,
        "resolution": resolution,
        "directions": directions,
        "scheme": scheme,
        "seed": check_int(seed, "seed", low=0),
        "repair": repair,
    }
    if isinstance(model, str) and model in SYNTHETIC_MODELS:
        frictionless = isinstance(friction, Frictionless) or friction in ("frictionless", "none")
        if not frictionless:
            raise ValueError(f"`friction`: the synthetic model {model!r} is frictionless only, got {friction!r}")
        if directions is not None:
            raise ValueError(f"`directions`: the synthetic model {model!r} draws its own, from `resolution`")
        if gravity is not None and np.ndim(gravity) != 0:
            raise ValueError(f"`gravity`: the synthetic model {model!r} takes a magnitude, got {gravity!r}")
        settings["gravity"] = 0.0 if gravity is None else check_real(gravity, "gravity", low=0.0)
        settings["n_candidates"] = check_int(n_candidates, "n_candidates", low=1)
        settings["resolution"] = check_int(resolution, "resolution", low=1)
    return settings


def _random_table(settings):
    """The ``"random-table"`` instance (see the module docstring)."""
    from .friction import Frictionless
    from .problem import SelectionProblem
    from .problem_geometry import DEFAULT_MAX_TABLE_BYTES, _check_memory

    rng = np.random.default_rng(settings["seed"])
    dim = 6
    n_directions = 2 * dim * settings["resolution"] ** (dim - 1)
    # (the same refusal as a mesh's table, before anything is drawn: it ran into numpy's MemoryError)
    _check_memory(n_directions, settings["n_candidates"], dim, Frictionless(), DEFAULT_MAX_TABLE_BYTES,
                  f"`resolution`={settings['resolution']} ({n_directions} directions in {dim}-D)")
    y = rng.normal(size=(n_directions, dim))
    y /= np.linalg.norm(y, axis=1, keepdims=True)
    w = rng.normal(size=(dim, settings["n_candidates"]))
    support = np.maximum(y @ w, 0.0)
    centre = np.zeros(dim)
    centre[2] = settings["gravity"]  # the contacts must supply the opposite of the weight (see from_contacts)
    return SelectionProblem.from_table(support, settings["k"], metric=settings["metric"], offset=y @ centre)
