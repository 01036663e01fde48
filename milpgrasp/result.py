"""The outcome of a contact selection: :class:`Status` and :class:`SelectionResult`."""

from __future__ import annotations

import contextlib
import contextvars
import enum
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .tolerances import TOL

__all__ = ["Status", "SelectionResult", "relative_gap", "gap_closed", "make_result", "table_results", "OBJECTIVES"]

#: What ``bound``, ``gap`` and ``status`` of a result refer to (see :class:`SelectionResult`).
OBJECTIVES = ("true", "grid", "table")


class Status(enum.Enum):
    """How a solve ended.

    OPTIMAL
        The incumbent is proven optimal within the requested gap (``bound`` is a proof).
    HEURISTIC
        A heuristic answer with no optimality proof (``bound`` may be None).
    TIME_LIMIT
        The time limit stopped the search; ``selected`` is the best set found and
        ``bound`` a proven upper bound.
    NODE_LIMIT
        Likewise for the node limit.
    INTERRUPTED
        The search was interrupted (Ctrl-C) and returned its incumbent and bound.
    """

    OPTIMAL = "optimal"
    HEURISTIC = "heuristic"
    TIME_LIMIT = "time_limit"
    NODE_LIMIT = "node_limit"
    INTERRUPTED = "interrupted"

    def __str__(self) -> str:
        return self.value


def relative_gap(incumbent: float, bound: float | None) -> float:
    """Relative optimality gap ``(bound - incumbent) / max(|bound|, |incumbent|)``.

    The convention every exact method uses for its ``rel_gap`` stopping test: 0 when the
    two agree, ``inf`` when there is no bound, and 0 when both are (numerically) zero.
    """
    if bound is None:
        return float("inf")
    scale = max(abs(bound), abs(incumbent))
    diff = max(bound - incumbent, 0.0)
    if scale < 1e-12:
        return 0.0
    return diff / scale


def gap_closed(incumbent: float, bound: float | None, rel_gap: float, abs_gap: float) -> bool:
    """True when ``bound`` proves ``incumbent`` optimal within ``rel_gap`` or ``abs_gap``.

    The one convergence test of every exact method: ``bound - incumbent <= abs_gap``, or
    ``relative_gap(incumbent, bound) <= rel_gap``, or the two agree to within ``1e-10``
    relative (so that a zero requested gap is met by a bound equal up to rounding).
    """
    if bound is None:
        return False
    diff = bound - incumbent
    return bool(diff <= abs_gap or relative_gap(incumbent, bound) <= rel_gap or diff <= 1e-10 * max(1.0, abs(bound)))


@dataclass(frozen=True)
class SelectionResult:
    """The answer of :func:`milpgrasp.solve`.

    Attributes
    ----------
    selected : (k,) int ndarray
        Sorted indices of the chosen candidates, exactly ``k`` distinct ones.
    quality : float
        The residual radius of the chosen set, ``max(margin, 0)``: its TRUE quality (the
        minimum over the whole sphere of directions) when the problem has geometry, the
        certified lower end when only a bracket is known (see `margin_upper`). 0 means the
        set cannot resist every disturbance near the centre (not force closure when the
        centre is the origin).
    margin : float
        The raw max-min value over the whole sphere (certified lower end), negative when
        the chosen set does not reach the disturbance centre. For a problem without
        geometry (:meth:`SelectionProblem.from_table`) the table is the whole problem and
        this is ``min_j f_j(selected)``.
    bound : float or None
        A proven upper bound on the optimal value of `objective`, or None for a heuristic.
        Any finite direction set over-estimates every set's true margin, so a bound on
        the grid optimum is also a bound on the true optimum.
    gap : float
        ``relative_gap(value, bound)`` with ``value`` the margin of `objective` (`margin`
        for "true" and "table", `grid_margin` for "grid"); ``inf`` without a bound
        (``None`` in the repr, ``null`` in :meth:`to_dict`).
    status : Status
        How the solve ended; OPTIMAL only when the gap is proven.
    message : str
        Human-readable detail, including the backend's raw status where there is one.
    method : str
        The registry name of the method.
    nodes : int
        Search nodes explored (0 for methods without a search tree).
    wall_time : float
        Seconds spent in the solve.
    history : tuple of (float, float, float)
        Anytime record of ``(elapsed seconds, incumbent margin, bound)`` in the terms of
        `objective`; the bound is ``inf`` while none is known.
    margin_upper : float
        Upper end of the certified bracket ``[margin, margin_upper]`` on the true margin
        (equal to `margin` when it is exact).
    grid_margin : float
        The margin on the problem's own table (the sampled directions: the "grid value"),
        never below the true margin.
    objective : {"true", "grid", "table"}
        What `bound`, `gap` and `status` are about: the true metric (directions added on
        demand), the problem's direction grid (``directions="grid"``, the paper's setting),
        or a bare table.
    """

    selected: np.ndarray
    quality: float
    margin: float
    bound: float | None
    gap: float
    status: Status
    message: str
    method: str
    nodes: int = 0
    wall_time: float = 0.0
    history: tuple[tuple[float, float, float], ...] = field(default_factory=tuple)
    margin_upper: float = float("nan")
    grid_margin: float = float("nan")
    objective: str = "table"

    def __post_init__(self) -> None:
        # results built directly (not by make_result) are about a bare table: NaN means "as the margin"
        if self.margin_upper != self.margin_upper:
            object.__setattr__(self, "margin_upper", float(self.margin))
        if self.grid_margin != self.grid_margin:
            object.__setattr__(self, "grid_margin", float(self.margin_upper))

    @property
    def optimal(self) -> bool:
        """True when the result is proven optimal within the requested gap."""
        return self.status is Status.OPTIMAL

    @property
    def quality_bracket(self) -> tuple[float, float]:
        """``(lower, upper)``: the certified bracket on the true quality (``lower`` is `quality`)."""
        return max(self.margin, 0.0), max(self.margin_upper, 0.0)

    @property
    def quality_upper(self) -> float:
        """``max(margin_upper, 0)``: the upper end of the quality bracket (`quality` is the lower)."""
        return max(self.margin_upper, 0.0)

    @property
    def exact(self) -> bool:
        """True when `quality` is the exact true quality (not only a bracket)."""
        return self.margin_upper - self.margin <= 1e-9 * max(1.0, abs(self.margin_upper))

    @property
    def force_closure(self) -> bool | None:
        """Whether the set resists every small disturbance about the centre.

        True when the certified true margin is positive, False when even its upper end is
        not, None when the bracket straddles 0. With no disturbances or gravity the centre
        is the origin and this is force closure.
        """
        slack = 1e-9 * max(1.0, abs(self.margin_upper))  # a boundary value computed as +-1e-17
        if self.margin > slack:
            return True
        if self.margin_upper <= slack:
            return False
        return None

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dictionary of the result (strict JSON: no NaN or infinity).

        A missing bound, and so an infinite gap, is written as ``null``;
        :meth:`from_dict` reads it back as ``bound=None``, ``gap=inf``.
        """
        return {
            "selected": [int(i) for i in self.selected],
            "quality": float(self.quality),
            "margin": float(self.margin),
            "bound": None if self.bound is None else float(self.bound),
            "gap": _finite_or_none(self.gap),
            "status": self.status.value,
            "message": self.message,
            "method": self.method,
            "nodes": int(self.nodes),
            "wall_time": float(self.wall_time),
            "history": [[float(t), float(a), _finite_or_none(b)] for t, a, b in self.history],
            "margin_upper": float(self.margin_upper),
            "grid_margin": float(self.grid_margin),
            "objective": self.objective,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SelectionResult:
        """The result written by :meth:`to_dict` (or found under ``"result"`` in the CLI's JSON).

        Parameters
        ----------
        data : dict
            As produced by :meth:`to_dict`; unknown keys are ignored.

        Returns
        -------
        SelectionResult

        Examples
        --------
        >>> import json, numpy as np
        >>> import milpgrasp as mg
        >>> p = mg.SelectionProblem.from_table(np.eye(3), 2)
        >>> r = mg.solve(p, "brute")
        >>> mg.SelectionResult.from_dict(json.loads(json.dumps(r.to_dict()))) == r
        True
        """
        if not isinstance(data, dict):
            raise TypeError(f"`data` must be a dict as written by SelectionResult.to_dict, got {type(data).__name__}")
        missing = [key for key in ("selected", "quality", "margin", "bound", "status", "method") if key not in data]
        if missing:
            raise ValueError(f"`data` lacks the key(s) {', '.join(repr(m) for m in missing)} of a SelectionResult")
        try:
            status = Status(data["status"])
        except ValueError:
            valid = ", ".join(repr(s.value) for s in Status)
            raise ValueError(f"`data['status']` must be one of {valid}, got {data['status']!r}") from None
        selected = np.array(data["selected"], dtype=np.int64)
        selected.flags.writeable = False
        bound = None if data["bound"] is None else float(data["bound"])
        gap = data.get("gap")
        return cls(
            selected=selected,
            quality=float(data["quality"]),
            margin=float(data["margin"]),
            bound=bound,
            gap=float("inf") if gap is None else float(gap),
            status=status,
            message=str(data.get("message", "")),
            method=str(data["method"]),
            nodes=int(data.get("nodes", 0)),
            wall_time=float(data.get("wall_time", 0.0)),
            history=tuple(
                (float(t), float(a), float("inf") if b is None else float(b)) for t, a, b in data.get("history", ())
            ),
            margin_upper=float("nan") if data.get("margin_upper") is None else float(data["margin_upper"]),
            grid_margin=float("nan") if data.get("grid_margin") is None else float(data["grid_margin"]),
            objective=_check_objective(data.get("objective", "table")),
        )

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, SelectionResult):
            return NotImplemented
        return self.to_dict() == other.to_dict()

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        bound = "None" if self.bound is None else f"{self.bound:.6g}"
        gap = "None" if not np.isfinite(self.gap) else f"{self.gap:.3g}"
        quality = f"{self.quality:.6g}" if self.exact else f"[{self.quality:.6g}, {max(self.margin_upper, 0.0):.6g}]"
        grid = "" if self.objective == "table" else f", grid_margin={self.grid_margin:.6g}"
        return (
            f"SelectionResult(method={self.method!r}, status={self.status.value}, "
            f"selected={self.selected.tolist()}, quality={quality}, margin={self.margin:.6g}{grid}, "
            f"bound={bound}, gap={gap}, objective={self.objective!r}, nodes={self.nodes}, "
            f"wall_time={self.wall_time:.3g}s)"
        )


def _finite_or_none(value: float) -> float | None:
    return float(value) if np.isfinite(value) else None


def _check_objective(objective: str) -> str:
    if objective not in OBJECTIVES:
        raise ValueError(f"`objective` must be one of {', '.join(map(repr, OBJECTIVES))}, got {objective!r}")
    return objective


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
