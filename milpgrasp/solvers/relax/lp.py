"""The LP wrapper of the relaxation kit: the persistent, cardinality-constrained max-min highspy LP.

The model, over columns ``z`` (one per candidate) and ``t``::

    maximise    t
    subject to  sum_i z_i = k                         (row 0)
                t <= a_r . z - b_r      for every active row r
                lo_i <= z_i <= hi_i                   (the node's GOOD/BAD fixings)

It is built once per search (a branch-and-bound solve, a direction-search process). Nodes
change only the column bounds (``changeColsBounds``) and the solver re-optimises with the
dual simplex, warm-started from the current basis (a dive) or from a stored parent basis
(``get_basis`` /
``set_basis``). Rows are added by row generation, and a stored basis with fewer rows is
extended by making the new rows' slacks basic, which keeps it a valid basis. Rows whose
slack is basic can be deleted (:meth:`CardinalityLP.delete_rows`): the current basis stays
valid and optimal, while bases stored before the deletion no longer match the rows and are
ignored by ``set_basis`` (each deletion starts a new *epoch*). Deleting rows matters for
speed: a call to HiGHS's ``run`` is several times cheaper at 100 dense rows than at 500,
even when nothing changed (``docs/benchmarks.md``, section "bnb_options").

The row duals ``lam`` of the ``t`` rows are returned clipped at zero and normalised to
sum 1: dual feasibility on the free column ``t`` (cost 1, coefficient 1 in every ``t``
row) makes them a probability vector at an optimum, and the branch-and-bound only ever
uses them through the always-valid Lagrangian bound, so a slightly inexact dual can
weaken a bound but never invalidate it.
"""

from dataclasses import dataclass

import numpy as np

__all__ = ["CardinalityLP", "CompiledLP", "LPSolution", "SIMPLEX_KERNEL"]


@dataclass(slots=True, eq=False)
class LPSolution:
    """What one LP solve returns.

    Attributes
    ----------
    ok : bool
        True when HiGHS reports an optimal solution.
    status : str
        HiGHS's raw model status, for messages.
    value : float
        The LP objective ``t`` over the active rows (nan when not ok).
    z : (n,) float
        Primal values of the candidate columns.
    lam : (n_rows,) float
        Normalised nonnegative duals of the active ``t`` rows, in the order they were added.
    iterations : int
        Simplex iterations of this solve.
    g : (n,) float or None
        ``lam^T A`` over the rows in the LP, when the solver computed it (the compiled LP).
    lam_b : float
        ``lam . b`` with `g`.
    """

    ok: bool
    status: str
    value: float
    z: object
    lam: object
    iterations: int
    g: object = None
    lam_b: float = float("nan")


def _rows_in(a, b):
    """`a` as (m, n) and `b` as (m,) float arrays (the rows ``t <= a[r] . z - b[r]`` to add)."""
    return np.atleast_2d(np.asarray(a, dtype=np.float64)), np.atleast_1d(np.asarray(b, dtype=np.float64))


def _deletable(lp, rows):
    """`rows` sorted and unique, checked to be rows of `lp` whose slacks are basic (ValueError otherwise)."""
    rows = np.unique(np.asarray(rows, dtype=np.int64))
    if rows.size == 0:
        return rows
    if rows[0] < 0 or rows[-1] >= lp.n_rows:
        raise ValueError(f"`rows` must lie in [0, {lp.n_rows}), got {rows[0]}..{rows[-1]}")
    if not lp.basic_rows()[rows].all():
        raise ValueError("`rows` must have basic slacks: deleting a tight row would lose the basis")
    return rows


class CardinalityLP:
    """The persistent LP ``max t : t <= A z - b (active rows), sum z = k, lo <= z <= hi``.

    Parameters
    ----------
    n : int
        Number of candidate columns.
    k : int
        Right-hand side of the cardinality row.
    """

    def __init__(self, n, k):
        import highspy

        from .._highs import new_highs

        self._hs = highspy
        self.n = int(n)
        self.k = int(k)
        # dual simplex: bound changes keep the basis dual feasible
        h = new_highs(presolve="off", solver="simplex", simplex_strategy=1)
        inf = highspy.kHighsInf
        self._inf = inf
        cost = np.zeros(self.n + 1)
        cost[self.n] = 1.0
        lower = np.zeros(self.n + 1)
        upper = np.ones(self.n + 1)
        lower[self.n] = -inf
        upper[self.n] = inf
        empty_i = np.zeros(0, dtype=np.int32)
        h.addCols(self.n + 1, cost, lower, upper, 0, empty_i, empty_i, np.zeros(0))
        h.changeObjectiveSense(highspy.ObjSense.kMaximize)
        h.addRows(
            1,
            np.array([float(k)]),
            np.array([float(k)]),
            self.n,
            np.array([0], dtype=np.int32),
            np.arange(self.n, dtype=np.int32),
            np.ones(self.n),
        )
        self._h = h
        self.n_rows = 0  # number of t rows
        self.epoch = 0  # incremented by every deletion of rows
        self._col_idx = np.arange(self.n, dtype=np.int32)
        self._row_cols = np.arange(self.n + 1, dtype=np.int32)
        self._basic = highspy.HighsBasisStatus.kBasic
        self._optimal = highspy.HighsModelStatus.kOptimal

    def add_rows(self, a, b):
        """Add rows ``t <= a[r] . z - b[r]``; `a` is (m, n), `b` is (m,)."""
        a, b = _rows_in(a, b)
        m = a.shape[0]
        if m == 0:
            return
        values = np.empty((m, self.n + 1))
        values[:, : self.n] = -a
        values[:, self.n] = 1.0
        indices = np.tile(self._row_cols, m)
        starts = np.arange(0, m * (self.n + 1), self.n + 1, dtype=np.int32)
        self._h.addRows(
            m,
            np.full(m, -self._inf),
            -b,
            m * (self.n + 1),
            starts,
            indices,
            values.ravel(),
        )
        self.n_rows += m

    def basic_rows(self):
        """(n_rows,) bool: which ``t`` rows have a basic slack in the current basis."""
        status = self._h.getBasis().row_status
        basic = self._basic
        return np.fromiter((s == basic for s in status), dtype=bool, count=self.n_rows + 1)[1:]

    def delete_rows(self, rows):
        """Delete ``t`` rows (indices in the order added) whose slacks are basic.

        The current basis stays valid; stored bases of the previous epoch are ignored
        from now on. Raises ValueError for a row whose slack is not basic (deleting it
        would lose the basis).
        """
        rows = _deletable(self, rows)
        if rows.size == 0:
            return
        self._h.deleteRows(rows.size, (rows + 1).astype(np.int32))
        self.n_rows -= rows.size
        self.epoch += 1

    def set_bounds(self, lower, upper):
        """Set the bounds of every candidate column."""
        self._h.changeColsBounds(
            self.n, self._col_idx, np.asarray(lower, dtype=np.float64), np.asarray(upper, dtype=np.float64)
        )

    def get_basis(self):
        """The current basis, with the number of ``t`` rows it covers and its epoch."""
        return (self._h.getBasis(), self.n_rows, self.epoch)

    def set_basis(self, stored):
        """Restore a basis from :meth:`get_basis`, extending it over rows added since.

        A basis stored before rows were deleted (another epoch) is ignored: the solve
        then starts from the current basis. Returns True when the basis was restored.
        """
        basis, n_rows, epoch = stored
        if not basis.valid or epoch != self.epoch:
            return False
        if n_rows < self.n_rows:
            extended = self._hs.HighsBasis()
            extended.col_status = basis.col_status
            extended.row_status = list(basis.row_status) + [self._basic] * (self.n_rows - n_rows)
            extended.valid = True
            basis = extended
        self._h.setBasis(basis)
        return True

    def solve(self):
        """Re-optimise and return an :class:`LPSolution`."""
        from .._highs import run_highs

        h = self._h
        _, _, status = run_highs(h)
        info = h.getInfo()
        iterations = int(info.simplex_iteration_count)
        if status != self._optimal:
            return LPSolution(False, h.modelStatusToString(status), float("nan"), None, None, iterations)
        sol = h.getSolution()
        col = np.asarray(sol.col_value)
        z = np.clip(col[: self.n], 0.0, 1.0)
        dual = np.maximum(np.asarray(sol.row_dual)[1:], 0.0)
        total = dual.sum()
        if not np.isfinite(total) or total <= 0.0:
            return LPSolution(False, "degenerate duals", float("nan"), None, None, iterations)
        return LPSolution(True, "Optimal", float(col[self.n]), z, dual / total, iterations)

    def reset(self):
        """Forget the basis (the next solve starts from scratch)."""
        self._h.clearSolver()


#: the compiled LP's kernel module (milpgrasp._jit.available)
SIMPLEX_KERNEL = "milpgrasp.solvers.relax._simplex_kernel"


class CompiledLP:
    """:class:`CardinalityLP`'s model and interface, solved by the compiled dual simplex
    of :mod:`._simplex_kernel` (a highspy call costs about 0.25 ms even when nothing
    pivots; this LP's basis reduces to a kernel of a few dozen rows).

    A basis is ``(basic columns, tight rows, at_up)``; stored bases name their tight rows
    by serial number, so one survives the deletion of other rows (``epoch`` is kept for
    the interface). A solve that fails in the kernel is retried from a cold basis, and
    then by HiGHS on the same rows and bounds (its basis adopted), so a solve fails only
    where HiGHS does.

    Parameters
    ----------
    n : int
        Number of candidate columns.
    k : int
        Right-hand side of the cardinality row.
    """

    def __init__(self, n, k):
        self.n = int(n)
        self.k = int(k)
        self.n_rows = 0
        self.epoch = 0
        self._a = np.zeros((16, self.n))
        self._at = np.zeros((self.n, 16))  # the rows transposed (the kernel's row activities)
        self._b = np.zeros(16)
        self._serial = np.zeros(16, dtype=np.int64)
        self._next_serial = 0
        self._lo = np.zeros(self.n)
        self._hi = np.ones(self.n)
        self._cols = np.zeros(self.n + 1, dtype=np.int64)
        self._rows = np.zeros(self.n + 1, dtype=np.int64)
        self._nb = 0  # 0: no basis (the next solve starts cold)
        self._at_up = np.zeros(self.n, dtype=bool)
        self._x = np.zeros(self.n + 1)
        self._y = np.zeros(16)
        self.fallbacks = 0  # solves that HiGHS finished
        self.cold_starts = 0
        from . import _simplex_kernel

        self._ker = _simplex_kernel

    # -- rows --------------------------------------------------------------------------
    def add_rows(self, a, b):
        """Add rows ``t <= a[r] . z - b[r]``; `a` is (m, n), `b` is (m,). Their slacks are basic."""
        a, b = _rows_in(a, b)
        m = a.shape[0]
        if m == 0:
            return
        need = self.n_rows + m
        if need > self._a.shape[0]:
            cap = max(need, 2 * self._a.shape[0])
            for name in ("_a", "_b", "_serial", "_y"):
                old = getattr(self, name)
                new = np.zeros((cap,) + old.shape[1:], dtype=old.dtype)
                new[: self.n_rows] = old[: self.n_rows]
                setattr(self, name, new)
            at = np.zeros((self.n, cap))
            at[:, : self.n_rows] = self._at[:, : self.n_rows]
            self._at = at
        self._a[self.n_rows : need] = a
        self._at[:, self.n_rows : need] = a.T
        self._b[self.n_rows : need] = b
        self._serial[self.n_rows : need] = np.arange(self._next_serial, self._next_serial + m)
        self._next_serial += m
        self.n_rows = need

    def _tight(self):
        return self._rows[: max(self._nb - 1, 0)]

    def basic_rows(self):
        """(n_rows,) bool: which ``t`` rows have a basic slack in the current basis."""
        out = np.ones(self.n_rows, dtype=bool)
        out[self._tight()] = False
        return out

    def delete_rows(self, rows):
        """Delete ``t`` rows (indices in the order added) whose slacks are basic; the basis
        stays valid (ValueError for a tight row)."""
        rows = _deletable(self, rows)
        if rows.size == 0:
            return
        keep = np.ones(self.n_rows, dtype=bool)
        keep[rows] = False
        new_index = np.cumsum(keep) - 1
        m = int(keep.sum())
        self._a[:m] = self._a[: self.n_rows][keep]
        self._at[:, :m] = self._at[:, : self.n_rows][:, keep]
        self._b[:m] = self._b[: self.n_rows][keep]
        self._serial[:m] = self._serial[: self.n_rows][keep]
        tight = self._tight()
        tight[:] = new_index[tight]
        self.n_rows = m
        self.epoch += 1

    # -- bounds and bases ----------------------------------------------------------------
    def set_bounds(self, lower, upper):
        """Set the bounds of every candidate column."""
        self._lo[:] = lower
        self._hi[:] = upper

    def get_basis(self):
        """The current basis (None before any solve)."""
        if self._nb == 0:
            return None
        nb = self._nb
        return (self._cols[:nb].copy(), self._serial[self._rows[: nb - 1]], self._at_up.copy())

    def set_basis(self, stored):
        """Restore a basis from :meth:`get_basis`; False (and the current basis kept) when
        one of its tight rows has been deleted since."""
        if stored is None:
            return False
        cols, serials, at_up = stored
        idx = np.searchsorted(self._serial[: self.n_rows], serials)
        if np.any(idx >= self.n_rows) or np.any(self._serial[np.minimum(idx, self.n_rows - 1)] != serials):
            return False
        nb = cols.size
        self._cols[:nb] = cols
        self._rows[: nb - 1] = idx
        self._nb = nb
        self._at_up[:] = at_up
        return True

    def reset(self):
        """Forget the basis (the next solve starts cold)."""
        self._nb = 0

    def _cold(self):
        """A basis to start from: ``t`` and one free ``z`` basic, the tightest row at the
        uniform point tight (the kernel flips the other ``z`` to dual feasibility)."""
        free = np.flatnonzero(self._lo < self._hi)
        if free.size == 0 or self.n_rows == 0:
            return False
        a = self._a[: self.n_rows]
        r0 = int(np.argmin(a.sum(axis=1) * (self.k / self.n) - self._b[: self.n_rows]))
        j0 = int(free[np.argmax(a[r0, free])])
        self._cols[0], self._cols[1] = self.n, j0
        self._rows[0] = r0
        self._nb = 2
        self._at_up[:] = False
        self.cold_starts += 1
        return True

    # -- solving -------------------------------------------------------------------------
    def _kernel(self):
        ker = self._ker
        m = self.n_rows
        if self._nb == 0 and not self._cold():
            return ker.SINGULAR, 0
        status, nb, its = ker.dual_simplex(
            self._a, self._at, self._b, m, self._lo, self._hi, float(self.k), self._cols, self._rows, self._nb,
            self._at_up, 20 * (m + self.n) + 100, 1e-9, 1e-9, self._x, self._y)
        self._nb = nb
        return status, its

    def solve(self):
        """Re-optimise and return an :class:`LPSolution`."""
        ker = self._ker
        status, its = self._kernel()
        if status != ker.OPTIMAL and self._nb != 0:
            self._nb = 0
            status, more = self._kernel()
            its += more
        if status != ker.OPTIMAL:
            return self._highs(its)
        m = self.n_rows
        z, lam, g = np.empty(self.n), np.empty(m), np.empty(self.n)
        total, lam_b = ker.lp_weights(self._x, self._y, m, self._a, self._b, z, lam, g)
        if not np.isfinite(total) or total <= 0.0:
            return self._highs(its)
        return LPSolution(True, "Optimal", float(self._x[self.n]), z, lam, its, g, float(lam_b))

    def _highs(self, its):
        """The same LP by HiGHS (:class:`CardinalityLP`), its basis adopted when it fits."""
        self.fallbacks += 1
        lp = CardinalityLP(self.n, self.k)
        lp.add_rows(self._a[: self.n_rows], self._b[: self.n_rows])
        lp.set_bounds(self._lo, self._hi)
        sol = lp.solve()
        sol.iterations += its
        self._nb = 0
        if sol.ok:
            basis = lp._h.getBasis()
            basic = lp._basic
            col_basic = np.fromiter((s == basic for s in basis.col_status), dtype=bool, count=self.n + 1)
            row_basic = np.fromiter((s == basic for s in basis.row_status), dtype=bool, count=self.n_rows + 1)
            cols = np.flatnonzero(col_basic)
            tight = np.flatnonzero(~row_basic[1:])
            if col_basic[self.n] and not row_basic[0] and cols.size == tight.size + 1:
                self._cols[: cols.size] = cols
                self._rows[: tight.size] = tight
                self._nb = cols.size
                self._at_up[:] = sol.z > 0.5
        return sol
