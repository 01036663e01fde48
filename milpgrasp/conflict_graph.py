"""The conflicts of a selection problem: pairs of candidates that may not both be selected.

:func:`conflict_pairs` checks and normalises them (each pair sorted, duplicates dropped),
:func:`adjacency` makes their graph (CSR, both directions), and :func:`independent_set`
decides exactly whether ``k`` pairwise compatible candidates exist (the question behind
:meth:`SelectionProblem.find_feasible_set <milpgrasp.SelectionProblem.find_feasible_set>`);
:func:`greedy_independent` is its greedy pass, which the heuristics use too.
"""

from __future__ import annotations

import numpy as np

__all__ = ["conflict_pairs", "adjacency", "greedy_independent", "independent_set"]


def conflict_pairs(conflicts, n_candidates):
    """`conflicts` checked: an (m, 2) int64 array of sorted, distinct, in-range pairs (read-only)."""
    if conflicts is None:
        out = np.zeros((0, 2), dtype=np.int64)
    else:
        arr = np.asarray(conflicts)
        if arr.size == 0:
            arr = arr.reshape(0, 2)
        if arr.ndim != 2 or arr.shape[1] != 2:
            raise ValueError(f"`conflicts` must be an (m, 2) array of candidate index pairs, got shape {arr.shape}")
        if arr.size and not np.issubdtype(arr.dtype, np.integer):
            if not (np.issubdtype(arr.dtype, np.number) and np.all(np.isfinite(arr)) and np.all(np.mod(arr, 1) == 0)):
                raise ValueError(f"`conflicts` must hold integer candidate indices, got dtype {arr.dtype}")
        arr = arr.astype(np.int64)
        if arr.size and (arr.min() < 0 or arr.max() >= n_candidates):
            raise ValueError(f"`conflicts` indices must lie in [0, {n_candidates - 1}], got "
                             f"{int(arr.min())}..{int(arr.max())}")
        same = arr[:, 0] == arr[:, 1]
        if same.any():
            raise ValueError(f"`conflicts` pairs must hold two distinct candidates, got {arr[same][0].tolist()}")
        out = np.unique(np.sort(arr, axis=1), axis=0).reshape(-1, 2)
    out = np.ascontiguousarray(out, dtype=np.int64)
    out.flags.writeable = False
    return out


def adjacency(pairs, n):
    """CSR adjacency ``(indptr, indices)`` of the undirected graph with edges `pairs`."""
    both = np.concatenate([pairs, pairs[:, ::-1]]) if pairs.size else np.zeros((0, 2), dtype=np.int64)
    order = np.lexsort((both[:, 1], both[:, 0]))
    both = both[order]
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.add.at(indptr, both[:, 0] + 1, 1)
    indptr = np.cumsum(indptr)
    indices = np.ascontiguousarray(both[:, 1], dtype=np.int64)
    indptr.flags.writeable = False
    indices.flags.writeable = False
    return indptr, indices


def greedy_independent(indptr, indices, order, avail, size):
    """Take candidates in `order` that are available, dropping their neighbours; `size` of them or None."""
    avail = avail.copy()
    taken = []
    for i in order:
        if len(taken) == size:
            break
        if avail[i]:
            taken.append(int(i))
            avail[i] = False
            avail[indices[indptr[i] : indptr[i + 1]]] = False
    return np.array(taken, dtype=np.int64) if len(taken) == size else None


def independent_set(indptr, indices, avail, size):
    """`size` pairwise non-adjacent candidates among `avail`, or None when there are none (exact).

    A greedy pass by fewest free neighbours first, then a depth-first search: pick the
    free candidate ``v`` of fewest free neighbours; with at most one it is taken (some
    solution takes it: swap it for its neighbour), otherwise branch on taking it
    (dropping its neighbours) or dropping it. A branch ends when fewer free candidates
    remain than picks are still needed.
    """
    if size <= 0:
        return np.zeros(0, dtype=np.int64)
    degree = np.diff(indptr)
    free = np.flatnonzero(avail)
    found = greedy_independent(indptr, indices, free[np.argsort(degree[free], kind="stable")], avail, size)
    if found is not None:
        return found
    stack = [(avail.copy(), [])]
    while stack:
        mask, taken = stack.pop()
        while True:
            need = size - len(taken)
            if need == 0:
                return np.array(taken, dtype=np.int64)
            free = np.flatnonzero(mask)
            if free.size < need:
                break
            counts = np.array([int(mask[indices[indptr[i] : indptr[i + 1]]].sum()) for i in free])
            v = int(free[int(np.argmin(counts))])
            nbrs = indices[indptr[v] : indptr[v + 1]]
            if counts.min() > 1:
                drop = mask.copy()
                drop[v] = False
                stack.append((drop, list(taken)))
            mask = mask.copy()
            mask[v] = False
            mask[nbrs] = False
            taken = taken + [v]
    return None
