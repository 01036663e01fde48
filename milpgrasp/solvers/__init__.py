"""The solver registry and :func:`solve`.

Every method is a function ``method(problem, **options) -> SelectionResult`` with its
options keyword-only. The registry maps each method's name to ``"module:function"`` so
that listing the methods, or refusing an unknown one, imports nothing heavy.
"""

import inspect
import time
from importlib import import_module

import numpy as np

from ..problem import SelectionProblem
from ..result import SelectionResult, Status, relative_gap
from ..tolerances import TOL

__all__ = ["solve", "methods", "make_result", "EXACT_METHODS", "HEURISTIC_METHODS"]

_REGISTRY = {
    # heuristics (Algorithm 2 and the paper's baselines)
    "saturate": "milpgrasp.solvers.saturate:saturate",
    "saturate+polish": "milpgrasp.solvers.saturate:saturate_polish",
    "greedy": "milpgrasp.solvers.heuristics:greedy",
    "random": "milpgrasp.solvers.heuristics:random_selection",
    "uniform": "milpgrasp.solvers.heuristics:uniform_selection",
    # exact methods
    "bnb": "milpgrasp.solvers.bnb:branch_and_bound",
    "milp": "milpgrasp.solvers.milp:milp",
    "cover": "milpgrasp.solvers.milp:cover",
    "cvxpy": "milpgrasp.modeling.cvxpy_model:solve_cvxpy",
    "pyomo": "milpgrasp.modeling.pyomo_model:solve_pyomo",
    "brute": "milpgrasp.solvers.brute:brute_force",
}

EXACT_METHODS = ("bnb", "milp", "cover", "cvxpy", "pyomo", "brute")
HEURISTIC_METHODS = ("saturate", "saturate+polish", "greedy", "random", "uniform")


def methods():
    """The names of the registered methods, exact ones last."""
    return list(_REGISTRY)


def _resolve(method):
    if not isinstance(method, str) or method.lower() not in _REGISTRY:
        valid = ", ".join(repr(m) for m in _REGISTRY)
        raise ValueError(f"`method` must be one of {valid}; got {method!r}")
    module_name, func_name = _REGISTRY[method.lower()].split(":")
    return getattr(import_module(module_name), func_name)


def solve(problem, method="saturate", **options):
    """Select ``problem.k`` candidates with the named method.

    Parameters
    ----------
    problem : SelectionProblem
        The table to select from.
    method : str, default "saturate"
        One of :func:`methods`: ``"saturate"``, ``"saturate+polish"``, ``"greedy"``,
        ``"random"``, ``"uniform"`` (heuristics), ``"bnb"``, ``"milp"``, ``"cover"``
        (Q1 only), ``"cvxpy"``, ``"pyomo"``, ``"brute"`` (exact).
    polish : bool, default False
        Finish the method's answer with a best-improvement swap local search
        (heuristics only; it never lowers the margin).
    **options
        Keyword options of the method (see its docstring), for example
        ``time_limit``, ``rel_gap`` or ``rng``. An unknown option is a ValueError.

    Returns
    -------
    SelectionResult
    """
    if not isinstance(problem, SelectionProblem):
        raise TypeError(f"`problem` must be a SelectionProblem, got {type(problem).__name__}")
    func = _resolve(method)
    polish = options.pop("polish", False)
    if not isinstance(polish, (bool, np.bool_)):
        raise TypeError(f"`polish` must be True or False, got {polish!r}")
    params = inspect.signature(func).parameters
    accepted = [n for n, p in params.items() if p.kind is inspect.Parameter.KEYWORD_ONLY]
    unknown = sorted(set(options) - set(accepted))
    if unknown:
        raise ValueError(
            f"unknown option(s) {', '.join(f'`{u}`' for u in unknown)} for method {method!r}; "
            f"valid options: {', '.join(accepted) or 'none'}"
        )
    result = func(problem, **options)
    if polish:
        if result.status is not Status.HEURISTIC:
            raise ValueError(f"`polish` applies to heuristic methods only; {method!r} is exact")
        from .polish import polish_result

        result = polish_result(problem, result)
    return result


def make_result(
    problem,
    selected,
    *,
    method,
    status,
    start_time,
    bound=None,
    message="",
    nodes=0,
    history=(),
):
    """Build a :class:`SelectionResult`, re-evaluating the margin from the table.

    The margin is never taken from a solver's floating objective: it is recomputed as
    ``problem.margin(selected)``. A bound below the re-evaluated margin by more than
    ``TOL.bound`` is a solver bug and raises RuntimeError; within that slack it is
    lifted to the margin.
    """
    sel = problem.check_selection(selected)
    margin = problem.margin(sel)
    if bound is not None:
        bound = float(bound)
        if bound < margin - TOL.bound * max(1.0, abs(margin)):
            raise RuntimeError(
                f"{method}: reported bound {bound!r} is below the re-evaluated margin {margin!r}"
            )
        bound = max(bound, margin)
    sel.flags.writeable = False
    return SelectionResult(
        selected=sel,
        quality=max(margin, 0.0),
        margin=margin,
        bound=bound,
        gap=relative_gap(margin, bound),
        status=status,
        message=message,
        method=method,
        nodes=int(nodes),
        wall_time=time.perf_counter() - start_time,
        history=tuple(tuple(float(v) for v in h) for h in history),
    )
