"""Q1 of polytopes by the facets of a convex hull (method ``"hull"``)."""

import numpy as np

#: Qhull is used for Q1 while the hull has at most this many points.
_MAX_HULL_POINTS = 500


def _hull(sets, best):
    """Q1 of polytopes: the facets of ``ConvexHull(0, vertices)``."""
    from scipy.spatial import ConvexHull, QhullError

    dim = sets.dim
    pts = np.vstack([np.zeros((1, dim)), sets.verts.reshape(-1, dim)])
    try:
        eq = ConvexHull(pts).equations
    except QhullError:
        return None
    normals = eq[:, :dim] / np.linalg.norm(eq[:, :dim], axis=1, keepdims=True)
    best.add(sets.phi_poly(normals), normals)
    return normals.shape[0]
