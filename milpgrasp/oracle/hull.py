"""Q1 of polytopes by the facets of a convex hull (method ``"hull"``)."""

import numpy as np

#: Qhull is used for Q1 while the hull has at most this many points; beyond, the compiled cell search
#: (exact for polytopes too) is faster: in 6-D the hull's facets grow fast with its points (medians over
#: random sets of the vase and the shark, pyramids of 4-16 edges, k 3-15: Qhull 0.2-1x the cells' time up
#: to 80 points, 0.7-2.5x at 81-91, 1.2-8x from 113; at k = 7 with 32 edges 10-27x, 1.4-1.7 s a set).
_MAX_HULL_POINTS = 100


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
