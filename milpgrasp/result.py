"""The outcome of a contact selection: :class:`Status` and :class:`SelectionResult`.

Data only: how a method's result is made, its margins re-evaluated and its true quality
asked of the oracle, is :mod:`milpgrasp.report` (:func:`~milpgrasp.report.make_result`).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["Status", "SelectionResult", "relative_gap", "gap_closed", "OBJECTIVES"]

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
    MEMORY_LIMIT
        The search ran out of memory (a ``MemoryError`` in ``bnb`` or ``dsearch``,
        HiGHS's ``kMemoryLimit``, or a search process killed by the system) and returned
        its incumbent; ``bound`` is the best bound proven before that (never a value the
        backend reported after failing), or None when there is none.
    """

    OPTIMAL = "optimal"
    HEURISTIC = "heuristic"
    TIME_LIMIT = "time_limit"
    NODE_LIMIT = "node_limit"
    INTERRUPTED = "interrupted"
    MEMORY_LIMIT = "memory_limit"

    def __str__(self) -> str:
        return self.value


def relative_gap(incumbent: float, bound: float | None) -> float:
    """Relative optimality gap ``(bound - incumbent) / max(|bound|, |incumbent|)``.

    The convention every exact method uses for its ``rel_gap`` stopping test: 0 when the
    bound does not exceed the incumbent, ``inf`` when there is no bound (or either value
    is not finite). Relative at every scale: there is no absolute floor (a table of
    entries about ``1e-12`` has gaps as large as the same table times ``1e12``).
    """
    if bound is None:
        return float("inf")
    bound, incumbent = float(bound), float(incumbent)
    if not (np.isfinite(bound) and np.isfinite(incumbent)):
        return float("inf")
    diff = bound - incumbent
    if diff <= 0.0:
        return 0.0
    return diff / max(abs(bound), abs(incumbent))


def gap_closed(incumbent: float, bound: float | None, rel_gap: float, abs_gap: float, *, scale: float = 1.0) -> bool:
    """True when ``bound`` proves ``incumbent`` optimal within ``rel_gap`` or ``abs_gap``.

    The one convergence test of every exact method: ``bound - incumbent <= abs_gap``, or
    ``relative_gap(incumbent, bound) <= rel_gap``, or the two agree to within round-off,
    ``1e-10 * max(scale, |bound|, |incumbent|)`` (so that a zero requested gap is met by
    a bound equal up to rounding). `scale` is the size of the table's entries, whose
    sums the margins are: the exact methods solve tables normalised by a power of two
    (:mod:`milpgrasp.solvers._scale`) so that it is 1 there, and the test is relative
    to the table at every scale.
    """
    if bound is None:
        return False
    diff = bound - incumbent
    floor = 1e-10 * max(float(scale), abs(bound), abs(incumbent))
    return bool(diff <= abs_gap or relative_gap(incumbent, bound) <= rel_gap or diff <= floor)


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
        """The result written by :meth:`to_dict`, or the JSON that ``milpgrasp select --json`` writes.

        Parameters
        ----------
        data : dict
            As produced by :meth:`to_dict`; unknown keys are ignored. The command line's
            document (``milpgrasp select ... --json out.json``) is accepted as it is: its
            result is the dictionary under ``"result"``, and the rest of the document (the
            object, the settings, the contacts' points and normals, the versions) is
            ignored.

        Returns
        -------
        SelectionResult

        Raises
        ------
        ValueError
            Naming the key, for a missing key, an unknown status or objective, a NaN number,
            or a `selected` that is not a 1-D list of distinct non-negative integers.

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
        if isinstance(data.get("result"), dict):  # the command line's document: its result part
            data = data["result"]
        missing = [key for key in ("selected", "quality", "margin", "bound", "status", "method") if key not in data]
        if missing:
            raise ValueError(f"`data` lacks the key(s) {', '.join(repr(m) for m in missing)} of a SelectionResult")
        try:
            status = Status(data["status"])
        except ValueError:
            valid = ", ".join(repr(s.value) for s in Status)
            raise ValueError(f"`data['status']` must be one of {valid}, got {data['status']!r}") from None
        selected = _selected_from(data["selected"])
        bound = _number_from(data, "bound", none=True)
        gap = _number_from(data, "gap", none=True, default=None)
        history = data.get("history", ())
        if not isinstance(history, (list, tuple)) or any(
                not isinstance(h, (list, tuple)) or len(h) != 3 for h in history):
            raise ValueError("`data['history']` must be a list of [seconds, incumbent, bound] triples")
        return cls(
            selected=selected,
            quality=_number_from(data, "quality"),
            margin=_number_from(data, "margin"),
            bound=bound,
            gap=float("inf") if gap is None else gap,
            status=status,
            message=str(data.get("message", "")),
            method=str(data["method"]),
            nodes=_count_from(data, "nodes"),
            wall_time=0.0 if data.get("wall_time") is None else _seconds_from(data, "wall_time"),
            history=tuple(_history_entry(entry) for entry in history),
            margin_upper=float("nan") if data.get("margin_upper") is None else _number_from(data, "margin_upper"),
            grid_margin=float("nan") if data.get("grid_margin") is None else _number_from(data, "grid_margin"),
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


def _number_from(data: dict[str, Any], key: str, *, none: bool = False, default: Any = ...) -> Any:
    """``float(data[key])`` for :meth:`SelectionResult.from_dict`: a ValueError naming the key
    for a value that is not a number or is NaN (None allowed when `none`)."""
    value = data.get(key) if default is not ... else data[key]
    if value is None and none:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"`data[{key!r}]` must be a number, got {value!r}")
    value = float(value)
    if value != value:
        raise ValueError(f"`data[{key!r}]` must be a number, got NaN")
    return value


def _count_from(data: dict[str, Any], key: str) -> int:
    """``data[key]`` (default 0) as a non-negative int, else a ValueError naming the key."""
    value = data.get(key, 0)
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not float(value).is_integer() or value < 0:
        raise ValueError(f"`data[{key!r}]` must be a non-negative integer, got {value!r}")
    return int(value)


def _seconds_from(data: dict[str, Any], key: str) -> float:
    value = _number_from(data, key)
    if not 0.0 <= value < float("inf"):
        raise ValueError(f"`data[{key!r}]` must be a finite number of seconds >= 0, got {value!r}")
    return value


def _history_entry(entry: Any) -> tuple[float, float, float]:
    """One ``[seconds, incumbent, bound]`` of `data['history']` (the bound None for none yet): numbers, not NaN."""
    seconds, incumbent, bound = (_number_from({"history": v}, "history", none=i == 2) for i, v in enumerate(entry))
    return seconds, incumbent, float("inf") if bound is None else bound


def _selected_from(value: Any) -> np.ndarray:
    """`data['selected']` for :meth:`SelectionResult.from_dict`: a read-only 1-D int64 array."""
    arr = np.asarray(value)
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"`data['selected']` must be a non-empty 1-D list of candidate indices, got shape {arr.shape}")
    if arr.dtype.kind not in "iu" or arr.dtype == np.bool_:
        raise ValueError(f"`data['selected']` must hold integers, got {arr.dtype} values")
    if np.any(arr < 0) or np.unique(arr).size != arr.size:
        raise ValueError(f"`data['selected']` must hold distinct non-negative indices, got {arr.tolist()}")
    selected = np.sort(arr.astype(np.int64))
    selected.flags.writeable = False
    return selected


def _finite_or_none(value: float) -> float | None:
    return float(value) if np.isfinite(value) else None


def _check_objective(objective: str) -> str:
    if objective not in OBJECTIVES:
        raise ValueError(f"`objective` must be one of {', '.join(map(repr, OBJECTIVES))}, got {objective!r}")
    return objective
