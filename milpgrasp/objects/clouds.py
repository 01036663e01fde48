"""Point clouds as rigid objects: normals estimated by local PCA and oriented outwards, the
centre of mass from the points' convex hull unless given (a :class:`PointCloudWarning` says
which were approximated)."""

from __future__ import annotations

import warnings

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import as_float_array, check_int
from .rigid import PointCloudWarning, RigidObject, _cloud_object, _convex_hull

__all__ = ["point_cloud_object", "NORMAL_NEIGHBOURS"]

#: Neighbours of the local PCA that estimates a point cloud's normals.
NORMAL_NEIGHBOURS = 16
#: Points of a cloud closer than this (relative to its size) are one point to the normals' estimate.
DUPLICATE_TOL = 1e-9
#: Given normals pointing into the object at more than this share of the points on its convex hull are
#: warned about (at more than half they are refused).
INWARD_WARN = 0.05
#: Clouds of more points are tested on a fixed sample of this many.
_INWARD_SAMPLE = 50_000


def _estimate_normals(points: NDArray[np.float64], neighbours: int) -> NDArray[np.float64]:
    """Unit normals by local PCA, oriented consistently (Hoppe et al. 1992) and outwards.

    Each normal is the least-variance axis of the point's `neighbours` nearest points. The
    signs are made to agree along a minimum spanning tree of the neighbour graph weighted by
    ``1 - |n_i . n_j|`` (smooth turns first), starting from the point farthest from the
    centroid, whose normal points away from it (outwards on any shape). Points repeated (to
    :data:`DUPLICATE_TOL` of the cloud's size: overlapping scans) are one point here, whose normal
    each copy takes: a neighbourhood of copies has no least-variance axis (with each point of a
    sphere repeated 20 times, 95% of the normals were a coordinate axis).
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    n = len(points)
    pairs = cKDTree(points).query_pairs(DUPLICATE_TOL * float(np.ptp(points, axis=0).max()), output_type="ndarray")
    _, inverse = connected_components(coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n)),
                                      directed=False)
    _, first = np.unique(inverse, return_index=True)  # (the first point of each group stands for it)
    distinct = points[first]
    if len(distinct) < 4:
        raise ValueError(f"`points` holds only {len(distinct)} distinct points (to {DUPLICATE_TOL:g} of its size); "
                         "at least 4 not in a plane are needed")
    return _pca_normals(distinct, neighbours)[inverse]


def _pca_normals(points: NDArray[np.float64], neighbours: int) -> NDArray[np.float64]:
    """:func:`_estimate_normals` of distinct points."""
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


def _inward_on_hull(points: NDArray[np.float64], normals: NDArray[np.float64]) -> tuple[int, int]:
    """How many of the points on the convex hull of `points` have a normal pointing into it (below -0.1
    against the mean outward normal of their hull facets), and how many points it has (of a fixed sample of
    :data:`_INWARD_SAMPLE` points in a larger cloud); (0, 0) when the points span no volume."""
    from scipy.spatial import ConvexHull, QhullError

    if len(points) > _INWARD_SAMPLE:  # (a fixed sample of a large cloud: the test is of orientation)
        keep = np.random.default_rng(0).choice(len(points), _INWARD_SAMPLE, replace=False)
        points, normals = points[keep], normals[keep]
    centre = points.mean(axis=0)
    size = float(np.abs(points - centre).max()) or 1.0
    try:
        hull = ConvexHull((points - centre) / size)
    except (QhullError, ValueError):
        return 0, 0
    corners = hull.simplices.ravel()
    outward = np.column_stack([np.bincount(corners, weights=np.repeat(hull.equations[:, c], hull.simplices.shape[1]),
                                           minlength=len(points)) for c in range(3)])
    on_hull = hull.vertices
    length = np.linalg.norm(outward[on_hull], axis=1)
    cosine = np.einsum("ij,ij->i", outward[on_hull], normals[on_hull]) / np.where(length > 0, length, 1.0)
    return int(np.count_nonzero(cosine < -0.1)), len(on_hull)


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
        Outward normals (any nonzero length). Normals pointing into the object at more than half of
        the points on the convex hull are refused (at more than :data:`INWARD_WARN` of them, a
        :class:`PointCloudWarning`). Without them they are estimated by local PCA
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
        inward, on_hull = _inward_on_hull(pts, nrm)
        of = f" (of a sample of {_INWARD_SAMPLE:,} points)" if len(pts) > _INWARD_SAMPLE else ""
        if inward > on_hull / 2:
            raise ValueError(f"`normals` point into the object at {inward} of the {on_hull} points on the convex "
                             f"hull of `points`{of}: give outward normals (e.g. `-normals`), or none to estimate them")
        if inward > max(1, INWARD_WARN * on_hull):
            approximated.append(f"`normals` point into the object at {inward} of the {on_hull} points on its convex "
                                f"hull{of}: check their orientation (contacts are taken as pushing against them)")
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
