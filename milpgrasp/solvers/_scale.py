"""Exact power-of-two rescaling of a table, so that every exact method's tolerances are relative.

The margin is positively homogeneous in ``(support, offset)``: dividing both by a power of
two ``f`` divides every set's margin and every bound by ``f`` exactly (no rounding, barring
underflow ``2**-1000`` below the largest entry), and keeps the same sets optimal. The exact
methods compare values with tolerances that have an absolute floor (``1e-10 * max(1, |x|)``
in :func:`milpgrasp.result.gap_closed`, the pruning and branching epsilons of ``bnb`` and
``dsearch``, HiGHS's feasibility tolerances): on a table whose entries are about ``1e-12``
that floor swallows the whole gap and ``optimal`` would prove nothing. A table whose largest
entry is outside :data:`SCALE_RANGE` is therefore solved as its rescaled copy, with the
largest entry in ``(1/2, 1]``, and the result is reported in the caller's units.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from ..report import make_result
from ..result import SelectionResult

__all__ = ["SCALE_RANGE", "BOUNDED_RANGE", "normalised", "bounded_support", "unscaled_result", "scale_free"]

#: Largest absolute entries of ``support`` and ``offset`` solved as they are. HiGHS reads
#: ``|values| >= 1e20`` as infinite and drops matrix entries below ``1e-9``; the exact
#: methods' absolute floors (``1e-10``) stay at most ``1e-7`` of the table's size inside.
SCALE_RANGE = (2.0**-10, 2.0**10)


def normalised(problem: Any) -> tuple[Any, float]:
    """``(problem to solve, factor)``: `problem` itself (factor 1), or a copy divided by a power of two.

    Parameters
    ----------
    problem : SelectionProblem

    Returns
    -------
    work : SelectionProblem
        `problem` when its largest absolute entry (of ``support`` and ``offset``) is 0 or
        inside :data:`SCALE_RANGE`; otherwise a table (:meth:`SelectionProblem.from_table`,
        conflicts kept, no geometry) whose largest entry is in ``(1/2, 1]``.
    factor : float
        A power of two; margins and bounds of `work` times `factor` are those of `problem`.
    """
    from ..problem import SelectionProblem

    support = bounded_support(problem)
    # the largest magnitude by reductions, without a copy of the table (no memory to spare when
    # the table is near the limit: an exact method must still report a result)
    size = max(abs(float(support.max())), abs(float(support.min())),
               abs(float(problem.offset.max())), abs(float(problem.offset.min())))
    in_range = size == 0.0 or SCALE_RANGE[0] <= size <= SCALE_RANGE[1]
    if in_range and support is problem.support:
        return problem, 1.0
    factor = 1.0 if in_range else 2.0 ** int(np.ceil(np.log2(size)))
    work = SelectionProblem.from_table(support / factor, problem.k, metric=problem.metric,
                                       offset=problem.offset / factor, conflicts=problem.conflicts)
    return work, factor


#: A table whose largest entry is more than this times the size of its trivial bound and offsets is
#: solved as :func:`bounded_support` has it.
BOUNDED_RANGE = 2.0**10


def bounded_support(problem: Any) -> Any:
    """`problem`'s support with the entries no set's margin can feel cut down, where they dwarf it.

    HiGHS's tolerances are absolute (feasibility 1e-7) on a model whose largest entries
    :func:`normalised` brings to 1: on a table with 100 of 300 rows 1e5 times the rest, its MILP
    answered ``optimal`` with a set 3% below the optimum (1e7: 1.6%, 1e9: 5.5%; ``bnb``,
    ``dsearch`` and brute force agreed). With ``U`` the trivial bound (at least every set's margin),
    ``r_j`` row ``j``'s least entry and ``c_j = max(U + offset_j - (k - 1) r_j, r_j)`` (Q1:
    ``max(U + offset_j, r_j)``), every entry above ``c_j`` becomes ``c_j``: a set holding such an
    entry has row value at least ``U + offset_j`` after the cut as before it, so no set's margin
    changes, nor the optimum. A row no set can bring to ``U`` (its ``k`` least entries, Q1 its
    least, minus the offset above ``U``) becomes the constant ``(U + offset_j) / k`` (Q1
    ``U + offset_j``): the same for every set, it binds none. A table within
    :data:`BOUNDED_RANGE` is returned as it is (the same array).
    """
    support, offset, k = problem.support, problem.offset, problem.k
    bound = problem.trivial_bound()
    size = max(abs(bound), float(np.abs(offset).max()) if offset.size else 0.0, np.finfo(float).tiny)
    if not np.isfinite(bound) or max(abs(float(support.max())), abs(float(support.min()))) <= BOUNDED_RANGE * size:
        return support
    least = support.min(axis=1)
    if problem.metric == "qinf":
        n = support.shape[1]
        lowest = np.partition(support, k - 1, axis=1)[:, :k].sum(axis=1) if k < n else support.sum(axis=1)
        cap = np.maximum(bound + offset - (k - 1) * least, least)
        flat = (bound + offset) / k
    else:
        lowest, cap, flat = least, np.maximum(bound + offset, least), bound + offset
    out = np.minimum(support, cap[:, None])
    never = lowest - offset > bound
    out[never] = flat[never, None]
    return out


def unscaled_result(problem: Any, result: SelectionResult, factor: float, *, start_time: float,
                    work: Any = None) -> SelectionResult:
    """The result of the rescaled problem of :func:`normalised` as a result of `problem`.

    The set and the status are kept; the margins are re-evaluated on `problem`
    (:func:`milpgrasp.report.make_result`), the bound and the history multiplied by `factor`.
    `work`: the table solved (its result is `problem`'s as it is when that is `problem`, at factor 1).
    """
    if factor == 1.0 and (work is None or work is problem):
        return result
    bound = None if result.bound is None else result.bound * factor
    return make_result(
        problem,
        result.selected,
        method=result.method,
        status=result.status,
        start_time=start_time,
        bound=bound,
        message=f"{result.message}; solved on the table divided by 2**{int(np.log2(factor))}",
        nodes=result.nodes,
        history=[(t, margin * factor, b * factor) for t, margin, b in result.history],
    )


def scale_free(func: Callable[..., SelectionResult]) -> Callable[..., SelectionResult]:
    """``func`` (an exact method) run on the :func:`normalised` table, its result in the caller's units.

    ``abs_gap`` (absolute, in the caller's units) is divided by the factor. A problem with
    geometry, or a call with a ``separate`` callback (rows in the caller's units), is solved
    as it is: the geometric front ends produce normalised wrench coordinates.
    """

    @functools.wraps(func)
    def wrapper(problem: Any, **options: Any) -> SelectionResult:
        from ..problem import SelectionProblem

        if (not isinstance(problem, SelectionProblem) or problem.has_geometry
                or options.get("separate") is not None):
            return func(problem, **options)  # (the method's own validation names a wrong `problem`)
        work, factor = normalised(problem)
        if work is problem:
            return func(problem, **options)
        start = time.perf_counter()
        if options.get("abs_gap"):
            options = {**options, "abs_gap": float(options["abs_gap"]) / factor}
        return unscaled_result(problem, func(work, **options), factor, start_time=start, work=work)

    return wrapper
