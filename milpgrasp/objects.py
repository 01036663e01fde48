"""Rigid objects: triangle meshes loaded through trimesh, and planar polygons.

A :class:`RigidObject` is what the contact samplers (:mod:`milpgrasp.contacts`) and
:meth:`milpgrasp.SelectionProblem.from_contacts` need from a shape: its boundary (the
triangles of a mesh, or the edges of a polygon), its centre of mass (the point torques
are taken about) and a length scale.

Centre of mass (errata 7: never the mean of the face centres)
--------------------------------------------------------------
* A watertight mesh: the centroid of the enclosed volume (uniform density), which is
  trimesh's ``Trimesh.center_mass``. An inconsistently wound watertight mesh is rewound
  first and an inside-out one inverted, so that its faces point outwards.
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
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._interrupt import import_deferred
from ._logging import get_logger
from ._validation import as_float_array, check_bool
from .tolerances import TOL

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

#: File extensions load_object reads (through trimesh).
MESH_FORMATS = ("obj", "stl", "off", "ply", "glb", "gltf")
#: Point-cloud files load_object reads (a PLY without faces is a point cloud too).
CLOUD_FORMATS = ("xyz", "txt", "npy")
#: Neighbours of the local PCA that estimates a point cloud's normals.
NORMAL_NEIGHBOURS = 16

_log = get_logger(__name__)

_MODEL_SUFFIXES = (".ply", ".stl", ".obj", ".off", ".glb")


class MeshWarning(UserWarning):
    """A mesh was usable but not as expected (not watertight, rewound, inverted, several bodies)."""


class PointCloudWarning(MeshWarning):
    """A point cloud was loaded with approximations (estimated normals, centre of mass from its hull)."""


@dataclass(frozen=True, eq=False)
class RigidObject:
    """A rigid body to be grasped or fixtured: a triangle mesh or a planar polygon.

    Make one with :func:`load_object` or :func:`planar_object` rather than directly.

    Attributes
    ----------
    name : str
        A short name (the model name or the file's stem).
    center_of_mass : (dim,) float
        The point torques are taken about (see the module docstring for how it is found).
    scale : float
        Largest distance from the centre of mass to a vertex.
    mesh : trimesh.Trimesh or None
        The triangle mesh (3-D objects), faces wound outwards when watertight.
    polygon : (n_vertices, 2) float or None
        The polygon's vertices, counter-clockwise (planar objects).
    watertight : bool
        True for a watertight mesh and for every polygon.
    com_method : {"volume", "surface", "area"}
        How ``center_of_mass`` was computed.
    source : str or None
        The file the object was loaded from.
    points : (n_points, 3) float or None
        A point cloud's points (then ``mesh`` is None): each point is a "face" of the
        samplers (``face_centers``, ``inward_normals``, ``n_faces``).
    point_normals : (n_points, 3) float or None
        A point cloud's unit outward normals (read or estimated).
    """

    name: str
    center_of_mass: NDArray[np.float64]
    scale: float
    mesh: trimesh.Trimesh | None = None
    polygon: NDArray[np.float64] | None = None
    watertight: bool = True
    com_method: str = "volume"
    source: str | None = None
    points: NDArray[np.float64] | None = None
    point_normals: NDArray[np.float64] | None = None

    # -- kind and sizes ------------------------------------------------------------
    @property
    def is_point_cloud(self) -> bool:
        """True for an object given by surface points (no mesh)."""
        return self.points is not None

    @property
    def is_planar(self) -> bool:
        """True for a polygon (wrenches (fx, fy, torque))."""
        return self.polygon is not None

    @property
    def dim(self) -> int:
        """Dimension of the object's space: 2 for polygons, 3 for meshes."""
        return 2 if self.is_planar else 3

    @property
    def wrench_dim(self) -> int:
        """Dimension of its wrench space: 3 for polygons, 6 for meshes."""
        return 3 if self.is_planar else 6

    @property
    def _trimesh(self) -> trimesh.Trimesh:
        """The mesh of a 3-D object (a polygon has none)."""
        if self.mesh is None:
            raise ValueError(f"object {self.name!r} has no mesh (neither a polygon nor a mesh was given)")
        return self.mesh

    @property
    def n_faces(self) -> int:
        """Number of boundary elements: triangles of a mesh, edges of a polygon."""
        if self.points is not None:
            return len(self.points)
        return len(self.polygon) if self.polygon is not None else len(self._trimesh.faces)

    @property
    def vertices(self) -> NDArray[np.float64]:
        """(n_vertices, dim) float: the mesh's or the polygon's vertices."""
        if self.points is not None:
            return self.points
        return self.polygon if self.polygon is not None else np.asarray(self._trimesh.vertices)

    # -- boundary elements -----------------------------------------------------------
    @property
    def face_centers(self) -> NDArray[np.float64]:
        """(n_faces, dim) float: triangle centroids, or edge midpoints of a polygon."""
        if self.polygon is not None:
            return 0.5 * (self.polygon + np.roll(self.polygon, -1, axis=0))
        if self.points is not None:
            return self.points
        return np.asarray(self._trimesh.triangles_center)

    @property
    def face_areas(self) -> NDArray[np.float64]:
        """(n_faces,) float: triangle areas, or edge lengths of a polygon."""
        if self.polygon is not None:
            return np.linalg.norm(np.roll(self.polygon, -1, axis=0) - self.polygon, axis=1)
        if self.points is not None:
            return np.ones(len(self.points))  # a point cloud: every point weighs the same
        return np.asarray(self._trimesh.area_faces)

    @property
    def inward_normals(self) -> NDArray[np.float64]:
        """(n_faces, dim) float: unit normals pointing into the object.

        For a mesh that is not watertight the winding is taken as given (faces assumed
        to point outwards).
        """
        if self.polygon is not None:
            edges = np.roll(self.polygon, -1, axis=0) - self.polygon
            inward = np.column_stack([-edges[:, 1], edges[:, 0]])  # left of a CCW edge
            return inward / np.linalg.norm(inward, axis=1, keepdims=True)
        if self.point_normals is not None:
            return -self.point_normals
        return -np.asarray(self._trimesh.face_normals)

    @property
    def size(self) -> float:
        """Volume of a watertight mesh, area of a polygon, surface area otherwise."""
        if self.polygon is not None:
            return abs(_shoelace(self.polygon))
        if self.points is not None:
            return float(_convex_hull(self.points).volume)
        return float(self._trimesh.volume) if self.watertight else float(self._trimesh.area)

    # -- transformations ---------------------------------------------------------------
    def transformed(self, rotation: ArrayLike | None = None, translation: ArrayLike | None = None) -> RigidObject:
        """The same object moved rigidly: ``x -> rotation @ x + translation``.

        Parameters
        ----------
        rotation : (dim, dim) float, optional
            A rotation matrix (orthogonal, determinant +1); identity by default.
        translation : (dim,) float, optional
            Zero by default.

        Returns
        -------
        RigidObject
            Face order is kept, so ``sample_contacts`` with the same seed picks the
            same faces.
        """
        d = self.dim
        rot = np.eye(d) if rotation is None else as_float_array(rotation, "rotation", shape=(d, d))
        if not np.allclose(rot @ rot.T, np.eye(d), atol=1e-9) or np.linalg.det(rot) < 0:
            raise ValueError("`rotation` must be a proper rotation matrix (orthogonal, determinant +1)")
        shift = np.zeros(d) if translation is None else as_float_array(translation, "translation", shape=(d,))
        if self.polygon is not None:
            return planar_object(self.polygon @ rot.T + shift, name=self.name)
        if self.points is not None and self.point_normals is not None:
            return _cloud_object(self.points @ rot.T + shift, self.point_normals @ rot.T, name=self.name,
                                 source=self.source, center_of_mass=np.asarray(self.center_of_mass) @ rot.T + shift,
                                 com_method=self.com_method)
        matrix = np.eye(4)
        matrix[:3, :3] = rot
        matrix[:3, 3] = shift
        mesh = self._trimesh.copy()
        mesh.apply_transform(matrix)
        return _from_mesh(mesh, self.name, self.source, repair=False, stacklevel=3)

    def __repr__(self) -> str:
        kind = "polygon" if self.is_planar else ("watertight mesh" if self.watertight else "open mesh")
        if self.points is not None:
            kind = "point cloud"
        com = np.array2string(np.asarray(self.center_of_mass), precision=4)
        return f"RigidObject({self.name!r}, {kind}, n_faces={self.n_faces}, center_of_mass={com}, scale={self.scale:.4g})"


# -- bundled models ------------------------------------------------------------------
def models_dir() -> Path | None:
    """The folder the bundled models are read from, or None when none is found.

    See the module docstring for the search order.
    """
    candidates: list[Path] = []
    env = os.environ.get("MILPGRASP_MODELS")
    if env:
        candidates.append(Path(env))
    here = Path(__file__).resolve().parent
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
def _one_line(text: object) -> str:
    return " ".join(str(text).split())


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


def _load_file(path: Path, *, name: str, repair: bool, center_of_mass: NDArray[np.float64] | None = None) -> RigidObject:
    trimesh = import_deferred("trimesh")  # trimesh's imports swallow a Ctrl-C (see _interrupt)

    if path.is_dir():
        raise IsADirectoryError(f"`source` {str(path)!r} is a directory; expected a mesh file")
    suffix = path.suffix.lower().lstrip(".")
    if suffix not in MESH_FORMATS:
        raise ValueError(
            f"`source` {str(path)!r}: unknown mesh format {suffix!r}; expected one of "
            + ", ".join(MESH_FORMATS)
        )
    try:
        size = path.stat().st_size
        with open(path, "rb"):
            pass
    except OSError as exc:
        raise OSError(f"`source` {str(path)!r} cannot be read ({_one_line(exc.strerror or exc)})") from None
    if size == 0:
        raise ValueError(f"`source` {str(path)!r} is empty; expected a {suffix.upper()} mesh")
    file_type = sniff_format(path)
    if file_type is None:
        raise ValueError(
            f"`source` {str(path)!r} does not look like a mesh file: its first bytes are those of none of "
            "PLY, OFF, OBJ, STL (ASCII or binary), GLB or GLTF"
        )
    if file_type != suffix and {file_type, suffix} != {"glb", "gltf"}:
        _log.info("%s holds a %s mesh despite its .%s name; reading it as %s", path, file_type.upper(), suffix,
                  file_type.upper())
    if file_type == "ply":
        cloud = _ply_cloud(path, trimesh)
        if cloud is not None:
            return point_cloud_object(cloud[0], cloud[1], center_of_mass=center_of_mass, name=name,
                                      source=str(path), stacklevel=4)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if file_type == "gltf":  # may reference side files: let trimesh resolve them from the path
                loaded = trimesh.load(str(path), force="mesh", process=False)
            else:
                with open(path, "rb") as fh:
                    loaded = trimesh.load(fh, file_type=file_type, force="mesh", process=False)
    except Exception as exc:  # trimesh's loaders raise anything from IndexError to KeyError
        raise ValueError(
            f"`source` {str(path)!r} is not a readable {file_type.upper()} mesh "
            f"({type(exc).__name__}: {_one_line(exc)[:200]})"
        ) from None
    if not isinstance(loaded, trimesh.Trimesh) or len(getattr(loaded, "faces", ())) == 0:
        raise ValueError(f"`source` {str(path)!r} holds no triangles; expected a {suffix.upper()} triangle mesh")
    vertices = np.asarray(loaded.vertices, dtype=np.float64)
    faces = np.asarray(loaded.faces, dtype=np.int64)
    return _build(vertices, faces, name=name, source=str(path), repair=repair, label=f"`source` {str(path)!r}",
                  stacklevel=5)


def _ply_cloud(path: Path, trimesh: object) -> tuple[NDArray[np.float64], NDArray[np.float64] | None] | None:
    """A PLY file without faces: ``(points, normals or None)``; None for a mesh."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            with open(path, "rb") as fh:
                loaded = trimesh.load(fh, file_type="ply", process=False)  # type: ignore[attr-defined]
    except Exception:
        return None  # the mesh path reports what is wrong
    if type(loaded).__name__ != "PointCloud":
        return None
    points = np.asarray(loaded.vertices, dtype=np.float64)
    normals = None
    raw = loaded.metadata.get("_ply_raw", {}).get("vertex", {}).get("data")
    names = (raw.keys() if isinstance(raw, dict) else (getattr(getattr(raw, "dtype", None), "names", None) or ()))
    if raw is not None and all(c in names for c in ("nx", "ny", "nz")):
        normals = np.column_stack([np.asarray(raw[c], dtype=np.float64).reshape(-1) for c in ("nx", "ny", "nz")])
    return points, normals


def _load_cloud_text(path: Path, center_of_mass: NDArray[np.float64] | None) -> RigidObject:
    """A ``.xyz`` / ``.txt`` (3 or 6 columns, whitespace or commas) or ``.npy`` point cloud."""
    if path.is_dir():
        raise IsADirectoryError(f"`source` {str(path)!r} is a directory; expected a point-cloud file")
    suffix = path.suffix.lower()
    try:
        if suffix == ".npy":
            data = np.load(path, allow_pickle=False)
        else:
            text = path.read_text()
            rows = [line.replace(",", " ").split() for line in text.splitlines()
                    if line.strip() and not line.lstrip().startswith(("#", "//"))]
            widths = {len(r) for r in rows}
            if len(widths) > 1:
                raise ValueError(f"rows have {sorted(widths)} columns")
            data = np.array(rows, dtype=np.float64)
    except OSError as exc:
        raise OSError(f"`source` {str(path)!r} cannot be read ({_one_line(exc.strerror or exc)})") from None
    except ValueError as exc:
        raise ValueError(f"`source` {str(path)!r} is not a point cloud of 3 or 6 numeric columns ({_one_line(exc)})") from None
    if data.ndim != 2 or data.shape[1] not in (3, 6):
        raise ValueError(f"`source` {str(path)!r} must hold an (n, 3) or (n, 6) array (x y z [nx ny nz]), "
                         f"got shape {data.shape}")
    normals = data[:, 3:6] if data.shape[1] == 6 else None
    return point_cloud_object(data[:, :3], normals, center_of_mass=center_of_mass, name=path.stem,
                              source=str(path), stacklevel=4)


def _convex_hull(points: NDArray[np.float64]) -> trimesh.Trimesh:
    trimesh = import_deferred("trimesh")
    return trimesh.convex.convex_hull(points)


def _estimate_normals(points: NDArray[np.float64], neighbours: int) -> NDArray[np.float64]:
    """Unit normals by local PCA, oriented consistently (Hoppe et al. 1992) and outwards.

    Each normal is the least-variance axis of the point's `neighbours` nearest points. The
    signs are made to agree along a minimum spanning tree of the neighbour graph weighted by
    ``1 - |n_i . n_j|`` (smooth turns first), starting from the point farthest from the
    centroid, whose normal points away from it (outwards on any shape).
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import breadth_first_order, connected_components, minimum_spanning_tree
    from scipy.spatial import cKDTree

    n = len(points)
    kk = min(neighbours, n)
    _, idx = cKDTree(points).query(points, k=kk)
    local = points[idx] - points[idx].mean(axis=1, keepdims=True)
    cov = np.einsum("nki,nkj->nij", local, local)
    normals = np.linalg.eigh(cov)[1][:, :, 0]
    rows = np.repeat(np.arange(n), kk - 1)
    cols = idx[:, 1:].reshape(-1)
    weight = 1.0 - np.abs(np.einsum("ij,ij->i", normals[rows], normals[cols])) + 1e-9
    graph = coo_matrix((weight, (rows, cols)), shape=(n, n)).tocsr()
    graph = graph.maximum(graph.T)
    tree = minimum_spanning_tree(graph)
    tree = tree.maximum(tree.T)
    centroid = points.mean(axis=0)
    n_comp, labels = connected_components(tree, directed=False)
    for comp in range(n_comp):
        members = np.flatnonzero(labels == comp)
        root = int(members[np.argmax(np.linalg.norm(points[members] - centroid, axis=1))])
        if np.dot(normals[root], points[root] - centroid) < 0:
            normals[root] = -normals[root]
        order, parents = breadth_first_order(tree, root, directed=False)
        for node in order[1:]:
            if np.dot(normals[node], normals[parents[node]]) < 0:
                normals[node] = -normals[node]
    return normals


def point_cloud_object(
    points: ArrayLike,
    normals: ArrayLike | None = None,
    *,
    center_of_mass: ArrayLike | None = None,
    name: str = "cloud",
    source: str | None = None,
    neighbours: int = NORMAL_NEIGHBOURS,
    stacklevel: int = 2,
) -> RigidObject:
    """A :class:`RigidObject` from surface points, with or without outward normals.

    Parameters
    ----------
    points : (n, 3) float
        Points on the object's surface (at least 4, not all in a plane).
    normals : (n, 3) float, optional
        Outward normals (any nonzero length). Without them they are estimated by local PCA
        over the `neighbours` nearest points and oriented outwards by propagation along a
        spanning tree of the neighbour graph (Hoppe et al. 1992), with a
        :class:`PointCloudWarning`.
    center_of_mass : (3,) float, optional
        Default: the volume centroid of the convex hull of the points (uniform density,
        exact for a convex body), with a :class:`PointCloudWarning`.
    name : str, default "cloud"
    source : str, optional
        The file the points came from.
    neighbours : int, default 16
    stacklevel : int, default 2
        Of the warning.

    Returns
    -------
    RigidObject
        With ``points`` and ``point_normals``; every point is a candidate "face" of
        :func:`milpgrasp.sample_contacts` (``scheme="faces"`` or ``"surface"``).

    Examples
    --------
    >>> import numpy as np, warnings
    >>> from milpgrasp.objects import point_cloud_object
    >>> u = np.random.default_rng(0).normal(size=(200, 3))
    >>> u /= np.linalg.norm(u, axis=1, keepdims=True)
    >>> with warnings.catch_warnings():
    ...     warnings.simplefilter("ignore")
    ...     obj = point_cloud_object(u)
    >>> bool(np.all(np.sum(obj.point_normals * u, axis=1) > 0.9))
    True
    """
    from ._validation import check_int

    pts = as_float_array(points, "points", ndim=2)
    if pts.shape[1] != 3 or len(pts) < 4:
        raise ValueError(f"`points` must be an (n, 3) array with n >= 4, got shape {pts.shape}")
    neighbours = check_int(neighbours, "neighbours", low=3)
    approximated = []
    if normals is None:
        nrm = _estimate_normals(pts, neighbours)
        approximated.append(f"normals estimated by local PCA ({min(neighbours, len(pts))} neighbours) and oriented "
                            "outwards by propagation")
    else:
        nrm = as_float_array(normals, "normals", shape=(len(pts), 3))
        length = np.linalg.norm(nrm, axis=1)
        if np.any(length <= 1e-12):
            raise ValueError(f"`normals` must be nonzero vectors; row {int(np.argmin(length))} is zero")
        nrm = nrm / length[:, None]
    if center_of_mass is None:
        try:
            hull = _convex_hull(pts)
            com = np.asarray(hull.center_mass, dtype=np.float64)
            if not np.all(np.isfinite(com)) or hull.volume <= 0:
                raise ValueError("flat hull")
        except Exception:
            raise ValueError("`points` span no volume (all in a plane?): give `center_of_mass`") from None
        method = "hull"
        approximated.append("centre of mass taken as the volume centroid of the points' convex hull (uniform "
                            "density; exact only for a convex body): pass `center_of_mass` if you know it")
    else:
        com = as_float_array(center_of_mass, "center_of_mass", shape=(3,))
        method = "given"
    if approximated:
        warnings.warn(f"point cloud {name!r}: " + "; ".join(approximated), PointCloudWarning, stacklevel=stacklevel)
    return _cloud_object(pts, nrm, name=name, source=source, center_of_mass=com, com_method=method)


def _cloud_object(points: NDArray[np.float64], normals: NDArray[np.float64], *, name: str, source: str | None,
                  center_of_mass: NDArray[np.float64], com_method: str) -> RigidObject:
    pts = np.array(points, dtype=np.float64)
    nrm = np.array(normals, dtype=np.float64)
    com = np.array(center_of_mass, dtype=np.float64)
    for arr in (pts, nrm, com):
        arr.flags.writeable = False
    scale = float(np.linalg.norm(pts - com, axis=1).max())
    return RigidObject(name=str(name), center_of_mass=com, scale=scale, watertight=False, com_method=com_method,
                       source=source, points=pts, point_normals=nrm)


_OBJ_KEYWORDS = (b"v", b"vn", b"vt", b"vp", b"f", b"o", b"g", b"s", b"l", b"p", b"mtllib", b"usemtl")


def sniff_format(path: str | os.PathLike[str]) -> str | None:
    """The mesh format of the file at `path` from its first bytes, or None.

    Parameters
    ----------
    path : str or path-like

    Returns
    -------
    {"ply", "off", "glb", "gltf", "stl", "obj"} or None
        A binary STL is recognised by its size (84 bytes plus 50 per triangle, the count
        stored at byte 80), an ASCII one by ``solid`` followed by ``facet``; OBJ by its
        first statements (``v``, ``f``, ``o``, ...); None when nothing matches. The
        file's extension is not consulted: a PLY file named ``.stl`` is a PLY mesh.
    """
    path = Path(path)
    size = path.stat().st_size
    with open(path, "rb") as fh:
        head = fh.read(4096)
    if head.startswith(b"glTF"):
        return "glb"
    if size >= 84:
        count = int.from_bytes(head[80:84], "little")
        if 84 + 50 * count == size:
            return "stl"
    text = head.lstrip()
    if text.startswith(b"ply") and text[3:4] in (b"\n", b"\r"):
        return "ply"
    first = text.split(None, 1)[0] if text else b""
    if first in (b"OFF", b"COFF", b"NOFF", b"CNOFF", b"STOFF", b"4OFF", b"nOFF"):
        return "off"
    if first == b"solid" and b"facet" in text:
        return "stl"
    if text.startswith(b"{") and b'"asset"' in head:
        return "gltf"
    statements = [line.split(None, 1)[0] for line in text.splitlines()[:-1] if line.strip()
                  and not line.lstrip().startswith(b"#")]
    if statements and all(s in _OBJ_KEYWORDS for s in statements) and (b"v" in statements or b"f" in statements):
        return "obj"
    if not statements and text.startswith(b"#") and b"\nv " in head:
        return "obj"
    return None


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
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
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


def _from_mesh(mesh: trimesh.Trimesh, name: str, source: str | None, *, repair: bool, stacklevel: int) -> RigidObject:
    trimesh = import_deferred("trimesh")  # trimesh's imports swallow a Ctrl-C (see _interrupt)

    watertight = bool(mesh.is_watertight)
    if watertight:
        if not mesh.is_winding_consistent:
            trimesh.repair.fix_winding(mesh)
            warnings.warn(f"mesh {name!r}: inconsistent face winding was fixed", MeshWarning, stacklevel=stacklevel)
        if mesh.volume < 0:
            mesh.invert()
        watertight = bool(mesh.is_winding_consistent) and bool(mesh.volume > 0)
    if watertight:
        com = np.asarray(mesh.center_mass, dtype=np.float64)
        method = "volume"
    else:
        areas = np.asarray(mesh.area_faces)
        com = (areas[:, None] * np.asarray(mesh.triangles_center)).sum(axis=0) / areas.sum()
        method = "surface"
        warnings.warn(
            f"mesh {name!r} is not watertight: its centre of mass is taken as the area-weighted "
            "surface centroid, and its faces are assumed to point outwards",
            MeshWarning,
            stacklevel=stacklevel,
        )
    bodies = int(mesh.body_count)
    if bodies > 1:
        warnings.warn(
            f"mesh {name!r} holds {bodies} separate bodies (connected components): they are loaded as one "
            "rigid object (the centre of mass of their union, contacts on any of them); load each body from "
            "its own file if they are not rigidly joined",
            MeshWarning,
            stacklevel=stacklevel,
        )
    com.flags.writeable = False
    scale = float(np.linalg.norm(np.asarray(mesh.vertices) - com, axis=1).max())
    return RigidObject(
        name=str(name),
        center_of_mass=com,
        scale=scale,
        mesh=mesh,
        watertight=watertight,
        com_method=method,
        source=source,
    )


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


# -- polygons --------------------------------------------------------------------------
def _shoelace(poly: NDArray[np.float64]) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def _cross2(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _check_simple(poly: NDArray[np.float64], tol: float) -> None:
    """Raise ValueError when two edges of the closed polygon meet other than at a shared vertex."""
    n = len(poly)
    p, q = poly, np.roll(poly, -1, axis=0)
    d = q - p
    # adjacent edges folding back onto each other (a spike)
    nxt = np.roll(d, -1, axis=0)
    fold = (np.abs(_cross2(d, nxt)) <= tol * np.linalg.norm(d, axis=1) * np.linalg.norm(nxt, axis=1)) & (
        np.einsum("ij,ij->i", d, nxt) < 0
    )
    if fold.any():
        first = int(np.argmax(fold))
        raise ValueError(
            f"`vertices` must form a simple polygon; edges {first} and {(first + 1) % n} fold back onto each other"
        )
    if n < 4:
        return
    i, j = np.triu_indices(n, k=2)
    keep = ~((i == 0) & (j == n - 1))  # the first and last edges share vertex 0
    i, j = i[keep], j[keep]
    # segment p_i + s d_i against p_j + u d_j, closed segments, with a small tolerance
    r = p[j] - p[i]
    denom = _cross2(d[i], d[j])
    scale = np.linalg.norm(d[i], axis=1) * np.linalg.norm(d[j], axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = _cross2(r, d[j]) / denom
        u = _cross2(r, d[i]) / denom
    proper = (np.abs(denom) > tol * scale) & (s >= -tol) & (s <= 1 + tol) & (u >= -tol) & (u <= 1 + tol)
    # collinear overlapping edges
    col = (np.abs(denom) <= tol * scale) & (np.abs(_cross2(r, d[i])) <= tol * scale)
    if col.any():
        dd = np.einsum("ij,ij->i", d[i], d[i])
        t0 = np.einsum("ij,ij->i", r, d[i]) / dd
        t1 = t0 + np.einsum("ij,ij->i", d[j], d[i]) / dd
        lo, hi = np.minimum(t0, t1), np.maximum(t0, t1)
        col &= (hi >= -tol) & (lo <= 1 + tol)
    hit = proper | col
    if hit.any():
        a = int(np.argmax(hit))
        raise ValueError(f"`vertices` must form a simple polygon; edges {int(i[a])} and {int(j[a])} intersect")


def planar_object(vertices: ArrayLike, *, name: str = "polygon") -> RigidObject:
    """A planar rigid object from the vertices of a simple polygon.

    Its wrenches live in 3-D: ``(fx, fy, torque)`` with ``torque = r x f`` (the z
    component) about the polygon's area centroid.

    Parameters
    ----------
    vertices : (n_vertices, 2) float
        At least 3 vertices, in either orientation (stored counter-clockwise); a closing
        vertex equal to the first is dropped.
    name : str, default "polygon"

    Returns
    -------
    RigidObject

    Raises
    ------
    ValueError
        Fewer than 3 distinct vertices, repeated consecutive vertices, zero area, or
        edges that cross (the polygon is not simple).

    Examples
    --------
    >>> from milpgrasp import planar_object
    >>> sq = planar_object([[0, 0], [0, 2], [2, 2], [2, 0]])  # clockwise in, CCW stored
    >>> sq.center_of_mass.tolist(), sq.polygon[1].tolist()
    ([1.0, 1.0], [2.0, 0.0])
    """
    poly = as_float_array(vertices, "vertices", shape=(None, 2), copy=True)
    if len(poly) >= 2 and np.array_equal(poly[0], poly[-1]):
        poly = poly[:-1]
    if len(poly) < 3:
        raise ValueError(f"`vertices` must hold at least 3 distinct vertices of a polygon, got {len(poly)}")
    extent = float(np.linalg.norm(poly.max(axis=0) - poly.min(axis=0)))
    edge_len = np.linalg.norm(np.roll(poly, -1, axis=0) - poly, axis=1)
    if np.any(edge_len <= TOL.rank * max(extent, TOL.zero)):
        i = int(np.argmin(edge_len))
        raise ValueError(f"`vertices` must not repeat consecutive vertices (vertex {i} and {(i + 1) % len(poly)} coincide)")
    sing = np.linalg.svd(poly - poly.mean(axis=0), compute_uv=False)
    if sing[1] <= TOL.rank * sing[0]:
        raise ValueError("`vertices` must enclose a nonzero area (all vertices are collinear)")
    _check_simple(poly, 1e-12)
    area = _shoelace(poly)
    if abs(area) <= TOL.rank * extent**2:
        raise ValueError(f"`vertices` must enclose a nonzero area, got area {area:.3g}")
    if area < 0:  # clockwise: reverse, keeping vertex 0 first
        poly = np.roll(poly[::-1], 1, axis=0)
        area = -area
    # area centroid
    x, y = poly[:, 0], poly[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    c = x * yn - xn * y
    com = np.array([np.dot(x + xn, c), np.dot(y + yn, c)]) / (6.0 * area)
    com.flags.writeable = False
    poly.flags.writeable = False
    scale = float(np.linalg.norm(poly - com, axis=1).max())
    return RigidObject(name=str(name), center_of_mass=com, scale=scale, polygon=poly, watertight=True, com_method="area")
