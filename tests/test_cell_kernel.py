"""The compiled cell loop of the pooled oracle searches (milpgrasp.oracle._cell_kernels, .fast_cells).

Its cheap bounds against their NumPy statement, its certified lower ends against dense sampling on
random small sets of every friction model (and a mesh that is not bundled), and its brackets
against the NumPy path's and an independent conic evaluation (cvxpy + Clarabel) of the upper end.
"""

import numpy as np
import pytest

from milpgrasp import SelectionProblem, sample_contacts
from milpgrasp.friction import Coulomb, PyramidFriction, SoftFinger
from milpgrasp.oracle import fast_cells, set_true_quality
from milpgrasp.oracle.bounds import _cheap_cell_bound
from milpgrasp.oracle.sets import _make_sets

from bank import cell_lp_points, random_cell, random_wrench_sets

MODELS = [Coulomb(0.4), SoftFinger(0.5, 0.2), PyramidFriction(0.5, 4), PyramidFriction(0.5, 8)]


def _unit(x):
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


@pytest.fixture(scope="module", autouse=True)
def _compiled():
    """The loop compiled before the tests time their searches (a cold cache compiles it in the
    caller, tens of seconds on a loaded machine, inside a search's time limit otherwise)."""
    fast_cells.warm()


@pytest.fixture
def kernel_calls(monkeypatch):
    """How many searches ran on the compiled loop (the real one, counted)."""
    calls = []
    real = fast_cells._kernel_cells

    def counted(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(fast_cells, "_kernel_cells", counted)
    return calls


def _method(model):
    """Pyramids through the cell search (small sets would be enumerated or hulled otherwise)."""
    return "cells" if isinstance(model, PyramidFriction) else None


def _sampled_min(sets, rng, around, n=20_000):
    """The least ``phi`` over uniform directions, a cloud round `around` and the cube grid's directions."""
    from milpgrasp.sphere import sphere_directions

    dim = sets.dim
    dirs = np.vstack([_unit(rng.normal(size=(n, dim))), _unit(around + 0.02 * rng.normal(size=(n // 4, dim))),
                      np.asarray(sphere_directions(3, dim))])
    return float(sets.phi(dirs).min())


def test_the_compiled_loop_is_the_default_when_its_kernels_are_there():
    assert fast_cells.kernels_ready()  # (the tests compile in the caller: MILPGRASP_JIT=sync)
    fast_cells.warm()  # loaded in this process: searches with short limits take it too


@pytest.mark.parametrize("model", MODELS, ids=["coulomb", "soft", "pyramid4", "pyramid8"])
@pytest.mark.parametrize("metric", ["qinf", "q1"])
def test_compiled_cheap_bounds_equal_the_numpy_bounds(model, metric):
    _, _, sets = random_wrench_sets(model, metric, 7, k=4)
    rng = np.random.default_rng(8)
    state = fast_cells._KernelCells(sets)
    points = sets.subgradients(_unit(rng.normal(size=(3, sets.dim))))  # points of K - x_c
    for p in points:
        state.add_point(p)
    for axis, sign in ((0, 1.0), (3, -1.0), (5, 1.0)):
        c = rng.uniform(-1.0, 1.0, size=(100, sets.dim - 1))
        w = 10.0 ** rng.uniform(-3.0, 0.0, size=(100, 1))
        lo, hi = np.clip(c - w, -1.0, 1.0), np.clip(c + w, -1.0, 1.0)
        bounds, phis, centres = state.bounds_of(axis, sign, lo, hi)
        expected = _cheap_cell_bound(sets, axis, sign, lo, hi, points)
        np.testing.assert_allclose(bounds, expected, rtol=0.0, atol=1e-12)
        np.testing.assert_allclose(phis, sets.phi(centres), rtol=0.0, atol=1e-12)
        # and each bound is below phi at the cell's directions
        for i in range(0, 100, 25):
            u = rng.uniform(lo[i], hi[i], size=(500, sets.dim - 1))
            y = np.insert(u, axis, sign, axis=1)
            assert sets.phi(_unit(y)).min() >= bounds[i] - 1e-12


@pytest.mark.parametrize("model", MODELS, ids=["coulomb", "soft", "pyramid4", "pyramid8"])
@pytest.mark.parametrize("metric", ["qinf", "q1"])
def test_certified_lower_ends_never_pass_a_dense_sample(model, metric, kernel_calls):
    bases, center, sets = random_wrench_sets(model, metric, 11, k=3)
    t = set_true_quality(bases, metric, center=center, friction=model, method=_method(model))
    assert not t.limited, t.message
    assert t.method == "cells" and kernel_calls
    rng = np.random.default_rng(12)
    assert _sampled_min(sets, rng, t.directions[0]) >= t.lower - 1e-12
    assert t.upper - t.lower <= (1e-3 if sets.cone else 1e-9) * max(1.0, abs(t.upper))


@pytest.mark.parametrize("model", MODELS, ids=["coulomb", "soft", "pyramid4", "pyramid8"])
def test_brackets_meet_the_numpy_path_on_a_mesh_not_bundled(model, kernel_calls):
    """A torus from trimesh (not one of the bundled meshes), k = 5: the compiled loop against the NumPy path."""
    import trimesh

    from milpgrasp.objects.meshes import mesh_object

    mesh = trimesh.creation.torus(major_radius=1.0, minor_radius=0.35, major_sections=24, minor_sections=12)
    obj = mesh_object(mesh.vertices, mesh.faces, name="torus")
    contacts = sample_contacts(obj, 30, rng=3)
    geo = SelectionProblem.from_contacts(contacts, 5, friction=model).geometry
    rng = np.random.default_rng(4)
    for metric in ("qinf", "q1"):
        sel = np.sort(rng.choice(30, 5, replace=False))
        args = (geo.bases[sel], metric)
        kw = dict(center=geo.center, friction=model, method=_method(model), time_limit=20.0)
        new = set_true_quality(*args, **kw)
        fast_cells.ENABLED = False
        try:
            old = set_true_quality(*args, **kw)
        finally:
            fast_cells.ENABLED = True
        assert max(new.lower, old.lower) <= min(new.upper, old.upper) + 1e-9 * max(1.0, abs(new.upper))
        assert not new.limited, new.message
        sets = _make_sets(geo.bases[sel], model, geo.center, metric)
        assert _sampled_min(sets, np.random.default_rng(5), new.directions[0]) >= new.lower - 1e-12
    assert kernel_calls


@pytest.mark.parametrize("model", [Coulomb(0.5), SoftFinger(0.5, 0.2)], ids=["coulomb", "soft"])
def test_the_upper_end_is_the_conic_support_at_the_direction_found(model):
    """The upper end is ``phi`` at the direction found: each contact's support there by cvxpy + Clarabel."""
    import cvxpy as cp

    bases, center, sets = random_wrench_sets(model, "qinf", 21, k=3)
    t = set_true_quality(bases, "qinf", center=center, friction=model)
    y = t.directions[0]
    total = 0.0
    for i in range(bases.shape[0]):
        x = cp.Variable(sets.dim)
        lam = cp.Variable()
        w = cp.Variable(sets.tb.shape[2])
        # W_i = {lam axis_i + tb_i w : |w| <= lam <= 1}
        prob = cp.Problem(cp.Maximize(y @ x), [x == lam * sets.axis[i] + sets.tb[i] @ w, cp.norm(w) <= lam,
                                               lam <= 1.0])
        prob.solve(solver=cp.CLARABEL)
        total += max(prob.value, 0.0)
    assert total - y @ center == pytest.approx(t.upper, abs=1e-6)
    # and the bracket holds the NumPy path's
    fast_cells.ENABLED = False
    try:
        old = set_true_quality(bases, "qinf", center=center, friction=model)
    finally:
        fast_cells.ENABLED = True
    assert max(t.lower, old.lower) <= min(t.upper, old.upper) + 1e-12


def test_an_effort_limit_leaves_a_certified_lower_end(kernel_calls):
    bases, center, sets = random_wrench_sets(Coulomb(0.5), "qinf", 31, k=4)
    t = set_true_quality(bases, "qinf", center=center, friction=Coulomb(0.5), max_cells=1, warn=False)
    if t.method == "projection":
        pytest.skip("the centre is outside this set")
    assert t.limited and "effort limit" in t.message and kernel_calls
    assert np.isfinite(t.lower) and t.lower <= t.upper
    assert _sampled_min(sets, np.random.default_rng(32), t.directions[0]) >= t.lower - 1e-12



def _clarabel_cell_lp(lp, axis, sign, lo, hi, over):
    """``min phi_poly(y)`` over the cell's slice ``over . y = 1``, by cvxpy + Clarabel (the reference)."""
    import cvxpy as cp

    dim = lp.dim
    y = cp.Variable(dim)
    groups = [cp.max(cp.hstack([0.0] + [v @ y for v in lp.cols[g, :-1]])) for g in range(lp.cols.shape[0])]
    others = [b for b in range(dim) if b != axis]
    cons = [over @ y == 1]
    for j, b in enumerate(others):
        cons += [y[b] >= lo[j] * sign * y[axis], y[b] <= hi[j] * sign * y[axis]]
    prob = cp.Problem(cp.Minimize(sum(groups) - lp.center @ y), cons)
    prob.solve(solver=cp.CLARABEL)
    return float(prob.value)


@pytest.mark.parametrize("metric", ["qinf", "q1"])
def test_the_compiled_cell_lp_meets_clarabel_and_never_passes_a_sample(metric):
    """The compiled dual LP of a pyramid cell (cell_lp._CellLP.bound): at least the cell LP's value by
    cvxpy + Clarabel, at most the least ``phi / |y|`` sampled in the cell, its dual point in ``K - x_c``;
    stopped at its crash start or after one pivot it is certified too (never above the sample)."""
    from milpgrasp.oracle import _cell_kernels
    from milpgrasp.oracle.cell_lp import _CellLP

    _, _, sets = random_wrench_sets(PyramidFriction(0.5, 8), metric, 11, k=4)
    lp = _CellLP(sets)
    lp.fast = True
    verts = np.ascontiguousarray(lp.cols[:, :-1])
    rng = np.random.default_rng(12)
    dim = sets.dim
    checked = 0
    for width in (1.0, 0.3, 0.05) * 6:
        axis, sign, lo, hi, over, centre, corners, cdirs = random_cell(rng, dim, width)
        bound, y = lp.bound(axis, sign, lo, hi, over, centre, cdirs)
        u = np.vstack([rng.uniform(lo, hi, size=(3000, dim - 1)), corners])
        ys = np.insert(u, axis, sign, axis=1)
        sampled = float((sets.phi_poly(ys) / np.linalg.norm(ys, axis=1)).min())
        assert bound <= sampled + 1e-12
        dirs = _unit(rng.normal(size=(500, dim)))
        assert np.all(dirs @ lp.last_point <= sets.phi_poly(dirs) + 1e-12)  # a point of K - x_c
        reference = _clarabel_cell_lp(lp, axis, sign, lo, hi, over)
        if reference > 0.0:
            assert bound >= reference - 1e-6 * max(1.0, abs(reference))
            checked += 1
        # stopped at its crash start (no pivot) or after one: a point of K - x_c all the same, never above
        for pivots in (0, 1):
            early, x, _, done, _ = _cell_kernels.cell_lp_bound(verts, sets.center, cdirs, over, over, centre, pivots)
            assert (pivots > 0 or not done) and early <= sampled + 1e-12
            assert np.all(dirs @ x <= sets.phi_poly(dirs) + 1e-12)
    assert checked >= 6


@pytest.mark.parametrize("model,metric", [(Coulomb(0.5), "qinf"), (SoftFinger(0.5, 0.2), "qinf"),
                                          (Coulomb(0.5), "q1")])
def test_the_cones_inscribed_cell_lp_is_certified_and_near_the_cone_programme(model, metric):
    """The compiled loop's first try at a cone ancestor (the cell LP over points of the cones at the
    cell's rays, :func:`._cell_lp_kernels.cone_rim_verts`): never above the least ``phi / |y|`` sampled
    in the cell, its dual point in ``K - x_c`` (below the exact ``phi`` everywhere), and on narrow
    cells within 0.2% of the cone programme's certified bound (Clarabel, :class:`.cones._CellSOCP`)."""
    from milpgrasp.oracle import _cell_lp_kernels as lk
    from milpgrasp.oracle.cones import _CellSOCP

    _, _, sets = random_wrench_sets(model, metric, 21, k=4)
    socp = _CellSOCP(sets)
    rng = np.random.default_rng(22)
    dim = sets.dim
    k, _, q = sets.tb.shape
    close = 0
    for width in (1.0, 0.2, 0.02) * 5:
        axis, sign, lo, hi, over, centre, corners, cdirs = random_cell(rng, dim, width)
        flat, starts = np.empty((k * (cdirs.shape[0] + 2 + 2 * q), dim)), np.empty(k + 1, dtype=np.int64)
        n_g = lk.cone_rim_verts(sets.axis, sets.tb, metric == "qinf", cdirs, centre, 0.005, flat, starts)
        assert n_g == (k if metric == "qinf" else 1)
        bound, x, _, _, _ = lk.groups_lp_bound(flat[:starts[n_g]], starts[:n_g + 1], sets.center, cdirs, over, over,
                                            centre, 400)
        u = np.vstack([rng.uniform(lo, hi, size=(3000, dim - 1)), corners])
        ys = np.insert(u, axis, sign, axis=1)
        assert bound <= float((sets.phi(ys) / np.linalg.norm(ys, axis=1)).min()) + 1e-12
        dirs = _unit(rng.normal(size=(500, dim)))
        assert np.all(dirs @ x <= sets.phi(dirs) + 1e-12)  # a point of K - x_c
        reference, _ = socp.bound(axis, sign, lo, hi, over, centre, cdirs)
        if width < 0.1 and reference is not None and reference > 0.0:
            assert reference - 2e-3 * reference <= bound
            close += 1
    assert close >= 3


def _clarabel_unit_corner_lp(flat, starts, center, cdirs):
    """``max_x min_j x . c_j / |c_j|`` over the points ``x`` of the groups' hulls (with the origin) less
    `center`, by cvxpy + Clarabel: the best certified bound of one point over the cell (the reference)."""
    import cvxpy as cp

    unit = cdirs / np.linalg.norm(cdirs, axis=1, keepdims=True)
    lams = [cp.Variable(int(starts[g + 1] - starts[g]), nonneg=True) for g in range(starts.shape[0] - 1)]
    x = sum(flat[starts[g]:starts[g + 1]].T @ lam for g, lam in enumerate(lams)) - center
    z = cp.Variable()
    prob = cp.Problem(cp.Maximize(z), [z <= unit @ x] + [cp.sum(lam) <= 1 for lam in lams])
    prob.solve(solver=cp.CLARABEL)
    return float(prob.value)


@pytest.mark.parametrize("model,metric", [(Coulomb(0.5), "qinf"), (SoftFinger(0.5, 0.2), "qinf"),
                                          (PyramidFriction(0.5, 8), "qinf"), (Coulomb(0.5), "q1")])
def test_the_unit_corner_cell_lp_finds_the_best_point_bound(model, metric):
    """The compiled loop's cell LP on the unit corner rays (:func:`._cell_lp_kernels.unit_lp_bound`, over
    the cones' rim points as far apart as the loop takes them, or a pyramid's edges): where positive, its
    certified bound is the best ``min_j x . c_j / |c_j|`` of any point of the polytope (cvxpy + Clarabel, both
    ways), at least the bound of the LP normalised by the cell's over-estimate of ``|y|``; never above the
    least ``phi / |y|`` sampled in the cell; its dual point in ``K - x_c``."""
    from milpgrasp.oracle import _cell_lp_kernels as lk

    _, _, sets = random_wrench_sets(model, metric, 31, k=4)
    rng = np.random.default_rng(32)
    dim = sets.dim
    checked = 0
    for width in (1.0, 0.3, 0.05) * 4:
        axis, sign, lo, hi, over, centre, corners, cdirs = random_cell(rng, dim, width)
        flat, starts = cell_lp_points(sets, metric, cdirs, centre)
        phi = sets.phi if sets.cone else sets.phi_poly
        bound, x, _, done, _ = lk.unit_lp_bound(flat, starts, sets.center, cdirs, over, centre, 400)
        normed = lk.groups_lp_bound(flat, starts, sets.center, cdirs, over, over, centre, 400)[0]
        assert done
        u = np.vstack([rng.uniform(lo, hi, size=(3000, dim - 1)), corners])
        ys = np.insert(u, axis, sign, axis=1)
        assert bound <= float((phi(ys) / np.linalg.norm(ys, axis=1)).min()) + 1e-12
        dirs = _unit(rng.normal(size=(500, dim)))
        assert np.all(dirs @ x <= phi(dirs) + 1e-12)  # a point of K - x_c
        reference = _clarabel_unit_corner_lp(flat, starts, sets.center, cdirs)
        if reference > 0.0:
            assert abs(bound - reference) <= 1e-6 * max(1.0, abs(reference))
            assert bound >= normed - 1e-12 * max(1.0, abs(normed))
            checked += 1
    assert checked >= 4


@pytest.mark.parametrize("model,metric", [(Coulomb(0.5), "qinf"), (SoftFinger(0.5, 0.2), "qinf"),
                                          (PyramidFriction(0.5, 8), "qinf"), (Coulomb(0.5), "q1")])
def test_the_corner_ascent_raises_the_cheap_bound_and_stays_certified(model, metric):
    """The corner ascent of the cheap bound (:func:`._cell_support.corner_ascent`) from the centre's pooled
    point: never below that point's floor, never above the least ``phi / |y|`` sampled in the cell, the
    point it ends at in ``K - x_c`` (below ``phi`` everywhere); on wide cells it raises the bound."""
    from milpgrasp.oracle import _cell_kernels as ck
    from milpgrasp.oracle._cell_support import _floor, corner_ascent

    _, _, sets = random_wrench_sets(model, metric, 51, k=4)
    state = fast_cells._KernelCells(sets)
    rng = np.random.default_rng(52)
    dim = sets.dim
    phi = sets.phi if sets.cone else sets.phi_poly
    ucorn, acc, g, val, work, proj, asc, va = ck._scratch(state.cone, state.axs, state.tb, state.verts, state.signs,
                                                           dim)
    centre = np.empty(dim)
    raised = 0
    for width in (1.0, 0.5, 0.1) * 6:
        axis, sign, lo, hi = random_cell(rng, dim, width)[:4]
        cos_max = ck._geometry(axis, sign, lo, hi, state.signs, centre, ucorn)
        x0 = sets.subgradients(centre[None, :])[0]
        start = _floor(x0, ucorn, cos_max, acc)
        bound = corner_ascent(state.cone, state.axs, state.tb, state.verts, state.center, state.qinf, x0, ucorn,
                              cos_max, acc, asc, va, proj, np.inf)
        u = np.vstack([rng.uniform(lo, hi, size=(3000, dim - 1)), lo + (hi - lo) * (state.signs + 1) / 2])
        ys = np.insert(u, axis, sign, axis=1)
        assert start <= bound <= float((phi(ys) / np.linalg.norm(ys, axis=1)).min()) + 1e-12
        dirs = _unit(rng.normal(size=(500, dim)))
        assert np.all(dirs @ asc[-3] <= phi(dirs) + 1e-12)  # the point reached, in K - x_c
        raised += bound > start + 1e-9 * max(1.0, abs(start))
    assert raised >= 3


def test_the_compiled_loop_gets_writable_arrays_from_a_read_only_problem():
    """A problem's centre is read-only; numba compiles a read-only array as a type of its own, which
    the background warm never caches (the first search compiled in the caller): the loop copies it."""
    _, _, sets = random_wrench_sets(Coulomb(0.5), "qinf", 41, k=3)
    sets.center.setflags(write=False)
    state = fast_cells._KernelCells(sets)
    assert all(a.flags.writeable and a.flags.c_contiguous for a in (state.center, state.axs, state.tb))
