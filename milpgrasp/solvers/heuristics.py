"""The paper's baselines: plain greedy, random selection and uniform selection.

* ``"greedy"``: the plain greedy for a max-min objective, as Krause et al. (2008,
  "Robust submodular observation selection") define the baseline that SATURATE
  improves on: each step adds the candidate that maximises the *untruncated* objective
  ``min_j f_j(S + i)``. Because the minimum is flat (adding a candidate often leaves the
  worst row unchanged) ties are broken by the sum ``sum_j f_j(S + i)``, then by the
  lowest index; for ``"q1"`` the first step uses ``f_j(empty) = min(support - offset)``
  as in SATURATE.
* ``"random"``: the best of `n_samples` uniformly random ``k``-sets (seeded).
* ``"uniform"`` (the paper's footnote 1): farthest-point selection in wrench space.
  Each step adds the candidate whose distance to the nearest already chosen point is
  largest. The points are the candidates' normalised wrenches when the problem's
  geometry provides them (an attribute ``wrenches`` of shape ``(n_candidates, dim)``),
  otherwise the table's columns ``support[:, i]`` (a candidate's support function
  sampled on the directions, which for frictionless contacts is a faithful, if
  distorted, picture of its wrench). The seed point is the candidate farthest from the
  mean of all points (ties to the lowest index).

Conflicts (:attr:`SelectionProblem.conflicts`): greedy and uniform skip the candidates in
conflict with those chosen; when that leaves too few, the set is completed (or, if it
cannot be, replaced) by a conflict-free set of :meth:`SelectionProblem.find_feasible_set`,
as the result's message says. Random draws each set as a random order taken greedily
without conflicts (not uniform over the feasible sets) and skips draws that fall short.
"""

import math
import time

import numpy as np

from .._validation import as_rng, check_int
from ..problem import SelectionProblem
from ..report import make_result
from ..result import Status

__all__ = ["greedy", "random_selection", "uniform_selection"]


def _check_problem(problem):
    if not isinstance(problem, SelectionProblem):
        raise TypeError(f"`problem` must be a SelectionProblem, got {type(problem).__name__}")


def _drop_conflicts(problem, avail, i):
    """Mark candidate `i` and those in conflict with it unavailable."""
    avail[i] = False
    if problem.has_conflicts:
        avail[problem.conflict_neighbors(i)] = False


def _complete(problem, chosen):
    """``(k-set, note)``: `chosen` when it is full, else completed or replaced conflict-free."""
    if len(chosen) == problem.k:
        return chosen, ""
    found = problem.find_feasible_set(include=chosen)
    if found is not None:
        return found, "; the conflicts left too few candidates: completed by a conflict-free search"
    return problem.check_feasible(), "; the conflicts left too few candidates: a conflict-free set stands in"


def _cols(problem):
    """Candidate contributions ``(n_candidates, n_directions)`` and ``f(empty)``."""
    if problem.metric == "qinf":
        return np.ascontiguousarray(problem.support.T), -problem.offset
    g = problem.support - problem.offset[:, None]
    return np.ascontiguousarray(g.T), np.full(problem.n_directions, float(g.min()))


def greedy(problem):
    """Plain greedy on the untruncated max-min objective.

    Parameters
    ----------
    problem : SelectionProblem

    Returns
    -------
    SelectionResult
        Status HEURISTIC, no bound.
    """

    start = time.perf_counter()
    _check_problem(problem)
    cols, v = _cols(problem)
    is_sum = problem.metric == "qinf"
    avail = np.ones(problem.n_candidates, dtype=bool)
    chosen = []
    for _ in range(problem.k):
        if not avail.any():
            break
        w = cols + v if is_sum else np.maximum(cols, v)
        mins = w.min(axis=1)
        sums = w.sum(axis=1)
        idx = np.flatnonzero(avail)
        # largest min, then largest sum, then lowest index
        i = int(idx[np.lexsort((idx, -sums[idx], -mins[idx]))[0]])
        chosen.append(i)
        _drop_conflicts(problem, avail, i)
        v = w[i]
    chosen, note = _complete(problem, chosen)
    return make_result(
        problem, chosen, method="greedy", status=Status.HEURISTIC, start_time=start,
        message="plain greedy on min_j f_j (ties: sum_j f_j, then lowest index)" + note,
        history=[(time.perf_counter() - start, problem.margin(chosen), math.inf)],
    )


def random_selection(problem, *, n_samples=100, rng=None):
    """The best of `n_samples` uniformly random ``k``-sets.

    Parameters
    ----------
    problem : SelectionProblem
    n_samples : int, default 100
        Number of random sets drawn (each uniform over the ``k``-subsets; with conflicts,
        a random order taken greedily without conflicts).
    rng : None, int or numpy.random.Generator
        Seed or generator; the same seed gives the same answer.

    Returns
    -------
    SelectionResult
        The best sampled set (the first one on ties); status HEURISTIC, no bound.
    """

    start = time.perf_counter()
    _check_problem(problem)
    n_samples = check_int(n_samples, "n_samples", low=1)
    gen = as_rng(rng)
    n, k = problem.n_candidates, problem.k
    support, offset = problem.support, problem.offset
    best, best_margin = None, -math.inf
    history = []
    chunk = 64
    done = 0
    skipped = 0
    while done < n_samples:
        drawn = min(chunk, n_samples - done)
        done += drawn
        if problem.has_conflicts:
            sets, short = _conflict_free_draws(problem, drawn, gen)
            skipped += short
            if not len(sets):
                continue
        else:
            sets = np.argsort(gen.random((drawn, n)), axis=1)[:, :k]
        m = len(sets)
        if problem.metric == "qinf":
            z = np.zeros((m, n))
            np.put_along_axis(z, sets, 1.0, axis=1)
            vals = z @ support.T - offset
        else:
            vals = support[:, sets].max(axis=2).T - offset
        margins = vals.min(axis=1)
        j = int(np.argmax(margins))
        if margins[j] > best_margin:
            best, best_margin = np.sort(sets[j]), float(margins[j])
            history.append((time.perf_counter() - start, best_margin, math.inf))
    note = ""
    if skipped:
        note = f" ({skipped} draw(s) fell short of k without conflicts and were skipped)"
    if best is None:
        best = problem.check_feasible()
        note += "; no draw was conflict-free: a conflict-free set stands in"
    return make_result(
        problem, best, method="random", status=Status.HEURISTIC, start_time=start,
        message=f"best of {n_samples} random {k}-sets" + note, history=history,
    )


def _conflict_free_draws(problem, drawn, gen):
    """`drawn` random orders, each taken greedily without conflicts.

    Returns the conflict-free k-sets and the number of draws that fell short of k.
    """
    from ..conflict_graph import greedy_independent

    graph = problem.conflict_graph()
    n, k = problem.n_candidates, problem.k
    avail = np.ones(n, dtype=bool)
    out = []
    for _ in range(drawn):
        found = greedy_independent(*graph, gen.permutation(n), avail, k)
        if found is not None:
            out.append(found)
    short = drawn - len(out)
    return (np.array(out, dtype=np.int64).reshape(-1, k), short)


def _points(problem):
    geometry = problem.geometry
    wrenches = getattr(geometry, "wrenches", None) if geometry is not None else None
    if wrenches is not None:
        pts = np.asarray(wrenches, dtype=np.float64)
        if pts.ndim == 2 and pts.shape[0] == problem.n_candidates and np.all(np.isfinite(pts)):
            return pts, "normalised wrenches"
    return np.ascontiguousarray(problem.support.T), "table columns"


def uniform_selection(problem):
    """Farthest-point ("uniform") selection in wrench space (the paper's footnote 1).

    Parameters
    ----------
    problem : SelectionProblem
        Uses ``problem.geometry.wrenches`` ``(n_candidates, dim)`` when present,
        otherwise the table's columns, as the candidates' points.

    Returns
    -------
    SelectionResult
        Status HEURISTIC, no bound.
    """

    start = time.perf_counter()
    _check_problem(problem)
    pts, what = _points(problem)
    centre = pts.mean(axis=0)
    d0 = np.linalg.norm(pts - centre, axis=1)
    first = int(np.argmax(d0))
    chosen = [first]
    nearest = np.linalg.norm(pts - pts[first], axis=1)
    avail = np.ones(problem.n_candidates, dtype=bool)
    _drop_conflicts(problem, avail, first)
    for _ in range(problem.k - 1):
        if not avail.any():
            break
        d = np.where(avail, nearest, -np.inf)
        i = int(np.argmax(d))
        chosen.append(i)
        _drop_conflicts(problem, avail, i)
        nearest = np.minimum(nearest, np.linalg.norm(pts - pts[i], axis=1))
    chosen, note = _complete(problem, chosen)
    return make_result(
        problem, chosen, method="uniform", status=Status.HEURISTIC, start_time=start,
        message=f"farthest-point selection on the {what}, seeded farthest from their mean" + note,
        history=[(time.perf_counter() - start, problem.margin(chosen), math.inf)],
    )
