"""The selection models stated in cvxpy, solved with HiGHS through cvxpy (method ``"cvxpy"``).

The statement follows the paper: with ``z`` the selection, ``t`` the margin,

* Q∞ (eq. 27 when relaxed)::

      maximise t  s.t.  support @ z - t >= offset,  sum(z) == k,  z in {0, 1}^n

* Q1, the max of the selected columns through an assignment ``u`` (n_directions x
  n_candidates)::

      maximise t  s.t.  sum(support * u, axis=1) - t >= offset,
                        sum(u, axis=1) == 1,  0 <= u <= z (broadcast over rows),
                        sum(z) == k,  z in {0, 1}^n

  ``u`` is continuous: for binary ``z`` its optimum is the 0/1 assignment of each row to
  its best selected column (see :mod:`milpgrasp.solvers._highs`).

The variables are reachable through ``cvxpy_problem.var_dict``: ``"z"``, ``"t"`` and, for
Q1, ``"u"``.
"""

import time
import warnings

from .._validation import check_bool
from ..problem import SelectionProblem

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
    return cp.Problem(cp.Maximize(t), constraints)


def _highs_status(model, cvxpy_status):
    """The HiGHS model status behind a cvxpy solve."""
    from ..solvers import _highs

    # cvxpy keeps the HiGHS results of the last solve in its solver cache; use the raw
    # status when it is there, else translate cvxpy's summary.
    cached = getattr(model, "_solver_cache", {}).get("HIGHS")
    if cached is not None:
        try:
            return _highs.highspy.HighsModelStatus.__members__[cached[2]["model_status"]]
        except (KeyError, IndexError, TypeError):
            pass
    fallback = {
        "optimal": "kOptimal",
        "optimal_inaccurate": "kOptimal",
        "user_limit": "kTimeLimit",
        "infeasible": "kInfeasible",
        "unbounded": "kUnbounded",
    }
    return _highs.highspy.HighsModelStatus.__members__[fallback.get(cvxpy_status, "kUnknown")]


def solve_cvxpy(problem, *, time_limit=None, rel_gap=1e-4, abs_gap=1e-9, verbose=False):
    """Solve the cvxpy statement of the selection model with HiGHS (a cross-check of ``"milp"``).

    Parameters
    ----------
    problem : SelectionProblem
    time_limit : float, optional
        Seconds given to HiGHS (the model build is not counted); None for no limit.
    rel_gap, abs_gap : float
        HiGHS's ``mip_rel_gap`` and ``mip_abs_gap``; the status is OPTIMAL only when the
        re-evaluated margin and HiGHS's bound meet milpgrasp's gap test.
    verbose : bool, default False
        Show the cvxpy and HiGHS logs.

    Returns
    -------
    SelectionResult
    """
    from ..solvers import _highs
    from ..solvers.milp import check_limits, finish_highs_result

    start = time.perf_counter()
    time_limit, rel_gap, abs_gap, _, verbose = check_limits(time_limit, rel_gap, abs_gap, None, verbose)
    cp = _import_cvxpy()
    _highs.new_highs()  # absorbs HiGHS's banner before cvxpy creates its instance
    model = to_cvxpy(problem)
    options = {"mip_rel_gap": rel_gap, "mip_abs_gap": abs_gap}
    if time_limit is not None:
        options["time_limit"] = max(time_limit - (time.perf_counter() - start), 0.0)
    try:
        with warnings.catch_warnings():
            # a time limit makes cvxpy warn "Solution may be inaccurate": the status
            # and the bound below say what the solution is
            warnings.filterwarnings("ignore", message="Solution may be inaccurate")
            model.solve(solver=cp.HIGHS, verbose=verbose, **options)
    except cp.error.SolverError as exc:
        raise RuntimeError(f"cvxpy/HiGHS failed on the selection model: {exc}") from None
    model_status = _highs_status(model, model.status)
    z = model.var_dict["z"].value
    info = getattr(model.solver_stats, "extra_stats", None)
    bound = getattr(info, "mip_dual_bound", None) if info is not None else None
    if bound is not None:
        bound = -bound  # cvxpy hands HiGHS "minimise -t" for Maximize(t)
    nodes = getattr(info, "mip_node_count", 0) if info is not None else 0
    return finish_highs_result(
        problem,
        z,
        bound,
        model_status,
        method="cvxpy",
        start_time=start,
        rel_gap=rel_gap,
        abs_gap=abs_gap,
        nodes=nodes,
        prefix=f"cvxpy {model.status}",
    )
