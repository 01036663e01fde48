"""The HiGHS backend: the selection models as arrays, loaded into HiGHS.

The runtime (quiet instances, the status table :data:`STATUS_TABLE`, runs under a clock and
Ctrl-C) is :mod:`milpgrasp.solvers._highs_run`; its names are importable from here too, the
one place the exact methods and ``modeling/`` take HiGHS from (the oracle's cell LPs take the
runtime from ``_highs_run`` itself: the models here stand above the problem).

The models (variables ``z`` (n_candidates), ``t`` (1) and, for ``"q1"``, ``u``
(n_directions x n_candidates, row-major) in that column order; the objective maximises
``t``):

* ``"qinf"``: ``support @ z - t >= offset``, ``sum(z) == k``, ``z`` binary (relaxed:
  ``0 <= z <= 1``, the paper's eq. 27);
* ``"q1"``: ``support @ z`` is replaced by the assignment ``sum_i support[j, i] u[j, i]``
  with ``sum_i u[j, i] == 1`` and ``u[j, i] <= z[i]``.

The assignment variables ``u`` may be continuous in ``[0, 1]``: for a binary ``z`` with
support set ``S``, the feasible ``u[j, :]`` form the simplex over ``S``, on which the
linear function ``sum_i support[j, i] u[j, i]`` is at most ``max_{i in S} support[j, i]``
and attains it at a vertex. The MILP optimum with continuous ``u`` is therefore exactly
the Q1 optimum, and the LP relaxation is the same as with binary ``u`` (both relax ``u``
to ``[0, 1]``): binary ``u`` only adds ``n_directions * n_candidates`` integer variables
to branch on. ``binary_assignment=True`` builds the binary version for comparison.
"""

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ._highs_run import (  # noqa: F401 (the runtime, importable from here)
    INF,
    PROVEN_STATUSES,
    STATUS_TABLE,
    BuildCancelled,
    SolveGuard,
    Stopped,
    bound_proven,
    call_guarded,
    exit_if_left_running,
    highspy,
    is_infeasible,
    map_status,
    new_highs,
    route_log,
    run_highs,
    runs_left_running,
)

__all__ = [
    "STATUS_TABLE",
    "map_status",
    "bound_proven",
    "PROVEN_STATUSES",
    "new_highs",
    "route_log",
    "run_highs",
    "is_infeasible",
    "LinearModel",
    "selection_arrays",
    "pass_model",
    "INF",
    "SolveGuard",
    "Stopped",
    "BuildCancelled",
    "call_guarded",
    "runs_left_running",
    "exit_if_left_running",
    "scaled_for_highs",
    "unscaled_result",
]


@dataclass
class LinearModel:
    """A (mixed-integer) linear model ``max cost @ x`` s.t. ``row_lower <= matrix @ x <= row_upper``.

    Attributes
    ----------
    cost, col_lower, col_upper : (n_cols,) float
    integrality : (n_cols,) bool
        True for integer (binary) columns.
    matrix : (n_rows, n_cols) scipy.sparse.csc_matrix
    row_lower, row_upper : (n_rows,) float
        ``-INF`` / ``INF`` for a missing side.
    z : slice
        Columns of the selection variables.
    t : int
        Column of the margin variable.
    u : slice or None
        Columns of the Q1 assignment variables (row-major ``(n_directions, n_candidates)``).
    """

    cost: np.ndarray
    col_lower: np.ndarray
    col_upper: np.ndarray
    integrality: np.ndarray
    matrix: sp.csc_matrix
    row_lower: np.ndarray
    row_upper: np.ndarray
    z: slice
    t: int
    u: slice | None = None

    @property
    def n_cols(self):
        return self.matrix.shape[1]

    @property
    def n_rows(self):
        return self.matrix.shape[0]


def selection_arrays(problem, *, relax=False, binary_assignment=False):
    """The selection model of `problem` as sparse arrays (see the module docstring).

    Parameters
    ----------
    problem : SelectionProblem
    relax : bool, default False
        Relax every integer variable to ``[0, 1]`` (for ``"qinf"`` this is eq. 27).
    binary_assignment : bool, default False
        For ``"q1"``: make the assignment variables ``u`` binary too (same optimum and same
        LP relaxation as continuous ``u``; kept to check exactly that).

    Returns
    -------
    LinearModel
        Rows: ``n_directions`` margin rows ``support @ z - t >= offset`` (for q1, with
        ``u`` in place of ``z``), then for q1 ``n_directions`` assignment rows
        ``sum_i u[j, i] == 1`` and ``n_directions * n_candidates`` link rows
        ``u[j, i] - z[i] <= 0``, and last the cardinality row ``sum(z) == k``.
    """
    m, n = problem.n_directions, problem.n_candidates
    support, offset, k = problem.support, problem.offset, problem.k
    if problem.metric == "qinf":
        n_cols = n + 1
        blocks = sp.bmat(
            [
                [sp.csc_matrix(support), -np.ones((m, 1))],
                [np.ones((1, n)), None],
            ],
            format="csc",
        )
        row_lower = np.concatenate([offset, [k]])
        row_upper = np.concatenate([np.full(m, INF), [k]])
        integrality = np.zeros(n_cols, dtype=bool)
        integrality[:n] = not relax
        u = None
    else:
        mn = m * n
        n_cols = n + 1 + mn
        eye_n = sp.identity(n, format="csc")
        # margin rows: sum_i support[j, i] u[j, i] - t >= offset[j]
        margin_u = sp.csr_matrix(
            (support.ravel(), np.arange(mn), np.arange(0, mn + 1, n)), shape=(m, mn)
        )
        assign_u = sp.csr_matrix((np.ones(mn), np.arange(mn), np.arange(0, mn + 1, n)), shape=(m, mn))
        link_z = -sp.vstack([eye_n] * m, format="csc") if m > 1 else -eye_n
        blocks = sp.bmat(
            [
                [None, -np.ones((m, 1)), margin_u],
                [None, None, assign_u],
                [link_z, None, sp.identity(mn, format="csc")],
                [np.ones((1, n)), None, None],
            ],
            format="csc",
        )
        row_lower = np.concatenate([offset, np.ones(m), np.full(mn, -INF), [k]])
        row_upper = np.concatenate([np.full(m, INF), np.ones(m), np.zeros(mn), [k]])
        integrality = np.zeros(n_cols, dtype=bool)
        integrality[:n] = not relax
        integrality[n + 1 :] = binary_assignment and not relax
        u = slice(n + 1, n + 1 + mn)
    blocks.eliminate_zeros()
    blocks.sort_indices()
    cost = np.zeros(n_cols)
    cost[n] = 1.0
    col_lower = np.zeros(n_cols)
    col_upper = np.ones(n_cols)
    col_lower[n], col_upper[n] = -INF, INF
    return LinearModel(
        cost=cost,
        col_lower=col_lower,
        col_upper=col_upper,
        integrality=integrality,
        matrix=blocks,
        row_lower=row_lower.astype(np.float64),
        row_upper=row_upper.astype(np.float64),
        z=slice(0, n),
        t=n,
        u=u,
    )


# columns handed to HiGHS per call while loading a model: the clock and Ctrl-C are
# checked in between (HiGHS holds the GIL while it copies; a block of 100,000 columns of
# the Q1 model takes about 0.04 s)
_LOAD_COLUMNS = 100_000


def pass_model(h, model, *, maximize=True, guard=None):
    """Load a :class:`LinearModel` into the empty Highs instance `h`.

    The rows (bounds only) first, then the columns with their matrix entries in blocks of
    ``_LOAD_COLUMNS``, straight from the arrays (a ``HighsLp`` built attribute by
    attribute costs a second per million columns in conversions, and its ``passModel``
    cannot be interrupted).

    Parameters
    ----------
    h : highspy.Highs
    model : LinearModel
    maximize : bool, default True
    guard : SolveGuard, optional
        Checked between blocks: when it says stop, loading ends there (`h` then holds a
        part of the model and must not be run).

    Returns
    -------
    bool
        True when the whole model was loaded, False when `guard` stopped it.

    Raises
    ------
    RuntimeError
        When HiGHS refuses the model (a call returns kError).
    """
    def checked(status, what):
        if status == highspy.HighsStatus.kError:
            raise RuntimeError(f"HiGHS refused the model ({what} returned kError)")

    n_rows, n_cols = int(model.n_rows), int(model.n_cols)
    checked(h.changeObjectiveSense(highspy.ObjSense.kMaximize if maximize else highspy.ObjSense.kMinimize),
            "changeObjectiveSense")
    no_entries = np.zeros(0, dtype=np.int32)
    checked(h.addRows(n_rows, np.ascontiguousarray(model.row_lower, dtype=np.float64),
                      np.ascontiguousarray(model.row_upper, dtype=np.float64), 0, np.zeros(n_rows, dtype=np.int32),
                      no_entries, np.zeros(0)), "addRows")
    a = sp.csc_matrix(model.matrix)
    indptr = np.asarray(a.indptr, dtype=np.int64)
    indices = np.ascontiguousarray(a.indices, dtype=np.int32)
    data = np.ascontiguousarray(a.data, dtype=np.float64)
    cost = np.ascontiguousarray(model.cost, dtype=np.float64)
    lower = np.ascontiguousarray(model.col_lower, dtype=np.float64)
    upper = np.ascontiguousarray(model.col_upper, dtype=np.float64)
    for first in range(0, n_cols, _LOAD_COLUMNS):
        if guard is not None and guard.stop_reason() is not None:
            return False
        last = min(first + _LOAD_COLUMNS, n_cols)
        lo, hi = int(indptr[first]), int(indptr[last])
        checked(h.addCols(last - first, cost[first:last], lower[first:last], upper[first:last], hi - lo,
                          (indptr[first:last] - lo).astype(np.int32), indices[lo:hi], data[lo:hi]), "addCols")
    integer = np.flatnonzero(model.integrality).astype(np.int32)
    if integer.size:
        # one call on the integer columns: a Python list of n_cols enums costs about 1 s
        # on a 300,000-column Q1 model
        kinds = np.full(integer.size, int(highspy.HighsVarType.kInteger), dtype=np.uint8)
        if h.changeColsIntegrality(integer.size, integer, kinds) == highspy.HighsStatus.kError:
            raise RuntimeError("HiGHS refused the model's integrality (changeColsIntegrality returned kError)")
    return True


# HiGHS reads |values| >= 1e20 as infinite and drops matrix entries below 1e-9: a table whose
# largest entry is outside this range is solved as an exact power-of-two rescaling (one
# implementation for every exact method: :mod:`milpgrasp.solvers._scale`).
from ._scale import normalised as scaled_for_highs  # noqa: E402
from ._scale import unscaled_result  # noqa: E402,F401
