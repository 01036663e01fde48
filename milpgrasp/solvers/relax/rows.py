"""The LP rows of the relaxation kit: the row families of the two metrics and the pool of rows in the LP.

Rows are generated: the LP starts from a few rows, and after every solve the LP point is
checked against EVERY row of the family; the most violated ones are added until none is
violated (only then does the LP value equal the full relaxation; the Lagrangian bound is
valid at every stage). Past ``max_rows`` rows, the rows whose duals have stayed zero
longest are deleted again (only rows with basic slacks, so the basis stays optimal): a
HiGHS re-solve is several times cheaper at 100 dense rows than at 500, even when nothing
changed (``docs/benchmarks.md``, section "bnb_options").

For Q1 the same machinery runs on *virtual rows* ``(j, nu)``: for any ``nu``,
``max_{i in S} H[j, i] <= nu + sum_{i in S} (H[j, i] - nu)^+``, with equality at
``nu = max_{i in S} H[j, i]``, so Q1 is exactly the Q∞ problem over the rows
``a_i = (H[j, i] - H[j, l])^+, b = h_c[j] - H[j, l]`` (one per direction ``j`` and
breakpoint ``l``), whose LP relaxation is the LP relaxation of the assignment model.
"""

import numpy as np

from .bounds import lagrangian_bound
from .lp import CardinalityLP, CompiledLP

GOOD, FREE = 1, 0  # the kit's state codes (:mod:`.node`, which imports this module)

__all__ = ["RowPool", "row_family"]


def _most_violated(values, level, tol, limit):
    """The smallest row value and the indices of the (at most `limit`) most violated rows below ``level - tol``."""
    minv = float(values.min())
    if minv >= level - tol:
        return minv, np.zeros(0, dtype=np.int64)
    viol = np.flatnonzero(values < level - tol)
    if viol.size > limit:
        viol = viol[np.argpartition(values[viol], limit)[:limit]]
    return minv, viol


class _Rows:
    """What both row families share: the values of every row at ``z``, kept for the last
    ``z`` seen (row generation and ``branching="row"`` read the same LP point; LP points
    are fresh arrays, never changed in place)."""

    _last = (None, None)

    def values(self, z):
        last_z, last_values = self._last
        if z is not last_z:
            last_values = self._values(z)
            self._last = (z, last_values)
        return last_values


class _QinfRows(_Rows):
    """Rows ``t <= H[j] . z - h_c[j]``, one per direction; `compiled` evaluates them by the
    compiled :func:`~._node_kernels.row_values` (over the nonzero ``z`` only)."""

    def __init__(self, support, offset, compiled=False):
        self.support = np.ascontiguousarray(support)
        self.offset = np.ascontiguousarray(offset, dtype=np.float64)
        self.n = self.support.shape[1]
        self.n_total = self.support.shape[0]
        self.support_t = np.ascontiguousarray(self.support.T, dtype=np.float64) if compiled else None
        if compiled:
            from . import _simplex_kernel

            self._ker = _simplex_kernel

    def _values(self, z):
        if self.support_t is None:
            return self.support @ z - self.offset
        out = np.empty(self.n_total)
        self._ker.row_values(self.support_t, self.offset, np.ascontiguousarray(z, dtype=np.float64), out)
        return out

    def most_violated(self, z, level, tol, limit):
        if self.support_t is None or z is self._last[0]:
            return _most_violated(self.values(z), level, tol, limit)
        # compiled: the values and the violated rows in one scan (what _most_violated finds)
        values = np.empty(self.n_total)
        viol = np.empty(self.n_total, dtype=np.int64)
        count, minv = self._ker.violated_into(self.support_t, self.offset, np.ascontiguousarray(z, dtype=np.float64),
                                              level - tol, values, viol)
        self._last = (z, values)
        viol = viol[:count]
        if viol.size > limit:
            viol = viol[np.argpartition(values[viol], limit)[:limit]]
        return float(minv), viol

    def rows(self, ids):
        return self.support[ids], self.offset[ids]


class _Q1Rows(_Rows):
    """Virtual rows ``t <= sum_i (H[j,i] - nu)^+ z_i - (h_c[j] - nu)``, ``nu = H[j, l]``."""

    def __init__(self, support, offset):
        h = np.ascontiguousarray(support)
        self.support = h
        self.offset = offset
        self.n_dir, self.n = h.shape
        self.order = np.argsort(-h, axis=1, kind="stable")
        self.sorted = np.take_along_axis(h, self.order, axis=1)
        self.n_total = self.n_dir * self.n

    def _values(self, z):
        """Values of every virtual row, shape ``(n_directions * n_candidates,)``."""
        zs = z[self.order]
        zh = zs * self.sorted
        cz = np.cumsum(zs, axis=1) - zs
        czh = np.cumsum(zh, axis=1) - zh
        nu = self.sorted
        return (nu + czh - nu * cz - self.offset[:, None]).ravel()

    def most_violated(self, z, level, tol, limit):
        v = self.values(z).reshape(self.n_dir, self.n)
        per_dir = v.argmin(axis=1)  # the most violated breakpoint of each direction
        vmin = v[np.arange(self.n_dir), per_dir]
        minv, viol = _most_violated(vmin, level, tol, limit)
        return minv, viol * self.n + per_dir[viol]

    def rows(self, ids):
        j, l = np.divmod(np.asarray(ids, dtype=np.int64), self.n)
        nu = self.sorted[j, l]
        a = np.maximum(self.support[j] - nu[:, None], 0.0)
        return a, self.offset[j] - nu



def row_family(support, offset, metric, compiled=False):
    """The rows of a table ``support`` (directions x candidates) with `offset` for `metric`:
    directions (``"qinf"``, evaluated by the compiled kernel when `compiled`) or virtual rows
    (``"q1"``)."""
    return _QinfRows(support, offset, compiled) if metric == "qinf" else _Q1Rows(support, offset)


class RowPool:
    """The rows in the node LP: adds the violated rows of the family, deletes idle ones,
    and solves the LP (one persistent highspy LP per search, :mod:`.lp`).

    Parameters
    ----------
    family : _QinfRows or _Q1Rows
        Every row the LP may hold (:func:`row_family`).
    k : int
        Candidates to choose (the cardinality row).
    max_rows : int or None
        Rows kept in the LP at most before the idle ones are deleted (None never deletes).
    compiled : bool, default False
        Solve by the compiled dual simplex (:class:`~.lp.CompiledLP`) instead of HiGHS
        (:class:`~.lp.CardinalityLP`).

    Attributes
    ----------
    family : _QinfRows or _Q1Rows
        Every row the LP may hold.
    lp : CardinalityLP or CompiledLP
    a : (n_rows, n_candidates) float
        The coefficients of the rows in the LP, in LP order (``b`` their offsets).
    solves, iterations, failures, deleted : int
        LP solves, simplex iterations, solves that failed and were recovered, rows deleted.
    """

    def __init__(self, family, k, max_rows, *, compiled=False):
        n = family.n
        self.family = family
        self.lp = CompiledLP(n, k) if compiled else CardinalityLP(n, k)
        self.compiled = compiled
        self._work = np.empty(n)
        self.max_rows = max_rows
        self.active = np.zeros(self.family.n_total, dtype=bool)
        self._a = np.zeros((0, n))  # the rows in the LP (the compiled LP holds its own: `a` views them)
        self._b = np.zeros(0)
        self.row_ids = np.zeros(0, dtype=np.int64)  # the family row behind each LP row
        self.row_used = np.zeros(0, dtype=np.int64)  # LP solve that last gave it a positive dual
        self.solves = 0
        self.iterations = 0
        self.failures = 0
        self.deleted = 0

    @property
    def a(self):
        return self.lp._a[: self.lp.n_rows] if self.compiled else self._a

    @property
    def b(self):
        return self.lp._b[: self.lp.n_rows] if self.compiled else self._b

    @classmethod
    def of(cls, support, offset, k, metric, max_rows, *, compiled=False):
        """The pool of the table ``support`` (directions x candidates) for `metric`."""
        return cls(row_family(support, offset, metric, compiled), k, max_rows, compiled=compiled)

    def bound_of(self, g, lam_b, state, good=None, free=None, r=None):
        """:func:`~.bounds.lagrangian_bound` of the node `state` (``good``, ``free`` and ``r``
        its masks and count when the caller has them), by the compiled
        :func:`~._node_kernels.lagrangian_state` with the compiled LP."""
        if self.compiled:
            return float(self.lp._ker.lagrangian_state(g, float(lam_b), state, self.lp.k, self._work))
        if good is None:
            good, free = state == GOOD, state == FREE
            r = self.lp.k - int(good.sum())
        return lagrangian_bound(g, lam_b, good, free, r)

    def tightest(self, z, count):
        """The family's `count` rows of smallest value at the point `z` (the rows an LP starts from)."""
        return np.argsort(self.family.values(z), kind="stable")[:count]

    def grow(self, family):
        """Continue with a family of more rows (a table with rows appended): the rows
        in the LP stay, the new ones can be generated."""
        grown = family.n_total - self.family.n_total
        if grown < 0:
            raise ValueError("a row pool's family can only grow")
        self.family = family
        self.active = np.concatenate([self.active, np.zeros(grown, dtype=bool)])

    def add(self, ids):
        """Add the family rows `ids` not in the LP yet; returns how many were added."""
        ids = np.asarray(ids, dtype=np.int64)
        ids = ids[~self.active[ids]]
        if ids.size == 0:
            return 0
        self.active[ids] = True
        a, b = self.family.rows(ids)
        self.lp.add_rows(a, b)
        if not self.compiled:
            self._a = np.vstack([self._a, a])
            self._b = np.concatenate([self._b, b])
        self.row_ids = np.concatenate([self.row_ids, ids])
        self.row_used = np.concatenate([self.row_used, np.full(ids.size, self.solves)])
        return ids.size

    def separate(self, z, level, limit):
        """Add the (at most `limit`) rows most violated at the LP point `z` with value
        `level`; returns how many were added (0: the LP value is the full relaxation's)."""
        tol = 1e-9 * max(1.0, abs(level))
        _, ids = self.family.most_violated(z, level, tol, limit)
        if ids.size == 0:
            return 0
        return self.add(ids)

    def purge(self):
        """Keep the LP small: past `max_rows`, delete the rows idle longest.

        A row is idle while its dual stays zero; only rows with basic slacks are deleted,
        so the current basis stays optimal. A deleted row returns through row generation
        when the LP violates it again, and every bound is checked against every row
        before it is trusted, so deleting rows changes only speed.
        """
        if self.max_rows is None or self.lp.n_rows <= self.max_rows:
            return 0
        keep = self.max_rows // 2
        candidates = np.flatnonzero(self.lp.basic_rows())
        n_del = min(self.lp.n_rows - keep, candidates.size)
        if n_del <= 0:
            return 0
        drop = candidates[np.argsort(self.row_used[candidates], kind="stable")[:n_del]]
        self.lp.delete_rows(drop)
        mask = np.ones(self.row_ids.size, dtype=bool)
        mask[drop] = False
        self.active[self.row_ids[drop]] = False
        if not self.compiled:
            self._a, self._b = self._a[mask], self._b[mask]
        self.row_ids, self.row_used = self.row_ids[mask], self.row_used[mask]
        self.deleted += drop.size
        return drop.size

    def solve(self, lower, upper):
        """Solve the LP within the variable bounds; a failed solve is retried once from a
        fresh basis.

        Returns
        -------
        (sol, g, lam_b) or None
            The LP solution, ``g = lam^T A`` and ``lam . b`` for its row duals ``lam``;
            None when the retry failed too.
        """
        self.lp.set_bounds(lower, upper)
        return self.resolve()

    def resolve(self):
        """:meth:`solve` within the bounds already set (after rows were added)."""
        sol = self.lp.solve()
        self.solves += 1
        self.iterations += sol.iterations
        if not sol.ok:
            self.failures += 1
            self.lp.reset()
            sol = self.lp.solve()
            self.solves += 1
            if not sol.ok:
                return None
        self.row_used[sol.lam > 0] = self.solves
        if sol.g is not None:  # the compiled LP's weights
            return sol, sol.g, sol.lam_b
        return sol, sol.lam @ self.a, float(sol.lam @ self.b)
