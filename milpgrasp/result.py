"""The outcome of a contact selection: :class:`Status` and :class:`SelectionResult`."""

import enum
import time
from dataclasses import dataclass, field

import numpy as np

from .tolerances import TOL

__all__ = ["Status", "SelectionResult", "relative_gap", "gap_closed", "make_result"]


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

    def __str__(self):
        return self.value


def relative_gap(incumbent, bound):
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


def gap_closed(incumbent, bound, rel_gap, abs_gap):
    """True when ``bound`` proves ``incumbent`` optimal within ``rel_gap`` or ``abs_gap``.

    The one convergence test of every exact method: ``bound - incumbent <= abs_gap``, or
    ``relative_gap(incumbent, bound) <= rel_gap``, or the two agree to within ``1e-10``
    relative (so that a zero requested gap is met by a bound equal up to rounding).
    """
    if bound is None:
        return False
    diff = bound - incumbent
    return diff <= abs_gap or relative_gap(incumbent, bound) <= rel_gap or diff <= 1e-10 * max(1.0, abs(bound))


@dataclass(frozen=True)
class SelectionResult:
    """The answer of :func:`milpgrasp.solve`.

    Attributes
    ----------
    selected : (k,) int ndarray
        Sorted indices of the chosen candidates, exactly ``k`` distinct ones.
    quality : float
        The residual radius of the chosen set, ``max(margin, 0)``.
    margin : float
        The raw max-min value ``min_j f_j(selected)`` re-evaluated from the table;
        negative when the chosen set does not reach the disturbance centre.
    bound : float or None
        A proven upper bound on the optimal margin, or None for a heuristic.
    gap : float
        ``relative_gap(margin, bound)``; ``inf`` without a bound (``None`` in the repr,
        ``null`` in :meth:`to_dict`).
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
        Anytime record of ``(elapsed seconds, incumbent margin, bound)``; the bound is
        ``inf`` while none is known.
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
    history: tuple = field(default_factory=tuple)

    @property
    def optimal(self):
        """True when the result is proven optimal within the requested gap."""
        return self.status is Status.OPTIMAL

    def to_dict(self):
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
        }

    @classmethod
    def from_dict(cls, data):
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
        )

    def __eq__(self, other):
        if not isinstance(other, SelectionResult):
            return NotImplemented
        return self.to_dict() == other.to_dict()

    __hash__ = None

    def __repr__(self):
        bound = "None" if self.bound is None else f"{self.bound:.6g}"
        gap = "None" if not np.isfinite(self.gap) else f"{self.gap:.3g}"
        return (
            f"SelectionResult(method={self.method!r}, status={self.status.value}, "
            f"selected={self.selected.tolist()}, quality={self.quality:.6g}, margin={self.margin:.6g}, "
            f"bound={bound}, gap={gap}, nodes={self.nodes}, wall_time={self.wall_time:.3g}s)"
        )


def _finite_or_none(value):
    return float(value) if np.isfinite(value) else None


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
