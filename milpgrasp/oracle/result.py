"""What the oracle reports: :class:`TrueQuality`, the exactness width, and the lowest values seen."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

#: Absolute-and-relative width below which a bracket counts as exact.
EXACT_WIDTH = 1e-9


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
        ``max(margin, 0)``, the residual radius (the upper end: see `lower`).
    lower, upper : float
        A certified bracket on the true margin, ``lower <= min_y phi(y) <= upper = margin``;
        equal to within ``1e-9 * max(1, |upper|)`` when `exact`.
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
        Facet normals, cells (LPs) or refinement rounds examined.
    wall_time : float
        Seconds.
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

    @property
    def lower_quality(self) -> float:
        """``max(lower, 0)``: the certified lower end of the quality."""
        return max(self.lower, 0.0)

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
        take = min(self.count, values.size)
        part = np.argpartition(values, take - 1)[:take]
        vals = np.concatenate([self.values, values[part]])
        ds = dirs[part] if self.dirs is None else np.vstack([self.dirs, dirs[part]])
        order = np.argsort(vals, kind="stable")
        keep = []
        for j in order:  # distinct directions only
            if all(np.abs(ds[j] - ds[i]).max() > 1e-12 for i in keep):
                keep.append(j)
            if len(keep) == self.count:
                break
        self.values = vals[keep]
        self.dirs = ds[keep]

    @property
    def value(self):
        return float(self.values[0]) if self.values.size else np.inf
