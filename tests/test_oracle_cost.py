"""What makes an oracle call cheaper (issue 25) stays exact or certified.

The corner ascent's exact line search against a dense grid; the compiled cell LP stopped at a threshold
against its optimum and a dense sample of the cell, its crash start and its optimum against HiGHS; Clarabel's matrices without ``scipy.sparse`` against
scipy's own, and a cone certificate in a fresh process that never imports ``scipy.sparse``.
"""

import subprocess
import sys

import numpy as np
import pytest

from milpgrasp.friction import Coulomb, PyramidFriction, SoftFinger
from milpgrasp.oracle import cell_sides, fast_cells

from bank import cell_lp_points, random_cell, random_wrench_sets


def _unit(x):
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


@pytest.fixture(scope="module", autouse=True)
def _compiled():
    fast_cells.warm()


def test_the_exact_line_search_finds_the_maximum_of_a_lower_envelope():
    """``_line_max``: ``max_t min_j (a_j + t s_j)`` on ``[0, 1]``, at least the best of a fine grid and
    the bisection it replaced, on random envelopes (some with ties and all-positive or all-negative slopes)."""
    from milpgrasp.oracle._cell_support import _line_max

    rng = np.random.default_rng(3)
    grid = np.linspace(0.0, 1.0, 20_001)
    for trial in range(300):
        n = int(rng.integers(1, 33))
        a = rng.normal(size=n)
        s = rng.normal(size=n) * 3.0
        if trial % 7 == 0:
            s = np.abs(s)
        elif trial % 7 == 1:
            s = -np.abs(s)
        elif trial % 7 == 2:
            a[: n // 2] = a[0]
        t = _line_max(a, s)
        assert 0.0 <= t <= 1.0
        f = (a[None, :] + grid[:, None] * s[None, :]).min(axis=1)
        value = float((a + t * s).min())
        assert value >= float(f.max()) - 1e-12
        lo, hi = 0.0, 1.0  # the former bisection on the slope of the lowest line
        for _ in range(20):
            mid = 0.5 * (lo + hi)
            if s[int(np.argmin(a + mid * s))] > 0.0:
                lo = mid
            else:
                hi = mid
        assert value >= float((a + lo * s).min()) - 1e-12



@pytest.mark.parametrize("model,metric", [(Coulomb(0.5), "qinf"), (SoftFinger(0.5, 0.2), "qinf"),
                                          (PyramidFriction(0.5, 8), "qinf"), (Coulomb(0.5), "q1")])
def test_the_cell_lp_stopped_at_a_threshold_prunes_and_stays_certified(model, metric):
    """``unit_lp_bound_to`` (the compiled loop's cell LP, stopped once its bound reaches `stop`): its bound
    reaches `stop` whenever the optimum does, is never above the optimum nor the least ``phi / |y|`` sampled
    in the cell, its point lies in ``K - x_c``; with ``stop = inf`` it is the optimum, bit for bit."""
    from milpgrasp.oracle import _cell_lp_kernels as lk

    _, _, sets = random_wrench_sets(model, metric, 61, k=4)
    rng = np.random.default_rng(62)
    dim = sets.dim
    phi = sets.phi if sets.cone else sets.phi_poly
    early = 0
    for width in (1.0, 0.5, 0.2) * 5:
        axis, sign, lo, hi, over, centre, corners, cdirs = random_cell(rng, dim, width)
        flat, starts = cell_lp_points(sets, metric, cdirs, centre)
        best, _, _, done, _ = lk.unit_lp_bound(flat, starts, sets.center, cdirs, over, centre, 400)
        assert done
        same = lk.unit_lp_bound_to(flat, starts, sets.center, cdirs, over, centre, 400, np.inf)[0]
        assert same == best
        u = np.vstack([rng.uniform(lo, hi, size=(2000, dim - 1)), corners])
        ys = np.insert(u, axis, sign, axis=1)
        sampled = float((phi(ys) / np.linalg.norm(ys, axis=1)).min())
        for frac in (0.5, 0.9, 0.99):
            if best <= 0.0:
                continue
            stop = frac * best
            bound, x, _, optimal, _ = lk.unit_lp_bound_to(flat, starts, sets.center, cdirs, over, centre, 400, stop)
            assert stop - 1e-9 * max(1.0, stop) <= bound <= best + 1e-12 * max(1.0, abs(best))
            assert bound <= sampled + 1e-12
            dirs = _unit(rng.normal(size=(300, dim)))
            assert np.all(dirs @ x <= phi(dirs) + 1e-12)  # a point of K - x_c
            early += not optimal
    assert early >= 5


@pytest.mark.parametrize("model,metric", [(Coulomb(0.5), "qinf"), (PyramidFriction(0.5, 8), "qinf"),
                                          (Coulomb(0.5), "q1")])
def test_the_cell_lp_starts_at_one_vertex_per_group_and_ends_at_highs_optimum(model, metric):
    """The compiled cell LP's crash start: with no pivot its point is one vertex per group less ``x_c`` (the
    vertex highest at its least unit corner where that is positive, else the origin); from it the simplex
    ends at the LP's optimum ``max_lam min_j x(lam) . c_j / |c_j|``, as HiGHS solves it (scipy's ``linprog``)."""
    from scipy.optimize import linprog

    from milpgrasp.oracle import _cell_lp_kernels as lk

    _, _, sets = random_wrench_sets(model, metric, 71, k=4)
    rng = np.random.default_rng(72)
    dim = sets.dim
    picked = [0, 0]  # groups started at a vertex, at the origin
    for width in (1.0, 0.4, 0.1) * 4:
        axis, sign, lo, hi, over, centre, corners, cdirs = random_cell(rng, dim, width)
        flat, starts = cell_lp_points(sets, metric, cdirs, centre)
        groups = [flat[starts[g]:starts[g + 1]] for g in range(starts.shape[0] - 1)]
        p = cdirs / np.linalg.norm(cdirs, axis=1, keepdims=True)
        x0 = -sets.center.copy()
        for verts in groups:
            least = (verts @ p.T).min(axis=1)
            picked[int(least.max() <= 0.0)] += 1
            if least.max() > 0.0:
                x0 += verts[int(np.argmax(least))]
        _, x, _, done, _ = lk.unit_lp_bound(flat, starts, sets.center, cdirs, over, centre, 0)
        assert not done and np.allclose(x, x0, rtol=0.0, atol=1e-12)
        _, x, _, done, _ = lk.unit_lp_bound(flat, starts, sets.center, cdirs, over, centre, 400)
        assert done
        n_lam = flat.shape[0]
        # variables (z, lam): max z  s.t.  z - lam . (V p_j) <= -x_c . p_j,  sum of each group's lam <= 1
        a_ub = np.hstack([np.ones((p.shape[0], 1)), -(p @ flat.T)])
        g_rows = np.zeros((len(groups), 1 + n_lam))
        for g in range(len(groups)):
            g_rows[g, 1 + starts[g]:1 + starts[g + 1]] = 1.0
        ref = linprog(np.concatenate([[-1.0], np.zeros(n_lam)]), A_ub=np.vstack([a_ub, g_rows]),
                      b_ub=np.concatenate([-(p @ sets.center), np.ones(len(groups))]),
                      bounds=[(None, None)] + [(0.0, None)] * n_lam, method="highs")
        assert ref.status == 0
        assert abs(float((p @ x).min()) - -ref.fun) <= 1e-8 * max(1.0, abs(ref.fun))
    assert min(picked) > 0


def test_clarabel_takes_the_plain_compressed_columns_as_scipy_sparse_ones():
    """``CscMatrix.from_dense`` holds scipy's ``csc_matrix`` of the same array, and a second-order cone
    programme solved with it (no ``scipy.sparse``) gives scipy's solution to the solver's accuracy."""
    import clarabel
    import scipy.sparse as sp

    from milpgrasp.oracle._clarabel import CscMatrix, solver

    rng = np.random.default_rng(7)
    dense = rng.normal(size=(7, 5)) * (rng.uniform(size=(7, 5)) < 0.5)
    mine, ref = CscMatrix.from_dense(dense), sp.csc_matrix(dense)
    assert np.array_equal(mine.indptr, ref.indptr) and np.array_equal(mine.indices, ref.indices)
    assert np.array_equal(mine.data, ref.data) and mine.shape == ref.shape
    assert np.array_equal(mine.to_scipy().toarray(), dense)
    # min c . x  s.t.  |x| <= 1 (a second-order cone (1, x)): x = -c / |c|
    n = 4
    c = rng.normal(size=n)
    a = np.vstack([np.zeros((1, n)), -np.eye(n)])
    b = np.concatenate([[1.0], np.zeros(n)])
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    cones = [clarabel.SecondOrderConeT(n + 1)]
    empty = CscMatrix(np.zeros(0), np.zeros(0), np.zeros(n + 1), (n, n))
    x_mine = np.asarray(solver(empty, c, CscMatrix.from_dense(a), b, cones, settings).solve().x)
    x_ref = np.asarray(clarabel.DefaultSolver(sp.csc_matrix((n, n)), c, sp.csc_matrix(a), b, cones,
                                              settings).solve().x)
    assert np.allclose(x_mine, -c / np.linalg.norm(c), atol=1e-6)
    assert np.allclose(x_mine, x_ref, atol=1e-8)


def test_a_cone_certificate_does_not_import_scipy_sparse():
    """A fresh process's Coulomb certificate (its projection and cell cone programmes through Clarabel)
    leaves ``scipy.sparse`` unimported (0.1 CPU s of every command-line solve with cones)."""
    code = (
        "import sys, numpy as np\n"
        "from milpgrasp.oracle import set_true_quality\n"
        "rng = np.random.default_rng(0)\n"
        "b = rng.normal(size=(4, 6, 3))\n"
        "t = set_true_quality(b, friction='coulomb', center=0.2 * b[:, :, 0].sum(axis=0), warn=False)\n"
        "t2 = set_true_quality(b, friction='coulomb', center=3.0 * b[:, :, 0].sum(axis=0), warn=False)\n"
        "assert t.lower <= t.upper and t2.margin < 0, (t, t2)\n"
        "print('scipy.sparse' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "False"


@pytest.mark.parametrize("model,metric", [(Coulomb(0.5), "qinf"), (PyramidFriction(0.5, 8), "qinf"),
                                          (SoftFinger(0.5, 0.2), "q1")])
def test_a_search_cut_short_is_resumed_and_meets_a_fresh_one(model, metric, monkeypatch):
    """The same set asked again (the contacts in another order, another count) resumes the kept search (no
    new compiled search state is made for it): the bracket it ends with meets a fresh search's, is as narrow
    as asked, and never passes a dense sample; an effort limit cut the first call short."""
    from milpgrasp.oracle.api import _oracle

    made = []
    real_init = fast_cells._KernelCells.__init__

    def counted(self, *args, **kwargs):
        made.append(1)
        real_init(self, *args, **kwargs)

    monkeypatch.setattr(fast_cells._KernelCells, "__init__", counted)

    rng = np.random.default_rng(71)
    _, _, sets = random_wrench_sets(model, metric, 72, k=5)
    _, _, reordered = random_wrench_sets(model, metric, 72, k=5)
    order = np.array([3, 0, 4, 1, 2])
    reordered.bases = np.ascontiguousarray(sets.bases[order])
    from milpgrasp.oracle.sets import _make_sets

    reordered = _make_sets(reordered.bases, sets.friction, sets.center, metric)
    force = "cells" if sets.polyhedral else None
    fast_cells.forget()
    fresh = _oracle(sets, rel_tol=1e-3, time_limit=None, max_cells=20_000, count=1, force=force)
    fast_cells.forget()
    cut = _oracle(sets, rel_tol=1e-3, time_limit=None, max_cells=3, count=4, force=force)
    sides = cell_sides.SIDES  # (a search's compiled states: one a side)
    assert cut.limited and len(made) == 2 * sides
    resumed = _oracle(reordered, rel_tol=1e-3, time_limit=None, max_cells=20_000, count=1, force=force)
    assert len(made) == 2 * sides  # resumed, not started again
    assert not resumed.limited and not fresh.limited
    assert resumed.lower <= fresh.upper + 1e-9 and fresh.lower <= resumed.upper + 1e-9
    assert resumed.upper - resumed.lower <= 1e-3 * abs(resumed.upper) + 1e-9
    again = _oracle(sets, rel_tol=1e-3, time_limit=None, max_cells=20_000, count=2, force=force)
    assert len(made) == 2 * sides and again.lower >= resumed.lower - 1e-12 and again.upper <= resumed.upper + 1e-12
    from milpgrasp.sphere import sphere_directions

    dirs = np.vstack([_unit(rng.normal(size=(20_000, sets.dim))), np.asarray(sphere_directions(3, sets.dim)),
                      _unit(resumed.directions[0] + 0.02 * rng.normal(size=(5000, sets.dim)))])
    assert resumed.lower <= float(sets.phi(dirs).min()) + 1e-12
    fast_cells.forget()


def test_the_compiled_loop_grows_only_what_is_full():
    """``_KernelCells.grow`` after the loop's FULL: the points, the ancestors or the cells, each on its own
    (the points of a long search once doubled every array with them), their contents kept."""
    _, _, sets = random_wrench_sets(Coulomb(0.5), "qinf", 81, k=3)
    state = fast_cells._KernelCells(sets, cap=64)
    k = state.k
    cells, ancestors, points = state.lo.shape[0], state.anc_lo.shape[0], state.pts.shape[0]
    state.pts[:] = np.arange(state.pts.size).reshape(state.pts.shape)
    before = state.pts.copy()
    state.ist[k.I_NPTS] = points
    state.grow()
    assert state.pts.shape[0] == 2 * points and np.array_equal(state.pts[:points], before)
    assert state.lo.shape[0] == cells and state.anc_lo.shape[0] == ancestors
    state.ist[k.I_ANC] = ancestors - 1
    state.grow()
    assert state.anc_lo.shape[0] == 2 * ancestors and state.anc_state.shape[0] == 2 * ancestors
    assert state.lo.shape[0] == cells and state.pts.shape[0] == 2 * points
    state.ist[k.I_HEAP] = cells - 1
    state.grow()
    assert state.lo.shape[0] == 2 * cells and state.hkey.shape[0] == 2 * cells
    assert state.anc_lo.shape[0] == 2 * ancestors and state.pts.shape[0] == 2 * points


def test_the_kept_searches_are_bounded():
    """At most ``_KEPT`` searches are kept, the latest ones."""
    from milpgrasp.oracle.api import _oracle

    fast_cells.forget()
    searched = 0
    for seed in range(fast_cells._KEPT + 3):
        _, _, sets = random_wrench_sets(Coulomb(0.5), "qinf", 200 + seed, k=3)
        searched += _oracle(sets, rel_tol=1e-3, time_limit=None, max_cells=2, count=1).method == "cells"
        assert len(fast_cells._kept) == min(searched, fast_cells._KEPT)
    assert searched > fast_cells._KEPT
    fast_cells.forget()
    assert not fast_cells._kept


@pytest.mark.parametrize("friction", ["coulomb", "pyramid"])
def test_a_search_is_the_same_on_every_run(friction):
    """The compiled loop prices its cell LPs by their arithmetic (``_lp_price``), not by measured seconds: the
    same certificate asked three times from scratch searches the same cells, so it gives the same bracket and
    the same directions (with a price fitted on CPU seconds, the vase's k = 8 certificate took 2210, 2168 and
    2212 programmes in three runs, and its lower end moved in the sixth digit)."""
    from milpgrasp import true_quality
    from milpgrasp.instances import problem_from_model

    problem = problem_from_model("vase", k=8, n_candidates=100, friction=friction, mu=0.5, edges=8, seed=0)
    selected = [4, 27, 28, 39, 48, 78, 90, 94]
    runs = []
    for _ in range(3):
        fast_cells.forget()
        truth = true_quality(problem, selected, count=4)
        runs.append((truth.lower, truth.upper, truth.message, truth.directions.tobytes()))
    assert "programmes" in runs[0][2] or truth.exact
    assert runs[1] == runs[0] and runs[2] == runs[0]
    fast_cells.forget()


def test_the_price_of_a_cell_lp_is_its_arithmetic_over_a_cheap_cells():
    """``_lp_price``: the LPs' multiply-adds per LP (``fst[2]``) over a cheap cell's, and the price held before any LP."""
    _, _, sets = random_wrench_sets(Coulomb(0.5), "qinf", 7, k=3)
    state = fast_cells._KernelCells(sets)
    state.cost = 123.0
    assert fast_cells._lp_price(state) == 123.0
    state.ist[state.k.I_LPS] = 4
    state.fst[2] = 4.0e6
    nc, dim = state.signs.shape[0], sets.dim
    cell = nc * dim * (3 + 3 + fast_cells._CELL_FLOORS) + 3 * dim * (state.tb.shape[2] + 1)
    assert fast_cells._lp_price(state) == pytest.approx(1.0e6 / cell / fast_cells._LP_SPEEDUP)
