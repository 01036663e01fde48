"""A shared bank of small selection problems with known structure, for every solver's tests.

Each entry is ``(name, SelectionProblem)``. The bank is deterministic (fixed seeds) and
small enough for brute force (at most a few thousand k-subsets); keep every instance
brute-forceable.

* :func:`random_bank`: random wrench-like tables, both metrics: plain, ties, offsets, an
  unreachable centre;
* :func:`geometry_bank`: tables built like the geometric front ends do
  (:func:`geometry_problem`): contacts on an ellipse/ellipsoid or box surface with inward
  normals, wrenches ``(n, r x n)`` in 3-D (planar) or 6-D, normalised by
  :func:`milpgrasp.ellipsoid.min_volume_ellipsoid`, frictionless / Coulomb / pyramid
  friction, with and without gravity (an offset), and an unreachable centre;
* :func:`bank`: both.
"""

import itertools
import math
import signal

import numpy as np

from milpgrasp.problem import SelectionProblem
from milpgrasp.solvers.bnb.stopping import CtrlC


def random_wrench_sets(model, metric, seed, k=3, dim=6, shrink=0.3):
    """Random wrench bases of `k` contacts under friction `model` and the oracle's sets of them:
    ``(bases (k, dim, m), centre, sets)``, the centre a shrunk sum of the normal columns."""
    from milpgrasp.friction import SoftFinger
    from milpgrasp.oracle.sets import _make_sets

    rng = np.random.default_rng(seed)
    m = 4 if isinstance(model, SoftFinger) else 3
    bases = rng.normal(size=(k, dim, m))
    center = shrink * bases[:, :, 0].sum(axis=0) / (1 if metric == "qinf" else k)
    return bases, center, _make_sets(bases, model, center, metric)


def random_table(seed, n_directions=40, n_candidates=10, k=3, metric="qinf", *, offset_scale=0.0, ties=False):
    """A random 'wrench-like' table: positive parts of unit directions against random vectors."""
    rng = np.random.default_rng(seed)
    dim = 4
    y = rng.normal(size=(n_directions, dim))
    y /= np.linalg.norm(y, axis=1, keepdims=True)
    w = rng.normal(size=(dim, n_candidates))
    support = np.maximum(y @ w, 0.0)
    if ties:
        support = np.round(support, 1)
        support[:, 1] = support[:, 0]  # two identical candidates
    offset = offset_scale * (y @ rng.normal(size=dim))
    return SelectionProblem.from_table(support, k, metric=metric, offset=offset)


def random_bank():
    """Random tables for both metrics: plain, with ties, with an offset, unreachable centre."""
    bank = []
    for metric in ("qinf", "q1"):
        for seed in range(6):
            k = 2 + seed % 4
            bank.append((f"random-{metric}-{seed}", random_table(seed, k=k, metric=metric)))
        for seed in range(3):
            bank.append((f"ties-{metric}-{seed}", random_table(100 + seed, k=3, metric=metric, ties=True)))
        for seed in range(3):
            bank.append((f"offset-{metric}-{seed}", random_table(200 + seed, k=4, metric=metric, offset_scale=0.3)))
        # a large offset: no k-set reaches the disturbance centre, every margin is negative
        bank.append((f"unreachable-{metric}", random_table(300, k=3, metric=metric, offset_scale=50.0)))
    return bank


# -- geometry-derived instances --------------------------------------------------------
def _surface_contacts(rng, n_contacts, dim, shape):
    """Random contact points and inward unit normals on an ellipse/ellipsoid or box surface.

    ``dim`` is the wrench dimension: 3 (planar object, points in 2-D) or 6 (points in 3-D).
    """
    space = 2 if dim == 3 else 3
    semi = np.array([1.0, 0.7, 0.5][:space])
    if shape == "ellipsoid":
        u = rng.normal(size=(n_contacts, space))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        points = u * semi
        normals = -u / semi**2  # gradient of sum (x/a)^2, pointing inwards
    else:  # box with half-widths `semi`: a random face, a random point on it (many ties)
        axis = rng.integers(space, size=n_contacts)
        sign = rng.choice([-1.0, 1.0], size=n_contacts)
        points = np.round(rng.uniform(-1.0, 1.0, size=(n_contacts, space)), 1) * semi
        points[np.arange(n_contacts), axis] = sign * semi[axis]
        normals = np.zeros((n_contacts, space))
        normals[np.arange(n_contacts), axis] = -sign
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return points, normals


def _wrench(points, forces):
    """Object wrenches ``(f, p x f)`` of forces at points: (n, 3) planar or (n, 6) spatial."""
    if points.shape[1] == 2:
        torque = points[:, 0] * forces[:, 1] - points[:, 1] * forces[:, 0]
        return np.column_stack([forces, torque])
    return np.column_stack([forces, np.cross(points, forces)])


def _wrench_basis(points, normals):
    """Per-contact wrench bases (n, dim, m): the normal force, then unit tangential forces."""
    if points.shape[1] == 2:
        tangents = [np.column_stack([-normals[:, 1], normals[:, 0]])]
    else:
        helper = np.where(np.abs(normals[:, [0]]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
        t1 = np.cross(normals, helper)
        t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
        tangents = [t1, np.cross(normals, t1)]
    columns = [_wrench(points, normals)] + [_wrench(points, t) for t in tangents]
    return np.stack(columns, axis=2)


def geometry_problem(
    seed,
    *,
    dim=3,
    friction="frictionless",
    gravity=0.0,
    shape="ellipsoid",
    n_candidates=12,
    k=4,
    metric="qinf",
    n_directions=None,
):
    """A support table from random contacts on a surface, as the geometric front ends build it.

    Contacts on an ellipse/ellipsoid (or box) surface with inward normals give wrench bases
    ``(n, r x n)`` (and tangential columns); the wrenches are normalised by the
    minimum-volume ellipsoid of the normal wrenches and their negatives (centred at 0);
    ``gravity`` adds a disturbance centre ``x_c = gravity * A @ g`` with ``g`` the wrench of
    a unit downward force at a point off the centroid, and ``offset = directions @ x_c``.

    Parameters
    ----------
    seed : int
    dim : {3, 6}
        Planar (3) or spatial (6) wrenches.
    friction : {"frictionless", "coulomb", "pyramid"}
    gravity : float
        Scale of the disturbance centre (0: centred; large: unreachable).
    shape : {"ellipsoid", "box"}
    n_candidates, k : int
    metric : {"qinf", "q1"}
    n_directions : int, optional
        Planar: ``sphere_directions(2, 3)`` (24 rows) by default; spatial: this many
        random directions (48 by default).
    """
    from milpgrasp.ellipsoid import min_volume_ellipsoid
    from milpgrasp.friction import Coulomb, Frictionless, PyramidFriction
    from milpgrasp.sphere import random_directions, sphere_directions

    rng = np.random.default_rng(seed)
    points, normals = _surface_contacts(rng, n_candidates, dim, shape)
    basis = _wrench_basis(points, normals)
    normal_wrenches = basis[:, :, 0]
    A, _ = min_volume_ellipsoid(np.vstack([normal_wrenches, -normal_wrenches]))
    basis = np.einsum("ab,kbm->kam", A, basis)
    model = {"frictionless": Frictionless(), "coulomb": Coulomb(0.5), "pyramid": PyramidFriction(0.5, 4)}[friction]
    if friction == "frictionless":
        basis = basis[:, :, :1]
    if dim == 3:
        directions = sphere_directions(2, 3) if n_directions is None else random_directions(n_directions, 3, rng=seed)
    else:
        directions = random_directions(48 if n_directions is None else n_directions, 6, rng=seed)
    support = model.support(basis, directions)
    offset = None
    if gravity:
        space = points.shape[1]
        down = np.zeros((1, space))
        down[0, -1] = -1.0
        com = np.full((1, space), 0.1)
        x_c = gravity * (A @ _wrench(com, down)[0])
        offset = directions @ x_c
    return SelectionProblem.from_table(support, k, metric=metric, offset=offset)


def geometry_bank():
    """Planar and spatial tables with and without friction and gravity, ties, an unreachable centre.

    Each has at most C(12, 4) = 495 subsets and at most 48 directions.
    """
    out = []
    seed = 1000
    for metric in ("qinf", "q1"):
        for dim in (3, 6):
            for friction in ("frictionless", "coulomb", "pyramid"):
                for gravity in (0.0, 0.3):
                    seed += 1
                    # spatial frictionless Q-inf needs 7 contacts to reach the centre
                    k = 7 if (dim == 6 and friction == "frictionless" and metric == "qinf") else (4 if dim == 3 else 3)
                    n = 10 if k == 7 else 12
                    name = f"geom-{metric}-{dim}d-{friction}-g{gravity:g}"
                    out.append((name, geometry_problem(seed, dim=dim, friction=friction, gravity=gravity, k=k,
                                                       n_candidates=n, metric=metric)))
            seed += 1
            out.append((f"box-{metric}-{dim}d", geometry_problem(seed, dim=dim, friction="pyramid", shape="box",
                                                                 k=3, metric=metric)))
        seed += 1
        out.append((f"geom-unreachable-{metric}", geometry_problem(seed, dim=3, friction="coulomb", gravity=20.0,
                                                                   k=3, metric=metric)))
    return out


def bank():
    """Every instance of the shared bank: :func:`random_bank` and :func:`geometry_bank`."""
    return random_bank() + geometry_bank()


# -- independent oracles: enumeration of every k-set (no solver involved) -------------------
def all_margins(problem, candidates=None, include=(), k=None):
    """Margins of every k-set (itertools), optionally restricted to a candidate pool."""
    k = problem.k if k is None else k
    include = list(include)
    pool = [i for i in (range(problem.n_candidates) if candidates is None else candidates) if i not in include]
    h = problem.support
    out = []
    for rest in itertools.combinations(pool, k - len(include)):
        sel = include + list(rest)
        cols = h[:, sel]
        agg = cols.sum(axis=1) if problem.metric == "qinf" else cols.max(axis=1)
        out.append((float((agg - problem.offset).min()), tuple(sorted(sel))))
    return out


def brute_optimum(problem):
    """The optimal table margin over all k-sets."""
    return max(v for v, _ in all_margins(problem))


def brute_best(problem, include=(), exclude=()):
    """``(optimum, a best set)`` over k-sets containing `include` and avoiding `exclude`."""
    inc, exc = set(include), set(exclude)
    free = [i for i in range(problem.n_candidates) if i not in inc and i not in exc]
    best, best_set = -math.inf, None
    for rest in itertools.combinations(free, problem.k - len(inc)):
        sel = sorted(inc | set(rest))
        m = problem.margin(sel)
        if m > best:
            best, best_set = m, sel
    return best, best_set


def tol(value):
    """The comparison tolerance of the exact-method tests: ``1e-9`` relative."""
    return 1e-9 * max(1.0, abs(value))


# bnb: the options of a bare search (no heuristics share, no race), for the tests that drive _Search
def _bare_search():
    from milpgrasp.solvers.bnb import BnbOptions

    return BnbOptions(rel_gap=0.0, heuristic_share=0.0, rows_per_round=5, initial_rows=5, reliability=None,
                      strong_fix_rate=None, max_rows=None, race=None)


SEARCH = _bare_search()


class SigintAt(CtrlC):
    """A bnb ``CtrlC`` that raises a real SIGINT at its `at`-th check point (None: never).

    Deterministic fault injection: the search's check points are counted (``CtrlC.checks``).
    """

    def __init__(self, at=None):
        super().__init__()
        self.at = at

    def check(self):
        if self.checks + 1 == self.at:
            signal.raise_signal(signal.SIGINT)  # our handler has run when this returns
        return super().check()


class SigintInAFinalizer:
    """Dropped, it sends SIGINT and runs until the handler has run: the KeyboardInterrupt
    lands in ``__del__``, where Python swallows it ("Exception ignored in ...")."""

    ran = missed = False

    def __del__(self):
        type(self).ran = True
        signal.raise_signal(signal.SIGINT)
        for _ in range(100_000):  # the handler runs at the next check of the eval loop
            pass
        type(self).missed = True  # not reached: the KeyboardInterrupt ended the loop


def random_cell(rng, dim, width):
    """A random cell of directions, a box `width` wide on a cube face, with its geometry:
    ``(axis, sign, lo, hi, over, centre, corners, cdirs)`` (``cell_steps._cell_geometry`` and the
    corner directions)."""
    from milpgrasp.oracle.cell_steps import _cell_geometry, _corner_directions

    axis, sign = int(rng.integers(dim)), float(rng.choice([-1.0, 1.0]))
    lo = rng.uniform(-1.0, 1.0 - width, size=dim - 1)
    hi = lo + width
    over, centre, corners = _cell_geometry(axis, sign, lo, hi, dim)
    return axis, sign, lo, hi, over, centre, corners, _corner_directions(axis, sign, corners, dim)


def cell_lp_points(sets, metric, cdirs, centre):
    """The compiled cell LP's point groups ``(flat, starts)`` of `sets` on a cell with corner
    directions `cdirs` and centre `centre`: the cones' rim points, a polytope's vertices."""
    from milpgrasp.oracle import _cell_lp_kernels as lk
    from milpgrasp.oracle import fast_cells
    from milpgrasp.oracle.cell_lp import _CellLP

    if not sets.cone:
        return lk._flat_groups(np.ascontiguousarray(_CellLP(sets).cols[:, :-1]))
    k, _, q = sets.tb.shape
    flat, starts = np.empty((k * (cdirs.shape[0] + 2 + 2 * q), sets.dim)), np.empty(k + 1, dtype=np.int64)
    n_g = lk.cone_rim_verts(sets.axis, sets.tb, metric == "qinf", cdirs, centre, fast_cells.RIM_SPACING, flat, starts)
    return flat[:starts[n_g]], starts[:n_g + 1]
