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

An optional set of *conflicts* (pairs of candidates that may not both be selected, e.g.
vehicles closer than a minimum separation) restricts the feasible ``k``-sets; every
method honours it (see :attr:`SelectionProblem.conflicts`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validation import as_float_array, check_choice, check_int
from .conflict_graph import adjacency, conflict_pairs, greedy_independent, independent_set
from .problem_geometry import DEFAULT_MAX_TABLE_BYTES, METRICS, ProblemGeometry, _frozen, contact_table, table_bytes

__all__ = ["SelectionProblem", "ProblemGeometry", "METRICS", "DEFAULT_MAX_TABLE_BYTES", "table_bytes", "direction_rows"]


def _check_magnitude(support: np.ndarray, offset: np.ndarray, k: int) -> None:
    """Refuse a table whose margins overflow: a margin sums ``k`` entries and an offset, and
    gaps subtract two margins, so ``2 (k max|support| + max|offset|)`` must be finite."""
    size = float(np.abs(support).max()) * k + float(np.abs(offset).max())
    if not np.isfinite(2.0 * size):
        raise ValueError(
            f"`support` and `offset` are too large for float64: a margin sums k={k} entries of up to "
            f"{float(np.abs(support).max()):.3g} (and an offset of up to {float(np.abs(offset).max()):.3g}), and "
            "margins, bounds and gaps would overflow; divide both by a constant (the same sets are optimal)"
        )


class _Rows:
    """Arrays that gain rows at the end, shared by a chain of :meth:`SelectionProblem.with_directions`.

    Each problem of the chain holds read-only views of the first ``n`` rows of the same
    buffers. Appending to the newest one writes past its ``n`` (no view sees those rows) and
    doubles the capacity when full; appending to an older one (a branch of the chain) copies.
    """

    def __init__(self, buffers: list[np.ndarray], n: int) -> None:
        self.buffers = buffers
        self.n = n  # rows written; every view of these buffers has at most this many
        self.views = [self._view(b, n) for b in buffers]

    @staticmethod
    def _view(buffer: np.ndarray, n: int) -> np.ndarray:
        view = buffer[:n]
        view.flags.writeable = False
        return view

    @classmethod
    def append(cls, owner: Any, arrays: list[np.ndarray], extra: list[np.ndarray]) -> _Rows:
        n, m = arrays[0].shape[0], extra[0].shape[0]
        rows: _Rows | None = owner._rows
        if rows is None or rows.n != n or rows.buffers[0].shape[0] < n + m:
            capacity = max(2 * (n + m), 64)
            buffers = [np.empty((capacity,) + a.shape[1:], dtype=np.float64) for a in arrays]
            for b, a in zip(buffers, arrays):
                b[:n] = a
        else:
            buffers = rows.buffers
        for b, e in zip(buffers, extra):
            b[n:n + m] = e
        grown = cls(buffers, n + m)
        if rows is not None and rows.buffers is buffers:
            rows.n = n + m  # the owner's views keep their n rows; the rows past them are taken
        return grown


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
    conflicts : (m, 2) int, optional
        Pairs of candidates that may not both be selected. Each row holds two distinct
        indices in ``[0, n_candidates)``; the pairs are stored as :attr:`conflicts`
        (each pair sorted, duplicates dropped, rows in lexicographic order). A selection
        holding both ends of a pair is infeasible: :meth:`check_selection` refuses it and
        every method returns a conflict-free set. Whether a conflict-free ``k``-set exists
        at all is decided exactly by :meth:`find_feasible_set`
        (:func:`milpgrasp.solve` raises ValueError before solving when none does).
    """

    def __init__(
        self,
        support: Any,
        k: int,
        *,
        metric: str = "qinf",
        offset: Any = None,
        geometry: Any = None,
        conflicts: Any = None,
    ) -> None:
        support = as_float_array(support, "support", ndim=2)
        n_directions, n_candidates = support.shape
        if n_directions == 0 or n_candidates == 0:
            raise ValueError(f"`support` must have at least one direction and one candidate, got shape {support.shape}")
        self.metric = check_choice(metric, "metric", METRICS)
        self.k = check_int(k, "k", low=1, high=n_candidates)
        if offset is None:
            offset = np.zeros(n_directions)
        offset = as_float_array(offset, "offset", shape=(n_directions,))
        _check_magnitude(support, offset, self.k)
        self.support = _frozen(support)
        self.offset = _frozen(offset)
        self.geometry = geometry
        self.conflicts = conflict_pairs(conflicts, n_candidates)
        self._graph: tuple[np.ndarray, np.ndarray] | None = None
        self._feasible: np.ndarray | None = None  # the conflict-free k-set found, once searched
        self._feasible_searched = False
        self._rows: _Rows | None = None  # the growable buffers of with_directions' chain

    # -- construction ---------------------------------------------------------------
    @classmethod
    def from_table(
        cls, support: Any, k: int, *, metric: str = "qinf", offset: Any = None, conflicts: Any = None
    ) -> SelectionProblem:
        """A problem from any table, with no geometry behind it.

        Parameters
        ----------
        support : (n_directions, n_candidates) float
        k : int
        metric : {"qinf", "q1"}
        offset : (n_directions,) float, optional
        conflicts : (m, 2) int, optional
            Pairs of candidates that may not both be selected.

        Examples
        --------
        >>> import numpy as np
        >>> from milpgrasp import SelectionProblem
        >>> p = SelectionProblem.from_table(np.array([[1.0, 0.0, 0.5], [0.0, 1.0, 0.5]]), 2)
        >>> p.margin([0, 1])
        1.0
        >>> q = SelectionProblem.from_table(p.support, 2, conflicts=[[1, 0]])
        >>> q.conflicts.tolist(), q.feasible([0, 1]), q.feasible([0, 2])
        ([[0, 1]], False, True)
        """
        return cls(support, k, metric=metric, offset=offset, conflicts=conflicts)

    @classmethod
    def from_contacts(
        cls,
        contacts: Any,
        k: int,
        *,
        metric: str = "qinf",
        friction: Any = None,
        disturbances: Any = None,
        gravity: Any = None,
        resolution: int = 3,
        directions: Any = None,
        center_of_mass: Any = None,
        normalize: bool = True,
        max_table_bytes: int = DEFAULT_MAX_TABLE_BYTES,
    ) -> SelectionProblem:
        """The support table of candidate contacts (the paper's Sections 3-5).

        Parameters
        ----------
        contacts : ContactSet
            Candidate contacts (:func:`milpgrasp.sample_contacts` or user arrays).
        k : int
            Number of contacts to select, ``1 <= k <= len(contacts)``.
        metric : {"qinf", "q1"}, default "qinf"
        friction : FrictionModel or str, default Frictionless()
            ``Frictionless()``, ``Coulomb(mu)``, ``PyramidFriction(mu, edges)``,
            ``SoftFinger(mu, torsional_mu)`` (spatial contacts only), or a name accepted by
            :func:`milpgrasp.friction.friction_model`.
        disturbances : (n_disturbances, dim) float, optional
            Wrenches that will be *applied to* the object (``dim`` = 6 for spatial contacts,
            ``(fx, fy, fz, tx, ty, tz)`` with torques about the centre of mass; 3 for planar,
            ``(fx, fy, torque)``). Their minimum-volume ellipsoid defines the wrench norm and,
            through its centre, the mean load. Without them the norm comes from the ellipsoid
            of the contacts' normal wrenches and the mean load is zero; frictional contacts whose
            normal wrenches do not span the wrench space (a ball, a body of revolution: every
            normal meets the centre or the axis) get the ellipsoid of their friction boxes
            (normal wrench +- ``mu`` times each tangential one, :func:`milpgrasp.problem_geometry._fitted_wrenches`).
        gravity : float or (dim_space,) float, optional
            The object's weight, applied at the centre of mass: a force vector (3 components,
            2 for planar contacts) or a magnitude ``g >= 0`` meaning ``(0, 0, -g)``
            (``(0, -g)`` planar). Units: one contact's effort budget (a unit normal force).
        resolution : int, default 3
            Grid resolution ``n`` of :func:`milpgrasp.sphere_directions`:
            ``2 dim n^(dim-1)`` directions (2916 in 6-D for n = 3).
        directions : (n_directions, dim) float, optional
            Explicit directions instead of the grid (normalised to unit rows).
        center_of_mass : (dim_space,) float, optional
            The point torques are taken about; default ``contacts.center_of_mass``.
        normalize : bool, default True
            Apply the ellipsoid normalisation ``x = A w``; False keeps raw wrenches
            (``A = I``), whose quality depends on the units and on where the origin is.
        max_table_bytes : int, default 1 GiB
            Refuse (ValueError, with the estimate) a table whose working memory would exceed
            this.

        Returns
        -------
        SelectionProblem
            With ``geometry`` a :class:`ProblemGeometry`.

        Notes
        -----
        Wrench bases, per contact ``i`` with ``r = point - center_of_mass``: column 0 is
        ``(n, r x n)``, the wrench of a unit normal force; columns 1.. are ``(t, r x t)``
        for the unit tangents; for the soft finger the last column is ``(0, n)``, a unit
        torsional moment. Planar: ``(fx, fy, r_x f_y - r_y f_x)``.

        Sign convention: the contacts must *supply* the opposite of the applied load, so
        the ball the selected set must cover is centred at ``x_c = -A (c_d + w_g)``, where
        ``{w : ||A (w - c_d)|| <= 1}`` is the disturbances' ellipsoid (``c_d = 0`` without
        disturbances) and ``w_g = (gravity force, 0)`` is the weight's wrench (no torque
        about the centre of mass). With gravity along -z the centre moves to +z force,
        which favours contacts under the object pushing up (the paper's Figure 4).
        ``support[j, i] = h_{W_i}(y_j)`` in normalised coordinates and
        ``offset[j] = y_j . x_c``.
        """
        support, offset, geometry = contact_table(
            contacts, k, metric=metric, friction=friction, disturbances=disturbances, gravity=gravity,
            resolution=resolution, directions=directions, center_of_mass=center_of_mass, normalize=normalize,
            max_table_bytes=max_table_bytes,
        )
        return cls(support, k, metric=metric, offset=offset, geometry=geometry)

    def _need_geometry(self, what):
        if not isinstance(self.geometry, ProblemGeometry):
            raise ValueError(f"{what} needs a problem built by SelectionProblem.from_contacts (this one has no geometry)")
        return self.geometry

    def with_directions(self, extra_directions: Any) -> SelectionProblem:
        """The same problem with rows for more directions appended to the table.

        Parameters
        ----------
        extra_directions : (m, dim) float
            Nonzero directions (normalised here), e.g. from
            :func:`milpgrasp.oracle.worst_directions`.

        Returns
        -------
        SelectionProblem
            Same ``k``, metric and friction; ``support`` and ``offset`` gain ``m`` rows at the
            end (``friction.support(bases, y)`` and ``y . x_c``) and ``geometry.directions``
            the same directions. The geometry's ``resolution`` and ``covering_angle`` still
            describe the grid the table started from (a covering angle stays valid for a
            superset of directions).
        """
        from dataclasses import replace

        from .sphere import _directions_view

        geo = self._need_geometry("`with_directions`")
        extra = np.array(_directions_view(as_float_array(extra_directions, "extra_directions", ndim=2), geo.dim,
                                          name="extra_directions"))
        rows, offsets = direction_rows(self, extra)
        # the rows come from the problem's own geometry (finite, the right shapes): the new
        # problem shares everything else, and its arrays grow in place (amortised O(m) per call,
        # where a copy of the whole table per call made the true-metric loop quadratic)
        grown = _Rows.append(self, [self.support, self.offset, geo.directions], [rows, offsets, extra])
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__)
        new.support, new.offset, directions = grown.views
        new.geometry = replace(geo, directions=directions)
        new._rows = grown
        return new

    def certified_interval(self, selected: Sequence[int] | np.ndarray) -> tuple[float, float]:
        """A certified bracket ``(lower, upper)`` on the true quality of `selected` (errata 2).

        ``upper`` is the sampled :meth:`quality`; ``lower = max(0, margin - L * 2 sin(theta / 2))``
        with ``theta`` the grid's covering angle and ``L`` a bound on ``||x - x_c||`` over the
        selected set (:func:`milpgrasp.metrics.lipschitz_bound`). Needs a problem built on
        the direction grid (not on explicit directions).
        """
        from .metrics import lipschitz_bound

        geo = self._need_geometry("`certified_interval`")
        if geo.covering_angle is None:
            raise ValueError("`certified_interval` needs the direction grid (`resolution`), not explicit `directions`")
        sel = self.check_selection(selected, exact_k=False, allow_conflicts=True)
        lip = lipschitz_bound(geo.bases[sel], self.metric, center=geo.center, friction=geo.friction)
        margin = self.margin(sel)
        width = lip * 2.0 * np.sin(geo.covering_angle / 2.0)
        return max(margin - width, 0.0), max(margin, 0.0)

    @property
    def has_geometry(self) -> bool:
        """True when the table was built from contacts (:meth:`from_contacts`): its true
        quality, over the whole sphere of directions, can then be computed."""
        return isinstance(self.geometry, ProblemGeometry)

    def trivial_bound(self) -> float:
        """A cheap valid upper bound on the optimal margin of this table.

        ``"qinf"``: ``min_j`` (sum of the ``k`` largest entries of row ``j``) ``- offset[j]``;
        ``"q1"``: ``min_j max_i support[j, i] - offset[j]``. Any table's bound also bounds
        the true optimum (the table over-estimates every set). Conflicts are ignored: the
        bound stays valid (it bounds a superset of the feasible sets).
        """
        s = self.support
        n = s.shape[1]
        k = self.k
        best = np.inf
        # a block of rows at a time: the bound must be computable where memory is short (an
        # exact method out of memory reports it), so no copy of the whole table is made
        step = max(1, (1 << 17) // max(n, 1))
        for lo in range(0, s.shape[0], step):
            block = s[lo:lo + step]
            if self.metric != "qinf":
                per_row = block.max(axis=1)
            elif k < n:
                per_row = np.partition(block, n - k, axis=1)[:, n - k:].sum(axis=1)
            else:
                per_row = block.sum(axis=1)
            best = min(best, float((per_row - self.offset[lo:lo + step]).min()))
        return best

    def largest_columns(self) -> np.ndarray:
        """The ``k`` candidates of largest column sum, sorted: the set a method stands in
        with before it has one of its own (a stop at time 0, a Ctrl-C before the search).

        With conflicts: taken greedily in that order, skipping candidates that conflict with
        those taken, and :meth:`check_feasible`'s set when that greedy falls short.
        """
        order = np.argsort(-self.support.sum(axis=0), kind="stable")
        if not self.has_conflicts:
            return np.sort(order[: self.k])
        found = greedy_independent(*self.conflict_graph(), order, np.ones(self.n_candidates, dtype=bool), self.k)
        return np.sort(found) if found is not None else self.check_feasible()

    def with_k(self, k: int) -> SelectionProblem:
        """The same table (and conflicts) with another ``k``."""
        return type(self)(self.support, k, metric=self.metric, offset=self.offset, geometry=self.geometry,
                          conflicts=self.conflicts)

    def with_conflicts(self, conflicts: Any) -> SelectionProblem:
        """The same table with another set of conflicts (None or an empty array: none)."""
        return type(self)(self.support, self.k, metric=self.metric, offset=self.offset, geometry=self.geometry,
                          conflicts=conflicts)

    # -- conflicts ------------------------------------------------------------------
    @property
    def has_conflicts(self) -> bool:
        """True when some pairs of candidates may not both be selected."""
        return self.conflicts.shape[0] > 0

    def conflict_graph(self) -> tuple[np.ndarray, np.ndarray]:
        """The conflicts as adjacency lists ``(indptr, indices)`` (CSR, both directions).

        The candidates in conflict with ``i`` are ``indices[indptr[i]:indptr[i + 1]]``.
        """
        if self._graph is None:
            self._graph = adjacency(self.conflicts, self.n_candidates)
        return self._graph

    def conflict_neighbors(self, i: int) -> np.ndarray:
        """The candidates that may not be selected together with candidate `i` (sorted)."""
        i = check_int(i, "i", low=0, high=self.n_candidates - 1)
        indptr, indices = self.conflict_graph()
        return indices[indptr[i] : indptr[i + 1]]

    def violated_conflicts(self, selected: Sequence[int] | np.ndarray) -> np.ndarray:
        """The conflict pairs (rows of :attr:`conflicts`) that `selected` holds, shape ``(p, 2)``."""
        sel = self.check_selection(selected, exact_k=False, allow_conflicts=True)
        if not self.has_conflicts or sel.size < 2:
            return np.zeros((0, 2), dtype=np.int64)
        chosen = np.zeros(self.n_candidates, dtype=bool)
        chosen[sel] = True
        both = chosen[self.conflicts[:, 0]] & chosen[self.conflicts[:, 1]]
        return self.conflicts[both]

    def feasible(self, selected: Sequence[int] | np.ndarray) -> bool:
        """True when `selected` is exactly ``k`` distinct candidates with no conflicting pair.

        Raises ValueError only for malformed input (non-integer or out-of-range indices).
        """
        arr = np.asarray(selected)
        if arr.ndim == 1 and arr.size and np.unique(arr).size != arr.size:
            return False
        sel = self.check_selection(selected, exact_k=False, allow_conflicts=True)
        return bool(sel.size == self.k and self.violated_conflicts(sel).shape[0] == 0)

    def find_feasible_set(
        self, *, include: Sequence[int] | np.ndarray = (), exclude: Sequence[int] | np.ndarray = ()
    ) -> np.ndarray | None:
        """A conflict-free ``k``-set containing `include` and avoiding `exclude`, or None if none exists.

        Exact: a greedy pass (fewest conflicts first) settles the common case; when it
        fails, a depth-first search over the conflict graph (include the candidate with
        fewest free neighbours, or exclude it; a candidate with at most one free
        neighbour is always included, which loses no solution) decides the question.
        The search is exponential in the worst case (it decides whether the conflict
        graph has an independent set of size ``k``, an NP-complete question) and fast on
        the sparse graphs of geometric conflicts. Without conflicts the answer is the
        ``k - len(include)`` lowest free indices added to `include`.

        Returns
        -------
        (k,) int ndarray (sorted) or None
        """
        inc = self.check_selection(include, exact_k=False, allow_conflicts=True)
        exc = self.check_selection(exclude, exact_k=False, allow_conflicts=True)
        if not inc.size and not exc.size and self._feasible_searched:
            return None if self._feasible is None else self._feasible.copy()
        avail = np.ones(self.n_candidates, dtype=bool)
        avail[exc] = False
        if np.any(~avail[inc]) or inc.size > self.k:
            found = None
        elif self.violated_conflicts(inc).shape[0]:
            found = None
        else:
            indptr, indices = self.conflict_graph()
            avail[inc] = False
            for i in inc:
                avail[indices[indptr[i] : indptr[i + 1]]] = False
            found = independent_set(indptr, indices, avail, self.k - inc.size)
            if found is not None:
                found = np.sort(np.concatenate([inc, found]).astype(np.int64))
        if not inc.size and not exc.size:
            self._feasible, self._feasible_searched = found, True
        return None if found is None else found.copy()

    def check_feasible(self) -> np.ndarray:
        """A conflict-free ``k``-set (:meth:`find_feasible_set`); ValueError when none exists."""
        found = self.find_feasible_set()
        if found is None:
            raise ValueError(
                f"no set of k={self.k} of the {self.n_candidates} candidates avoids the {self.conflicts.shape[0]} "
                "`conflicts` (every k-set holds a conflicting pair); lower `k` or relax the conflicts"
            )
        return found

    # -- sizes ----------------------------------------------------------------------
    @property
    def n_directions(self) -> int:
        """Number of rows (sampled directions) of the table."""
        return self.support.shape[0]

    @property
    def n_candidates(self) -> int:
        """Number of columns (candidate contacts) of the table."""
        return self.support.shape[1]

    # -- evaluation -----------------------------------------------------------------
    def check_selection(
        self, selected: Sequence[int] | np.ndarray, *, exact_k: bool = True, allow_conflicts: bool = False
    ) -> np.ndarray:
        """Return `selected` as a sorted int array of distinct valid indices.

        Raises ValueError when an index is out of range or repeated, (with ``exact_k``)
        when there are not exactly ``k`` of them, or (unless ``allow_conflicts``) when it
        holds both candidates of a pair of :attr:`conflicts`.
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
        if not allow_conflicts and self.has_conflicts and arr.size > 1:
            bad = self.violated_conflicts(arr)
            if bad.shape[0]:
                pairs = ", ".join(f"({a}, {b})" for a, b in bad[:5].tolist())
                more = f" and {bad.shape[0] - 5} more" if bad.shape[0] > 5 else ""
                raise ValueError(
                    f"`selected` {arr.tolist()} violates the problem's `conflicts`: it holds both candidates of "
                    f"{pairs}{more}"
                )
        return arr

    def values(self, selected: Sequence[int] | np.ndarray) -> np.ndarray:
        """Per-direction objectives ``f_j(selected)``, shape ``(n_directions,)`` (conflicts are not checked)."""
        sel = self.check_selection(selected, exact_k=False, allow_conflicts=True)
        if sel.size == 0:
            return -self.offset.copy() if self.metric == "qinf" else np.full(self.n_directions, -np.inf)
        cols = self.support[:, sel]
        agg = cols.sum(axis=1) if self.metric == "qinf" else cols.max(axis=1)
        return agg - self.offset

    def margin(self, selected: Sequence[int] | np.ndarray) -> float:
        """The raw max-min value ``min_j f_j(selected)`` (negative if the centre is not reached)."""
        return float(self.values(selected).min())

    def quality(self, selected: Sequence[int] | np.ndarray) -> float:
        """The sampled residual radius about the disturbance centre, ``max(margin, 0)``."""
        return max(self.margin(selected), 0.0)

    def __getstate__(self) -> dict[str, Any]:
        # a pickle (a worker process, a cache) carries the table, not the spare capacity of its buffers
        state = self.__dict__.copy()
        state.pop("_rows", None)
        for name in ("support", "offset"):
            state[name] = np.array(state[name])
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        for name in ("support", "offset"):
            state[name].flags.writeable = False
        state["_rows"] = None
        self.__dict__.update(state)

    def __repr__(self) -> str:
        conflicts = f", n_conflicts={self.conflicts.shape[0]}" if self.has_conflicts else ""
        return (
            f"SelectionProblem(metric={self.metric!r}, k={self.k}, n_directions={self.n_directions}, "
            f"n_candidates={self.n_candidates}{conflicts})"
        )


def direction_rows(problem: SelectionProblem, directions: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Table rows of new directions for every candidate: ``(support, offset)`` ready to append.

    Parameters
    ----------
    problem : SelectionProblem
        From :meth:`SelectionProblem.from_contacts`.
    directions : (m, dim) float
        Nonzero directions (normalised here).

    Returns
    -------
    support : (m, n_candidates) float
        ``friction.support(bases, y)``.
    offset : (m,) float
        ``y . x_c``.
    """
    from .sphere import _directions_view

    if not isinstance(problem, SelectionProblem):
        raise TypeError(f"`problem` must be a SelectionProblem, got {type(problem).__name__}")
    geo = problem.geometry
    if not isinstance(geo, ProblemGeometry):
        raise ValueError("`problem` needs the geometry of SelectionProblem.from_contacts (this one is a bare table)")
    dirs = np.array(_directions_view(as_float_array(directions, "directions", ndim=2), geo.dim))
    # ProblemGeometry.friction is declared `object` (it holds a FrictionModel)
    return geo.friction.support(geo.bases, dirs), dirs @ geo.center  # type: ignore[attr-defined]
