"""The solver registry and :func:`solve`.

Every method is a function ``method(problem, **options) -> SelectionResult`` with its
options keyword-only. The registry maps each method's name to ``"module:function"`` so
that listing the methods, or refusing an unknown one, imports nothing heavy.
"""

import inspect
from dataclasses import dataclass
from functools import lru_cache
from importlib import import_module

import numpy as np

from ..problem import SelectionProblem
from ..result import SelectionResult, Status, make_result  # noqa: F401  (make_result re-exported)

__all__ = ["solve", "methods", "method_info", "method_options", "MethodInfo", "make_result", "EXACT_METHODS", "HEURISTIC_METHODS"]

@dataclass(frozen=True)
class MethodInfo:
    """What the registry knows of one method, without importing it.

    Attributes
    ----------
    name : str
        The registry name, as passed to :func:`solve`.
    target : str
        ``"module:function"`` of the implementation.
    exact : bool
        True for methods that return a proven bound (status OPTIMAL when it is closed).
    metrics : tuple of str
        The metrics the method accepts.
    """

    name: str
    target: str
    exact: bool
    metrics: tuple = ("qinf", "q1")


_REGISTRY = {
    info.name: info
    for info in (
        # heuristics (Algorithm 2 and the paper's baselines)
        MethodInfo("saturate", "milpgrasp.solvers.saturate:saturate", exact=False),
        MethodInfo("saturate+polish", "milpgrasp.solvers.saturate:saturate_polish", exact=False),
        MethodInfo("greedy", "milpgrasp.solvers.heuristics:greedy", exact=False),
        MethodInfo("random", "milpgrasp.solvers.heuristics:random_selection", exact=False),
        MethodInfo("uniform", "milpgrasp.solvers.heuristics:uniform_selection", exact=False),
        # exact methods
        MethodInfo("bnb", "milpgrasp.solvers.bnb:branch_and_bound", exact=True),
        MethodInfo("dsearch", "milpgrasp.solvers.dsearch:direction_search", exact=True),
        MethodInfo("milp", "milpgrasp.solvers.milp:milp", exact=True),
        MethodInfo("cover", "milpgrasp.solvers.milp:cover", exact=True, metrics=("q1",)),
        MethodInfo("cvxpy", "milpgrasp.modeling.cvxpy_model:solve_cvxpy", exact=True),
        MethodInfo("pyomo", "milpgrasp.modeling.pyomo_model:solve_pyomo", exact=True),
        MethodInfo("brute", "milpgrasp.solvers.brute:brute_force", exact=True),
    )
}

EXACT_METHODS = tuple(name for name, info in _REGISTRY.items() if info.exact)
HEURISTIC_METHODS = tuple(name for name, info in _REGISTRY.items() if not info.exact)


def methods():
    """The names of the registered methods, exact ones last."""
    return list(_REGISTRY)


def method_info(method):
    """The :class:`MethodInfo` of a registered method (ValueError naming the valid ones)."""
    if not isinstance(method, str) or method.lower() not in _REGISTRY:
        valid = ", ".join(repr(m) for m in _REGISTRY)
        raise ValueError(f"`method` must be one of {valid}; got {method!r}")
    return _REGISTRY[method.lower()]


@lru_cache(maxsize=None)
def method_options(method):
    """The keyword options `method` accepts, as a sorted tuple of names.

    Read once from the implementation's signature (the one place each option is named),
    plus ``polish`` for heuristics (:func:`solve` applies it to any of them). The CLI verbs
    and the sweeps use this to decide which of their flags to pass.

    Examples
    --------
    >>> "time_limit" in method_options("bnb")
    True
    >>> "time_limit" in method_options("saturate")
    False
    """
    info = method_info(method)
    params = inspect.signature(_resolve(info.name)).parameters
    names = {n for n, p in params.items() if p.kind is inspect.Parameter.KEYWORD_ONLY}
    if not info.exact:
        names.add("polish")
    return tuple(sorted(names))


def _resolve(method):
    module_name, func_name = method_info(method).target.split(":")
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
    if polish and method_info(method).exact:
        raise ValueError(f"`polish` applies to heuristic methods only; {method!r} is exact")
    accepted = [n for n in method_options(method) if n != "polish"]
    unknown = sorted(set(options) - set(accepted))
    if unknown:
        raise ValueError(
            f"unknown option(s) {', '.join(f'`{u}`' for u in unknown)} for method {method!r}; "
            f"valid options: {', '.join(accepted) or 'none'}"
        )
    result = func(problem, **options)
    if polish:
        from .polish import polish_result

        result = polish_result(problem, result)
    return result
