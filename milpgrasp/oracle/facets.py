"""Facet enumeration for Q∞ of polytopes (method ``"facets"``), and the rank test for flat sets.

Two implementations visit the same normals: the compiled scan of :mod:`.kernels` (used once
the enumeration is large enough for numba's one-time start, about half a second per process,
to pay) and the vectorised numpy expansion of :func:`milpgrasp.metrics._zonotope_normals`
(the reference, and the path for small sets). The tests compare them.
"""

from math import comb

import numpy as np

from .._interrupt import import_deferred
from .._jit import available
from ..tolerances import TOL

#: Facet enumeration is used while it visits at most this many (dim-1)-subsets of edges.
_MAX_ENUMERATED = 1_500_000
#: From this many (dim-1)-subsets on, the compiled scan is used.
_COMPILED_FROM = 3_000
#: Lowest values the compiled scan keeps (duplicates of one facet among them are merged later).
_KEEP = 64


def _rank(x):
    if x.shape[0] == 0:
        return 0
    s = np.linalg.svd(x, compute_uv=False)
    return 0 if s[0] <= TOL.zero else int(np.sum(s > TOL.rank * s[0]))


def _facets(sets, best, *, compiled=None):
    """Q∞ of polytopes: ``phi_poly`` at +-every normal of ``dim - 1`` edge directions.

    `compiled` None chooses by size (``_COMPILED_FROM``); True or False forces a path.
    Returns the number of normals evaluated.
    """
    if compiled is None:  # (and compiled already: NumPy while the scan compiles, milpgrasp._jit)
        compiled = comb(sets.edges.shape[0], sets.dim - 1) >= _COMPILED_FROM and available(_KERNELS)
    if compiled:
        return _facets_compiled(sets, best)
    return _facets_reference(sets, best)


def _facets_reference(sets, best):
    """The numpy path: every normal in chunks, evaluated by ``sets.phi_poly``."""
    from ..metrics import _zonotope_normals

    n = 0
    for normals in _zonotope_normals(sets.edges):
        both = np.vstack([normals, -normals])
        best.add(sets.phi_poly(both), both)
        n += both.shape[0]
    return n


_KERNELS = "milpgrasp.oracle.kernels"


def _kernels():
    return import_deferred(_KERNELS)


def _scan(sets, edges, keep, threshold=np.inf, stop_below=-np.inf, want=1):
    """The compiled scan of `sets` over `edges` (:func:`.kernels.facet_scan`): ``(normals
    evaluated, complete, values, directions)``, the `keep` lowest values and their normals."""
    vals = np.full(keep, np.inf)
    dirs = np.zeros((keep, sets.dim))
    # fresh writeable copies: numba compiles (and caches) one specialisation per array type
    n, complete = _kernels().facet_scan(np.array(edges, dtype=np.float64, order="C"),
                                        np.array(sets.verts, dtype=np.float64, order="C"),
                                        np.array(sets.center, dtype=np.float64, order="C"), vals, dirs,
                                        threshold, stop_below, want)
    return n, complete, vals, dirs


def _facets_compiled(sets, best):
    """The compiled scan; its lowest values are re-evaluated by ``sets.phi_poly`` (numpy)."""
    n, _, vals, dirs = _scan(sets, sets.edges, max(_KEEP, 8 * best.count))
    found = np.isfinite(vals)
    if found.any():
        d = dirs[found]
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        best.add(sets.phi_poly(d), d)
    return int(n)
