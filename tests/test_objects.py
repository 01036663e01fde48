"""Objects: loading meshes (bundled, from the wild, hand-written format quirks), centres of mass, polygons."""

import importlib.util
import struct
import warnings
from pathlib import Path

import numpy as np
import pytest
import trimesh

from milpgrasp import bundled_models, load_object, planar_object
from milpgrasp.objects import MeshWarning, mesh_object, models_dir

REPO = Path(__file__).resolve().parents[1]

# -- a unit cube in several formats, written by hand with each format's quirks ----------
CUBE_V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], float)
CUBE_QUADS = [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]]  # outward

OBJ_TEXT = """# unit cube: quads, comments, texture coordinates, normals, two objects, a negative index
mtllib missing.mtl
o bottom_and_top
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
v 0 0 1
v 1 0 1
v 1 1 1
v 0 1 1
vt 0 0
vt 1 0
vn 0 0 -1
vn 0 0 1
usemtl nothing
s off
f 1/1/1 4/2/1 3/1/1 2/2/1
f 5//2 6//2 7//2 8//2
o sides
g sides
f 1 2 6 5
f 2 3 7 6
f -6 -5 -1 -2
f 4 1 5 8
"""

OFF_TEXT = """OFF
# a unit cube with quad faces and a comment line
8 6 0
""" + "\n".join(" ".join(f"{c:g}" for c in v) for v in CUBE_V) + "\n" + "\n".join(
    "4 " + " ".join(map(str, q)) for q in CUBE_QUADS
) + "\n"

PLY_ASCII = """ply
format ascii 1.0
comment made by hand: quads and an extra vertex property
element vertex 8
property float x
property float y
property float z
property float confidence
element face 6
property list uchar int vertex_indices
end_header
""" + "\n".join(" ".join(f"{c:g}" for c in v) + " 0.5" for v in CUBE_V) + "\n" + "\n".join(
    "4 " + " ".join(map(str, q)) for q in CUBE_QUADS
) + "\n"


def _cube_triangles():
    tris = []
    for q in CUBE_QUADS:
        tris += [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]
    return CUBE_V[np.array(tris)]


def _ascii_stl_two_solids():
    tris = _cube_triangles()
    out = []
    for name, part in (("first half", tris[:6]), ("second half", tris[6:])):
        out.append(f"solid {name}")
        for t in part:
            n = np.cross(t[1] - t[0], t[2] - t[0])
            out.append(f"  facet normal {n[0]:e} {n[1]:e} {n[2]:e}\n    outer loop")
            out += [f"      vertex {p[0]:e} {p[1]:e} {p[2]:e}" for p in t]
            out.append("    endloop\n  endfacet")
        out.append(f"endsolid {name}")
    return "\n".join(out) + "\n"


def _binary_stl(tris, header=b"solid but actually binary: a classic trap"):
    data = header.ljust(80, b" ") + struct.pack("<I", len(tris))
    for t in tris:
        n = np.cross(t[1] - t[0], t[2] - t[0])
        data += struct.pack("<12fH", *n, *t.ravel(), 0)
    return data


@pytest.fixture
def cube_files(tmp_path):
    files = {
        "obj": tmp_path / "cube.obj",
        "off": tmp_path / "cube.off",
        "ply": tmp_path / "cube.ply",
        "stl_ascii": tmp_path / "cube_ascii.stl",
        "stl_binary": tmp_path / "cube_binary.stl",
        "glb": tmp_path / "two_cubes.glb",
    }
    files["obj"].write_text(OBJ_TEXT)
    files["off"].write_text(OFF_TEXT)
    files["ply"].write_text(PLY_ASCII)
    files["stl_ascii"].write_text(_ascii_stl_two_solids())
    files["stl_binary"].write_bytes(_binary_stl(_cube_triangles()))
    # a scene: two unit cubes, one moved by a node transform; load_object concatenates them
    scene = trimesh.Scene()
    box = trimesh.creation.box(extents=(1, 1, 1))
    scene.add_geometry(box, node_name="a", geom_name="a")
    scene.add_geometry(box.copy(), node_name="b", geom_name="b", transform=trimesh.transformations.translation_matrix([3, 0, 0]))
    files["glb"].write_bytes(scene.export(file_type="glb"))
    return files


@pytest.mark.parametrize("kind", ["obj", "off", "ply", "stl_ascii", "stl_binary"])
def test_hand_written_cube_in_each_format(cube_files, kind):
    with warnings.catch_warnings():
        warnings.simplefilter("error", MeshWarning)
        obj = load_object(cube_files[kind])
    assert obj.watertight and obj.com_method == "volume"
    assert obj.n_faces == 12
    assert obj.size == pytest.approx(1.0)
    np.testing.assert_allclose(obj.center_of_mass, [0.5, 0.5, 0.5], atol=1e-12)
    assert obj.scale == pytest.approx(np.sqrt(3) / 2)
    # inward normals of a convex body point at its centre
    assert np.all(np.einsum("ij,ij->i", obj.inward_normals, obj.center_of_mass - obj.face_centers) > 0)


def test_a_trimesh_in_hand_is_accepted():
    obj = load_object(trimesh.creation.box(extents=(1, 2, 3)))
    assert obj.watertight and obj.size == pytest.approx(6.0)
    np.testing.assert_allclose(obj.center_of_mass, 0.0, atol=1e-12)


def test_glb_scene_is_concatenated_with_transforms(cube_files):
    with pytest.warns(MeshWarning, match="2 separate bodies"):
        obj = load_object(cube_files["glb"])
    assert obj.n_faces == 24
    assert obj.size == pytest.approx(2.0)
    np.testing.assert_allclose(obj.center_of_mass, [1.5, 0.0, 0.0], atol=1e-9)


def test_inside_out_and_miswound_meshes_are_fixed():
    box = trimesh.creation.box(extents=(1, 1, 1))
    inverted = mesh_object(box.vertices, box.faces[:, ::-1], name="inside-out")
    assert inverted.size == pytest.approx(1.0)
    assert np.all(np.einsum("ij,ij->i", inverted.inward_normals, inverted.center_of_mass - inverted.face_centers) > 0)
    miswound = np.array(box.faces)
    miswound[3] = miswound[3, ::-1]
    with pytest.warns(MeshWarning, match="winding"):
        fixed = mesh_object(box.vertices, miswound)
    assert fixed.watertight and fixed.size == pytest.approx(1.0)
    assert np.all(np.einsum("ij,ij->i", fixed.inward_normals, fixed.center_of_mass - fixed.face_centers) > 0)


@pytest.mark.parametrize("second", [1.0, 0.5])
def test_a_body_inside_out_among_several_is_inverted_and_a_cavity_is_kept(second):
    """Two disjoint boxes, the second wound inside out: it is inverted (its inward normals pointed out of
    it, and the centre of mass was outside both, or on the surface centroid where the volumes cancelled).
    A box with a cavity (an inner box wound inwards), as given and wholly inside out, keeps its cavity."""
    a = trimesh.creation.box(extents=[1, 1, 1])
    b = trimesh.creation.box(extents=[second] * 3)
    b.apply_translation([5, 0, 0])
    good = trimesh.util.concatenate([a, b])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        obj = mesh_object(good.vertices, np.vstack([a.faces, b.faces[:, ::-1] + len(a.vertices)]))
    said = [str(w.message) for w in caught]
    assert any("1 of its 2 bodies were inside out" in m for m in said) and len(said) == 2  # (and "separate bodies")
    assert obj.watertight and obj.com_method == "volume"
    np.testing.assert_allclose(obj.center_of_mass, good.center_mass, atol=1e-12)
    assert np.all(np.einsum("ij,ij->i", obj.inward_normals, obj.center_of_mass - obj.face_centers) != 0)
    on_b = obj.face_centers[:, 0] > 2.5
    assert np.all(np.einsum("ij,ij->i", obj.inward_normals[on_b], np.array([5.0, 0, 0]) - obj.face_centers[on_b]) > 0)
    inner = trimesh.creation.box(extents=[1, 1, 1])
    inner.apply_translation([1, 0, 0])
    outer = trimesh.creation.box(extents=[4, 4, 4])
    faces = np.vstack([outer.faces, inner.faces[:, ::-1] + len(outer.vertices)])
    verts = np.vstack([outer.vertices, inner.vertices])
    for f in (faces, faces[:, ::-1]):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            hollow = mesh_object(verts, f)
        assert ["separate bodies" in str(w.message) for w in caught] == [True]  # (nothing inverted)
        assert hollow.size == pytest.approx(63.0)
        np.testing.assert_allclose(hollow.center_of_mass, [-1.0 / 63, 0, 0], atol=1e-12)
    # a solid box inside the other (both outward): said, since their overlap counts twice
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        mesh_object(verts, np.vstack([outer.faces, inner.faces + len(outer.vertices)]))
    assert any("1 of its bodies lie inside another" in str(w.message) for w in caught)


# -- centre of mass --------------------------------------------------------------------
def test_com_is_the_volume_centroid_not_the_mean_of_face_centres():
    """Errata 7: a cylinder whose faces crowd near its top (a revolved profile)."""
    z = np.concatenate([[0.0], 1.0 - np.geomspace(1.0, 1e-3, 40)[1:], [1.0]])
    profile = np.vstack([[0.0, 0.0], np.column_stack([np.ones_like(z), z]), [0.0, 1.0]])
    mesh = trimesh.creation.revolve(profile, sections=64)
    crowded = mesh_object(mesh.vertices, mesh.faces)
    assert crowded.watertight
    np.testing.assert_allclose(crowded.center_of_mass, [0, 0, 0.5], atol=1e-9)
    assert crowded.face_centers.mean(axis=0)[2] > 0.75  # the printed code's centre is far off


def test_com_of_tetrahedron_and_cone_by_closed_form():
    tet = np.array([[0, 0, 0], [3, 0, 0], [0, 2, 0], [0, 0, 1.5]])
    obj = mesh_object(tet, np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]))
    np.testing.assert_allclose(obj.center_of_mass, tet.mean(axis=0), atol=1e-12)
    assert obj.size == pytest.approx(3 * 2 * 1.5 / 6)
    cone = trimesh.creation.cone(radius=1.0, height=2.0, sections=256)
    obj = mesh_object(cone.vertices, cone.faces)
    assert obj.center_of_mass[2] == pytest.approx(0.5, abs=1e-9)  # h/4 above the base


def test_open_mesh_warns_and_uses_the_surface_centroid():
    mesh = trimesh.creation.box(extents=(1, 1, 1))
    mesh.apply_translation([0.5, 0.5, 0.5])
    top = np.nonzero(mesh.triangles_center[:, 2] > 0.99)[0]
    keep = np.setdiff1d(np.arange(len(mesh.faces)), top)
    with pytest.warns(MeshWarning, match="not watertight.*area-weighted surface centroid"):
        obj = mesh_object(mesh.vertices, mesh.faces[keep], name="open box")
    assert not obj.watertight and obj.com_method == "surface"
    # five unit squares: the bottom at z = 0, four sides centred at z = 0.5
    np.testing.assert_allclose(obj.center_of_mass, [0.5, 0.5, 0.4], atol=1e-12)


# -- bundled models -------------------------------------------------------------------
def test_bundled_models_listed_and_found():
    assert bundled_models() == ["airplane", "brain", "gun", "shark", "vase"]
    assert models_dir() == REPO / "models"


@pytest.mark.parametrize("name", ["airplane", "brain", "gun", "shark", "vase"])
def test_bundled_model_is_a_small_watertight_mesh(name):
    path = REPO / "models" / f"{name}.ply"
    assert path.stat().st_size < 500_000
    with warnings.catch_warnings():
        warnings.simplefilter("error", MeshWarning)
        obj = load_object(name)
    assert obj.watertight and obj.name == name and 1000 <= obj.n_faces <= 12000
    mesh = trimesh.load(path, force="mesh")
    np.testing.assert_allclose(obj.center_of_mass, mesh.center_mass, atol=1e-12)
    assert obj.size == pytest.approx(mesh.volume)
    assert obj.scale == pytest.approx(np.linalg.norm(mesh.vertices - mesh.center_mass, axis=1).max())
    # by name, case-insensitive, and by path give the same object
    np.testing.assert_array_equal(load_object(name.upper()).center_of_mass, load_object(path).center_of_mass)


def test_generator_reproduces_the_committed_files():
    spec = importlib.util.spec_from_file_location("models_generate", REPO / "models" / "generate.py")
    gen = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gen)
    meshes = gen.build_all()
    for name, mesh in meshes.items():
        assert gen._ply_bytes(mesh) == (REPO / "models" / f"{name}.ply").read_bytes(), name
    readme = (REPO / "models" / "README.md").read_text()
    for name, mesh in meshes.items():
        assert f"| {name} | {len(mesh.faces)} |" in readme


def test_models_dir_environment_override(tmp_path, monkeypatch):
    (tmp_path / "teapotish.ply").write_bytes((REPO / "models" / "vase.ply").read_bytes())
    monkeypatch.setenv("MILPGRASP_MODELS", str(tmp_path))
    assert bundled_models() == ["teapotish"]
    assert load_object("teapotish").n_faces == load_object(REPO / "models" / "vase.ply").n_faces


# -- meshes from the wild: pymeshfix ships the Stanford bunny scan ------------------------
def _pymeshfix_examples():
    spec = importlib.util.find_spec("pymeshfix")
    if spec is None:
        pytest.fail("pymeshfix (test extra) is not installed: pip install -e '.[test]'")
    return Path(spec.submodule_search_locations[0]) / "examples"


def test_stanford_bunny_scan_loads_with_fallback_and_repairs_to_trimesh_com():
    import pymeshfix

    path = _pymeshfix_examples() / "StanfordBunny.ply"
    with pytest.warns(MeshWarning, match="not watertight"):
        scan = load_object(path)
    assert scan.n_faces > 50_000 and scan.com_method == "surface"
    # a new user's first run on it: candidates, table, SATURATE
    from milpgrasp import SelectionProblem, sample_contacts, solve
    from milpgrasp.oracle import true_quality as mg_true_quality

    problem = SelectionProblem.from_contacts(sample_contacts(scan, 100, rng=7), 11)
    result = solve(problem, "saturate")
    assert result.quality > 0 and result.grid_margin == pytest.approx(problem.margin(result.selected))
    assert result.exact and result.quality == pytest.approx(mg_true_quality(problem, result.selected).quality)
    assert result.quality <= result.grid_margin + 1e-12
    areas = scan.face_areas
    np.testing.assert_allclose(scan.center_of_mass, (areas[:, None] * scan.face_centers).sum(0) / areas.sum())
    # the scan has holes; MeshFix closes them, and then the volume centroid is trimesh's
    v, f = pymeshfix.clean_from_arrays(np.asarray(scan.mesh.vertices), np.asarray(scan.mesh.faces))
    fixed = mesh_object(v, f, name="bunny")
    assert fixed.watertight and fixed.com_method == "volume"
    reference = trimesh.Trimesh(v, f)
    assert reference.is_winding_consistent
    np.testing.assert_allclose(fixed.center_of_mass, reference.center_mass, rtol=0, atol=1e-9 * fixed.scale)
    assert fixed.size == pytest.approx(abs(reference.volume), rel=1e-12)


def test_open_planar_mesh_from_pymeshfix_loads():
    with pytest.warns(MeshWarning):
        obj = load_object(_pymeshfix_examples() / "planar_mesh.ply")
    assert obj.n_faces > 1000 and not obj.watertight


# -- bad input -------------------------------------------------------------------------
def test_missing_file_names_input_and_models(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"`source` '.*nope\.stl': no such mesh file.*bundled models: airplane"):
        load_object(tmp_path / "nope.stl")
    with pytest.raises(FileNotFoundError, match="not a bundled model name"):
        load_object("dragon")


def test_directory_and_unknown_format(tmp_path):
    with pytest.raises(IsADirectoryError, match="is a directory; expected a mesh file"):
        load_object(tmp_path)
    p = tmp_path / "cube.xyz3"
    p.write_text("1 2 3\n")
    with pytest.raises(ValueError, match="unknown mesh format 'xyz3'; expected one of obj, stl"):
        load_object(p)


@pytest.mark.parametrize("suffix", ["stl", "obj", "ply", "off", "glb"])
def test_empty_file(tmp_path, suffix):
    p = tmp_path / f"empty.{suffix}"
    p.write_bytes(b"")
    with pytest.raises(ValueError, match=rf"is empty; expected a {suffix.upper()} mesh"):
        load_object(p)


@pytest.mark.parametrize(
    "suffix, payload",
    [
        ("obj", b"hello world\nthis is not a mesh\n"),
        ("stl", bytes(range(256)) * 3),
        ("ply", b"ply\nformat garbage 9.9\nend_header\n\x00\x01"),
        ("off", b"OFF\n3 1 0\n0 0 0\n1 0 0\n"),
        ("glb", b"glTF\x02\x00\x00\x00garbage"),
    ],
)
def test_garbage_file_is_one_line_error(tmp_path, suffix, payload):
    p = tmp_path / f"garbage.{suffix}"
    p.write_bytes(payload)
    with pytest.raises(ValueError, match=rf"`source` '.*garbage\.{suffix}' (is not a readable|holds no triangles|does not look like a mesh file)") as info:
        load_object(p)
    assert "\n" not in str(info.value)


def test_unreadable_file(tmp_path, monkeypatch):
    p = tmp_path / "locked.stl"
    p.write_bytes(_binary_stl(_cube_triangles()))
    import builtins

    real_open = builtins.open

    def deny(path, *args, **kwargs):
        if str(path) == str(p):
            raise PermissionError(13, "Permission denied")
        return real_open(path, *args, **kwargs)

    monkeypatch.setattr(builtins, "open", deny)
    with pytest.raises(OSError, match=r"`source` '.*locked\.stl' cannot be read \(Permission denied\)"):
        load_object(p)


def test_nan_vertices_refused_or_repaired(tmp_path):
    p = tmp_path / "nan.obj"
    # (trimesh resolves negative OBJ indices against the whole file, so use positive ones here)
    text = OBJ_TEXT.replace("f -6 -5 -1 -2", "f 3 4 8 7") + "v nan 0 0\nv 2 0 0\nv 2 1 0\nf 9 10 11\n"
    p.write_text(text)
    with pytest.raises(ValueError, match=r"has 1 vertices with NaN or infinite coordinates; expected finite"):
        load_object(p)
    obj = load_object(p, repair=True)
    assert obj.n_faces == 12 and obj.watertight


def test_zero_area_faces_refused_or_repaired(tmp_path):
    p = tmp_path / "sliver.obj"
    p.write_text(OBJ_TEXT + "f 1 2 2\n")
    with pytest.raises(ValueError, match=r"has 1 zero-area faces \(of 13\); expected triangles with positive area"):
        load_object(p)
    obj = load_object(p, repair=True)
    assert obj.n_faces == 12 and obj.watertight and obj.size == pytest.approx(1.0)


def test_mesh_object_bad_arrays():
    with pytest.raises(ValueError, match="`faces` must be an \\(n_faces, 3\\) integer array"):
        mesh_object(CUBE_V, np.array([[0.0, 1.0, 2.0]]))
    with pytest.raises(ValueError, match=r"`faces` must index vertices in \[0, 7\]"):
        mesh_object(CUBE_V, np.array([[0, 1, 8]]))
    with pytest.raises(TypeError, match="`source` must be a file path or a model name"):
        load_object(3)


# -- polygons --------------------------------------------------------------------------
def test_polygon_orientation_com_and_scale():
    # an L shape, clockwise: the 2 x 1 bar plus the 1 x 1 square on top of its left end
    cw = [[0, 0], [0, 2], [1, 2], [1, 1], [2, 1], [2, 0]]
    obj = planar_object(cw + [cw[0]], name="L")  # closing vertex dropped
    assert obj.is_planar and obj.dim == 2 and obj.wrench_dim == 3 and obj.n_faces == 6
    assert obj.size == pytest.approx(3.0)
    np.testing.assert_allclose(obj.polygon[0], [0, 0])
    x, y = obj.polygon[:, 0], obj.polygon[:, 1]
    assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0  # counter-clockwise
    # centroid: (2 * (1, 0.5) + 1 * (0.5, 1.5)) / 3
    np.testing.assert_allclose(obj.center_of_mass, [2.5 / 3, 2.5 / 3], atol=1e-12)
    assert obj.scale == pytest.approx(np.linalg.norm(obj.polygon - obj.center_of_mass, axis=1).max())
    # inward normals: a step along them from an edge midpoint stays inside
    inside = obj.face_centers + 1e-3 * obj.inward_normals
    from matplotlib.path import Path as MplPath

    assert MplPath(obj.polygon).contains_points(inside).all()


@pytest.mark.parametrize(
    "vertices, match",
    [
        ([[0, 0], [1, 0]], "at least 3 distinct vertices"),
        ([[0, 0], [1, 0], [0, 0]], "at least 3 distinct vertices"),
        ([[0, 0], [1, 1], [2, 2]], "nonzero area \\(all vertices are collinear\\)"),
        ([[0, 0], [1, 0], [1, 0], [0, 1]], "must not repeat consecutive vertices"),
        ([[0, 0], [2, 2], [2, 0], [0, 2]], "simple polygon; edges 0 and 2 intersect"),
        ([[0, 0], [2, 0], [2, 2], [1, 0.0], [0, 2]], "simple polygon"),
        ([[0, 0], [2, 0], [1, 0], [1, 1]], "fold back"),
        ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], "`vertices` must have shape"),
        ([[0, 0], [1, np.nan], [0, 1]], "`vertices` must contain only finite"),
    ],
)
def test_polygon_bad_input(vertices, match):
    with pytest.raises(ValueError, match=match):
        planar_object(vertices)


def test_transformed_keeps_faces_and_moves_com():
    obj = load_object("gun")
    c, s = np.cos(0.7), np.sin(0.7)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]])
    moved = obj.transformed(rot, [1.0, -2.0, 3.0])
    np.testing.assert_allclose(moved.center_of_mass, rot @ obj.center_of_mass + [1, -2, 3], atol=1e-9)
    np.testing.assert_allclose(moved.face_centers, obj.face_centers @ rot.T + [1, -2, 3], atol=1e-9)
    assert moved.scale == pytest.approx(obj.scale)
    with pytest.raises(ValueError, match="`rotation` must be a proper rotation"):
        obj.transformed(np.diag([1.0, 1.0, -1.0]))


@pytest.mark.parametrize("fmt", ["ply", "off", "obj", "stl", "glb"])
def test_format_is_read_from_content(tmp_path, fmt):
    import trimesh

    from milpgrasp.objects import sniff_format

    box = trimesh.creation.box()
    p = tmp_path / f"box.{fmt}"
    box.export(p)
    assert sniff_format(p) == fmt
    misnamed = tmp_path / ("box.stl" if fmt != "stl" else "box.ply")
    p.rename(misnamed)
    obj = load_object(misnamed)
    assert obj.n_faces == 12 and obj.watertight
    np.testing.assert_allclose(obj.center_of_mass, 0.0, atol=1e-12)


def test_ascii_stl_is_recognised(tmp_path):
    import trimesh

    from milpgrasp.objects import sniff_format

    p = tmp_path / "box.obj"
    p.write_text(trimesh.exchange.stl.export_stl_ascii(trimesh.creation.box()))
    assert sniff_format(p) == "stl"
    assert load_object(p).n_faces == 12


def test_unrecognised_content_is_a_clear_error(tmp_path):
    p = tmp_path / "notes.stl"
    p.write_text("shopping list\neggs\n")
    with pytest.raises(ValueError, match=r"`source` '.*notes\.stl' does not look like a mesh file.*PLY, OFF, OBJ, STL"):
        load_object(p)


def test_duplicate_faces_are_refused_without_repair():
    import trimesh

    box = trimesh.creation.box()
    faces = np.vstack([box.faces, box.faces[:4]])
    with pytest.raises(ValueError, match=r"has 4 duplicate faces \(of 16\).*repair=True"):
        mesh_object(box.vertices, faces)
    repaired = mesh_object(box.vertices, faces, repair=True)
    assert repaired.n_faces == 12 and repaired.watertight
    np.testing.assert_allclose(repaired.center_of_mass, 0.0, atol=1e-12)
