"""Towing (Section 8): rope wrenches, the support of a vehicle's wrench set, selection, the CLI."""

import itertools
import json

import numpy as np
import pytest
from scipy.optimize import nnls

import milpgrasp
from milpgrasp import towing
from milpgrasp.cli import main
from milpgrasp.problem import SelectionProblem
from milpgrasp.solvers import EXACT_METHODS, HEURISTIC_METHODS, methods


# ----------------------------------------------------------------------------------------------
# helpers
# ----------------------------------------------------------------------------------------------
def upper_ropes(rng, n_vehicles, n_ropes, min_z=0.05):
    """Random unit rope directions with a positive vertical component (taut ropes)."""
    f = rng.normal(size=(n_vehicles, 3, n_ropes))
    f[:, 2, :] = np.abs(f[:, 2, :]) + min_z
    return f / np.linalg.norm(f, axis=1, keepdims=True)


def exhaustive(problem):
    """Best margin over every k-subset (vectorised, independent of the registry's brute force)."""
    cols = problem.support.T
    best, best_set = -np.inf, None
    for subset in itertools.combinations(range(problem.n_candidates), problem.k):
        vals = cols[list(subset)]
        agg = vals.sum(axis=0) if problem.metric == "qinf" else vals.max(axis=0)
        m = float((agg - problem.offset).min())
        if m > best:
            best, best_set = m, subset
    return best, best_set


@pytest.fixture(scope="module")
def tiny():
    """A brute-forceable towing table: 12 candidates, k = 3, the 12 axis directions (grid n = 1)."""
    return towing.towing_problem("corners", 3, load=1.5, n_candidates=12, directions=1)


# ----------------------------------------------------------------------------------------------
# the model: rope directions and wrenches (erratum: r x f, not f x r)
# ----------------------------------------------------------------------------------------------
def test_rope_directions_point_from_attachment_to_vehicle(rng):
    pts = towing.attachment_points("corners")
    pos = towing.candidate_positions(9)
    f = towing.rope_directions(pos, pts)
    assert f.shape == (9, 3, 4)
    np.testing.assert_allclose(np.linalg.norm(f, axis=1), 1.0, atol=1e-14)
    for v in range(9):
        for i in range(4):
            d = pos[v] - pts[i]
            np.testing.assert_allclose(f[v, :, i] * np.linalg.norm(d), d, atol=1e-12)


def test_torque_is_the_moment_r_cross_f_by_virtual_power(rng):
    # the moment tau of a force f at r satisfies tau . omega = f . (omega x r) for every omega
    pts = rng.normal(size=(5, 3))
    pts[:, 2] = np.minimum(pts[:, 2], 0.5)
    pos = np.array([[0.3, -0.2, 4.0], [2.0, 1.0, 3.0]])
    w = towing.rope_wrenches(pos, pts)
    omega = rng.normal(size=(10, 3))
    for v in range(2):
        for i in range(5):
            f, tau = w[v, :3, i], w[v, 3:, i]
            np.testing.assert_allclose(omega @ tau, np.cross(omega, pts[i]) @ f, atol=1e-12)
            printed = np.cross(f, pts[i])  # the paper's f x r
            assert not np.allclose(omega @ printed, np.cross(omega, pts[i]) @ f, atol=1e-6)


def test_pull_up_at_the_right_end_tips_about_minus_y():
    w = towing.rope_wrenches([[1.0, 0.0, 5.0]], [[1.0, 0.0, 0.0]])
    np.testing.assert_allclose(w[0, :, 0], [0, 0, 1, 0, -1, 0], atol=1e-15)


def test_attachment_layouts():
    size = (2.0, 1.2, 0.8)
    assert towing.attachment_points("corners", size=size).shape == (4, 3)
    assert towing.attachment_points("center", size=size).tolist() == [[0.0, 0.0, 0.4]]
    for layout in towing.LAYOUTS:
        pts = towing.attachment_points(layout, size=size)
        np.testing.assert_allclose(pts[:, 2], 0.4)
        assert np.all(np.abs(pts[:, 0]) <= 1.0) and np.all(np.abs(pts[:, 1]) <= 0.6)


# ----------------------------------------------------------------------------------------------
# the support function: exact enumeration vs NNLS (LDP) vs Clarabel
# ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("n_ropes", [1, 2, 3, 4, 6])
def test_support_methods_agree(rng, n_ropes):
    forces = upper_ropes(rng, 4, n_ropes)
    gains = rng.normal(size=(4, 30, n_ropes))
    exact = towing.rope_support(gains, forces)
    ldp = towing.rope_support(gains, forces, method="nnls")
    conic = towing.rope_support(gains, forces, method="conic")
    assert exact.shape == (4, 30)
    np.testing.assert_allclose(exact, ldp, atol=1e-9)
    np.testing.assert_allclose(exact, conic, atol=1e-6)


def test_support_exact_vs_nnls_stress(rng):
    # many small random instances, ropes clustered (as from one vehicle) or spread, R = 1..7
    for n_ropes in range(1, 8):
        for spread in (0.05, 0.5, 3.0):
            f = rng.normal(size=(6, 3, n_ropes)) * spread
            f[:, 2, :] += 1.0
            f[:, 2, :] = np.abs(f[:, 2, :]) + 1e-3
            f /= np.linalg.norm(f, axis=1, keepdims=True)
            gains = rng.normal(size=(6, 40, n_ropes)) * rng.choice([1e-3, 1.0, 1e3])
            exact = towing.rope_support(gains, f)
            ldp = towing.rope_support(gains, f, method="nnls")
            np.testing.assert_allclose(exact, ldp, rtol=1e-8, atol=1e-10 * np.abs(gains).max())


def test_support_shared_gains(rng):
    forces = upper_ropes(rng, 3, 2)
    gains = rng.normal(size=(10, 2))
    shared = towing.rope_support(gains, forces)
    assert shared.shape == (3, 10)
    for v in range(3):
        np.testing.assert_allclose(shared[v], towing.rope_support(gains, forces[v]))


def test_support_one_rope_closed_form(rng):
    forces = upper_ropes(rng, 1, 1)[0]
    g = rng.normal(size=(50, 1))
    np.testing.assert_allclose(towing.rope_support(g, forces), np.maximum(g[:, 0], 0.0), atol=1e-14)


def test_support_is_the_projection_onto_the_rope_cone_for_independent_ropes(rng):
    # R <= 3 independent ropes: h = ||Proj_K(F^{-T} g)||, K = cone(f_i) (computed here by NNLS)
    for n_ropes in (2, 3):
        forces = upper_ropes(rng, 1, n_ropes)[0]
        gains = rng.normal(size=(40, n_ropes))
        exact = towing.rope_support(gains, forces)
        for g, h in zip(gains, exact):
            c = np.linalg.lstsq(forces.T, g, rcond=None)[0]  # F^T c = g (exactly solvable)
            t, _ = nnls(forces, c)
            np.testing.assert_allclose(np.linalg.norm(forces @ t), h, atol=1e-9)


@pytest.mark.parametrize(
    "case", ["duplicate", "nearly-collinear", "coplanar-four", "three-identical", "R1-with-R5-copies"]
)
def test_support_degenerate_ropes(rng, case):
    if case == "duplicate":
        f = upper_ropes(rng, 1, 3)[0]
        f[:, 1] = f[:, 0]
    elif case == "nearly-collinear":
        f = upper_ropes(rng, 1, 3)[0]
        f[:, 1] = f[:, 0] + 1e-7 * rng.normal(size=3)
        f /= np.linalg.norm(f, axis=0)
    elif case == "coplanar-four":  # rank 2: F is not injective
        ang = np.radians([30.0, 60.0, 100.0, 150.0])
        f = np.vstack([np.cos(ang), np.zeros(4), np.sin(ang)])
    elif case == "three-identical":
        f = np.repeat(upper_ropes(rng, 1, 1)[0], 3, axis=1)
    else:
        f = np.repeat(upper_ropes(rng, 1, 1)[0], 5, axis=1)
    gains = rng.normal(size=(40, f.shape[1]))
    exact = towing.rope_support(gains, f)
    np.testing.assert_allclose(exact, towing.rope_support(gains, f, method="conic"), atol=1e-6)
    np.testing.assert_allclose(exact, towing.rope_support(gains, f, method="nnls"), atol=1e-7)
    if case in ("three-identical", "R1-with-R5-copies"):  # one rope repeated: max(max_i g_i, 0)
        np.testing.assert_allclose(exact, np.maximum(gains.max(axis=1), 0.0), atol=1e-12)


def test_support_properties(rng):
    forces = upper_ropes(rng, 3, 4)
    gains = rng.normal(size=(3, 25, 4))
    h = towing.rope_support(gains, forces)
    np.testing.assert_allclose(towing.rope_support(2.5 * gains, forces), 2.5 * h, rtol=1e-12, atol=1e-14)
    np.testing.assert_array_equal(h == 0, np.all(gains <= 0, axis=2))
    # every feasible tension vector stays below the support
    for v in range(3):
        t = np.abs(rng.normal(size=(200, 4)))
        t /= np.linalg.norm(t @ forces[v].T, axis=1, keepdims=True)
        assert np.all(gains[v] @ t.T <= h[v][:, None] + 1e-12)


def test_conic_batches_are_independent(rng):
    forces = upper_ropes(rng, 2, 3)
    gains = rng.normal(size=(2, 20, 3))
    one = towing.rope_support(gains, forces, method="conic", batch_size=1)
    many = towing.rope_support(gains, forces, method="conic", batch_size=1000)
    np.testing.assert_allclose(one, many, atol=1e-7)


def test_vehicle_support_normalisation_is_h_W_of_A_transpose_y(rng):
    pts = towing.attachment_points("triangle")
    pos = towing.candidate_positions(8)
    y = rng.normal(size=(15, 6))
    a = rng.normal(size=(6, 6)) + 3 * np.eye(6)
    normalised = towing.vehicle_support(y, pos, pts, A=a)
    plain = towing.vehicle_support(y @ a, pos, pts)  # rows (A^T y_j)^T
    np.testing.assert_allclose(normalised, plain, atol=1e-12)
    np.testing.assert_allclose(normalised, towing.vehicle_support(y, pos, pts, A=a, method="conic"), atol=1e-6)
    chunked = towing.vehicle_support(y, pos, pts, A=a, chunk=10)
    np.testing.assert_allclose(chunked, normalised, atol=1e-14)


# ----------------------------------------------------------------------------------------------
# candidates, loads, disturbances, the table
# ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("n", [1, 2, 5, 17, 60, 101])
def test_candidate_positions(n):
    lo = np.radians(25.0)
    p = towing.candidate_positions(n, radius=3.0, min_elevation=lo)
    assert p.shape == (n, 3)
    np.testing.assert_allclose(np.linalg.norm(p, axis=1), 3.0, atol=1e-12)
    np.testing.assert_allclose(p[-1], [0, 0, 3.0], atol=1e-12)
    elev = towing.elevation_angles(p)
    assert np.all(elev >= lo - 1e-12) and np.all(elev <= np.pi / 2 + 1e-12)
    assert len({tuple(np.round(q, 9)) for q in p}) == n
    if n >= 5:
        assert np.isclose(elev.min(), lo)


def test_candidates_spread_evenly():
    p = towing.candidate_positions(200, min_elevation=0.0, radius=1.0)
    d = np.linalg.norm(p[:, None] - p[None], axis=2) + 10 * np.eye(200)
    nearest = d.min(axis=1)
    assert nearest.max() / nearest.min() < 3.0  # no clumps, no holes


def test_load_and_disturbances():
    np.testing.assert_allclose(towing.load_wrench(2.0), [0, 0, 2.0, 0, 0, 0])
    np.testing.assert_allclose(towing.load_wrench(2.0, acceleration=[0, 0.5, -0.25], torque=[0, 0, 0.1]),
                               [0, 1.0, 1.5, 0, 0, 0.1])
    d = towing.disturbance_wrenches(1.0, force_scale=0.2, torque_scale=0.3)
    assert d.shape == (13, 6)
    A, center = milpgrasp.min_volume_ellipsoid(d)
    np.testing.assert_allclose(center, towing.load_wrench(1.0), atol=1e-6)
    np.testing.assert_allclose(A, np.diag([5.0] * 3 + [10 / 3] * 3), rtol=1e-5, atol=1e-5)


def test_towing_problem_table(tiny):
    g = tiny.geometry
    assert isinstance(g, towing.TowingGeometry)
    assert tiny.metric == "qinf" and tiny.k == 3
    assert tiny.support.shape == (12, 12)  # n = 1: the grid is the 12 axes, none appended
    np.testing.assert_allclose(tiny.offset, g.directions @ (g.A @ g.center))
    np.testing.assert_allclose(tiny.support, towing.vehicle_support(g.directions, g.positions, g.points, A=g.A))
    np.testing.assert_allclose(np.linalg.norm(g.directions, axis=1), 1.0)


def test_downward_direction_is_indifferent(tiny):
    rows = towing.indifferent_rows(tiny)
    down = np.flatnonzero(np.all(np.isclose(tiny.geometry.directions, [0, 0, -1, 0, 0, 0]), axis=1))
    assert down.size == 1 and rows[down[0]]
    assert np.all(tiny.support[down[0]] == 0.0)  # no rope can push down
    assert rows.sum() < tiny.n_directions


# ----------------------------------------------------------------------------------------------
# selection with every registered method
# ----------------------------------------------------------------------------------------------
def test_registry_is_covered():
    assert set(methods()) == set(EXACT_METHODS) | set(HEURISTIC_METHODS)


@pytest.mark.parametrize("method", [m for m in methods() if m != "cover"])
def test_every_method_on_a_towing_table(tiny, method):
    best, _ = exhaustive(tiny)
    options = {"rng": 0} if method == "random" else {}
    res = milpgrasp.solve(tiny, method=method, **options)
    assert len(res.selected) == 3 and len(set(res.selected.tolist())) == 3
    np.testing.assert_allclose(res.margin, tiny.margin(res.selected), atol=1e-12)
    assert res.margin <= best + 1e-9
    if method in EXACT_METHODS:
        np.testing.assert_allclose(res.margin, best, atol=1e-6)


def test_cover_on_the_q1_towing_table(tiny):
    q1 = SelectionProblem(tiny.support, tiny.k, metric="q1", offset=tiny.offset, geometry=tiny.geometry)
    best, _ = exhaustive(q1)
    res = milpgrasp.solve(q1, method="cover")
    np.testing.assert_allclose(res.margin, best, atol=1e-6)


def test_plan_tie_break_keeps_the_optimum():
    # light load: the straight-down row caps every selection alike
    problem = towing.towing_problem("corners", 3, load=0.3, n_candidates=14, directions=1)
    best, _ = exhaustive(problem)
    p = towing.plan_from_problem(problem, method="brute", refine=0)
    np.testing.assert_allclose(p.margin, best, atol=1e-12)
    assert p.result.status is milpgrasp.Status.OPTIMAL
    keep = ~towing.indifferent_rows(problem)
    reduced = SelectionProblem(problem.support[keep], 3, offset=problem.offset[keep])
    np.testing.assert_allclose(reduced.margin(p.selected), exhaustive(reduced)[0], atol=1e-12)


def test_plan_result_fields():
    p = towing.plan("corners", 3, load=1.0, n_candidates=15, directions=1, method="saturate")
    assert isinstance(p, towing.TowingPlan)
    g = p.geometry
    np.testing.assert_allclose(p.positions, g.positions[p.selected])
    np.testing.assert_allclose(p.elevations, towing.elevation_angles(p.positions))
    assert p.can_lift and p.lift_ratio >= 1.0
    d = p.to_dict()
    assert d["can_lift"] is True and len(d["positions"]) == 3
    json.dumps(d)


# ----------------------------------------------------------------------------------------------
# lifting: exact capacity, refinement cuts, loads that cannot be lifted
# ----------------------------------------------------------------------------------------------
def test_lift_capacity_closed_forms():
    pts = towing.attachment_points("corners")
    assert np.isclose(towing.lift_capacity([[0, 0, 4.0]], pts, 0.5), 2.0, atol=1e-7)
    two = towing.lift_capacity([[1, 0, 4.0], [-1, 0, 4.0]], [[0, 0, 0.5]], 1.0)
    assert np.isclose(two, 2 * 3.5 / np.hypot(1.0, 3.5), atol=1e-7)
    assert towing.lift_capacity([[0, 0, 4.0]], pts, 0.0) == np.inf


def test_lift_capacity_is_the_gauge_of_the_load(rng):
    # capacity = min over y with y.load = 1 of sum_v h_{W_v}(y): the dual direction attains it
    pts = towing.attachment_points("corners")
    pos = towing.candidate_positions(40)[[3, 17, 30, 39]]
    load = towing.load_wrench(2.5, acceleration=[0.1, 0.0, 0.0])
    cap, y = towing.lift_capacity(pos, pts, load, return_direction=True)
    np.testing.assert_allclose(y @ load, 1.0)
    np.testing.assert_allclose(towing.vehicle_support(y[None], pos, pts).sum(), cap, atol=1e-6)
    trial = rng.normal(size=(500, 6))
    trial = trial[trial @ load > 0.05]
    trial /= (trial @ load)[:, None]
    assert np.all(towing.vehicle_support(trial, pos, pts).sum(axis=1) >= cap - 1e-7)


def test_refinement_adds_separating_directions():
    problem = towing.towing_problem("corners", 4, load=3.3, n_candidates=25, directions=2)
    p = towing.plan_from_problem(problem, method="brute", refine=10)
    assert p.n_cuts >= 1 and p.can_lift and p.lift_ratio >= 1.0 - 1e-7
    assert p.problem.n_directions == problem.n_directions + p.n_cuts
    np.testing.assert_allclose(p.problem.support[: problem.n_directions], problem.support)
    np.testing.assert_allclose(np.linalg.norm(p.geometry.directions, axis=1), 1.0)
    # more directions can only lower a set's sampled margin
    assert p.problem.margin(p.selected) <= problem.margin(p.selected) + 1e-12
    with pytest.warns(towing.LiftWarning, match=r"lift capacity 0\.\d+ x the load") as record:
        plain = towing.plan_from_problem(problem, method="brute", refine=0)
    assert record[0].filename == __file__  # the warning points at the caller
    assert not plain.can_lift  # the sampled directions alone pick a set that cannot hold the load


def test_a_load_no_arrangement_can_lift():
    with pytest.warns(towing.LiftWarning, match="cannot hold the load: margin") as record:
        p = towing.plan("corners", 3, load=3.5, n_candidates=20, directions=1, method="brute")
    assert record[0].filename == __file__
    assert not p.can_lift
    assert p.margin < 0 and p.result.quality == 0.0 and p.lift_ratio < 1.0


# ----------------------------------------------------------------------------------------------
# the paper's finding: heavy loads pull the vehicles overhead, light loads spread them out
# ----------------------------------------------------------------------------------------------
def test_mean_elevation_rises_with_the_load():
    loads = [0.3, 1.2, 2.0, 2.85]  # k = 3 vehicles can lift at most 3
    means = []
    for load in loads:
        problem = towing.towing_problem("corners", 3, load=load, n_candidates=30, directions=2)
        p = towing.plan_from_problem(problem, method="brute")
        assert p.can_lift
        means.append(np.degrees(p.mean_elevation))
    tol = 2.0  # degrees
    assert all(b >= a - tol for a, b in zip(means, means[1:])), means
    assert means[0] <= 30.0 and means[-1] >= 70.0, means
    assert means[-1] - means[0] >= 40.0, means


def test_saturate_polish_also_lifts_the_heavy_arrangement():
    light = towing.plan("corners", 3, load=0.3, n_candidates=30, directions=2)
    heavy = towing.plan("corners", 3, load=2.85, n_candidates=30, directions=2)
    assert heavy.mean_elevation - light.mean_elevation >= np.radians(30.0)


# ----------------------------------------------------------------------------------------------
# bad input
# ----------------------------------------------------------------------------------------------
def test_slack_vehicle_level_with_an_attachment_point():
    pts = towing.attachment_points("corners")  # top face at z = 0.4
    with pytest.raises(ValueError, match=r"`positions` row 1 .* is slack: rope 0"):
        towing.rope_wrenches([[0, 0, 4.0], [-3.0, -0.6, 0.4]], pts)


def test_slack_vehicle_below_the_payload():
    with pytest.raises(ValueError, match="is slack"):
        towing.vehicle_support(np.eye(6), [[0, 0, -2.0]], [[0, 0, 0.4]])


def test_slack_below_min_rope_elevation():
    with pytest.raises(ValueError, match="not above `min_rope_elevation`=30 deg"):
        towing.rope_directions([[4.0, 0, 1.0]], [[0, 0, 0.0]], min_rope_elevation=np.radians(30))


def test_slack_candidates_on_a_small_hemisphere():
    with pytest.raises(ValueError, match="is slack"):
        towing.towing_problem("corners", 2, n_candidates=20, radius=0.8, min_elevation=0.0, directions=1)


def test_coincident_positions():
    pos = [[0, 0, 4.0], [1.0, 0, 3.0], [0, 0, 4.0]]
    with pytest.raises(ValueError, match="`positions` rows 0 and 2 coincide"):
        towing.towing_problem("corners", 2, positions=pos, directions=1)


def test_vehicle_on_an_attachment_point():
    with pytest.raises(ValueError, match="coincides with attachment point 0"):
        towing.rope_directions([[0, 0, 0.4]], [[0, 0, 0.4]])


def test_zero_ropes():
    with pytest.raises(ValueError, match=r"`payload_points` must hold at least one attachment point \(zero ropes\)"):
        towing.towing_problem(np.zeros((0, 3)), 2, n_candidates=5, directions=1)
    with pytest.raises(ValueError, match=r"`forces` must have shape \(n_vehicles, 3, R\) with R >= 1"):
        towing.rope_support(np.zeros((4, 0)), np.zeros((3, 0)))


def test_ropes_pulling_against_each_other():
    f = np.array([[1.0, -1.0], [0.0, 0.0], [0.0, 0.0]])
    with pytest.raises(ValueError, match="pull against each other"):
        towing.rope_support(np.ones((3, 2)), f)


def test_support_input_errors(rng):
    f = upper_ropes(rng, 2, 3)
    with pytest.raises(ValueError, match=r"`gains` must have shape \(n_vehicles, n_directions, R\)"):
        towing.rope_support(np.ones((2, 5, 4)), f)
    with pytest.raises(ValueError, match="`forces` columns must be unit rope directions"):
        towing.rope_support(np.ones((2, 5, 3)), 2 * f)
    with pytest.raises(ValueError, match="`method` must be one of 'exact', 'nnls', 'conic'"):
        towing.rope_support(np.ones((2, 5, 3)), f, method="simplex")
    with pytest.raises(ValueError, match=r"`directions` must have shape \(n_directions, 6\)"):
        towing.vehicle_support(np.ones((4, 3)), [[0, 0, 4.0]], [[0, 0, 0.4]])


def test_selection_input_errors():
    with pytest.raises(ValueError, match="`n_vehicles` must be <= 5"):
        towing.towing_problem("corners", 6, n_candidates=5, directions=1)
    with pytest.raises(ValueError, match="`load` as a weight must be a finite number >= 0"):
        towing.towing_problem("corners", 2, load=-1.0, n_candidates=5, directions=1)
    with pytest.raises(TypeError, match="`load` must be a weight"):
        towing.towing_problem("corners", 2, load="heavy", n_candidates=5, directions=1)
    with pytest.raises(ValueError, match=r"`load` must have shape \(6,\)"):
        towing.towing_problem("corners", 2, load=[0, 0, 1.0], n_candidates=5, directions=1)
    with pytest.raises(ValueError, match="`disturbances` must hold at least 7 wrenches"):
        towing.towing_problem("corners", 2, disturbances=np.eye(6)[:3], n_candidates=5, directions=1)
    with pytest.raises(ValueError, match="`layout` must be one of"):
        towing.attachment_points("hexagon")
    with pytest.raises(ValueError, match="`size` must hold three positive edge lengths"):
        towing.attachment_points("corners", size=(1.0, -1.0, 1.0))
    with pytest.raises(ValueError, match="`n_candidates` must be >= 1"):
        towing.candidate_positions(0)
    with pytest.raises(ValueError, match="`radius` must be > 0"):
        towing.candidate_positions(5, radius=0.0)
    with pytest.raises(ValueError, match="`min_elevation` must be <"):
        towing.candidate_positions(5, min_elevation=np.pi / 2)
    with pytest.raises(ValueError, match="`force_scale` must be > 0"):
        towing.disturbance_wrenches(1.0, force_scale=0.0)
    with pytest.raises(ValueError, match="`weight` must be >= 0"):
        towing.load_wrench(-2.0)
    with pytest.raises(TypeError, match="`problem` must be a SelectionProblem built by towing_problem"):
        towing.plan_from_problem(SelectionProblem.from_table(np.ones((3, 4)), 2))
    with pytest.raises(ValueError, match="`refine` must be >= 0"):
        towing.plan("corners", 2, n_candidates=5, directions=1, refine=-1)
    with pytest.raises(ValueError, match="`method` must be one of"):
        towing.plan("corners", 2, n_candidates=5, directions=1, method="annealing")


# ----------------------------------------------------------------------------------------------
# pictures and the command
# ----------------------------------------------------------------------------------------------
def test_plot_arrangements(tmp_path):
    import matplotlib.pyplot as plt

    light = towing.plan("corners", 3, load=0.3, n_candidates=15, directions=1)
    heavy = towing.plan("corners", 3, load=1.5, n_candidates=15, directions=1)
    out = tmp_path / "arrangements.png"
    fig = towing.plot_arrangements([light, heavy], path=out)
    assert out.stat().st_size > 10_000
    assert len(fig.axes) == 4 and "mean elevation" in fig.axes[2].get_title()  # 3-D and plan view per plan
    assert [t.get_text() for t in fig.axes[1].texts] == [f"{e:.0f}\N{DEGREE SIGN}" for e in np.degrees(light.elevations)]
    plt.close(fig)
    fig = towing.plot_arrangements(heavy, top_view=False)
    assert len(fig.axes) == 1
    plt.close(fig)
    with pytest.raises(ValueError, match=r"`titles` must hold one title per plan \(2\), got 1"):
        towing.plot_arrangements([light, heavy], titles=["one"])
    with pytest.raises(TypeError, match="`plans` must be a TowingPlan"):
        towing.plot_arrangements([light.result])


def test_cli_tow(tmp_path, capsys):
    js, png = tmp_path / "plan.json", tmp_path / "plan.png"
    rc = main(["tow", "--vehicles", "3", "--load", "0.3", "1.5", "--candidates", "15", "--directions", "1",
               "--json", str(js), "--plot", str(png)])
    out = capsys.readouterr().out
    assert rc == 0, out
    assert "load 0.3: 3 vehicles" in out and "load 1.5: 3 vehicles" in out
    data = json.loads(js.read_text())
    assert [len(p["positions"]) for p in data["plans"]] == [3, 3]
    assert all(p["can_lift"] for p in data["plans"])
    assert png.stat().st_size > 10_000


def test_cli_tow_cannot_lift(capsys):
    rc = main(["tow", "--vehicles", "2", "--load", "2.5", "--candidates", "10", "--directions", "1",
               "--method", "brute"])
    assert rc == 1
    assert "CANNOT LIFT" in capsys.readouterr().out


def test_cli_tow_bad_input(capsys):
    assert main(["tow", "--load", "-1", "--candidates", "10", "--directions", "1"]) == 2
    assert "`--load` must be >= 0" in capsys.readouterr().err
    assert main(["tow", "--method", "greedy", "--seed", "3", "--candidates", "10", "--directions", "1"]) == 2
    assert "`--seed`: method 'greedy' takes no random seed" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["tow", "--ropes", "hexagon"])


# ----------------------------------------------------------------------------------------------
# minimum separation between vehicles
# ----------------------------------------------------------------------------------------------
def _closest(positions):
    d = np.linalg.norm(positions[:, None, :] - positions[None, :, :], axis=2)
    return float(d[np.triu_indices(len(positions), k=1)].min())


def test_separation_conflicts_are_the_close_pairs():
    pos = towing.candidate_positions(20)
    pairs = towing.problem.separation_conflicts(pos, 2.0)
    d = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=2)
    expected = [[i, j] for i in range(20) for j in range(i + 1, 20) if d[i, j] < 2.0]
    assert pairs.tolist() == expected
    assert towing.problem.separation_conflicts(pos, 0.0).shape == (0, 2)


def test_min_separation_on_the_tiny_table_every_method(tiny):
    # the tiny table without and with a separation that binds (its optimum has a close pair)
    d = 3.0
    problem = towing.towing_problem("corners", 3, load=1.5, n_candidates=12, directions=1, min_separation=d)
    assert problem.has_conflicts and problem.geometry.min_separation == d
    pos = problem.geometry.positions
    feasible = [s for s in itertools.combinations(range(12), 3) if _closest(pos[list(s)]) >= d]
    best = max(problem.margin(list(s)) for s in feasible)
    assert best < exhaustive(tiny)[0] - 1e-6  # the separation costs margin here
    for method in [m for m in methods() if m != "cover"]:
        res = milpgrasp.solve(problem, method=method, **({"rng": 0} if method == "random" else {}))
        assert _closest(pos[res.selected]) >= d, method
        assert res.margin <= best + 1e-9
        if method in EXACT_METHODS:
            np.testing.assert_allclose(res.margin, best, atol=1e-6, err_msg=method)


@pytest.mark.parametrize("method", ["saturate+polish", "milp"])
def test_plan_with_min_separation(method):
    # five vehicles, a light load: without a minimum both put two vehicles less than 3 apart
    points = towing.attachment_points("corners")
    positions = towing.candidate_positions(36, radius=4.0, min_elevation=np.radians(20))
    free = towing.plan(points, 5, load=0.4, positions=positions, directions=1, method=method)
    spaced = towing.plan(points, 5, load=0.4, positions=positions, directions=1, method=method, min_separation=3.0)
    assert _closest(free.positions) < 3.0 <= _closest(spaced.positions)
    assert spaced.closest_distance == pytest.approx(_closest(spaced.positions))
    assert spaced.can_lift
    assert spaced.to_dict()["min_separation"] == 3.0 and free.to_dict()["min_separation"] is None
    assert spaced.to_dict()["closest_distance"] == pytest.approx(_closest(spaced.positions))
    # the refined table (cuts) and the tie-break table keep the conflicts
    assert spaced.problem.has_conflicts and not free.problem.has_conflicts
    if method == "milp":
        assert spaced.result.status is milpgrasp.Status.OPTIMAL
        assert spaced.margin <= free.margin + 1e-9


def test_min_separation_validation():
    for bad, kind, match in ((-1.0, ValueError, "`min_separation` must be >= 0"),
                             (float("inf"), ValueError, "`min_separation` must be finite"),
                             (float("nan"), ValueError, "min_separation"),
                             ("far", TypeError, "min_separation")):
        with pytest.raises(kind, match=match):
            towing.towing_problem("corners", 3, n_candidates=12, directions=1, min_separation=bad)
    with pytest.raises(ValueError, match="avoids the"):
        towing.plan("corners", 4, n_candidates=12, directions=1, min_separation=50.0)


def test_cli_tow_min_separation(tmp_path, capsys):
    js = tmp_path / "plan.json"
    rc = main(["tow", "--vehicles", "3", "--load", "0.3", "--candidates", "15", "--directions", "1",
               "--min-separation", "3.5", "--json", str(js)])
    out = capsys.readouterr().out
    assert rc == 0, out
    assert "(--min-separation 3.5)" in out
    data = json.loads(js.read_text())
    assert data["min_separation"] == 3.5 and data["plans"][0]["min_separation"] == 3.5
    assert _closest(np.array(data["plans"][0]["positions"])) >= 3.5
    assert main(["tow", "--min-separation", "-2", "--candidates", "10", "--directions", "1"]) == 2
    assert "`--min-separation` must be >= 0" in capsys.readouterr().err
    # degrees on the command line, and in its message (the API's check is in radians)
    assert main(["tow", "--min-elevation", "95"]) == 2
    assert "`--min-elevation` must be < 90.0, got 95.0" in capsys.readouterr().err


def test_one_time_limit_covers_every_refining_round():
    # a heavy load: the first set cannot lift it exactly, so the plan refines the table and
    # selects again; the rounds share the limit (each used to get the whole limit again)
    import time
    import warnings

    problem = towing.towing_problem("corners", 6, load=5, n_candidates=200)
    start = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", towing.LiftWarning)
        p = towing.plan_from_problem(problem, method="milp", time_limit=2.0)
    elapsed = time.perf_counter() - start
    assert p.result.status.value == "time_limit" and p.n_cuts >= 1  # it did refine
    assert elapsed < 2.0 + 1.2, elapsed  # two full rounds would take 4 s
