"""Clarabel's solver without ``scipy.sparse``: its matrices as plain compressed-column arrays.

Clarabel's Python binding reads a matrix's ``shape``, ``indptr``, ``indices``, ``data`` and
``has_canonical_format`` (what a ``scipy.sparse.csc_matrix`` has); it does not need the class. The
oracle's cone programmes (:mod:`.cones`) and projection (:mod:`.projection`) are its only users of
sparse matrices in a solve with friction, and importing ``scipy.sparse`` for them cost about 0.1 CPU s
of every command-line solve with Coulomb or soft-finger contacts (issue 25). :func:`solver` hands
Clarabel the plain arrays, and falls back to ``scipy.sparse`` should a Clarabel version refuse them.
"""

import numpy as np


class CscMatrix:
    """A matrix in compressed-column form, as Clarabel reads it.

    Parameters
    ----------
    data : (nnz,) float
    indices : (nnz,) int
        The row of each entry, column by column, rows ascending within a column.
    indptr : (n_cols + 1,) int
    shape : (int, int)
    """

    has_canonical_format = True

    def __init__(self, data, indices, indptr, shape):
        self.data = np.ascontiguousarray(data, dtype=np.float64)
        self.indices = np.ascontiguousarray(indices, dtype=np.int64)
        self.indptr = np.ascontiguousarray(indptr, dtype=np.int64)
        self.shape = (int(shape[0]), int(shape[1]))
        self.nnz = int(self.data.size)

    @classmethod
    def from_dense(cls, dense, pattern=None):
        """The entries of `dense` (m, n) where `pattern` (m, n) bool is True (default: the nonzeros)."""
        dense = np.asarray(dense, dtype=np.float64)
        if pattern is None:
            pattern = dense != 0.0
        cols, rows = np.nonzero(pattern.T)  # column by column, rows ascending
        indptr = np.concatenate([[0], np.cumsum(pattern.sum(axis=0))])
        return cls(dense[rows, cols], rows, indptr, dense.shape)

    def to_scipy(self):
        """The same matrix as a ``scipy.sparse.csc_matrix`` (the fallback)."""
        import scipy.sparse as sp

        return sp.csc_matrix((self.data, self.indices, self.indptr), shape=self.shape)


def solver(p, q, a, b, cones, settings):
    """``clarabel.DefaultSolver(p, q, a, b, cones, settings)`` with `p`, `a` :class:`CscMatrix`; by
    ``scipy.sparse`` matrices when this Clarabel does not take the plain arrays."""
    import clarabel

    try:
        return clarabel.DefaultSolver(p, q, a, b, cones, settings)
    except (TypeError, AttributeError, ValueError):
        return clarabel.DefaultSolver(p.to_scipy(), q, a.to_scipy(), b, cones, settings)
