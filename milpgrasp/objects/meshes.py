"""Triangle meshes as rigid objects: finite vertices, triangles of positive area, each face
once (or, with ``repair``, what breaks these dropped), then finished as every mesh is."""

from __future__ import annotations

import warnings

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._interrupt import import_deferred
from .._validation import as_float_array, check_bool
from ..tolerances import TOL
from .rigid import RigidObject, _from_mesh

__all__ = ["mesh_object"]

#: Sizes (half the extent) and offsets of a mesh whose vertices trimesh's absolute merge tolerance (1e-8) and
#: integer rounding treat soundly; other meshes are processed at unit size.
_MERGE_SOUND = (1e-3, 1e6)


def _build(
    vertices: NDArray[np.float64],
    faces: NDArray[np.int64],
    *,
    name: str,
    source: str | None,
    repair: bool,
    label: str,
    stacklevel: int = 4,
) -> RigidObject:
    trimesh = import_deferred("trimesh")  # trimesh's imports swallow a Ctrl-C (see _interrupt)

    bad_vertex = ~np.all(np.isfinite(vertices), axis=1)
    if bad_vertex.any():
        if not repair:
            raise ValueError(
                f"{label} has {int(bad_vertex.sum())} vertices with NaN or infinite coordinates; "
                "expected finite coordinates (or pass repair=True to drop their faces)"
            )
        faces = faces[~bad_vertex[faces].any(axis=1)]
        if len(faces) == 0:
            raise ValueError(f"{label} has no face with finite vertices")
        used, faces = np.unique(faces, return_inverse=True)
        vertices, faces = vertices[used], faces.reshape(-1, 3)
    # trimesh merges vertices within an absolute 1e-8 by rounding them to integers: at 1e12 units that
    # overflowed and made every face zero-area, and below a micrometre's size it merges distinct vertices;
    # outside the sizes where that is sound the mesh is processed centred at unit size (and mapped back)
    used = vertices[np.unique(faces)] if faces.size else vertices
    middle = 0.5 * (used.min(axis=0) + used.max(axis=0)) if used.size else np.zeros(3)
    size = float(np.abs(used - middle).max()) if used.size else 1.0
    rescale = not (_MERGE_SOUND[0] <= size <= _MERGE_SOUND[1] and float(np.abs(middle).max()) <= _MERGE_SOUND[1])
    size = size if size > 0.0 else 1.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if rescale:
            mesh = trimesh.Trimesh(vertices=(vertices - middle) / size, faces=faces, process=True)
            mesh.apply_scale(size)
            mesh.apply_translation(middle)
        else:
            mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=True)
    if len(mesh.faces) == 0:
        raise ValueError(f"{label} holds no triangles after merging vertices")
    extent = float(np.linalg.norm(mesh.bounds[1] - mesh.bounds[0]))
    areas = np.asarray(mesh.area_faces)
    degenerate = areas <= TOL.rank * max(extent, TOL.zero) ** 2
    if degenerate.any():
        if not repair:
            raise ValueError(
                f"{label} has {int(degenerate.sum())} zero-area faces (of {len(areas)}); "
                "expected triangles with positive area (or pass repair=True to drop them)"
            )
        keep = ~degenerate
        if not keep.any():
            raise ValueError(f"{label} has only zero-area faces; expected triangles with positive area")
        mesh.update_faces(keep)
        mesh.remove_unreferenced_vertices()
    unique = np.asarray(mesh.unique_faces(), dtype=bool)  # a mask: the first copy of each face
    if not unique.all():
        # a repeated triangle breaks watertightness and weights its area twice: the centre
        # of mass would move without a word
        if not repair:
            raise ValueError(
                f"{label} has {int((~unique).sum())} duplicate faces (of {len(mesh.faces)}); "
                "expected each triangle once (or pass repair=True to drop the copies)"
            )
        mesh.update_faces(unique)
        mesh.remove_unreferenced_vertices()
    return _from_mesh(mesh, name, source, repair=repair, stacklevel=stacklevel)


def mesh_object(vertices: ArrayLike, faces: ArrayLike, *, name: str = "mesh", repair: bool = False) -> RigidObject:
    """A :class:`RigidObject` from vertex and face arrays (validated as by :func:`load_object`).

    Parameters
    ----------
    vertices : (n_vertices, 3) float
    faces : (n_faces, 3) int
    name : str, default "mesh"
    repair : bool, default False
    """
    vertices = as_float_array(vertices, "vertices", shape=(None, 3), finite=False)
    faces_arr = np.asarray(faces)
    if faces_arr.ndim != 2 or faces_arr.shape[1] != 3 or not np.issubdtype(faces_arr.dtype, np.integer):
        raise ValueError(f"`faces` must be an (n_faces, 3) integer array, got shape {faces_arr.shape}")
    if faces_arr.size == 0:
        raise ValueError("`faces` must hold at least one triangle")
    if faces_arr.min() < 0 or faces_arr.max() >= len(vertices):
        raise ValueError(f"`faces` must index vertices in [0, {len(vertices) - 1}]")
    return _build(vertices, faces_arr.astype(np.int64), name=name, source=None, repair=check_bool(repair, "repair"), label="`vertices`/`faces`")
