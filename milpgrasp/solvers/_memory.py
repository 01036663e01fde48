"""Out of memory: an exact method's last resort, a result with status MEMORY_LIMIT.

``bnb`` and ``dsearch`` catch ``MemoryError`` inside their searches and return their
incumbent with the bound proven so far; HiGHS reports ``kMemoryLimit`` through
:data:`milpgrasp.solvers._highs.STATUS_TABLE`. What is left is a ``MemoryError`` where no
search state exists yet (building the tables or a model, a modelling layer's compilation),
or a thread that cannot be started (its stack refused under ``ulimit -v``), a fork or mapping refused
(``ENOMEM``), an extension module the loader could not map (:func:`out_of_memory`):
:func:`memory_safe` turns it into a result instead of a traceback, with the SATURATE set
(or the ``k`` columns of largest sum when even that runs out of memory) and the trivial
bound, which is a proof.
"""

from __future__ import annotations

import errno
import functools
import gc
import time
from collections.abc import Callable
from typing import Any

from ..report import make_result, table_results
from ..result import SelectionResult, Status

__all__ = ["memory_safe", "out_of_memory", "out_of_memory_result"]


def out_of_memory_result(problem: Any, method: str, *, start_time: float, where: str) -> SelectionResult:
    """The result of `method` that ran out of memory `where` before it had a set of its own."""
    gc.collect()  # the failed allocation's neighbours are garbage now
    note = ""
    try:
        from .saturate import saturate_indices

        with table_results():
            selected = saturate_indices(problem)
        note = "the SATURATE set stands in"
    except MemoryError:
        selected = problem.largest_columns()
        note = "the k columns of largest sum stand in"
    return make_result(problem, selected, method=method, status=Status.MEMORY_LIMIT, start_time=start_time,
                       bound=problem.trivial_bound(), message=f"out of memory {where}: {note}; the bound is the "
                       "table's trivial bound")


def out_of_memory(exc: BaseException) -> bool:
    """Whether `exc` says the process ran out of memory: a ``MemoryError``; under an address-space
    limit also a thread whose stack is refused (the threads that run HiGHS and the model builds), an
    ``OSError`` with ``ENOMEM`` (a fork, a mapping) and an extension module the dynamic loader could not
    map (a lazy import, e.g. ``highspy``'s, first made under the limit: "failed to map segment")."""
    if isinstance(exc, MemoryError):
        return True
    text = str(exc).lower()
    if isinstance(exc, RuntimeError):
        return "can't start new thread" in text
    if isinstance(exc, ImportError):
        return "failed to map segment" in text or "cannot allocate memory" in text
    return isinstance(exc, OSError) and exc.errno == errno.ENOMEM


def memory_safe(method: str) -> Callable[[Callable[..., SelectionResult]], Callable[..., SelectionResult]]:
    """Decorate an exact method: a ``MemoryError`` that escapes it becomes :func:`out_of_memory_result`."""

    def decorate(func: Callable[..., SelectionResult]) -> Callable[..., SelectionResult]:
        @functools.wraps(func)
        def wrapper(problem: Any, **options: Any) -> SelectionResult:
            start = time.perf_counter()
            try:
                return func(problem, **options)
            except (MemoryError, RuntimeError, OSError, ImportError) as exc:
                from ..problem import SelectionProblem

                if not out_of_memory(exc) or not isinstance(problem, SelectionProblem):
                    raise
                where = f"({type(exc).__name__}: {str(exc)[:120]})" if str(exc) else f"({type(exc).__name__})"
                del exc
                return out_of_memory_result(problem, method, start_time=start, where=where)

        return wrapper

    return decorate


def capped_by_trivial(problem: Any, bound: float) -> float:
    """`bound`, or the table's trivial bound where it is smaller.

    A search out of memory before it bounded its root reports ``inf``; the trivial bound
    (:meth:`~milpgrasp.SelectionProblem.trivial_bound`) is a proof whatever the search's
    state. If even that runs out of memory, `bound` stays.
    """
    gc.collect()
    try:
        return min(bound, problem.trivial_bound())
    except MemoryError:
        return bound
