"""The options of method "bnb", named and checked in one place.

:func:`~milpgrasp.solvers.bnb.branch_and_bound` takes exactly the public fields of
:class:`BnbOptions` as keyword arguments (its signature is built from them); the raced
search and the nested sub-searches are derived with :func:`dataclasses.replace`, which
checks the changed options again.
"""

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from ..._validation import check_bool, check_choice, check_int, check_real

__all__ = ["BnbOptions", "BRANCHINGS", "ENGINES", "LP_SOLVERS", "public_fields"]

BRANCHINGS = ("strong", "lp", "row")
ENGINES = ("auto", "lp", "directions")
LP_SOLVERS = ("auto", "compiled", "highs")


@dataclass(frozen=True)
class BnbOptions:
    """Options of one branch-and-bound search (documented at ``branch_and_bound``).

    ``nested`` is internal: it marks a sub-search run as an incumbent heuristic, which
    starts no sub-search of its own.
    """

    rel_gap: float = 1e-4
    abs_gap: float = 0.0
    time_limit: float | None = None
    node_limit: int | None = None
    verbose: bool = False
    fix_lp_integral: bool = False
    heuristic_share: float = 0.1
    rows_per_round: int = 25
    initial_rows: int = 20
    dive: bool = True
    warm_start_bases: bool = True
    heuristics: bool = True
    lazy_children: bool = True
    inherit_order: bool = False
    branching: str = "strong"
    strong_candidates: int = 12
    reliability: int | None = 2
    strong_fix_rate: float | None = None
    max_rows: int | None = 200
    lp_solver: str = "auto"
    race: str | None = "auto"
    race_delay: float = 0.25
    split_k: int | None = 12
    engine: str = "auto"
    handoff: int | None = 4
    handoff_nodes: int = 5000
    incumbent: Sequence[int] | None = None
    separate: Callable[..., Any] | None = None
    nested: bool = field(default=False, metadata={"internal": True})

    def __post_init__(self):
        checked = dict(
            rel_gap=check_real(self.rel_gap, "rel_gap", low=0.0),
            abs_gap=check_real(self.abs_gap, "abs_gap", low=0.0),
            verbose=check_bool(self.verbose, "verbose"),
            fix_lp_integral=check_bool(self.fix_lp_integral, "fix_lp_integral"),
            heuristic_share=check_real(self.heuristic_share, "heuristic_share", low=0.0, high=1.0),
            rows_per_round=check_int(self.rows_per_round, "rows_per_round", low=1),
            initial_rows=check_int(self.initial_rows, "initial_rows", low=1),
            dive=check_bool(self.dive, "dive"),
            warm_start_bases=check_bool(self.warm_start_bases, "warm_start_bases"),
            heuristics=check_bool(self.heuristics, "heuristics"),
            lazy_children=check_bool(self.lazy_children, "lazy_children"),
            inherit_order=check_bool(self.inherit_order, "inherit_order"),
            branching=check_choice(self.branching, "branching", BRANCHINGS),
            strong_candidates=check_int(self.strong_candidates, "strong_candidates", low=1),
            race_delay=check_real(self.race_delay, "race_delay", low=0.0),
            engine=check_choice(self.engine, "engine", ENGINES),
            lp_solver=check_choice(self.lp_solver, "lp_solver", LP_SOLVERS),
            handoff_nodes=check_int(self.handoff_nodes, "handoff_nodes", low=1),
            nested=check_bool(self.nested, "nested"),
        )
        if self.time_limit is not None:
            checked["time_limit"] = check_real(self.time_limit, "time_limit", low=0.0, low_open=True)
        if self.node_limit is not None:
            checked["node_limit"] = check_int(self.node_limit, "node_limit", low=1)
        if self.reliability is not None:
            checked["reliability"] = check_int(self.reliability, "reliability", low=1)
        if self.max_rows is not None:
            checked["max_rows"] = check_int(self.max_rows, "max_rows", low=2)
        if self.strong_fix_rate is not None:
            checked["strong_fix_rate"] = check_real(self.strong_fix_rate, "strong_fix_rate", low=0.0, high=1.0)
        if self.split_k is not None:
            checked["split_k"] = check_int(self.split_k, "split_k", low=1)
        if self.handoff is not None:
            checked["handoff"] = check_int(self.handoff, "handoff", low=1)
        if self.incumbent is not None:
            # its range and size are checked against the problem by branch_and_bound; a
            # tuple keeps the options hashable
            arr = np.asarray(self.incumbent)
            if arr.ndim != 1 or (arr.size and not np.issubdtype(arr.dtype, np.integer)):
                raise ValueError(f"`incumbent` must be a 1-D sequence of candidate indices, got {self.incumbent!r}")
            checked["incumbent"] = tuple(int(i) for i in arr)
        if self.separate is not None and not callable(self.separate):
            raise TypeError(f"`separate` must be a callable or None, got {type(self.separate).__name__}")
        if checked["engine"] == "directions" and checked["fix_lp_integral"]:
            raise ValueError(
                "`fix_lp_integral=True` is a heuristic of the LP search: it needs `engine` 'lp' or 'auto', "
                "got 'directions'"
            )
        if self.race is not None:
            checked["race"] = check_choice(self.race, "race", ("auto",) + BRANCHINGS)
            if checked["race"] == checked["branching"]:
                raise ValueError(
                    f"`race` must differ from `branching` (both are {checked['race']!r}); None searches alone"
                )
        for name, value in checked.items():
            object.__setattr__(self, name, value)


def public_fields():
    """The fields of :class:`BnbOptions` that ``branch_and_bound`` takes, in order."""
    return [f for f in fields(BnbOptions) if not f.metadata.get("internal")]
