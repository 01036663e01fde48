"""The selection problem: the table every solver takes.

A :class:`SelectionProblem` holds the support table ``support[j, i] = h_{W_i}(y_j)``
(directions x candidates), the offset ``offset[j] = y_j . x_c`` of the disturbance
centre, the number ``k`` of candidates to choose and the metric. For a set ``S`` the
per-direction objectives are

* ``"qinf"``: ``f_j(S) = sum_{i in S} support[j, i] - offset[j]``,
* ``"q1"``:   ``f_j(S) = max_{i in S} support[j, i] - offset[j]``,

the *margin* is ``min_j f_j(S)`` and the *quality* (the residual radius about the
disturbance centre) is ``max(margin, 0)`` (errata 5: the margin goes negative when the
set does not reach the centre, the residual radius is then 0).
"""

import numpy as np

from ._validation import as_float_array, check_choice, check_int

__all__ = ["SelectionProblem", "METRICS"]

METRICS = ("qinf", "q1")


def _frozen(arr):
    arr = np.array(arr, dtype=np.float64, copy=True, order="C")
    arr.flags.writeable = False
    return arr


class SelectionProblem:
    """Choose ``k`` of ``n_candidates`` columns of a support table to maximise the margin.

    Most users build one with :meth:`from_table` or :meth:`from_contacts`.

    Parameters
    ----------
    support : (n_directions, n_candidates) float
        ``support[j, i]`` is the support function of candidate ``i``'s wrench set in
        direction ``j``.
    k : int
        Number of candidates to select, ``1 <= k <= n_candidates``.
    metric : {"qinf", "q1"}
        ``"qinf"`` sums the selected columns (Minkowski sum: a budget on each contact's
        effort), ``"q1"`` takes their maximum (convex hull with the origin: a budget on
        the sum of efforts).
    offset : (n_directions,) float, optional
        Support of the disturbance centre, ``y_j . x_c``; zeros by default.
    geometry : object, optional
        Where the table came from (directions, normalised wrenches, friction model,
        contacts); kept for exact re-evaluation and plots. Solvers never look at it.
    """

    def __init__(self, support, k, *, metric="qinf", offset=None, geometry=None):
        support = as_float_array(support, "support", ndim=2)
        n_directions, n_candidates = support.shape
        if n_directions == 0 or n_candidates == 0:
            raise ValueError(f"`support` must have at least one direction and one candidate, got shape {support.shape}")
        self.metric = check_choice(metric, "metric", METRICS)
        self.k = check_int(k, "k", low=1, high=n_candidates)
        if offset is None:
            offset = np.zeros(n_directions)
        offset = as_float_array(offset, "offset", shape=(n_directions,))
        self.support = _frozen(support)
        self.offset = _frozen(offset)
        self.geometry = geometry

    # -- construction ---------------------------------------------------------------
    @classmethod
    def from_table(cls, support, k, *, metric="qinf", offset=None):
        """A problem from any table, with no geometry behind it.

        Parameters
        ----------
        support : (n_directions, n_candidates) float
        k : int
        metric : {"qinf", "q1"}
        offset : (n_directions,) float, optional

        Examples
        --------
        >>> import numpy as np
        >>> from milpgrasp import SelectionProblem
        >>> p = SelectionProblem.from_table(np.array([[1.0, 0.0, 0.5], [0.0, 1.0, 0.5]]), 2)
        >>> p.margin([0, 1])
        1.0
        """
        return cls(support, k, metric=metric, offset=offset)

    def with_k(self, k):
        """The same table with another ``k``."""
        return type(self)(self.support, k, metric=self.metric, offset=self.offset, geometry=self.geometry)

    # -- sizes ----------------------------------------------------------------------
    @property
    def n_directions(self):
        """Number of rows (sampled directions) of the table."""
        return self.support.shape[0]

    @property
    def n_candidates(self):
        """Number of columns (candidate contacts) of the table."""
        return self.support.shape[1]

    # -- evaluation -----------------------------------------------------------------
    def check_selection(self, selected, *, exact_k=True):
        """Return `selected` as a sorted int array of distinct valid indices.

        Raises ValueError when an index is out of range or repeated, or (with
        ``exact_k``) when there are not exactly ``k`` of them.
        """
        arr = np.asarray(selected)
        if arr.ndim != 1 or (arr.size and not np.issubdtype(arr.dtype, np.integer)):
            if arr.ndim == 1 and arr.size and np.all(np.mod(arr, 1) == 0):
                arr = arr.astype(np.int64)
            else:
                raise ValueError(f"`selected` must be a 1-D sequence of integer indices, got {selected!r}")
        arr = np.sort(arr.astype(np.int64))
        if arr.size and (arr[0] < 0 or arr[-1] >= self.n_candidates):
            raise ValueError(f"`selected` indices must lie in [0, {self.n_candidates - 1}], got {arr.tolist()}")
        if np.any(np.diff(arr) == 0):
            raise ValueError(f"`selected` indices must be distinct, got {arr.tolist()}")
        if exact_k and arr.size != self.k:
            raise ValueError(f"`selected` must hold exactly k={self.k} indices, got {arr.size}")
        return arr

    def values(self, selected):
        """Per-direction objectives ``f_j(selected)``, shape ``(n_directions,)``."""
        sel = self.check_selection(selected, exact_k=False)
        if sel.size == 0:
            return -self.offset.copy() if self.metric == "qinf" else np.full(self.n_directions, -np.inf)
        cols = self.support[:, sel]
        agg = cols.sum(axis=1) if self.metric == "qinf" else cols.max(axis=1)
        return agg - self.offset

    def margin(self, selected):
        """The raw max-min value ``min_j f_j(selected)`` (negative if the centre is not reached)."""
        return float(self.values(selected).min())

    def quality(self, selected):
        """The sampled residual radius about the disturbance centre, ``max(margin, 0)``."""
        return max(self.margin(selected), 0.0)

    def __repr__(self):
        return (
            f"SelectionProblem(metric={self.metric!r}, k={self.k}, n_directions={self.n_directions}, "
            f"n_candidates={self.n_candidates})"
        )
