"""What compiles each kernel module into the cache: its callers' paths, run on tiny inputs.

numba compiles one specialisation per argument-type signature, so a kernel is warm only
for the types it was called with. Each function here calls the kernels through the code
that calls them in a solve (the polish, the true-metric loop's sums, the facet scan's
wrapper, the direction search's loader, grasp scoring), on inputs a few entries large, so
that it compiles exactly the specialisations a solve asks for. :mod:`milpgrasp._jit` names them in its
registry and runs them in its background process (``python -m milpgrasp._jit warm``).
"""

from types import SimpleNamespace

import numpy as np

__all__ = ["polish", "facets", "dsearch", "probe", "score", "simplex"]


def _table(rng, n_rows=6, n_candidates=5, k=2):
    from ..problem import SelectionProblem

    return SelectionProblem.from_table(rng.random((n_rows, n_candidates)) - 0.3, k, offset=np.zeros(n_rows))


def polish():
    """The polish kernels: the whole compiled search (with and without a known scale), the
    per-swap kernels (with a callback), and the true-metric loop's compiled row sums."""
    from ..problem import SelectionProblem
    from ._probe import _table_values
    from ._pair_swap import best_pair_swap
    from .polish import polish_indices

    problem = _table(np.random.default_rng(0))
    polish_indices(problem, [0, 1], compiled=True)
    polish_indices(problem, [0, 1], compiled=True, scale=2.0)
    polish_indices(problem, [0, 1], compiled=True, on_improve=lambda margin: None)
    q1 = SelectionProblem.from_table(problem.support, 2, metric="q1", offset=problem.offset)
    polish_indices(q1, [0, 1], compiled=True)  # (a "q1" table's whole search)
    best_pair_swap(problem, [0, 1], compiled=True)  # the 2-swaps of the true-metric loop at small k
    _table_values(problem, np.array([0, 1]))


def facets():
    """The facet scan, through the wrapper that every caller's arguments take the types of."""
    from ..oracle.facets import _scan

    rng = np.random.default_rng(0)
    dim = 3
    edges = rng.normal(size=(4, dim))
    sets = SimpleNamespace(edges=edges, verts=edges.reshape(4, 1, dim), center=np.zeros(dim), dim=dim)
    _scan(sets, edges, 8)
    _scan(sets, edges, 8, 1.0, -np.inf, 2)


def dsearch():
    """The direction search's kernels, warmed by its own loader (both metrics)."""
    from .dsearch import loader

    loader.wait()


def probe():
    """The cheap looks' compiled descent of ``phi``, through its wrapper (cones and polytopes, both
    metrics: one specialisation)."""
    from ._probe import _descend_compiled

    rng = np.random.default_rng(0)
    dim, k, m = 3, 2, 3
    bases = rng.normal(size=(k, dim, m))
    flat = np.ascontiguousarray(bases.transpose(0, 2, 1).reshape(-1, dim).T)
    for metric in ("qinf", "q1"):
        cone = SimpleNamespace(gens=None, bases=bases, scales=np.full(m - 1, 0.5), flat=flat, center=np.zeros(dim),
                               metric=metric)
        _descend_compiled(cone, rng.normal(size=(2, dim)), 2)
        gens = rng.normal(size=(k, 4, dim))
        poly = SimpleNamespace(gens=gens, bases=bases, scales=None, flat=np.ascontiguousarray(gens.reshape(-1, dim).T),
                               center=np.zeros(dim), metric=metric)
        _descend_compiled(poly, rng.normal(size=(2, dim)), 2)


def score():
    """The exact Q1 kernels of grasp scoring (Wolfe's nearest point and the polar's facets), through
    ``polytope_q1``; ``robust``'s closure tests pass them the same array types."""
    from ..scoring import polytope_q1

    rng = np.random.default_rng(0)
    points = rng.normal(size=(3, 8, 3))
    points[2] += 5.0  # a hull that misses the centre: the nearest-point path as well as the facets
    polytope_q1(points, np.zeros(3))
    polytope_q1(points, np.full(3, 0.1))


def simplex():
    """The compiled node-LP kernels: the dual simplex through :class:`~.relax.lp.CompiledLP`, the
    row values through the compiled row family, and the set margin (one specialisation each:
    float64 tables, int64 indices)."""
    from .relax._simplex_kernel import set_margin
    from .relax.lp import CompiledLP
    from .relax.rows import row_family

    rng = np.random.default_rng(0)
    lp = CompiledLP(4, 2)
    lp.add_rows(rng.random((3, 4)), rng.random(3))
    lp.solve()
    support, offset = rng.random((3, 4)), rng.random(3)
    family = row_family(support, offset, "qinf", compiled=True)
    family.most_violated(np.full(4, 0.5), 1.0, 1e-9, 2)
    family.values(np.full(4, 0.5))
    set_margin(np.ascontiguousarray(support.T), offset, np.array([0, 2]), np.empty(3))
    from .relax._simplex_kernel import child_bounds_into, forced_bounds_into

    g, mask = rng.random(4), np.array([True, False, True, True])
    forced_bounds_into(g, 0.5, ~mask, mask, 2, np.empty(4), np.empty(4))
    child_bounds_into(g, 0.5, 1.0, np.array([0, 2, 3]), 2, np.empty(3))
    from .relax._node_kernels import (branching_order, fix_by_bounds, lagrangian_state, lp_rounding_into, node_prologue,
                                      prune_mask, pseudocost_scores, root_duals_min, rows_upper)

    state = np.array([0, 1, 0, 0], dtype=np.int8)  # the searches' node states
    prune_mask(g, True, 0.5, 0.0, 1e-4, np.empty(4, dtype=bool))
    lp_rounding_into(state, g, g, 2, np.empty(4, dtype=np.int64))
    lagrangian_state(g, 0.5, state, 2, np.empty(4))
    root_duals_min(rng.random((2, 4)), rng.random(2), state, 2, np.empty(4))
    fix_by_bounds(g, 0.5, state, 2, True, 0.5, 0.0, 1e-4, np.empty(4), np.empty(4), np.empty(4, dtype=bool))
    cand, scores, reliable = np.empty(4, dtype=np.int64), np.empty(4), np.empty(4, dtype=bool)
    nc = pseudocost_scores(state, g, rng.random((4, 4)), 2.0, 1e-6, 1e-9, cand, scores, reliable)
    branching_order(state, g, g, cand[:nc], scores[:nc], np.empty(4, dtype=np.int64))
    node_prologue(state, state, np.empty_like(state))
    rows_upper(rng.random((3, 4)), rng.random(3), 2, np.array([0, 2]))
