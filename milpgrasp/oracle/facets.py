"""Facet enumeration for Q∞ of polytopes (method ``"facets"``), and the rank test for flat sets."""

import numpy as np

from ..tolerances import TOL

#: Facet enumeration is used while it visits at most this many (dim-1)-subsets of edges.
_MAX_ENUMERATED = 1_500_000


def _rank(x):
    if x.shape[0] == 0:
        return 0
    s = np.linalg.svd(x, compute_uv=False)
    return 0 if s[0] <= TOL.zero else int(np.sum(s > TOL.rank * s[0]))


def _facets(sets, best):
    """Q∞ of polytopes: ``phi_poly`` at +-every normal of ``dim - 1`` edge directions."""
    from ..metrics import _zonotope_normals

    n = 0
    for normals in _zonotope_normals(sets.edges):
        both = np.vstack([normals, -normals])
        best.add(sets.phi_poly(both), both)
        n += both.shape[0]
    return n
