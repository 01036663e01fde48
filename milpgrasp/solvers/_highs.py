"""The HiGHS backend: quiet solver instances, the status table, and the selection models as arrays.

This module and ``solvers/_highs_lp.py`` are the only users of :mod:`highspy`. Everything
HiGHS reports is translated here, through one table, :data:`STATUS_TABLE`, into
:class:`milpgrasp.result.Status`; the raw HiGHS status is kept in the message.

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

import ctypes
import os
import sys
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..result import Status

__all__ = [
    "STATUS_TABLE",
    "map_status",
    "new_highs",
    "run_highs",
    "is_infeasible",
    "LinearModel",
    "selection_arrays",
    "pass_model",
    "INF",
]

try:
    import highspy
except ImportError as exc:  # pragma: no cover - highspy is a hard dependency
    raise ImportError("milpgrasp's exact solvers need highspy: `pip install highspy`") from exc

INF = float(highspy.kHighsInf)
_MS = highspy.HighsModelStatus

# HiGHS model status -> (our Status, or None when HiGHS has no usable answer; description).
# None means: infeasible, unbounded, or a HiGHS error; callers decide what that means
# (an infeasible set-cover level is an answer, an infeasible selection model is a bug).
STATUS_TABLE = {
    _MS.kOptimal: (Status.OPTIMAL, "optimal within the requested gap"),
    _MS.kTimeLimit: (Status.TIME_LIMIT, "time limit reached"),
    _MS.kIterationLimit: (Status.NODE_LIMIT, "iteration limit reached"),
    _MS.kSolutionLimit: (Status.NODE_LIMIT, "node or solution limit reached"),
    _MS.kInterrupt: (Status.INTERRUPTED, "interrupted"),
    _MS.kHighsInterrupt: (Status.INTERRUPTED, "interrupted"),
    _MS.kObjectiveBound: (Status.HEURISTIC, "objective bound reached"),
    _MS.kObjectiveTarget: (Status.HEURISTIC, "objective target reached"),
    _MS.kMemoryLimit: (Status.HEURISTIC, "memory limit reached"),
    _MS.kInfeasible: (None, "infeasible"),
    _MS.kUnboundedOrInfeasible: (None, "unbounded or infeasible"),
    _MS.kUnbounded: (None, "unbounded"),
    _MS.kNotset: (None, "not solved"),
    _MS.kLoadError: (None, "load error"),
    _MS.kModelError: (None, "model error"),
    _MS.kPresolveError: (None, "presolve error"),
    _MS.kSolveError: (None, "solve error"),
    _MS.kPostsolveError: (None, "postsolve error"),
    _MS.kModelEmpty: (None, "empty model"),
    _MS.kUnknown: (None, "unknown"),
}

_INFEASIBLE = (_MS.kInfeasible, _MS.kUnboundedOrInfeasible)


def map_status(model_status):
    """Translate a HiGHS model status into ``(Status or None, message)``.

    Parameters
    ----------
    model_status : highspy.HighsModelStatus
        As returned by ``Highs.getModelStatus()``.

    Returns
    -------
    status : Status or None
        None when HiGHS has no usable answer (infeasible, unbounded or an error).
    message : str
        A description that keeps the raw HiGHS status, e.g.
        ``"HiGHS kTimeLimit: time limit reached"``.
    """
    status, text = STATUS_TABLE.get(model_status, (None, "unrecognised status"))
    name = getattr(model_status, "name", str(model_status))
    return status, f"HiGHS {name}: {text}"


def is_infeasible(model_status):
    """True when HiGHS proved the model infeasible (or unbounded-or-infeasible)."""
    return model_status in _INFEASIBLE


_banner_done = False


def _absorb_banner():
    # HiGHS prints a copyright banner from C++ to stdout when the first instance of the
    # process is created; house style forbids prints, so the first instance is made with
    # file descriptor 1 pointing at /dev/null.
    global _banner_done
    if _banner_done:
        return
    _banner_done = True
    try:
        sys.stdout.flush()
        libc = ctypes.CDLL(None)
        saved = os.dup(1)
    except (OSError, ValueError, AttributeError):  # pragma: no cover - exotic platforms
        highspy.Highs()
        return
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(devnull, 1)
            highspy.Highs()
            libc.fflush(None)
        finally:
            os.dup2(saved, 1)
            os.close(devnull)
    finally:
        os.close(saved)


def new_highs(*, threads=None, time_limit=None, verbose=False, **options):
    """A quiet :class:`highspy.Highs` instance with the common options set.

    Parameters
    ----------
    threads : int, optional
        HiGHS ``threads`` option (None: the HiGHS default). :func:`run_highs` copes with
        HiGHS's process-wide scheduler when this changes between solves.
    time_limit : float, optional
        Seconds (HiGHS ``time_limit``); None for no limit.
    verbose : bool, default False
        Let HiGHS log to the console.
    **options
        Further HiGHS options, passed to ``setOptionValue``.
    """
    _absorb_banner()
    h = highspy.Highs()
    h.setOptionValue("output_flag", bool(verbose))
    h.setOptionValue("log_to_console", bool(verbose))
    if threads is not None:
        h.setOptionValue("threads", int(threads))
    if time_limit is not None:
        h.setOptionValue("time_limit", float(max(time_limit, 0.0)))
    for name, value in options.items():
        if h.setOptionValue(name, value) != highspy.HighsStatus.kOk:
            raise ValueError(f"HiGHS refused option {name}={value!r}")
    return h


def run_highs(h):
    """Run `h`; return ``(Status or None, message, model_status)``.

    HiGHS keeps one thread scheduler per process and refuses to run when an instance
    asks for a different number of threads; the scheduler is then reset and the run
    retried once.
    """
    run_status = h.run()
    if run_status == highspy.HighsStatus.kError and h.getModelStatus() == _MS.kNotset:
        highspy.Highs.resetGlobalScheduler(True)
        run_status = h.run()
    model_status = h.getModelStatus()
    status, message = map_status(model_status)
    return status, message, model_status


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


def pass_model(h, model, *, maximize=True):
    """Load a :class:`LinearModel` into the Highs instance `h` (column-wise, in one call)."""
    lp = highspy.HighsLp()
    lp.num_col_ = int(model.n_cols)
    lp.num_row_ = int(model.n_rows)
    lp.col_cost_ = np.ascontiguousarray(model.cost, dtype=np.float64)
    lp.col_lower_ = np.ascontiguousarray(model.col_lower, dtype=np.float64)
    lp.col_upper_ = np.ascontiguousarray(model.col_upper, dtype=np.float64)
    lp.row_lower_ = np.ascontiguousarray(model.row_lower, dtype=np.float64)
    lp.row_upper_ = np.ascontiguousarray(model.row_upper, dtype=np.float64)
    a = model.matrix
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.num_col_ = int(model.n_cols)
    lp.a_matrix_.num_row_ = int(model.n_rows)
    lp.a_matrix_.start_ = np.ascontiguousarray(a.indptr, dtype=np.int32)
    lp.a_matrix_.index_ = np.ascontiguousarray(a.indices, dtype=np.int32)
    lp.a_matrix_.value_ = np.ascontiguousarray(a.data, dtype=np.float64)
    if model.integrality.any():
        lp.integrality_ = [
            highspy.HighsVarType.kInteger if flag else highspy.HighsVarType.kContinuous for flag in model.integrality
        ]
    lp.sense_ = highspy.ObjSense.kMaximize if maximize else highspy.ObjSense.kMinimize
    status = h.passModel(lp)
    if status == highspy.HighsStatus.kError:
        raise RuntimeError("HiGHS refused the model (passModel returned kError)")
    return lp
