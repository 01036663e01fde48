"""What the oracle reports: :class:`TrueQuality`, the exactness width, and the lowest values seen."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

#: Absolute-and-relative width below which a bracket counts as exact.
EXACT_WIDTH = 1e-9


class OracleLimitWarning(UserWarning):
    """The true-quality oracle stopped at an effort limit (`time_limit`, `max_cells`): its
    bracket is certified but wider than requested (the message says how wide)."""


@dataclass(frozen=True)
class TrueQuality:
    """The true quality of one selected set (over the whole sphere of directions).

    Attributes
    ----------
    margin : float
        The best known value of ``min_y phi(y)`` (the upper end of the bracket: the value at a
        direction actually found, so the table row of `directions`\\ [0] has this margin).
        Negative when the disturbance centre is outside the wrench set.
    quality : float
        ``max(lower, 0)``: the certified residual radius (the lower end of the bracket, so
        always a proven value; `quality_upper` is the upper end); when `exact`, the value at
        the direction found, ``max(upper, 0)`` (the two agree to ``1e-9``). ``float()`` gives it.
    lower, upper : float
        A certified bracket on the true margin, ``lower <= min_y phi(y) <= upper = margin``;
        equal to within ``1e-9 * max(1, |upper|)`` when `exact`, and (cones) within ``rel_tol``
        of the value unless `limited`.
    exact : bool
        Whether ``upper - lower <= 1e-9 * max(1, |upper|)``.
    directions : (m, dim) float
        Unit directions attaining the smallest values found, the worst first (``phi`` of the
        first is `margin`): the minimising facet normal for polytopes.
    message : str
        What was done, and why the bracket is not tight when it is not (an effort limit).
    method : str
        ``"facets"``, ``"hull"``, ``"cells"``, ``"projection"`` or ``"inner"`` (module docstring).
    evaluations : int
        Facet normals, cells (LPs or cone programmes) or refinement rounds examined.
    wall_time : float
        Seconds.
    limited : bool
        Whether an effort limit (`time_limit`, `max_cells`) stopped the search before the
        requested width (the message says which; an :class:`OracleLimitWarning` was issued).
    """

    margin: float
    quality: float
    lower: float
    upper: float
    exact: bool
    directions: NDArray[np.float64]
    message: str
    method: str
    evaluations: int = 0
    wall_time: float = 0.0
    limited: bool = False

    @property
    def lower_quality(self) -> float:
        """``max(lower, 0)``: the certified lower end of the quality (the same as `quality`)."""
        return max(self.lower, 0.0)

    @property
    def quality_upper(self) -> float:
        """``max(upper, 0)``: the upper end of the quality bracket."""
        return max(self.upper, 0.0)

    @property
    def width(self) -> float:
        """``(upper - lower) / max(|upper|, 1e-12)``: the bracket's relative width."""
        return float((self.upper - self.lower) / max(abs(self.upper), 1e-12))

    def __float__(self) -> float:
        return float(self.quality)


def _tol(value: float) -> float:
    return EXACT_WIDTH * max(1.0, abs(value))


class _Best:
    """The `count` lowest values seen and their directions."""

    def __init__(self, count):
        self.count = count
        self.values = np.empty(0)
        self.dirs = None

    def add(self, values, dirs):
        if values.size == 0:
            return
        if self.values.size == self.count and not values.min() < self.values[-1]:
            return  # none among the `count` lowest (ties keep the earlier direction)
        take = min(self.count, values.size)
        part = np.argpartition(values, take - 1)[:take]
        vals = np.concatenate([self.values, values[part]])
        ds = dirs[part] if self.dirs is None else np.vstack([self.dirs, dirs[part]])
        order = np.argsort(vals, kind="stable")
        # distinct directions only: the pairs' differences at once (at most 2 count of them)
        apart = (np.abs(ds[:, None, :] - ds[None, :, :]).max(axis=2) > 1e-12).tolist()
        keep: list[int] = []
        for j in order.tolist():
            if all(apart[j][i] for i in keep):
                keep.append(j)
                if len(keep) == self.count:
                    break
        self.values = vals[keep]
        self.dirs = ds[keep]

    @property
    def value(self):
        return float(self.values[0]) if self.values.size else np.inf
