"""The options of method "dsearch", named and checked in one place.

:func:`~milpgrasp.solvers.dsearch.direction_search` takes exactly the fields of
:class:`DsearchOptions` as keyword arguments (its signature is built from them, as
``branch_and_bound``'s is from ``BnbOptions``); the driver, the two-process run and the
second process read them from the one frozen object. What depends on the problem (the
`incumbent` a k-set of it, ``node_lp <= k``) is checked by :meth:`DsearchOptions.for_problem`.
"""

import dataclasses
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from ..._validation import check_bool, check_int, check_real

__all__ = ["DsearchOptions", "public_fields"]


@dataclass(frozen=True)
class DsearchOptions:
    """Options of one direction search (documented at ``direction_search``).

    ``workers=None`` is resolved on construction: 2 where there are two cores and POSIX, else 1.
    """

    time_limit: float | None = None
    node_limit: int | None = None
    rel_gap: float = 1e-4
    abs_gap: float = 0.0
    verbose: bool = False
    workers: int | None = None
    incumbent: Sequence[int] | None = None
    separate: Callable[..., Any] | None = None
    pairs: bool = True
    spawn_delay: float = 0.5
    node_lp: bool | int = True
    surrogate_rows: int = 16
    kicks: bool | None = None

    def slots(self):
        """Lagrangian slots of the search's tables: `surrogate_rows`, none without node LPs."""
        return 0 if self.node_lp is False else self.surrogate_rows

    def __post_init__(self):
        checked = dict(
            rel_gap=check_real(self.rel_gap, "rel_gap", low=0.0),
            abs_gap=check_real(self.abs_gap, "abs_gap", low=0.0),
            verbose=check_bool(self.verbose, "verbose"),
            pairs=check_bool(self.pairs, "pairs"),
            spawn_delay=check_real(self.spawn_delay, "spawn_delay", low=0.0),
            surrogate_rows=check_int(self.surrogate_rows, "surrogate_rows", low=0),
        )
        if self.kicks is not None:
            checked["kicks"] = check_bool(self.kicks, "kicks")
        if self.time_limit is not None:
            checked["time_limit"] = check_real(self.time_limit, "time_limit", low=0.0, low_open=True)
        if self.node_limit is not None:
            checked["node_limit"] = check_int(self.node_limit, "node_limit", low=1)
        workers = self.workers
        if workers is None:
            workers = 2 if (os.cpu_count() or 1) >= 2 and os.name == "posix" else 1
        checked["workers"] = check_int(workers, "workers", low=1, high=2)
        if self.separate is not None and not callable(self.separate):
            raise TypeError(f"`separate` must be a callable or None, got {type(self.separate).__name__}")
        if isinstance(self.node_lp, (bool, np.bool_)):
            checked["node_lp"] = bool(self.node_lp)
        else:
            checked["node_lp"] = check_int(self.node_lp, "node_lp", low=1)
        for name, value in checked.items():
            object.__setattr__(self, name, value)

    def for_problem(self, problem):
        """These options checked against `problem`: the incumbent a k-set of it (sorted
        indices), an int ``node_lp`` at most ``k``."""
        changes = {}
        if self.incumbent is not None:
            changes["incumbent"] = problem.check_selection(self.incumbent)
        if not isinstance(self.node_lp, bool):
            check_int(self.node_lp, "node_lp", low=1, high=problem.k)
        return dataclasses.replace(self, **changes) if changes else self


def public_fields():
    """The fields of :class:`DsearchOptions` that ``direction_search`` takes, in order."""
    return list(fields(DsearchOptions))
