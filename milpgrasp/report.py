"""The report of a selection: :func:`make_result` and the true quality it evaluates.

Every method returns its selection through :func:`make_result`, which re-evaluates the
grid margin from the table and, when the problem has geometry, asks the oracle
(:func:`milpgrasp.oracle.true_quality`) for the true margin: never a solver's own floating
objective. :func:`table_results` turns the oracle call off for internal sub-solves, and
:func:`exact_quality` is the exact value of a selection of polytope wrench sets.

The result's data (:class:`~milpgrasp.result.Status`, :class:`~milpgrasp.result.SelectionResult`,
the gap helpers) sit in :mod:`milpgrasp.result`, below the problem and the oracle; this
module stands above the oracle.
"""

from __future__ import annotations

import contextlib
import contextvars
import time
import warnings
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np

from .problem import SelectionProblem
from .result import SelectionResult, Status, _check_objective, relative_gap
from .tolerances import TOL

__all__ = ["make_result", "table_results", "evaluate_truth", "exact_quality"]


#: Seconds of oracle effort for the true quality reported with a result (cones: a bracket).
_REPORT_ORACLE_BUDGET = 3.0
#: ... and for a second try when that bracket cannot tell whether the set holds the object at all
#: (lower end <= 0 < upper end): a slow or loaded machine may need it to certify force closure.
_REPORT_ORACLE_RETRY = 15.0
#: The effort for the report of an interrupted solve (no retry): Ctrl-C returns promptly, with a
#: bracket where the exact value would take longer.
_INTERRUPTED_ORACLE_BUDGET = 0.3

# results made while this is False skip the true-quality evaluation (internal sub-solves)
_EVALUATE_TRUTH = contextvars.ContextVar("milpgrasp_evaluate_truth", default=True)


@contextlib.contextmanager
def table_results() -> Iterator[None]:
    """Within this block :func:`make_result` reports table values only (no oracle call).

    For solvers that run other methods as sub-steps (a heuristic inside a search, the
    rounds of the true-metric loop): their intermediate results are never shown to a
    user, and evaluating the true quality of each would cost more than the sub-step.
    """
    token = _EVALUATE_TRUTH.set(False)
    try:
        yield
    finally:
        _EVALUATE_TRUTH.reset(token)


def evaluate_truth(problem: Any, selected: Sequence[int] | np.ndarray, *, interrupted: bool = False) -> Any:
    """The oracle's bracket on the true margin of `selected`, or None without geometry.

    Never raises for a valid selection: an oracle failure gives the certified interval of
    the grid (or ``[-inf, grid]``) with the reason, so a solve's selection is always
    reported. For the report of an `interrupted` solve the oracle gets 0.3 s, no retry.
    """
    if not problem.has_geometry:
        return None
    from .oracle import true_quality

    try:
        # an effort limit is said in the result's message (make_result), not by a warning
        if interrupted:
            return true_quality(problem, selected, time_limit=_INTERRUPTED_ORACLE_BUDGET, warn=False)
        # a report waits 3 s for the bracket, 18 s at most
        truth = true_quality(problem, selected, time_limit=_REPORT_ORACLE_BUDGET, warn=False)
        if not truth.exact and truth.lower <= 0.0 < truth.upper:
            truth = true_quality(problem, selected, time_limit=_REPORT_ORACLE_RETRY, warn=False)
        return truth
    except (ValueError, RuntimeError, MemoryError, ArithmeticError) as exc:
        return _FallbackTruth(problem, selected, exc)


class _FallbackTruth:
    """A bracket from the grid alone, when the oracle could not run."""

    exact = False

    def __init__(self, problem: Any, selected: Sequence[int] | np.ndarray, exc: Exception) -> None:
        grid = problem.margin(selected)
        try:
            low, _ = problem.certified_interval(selected)
            lower = low if low > 0 else -np.inf
        except ValueError:
            lower = -np.inf
        self.lower, self.upper = float(lower), float(grid)
        self.message = f"true quality not evaluated ({exc}); bracket from the grid's covering angle"


def make_result(
    problem: Any,
    selected: Sequence[int] | np.ndarray,
    *,
    method: str,
    status: Status,
    start_time: float,
    bound: float | None = None,
    message: str = "",
    nodes: int = 0,
    history: Sequence[Sequence[float]] = (),
    truth: Any = None,
    objective: str | None = None,
) -> SelectionResult:
    """Build a :class:`SelectionResult`, re-evaluating the margins of `selected`.

    The margins are never taken from a solver's floating objective: the grid margin is
    ``problem.margin(selected)`` and the true margin comes from the oracle
    (:func:`milpgrasp.true_quality`) when the problem has geometry (or from `truth`, a
    :class:`~milpgrasp.oracle.TrueQuality` the caller already has). A bound below the
    re-evaluated margin of its `objective` by more than ``TOL.bound`` is a solver bug and
    raises RuntimeError; within that slack it is lifted to that margin.

    Parameters
    ----------
    objective : {"true", "grid", "table"}, optional
        What `bound` is about; default "grid" for a problem with geometry, "table" without.
    """
    sel = problem.check_selection(selected)
    grid = problem.margin(sel)
    if objective is None:
        objective = "grid" if problem.has_geometry else "table"
    _check_objective(objective)
    if truth is None and problem.has_geometry and _EVALUATE_TRUTH.get():
        truth = evaluate_truth(problem, sel, interrupted=Status(status) is Status.INTERRUPTED)
    if truth is None:
        lower = upper = grid
    else:
        # the grid is an upper bound too; an inexact bracket may not have found a worse direction
        upper = min(float(truth.upper), grid)
        lower = min(float(truth.lower), upper)
        if isinstance(truth, _FallbackTruth) or getattr(truth, "limited", False):
            # the oracle failed or stopped at its effort limit: say why the bracket is wide
            note = truth.message if isinstance(truth, _FallbackTruth) else f"true quality: {truth.message}"
            message = f"{message}; {note}" if message else note
    value = grid if objective == "grid" else lower
    if bound is not None:
        bound = float(bound)
        if bound < value - TOL.bound * max(1.0, abs(value)):
            raise RuntimeError(f"{method}: reported bound {bound!r} is below the re-evaluated margin {value!r}")
        bound = max(bound, value)
    sel.flags.writeable = False
    return SelectionResult(
        selected=sel,
        quality=max(lower, 0.0),
        margin=lower,
        bound=bound,
        gap=relative_gap(value, bound),
        status=status,
        message=message,
        method=method,
        nodes=int(nodes),
        wall_time=time.perf_counter() - start_time,
        history=tuple((float(t), float(v), float(b)) for t, v, b in history),
        margin_upper=upper,
        grid_margin=grid,
        objective=objective,
    )


def exact_quality(problem: SelectionProblem, selected: Sequence[int] | np.ndarray) -> float:
    """The exact residual radius of `selected` (no direction sampling).

    Available where the wrench sets are polytopes: frictionless contacts and
    :class:`~milpgrasp.PyramidFriction`, Q1 (the hull of the origin and every edge wrench)
    and Q∞ (the Minkowski sum of the pyramids). Computed by
    :func:`milpgrasp.oracle.true_quality` about the same disturbance centre; the sampled
    :meth:`SelectionProblem.quality <milpgrasp.SelectionProblem.quality>` is never below it.
    (Formerly the method ``SelectionProblem.exact_quality``: the problem is data below the
    oracle, so what asks the oracle stands here.)

    Parameters
    ----------
    problem : SelectionProblem
        From :meth:`SelectionProblem.from_contacts <milpgrasp.SelectionProblem.from_contacts>`.
    selected : sequence of int
        Candidate indices (any number >= 1; not only ``k``).

    Returns
    -------
    float
        The exact value; if the oracle's effort limit is reached (nearly symmetric sets of
        many pyramids), the certified lower end of its bracket, with a RuntimeWarning.
    """
    from .friction import Frictionless, PyramidFriction
    from .oracle import true_quality

    if not isinstance(problem, SelectionProblem):
        raise TypeError(f"`problem` must be a SelectionProblem, got {type(problem).__name__}")
    geo = problem._need_geometry("`exact_quality`")
    sel = problem.check_selection(selected, exact_k=False, allow_conflicts=True)
    if sel.size == 0:
        raise ValueError("`selected` must hold at least one index")
    if not isinstance(geo.friction, (Frictionless, PyramidFriction)):
        raise ValueError(
            f"`exact_quality` is available for frictionless contacts and pyramid friction (Q1 and Q∞); "
            f"got {type(geo.friction).__name__} with metric {problem.metric!r} "
            "(use milpgrasp.oracle.true_quality or certified_interval for a bracket)"
        )
    result = true_quality(problem, sel, warn=False)
    if not result.exact:
        warnings.warn(f"exact_quality: {result.message}; the true quality lies in "
                      f"[{result.quality:.6g}, {result.quality_upper:.6g}]", RuntimeWarning, stacklevel=2)
    return result.quality
