"""A rigid object, :class:`RigidObject`, and the constructors its rigid motions re-run.

What the contact samplers and :meth:`milpgrasp.SelectionProblem.from_contacts` need from a
shape: its boundary (a mesh's triangles, a polygon's edges, a point cloud's points), its
centre of mass and a length scale (see :mod:`milpgrasp.objects` for how each is found).
:meth:`RigidObject.transformed` makes the moved object as its kind is made, so what a kind
ends in lives here: a finished mesh (outward winding, centre of mass: ``_from_mesh``), a
point cloud's arrays (``_cloud_object``) and a planar polygon (:func:`planar_object`, all of
it). A mesh's validation (:mod:`.meshes`), a cloud's normals (:mod:`.clouds`) and reading
files (:mod:`.files`) stand above.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._interrupt import import_deferred
from .._validation import as_float_array
from ..tolerances import TOL

if TYPE_CHECKING:
    import trimesh

__all__ = ["RigidObject", "MeshWarning", "PointCloudWarning", "planar_object", "MeshArrays"]


class MeshWarning(UserWarning):
    """A mesh was usable but not as expected (not watertight, rewound, inverted, several bodies)."""


class PointCloudWarning(MeshWarning):
    """A point cloud was loaded with approximations (estimated normals, centre of mass from its hull)."""


@dataclass(frozen=True, eq=False)
class MeshArrays:
    """A finished mesh as arrays: what the samplers read, without trimesh (see :mod:`.cache`).

    Attributes
    ----------
    vertices : (n_vertices, 3) float
    faces : (n_faces, 3) int
    face_normals : (n_faces, 3) float
        Unit outward normals (trimesh's ``face_normals`` of the finished mesh).
    triangles_center : (n_faces, 3) float
    area_faces : (n_faces,) float
    """

    vertices: NDArray[np.float64]
    faces: NDArray[np.int64]
    face_normals: NDArray[np.float64]
    triangles_center: NDArray[np.float64]
    area_faces: NDArray[np.float64]

    @classmethod
    def of(cls, mesh: trimesh.Trimesh) -> MeshArrays:
        """The arrays of a finished trimesh mesh (copies, read-only)."""
        made = cls(np.array(mesh.vertices, dtype=np.float64), np.array(mesh.faces, dtype=np.int64),
                   np.array(mesh.face_normals, dtype=np.float64), np.array(mesh.triangles_center, dtype=np.float64),
                   np.array(mesh.area_faces, dtype=np.float64))
        for a in (made.vertices, made.faces, made.face_normals, made.triangles_center, made.area_faces):
            a.flags.writeable = False
        return made

    def trimesh(self) -> trimesh.Trimesh:
        """The trimesh mesh of these arrays (nothing merged or reordered: the same faces and normals)."""
        trimesh = import_deferred("trimesh")
        return trimesh.Trimesh(vertices=np.array(self.vertices), faces=np.array(self.faces),
                               face_normals=np.array(self.face_normals), process=False, validate=False)


class _MeshSlot:
    """The ``mesh`` field of :class:`RigidObject`: a trimesh mesh, made from its :class:`MeshArrays`
    when first read (an object loaded from the mesh cache imports no trimesh until then)."""

    def __get__(self, obj: Any, owner: Any = None) -> trimesh.Trimesh | None:
        if obj is None:
            return None  # the field's default
        value = obj.__dict__.get("_mesh")
        if isinstance(value, MeshArrays):
            value = obj.__dict__["_mesh"] = value.trimesh()
        return value

    def __set__(self, obj: Any, value: trimesh.Trimesh | MeshArrays | None) -> None:
        obj.__dict__["_mesh"] = value  # only __init__ gets here: the class is frozen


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
        The triangle mesh (3-D objects), faces wound outwards when watertight. An object
        loaded from the mesh cache (:mod:`milpgrasp.objects.cache`) is given its
        :class:`MeshArrays` instead, and makes the trimesh mesh when ``mesh`` is first read.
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
    mesh: _MeshSlot = _MeshSlot()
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
    def _arrays(self) -> MeshArrays | None:
        """The mesh's arrays while no trimesh mesh was made from them (a load from the cache)."""
        value = self.__dict__.get("_mesh")
        return value if isinstance(value, MeshArrays) else None

    @property
    def _faces_of(self) -> MeshArrays | trimesh.Trimesh:
        """What the mesh's per-face arrays are read from: its cached arrays, else its trimesh mesh
        (both name them alike), so a load from the cache makes no trimesh mesh for them."""
        return self._arrays or self._trimesh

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
        if self.polygon is not None:
            return len(self.polygon)
        return len(self._faces_of.faces)

    @property
    def vertices(self) -> NDArray[np.float64]:
        """(n_vertices, dim) float: the mesh's or the polygon's vertices."""
        if self.points is not None:
            return self.points
        return self.polygon if self.polygon is not None else np.asarray(self._faces_of.vertices)

    # -- boundary elements -----------------------------------------------------------
    @property
    def face_centers(self) -> NDArray[np.float64]:
        """(n_faces, dim) float: triangle centroids, or edge midpoints of a polygon."""
        if self.polygon is not None:
            return 0.5 * (self.polygon + np.roll(self.polygon, -1, axis=0))
        if self.points is not None:
            return self.points
        return np.asarray(self._faces_of.triangles_center)

    @property
    def face_areas(self) -> NDArray[np.float64]:
        """(n_faces,) float: triangle areas, or edge lengths of a polygon."""
        if self.polygon is not None:
            return np.linalg.norm(np.roll(self.polygon, -1, axis=0) - self.polygon, axis=1)
        if self.points is not None:
            return np.ones(len(self.points))  # a point cloud: every point weighs the same
        return np.asarray(self._faces_of.area_faces)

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
        # the faces' own cross products, normalised (trimesh zeroes a normal shorter than an absolute 1e-12:
        # every face of a box 3e-7 across)
        tri = np.asarray(self._faces_of.vertices)[np.asarray(self._faces_of.faces)]
        cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        return -cross / np.linalg.norm(cross, axis=1, keepdims=True)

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


# -- what each kind ends in ------------------------------------------------------------
def _from_mesh(mesh: trimesh.Trimesh, name: str, source: str | None, *, repair: bool, stacklevel: int) -> RigidObject:
    trimesh = import_deferred("trimesh")  # trimesh's imports swallow a Ctrl-C (see _interrupt)

    watertight = bool(mesh.is_watertight)
    if watertight:
        if not mesh.is_winding_consistent:
            trimesh.repair.fix_winding(mesh)
            warnings.warn(f"mesh {name!r}: inconsistent face winding was fixed", MeshWarning, stacklevel=stacklevel)
        with np.errstate(divide="ignore", invalid="ignore"):  # (trimesh's centroid divides by a volume that
            if mesh.volume < 0:                               # bodies wound both ways can cancel to 0)
                mesh.invert()
        inverted, overlapping = _orient_bodies(mesh) if mesh.body_count > 1 else (0, 0)  # (after: a cavity stays one)
        if inverted:
            warnings.warn(f"mesh {name!r}: {inverted} of its {mesh.body_count} bodies were inside out (not "
                          "inside another body, with a negative volume) and were inverted", MeshWarning,
                          stacklevel=stacklevel)
        if overlapping:
            warnings.warn(f"mesh {name!r}: {overlapping} of its bodies lie inside another: the centre of mass "
                          "counts their overlap twice, and their faces are inside the solid (candidates there "
                          "cannot be touched); merge the bodies into one surface", MeshWarning, stacklevel=stacklevel)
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


def _orient_bodies(mesh: trimesh.Trimesh) -> tuple[int, int]:
    """Invert, in place, the bodies (connected components) of a watertight `mesh` wound inside out: a body of
    negative signed volume that no body of positive volume holds (one inside another is a cavity, rightly
    negative). Returns how many were inverted, and how many solid bodies then lie inside the others (their
    winding number at a vertex of the body, up to :data:`_OVERLAP_BODIES` bodies). Without it, a mesh of two
    boxes, one inside out, loaded with outward "inward" normals on that box and a centre of mass outside both
    (or 1e16 away where their volumes cancelled)."""
    trimesh = import_deferred("trimesh")
    faces = np.asarray(mesh.faces)
    tri = np.asarray(mesh.vertices)[faces]
    signed = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])) / 6.0
    bodies = trimesh.graph.connected_components(mesh.face_adjacency, nodes=np.arange(len(faces)), min_len=1)
    volumes = [float(signed[b].sum()) for b in bodies]
    solid = [tri[b] for b, v in zip(bodies, volumes) if v > 0.0]
    flip = [i for i, (b, v) in enumerate(zip(bodies, volumes))
            if v < 0.0 and not any(_winding_number(s, tri[b[0], 0]) > 0.5 for s in solid)]
    if flip:
        faces = faces.copy()
        for i in flip:
            faces[bodies[i]] = faces[bodies[i]][:, ::-1]
        mesh.faces = faces
        tri = np.asarray(mesh.vertices)[faces]
    overlapping = 0
    if len(bodies) <= _OVERLAP_BODIES:
        for i, b in enumerate(bodies):
            if volumes[i] > 0.0 or i in flip:  # (a solid now)
                others = np.concatenate([tri[o] for j, o in enumerate(bodies) if j != i])
                overlapping += _winding_number(others, tri[b[0], 0]) > 0.5
    return len(flip), overlapping


#: Bodies up to which :func:`_orient_bodies` looks for solids inside others (each look reads every face).
_OVERLAP_BODIES = 64


def _winding_number(triangles: NDArray[np.float64], point: NDArray[np.float64]) -> float:
    """The winding number of the closed surface `triangles` (n, 3, 3) about `point`: the triangles' solid
    angles (Van Oosterom and Strackee) over 4 pi; 1 inside an outward body, 0 outside (no ray to cast)."""
    a, b, c = (triangles[:, i] - point for i in range(3))
    la, lb, lc = (np.linalg.norm(v, axis=1) for v in (a, b, c))
    num = np.einsum("ij,ij->i", a, np.cross(b, c))
    den = la * lb * lc + np.einsum("ij,ij->i", a, b) * lc + np.einsum("ij,ij->i", a, c) * lb \
        + np.einsum("ij,ij->i", b, c) * la
    return float(2.0 * np.arctan2(num, den).sum() / (4.0 * np.pi))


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


def _convex_hull(points: NDArray[np.float64]) -> trimesh.Trimesh:
    """The convex hull of `points`, built on them centred and scaled to unit size and mapped back (trimesh
    merges vertices closer than an absolute 1e-8: a cloud a micrometre across lost 17% of its centre of
    mass to it, and a smaller one was refused as flat)."""
    trimesh = import_deferred("trimesh")
    centre = points.mean(axis=0)
    size = float(np.abs(points - centre).max())
    size = size if size > 0.0 else 1.0
    with np.errstate(divide="ignore", invalid="ignore"):  # (trimesh divides by a flat hull's volume, 0)
        unit = trimesh.convex.convex_hull((points - centre) / size)
        hull = trimesh.Trimesh(vertices=unit.vertices * size + centre, faces=unit.faces, process=False)
        hull.mass_properties  # noqa: B018  (computed, and cached, here)
    return hull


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
