"""The selection models stated in cvxpy, solved with HiGHS through cvxpy (method ``"cvxpy"``).

The statement follows the paper: with ``z`` the selection, ``t`` the margin,

* Q∞ (eq. 27 when relaxed)::

      maximise t  s.t.  support @ z - t >= offset,  sum(z) == k,  z in {0, 1}^n

* Q1, the max of the selected columns through an assignment ``u`` (n_directions x
  n_candidates)::

      maximise t  s.t.  sum(support * u, axis=1) - t >= offset,
                        sum(u, axis=1) == 1,  0 <= u <= z (broadcast over rows),
                        sum(z) == k,  z in {0, 1}^n

* conflicts (:attr:`SelectionProblem.conflicts`), both metrics: ``z[a] + z[b] <= 1`` for
  every pair ``(a, b)``.

  ``u`` is continuous: for binary ``z`` its optimum is the 0/1 assignment of each row to
  its best selected column (see :mod:`milpgrasp.solvers._highs`).

The variables are reachable through ``cvxpy_problem.var_dict``: ``"z"``, ``"t"`` and, for
Q1, ``"u"``.
"""

import logging
import sys
import threading
import time
import warnings

import numpy as np

from .._logging import ForwardRecords, emit_log_line, get_logger, solver_log_enabled
from .._validation import check_bool
from ..problem import SelectionProblem
from ..solvers._memory import memory_safe

_cvxpy_log = get_logger("milpgrasp.modeling.cvxpy")


class _BuildThreadStdout:
    """``sys.stdout`` while cvxpy compiles: what the build thread prints goes to the logger.

    cvxpy prints its "Compilation" banner with ``print`` (its other lines go through its
    logger); lines written from the ``milpgrasp-build`` thread become DEBUG records of
    ``milpgrasp.modeling.cvxpy`` (rules of dashes dropped), every other thread's output
    goes to the real stdout untouched.
    """

    def __init__(self, original, verbose):
        self._original = original
        self._verbose = verbose

    def write(self, text):
        if threading.current_thread().name != "milpgrasp-build":
            return self._original.write(text)
        for line in str(text).splitlines():
            if line.strip(" -"):
                emit_log_line(_cvxpy_log, logging.DEBUG, line.strip(), self._verbose)
        return len(text)

    def flush(self):
        self._original.flush()

    def __getattr__(self, name):
        return getattr(self._original, name)


def _forward_cvxpy_log(verbose):
    """A filter for cvxpy's ``__cvxpy__`` logger: this call's records to ``milpgrasp.modeling.cvxpy``."""
    caller = threading.get_ident()
    return ForwardRecords(_cvxpy_log, lambda record: record.thread == caller or record.threadName == "milpgrasp-build",
                          verbose=verbose)

__all__ = ["to_cvxpy", "solve_cvxpy"]


def _import_cvxpy():
    try:
        import cvxpy
    except ImportError as exc:
        raise ImportError("the cvxpy model needs cvxpy: `pip install cvxpy` (HiGHS comes with highspy)") from exc
    return cvxpy


def to_cvxpy(problem, relax=False):
    """The selection model of `problem` as a :class:`cvxpy.Problem`.

    Parameters
    ----------
    problem : SelectionProblem
    relax : bool, default False
        ``0 <= z <= 1`` instead of ``z`` boolean (for Q∞ this is the paper's eq. 27).

    Returns
    -------
    cvxpy.Problem
        Maximises ``t``. Its ``var_dict`` holds ``"z"`` ((n_candidates,) boolean, or
        continuous when relaxed), ``"t"`` (scalar) and for Q1 ``"u"``
        ((n_directions, n_candidates) continuous).

    Examples
    --------
    >>> import numpy as np
    >>> from milpgrasp import SelectionProblem
    >>> from milpgrasp.modeling import to_cvxpy
    >>> p = SelectionProblem.from_table(np.array([[1.0, 0.0, 0.5], [0.0, 1.0, 0.5]]), 1)
    >>> model = to_cvxpy(p, relax=True)
    >>> round(model.solve(solver="HIGHS"), 6)
    0.5
    >>> sorted(model.var_dict)
    ['t', 'z']
    """
    cp = _import_cvxpy()
    if not isinstance(problem, SelectionProblem):
        raise TypeError(f"`problem` must be a SelectionProblem, got {type(problem).__name__}")
    relax = check_bool(relax, "relax")
    m, n = problem.n_directions, problem.n_candidates
    support, offset = problem.support, problem.offset
    z = cp.Variable(n, name="z", boolean=not relax)
    t = cp.Variable(name="t")
    constraints = [cp.sum(z) == problem.k]
    if relax:
        constraints += [z >= 0, z <= 1]
    if problem.metric == "qinf":
        constraints.append(support @ z - t >= offset)
    else:
        u = cp.Variable((m, n), name="u")
        constraints += [
            cp.sum(cp.multiply(support, u), axis=1) - t >= offset,
            cp.sum(u, axis=1) == 1,
            u >= 0,
            u <= cp.reshape(z, (1, n), order="C"),
        ]
    if problem.has_conflicts:
        pairs = problem.conflicts
        constraints.append(z[pairs[:, 0]] + z[pairs[:, 1]] <= 1)
    return cp.Problem(cp.Maximize(t), constraints)


def _guarded_highs(cp, guard, verbose):
    """A cvxpy solver (custom-solver interface) running HiGHS through milpgrasp's backend.

    cvxpy's own HIGHS interface runs a HiGHS instance the caller cannot reach, so Ctrl-C
    and the clock would wait for HiGHS to finish. This subclass keeps cvxpy's reductions
    and its translation of the answer, and runs the compiled data under `guard` with
    :func:`milpgrasp.solvers._highs.run_highs`. After a solve, ``outcome`` holds
    ``(Status or None, message, HiGHS model status or None)`` and ``solution_valid``
    says whether HiGHS has a primal solution to unpack.
    """
    import cvxpy.settings as s
    from cvxpy.reductions.solvers.conic_solvers.conic_solver import dims_to_solver_dict
    from cvxpy.reductions.solvers.conic_solvers.highs_conif import HIGHS
    import scipy.sparse as sp

    from ..solvers import _highs

    class GuardedHighs(HIGHS):
        # cvxpy has one word, user_limit, for a run stopped early with a solution
        STATUS_MAP = {**HIGHS.STATUS_MAP, "kInterrupt": s.USER_LIMIT, "kHighsInterrupt": s.USER_LIMIT}
        outcome = (None, "HiGHS not run", None)
        solution_valid = False

        def name(self):
            return "MILPGRASP_HIGHS"

        def solve_via_data(self, data, warm_start, verbose_flag, solver_opts, solver_cache=None):
            if guard.stop_reason() is not None:
                self.outcome = (guard.stop_reason(), "HiGHS not started", None)
                return None
            dims = dims_to_solver_dict(data[s.DIMS])
            a = sp.csc_matrix(data[s.A])
            b = np.asarray(data[s.B], dtype=np.float64)
            n_eq, n_leq = dims[s.EQ_DIM], dims[s.LEQ_DIM]
            n = a.shape[1]
            lower = np.full(n, -_highs.INF) if data[s.LOWER_BOUNDS] is None else np.array(data[s.LOWER_BOUNDS], float)
            upper = np.full(n, _highs.INF) if data[s.UPPER_BOUNDS] is None else np.array(data[s.UPPER_BOUNDS], float)
            integrality = np.zeros(n, dtype=bool)
            boolean = np.asarray(data[s.BOOL_IDX], dtype=np.int64)
            integrality[boolean] = True
            integrality[np.asarray(data[s.INT_IDX], dtype=np.int64)] = True
            lower[boolean] = np.maximum(lower[boolean], 0.0)
            upper[boolean] = np.minimum(upper[boolean], 1.0)
            model = _highs.LinearModel(
                cost=np.asarray(data[s.C], dtype=np.float64),
                col_lower=lower,
                col_upper=upper,
                integrality=integrality,
                matrix=a,
                row_lower=np.concatenate([b[:n_eq], np.full(n_leq, -_highs.INF)]),
                row_upper=b[: n_eq + n_leq],
                z=slice(0, 0),
                t=-1,
            )
            h = _highs.new_highs(time_limit=guard.remaining(), verbose=verbose, log_level=logging.DEBUG,
                                 **solver_opts)
            _highs.pass_model(h, model, maximize=False, guard=guard)  # cvxpy minimises -t
            if guard.stop_reason() is not None:
                self.outcome = (guard.stop_reason(), "stopped while loading the model into HiGHS", None)
                return None
            status, message, model_status = _highs.run_highs(h, guard)
            self.outcome = (status, message, model_status)
            if model_status is None:  # left running: nothing may be read from h
                self.solution_valid = False
                return None
            info = h.getInfo()
            self.solution_valid = (
                info.primal_solution_status == 2 and self.STATUS_MAP.get(model_status.name) in s.SOLUTION_PRESENT
            )
            results = {
                "solution": h.getSolution(),
                "info": info,
                "model_status": model_status.name,
                "run_time": h.getRunTime(),
            }
            if model_status.name == "kInfeasible":
                results["dual_ray"] = h.getDualRay()
            return results

    return GuardedHighs()


@memory_safe("cvxpy")
def solve_cvxpy(problem, *, time_limit=None, rel_gap=1e-4, abs_gap=0.0, verbose=False):
    """Solve the cvxpy statement of the selection model with HiGHS (a cross-check of ``"milp"``).

    Parameters
    ----------
    problem : SelectionProblem
    time_limit : float, optional
        Seconds for the whole call (the model build and cvxpy's compilation included);
        None for no limit.
    rel_gap, abs_gap : float
        HiGHS's ``mip_rel_gap`` and ``mip_abs_gap`` (default 1e-4 and 0: absolute gaps are in
        the table's units, and none keeps the test relative at every scale); the status is OPTIMAL only when the
        re-evaluated margin and HiGHS's bound meet milpgrasp's gap test.
    verbose : bool, default False
        Show cvxpy's compilation log and the HiGHS log on stderr even when logging is not
        configured (they are always on the ``milpgrasp.modeling.cvxpy`` and
        ``milpgrasp.solvers.highs`` loggers at DEBUG; never on stdout).

    Returns
    -------
    SelectionResult
        TIME_LIMIT or INTERRUPTED (Ctrl-C) with the best of HiGHS's set and the SATURATE
        set and a valid bound when the call was stopped, at any stage.

    Notes
    -----
    cvxpy compiles the statement; the compiled data is run by a cvxpy custom solver on
    milpgrasp's HiGHS backend (:func:`milpgrasp.solvers._highs.run_highs` under a
    :class:`~milpgrasp.solvers._highs.SolveGuard`), and the answer is read through
    cvxpy's public ``Problem.status`` and ``unpack_results``. Tables whose entries HiGHS
    cannot take (beyond about ``1e±3``) are solved on an exact power-of-two rescaling.
    """
    from ..solvers import _highs
    from ..solvers._highs_common import check_limits, finish_highs_result, stopped_before_highs

    start = time.perf_counter()
    time_limit, rel_gap, abs_gap, _, verbose = check_limits(time_limit, rel_gap, abs_gap, None, verbose)
    work, factor = _highs.scaled_for_highs(problem)
    with _highs.SolveGuard(time_limit, start=start) as guard:
        try:
            # a first import of cvxpy takes seconds: in a worker thread, so that Ctrl-C
            # and the clock stop the call meanwhile
            cp = _highs.call_guarded(_import_cvxpy, guard)
        except _highs.Stopped as stop:
            return stopped_before_highs(problem, work, factor, stop, "while importing cvxpy", method="cvxpy",
                                        start_time=start, rel_gap=rel_gap, abs_gap=abs_gap)
        result = _solve_cvxpy(cp, work, guard, rel_gap=rel_gap, abs_gap=abs_gap / factor, verbose=verbose,
                              finish=finish_highs_result)
    return _highs.unscaled_result(problem, result, factor, start_time=start, work=work)


def _solve_cvxpy(cp, problem, guard, *, rel_gap, abs_gap, verbose, finish):
    """The body of :func:`solve_cvxpy` under its guard."""
    from ..solvers import _highs
    from ..solvers._highs_common import highs_gaps

    def stopped(status, message):
        return finish(problem, None, None, status, message, method="cvxpy", start_time=guard.start,
                      rel_gap=rel_gap, abs_gap=abs_gap)

    model = to_cvxpy(problem)
    solver = _guarded_highs(cp, guard, verbose)
    # cvxpy's compilation log goes to the milpgrasp logger (DEBUG), not to cvxpy's stderr handler
    compile_log = verbose or solver_log_enabled(_cvxpy_log)
    forward = _forward_cvxpy_log(verbose)
    cvxpy_logger = logging.getLogger("__cvxpy__")
    stdout = sys.stdout
    if compile_log:
        cvxpy_logger.addFilter(forward)
        sys.stdout = _BuildThreadStdout(stdout, verbose)
    try:
        # cvxpy's compilation cannot be interrupted: it runs in a worker thread that is
        # ended (and its work dropped) when Ctrl-C or the clock stops the solve first
        # (the SciPy back end: cvxpy's default C++ one held the GIL for 2.5 s at a stretch on
        # the Q1 model of brain at 400 candidates, so that neither Ctrl-C nor the clock was
        # seen meanwhile; the SciPy one compiles it in half the time with no pause over 0.05 s)
        data, chain, inverse_data = _highs.call_guarded(
            lambda: model.get_problem_data(solver, verbose=compile_log, canon_backend="SCIPY"), guard, cancel=True
        )
    except _highs.Stopped as stop:
        return stopped(stop.status, f"cvxpy: {stop.reason} while compiling the model")
    finally:
        cvxpy_logger.removeFilter(forward)
        if compile_log:
            sys.stdout = stdout
    highs_rel, highs_abs = highs_gaps(problem, rel_gap, abs_gap)
    options = {"mip_rel_gap": highs_rel, "mip_abs_gap": highs_abs}
    raw = chain.solve_via_data(model, data, warm_start=False, verbose=verbose, solver_opts=options)
    status, message, model_status = solver.outcome
    if model_status is None:
        return stopped(status, f"cvxpy: {message}")
    z = None
    if solver.solution_valid:
        with warnings.catch_warnings():
            # a time limit makes cvxpy warn "Solution may be inaccurate": the status
            # and the bound below say what the solution is
            warnings.filterwarnings("ignore", message="Solution may be inaccurate")
            model.unpack_results(raw, chain, inverse_data)
        z = model.var_dict["z"].value
    info = raw["info"]
    bound = -info.mip_dual_bound  # cvxpy hands HiGHS "minimise -t" for Maximize(t)
    return finish(
        problem,
        z,
        bound,
        status,
        message,
        method="cvxpy",
        start_time=guard.start,
        rel_gap=rel_gap,
        abs_gap=abs_gap,
        nodes=info.mip_node_count,
        prefix=f"cvxpy {model.status if solver.solution_valid else 'no solution'}",
    )
