"""One exact solve spread over a Dask cluster: ``solve(problem, "bnb" or "dsearch", cluster=...)``.

The search is split into subtrees (candidates fixed IN and OUT at the top of the tree,
module :mod:`.subtree`), each an exact sub-problem that a worker searches with the
method's own public entry point for a slice of time; the driver (module :mod:`.driver`)
keeps the open subtrees, shares the best margin with the tasks, re-splits the subtrees
whose slice ran out, submits again the tasks of lost workers, and returns a proven bound
at any stop; a ``dsearch`` task searches on its worker's tables of the whole problem,
built once per solve (module :mod:`.tables`). Module :mod:`.replay` schedules a recorded task tree on a virtual clock for
any number of workers (the scaling predictions of ``python -m benchmarks cluster``).
``docs/cluster.md`` says how to run it on a real cluster and what it guarantees.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import inspect
from collections.abc import Callable, Iterator
from typing import Any

from ...problem import SelectionProblem
from ...result import SelectionResult
from .driver import ClusterOptions, cluster_solve

__all__ = ["ClusterOptions", "cluster_solve", "check_cluster", "connect", "cluster_wrapper", "METHODS"]

#: the methods a cluster solve splits
METHODS = ("bnb", "dsearch")


def check_cluster(cluster: Any, method: str) -> ClusterOptions:
    """`cluster` (a :class:`distributed.Client`, a scheduler address or
    :class:`ClusterOptions`) checked for `method`, as :class:`ClusterOptions`."""
    if method not in METHODS:
        raise ValueError(f"`cluster` applies to the exact searches {', '.join(map(repr, METHODS))}; "
                         f"got method {method!r}")
    if isinstance(cluster, ClusterOptions):
        spec = cluster
    else:
        spec = ClusterOptions(cluster)
    try:
        import distributed
    except ImportError:
        raise ImportError("`cluster` needs dask.distributed: pip install \"milpgrasp[dask]\"") from None
    if not isinstance(spec.scheduler, (str, distributed.Client)):
        raise TypeError("`cluster` must be a distributed.Client, a scheduler address string or a ClusterOptions, "
                        f"got {type(spec.scheduler).__name__}")
    from ..._validation import check_real

    check_real(spec.slice_seconds, "cluster.slice_seconds", low=0.0, low_open=True)
    if spec.root_seconds is not None:
        check_real(spec.root_seconds, "cluster.root_seconds", low=0.0, low_open=True)
    if spec.subtrees is not None and (isinstance(spec.subtrees, bool) or not isinstance(spec.subtrees, int)
                                      or spec.subtrees < 1):
        raise ValueError(f"`cluster.subtrees` must be a positive int or None, got {spec.subtrees!r}")
    return spec


@contextlib.contextmanager
def connect(cluster: Any, method: str) -> Iterator[ClusterOptions]:
    """`cluster` checked (:func:`check_cluster`), with a client opened for the block when it
    names a scheduler address (closed after it)."""
    spec = check_cluster(cluster, method)
    if not isinstance(spec.scheduler, str):
        yield spec
        return
    from ..._dask import dask_client

    client, _ = dask_client(spec.scheduler, name="cluster", purpose="an exact solve on a Dask cluster")
    try:
        yield dataclasses.replace(spec, scheduler=client)
    finally:
        client.close()


def cluster_wrapper(func: Callable[..., SelectionResult], method: str, spec: ClusterOptions
                    ) -> Callable[..., SelectionResult]:
    """`func` (method "bnb" or "dsearch") run as a cluster solve, with the method's signature
    less ``separate`` (the true-metric loop then adds its rows between cluster solves)."""
    signature = inspect.signature(func)

    @functools.wraps(func)
    def wrapped(problem: SelectionProblem, **options: Any) -> SelectionResult:
        return cluster_solve(problem, method, options, spec)

    wrapped.__signature__ = signature.replace(  # type: ignore[attr-defined]
        parameters=[p for name, p in signature.parameters.items() if name != "separate"]
    )
    return wrapped
