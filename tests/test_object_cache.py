"""The mesh cache (milpgrasp.objects.cache): a file read before loads to the same object, without trimesh."""

import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import trimesh

from milpgrasp import load_object
from milpgrasp.objects import MeshWarning, cache, models_dir
from milpgrasp.objects.rigid import MeshArrays

ROOT = Path(__file__).resolve().parent.parent
_FIELDS = ("face_centers", "face_areas", "inward_normals", "vertices", "center_of_mass")


@pytest.fixture
def folder(tmp_path, monkeypatch):
    """The mesh cache in a fresh directory."""
    where = tmp_path / "objects"
    monkeypatch.setattr(cache, "cache_dir", lambda: str(where))
    return where


def _same(a, b):
    for name in _FIELDS:
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and np.array_equal(x, y), name  # bit for bit, not close
    assert (a.name, a.n_faces, a.scale, a.watertight, a.com_method, a.source) == \
        (b.name, b.n_faces, b.scale, b.watertight, b.com_method, b.source)


def _open_box(path):
    box = trimesh.creation.box(extents=(1.0, 2.0, 3.0))
    trimesh.Trimesh(box.vertices, box.faces[:-1], process=False).export(path)  # one face missing: open


def test_a_second_load_is_the_first_bit_for_bit_and_makes_its_mesh_only_when_asked(folder):
    first = load_object("vase")
    assert first._arrays is None and len(os.listdir(folder)) == 1  # read by trimesh, then kept
    again = load_object("vase")
    assert again._arrays is not None  # from the cache: no trimesh mesh made yet
    _same(first, again)
    mesh = again.mesh  # made now, from the arrays, with nothing merged or reordered
    assert isinstance(mesh, trimesh.Trimesh) and again._arrays is None and again.mesh is mesh
    for name in ("vertices", "faces", "face_normals", "triangles_center", "area_faces"):
        assert np.array_equal(getattr(mesh, name), getattr(first.mesh, name)), name
    assert mesh.is_watertight and np.allclose(mesh.center_mass, first.center_of_mass, rtol=0, atol=1e-12)
    _same(first.transformed(translation=[1.0, 0.0, 0.0]), again.transformed(translation=[1.0, 0.0, 0.0]))


def test_a_load_warns_again_what_its_first_load_warned_at_the_callers_line(folder, tmp_path):
    path = tmp_path / "open_box.stl"
    _open_box(path)
    for _ in range(2):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            obj = load_object(path)
        said = [w for w in caught if issubclass(w.category, MeshWarning)]
        assert len(said) == 1 and "not watertight" in str(said[0].message)
        assert said[0].filename == __file__
        assert obj.com_method == "surface" and not obj.watertight
    assert obj._arrays is not None


def test_the_key_follows_the_bytes_the_name_and_repair(folder, tmp_path):
    path = tmp_path / "box.ply"
    trimesh.creation.box(extents=(1.0, 1.0, 1.0)).export(path)
    small = load_object(path)
    trimesh.creation.box(extents=(2.0, 1.0, 1.0)).export(path)  # the same name, other bytes
    large = load_object(path)
    assert large._arrays is None and large.scale > small.scale
    assert load_object(path)._arrays is not None
    assert load_object(path, repair=True)._arrays is None  # another key
    data = path.read_bytes()
    assert cache.entry_key(data, name="box", repair=False, file_type="ply") != \
        cache.entry_key(data, name="other", repair=False, file_type="ply")


def test_a_damaged_entry_is_removed_and_the_file_read_again(folder):
    first = load_object("gun")
    (entry,) = folder.iterdir()
    blob = bytearray(entry.read_bytes())
    blob[len(blob) // 2] ^= 0xFF
    entry.write_bytes(bytes(blob))
    again = load_object("gun")
    assert again._arrays is None  # read by trimesh: the damaged entry was not trusted
    _same(first, again)
    assert load_object("gun")._arrays is not None  # and kept again, sound


def test_no_cache_directory_loads_as_before(monkeypatch):
    monkeypatch.setattr(cache, "cache_dir", lambda: None)
    obj = load_object("shark")
    assert obj._arrays is None and isinstance(obj.mesh, trimesh.Trimesh)
    assert not cache.store_entry("0" * 32, obj, [])


def test_an_entry_holds_no_pickle(folder):
    load_object("airplane")
    (entry,) = folder.iterdir()
    blob = entry.read_bytes()
    payload = cache._jit_cache._unseal(blob, str(entry))
    import io

    with np.load(io.BytesIO(payload), allow_pickle=False) as z:  # raises on an object array
        assert set(z.files) == {"meta", "center_of_mass", *MeshArrays.__dataclass_fields__}


_CHILD = r"""
import sys
import milpgrasp
from milpgrasp.instances import problem_from_model
problem = problem_from_model(milpgrasp.load_object(sys.argv[1]), k=4, friction="coulomb", mu=0.5)
print("trimesh" in sys.modules, problem.n_candidates)
"""


def test_a_mesh_read_before_builds_its_problem_without_importing_trimesh(tmp_path):
    env = dict(os.environ, MILPGRASP_CACHE_DIR=str(tmp_path))
    model = str(models_dir() / "brain.ply")
    runs = [subprocess.run([sys.executable, "-c", _CHILD, model], cwd=ROOT, env=env, capture_output=True,
                           text=True, timeout=120) for _ in range(2)]
    assert [r.returncode for r in runs] == [0, 0], runs[-1].stderr
    assert [r.stdout.split() for r in runs] == [["True", "100"], ["False", "100"]]
