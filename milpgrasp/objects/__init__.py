"""Rigid objects: triangle meshes loaded through trimesh, and planar polygons.

A :class:`RigidObject` is what the contact samplers (:mod:`milpgrasp.contacts`) and
:meth:`milpgrasp.SelectionProblem.from_contacts` need from a shape: its boundary (the
triangles of a mesh, or the edges of a polygon), its centre of mass (the point torques
are taken about) and a length scale.

Centre of mass (errata 7: never the mean of the face centres)
--------------------------------------------------------------
* A watertight mesh: the centroid of the enclosed volume (uniform density), which is
  trimesh's ``Trimesh.center_mass``. An inconsistently wound watertight mesh is rewound
  first and an inside-out one inverted, so that its faces point outwards; of several
  bodies, each inside-out one not inside another (a cavity stays one).
* A mesh that is not watertight has no inside: the fallback is the area-weighted
  centroid of its surface (a uniform thin shell), with a :class:`MeshWarning`.
* A polygon: the centroid of its area.

Scale
-----
``scale`` is the largest distance from the centre of mass to a vertex: the radius of the
smallest ball about the centre of mass that holds the object. It is used for plots and
for relative tolerances only; the wrench norm comes from the ellipsoid normalisation.

Bundled models
--------------
``load_object("brain")`` loads a model shipped in the repository's top-level
``models/`` folder (made by ``models/generate.py``; :func:`bundled_models` lists them).
The folder is found, in this order, through the environment variable
``MILPGRASP_MODELS``, a ``milpgrasp/models`` folder inside the installed package, the
``share/milpgrasp/models`` folder of the Python prefix (where a wheel's data files go),
and the ``models/`` folder beside the package in a source checkout (an editable install,
``pip install -e .``).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .._validation import as_float_array, check_bool
from .clouds import NORMAL_NEIGHBOURS, point_cloud_object  # noqa: F401 (the package's names)
from .files import CLOUD_FORMATS, MESH_FORMATS, _load_cloud_text, _load_file, sniff_format
from .meshes import _build, mesh_object  # noqa: F401
from .rigid import MeshWarning, PointCloudWarning, RigidObject, planar_object

if TYPE_CHECKING:
    import trimesh

__all__ = [
    "RigidObject",
    "MeshWarning",
    "PointCloudWarning",
    "load_object",
    "planar_object",
    "point_cloud_object",
    "bundled_models",
    "models_dir",
    "MESH_FORMATS",
    "sniff_format",
]

_MODEL_SUFFIXES = (".ply", ".stl", ".obj", ".off", ".glb")


# -- bundled models ------------------------------------------------------------------
def models_dir() -> Path | None:
    """The folder the bundled models are read from, or None when none is found.

    See the module docstring for the search order.
    """
    candidates: list[Path] = []
    env = os.environ.get("MILPGRASP_MODELS")
    if env:
        candidates.append(Path(env))
    here = Path(__file__).resolve().parents[1]  # the milpgrasp package (this is milpgrasp/objects/)
    candidates += [here / "models", Path(sys.prefix) / "share" / "milpgrasp" / "models", here.parent / "models"]
    for folder in candidates:
        if folder.is_dir() and any(p.suffix.lower() in _MODEL_SUFFIXES for p in folder.iterdir()):
            return folder
    return None


def _model_files() -> dict[str, Path]:
    folder = models_dir()
    if folder is None:
        return {}
    found: dict[str, Path] = {}
    for suffix in _MODEL_SUFFIXES:  # the first suffix wins when a name has two files
        for p in sorted(folder.glob(f"*{suffix}")):
            found.setdefault(p.stem.lower(), p)
    return found


def bundled_models() -> list[str]:
    """Names of the bundled models, sorted (e.g. ``["airplane", "brain", ...]``).

    Examples
    --------
    >>> from milpgrasp import bundled_models
    >>> "brain" in bundled_models()
    True
    """
    return sorted(_model_files())


# -- loading -------------------------------------------------------------------------
def load_object(
    source: str | os.PathLike[str] | trimesh.Trimesh,
    *,
    repair: bool = False,
    center_of_mass: ArrayLike | None = None,
) -> RigidObject:
    """Load a triangle mesh, a point cloud (or a bundled model by name) as a :class:`RigidObject`.

    Parameters
    ----------
    source : str, path-like or trimesh.Trimesh
        A mesh file (OBJ, STL, OFF, PLY, GLB/GLTF; a file holding several objects, a
        scene, is concatenated into one mesh with its transforms applied, with a
        :class:`MeshWarning` when it holds several separate bodies), a point cloud (a PLY
        without faces, ``.xyz`` / ``.txt`` with 3 columns ``x y z`` or 6 ``x y z nx ny nz``,
        ``.npy`` of shape ``(n, 3)`` or ``(n, 6)``: see :func:`point_cloud_object`), the
        name of a bundled model (see :func:`bundled_models`), or a trimesh mesh in hand.
    repair : bool, default False
        Drop faces with zero area or non-finite vertices, and duplicate faces, instead of
        refusing the mesh. Face ids then refer to the repaired mesh.
    center_of_mass : (3,) float, optional
        Point clouds only: the centre of mass (otherwise the volume centroid of the points'
        convex hull, with a :class:`PointCloudWarning`).

    Returns
    -------
    RigidObject
        Vertices are merged (STL stores each triangle's corners separately), the centre
        of mass is the volume centroid when the mesh is watertight, otherwise the
        area-weighted surface centroid with a :class:`MeshWarning`.

    Raises
    ------
    OSError
        When the file does not exist, is a directory, or cannot be read.
    ValueError
        When the file is empty, is not a mesh trimesh can read, holds no triangles, has
        non-finite vertices, zero-area or duplicate faces (unless ``repair=True``), or
        when its content is no mesh format (the format is read from the content, so a PLY
        file named ``.stl`` loads as PLY).

    Notes
    -----
    A mesh file read before (the same bytes, name and `repair`) is loaded from the mesh cache
    (:mod:`milpgrasp.objects.cache`) without importing trimesh, to the same arrays bit for bit
    and with the same warnings; its ``mesh`` is made from them when first read.

    Examples
    --------
    >>> from milpgrasp import load_object
    >>> obj = load_object("vase")
    >>> obj.watertight, obj.dim
    (True, 3)
    """
    repair = check_bool(repair, "repair")
    if center_of_mass is not None:
        center_of_mass = as_float_array(center_of_mass, "center_of_mass", shape=(3,))
    if not isinstance(source, (str, os.PathLike)):
        if type(source).__module__.startswith("trimesh") and hasattr(source, "faces"):
            return _build(np.asarray(source.vertices, dtype=np.float64), np.asarray(source.faces, dtype=np.int64),
                          name=str(source.metadata.get("name", "mesh")), source=None, repair=repair,
                          label="`source` mesh")
        raise TypeError(f"`source` must be a file path or a model name, got {type(source).__name__}")
    path = Path(source).expanduser()
    text = str(source)
    if not path.exists():
        models = _model_files()
        key = text.lower()
        if key in models:
            return _load_file(models[key], name=key, repair=repair)
        names = ", ".join(sorted(models)) or "none found"
        raise FileNotFoundError(
            f"`source` {text!r}: no such mesh file, and not a bundled model name (bundled models: {names})"
        )
    if path.suffix.lower().lstrip(".") in CLOUD_FORMATS:
        return _load_cloud_text(path, center_of_mass)
    obj = _load_file(path, name=path.stem, repair=repair, center_of_mass=center_of_mass)
    if center_of_mass is not None and not obj.is_point_cloud:
        raise ValueError("`center_of_mass` applies to point clouds only (a mesh's is computed from its volume)")
    return obj
