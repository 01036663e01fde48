import cvxpy as cp
import numpy as np
import pytest

from milpgrasp import Coulomb, Frictionless, PyramidFriction, SoftFinger, random_directions, sphere_directions
from milpgrasp.friction import FRICTION_MODELS, friction_model


def printed_coulomb_support(basis, dirs, mu):
    """Eq. (21) exactly as printed: zero unless y.G_perp > 0 (wrong, errata 1)."""
    p = np.einsum("jd,idm->jim", dirs, basis)
    axis = p[:, :, 0]
    return np.where(axis > 0, axis + mu * np.linalg.norm(p[:, :, 1:], axis=2), 0.0)


def conic_support(pairs, mu, torsional_mu=None):
    """h_W(y) by a conic solve: max y.G f s.t. ||f_par|| <= mu f_perp, f_perp <= 1 (or the soft-finger ellipse).

    `pairs` is a list of (y, G); one cvxpy problem with a separable objective holds all of them.
    """
    m = pairs[0][1].shape[1]
    forces = cp.Variable((len(pairs), m))
    cons = [forces[:, 0] <= 1]
    for i in range(len(pairs)):
        if torsional_mu is None:
            cons.append(cp.norm(forces[i, 1:]) <= mu * forces[i, 0])
        else:
            scale = np.concatenate([np.full(m - 2, 1.0 / mu), [1.0 / torsional_mu]])
            cons.append(cp.norm(cp.multiply(scale, forces[i, 1:])) <= forces[i, 0])
    c = np.array([G.T @ y for y, G in pairs])
    prob = cp.Problem(cp.Maximize(cp.sum(cp.multiply(c, forces))), cons)
    prob.solve(solver=cp.CLARABEL)
    assert prob.status == cp.OPTIMAL
    return np.einsum("im,im->i", c, forces.value)


def _random_bases(seed, n, dim=6, m=3):
    return np.random.default_rng(seed).normal(size=(n, dim, m))


@pytest.mark.parametrize("dim, m", [(6, 3), (3, 2)])
def test_coulomb_matches_a_conic_solve_where_the_printed_formula_fails(dim, m):
    mu = 0.8
    rng = np.random.default_rng(1)
    basis = _random_bases(2, 12, dim, m)
    dirs = random_directions(400, dim, rng=3)
    table = Coulomb(mu).support(basis, dirs)
    printed = printed_coulomb_support(basis, dirs, mu)
    axis = np.einsum("jd,id->ji", dirs, basis[:, :, 0])
    # directions the cone reaches although its axis does not: y.G_perp < 0 < h(y)
    tricky = np.argwhere((axis < 0) & (table > 0.05))
    assert len(tricky) >= 20
    easy = np.argwhere(axis > 0)
    negative = np.argwhere(table == 0)
    picks = np.vstack([tricky[rng.choice(len(tricky), 20, replace=False)],
                       easy[rng.choice(len(easy), 15, replace=False)],
                       negative[rng.choice(len(negative), 5, replace=False)]])
    exact = conic_support([(dirs[j], basis[i]) for j, i in picks], mu)
    got = table[picks[:, 0], picks[:, 1]]
    np.testing.assert_allclose(got, exact, atol=1e-6)
    # the printed eq. (21) gives 0 on every tricky pair, and is wrong there
    assert np.all(printed[tricky[:, 0], tricky[:, 1]] == 0)
    assert np.all(exact[:20] > 0.05)


def test_coulomb_special_cases():
    basis = _random_bases(4, 7)
    dirs = sphere_directions(2, 6)
    np.testing.assert_allclose(Coulomb(0.0).support(basis, dirs), Frictionless().support(basis, dirs))
    # planar: the cone is exactly the two edges G_perp +- mu G_1
    planar = _random_bases(5, 6, dim=3, m=2)
    d3 = sphere_directions(4, 3)
    edges = np.stack([planar[:, :, 0] + 0.4 * planar[:, :, 1], planar[:, :, 0] - 0.4 * planar[:, :, 1]], axis=1)
    expected = np.maximum(np.einsum("jd,ied->jie", d3, edges).max(axis=2), 0.0)
    np.testing.assert_allclose(Coulomb(0.4).support(planar, d3), expected, atol=1e-12)
    np.testing.assert_allclose(PyramidFriction(0.4, 5).support(planar, d3), expected, atol=1e-12)


@pytest.mark.parametrize("edges", [3, 4, 8])
def test_pyramids_bracket_the_cone(edges):
    basis = _random_bases(6, 25)
    dirs = sphere_directions(3, 6)
    inner = PyramidFriction(0.6, edges).support(basis, dirs)
    cone = Coulomb(0.6).support(basis, dirs)
    outer = PyramidFriction(0.6, edges, inscribed=False).support(basis, dirs)
    assert np.all(inner <= cone + 1e-12)
    assert np.all(cone <= outer + 1e-12)
    assert np.any(inner < cone - 1e-3) and np.any(cone < outer - 1e-3)


def test_pyramid_gap_shrinks_with_edges():
    basis = _random_bases(7, 10)
    dirs = sphere_directions(2, 6)
    gaps = [np.max(PyramidFriction(0.5, e, inscribed=False).support(basis, dirs)
                   - PyramidFriction(0.5, e).support(basis, dirs)) for e in (4, 8, 16, 32)]
    assert all(a > b for a, b in zip(gaps, gaps[1:]))


def test_pyramid_geometry():
    basis = np.eye(6)[None, :, :3]  # normal e_0, tangents e_1, e_2
    inner = PyramidFriction(0.5, 6).generators(basis)[0]
    outer = PyramidFriction(0.5, 6, inscribed=False).generators(basis)[0]
    assert inner.shape == (6, 6)
    np.testing.assert_allclose(inner[:, 0], 1.0)
    np.testing.assert_allclose(np.linalg.norm(inner[:, 1:3], axis=1), 0.5)  # edges on the cone
    # the circumscribed pyramid's faces touch the cone: edge midpoints have tangential norm mu
    mid = 0.5 * (outer + np.roll(outer, -1, axis=0))
    np.testing.assert_allclose(np.linalg.norm(mid[:, 1:3], axis=1), 0.5)
    assert PyramidFriction(0.5, 6, inscribed=False).edge_length == pytest.approx(0.5 / np.cos(np.pi / 6))
    # W = ConvexHull(0, generators): the support is the max over generators and 0
    b = _random_bases(8, 4)
    dirs = random_directions(200, 6, rng=0)
    gens = PyramidFriction(0.3, 5).generators(b)
    expected = np.maximum(np.einsum("jd,igd->jig", dirs, gens).max(axis=2), 0.0)
    np.testing.assert_allclose(PyramidFriction(0.3, 5).support(b, dirs), expected)
    np.testing.assert_allclose(Frictionless().generators(b)[:, 0, :], b[:, :, 0])


def test_soft_finger_matches_a_conic_solve():
    mu, tmu = 0.5, 0.2
    basis = _random_bases(9, 6, m=4)
    dirs = random_directions(30, 6, rng=4)
    table = SoftFinger(mu, tmu).support(basis, dirs)
    pairs = [(dirs[j], basis[i]) for j in range(0, 30, 3) for i in range(6)]
    exact = conic_support(pairs, mu, torsional_mu=tmu)
    got = np.array([table[j, i] for j in range(0, 30, 3) for i in range(6)])
    np.testing.assert_allclose(got, exact, atol=1e-6)
    assert np.any(got > 0) and np.any(got == 0)


def test_soft_finger_reductions():
    basis = _random_bases(10, 5, m=4)
    dirs = sphere_directions(2, 6)
    np.testing.assert_allclose(SoftFinger(0.4, 0.0).support(basis, dirs), Coulomb(0.4).support(basis[:, :, :3], dirs))
    # torsion enlarges the set
    assert np.all(SoftFinger(0.4, 0.3).support(basis, dirs) >= Coulomb(0.4).support(basis[:, :, :3], dirs) - 1e-12)


@pytest.mark.parametrize("model, m", [(Frictionless(), 1), (Coulomb(0.7), 3), (PyramidFriction(0.7, 4, False), 3),
                                      (SoftFinger(0.7, 0.3), 4)])
def test_radius_bounds_every_sampled_wrench(model, m):
    rng = np.random.default_rng(12)
    basis = rng.normal(size=(4, 6, m))
    # admissible forces: random points of the (outer) truncated cone / ellipse
    f = rng.normal(size=(5000, m))
    f[:, 0] = rng.uniform(0, 1, 5000)
    if m > 1:
        tang = f[:, 1:] / np.linalg.norm(f[:, 1:], axis=1, keepdims=True) * f[:, :1] * rng.uniform(0, 1, (5000, 1))
        scale = {"coulomb": 0.7, "pyramid": 0.7, "soft": np.array([0.7, 0.7, 0.3])}[model.name]
        f[:, 1:] = tang * scale
    wrenches = np.einsum("idm,sm->isd", basis, f)
    assert np.all(np.linalg.norm(wrenches, axis=2).max(axis=1) <= model.radius(basis) + 1e-12)


def test_columns_and_registry():
    assert Frictionless().columns(6) == 1 and Coulomb(0.3).columns(6) == 3 and Coulomb(0.3).columns(3) == 2
    assert SoftFinger().columns(6) == 4 and PyramidFriction(0.3).columns(6) == 3
    assert friction_model("none") == Frictionless()
    assert friction_model("Coulomb", mu=0.3) == Coulomb(0.3)
    assert friction_model("pyramid", mu=0.3, edges=6, inscribed=False) == PyramidFriction(0.3, 6, False)
    assert friction_model("soft", mu=0.3, torsional_mu=0.05) == SoftFinger(0.3, 0.05)
    model = Coulomb(0.2)
    assert friction_model(model) is model
    assert set(FRICTION_MODELS) >= {"none", "frictionless", "coulomb", "pyramid", "soft"}
    # frictionless takes generators directly and ignores extra columns
    b = _random_bases(3, 5)
    np.testing.assert_allclose(Frictionless().support(b[:, :, 0], 2), Frictionless().support(b, 2))


def test_coulomb_table_is_one_batched_product():
    basis = _random_bases(13, 100)
    dirs = sphere_directions(4, 6)
    table = Coulomb(0.5).support(basis, dirs)
    assert table.shape == (12288, 100)
    j, i = 4321, 57
    p = dirs[j] @ basis[i]
    assert table[j, i] == pytest.approx(max(0.0, p[0] + 0.5 * np.linalg.norm(p[1:])))


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: Coulomb(-0.1), r"`mu` must be >= 0"),
        (lambda: Coulomb(np.nan), r"`mu` must be finite"),
        (lambda: PyramidFriction(0.5, 2), r"`edges` must be >= 3"),
        (lambda: PyramidFriction(-1.0, 4), r"`mu` must be >= 0"),
        (lambda: SoftFinger(0.5, -0.1), r"`torsional_mu` must be >= 0"),
        (lambda: Coulomb(0.5).support(np.ones((3, 6, 1)), 2), r"`basis` for Coulomb must have >= 2 columns"),
        (lambda: SoftFinger().support(np.ones((3, 6, 2)), 2), r"`basis` for SoftFinger must have >= 3 columns"),
        (lambda: PyramidFriction(0.5).support(np.ones((3, 6, 4)), 2), r"`basis` for PyramidFriction must have 2..3 columns"),
        (lambda: Coulomb(0.5).support(np.ones((3, 1, 3)), 2), r"`basis` must have dim >= 2"),
        (lambda: Coulomb(0.5).support(np.ones(3), 2), r"`basis` must be a 2-D or 3-D array"),
        (lambda: Coulomb(0.5).support(np.full((3, 6, 3), np.nan), 2), r"`basis` must contain only finite values"),
        (lambda: Coulomb(0.5).support(np.ones((3, 6, 3)), np.ones((5, 3))), r"`directions` must have shape \(\*, 6\)"),
        (lambda: Coulomb(0.5).support(np.ones((3, 6, 3)), 0), r"`directions` as a grid resolution must be >= 1"),
        (lambda: friction_model("viscous"), r"`name` must be one of 'frictionless', 'none', 'coulomb'"),
        (lambda: Coulomb(0.5).columns(1), r"`dim` must be >= 2"),
    ],
)
def test_bad_input(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_wrong_kinds():
    with pytest.raises(TypeError, match=r"`inscribed` must be True or False"):
        PyramidFriction(0.5, 4, inscribed="yes")
    with pytest.raises(TypeError, match=r"`edges` must be an integer"):
        PyramidFriction(0.5, 4.5)
    with pytest.raises(TypeError, match=r"`name` must be a friction model name"):
        friction_model(3)


# -- what each model tells the oracle (FrictionModel.wrench_sets) ---------------------------------
def _support_of_description(desc, dirs):
    from milpgrasp.friction import ConeSets, PolytopeSets

    if isinstance(desc, PolytopeSets):
        return np.maximum(np.einsum("jd,igd->jig", dirs, desc.vertices).max(axis=2), 0.0)
    assert isinstance(desc, ConeSets)
    proj = np.einsum("jd,idq->jiq", dirs, desc.tangential)
    return np.maximum(dirs @ desc.axis.T + np.linalg.norm(proj, axis=2), 0.0)


@pytest.mark.parametrize("model, m", [(Frictionless(), 1), (Coulomb(0.4), 3), (PyramidFriction(0.5, 7), 3),
                                      (SoftFinger(0.5, 0.2), 4), (Coulomb(0.3), 5)])
def test_wrench_sets_describe_the_support(model, m):
    basis = _random_bases(21, 5, m=m)
    dirs = random_directions(200, 6, rng=2)
    desc = model.wrench_sets(basis)
    np.testing.assert_allclose(_support_of_description(desc, dirs), model.support(basis, dirs), atol=1e-12)


def test_cone_description_matches_a_conic_solve():
    basis = _random_bases(23, 4, m=4)
    dirs = random_directions(6, 6, rng=5)
    desc = SoftFinger(0.5, 0.2).wrench_sets(basis)
    pairs = [(dirs[j], basis[i]) for j in range(6) for i in range(4)]
    exact = conic_support(pairs, 0.5, torsional_mu=0.2)
    got = _support_of_description(desc, dirs).ravel()
    np.testing.assert_allclose(got, exact, atol=1e-6)


def test_a_model_without_a_description_is_refused_by_the_oracle():
    from milpgrasp.friction import FrictionModel
    from milpgrasp.oracle import set_true_quality

    class Bare(FrictionModel):
        name = "bare"
        min_columns = 2

        def _support(self, b, dirs):
            return Coulomb(0.3)._support(b, dirs)

    with pytest.raises(TypeError, match="does not describe its wrench sets"):
        set_true_quality(_random_bases(1, 3), friction=Bare(), center=np.zeros(6))


def test_friction_coefficients_and_edges_have_a_numerical_range():
    """mu beyond 1e4 (its squares overflowed at 1e155, and a pyramid lost force closure there, reported
    exact) and more than 1,024 pyramid edges (30,000 ran out of memory in the critical friction) are refused
    by name; the largest taken still gives finite wrench sets."""
    from milpgrasp.friction import EDGES_MAX, MU_MAX, Coulomb, PyramidFriction, SoftFinger

    for make in (Coulomb, PyramidFriction, SoftFinger):
        with pytest.raises(ValueError, match=r"`mu` must be <= 10000"):
            make(mu=1e5)
        assert make(mu=MU_MAX).mu == MU_MAX
    with pytest.raises(ValueError, match=r"`edges` must be <= 1024"):
        PyramidFriction(0.5, edges=EDGES_MAX + 1)
    basis = np.random.default_rng(0).normal(size=(3, 6, 3))
    assert np.isfinite(PyramidFriction(MU_MAX, edges=EDGES_MAX).generators(basis)).all()
