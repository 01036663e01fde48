"""The per-cell bound for cones: a second-order cone programme (Clarabel), method ``"cells"``.

On a cell of directions (a box ``lo <= u <= hi`` on the face ``sign * y_axis > 0`` of the cube,
``u`` the other coordinates over ``|y_axis|``) with a linear normalisation ``N(y) = 1``,

    ``min agg_i t_i - x_c . y``  s.t.  ``t_i >= y . axis_i + |tb_i^T y|``, ``t_i >= 0``,
    ``lo tau <= y_others <= hi tau`` (``tau = sign y_axis``), ``N . y = 1``

(``agg`` a sum for Q∞ with one ``t_i`` per contact, one shared ``t`` for Q1) is the exact
minimum of ``phi`` on the slice ``N(y) = 1`` of the cell: a convex programme, because every
``h_i`` is convex. Its value bounds ``min phi(y) / |y|`` over the cell from below exactly as the
linear programme of :mod:`.cells` does for polytopes (``N`` an over-estimate of ``|y|`` when the
value is nonnegative, an under-estimate otherwise), and its minimiser, normalised, is a direction
whose exact ``phi`` bounds the minimum from above.

The bound a cell is given is not the solver's objective but that of the programme's dual point:
the cone blocks of the dual give a point ``x`` of ``K - x_c`` (made exactly feasible), and
``phi(y) >= x . y`` everywhere, whose minimum over the cell (exact at its corners where positive,
:func:`.cell_steps._linear_minimum`) is a certified bound whatever the solver's accuracy. The dual
points are also kept (:attr:`_CellSOCP.points`) as cheap bounds for other cells.

The programme is written in the cell's own coordinates ``z = (tau, y_others)``, ``y = P z`` with
``P`` a signed permutation, so that every cell has the same sparsity pattern: one Clarabel solver
is built per set and only its values are updated from cell to cell.
"""

import numpy as np

#: Clarabel's gap and feasibility tolerances. The bound a cell gets is that of the dual point
#: made exactly feasible, so the tolerance decides how tight it is, not whether it is valid.
_SOLVER_TOL = 1e-7
_SAFETY = 1e-7
#: Dual points kept for the cheap bounds of later cells.
_POOL = 32


class _CellSOCP:
    """``min phi(y)`` over a cell's slice ``N . y = 1`` for cone sets (interface of ``_CellLP``)."""

    #: Options of the local descents that give the search its first upper bound (:func:`.cells._descend`).
    #: :meth:`bound` returns the bound of its dual point already (:func:`.cells._cells` need not recompute it).
    point_bound = True
    descent = {"count": 2, "max_steps": 24, "min_gain": 1e-4, "min_half": 1e-4}

    def __init__(self, sets):
        import clarabel

        self.clarabel = clarabel
        axis, tb = sets.axis, sets.tb
        k, dim, q = tb.shape
        self.dim, self.k, self.q = dim, k, q
        self.qinf = sets.metric == "qinf"
        n_t = k if self.qinf else 1
        self.n_t = n_t
        n = dim + n_t
        self.n = n
        self.center = sets.center
        self.axis, self.tb = axis, tb
        self.tb_flat = np.ascontiguousarray(tb.transpose(1, 0, 2).reshape(dim, k * q))  # (dim, k q)
        n_cell = 2 * (dim - 1)
        # rows: [norm (zero cone)] [cell rows, t >= 0 (nonnegative)] [per contact: 1 + q (SOC)]
        self.r_cell = 1
        self.r_t = 1 + n_cell
        self.r_soc = 1 + n_cell + n_t
        m_rows = self.r_soc + k * (1 + q)
        pattern = np.zeros((m_rows, n), dtype=bool)
        pattern[0, :dim] = True
        for j in range(dim - 1):
            pattern[self.r_cell + 2 * j, [0, j + 1]] = True
            pattern[self.r_cell + 2 * j + 1, [0, j + 1]] = True
        for t in range(n_t):
            pattern[self.r_t + t, dim + t] = True
        for i in range(k):
            r = self.r_soc + i * (1 + q)
            pattern[r:r + 1 + q, :dim] = True
            pattern[r, dim + (i if self.qinf else 0)] = True
        self.pattern_t = pattern.T.copy()  # CSC order: column by column, rows ascending
        self.dense = np.zeros((m_rows, n))
        for t in range(n_t):
            self.dense[self.r_t + t, dim + t] = -1.0
        for i in range(k):
            self.dense[self.r_soc + i * (1 + q), dim + (i if self.qinf else 0)] = -1.0
        # the SOC rows in y coordinates, (k, 1 + q, dim): s0 = t - axis . y, s_rest = tb^T y
        self.soc_y = np.concatenate([axis[:, None, :], -tb.transpose(0, 2, 1)], axis=1)
        self.b = np.zeros(m_rows)
        self.b[0] = 1.0
        self.cones = [clarabel.ZeroConeT(1), clarabel.NonnegativeConeT(n_cell + n_t)]
        self.cones += [clarabel.SecondOrderConeT(1 + q) for _ in range(k)]
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        settings.presolve_enable = False
        settings.input_sparse_dropzeros = False
        settings.tol_gap_abs = _SOLVER_TOL
        settings.tol_gap_rel = _SOLVER_TOL
        settings.tol_feas = _SOLVER_TOL
        settings.max_iter = 100
        self.settings = settings
        self.solver = None
        rows, cols = np.nonzero(pattern.T)  # (column, row) pairs in CSC order
        self.csc_indices = cols.astype(np.int64)
        self.csc_indptr = np.concatenate([[0], np.cumsum(pattern.sum(axis=0))]).astype(np.int64)
        # the position in the CSC data of each entry that changes from cell to cell
        pos = np.full((n, m_rows), -1, dtype=np.int64)
        pos[self.pattern_t] = np.arange(int(pattern.sum()))
        pos = pos.T  # (rows, columns)
        self._pos_norm = pos[0, :dim].copy()
        cell_rows = self.r_cell + 2 * np.arange(dim - 1)
        self._pos_hi = pos[cell_rows, 0].copy()
        self._pos_lo = pos[cell_rows + 1, 0].copy()
        self._pos_cell = np.concatenate([self._pos_norm, self._pos_hi, self._pos_lo])
        # the +-1 entries of the cell rows are the same in every cell
        for j in range(dim - 1):
            self.dense[self.r_cell + 2 * j, j + 1] = 1.0
            self.dense[self.r_cell + 2 * j + 1, j + 1] = -1.0
        self._faces = {}
        self._current_face = None
        self.n_lp = 0
        # optimal dual points of recent programmes (points of K - x_c): cheap bounds for other cells
        self.points = np.zeros((0, dim))
        self.last_point = None
        self.solved = clarabel.SolverStatus.Solved
        self.almost = getattr(clarabel.SolverStatus, "AlmostSolved", None)

    def pool(self, x0, parent_point):
        """(m, dim) points of ``K - x_c`` for the cheap bound of a cell."""
        from .cell_lp import _pool

        return _pool(self, x0, parent_point)

    def _dual_point(self, z):
        """The point of ``K - x_c`` that a (near-)optimal dual `z` certifies, made exactly feasible.

        Each contact's cone block ``(lam_i, w_i)`` of `z` is the point ``lam_i axis_i - tb_i w_i``
        of ``K_i`` once ``|w_i| <= lam_i <= 1`` (Q∞) or ``sum lam_i <= 1`` (Q1) is enforced.
        """
        k, q = self.k, self.q
        blocks = z[self.r_soc:].reshape(k, 1 + q)
        lam = np.maximum(blocks[:, 0], 0.0)
        if self.qinf:
            lam = np.minimum(lam, 1.0)
        else:
            lam = lam / max(1.0, float(lam.sum()))
        w = blocks[:, 1:]
        norms = np.sqrt((w * w).sum(axis=1))
        w = w * np.minimum(1.0, lam / np.where(norms > 0.0, norms, 1.0))[:, None]
        return lam @ self.axis - self.tb_flat @ w.ravel() - self.center

    def local_edges(self, corner_dirs, limit):
        """Cones have no finite facet set: a cell is never closed by enumeration."""
        return None

    def _perm(self, axis, sign):
        others = [b for b in range(self.dim) if b != axis]
        perm = np.zeros((self.dim, self.dim))  # y = perm @ z
        perm[axis, 0] = sign
        perm[others, np.arange(1, self.dim)] = 1.0
        return perm

    def _face(self, axis, sign):
        """(perm, constraint values, cost) of a cube face, computed once per face.

        The values are those of every cell of the face but the normalisation and the cell
        rows, which :meth:`_socp` writes in place at the positions :attr:`_pos_norm`,
        :attr:`_pos_hi`, ... of the CSC data."""
        key = (axis, sign)
        face = self._faces.get(key)
        if face is None:
            perm = self._perm(axis, sign)
            dense = self.dense.copy()
            dense[self.r_soc:, :self.dim] = (self.soc_y @ perm).reshape(-1, self.dim)
            cost = np.zeros(self.n)
            cost[:self.dim] = -(self.center @ perm)
            cost[self.dim:] = 1.0
            face = (perm, dense.T[self.pattern_t], cost)
            self._faces[key] = face
        return face

    def use_compiled(self):
        """The cell search runs on the compiled loop (:meth:`.cell_lp._CellLP.use_compiled`): the cone
        programmes stay Clarabel's, handed back from the loop."""

    def bound(self, axis, sign, lo, hi, over, centre, corner_dirs):
        """(lower bound on ``min phi(y) / |y|`` over the cell, a minimising direction) or (None, None):
        the cell bound of the searches (:meth:`.cell_lp._CellLP.bound`), the programme's certified bound."""
        value, y = self._socp(axis, sign, lo, hi, over)
        if value is None:
            return None, None
        # the certified bound is that of the dual point (a point of K - x_c, feasible by
        # construction), whatever the solver's accuracy: exact normalisation where positive
        # (_linear_minimum, its corner terms computed once)
        lengths = np.sqrt((corner_dirs * corner_dirs).sum(axis=1))
        d_over, d_under = corner_dirs @ over, corner_dirs @ centre

        def point_bound():
            num = corner_dirs @ self.last_point
            loose = float(np.minimum(num / d_over, num / d_under).min())
            exact = float((num / lengths).min())
            return max(exact, loose) if exact > 0.0 else loose

        bound = point_bound()
        if value < 0.0:
            value2, y2 = self._socp(axis, sign, lo, hi, centre)
            if value2 is not None:
                y = y2
                bound = max(bound, point_bound())
        return bound, y

    def _socp(self, axis, sign, lo, hi, norm_row):
        perm, template, cost = self._face(axis, sign)
        # the entries that change from cell to cell: the normalisation and the cell rows
        vals = np.concatenate([norm_row @ perm, -hi, lo])  # y_b - hi tau <= 0, lo tau - y_b <= 0
        new_face = self._current_face != (axis, sign)
        self._current_face = (axis, sign)
        if self.solver is None or new_face:
            data = template.copy()
            data[self._pos_cell] = vals
            if self.solver is None:
                from ._clarabel import CscMatrix, solver

                a = CscMatrix(data, self.csc_indices, self.csc_indptr, self.dense.shape)
                p = CscMatrix(np.zeros(0), np.zeros(0), np.zeros(self.n + 1), (self.n, self.n))
                self.solver = solver(p, cost, a, self.b, self.cones, self.settings)
            else:
                self.solver.update(q=cost, A=data)
        else:
            self.solver.update(A=(self._pos_cell, vals))  # a partial update (a third of a full one's time)
        sol = self.solver.solve()
        self.n_lp += 1
        if sol.status != self.solved and sol.status != self.almost:
            return None, None
        x = np.asarray(sol.x)
        z = np.asarray(sol.z)
        # the dual objective bounds the minimum from below (up to the dual residual); take the
        # smaller of the two objectives less a margin above the solver's tolerances
        primal = float(sol.obj_val)
        dual = float(-self.b @ z)
        value = min(primal, dual) - _SAFETY * max(1.0, abs(primal))
        self.last_point = self._dual_point(z)
        self.points = np.vstack([self.points[-(_POOL - 1):], self.last_point[None, :]])
        return value, perm @ x[:self.dim]
