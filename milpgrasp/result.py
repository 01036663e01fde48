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
        ``relative_gap(margin, bound)``; ``inf`` without a bound.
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
        """A JSON-ready dictionary of the result."""
        return {
            "selected": [int(i) for i in self.selected],
            "quality": float(self.quality),
            "margin": float(self.margin),
            "bound": None if self.bound is None else float(self.bound),
            "gap": None if not np.isfinite(self.gap) else float(self.gap),
            "status": self.status.value,
            "message": self.message,
            "method": self.method,
            "nodes": int(self.nodes),
            "wall_time": float(self.wall_time),
            "history": [[float(t), float(a), None if not np.isfinite(b) else float(b)] for t, a, b in self.history],
        }

    def __repr__(self):
        bound = "None" if self.bound is None else f"{self.bound:.6g}"
        return (
            f"SelectionResult(method={self.method!r}, status={self.status.value}, "
            f"quality={self.quality:.6g}, margin={self.margin:.6g}, bound={bound}, "
            f"gap={self.gap:.3g}, k={len(self.selected)}, nodes={self.nodes}, "
            f"wall_time={self.wall_time:.3g}s)"
        )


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
