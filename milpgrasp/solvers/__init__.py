"""The solver registry and :func:`solve`.

Every method is a function ``method(problem, **options) -> SelectionResult`` with its
options keyword-only. The registry maps each method's name to ``"module:function"`` so
that listing the methods, or refusing an unknown one, imports nothing heavy.
"""

from __future__ import annotations

import inspect
import time
import warnings
from typing import Any
from dataclasses import dataclass
from functools import lru_cache
from importlib import import_module

import numpy as np

from .._interrupt import Deferred
from ..problem import SelectionProblem
from ..report import make_result, table_results  # noqa: F401  (make_result re-exported)
from ..result import SelectionResult, Status

__all__ = [
    "solve", "methods", "method_info", "method_options", "MethodInfo", "make_result",
    "DEFAULT_METHOD", "EXACT_METHODS", "HEURISTIC_METHODS", "QualityWarning", "check_extra",
]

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
    conflicts : bool
        True when the method honours a problem's conflicts itself; :func:`solve` runs the
        others through :func:`milpgrasp.solvers.conflicts.solve_with_conflicts`.
    extra : str or None
        The optional dependency (``pip install "milpgrasp[EXTRA]"``) the method needs, an
        importable module of the same name; None for the core methods.
    """

    name: str
    target: str
    exact: bool
    metrics: tuple[str, ...] = ("qinf", "q1")
    conflicts: bool = True
    extra: str | None = None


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
        MethodInfo("bnb", "milpgrasp.solvers.bnb:branch_and_bound", exact=True, conflicts=False),
        MethodInfo("dsearch", "milpgrasp.solvers.dsearch:direction_search", exact=True, conflicts=False),
        MethodInfo("milp", "milpgrasp.solvers.milp:milp", exact=True),
        MethodInfo("cover", "milpgrasp.solvers.cover:cover", exact=True, metrics=("q1",)),
        MethodInfo("cvxpy", "milpgrasp.modeling.cvxpy_model:solve_cvxpy", exact=True, extra="cvxpy"),
        MethodInfo("pyomo", "milpgrasp.modeling.pyomo_model:solve_pyomo", exact=True, extra="pyomo"),
        MethodInfo("brute", "milpgrasp.solvers.brute:brute_force", exact=True),
    )
}

EXACT_METHODS = tuple(name for name, info in _REGISTRY.items() if info.exact)
HEURISTIC_METHODS = tuple(name for name, info in _REGISTRY.items() if not info.exact)


def methods() -> list[str]:
    """The names of the registered methods, exact ones last."""
    return list(_REGISTRY)


def method_info(method: str) -> MethodInfo:
    """The :class:`MethodInfo` of a registered method (ValueError naming the valid ones)."""
    if not isinstance(method, str) or method.lower() not in _REGISTRY:
        valid = ", ".join(repr(m) for m in _REGISTRY)
        raise ValueError(f"`method` must be one of {valid}; got {method!r}")
    return _REGISTRY[method.lower()]


@lru_cache(maxsize=None)
def method_options(method: str) -> tuple[str, ...]:
    """The keyword options `method` accepts, as a sorted tuple of names.

    Read once from the implementation's signature (the one place each option is named),
    plus what :func:`solve` itself applies: ``directions`` for every method and ``polish``
    for heuristics. The CLI verbs and the sweeps use this to decide which of their flags
    to pass.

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
    names.add("directions")
    if not info.exact:
        names.add("polish")
    return tuple(sorted(names))


def _resolve(method: str) -> Any:
    module_name, func_name = method_info(method).target.split(":")
    with Deferred():  # a Ctrl-C inside an import would leave the module half made
        return getattr(import_module(module_name), func_name)


#: The method :func:`solve` and ``milpgrasp select`` use when none is named.
DEFAULT_METHOD = "saturate+polish"


def solve(
    problem: SelectionProblem,
    method: str = DEFAULT_METHOD,
    *,
    polish: bool = False,
    directions: str | None = None,
    cluster: Any = None,
    **options: Any,
) -> SelectionResult:
    """Select ``problem.k`` candidates with the named method.

    Parameters
    ----------
    problem : SelectionProblem
        The table to select from.
    method : str, default "saturate+polish"
        One of :func:`methods`: ``"saturate"``, ``"saturate+polish"``, ``"greedy"``,
        ``"random"``, ``"uniform"`` (heuristics), ``"bnb"``, ``"milp"``, ``"cover"``
        (Q1 only), ``"cvxpy"``, ``"pyomo"``, ``"brute"`` (exact).
    polish : bool, default False
        Finish the method's answer with a best-improvement swap local search
        (heuristics only; it never lowers the margin).
    directions : {None, "true", "grid"}, default None
        ``"true"``: optimise the true quality (the minimum over the whole sphere), adding
        the worst directions of the sets found as rows until the chosen set's table value
        equals its true value (:mod:`milpgrasp.solvers.lazy`); for exact methods the bound
        is then a proof for the true metric. ``"grid"``: optimise the problem's own table
        (the paper's setting); the result still reports the set's true quality, with
        ``grid_margin`` the table's value. None: "true" for every friction model
        (frictionless, pyramid, Coulomb, soft finger; for cones a set is converged when its
        table value lies inside the oracle's certified bracket, and ``optimal`` needs the
        bound within the gap of the bracket's lower end); a bare table
        (:meth:`SelectionProblem.from_table`) is its own problem.
    cluster : distributed.Client, str or ClusterOptions, optional
        Methods ``"bnb"`` and ``"dsearch"`` only: spread the one exact search over a Dask
        cluster (a client, a scheduler address, or
        :class:`milpgrasp.solvers.cluster.ClusterOptions` for the slice length and the
        task record), one core per task (:mod:`milpgrasp.solvers.cluster`,
        ``docs/cluster.md``). Needs ``pip install "milpgrasp[dask]"``.
    **options
        Keyword options of the method (see its docstring), for example
        ``time_limit``, ``rel_gap`` or ``rng``. An unknown option is a ValueError.

    Returns
    -------
    SelectionResult
        With conflicts (:attr:`SelectionProblem.conflicts`) a conflict-free set: every
        method honours them, natively or (``bnb``, ``dsearch``) by branching on violated
        pairs (:mod:`milpgrasp.solvers.conflicts`). When no conflict-free ``k``-set exists
        (decided exactly by :meth:`SelectionProblem.find_feasible_set`), ValueError
        before solving.
    """
    if not isinstance(problem, SelectionProblem):
        raise TypeError(f"`problem` must be a SelectionProblem, got {type(problem).__name__}")
    try:
        return _solve(problem, method, polish, directions, options, cluster)
    except KeyboardInterrupt:
        # a Ctrl-C that no method caught (before its search began): still a result
        return _interrupted_before_a_set(problem, method_info(method))


def check_extra(method: str) -> None:
    """ImportError naming the optional extra when `method` needs a package that is not installed.

    Examples
    --------
    >>> check_extra("saturate")  # a core method: nothing to install
    """
    info = method_info(method)
    if info.extra is None:
        return
    import sys
    from importlib.util import find_spec

    try:
        missing = sys.modules.get(info.extra, True) is None or find_spec(info.extra) is None
    except (ImportError, ValueError):  # a module blocked or half made
        missing = True
    if missing:
        raise ImportError(
            f"method {info.name!r} needs the optional package {info.extra}: "
            f"pip install \"milpgrasp[{info.extra}]\" (or pip install {info.extra})"
        )


def _solve(problem, method, polish, directions, options, cluster=None, connected=False):
    if cluster is not None and not connected:
        from .cluster import connect

        # one client for the whole solve (the true-metric loop's rounds, the conflict branches)
        with connect(cluster, method_info(method).name) as spec:
            return _solve(problem, method, polish, directions, options, spec, connected=True)
    check_extra(method)
    func = _resolve(method)
    if cluster is not None:
        from .cluster import cluster_wrapper

        func = cluster_wrapper(func, method_info(method).name, cluster)
    if not isinstance(polish, (bool, np.bool_)):
        raise TypeError(f"`polish` must be True or False, got {polish!r}")
    if polish and method_info(method).exact:
        raise ValueError(f"`polish` applies to heuristic methods only; {method!r} is exact")
    accepted = [n for n in method_options(method) if n not in ("polish", "directions")]
    unknown = sorted(set(options) - set(accepted))
    if unknown:
        raise ValueError(
            f"unknown option(s) {', '.join(f'`{u}`' for u in unknown)} for method {method!r}; "
            f"valid options: {', '.join(accepted) or 'none'}"
        )
    from .lazy import choose_directions, solve_true_metric

    mode = choose_directions(problem, directions)
    info = method_info(method)
    if problem.has_conflicts:
        problem.check_feasible()
        if not info.conflicts:
            from .conflicts import conflict_wrapper

            func = conflict_wrapper(func, info.name)
    _warn_no_closure(problem)
    if mode == "true":
        if info.exact:
            _check_limits(options)
        reason = no_closure(problem) if problem.metric in info.metrics and info.name != "brute" else None
        if reason is not None and (not info.exact or set(options) <= set(_LIMITS)):
            return _all_zero(problem, info, func, options, reason)
        continues = polish or info.name == "saturate+polish"
        if polish:
            from .polish import polish_result

            first = lambda p, **o: polish_result(p, func(p, **o))  # noqa: E731
        else:
            first = func
        return solve_true_metric(problem, info.name, first, options, exact=info.exact, polish=continues)
    result = func(problem, **options)
    if polish:
        from .polish import polish_result

        result = polish_result(problem, result)
    return result


def _interrupted_before_a_set(problem: SelectionProblem, info: MethodInfo) -> SelectionResult:
    """The result of a solve stopped by Ctrl-C before its method had a set of its own.

    The ``k`` columns of largest sum stand in; an exact method's bound is the table's
    trivial bound (valid for the true metric too).
    """
    start = time.perf_counter()
    return make_result(
        problem, problem.largest_columns(), method=info.name, status=Status.INTERRUPTED, start_time=start,
        bound=problem.trivial_bound() if info.exact else None,
        message="interrupted before the method had a set: the k columns of largest sum stand in",
    )


#: The options of an exact method that :func:`_all_zero` checks itself (any other: the method runs).
_LIMITS = ("time_limit", "node_limit", "rel_gap", "abs_gap", "threads", "workers", "verbose")


def _check_limits(options):
    """Refuse, naming it, a limit or gap of an exact method that the method would refuse on a bare table (on
    the true metric, before the loop or :func:`_all_zero` reads them: a ``node_limit`` of -1, 1.5 or
    ``"3"`` went through, and one of nan raised Python's own error)."""
    from .._validation import check_int
    from ._highs_common import check_limits

    check_limits(options.get("time_limit"), options.get("rel_gap", 0.0), options.get("abs_gap", 0.0),
                 options.get("threads"), options.get("verbose", False))
    for name in ("node_limit", "workers"):
        if options.get(name) is not None:
            check_int(options[name], name, low=1)


def _all_zero(problem, info, func, options, reason):
    """The result where every set's true margin is 0 (:func:`no_closure`): an exact method's is any
    set (the k columns of largest sum), ``optimal`` with bound 0 (its limits checked by the caller,
    :func:`_check_limits`); a heuristic's is its own set on the grid (the true value of every set being 0)."""
    start = time.perf_counter()
    if info.exact:
        selected, status, bound, what = problem.largest_columns(), Status.OPTIMAL, 0.0, "any set is optimal, the k columns of largest sum stand in"
    else:
        selected, status, bound = func(problem, **options).selected, Status.HEURISTIC, None
        what = "the method's set on the grid is returned"
    return make_result(problem, selected, method=info.name, status=status, start_time=start, bound=bound,
                       objective="true", message=f"every set has true margin 0 ({reason}): {what}; no search was needed")


def no_closure(problem: SelectionProblem) -> str | None:
    """Why every ``k``-set of `problem` has true margin exactly 0, or None.

    With no offset (no gravity, no disturbance centre), each contact's wrench set contains the
    origin, so every set's true margin is at least 0, and exactly 0 when the set's wrenches lie
    in a half-space: one contact; ``k <= dim`` frictionless contacts (force closure needs
    ``dim + 1``); two point contacts with friction in space (Coulomb or pyramid: no force at
    either point has a moment about the line through both). An offset ranks such sets by their
    signed margins, so it gets no such answer.
    """
    if not problem.has_geometry or np.any(problem.offset != 0.0):
        return None
    geometry, k = problem.geometry, problem.k
    name = geometry.friction.name
    if k == 1:
        return "one contact cannot pull"
    if name == "frictionless" and k <= geometry.dim:
        return f"k={k} frictionless contacts in a wrench space of dim {geometry.dim}: force closure needs {geometry.dim + 1}"
    if name in ("coulomb", "pyramid") and k == 2 and geometry.dim == 6:
        return "two point contacts with friction have no moment about the line through them"
    return None


def _warn_no_closure(problem: SelectionProblem) -> None:
    """Warn before solving when no k-set can be force closure (frictionless, k <= dim)."""
    if not problem.has_geometry or problem.geometry.friction.name != "frictionless":
        return
    geometry = problem.geometry
    if problem.k <= geometry.dim:
        warnings.warn(
            f"k={problem.k} frictionless contacts cannot hold an object whose wrench space has dim "
            f"{geometry.dim}: force closure needs at least {geometry.dim + 1}, so every set has true "
            "quality 0; choose a larger `k` or a friction model",
            QualityWarning,
            stacklevel=4,  # the caller of solve(): _warn_no_closure <- _solve <- solve <- caller
        )


class QualityWarning(UserWarning):
    """A selection that cannot be (or is not) force closure, said before or after solving."""
