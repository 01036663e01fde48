"""Candidate contacts and SelectionProblem.from_contacts: frames, sampling schemes, wrench bases,
normalisation, gravity, exact re-evaluation and bad input."""

import numpy as np
import pytest
import trimesh
from matplotlib.path import Path as MplPath

import milpgrasp as mg
from milpgrasp import (
    ContactSet,
    Coulomb,
    Frictionless,
    PyramidFriction,
    SelectionProblem,
    SoftFinger,
    load_object,
    planar_object,
    quality,
    sample_contacts,
    solve,
)
from milpgrasp.objects import mesh_object
from milpgrasp.report import exact_quality


@pytest.fixture(scope="module")
def brain():
    return load_object("brain")


@pytest.fixture(scope="module")
def brain_contacts(brain):
    return sample_contacts(brain, 60, rng=3)


def _frames_ok(c):
    frame = np.concatenate([c.tangents, c.normals[:, None, :]], axis=1)
    gram = np.einsum("nij,nkj->nik", frame, frame)
    np.testing.assert_allclose(gram, np.broadcast_to(np.eye(c.dim), gram.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(frame), 1.0, atol=1e-12)


def _winding_number(mesh, points):
    """Generalised winding number (Van Oosterom-Strackee solid angles): 1 inside, 0 outside."""
    tri = np.asarray(mesh.triangles)[None, :, :, :] - points[:, None, None, :]
    a, b, c = tri[:, :, 0], tri[:, :, 1], tri[:, :, 2]
    la, lb, lc = (np.linalg.norm(x, axis=2) for x in (a, b, c))
    num = np.einsum("pfi,pfi->pf", a, np.cross(b, c))
    den = la * lb * lc + np.einsum("pfi,pfi->pf", a, b) * lc + np.einsum("pfi,pfi->pf", b, c) * la \
        + np.einsum("pfi,pfi->pf", c, a) * lb
    return (2 * np.arctan2(num, den)).sum(axis=1) / (4 * np.pi)


# -- sampling -----------------------------------------------------------------------------
def test_faces_scheme_picks_distinct_face_centres_with_inward_normals(brain):
    c = sample_contacts(brain, 100, rng=11)
    assert len(c) == 100 and c.dim == 3 and c.wrench_dim == 6 and c.name == "brain"
    assert len(np.unique(c.face_ids)) == 100 and np.all(np.diff(c.face_ids) > 0)
    np.testing.assert_allclose(c.points, brain.mesh.triangles_center[c.face_ids])
    np.testing.assert_allclose(c.normals, -brain.mesh.face_normals[c.face_ids])
    np.testing.assert_array_equal(c.center_of_mass, brain.center_of_mass)
    # inward: a small step along the normal enters the solid (winding number 1), a step back leaves it
    np.testing.assert_allclose(_winding_number(brain.mesh, c.points + 1e-3 * c.normals), 1.0, atol=1e-6)
    np.testing.assert_allclose(_winding_number(brain.mesh, c.points - 1e-3 * c.normals), 0.0, atol=1e-6)
    _frames_ok(c)


def test_sampling_is_deterministic_per_seed(brain):
    a, b = sample_contacts(brain, 30, rng=5), sample_contacts(brain, 30, rng=5)
    np.testing.assert_array_equal(a.points, b.points)
    assert not np.array_equal(a.face_ids, sample_contacts(brain, 30, rng=6).face_ids)
    s1 = sample_contacts(brain, 30, scheme="surface", rng=np.random.default_rng(2))
    s2 = sample_contacts(brain, 30, scheme="surface", rng=2)
    np.testing.assert_array_equal(s1.points, s2.points)


def test_faces_uniform_over_faces_surface_uniform_over_area():
    # a cylinder: many thin side faces, few large fan faces on the caps
    z = np.linspace(0, 1, 41)
    profile = np.vstack([[0.0, 0.0], np.column_stack([np.ones_like(z), z]), [0.0, 1.0]])
    cyl = trimesh.creation.revolve(profile, sections=32)
    obj = mesh_object(cyl.vertices, cyl.faces)
    areas = obj.face_areas
    side = np.abs(obj.inward_normals[:, 2]) < 0.5
    n_trials = 400
    rng = np.random.default_rng(0)
    faces_hits = surface_hits = 0
    for _ in range(n_trials // 40):
        faces_hits += side[sample_contacts(obj, 40, scheme="faces", rng=rng).face_ids].sum()
        surface_hits += side[sample_contacts(obj, 40, scheme="surface", rng=rng).face_ids].sum()
    p_count = side.mean()
    p_area = areas[side].sum() / areas.sum()
    assert abs(p_count - p_area) > 0.2  # the two schemes must be distinguishable here
    for hits, p in ((faces_hits, p_count), (surface_hits, p_area)):
        sd = np.sqrt(n_trials * p * (1 - p))
        assert abs(hits - n_trials * p) < 5 * sd


def test_surface_points_lie_on_their_faces(brain):
    c = sample_contacts(brain, 200, scheme="surface", rng=1)
    tri = brain.mesh.triangles[c.face_ids]
    bary = trimesh.triangles.points_to_barycentric(tri, c.points)
    assert np.all(bary > -1e-9) and np.allclose(bary.sum(axis=1), 1.0)
    np.testing.assert_allclose(c.normals, -brain.mesh.face_normals[c.face_ids])
    # more candidates than faces are fine for this scheme
    tet = mesh_object(np.eye(4)[:, :3], np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]))
    assert len(sample_contacts(tet, 50, scheme="surface")) == 50


@pytest.mark.parametrize("scheme", ["faces", "surface"])
def test_planar_contacts_on_edges_with_inward_normals(scheme):
    poly = planar_object([[0, 0], [4, 0], [4, 1], [1, 1], [1, 3], [0, 3]])
    c = sample_contacts(poly, 50, scheme=scheme, rng=2)
    assert c.dim == 2 and c.wrench_dim == 3 and len(c) == 50
    a, b = poly.polygon[c.face_ids], np.roll(poly.polygon, -1, axis=0)[c.face_ids]
    cross = (b - a)[:, 0] * (c.points - a)[:, 1] - (b - a)[:, 1] * (c.points - a)[:, 0]
    np.testing.assert_allclose(cross, 0.0, atol=1e-12)  # on the edge's line
    t = np.einsum("ij,ij->i", c.points - a, b - a) / np.einsum("ij,ij->i", b - a, b - a)
    assert np.all((t > 0) & (t < 1))  # strictly inside the edge, off the corners
    assert MplPath(poly.polygon).contains_points(c.points + 1e-3 * c.normals).all()
    _frames_ok(c)
    if scheme == "faces":  # evenly spaced along the perimeter
        perimeter = poly.face_areas.sum()
        s = np.concatenate([[0], np.cumsum(poly.face_areas)])[c.face_ids] + t * poly.face_areas[c.face_ids]
        np.testing.assert_allclose(np.diff(s), perimeter / 50, atol=1e-9)


# -- ContactSet from user arrays -------------------------------------------------------------
def test_contact_set_from_arrays_normalises_and_builds_frames():
    rng = np.random.default_rng(4)
    n = rng.normal(size=(20, 3))
    c = ContactSet(rng.normal(size=(20, 3)), 3.0 * n)
    np.testing.assert_allclose(c.normals, n / np.linalg.norm(n, axis=1, keepdims=True))
    _frames_ok(c)
    assert (c.face_ids == -1).all() and c.center_of_mass is None
    # axis-aligned normals (the helper axis must avoid them)
    _frames_ok(ContactSet(np.zeros((6, 3)), np.vstack([np.eye(3), -np.eye(3)])))
    c2 = ContactSet(np.zeros((2, 2)), [[0, 1], [1, 0]])
    np.testing.assert_allclose(c2.tangents[:, 0], [[1, 0], [0, -1]])
    sub = c.subset([3, 1])
    np.testing.assert_array_equal(sub.points, c.points[[3, 1]])
    with pytest.raises(ValueError):
        c.points[0, 0] = 1.0


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(points=np.zeros((2, 4)), normals=np.ones((2, 4))), "`points` must have 2 or 3 columns"),
        (dict(points=np.zeros((0, 3)), normals=np.zeros((0, 3))), "`points` must hold at least one contact"),
        (dict(points=np.zeros((2, 3)), normals=np.ones((3, 3))), "`normals` must have shape \\(2, 3\\)"),
        (dict(points=np.zeros((2, 3)), normals=[[0, 0, 1], [0, 0, 0]]), "`normals` must be nonzero vectors; row 1"),
        (dict(points=[[0, 0, np.nan]], normals=[[0, 0, 1]]), "`points` must contain only finite"),
        (dict(points=np.zeros((1, 3)), normals=[[0, 0, 1]], tangents=[[[1, 0, 0], [1, 0, 0]]]),
         "`tangents` must be unit vectors orthogonal"),
        (dict(points=np.zeros((1, 3)), normals=[[0, 0, 1]], tangents=[[[0, 1, 0], [1, 0, 0]]]),
         "`tangents` must form a right-handed frame"),
        (dict(points=np.zeros((2, 3)), normals=np.ones((2, 3)), face_ids=[1]), "`face_ids` must be an integer array of shape \\(2,\\)"),
        (dict(points=np.zeros((1, 3)), normals=[[0, 0, 1]], center_of_mass=[0, 0]), "`center_of_mass` must have shape \\(3,\\)"),
    ],
)
def test_contact_set_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ContactSet(**kwargs)


@pytest.mark.parametrize(
    "args, kwargs, exc, match",
    [
        ((), dict(n_candidates=0), ValueError, "`n_candidates` must be >= 1"),
        ((), dict(n_candidates=6000), ValueError, r"`n_candidates` must be <= the number of faces of 'brain' \(5120\)"),
        ((), dict(scheme="volume"), ValueError, "`scheme` must be one of 'faces', 'surface'"),
        ((), dict(n_candidates=2.5), TypeError, "`n_candidates` must be an integer"),
        ((), dict(rng=-1), ValueError, "`rng` must be a non-negative seed"),
    ],
)
def test_sample_contacts_bad_input(brain, args, kwargs, exc, match):
    with pytest.raises(exc, match=match):
        sample_contacts(brain, *args, **kwargs)


def test_sample_contacts_needs_an_object():
    with pytest.raises(TypeError, match="`obj` must be a RigidObject"):
        sample_contacts(np.zeros((3, 3)))


# -- from_contacts: wrench bases ----------------------------------------------------------------
def test_wrench_bases_by_hand():
    p, n = np.array([[1.0, 2.0, 3.0]]), np.array([[0.0, 0.0, -1.0]])
    com = np.array([0.0, 1.0, 0.0])
    c = ContactSet(np.vstack([p, -p, [[0, 0, 2]], [[2, 0, 0]], [[0, 3, 0]], [[0, -1, 0]], [[1, 1, 1]]]),
                   np.vstack([n, -n, [[0, 0, -1]], [[-1, 0, 0]], [[0, -1, 0]], [[0, 1, 0]], [[-1, -1, -1]]]),
                   center_of_mass=com)
    prob = SelectionProblem.from_contacts(c, 2, friction=SoftFinger(0.5, 0.1), resolution=1, normalize=False)
    raw = prob.geometry.raw_bases
    assert raw.shape == (7, 6, 4)
    r = p[0] - com
    np.testing.assert_allclose(raw[0, :, 0], np.concatenate([n[0], np.cross(r, n[0])]))
    t1, t2 = c.tangents[0]
    np.testing.assert_allclose(raw[0, :, 1], np.concatenate([t1, np.cross(r, t1)]))
    np.testing.assert_allclose(raw[0, :, 2], np.concatenate([t2, np.cross(r, t2)]))
    np.testing.assert_allclose(raw[0, :, 3], np.concatenate([np.zeros(3), n[0]]))
    np.testing.assert_array_equal(prob.geometry.bases, raw)  # A = I without normalisation
    assert SelectionProblem.from_contacts(c, 2, resolution=1, normalize=False).geometry.bases.shape == (7, 6, 1)
    coulomb = SelectionProblem.from_contacts(c, 2, friction=Coulomb(0.3), resolution=1, normalize=False)
    assert coulomb.geometry.bases.shape == (7, 6, 3)


def test_planar_wrench_bases_by_hand():
    sq = planar_object([[0, 0], [2, 0], [2, 2], [0, 2]])
    c = ContactSet([[2, 0.5], [1, 2], [0, 1.5], [0.5, 0]], [[-1, 0], [0, -1], [1, 0], [0, 1]],
                   center_of_mass=sq.center_of_mass)
    prob = SelectionProblem.from_contacts(c, 4, friction=Coulomb(0.4), resolution=4)
    raw = prob.geometry.raw_bases
    assert raw.shape == (4, 3, 2)
    # contact 0 at (2, 0.5): r = (1, -0.5), f = (-1, 0): torque = r_x f_y - r_y f_x = -0.5
    np.testing.assert_allclose(raw[0, :, 0], [-1, 0, -0.5])
    # tangent (n_y, -n_x) = (0, 1): torque = 1 * 1 - (-0.5) * 0 = 1
    np.testing.assert_allclose(raw[0, :, 1], [0, 1, 1.0])
    assert prob.n_directions == 2 * 3 * 4**2
    with pytest.raises(ValueError, match="SoftFinger needs spatial"):
        SelectionProblem.from_contacts(c, 2, friction=SoftFinger())


# -- from_contacts reproduces quality() -------------------------------------------------------------
@pytest.mark.parametrize("metric", ["qinf", "q1"])
def test_frictionless_table_reproduces_sampled_quality(brain_contacts, metric):
    prob = SelectionProblem.from_contacts(brain_contacts, 8, metric=metric, gravity=0.7)
    geo = prob.geometry
    rng = np.random.default_rng(9)
    for _ in range(5):
        sel = np.sort(rng.choice(len(brain_contacts), 8, replace=False))
        want = quality(geo.wrenches[sel], metric, center=geo.center, directions=3, exact=False)
        assert prob.quality(sel) == pytest.approx(want, abs=1e-12)
        exact = exact_quality(prob, sel)
        assert exact == pytest.approx(quality(geo.wrenches[sel], metric, center=geo.center, exact=True), abs=1e-12)
        lower, upper = prob.certified_interval(sel)
        assert lower - 1e-9 <= exact <= upper + 1e-9
    assert geo.wrenches.shape == (60, 6) and geo.dim == 6
    # the stored Lipschitz constant bounds ||x - x_c|| over every k-subset's wrench set
    assert geo.lipschitz == geo.lipschitz_for(8, metric)
    from milpgrasp.metrics import lipschitz_bound

    for _ in range(5):
        sel = rng.choice(len(brain_contacts), 8, replace=False)
        assert lipschitz_bound(geo.wrenches[sel], metric, center=geo.center) <= geo.lipschitz + 1e-12
    np.testing.assert_allclose(prob.offset, geo.directions @ geo.center)


def test_friction_tables_match_the_models(brain_contacts):
    for friction in (Coulomb(0.4), PyramidFriction(0.4, 5), SoftFinger(0.4, 0.05)):
        prob = SelectionProblem.from_contacts(brain_contacts, 6, friction=friction, resolution=2)
        geo = prob.geometry
        np.testing.assert_allclose(geo.bases, np.einsum("ab,kbm->kam", geo.transform, geo.raw_bases), atol=1e-12)
        np.testing.assert_allclose(prob.support, friction.support(geo.bases, geo.directions))
        # the normalisation is the ellipsoid of the contacts' normal wrenches: all inside, some on it
        r = np.linalg.norm((geo.raw_bases[:, :, 0] - geo.ellipsoid_center) @ geo.transform.T, axis=1)
        assert r.max() == pytest.approx(1.0, abs=1e-9) and (r > 1 - 1e-3).sum() >= 7
    # friction never lowers the table: the frictionless set is inside each cone
    base = SelectionProblem.from_contacts(brain_contacts, 6, resolution=2)
    cone = SelectionProblem.from_contacts(brain_contacts, 6, friction="coulomb", resolution=2)
    assert np.all(cone.support >= base.support - 1e-12)


def test_exact_quality_pyramid_q1_and_refusal_for_cones(brain_contacts):
    prob = SelectionProblem.from_contacts(brain_contacts, 6, metric="q1", friction=PyramidFriction(0.3, 4))
    sel = solve(prob, "saturate").selected
    exact = exact_quality(prob, sel)
    assert 0 <= exact <= prob.quality(sel) + 1e-12
    lower, _ = prob.certified_interval(sel)
    assert exact >= lower - 1e-9
    cone = SelectionProblem.from_contacts(brain_contacts, 6, friction=Coulomb(0.3))
    with pytest.raises(ValueError, match="`exact_quality` is available for frictionless contacts"):
        exact_quality(cone, sel)
    table_only = SelectionProblem.from_table(prob.support, 6)
    with pytest.raises(ValueError, match="needs a problem built by SelectionProblem.from_contacts"):
        exact_quality(table_only, sel)
    with pytest.raises(TypeError, match="`problem` must be a SelectionProblem"):
        exact_quality(prob.support, sel)
    assert mg.exact_quality is exact_quality  # the package's name for it


# -- invariance under rigid motions, and the natural norm's scale invariance ----------------------------
def _rot(a, b, c):
    def rx(t):
        return np.array([[1, 0, 0], [0, np.cos(t), -np.sin(t)], [0, np.sin(t), np.cos(t)]])

    def rz(t):
        return np.array([[np.cos(t), -np.sin(t), 0], [np.sin(t), np.cos(t), 0], [0, 0, 1]])

    return rz(a) @ rx(b) @ rz(c)


def test_rigid_motion_leaves_quality_of_the_same_contacts_unchanged():
    obj = load_object("shark")
    rot, shift = _rot(0.4, 1.1, -0.3), np.array([10.0, -3.0, 7.5])
    moved = obj.transformed(rot, shift)
    c0, c1 = sample_contacts(obj, 40, rng=8), sample_contacts(moved, 40, rng=8)
    np.testing.assert_array_equal(c0.face_ids, c1.face_ids)
    for metric in ("qinf", "q1"):
        p0 = SelectionProblem.from_contacts(c0, 7, metric=metric)
        p1 = SelectionProblem.from_contacts(c1, 7, metric=metric)
        sel = solve(p0, "saturate").selected
        assert exact_quality(p1, sel) == pytest.approx(exact_quality(p0, sel), rel=1e-6)
        # the direction grid is fixed in space, so sampled values agree within the certified width
        for p in (p0, p1):
            lower, upper = p.certified_interval(sel)
            assert lower - 1e-9 <= exact_quality(p0, sel) <= upper + 1e-9


def test_normalisation_makes_quality_independent_of_units():
    obj = load_object("vase")
    c = sample_contacts(obj, 40, rng=1)
    big = ContactSet(1000.0 * c.points, c.normals, c.tangents, c.face_ids, center_of_mass=1000.0 * c.center_of_mass)
    sel = solve(SelectionProblem.from_contacts(c, 7), "saturate").selected
    same = [exact_quality(SelectionProblem.from_contacts(x, 7), sel) for x in (c, big)]
    assert same[0] == pytest.approx(same[1], rel=1e-6)
    raw = [exact_quality(SelectionProblem.from_contacts(x, 7, normalize=False), sel) for x in (c, big)]
    assert raw[0] != pytest.approx(raw[1], rel=1e-2)
    assert SelectionProblem.from_contacts(c, 7, normalize=False).geometry.transform.tolist() == np.eye(6).tolist()


@pytest.mark.parametrize("scale", [1e-12, 1e-9, 1e-7, 1e-3, 1e3, 1e6, 1e7, 1e12, 1e20, 1e30])
def test_the_natural_norm_is_the_same_in_any_unit_of_length(scale):
    """The same contacts in another unit are accepted alike and give the same norm, hence the same true quality
    of every set: the spread test and the ellipsoid fit take the torques over the contacts' reach (a plate in
    micrometres was refused as "every normal meets one point or axis", and a box 3e7 units across got a norm
    whose qualities were up to 3% off). At 1e12 units and more the mesh was refused as zero-area (trimesh's
    vertex merge rounds to integers at 1e-8) and the norm's polar factor came from an SVD that lost the
    torques (a tetrahedron 1e16 across had half its quality); at 1e-9 units the merge took every vertex."""
    plate = np.array([[0, 0], [4, 0], [4, 1], [2, 1], [2, 3], [0, 3]], float)
    box = trimesh.creation.box(extents=[1, 2, 3])
    for make, k in ((lambda s: planar_object(plate * s), 4), (lambda s: mesh_object(box.vertices * s, box.faces), 7)):
        values = []
        for s in (1.0, scale):
            c = sample_contacts(make(s), 12, scheme="surface", rng=0)
            problem = SelectionProblem.from_contacts(c, k, resolution=2)
            values.append([exact_quality(problem, list(range(i, i + k))) for i in range(12 - k + 1)])
        assert max(values[0]) > 0.0
        np.testing.assert_allclose(values[1], values[0], rtol=1e-7, atol=1e-12)


def test_pyramid_frames_and_quality_are_the_same_for_a_mesh_at_any_scale():
    """A torus's normals tie (|n_y| = |n_z| to rounding) on many faces: the tangent frames, hence the
    pyramids and their Q1, are the same for the mesh scaled by 1000 and moved (11 of 2,048 frames turned
    before, and four-finger Q1 moved by up to 78%), and a 1e-15 change of one such normal keeps its frame."""
    base = trimesh.creation.torus(1.0, 0.3)
    small = mesh_object(base.vertices, base.faces)
    big = mesh_object(base.vertices * 1000.0 + [5.0e3, -2.0e3, 1.0e3], base.faces)
    cs = [sample_contacts(o, o.n_faces, rng=0) for o in (small, big)]
    np.testing.assert_allclose(cs[0].normals, cs[1].normals, atol=1e-12)
    np.testing.assert_allclose(cs[0].tangents, cs[1].tangents, atol=1e-9)
    tied = np.flatnonzero(np.abs(np.abs(cs[0].normals[:, 1]) - np.abs(cs[0].normals[:, 2])) < 1e-12)
    assert len(tied) > 10
    n = cs[0].normals[tied[:1]].copy()
    for j in (1, 2):
        nudged = n.copy()
        nudged[0, j] *= 1.0 + 1e-15
        np.testing.assert_allclose(ContactSet(np.zeros((1, 3)), nudged).tangents, cs[0].tangents[tied[:1]], atol=1e-9)
    rng = np.random.default_rng(1)  # 300 four-finger grasps, each with a tied contact
    picks = np.array([np.r_[rng.choice(tied), rng.choice(small.n_faces, 3, replace=False)] for _ in range(300)])
    scores = [mg.score_grasps(c.points[picks], -c.normals[picks], friction=PyramidFriction(0.5, 4), obj=o)
              for c, o in zip(cs, (small, big))]  # (outward normals)
    assert scores[0].force_closure.sum() >= 20
    np.testing.assert_allclose(scores[0].quality, scores[1].quality, rtol=1e-6, atol=1e-12)


# -- gravity and disturbances ----------------------------------------------------------------------------
def test_gravity_shifts_the_centre_to_the_supporting_wrench(brain_contacts):
    prob = SelectionProblem.from_contacts(brain_contacts, 8, gravity=2.0)
    geo = prob.geometry
    np.testing.assert_allclose(geo.gravity_wrench, [0, 0, -2.0, 0, 0, 0])
    np.testing.assert_allclose(geo.required_wrench, [0, 0, 2.0, 0, 0, 0])  # the contacts push up
    np.testing.assert_allclose(geo.center, geo.transform @ [0, 0, 2.0, 0, 0, 0])
    vec = SelectionProblem.from_contacts(brain_contacts, 8, gravity=[0.0, 0.0, -2.0])
    np.testing.assert_allclose(vec.offset, prob.offset)
    none = SelectionProblem.from_contacts(brain_contacts, 8, friction=Frictionless())
    np.testing.assert_allclose(none.offset, 0.0)
    np.testing.assert_allclose(none.support, prob.support)  # gravity only moves the centre


def test_heavier_gravity_moves_the_contacts_under_the_object(brain):
    """The paper's Figure 4: with a heavy weight the chosen contacts gather underneath and push up."""
    c = sample_contacts(brain, 100, rng=0)
    up = []
    for g in (0.0, 2.0, 5.0):
        prob = SelectionProblem.from_contacts(c, 11, gravity=g)
        sel = solve(prob, "saturate+polish").selected
        up.append(c.normals[sel, 2].mean())
    assert up[0] < up[1] < up[2]
    assert up[2] - up[0] > 0.5 and up[2] > 0.5


def test_disturbances_define_norm_and_centre(brain_contacts):
    rng = np.random.default_rng(1)
    load = np.array([0.0, 0.0, -1.5, 0.1, 0.0, 0.0])
    ball = rng.normal(size=(200, 6))
    dist = load + 0.3 * ball / np.linalg.norm(ball, axis=1, keepdims=True)
    prob = SelectionProblem.from_contacts(brain_contacts, 8, disturbances=dist)
    geo = prob.geometry
    # the applied loads are enclosed by the ellipsoid; the contacts must supply their opposite
    assert np.all(np.linalg.norm((dist - (-geo.required_wrench)) @ geo.transform.T, axis=1) <= 1 + 1e-6)
    np.testing.assert_allclose(geo.required_wrench, -load, atol=0.1)
    # a symmetric disturbance set has its centre at the origin
    sym = SelectionProblem.from_contacts(brain_contacts, 8, disturbances=np.vstack([np.eye(6), -np.eye(6)]))
    np.testing.assert_allclose(sym.geometry.center, 0.0, atol=1e-6)
    np.testing.assert_allclose(sym.geometry.transform, np.eye(6), atol=1e-4)


# -- bad input -------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "kwargs, exc, match",
    [
        (dict(k=0), ValueError, "`k` must be >= 1"),
        (dict(k=61), ValueError, r"`k` must be <= the number of candidate contacts \(60\), got 61"),
        (dict(k=5, metric="q2"), ValueError, "`metric` must be one of"),
        (dict(k=5, disturbances=np.zeros((10, 3))), ValueError,
         r"`disturbances` must be wrenches of dimension 6 \(fx, fy, fz, tx, ty, tz\), got shape \(10, 3\)"),
        (dict(k=5, disturbances=np.ones((4, 6))), ValueError, "`disturbances` define no ellipsoid"),
        (dict(k=5, gravity=-1.0), ValueError, "`gravity` must be >= 0"),
        (dict(k=5, gravity=[0, 1]), ValueError, r"`gravity` must have shape \(3,\)"),
        (dict(k=5, resolution=0), ValueError, "`resolution` must be >= 1"),
        (dict(k=5, resolution=12), ValueError,
         r"`resolution`=12 \(2985984 directions in 6-D\) needs about \d+(\.\d+)? GB for the support table of 60 candidates, above the limit of 1\.07 GB"),
        (dict(k=5, max_table_bytes=10_000), ValueError, r"needs about \d+(\.\d+)? MB .*limit of 10 kB \(`max_table_bytes`\)"),
        (dict(k=5, directions=np.zeros((3, 5))), ValueError, r"`directions` must have shape \(\*, 6\)"),
        (dict(k=5, friction=Coulomb(0.5), center_of_mass=[0, 0]), ValueError, r"`center_of_mass` must have shape \(3,\)"),
        (dict(k=5, friction="sticky"), ValueError, "must be one of 'frictionless'"),
    ],
)
def test_from_contacts_bad_input(brain_contacts, kwargs, exc, match):
    with pytest.raises(exc, match=match):
        SelectionProblem.from_contacts(brain_contacts, **kwargs)


def test_negative_mu_and_missing_com_and_wrong_type():
    with pytest.raises(ValueError, match="`mu` must be >= 0"):
        Coulomb(-0.1)
    with pytest.raises(ValueError, match="`center_of_mass` is required"):
        SelectionProblem.from_contacts(ContactSet(np.eye(3), -np.eye(3)), 1)
    with pytest.raises(TypeError, match="`contacts` must be a ContactSet"):
        SelectionProblem.from_contacts(np.eye(3), 1)


def test_frictional_contacts_whose_normal_wrenches_are_flat_are_normed_by_their_friction_boxes(tmp_path):
    """A ball, and a cone read from a float32 PLY, whose normals all meet the centre or the axis:
    their normal wrenches span no torque about it (the ball none at all), while frictional contacts
    can. The norm is then fitted to each contact's friction box (normal +- mu tangential, +-
    torsional_mu torsion): well conditioned, where the cone's had an entry of 1.3e7 (its spread
    there was float32 rounding) and HiGHS's MILP answered a table of entries from 1e-1 to 1e7 with
    a bound below its own set's value. Contacts whose normals do span keep the normals' ellipsoid."""
    from milpgrasp.instances import problem_from_model
    from milpgrasp.problem_geometry import NORMALS_SPREAD, _fitted_wrenches

    u = np.random.default_rng(0).normal(size=(30, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    ball = ContactSet(u, -u, center_of_mass=np.zeros(3))
    for friction in ("coulomb", "pyramid", "soft"):
        geometry = SelectionProblem.from_contacts(ball, 3, friction=friction, resolution=2).geometry
        assert np.linalg.cond(geometry.transform) < 1e3, friction
    path = tmp_path / "cone.ply"
    trimesh.creation.cone(radius=1.0, height=2.0, sections=20).export(path)
    problem = problem_from_model(path, k=3, n_candidates=20, friction="pyramid", edges=16)
    normals = np.asarray(problem.geometry.raw_bases)[:, :, 0]
    sing = np.linalg.svd(normals - normals.mean(axis=0), compute_uv=False)
    assert sing[-1] < NORMALS_SPREAD * sing[0]  # (the case: flat up to rounding)
    assert np.abs(problem.geometry.transform).max() < 1e2
    with pytest.raises(ValueError, match=r"least spread is \d\.\de-08 of their largest.*choose a friction model"):
        problem_from_model(path, k=3, n_candidates=20)  # (frictionless: it was a norm of entry 1.3e7)
    milp, bnb = solve(problem, "milp"), solve(problem, "bnb")
    assert milp.status is bnb.status is mg.Status.OPTIMAL
    assert milp.margin == pytest.approx(bnb.margin, rel=1e-3)
    # the vase's normals span: its norm is theirs, as before
    vase = problem_from_model("vase", k=4, friction="coulomb").geometry
    raw = np.asarray(vase.raw_bases)
    assert _fitted_wrenches(raw, vase.friction).shape == raw[:, :, 0].shape  # (the normals, no corners)
    fitted = mg.min_volume_ellipsoid(raw[:, :, 0])[0]
    assert np.allclose(vase.transform, fitted)


def test_contacts_whose_wrenches_are_flat_get_a_clear_error():
    # on a sphere every normal passes through the centre: no torque, a 3-D set of wrenches
    u = np.random.default_rng(0).normal(size=(30, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    c = ContactSet(u, -u, center_of_mass=np.zeros(3))
    with pytest.raises(ValueError, match="normal wrenches of `contacts` do not span the wrench space"):
        SelectionProblem.from_contacts(c, 7)
    prob = SelectionProblem.from_contacts(c, 7, normalize=False, resolution=2)
    sel = solve(prob, "saturate", directions="grid").selected
    # no torque, no force closure: exactly 0, though the cell-centred grid (no pure-torque direction)
    # samples a positive value; the certified interval brackets the truth
    assert exact_quality(prob, sel) == 0.0 and prob.quality(sel) > 0
    assert prob.certified_interval(sel)[0] == 0.0


def test_surface_scheme_is_trimesh_sample_surface_with_the_seed():
    import trimesh.sample

    from milpgrasp import load_object

    obj = load_object("vase")
    c = sample_contacts(obj, 64, scheme="surface", rng=5)
    points, faces = trimesh.sample.sample_surface(obj.mesh, 64, seed=np.random.default_rng(5))
    np.testing.assert_array_equal(c.points, points)
    np.testing.assert_array_equal(c.face_ids, faces)
    np.testing.assert_allclose(c.normals, obj.inward_normals[faces], atol=1e-12)
    again = sample_contacts(obj, 64, scheme="surface", rng=5)
    np.testing.assert_array_equal(again.points, c.points)  # deterministic for a seed
    assert not np.array_equal(sample_contacts(obj, 64, scheme="surface", rng=6).points, c.points)
    # every point lies on its face's plane
    offset = np.einsum("ij,ij->i", c.points - obj.face_centers[faces], obj.inward_normals[faces])
    assert np.max(np.abs(offset)) < 1e-9 * obj.scale


def test_face_area_concentration():
    import trimesh

    from milpgrasp import load_object
    from milpgrasp.contacts import face_area_concentration

    assert face_area_concentration(load_object(trimesh.creation.box())) == pytest.approx(1 / 12)  # 1 face of 12
    assert face_area_concentration(load_object(trimesh.creation.icosphere(subdivisions=2))) < 0.15
    assert face_area_concentration(load_object("brain")) < 0.5
    assert face_area_concentration(planar_object([[0, 0], [1, 0], [0, 1]])) == 0.0
