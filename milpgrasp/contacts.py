"""Candidate contacts: points on an object's boundary with inward normals and tangent frames.

A :class:`ContactSet` is the input of :meth:`milpgrasp.SelectionProblem.from_contacts`.
Make one from an object with :func:`sample_contacts`, or from your own arrays.

Frames
------
At each contact the unit normal ``n`` points *into* the object (the direction in which a
finger pushes). The tangents complete a right-handed orthonormal frame:

* 3-D: ``tangents[i] = (t1, t2)`` with ``t1 x t2 = n``, i.e. ``det[t1, t2, n] = +1``;
* 2-D: ``tangents[i] = (t,)`` with ``det[t, n] = +1``, i.e. ``t = (n_y, -n_x)``.

Sampling schemes
----------------
``"faces"`` (the paper's, Section 7)
    The centres of ``n_candidates`` distinct faces drawn uniformly at random (every face
    equally likely, whatever its area). For a polygon, whose few edges could not supply
    many distinct candidates, ``n_candidates`` points evenly spaced along the perimeter
    with a random phase (corners skipped).
``"surface"``
    Points drawn uniformly with respect to area (perimeter length for a polygon): a face
    with probability proportional to its area, then a uniform point in it, by
    :func:`trimesh.sample.sample_surface` with the sampler's generator as its ``seed``
    (deterministic for a seed). Several candidates may share a face.

Which to use: on scanned meshes (many small faces of similar size) face centres are
close to uniform over the surface. CAD meshes (a few large triangles on flat sides, thin
strips around curved ones) put most face centres on the strips, often on a few rings or
planes; ``"surface"`` spreads the candidates over the area instead. ``milpgrasp select``
says so when most of a mesh's area is on few faces (:func:`face_area_concentration`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validation import SeedLike, as_float_array, as_rng, check_choice, check_int

if TYPE_CHECKING:
    from .objects import RigidObject

__all__ = ["ContactSet", "sample_contacts", "SCHEMES", "tangent_frames", "face_area_concentration"]

SCHEMES = ("faces", "surface")

_S = TypeVar("_S", bound=np.generic)


def _readonly(arr: NDArray[_S]) -> NDArray[_S]:
    arr = np.array(arr, copy=True)
    arr.flags.writeable = False
    return arr


#: Normal components this close (unit normals) are a tie in :func:`tangent_frames`' choice of helper axis.
FRAME_TIE = 1e-9


def tangent_frames(normals: ArrayLike) -> NDArray[np.float64]:
    """Right-handed orthonormal tangents for unit normals (in 3-D, from the coordinate axis least aligned
    with the normal, the first of those within :data:`FRAME_TIE` of it: the same frames for the same
    mesh at any scale or position).

    Parameters
    ----------
    normals : (n, 2) or (n, 3) float
        Unit normals.

    Returns
    -------
    tangents : (n, 1, 2) or (n, 2, 3) float
        ``det[t, n] = 1`` in 2-D, ``t1 x t2 = n`` in 3-D.
    """
    normals = np.asarray(normals, dtype=np.float64)
    if normals.shape[1] == 2:
        return np.stack([normals[:, 1], -normals[:, 0]], axis=1)[:, None, :]
    # the coordinate axis least aligned with n keeps t1 well conditioned; of axes tied to FRAME_TIE the
    # first, so that rounding does not turn a pyramid about its normal (a symmetric mesh's |n_y| = |n_z|,
    # scaled by 1000, gave 11 of a torus's 2,048 contacts other frames, and Q1 moved by up to 78%)
    size = np.abs(normals)
    axis = np.argmax(size <= size.min(axis=1, keepdims=True) + FRAME_TIE, axis=1)
    helper = np.zeros_like(normals)
    helper[np.arange(len(normals)), axis] = 1.0
    t1 = helper - np.einsum("ij,ij->i", helper, normals)[:, None] * normals
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = np.cross(normals, t1)
    return np.stack([t1, t2], axis=1)


class ContactSet:
    """Candidate contacts: points, inward unit normals, tangent frames and source faces.

    Parameters
    ----------
    points : (n_contacts, dim) float
        Contact positions, ``dim`` 2 (planar) or 3.
    normals : (n_contacts, dim) float
        Normals pointing into the object; normalised here (a zero normal is an error).
    tangents : (n_contacts, dim - 1, dim) float, optional
        Tangent frames (see the module docstring); computed when absent, checked for
        orthonormality and handedness when given.
    face_ids : (n_contacts,) int, optional
        The face (triangle or polygon edge) each contact lies on; -1 when unknown.
    center_of_mass : (dim,) float, optional
        The point torques are taken about; :meth:`SelectionProblem.from_contacts` uses it
        unless given one explicitly.
    name : str, optional
        The object's name.

    Examples
    --------
    >>> import numpy as np
    >>> from milpgrasp import ContactSet
    >>> c = ContactSet([[1.0, 0.0, 0.0]], [[-2.0, 0.0, 0.0]])
    >>> c.normals.tolist(), np.cross(*c.tangents[0]).tolist()
    ([[-1.0, 0.0, 0.0]], [-1.0, 0.0, 0.0])
    """

    def __init__(
        self,
        points: ArrayLike,
        normals: ArrayLike,
        tangents: ArrayLike | None = None,
        face_ids: ArrayLike | None = None,
        *,
        center_of_mass: ArrayLike | None = None,
        name: str | None = None,
    ) -> None:
        points = as_float_array(points, "points", ndim=2)
        n, dim = points.shape
        if dim not in (2, 3):
            raise ValueError(f"`points` must have 2 or 3 columns (planar or spatial contacts), got shape {points.shape}")
        if n == 0:
            raise ValueError("`points` must hold at least one contact")
        normals = as_float_array(normals, "normals", shape=(n, dim))
        length = np.linalg.norm(normals, axis=1)
        if np.any(length <= 1e-12):
            raise ValueError(f"`normals` must be nonzero vectors; row {int(np.argmin(length))} is zero")
        normals = normals / length[:, None]
        if tangents is None:
            tangents = tangent_frames(normals)
        else:
            tangents = as_float_array(tangents, "tangents", shape=(n, dim - 1, dim))
            frame = np.concatenate([tangents, normals[:, None, :]], axis=1)  # rows t.., n
            gram = np.einsum("nij,nkj->nik", frame, frame)
            if not np.allclose(gram, np.eye(dim), atol=1e-6):
                raise ValueError("`tangents` must be unit vectors orthogonal to each other and to the normal")
            if np.any(np.linalg.det(frame) < 0):
                raise ValueError("`tangents` must form a right-handed frame with the normal (det[t..., n] = +1)")
        if face_ids is None:
            face_ids = np.full(n, -1, dtype=np.int64)
        else:
            ids = np.asarray(face_ids)
            if ids.shape != (n,) or (ids.size and not np.issubdtype(ids.dtype, np.integer)):
                raise ValueError(f"`face_ids` must be an integer array of shape ({n},), got {ids.shape} {ids.dtype}")
            face_ids = ids.astype(np.int64)
        if center_of_mass is not None:
            center_of_mass = _readonly(as_float_array(center_of_mass, "center_of_mass", shape=(dim,)))
        self.points: NDArray[np.float64] = _readonly(points)
        self.normals: NDArray[np.float64] = _readonly(normals)
        self.tangents: NDArray[np.float64] = _readonly(tangents)
        self.face_ids: NDArray[np.int64] = _readonly(face_ids)
        self.center_of_mass: NDArray[np.float64] | None = center_of_mass
        self.name: str | None = None if name is None else str(name)

    @property
    def dim(self) -> int:
        """Dimension of the object's space (2 or 3)."""
        return self.points.shape[1]

    @property
    def wrench_dim(self) -> int:
        """Dimension of the wrench space: 3 for planar contacts, 6 for spatial ones."""
        return 3 if self.dim == 2 else 6

    def __len__(self) -> int:
        return len(self.points)

    def subset(self, indices: ArrayLike) -> ContactSet:
        """The contacts at `indices`, in that order."""
        idx = np.asarray(indices, dtype=np.int64)
        return ContactSet(
            self.points[idx],
            self.normals[idx],
            self.tangents[idx],
            self.face_ids[idx],
            center_of_mass=self.center_of_mass,
            name=self.name,
        )

    def transformed(self, rotation: ArrayLike | None = None, translation: ArrayLike | None = None) -> ContactSet:
        """The contacts moved rigidly, ``x -> rotation @ x + translation`` (frames rotated)."""
        d = self.dim
        rot = np.eye(d) if rotation is None else as_float_array(rotation, "rotation", shape=(d, d))
        shift = np.zeros(d) if translation is None else as_float_array(translation, "translation", shape=(d,))
        com = None if self.center_of_mass is None else rot @ self.center_of_mass + shift
        return ContactSet(
            self.points @ rot.T + shift,
            self.normals @ rot.T,
            self.tangents @ rot.T,
            self.face_ids,
            center_of_mass=com,
            name=self.name,
        )

    def __repr__(self) -> str:
        return f"ContactSet(n_contacts={len(self)}, dim={self.dim}, name={self.name!r})"


def sample_contacts(obj: RigidObject, n_candidates: int = 100, *, scheme: str = "faces", rng: SeedLike = 0) -> ContactSet:
    """Candidate contacts on a :class:`RigidObject`'s boundary.

    Parameters
    ----------
    obj : RigidObject
        From :func:`milpgrasp.load_object` or :func:`milpgrasp.planar_object`.
    n_candidates : int, default 100
        Number of candidates. For ``scheme="faces"`` on a mesh at most the number of faces.
    scheme : {"faces", "surface"}, default "faces"
        ``"faces"``: centres of distinct faces drawn uniformly (the paper's scheme);
        ``"surface"``: area-weighted uniform surface points
        (:func:`trimesh.sample.sample_surface`). See the module docstring.
    rng : int, numpy Generator or None, default 0
        Seed or generator.

    Returns
    -------
    ContactSet
        With ``face_ids`` (sorted for ``"faces"`` on a mesh), the object's centre of mass
        and name.

    Examples
    --------
    >>> from milpgrasp import load_object, sample_contacts
    >>> c = sample_contacts(load_object("brain"), 50, rng=1)
    >>> len(c), c.dim
    (50, 3)
    """
    from .objects import RigidObject

    if not isinstance(obj, RigidObject):
        raise TypeError(f"`obj` must be a RigidObject (see load_object, planar_object), got {type(obj).__name__}")
    n_candidates = check_int(n_candidates, "n_candidates", low=1)
    scheme = check_choice(scheme, "scheme", SCHEMES)
    gen = as_rng(rng)
    if obj.is_planar:
        points, normals, ids = _sample_polygon(obj, n_candidates, scheme, gen)
    elif obj.is_point_cloud:
        # a point cloud: its points are the candidates; both schemes draw distinct points
        # uniformly (a point stands for an equal share of the surface)
        if n_candidates > obj.n_faces:
            raise ValueError(f"`n_candidates` must be <= the number of points of {obj.name!r} ({obj.n_faces}), "
                             f"got {n_candidates}")
        ids = np.sort(gen.choice(obj.n_faces, size=n_candidates, replace=False))
        points = obj.face_centers[ids]
        normals = obj.inward_normals[ids]
    elif scheme == "faces":
        n_faces = obj.n_faces
        if n_candidates > n_faces:
            raise ValueError(
                f"`n_candidates` must be <= the number of faces of {obj.name!r} ({n_faces}) for "
                f"scheme='faces', got {n_candidates} (use scheme='surface' for more)"
            )
        ids = np.sort(gen.choice(n_faces, size=n_candidates, replace=False))
        points = obj.face_centers[ids]
        normals = obj.inward_normals[ids]
    else:
        from ._interrupt import import_deferred

        sample = import_deferred("trimesh.sample")  # trimesh's imports swallow a Ctrl-C

        assert obj.mesh is not None  # a RigidObject that is not planar has a mesh
        # trimesh draws from the Generator it is given (numpy returns a Generator unaltered
        # from default_rng), so a seed gives the same points everywhere
        points, ids = sample.sample_surface(obj.mesh, n_candidates, seed=gen)
        ids = np.asarray(ids, dtype=np.int64)
        normals = obj.inward_normals[ids]
    return ContactSet(points, normals, None, ids, center_of_mass=obj.center_of_mass, name=obj.name)


def _sample_polygon(
    obj: RigidObject, n: int, scheme: str, gen: np.random.Generator
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.intp]]:
    poly = obj.vertices  # the polygon
    edges = np.roll(poly, -1, axis=0) - poly
    lengths = np.linalg.norm(edges, axis=1)
    cum = np.concatenate([[0.0], np.cumsum(lengths)])
    perimeter = cum[-1]
    if scheme == "faces":
        s = (gen.random() + np.arange(n)) / n * perimeter
    else:
        s = np.sort(gen.random(n)) * perimeter
    ids = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(poly) - 1)
    frac = (s - cum[ids]) / lengths[ids]
    # keep clear of the corners, where the normal is undefined
    frac = np.clip(frac, 1e-6, 1 - 1e-6)
    points = poly[ids] + frac[:, None] * edges[ids]
    normals = obj.inward_normals[ids]
    return points, normals, ids



def face_area_concentration(obj: RigidObject, fraction: float = 0.1) -> float:
    """The share of a mesh's area held by its largest `fraction` of faces.

    Face-centre candidates (``scheme="faces"``) fall on faces in proportion to their
    number, not their area. On a CAD mesh (large flat triangles on plane sides, fans and
    thin strips on curved ones) most of the area is on a few faces, so the candidates
    crowd onto the small faces of edges and rings and miss the large ones;
    ``scheme="surface"`` samples by area. ``milpgrasp select`` says so above 0.5 (half
    the area on a tenth of the faces; the bundled scanned models are at 0.15-0.41).

    Parameters
    ----------
    obj : RigidObject
        A mesh (for a polygon the answer is 0: its candidates are spaced by length).
    fraction : float, default 0.1
        The share of the faces, largest first, whose area is summed.

    Returns
    -------
    float
        In (0, 1]; about `fraction` when every face has the same area (the number of
        faces summed is rounded, at least one).
    """
    if obj.is_planar:
        return 0.0
    areas = np.sort(np.asarray(obj.face_areas))[::-1]
    top = max(1, int(round(fraction * len(areas))))
    return float(areas[:top].sum() / areas.sum())
