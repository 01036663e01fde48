"""Point clouds in load_object (normals estimated and oriented outwards), and the several-bodies warning."""

import warnings

import numpy as np
import pytest
import trimesh

import milpgrasp as mg
from milpgrasp.objects import MeshWarning, PointCloudWarning, point_cloud_object

AXES = np.array([1.0, 2.0, 3.0])


def _ellipsoid(n=400, seed=0):
    u = np.random.default_rng(seed).normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    pts = u * AXES
    normals = pts / AXES**2  # gradient of sum (x/a)^2: outward
    return pts, normals / np.linalg.norm(normals, axis=1, keepdims=True)


def test_estimated_normals_are_outward_and_close():
    pts, true = _ellipsoid()
    with pytest.warns(PointCloudWarning, match="normals estimated.*centre of mass taken"):
        obj = point_cloud_object(pts)
    cos = np.sum(obj.point_normals * true, axis=1)
    assert cos.min() > 0.5  # every one outward (PCA is coarse where the curvature is high)
    assert np.median(cos) > 0.99
    np.testing.assert_allclose(obj.center_of_mass, 0.0, atol=0.05)
    assert obj.is_point_cloud and obj.n_faces == 400


def test_orientation_propagates_on_a_non_convex_shape():
    # a torus: the inner ring's outward normals point towards the axis (the centroid)
    rng = np.random.default_rng(1)
    a, b = rng.uniform(0, 2 * np.pi, (2, 1500))
    R, r = 2.0, 0.7
    pts = np.column_stack([(R + r * np.cos(b)) * np.cos(a), (R + r * np.cos(b)) * np.sin(a), r * np.sin(b)])
    true = np.column_stack([np.cos(b) * np.cos(a), np.cos(b) * np.sin(a), np.sin(b)])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PointCloudWarning)
        obj = point_cloud_object(pts, center_of_mass=[0, 0, 0])
    assert np.mean(np.sum(obj.point_normals * true, axis=1) > 0) > 0.99


def test_given_normals_pointing_inwards_are_refused_or_warned(tmp_path):
    """Normals into the object make every contact pull: refused when most points of the convex hull
    have them, warned about when a few do; outward normals of a non-convex torus pass silently."""
    rng = np.random.default_rng(1)
    a, b = rng.uniform(0, 2 * np.pi, (2, 1500))
    pts = np.column_stack([(2 + 0.7 * np.cos(b)) * np.cos(a), (2 + 0.7 * np.cos(b)) * np.sin(a), 0.7 * np.sin(b)])
    true = np.column_stack([np.cos(b) * np.cos(a), np.cos(b) * np.sin(a), np.sin(b)])
    with warnings.catch_warnings():
        warnings.simplefilter("error", PointCloudWarning)
        point_cloud_object(pts, true, center_of_mass=[0, 0, 0])
    with pytest.raises(ValueError, match=r"`normals` point into the object at \d+ of the \d+ points on the convex hull"):
        point_cloud_object(pts, -true, center_of_mass=[0, 0, 0])
    some = true.copy()
    some[::5] *= -1  # a fifth flipped
    with pytest.warns(PointCloudWarning, match="point into the object at .* check their orientation"):
        point_cloud_object(pts, some, center_of_mass=[0, 0, 0])
    ell, normals = _ellipsoid(200)
    np.save(tmp_path / "in.npy", np.hstack([ell, -normals]))
    with pytest.raises(ValueError, match="`normals` point into the object at 200 of the 200"):
        mg.load_object(tmp_path / "in.npy", center_of_mass=[0, 0, 0])


def test_repeated_points_get_the_normals_of_their_distinct_points():
    """A cloud whose points are each repeated (overlapping scans): every copy's normal is its point's, as
    estimated on the distinct points (20 copies each made 95% of the normals a coordinate axis)."""
    pts, true = _ellipsoid(300)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PointCloudWarning)
        once = point_cloud_object(pts).point_normals
        repeated = point_cloud_object(np.vstack([pts] * 20)).point_normals
        near = point_cloud_object(np.vstack([pts, pts + 1e-12])).point_normals  # copies to rounding
    np.testing.assert_allclose(repeated, np.vstack([once] * 20), atol=1e-12)
    np.testing.assert_allclose(near, np.vstack([once] * 2), atol=1e-12)
    assert np.median(np.sum(repeated[:300] * true, axis=1)) > 0.99
    with pytest.raises(ValueError, match="only 3 distinct points"):
        point_cloud_object(np.vstack([np.eye(3)] * 5))


@pytest.mark.parametrize("scale", [1e-7, 1e-3, 1.0, 1e4])
def test_the_centre_of_mass_of_a_cloud_scales_with_it(scale):
    """The hull's volume centroid of the same cloud at any size and far from the origin (trimesh merges
    vertices closer than an absolute 1e-8: a cloud a micrometre across lost 17% of its centre of mass,
    and one of 0.3 micrometres was refused as flat)."""
    pts, _ = _ellipsoid(300)
    offset = np.array([3.0, -2.0, 5.0])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PointCloudWarning)
        ref = point_cloud_object(pts)
        obj = point_cloud_object((pts + offset) * scale)
    np.testing.assert_allclose(obj.center_of_mass / scale - offset, ref.center_of_mass, atol=1e-9)
    assert obj.scale / scale == pytest.approx(ref.scale, rel=1e-9)


@pytest.mark.parametrize("kind", ["xyz3", "xyz6", "txt_commas", "npy6", "ply", "ply_normals"])
def test_files(tmp_path, kind):
    pts, normals = _ellipsoid(200)
    path = tmp_path / {"xyz3": "a.xyz", "xyz6": "a.xyz", "txt_commas": "a.txt", "npy6": "a.npy",
                       "ply": "a.ply", "ply_normals": "a.ply"}[kind]
    with_normals = kind in ("xyz6", "txt_commas", "npy6", "ply_normals")
    data = np.hstack([pts, normals]) if with_normals else pts
    if kind.startswith("xyz"):
        np.savetxt(path, data)
    elif kind == "txt_commas":
        np.savetxt(path, data, delimiter=",", header="x,y,z,nx,ny,nz")
    elif kind == "npy6":
        np.save(path, data)
    else:
        header = ["ply", "format ascii 1.0", f"element vertex {len(pts)}", "property float x", "property float y",
                  "property float z"]
        if with_normals:
            header += ["property float nx", "property float ny", "property float nz"]
        body = "\n".join(" ".join(f"{v:.9g}" for v in row) for row in data)
        path.write_text("\n".join(header + ["end_header", body]) + "\n")
    with pytest.warns(PointCloudWarning) as record:
        obj = mg.load_object(path)
    text = str(record[0].message)
    assert ("normals estimated" in text) != with_normals
    assert "centre of mass taken" in text
    assert obj.n_faces == 200 and obj.name == "a"
    np.testing.assert_allclose(obj.points, pts, atol=1e-6)
    assert np.sum(obj.point_normals * normals, axis=1).min() > (0.999 if with_normals else 0.5)
    # the samplers' defaults work on it, and a problem builds and solves
    c = mg.sample_contacts(obj)
    assert len(c) == 100 and np.all(np.sum(c.normals * (c.points - obj.center_of_mass), axis=1) < 0)
    r = mg.solve(mg.SelectionProblem.from_contacts(c, 7), method="saturate")
    assert r.quality > 0


def test_given_center_of_mass_is_kept(tmp_path):
    pts, normals = _ellipsoid(100)
    path = tmp_path / "b.npy"
    np.save(path, np.hstack([pts, normals]))
    with warnings.catch_warnings():
        warnings.simplefilter("error", PointCloudWarning)
        obj = mg.load_object(path, center_of_mass=[0.1, 0.0, 0.0])
    assert obj.com_method == "given"
    np.testing.assert_allclose(obj.center_of_mass, [0.1, 0, 0])


def test_bad_point_clouds(tmp_path):
    bad = tmp_path / "c.xyz"
    bad.write_text("1 2\n3 4\n")
    with pytest.raises(ValueError, match="must hold an \\(n, 3\\) or \\(n, 6\\) array"):
        mg.load_object(bad)
    ragged = tmp_path / "d.txt"
    ragged.write_text("1 2 3\n3 4\n")
    with pytest.raises(ValueError, match="not a point cloud of 3 or 6 numeric columns"):
        mg.load_object(ragged)
    flat = np.column_stack([np.random.default_rng(0).normal(size=(50, 2)), np.zeros(50)])
    with pytest.raises(ValueError, match="span no volume"):
        point_cloud_object(flat, np.tile([0, 0, 1.0], (50, 1)))
    with pytest.raises(ValueError, match="`normals` must be nonzero"):
        point_cloud_object(np.eye(4, 3) + 0.1 * np.arange(12).reshape(4, 3), np.zeros((4, 3)))
    with pytest.raises(ValueError, match="`center_of_mass` applies to point clouds only"):
        mg.load_object(mg.objects._model_files()["vase"], center_of_mass=[0, 0, 0])


def test_two_separate_bodies_warn(tmp_path):
    scene = trimesh.Scene()
    box = trimesh.creation.box(extents=(1, 1, 1))
    scene.add_geometry(box, node_name="a", geom_name="a")
    scene.add_geometry(box.copy(), node_name="b", geom_name="b",
                       transform=trimesh.transformations.translation_matrix([3, 0, 0]))
    path = tmp_path / "two.glb"
    path.write_bytes(scene.export(file_type="glb"))
    with pytest.warns(MeshWarning, match="holds 2 separate bodies"):
        obj = mg.load_object(path)
    assert obj.n_faces == 24
    with warnings.catch_warnings():
        warnings.simplefilter("error", MeshWarning)
        mg.load_object("vase")  # one body: no warning


def test_plot_selection_draws_a_point_cloud(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    pts, normals = _ellipsoid(150)
    obj = point_cloud_object(pts, normals, center_of_mass=[0, 0, 0])
    c = mg.sample_contacts(obj, 30, rng=0)
    mg.plot_selection(obj, c, [0, 5, 9, 14, 20, 25, 29], path=tmp_path / "cloud.png")
    assert (tmp_path / "cloud.png").stat().st_size > 1000
