"""Brute force: enumerate every k-subset. The oracle for small instances."""

import itertools
import math
import time

import numpy as np

from .._validation import check_int
from ..report import make_result
from ..result import Status

__all__ = ["brute_force", "n_subsets"]

# entries of the (chunk, k, n_directions) gather per chunk: bounds the working memory
_CHUNK_ENTRIES = 2_000_000


def n_subsets(problem):
    """Number of k-subsets of the candidates, ``C(n_candidates, k)``."""
    return math.comb(problem.n_candidates, problem.k)


def brute_force(problem, *, max_subsets=2_000_000):
    """Evaluate every k-subset and return the best (the first one in lexicographic order on ties).

    The subsets are enumerated in chunks and evaluated with vectorised numpy: for a chunk
    of ``c`` subsets the ``(c, k, n_directions)`` gather of the selected columns is summed
    (``"qinf"``) or maximised (``"q1"``) over the set, and the margin is its row-wise
    minimum after the offset. Subsets that hold both candidates of a conflict
    (:attr:`SelectionProblem.conflicts`) are skipped.

    Parameters
    ----------
    problem : SelectionProblem
    max_subsets : int, default 2_000_000
        Refuse (ValueError) when ``C(n_candidates, k)`` exceeds this.

    Returns
    -------
    SelectionResult
        Status OPTIMAL, with ``bound`` equal to the optimal margin (over the
        conflict-free subsets). ValueError when every subset holds a conflict.
    """
    start = time.perf_counter()
    max_subsets = check_int(max_subsets, "max_subsets", low=1)
    total = n_subsets(problem)
    if total > max_subsets:
        raise ValueError(
            f"brute force would enumerate C({problem.n_candidates}, {problem.k}) = {total} subsets, more "
            f"than `max_subsets`={max_subsets}; raise `max_subsets` or use an exact method such as 'milp'"
        )
    n, k, m = problem.n_candidates, problem.k, problem.n_directions
    columns = np.ascontiguousarray(problem.support.T)  # (n_candidates, n_directions)
    offset = problem.offset
    chunk = max(1, _CHUNK_ENTRIES // (k * m))
    combos = itertools.combinations(range(n), k)
    best_margin, best_set = -np.inf, None
    adjacency = None
    if problem.has_conflicts:
        adjacency = np.zeros((n, n), dtype=bool)
        adjacency[problem.conflicts[:, 0], problem.conflicts[:, 1]] = True
        adjacency |= adjacency.T
    n_feasible = 0
    while True:
        flat = np.fromiter(itertools.chain.from_iterable(itertools.islice(combos, chunk)), dtype=np.int64)
        if flat.size == 0:
            break
        idx = flat.reshape(-1, k)
        cols = columns[idx]  # (c, k, m)
        agg = cols.sum(axis=1) if problem.metric == "qinf" else cols.max(axis=1)
        margins = (agg - offset).min(axis=1)
        if adjacency is not None:
            clash = np.zeros(len(idx), dtype=bool)
            for a in range(k):
                for b in range(a + 1, k):
                    clash |= adjacency[idx[:, a], idx[:, b]]
            margins[clash] = -np.inf
            n_feasible += int((~clash).sum())
            if clash.all():
                continue
        pos = int(np.argmax(margins))
        if margins[pos] > best_margin:
            best_margin, best_set = float(margins[pos]), idx[pos].copy()
    if best_set is None:
        problem.check_feasible()  # every subset holds a conflict: raises its ValueError
    result_margin = problem.margin(best_set)
    return make_result(
        problem,
        best_set,
        method="brute",
        status=Status.OPTIMAL,
        start_time=start,
        bound=result_margin,
        message=f"enumerated all {total} subsets"
        + (f" ({n_feasible} without conflicts)" if adjacency is not None else ""),
        nodes=0,
        history=((time.perf_counter() - start, result_margin, result_margin),),
    )
