"""The finished meshes of mesh files read before: a later load of the same file needs no trimesh.

``import trimesh`` costs about half a second (its package imports every submodule, and with them
``scipy.spatial``, ``scipy.optimize`` and networkx), more than reading and finishing a mesh of a
few thousand faces (some 30 ms), and on the command line it was a quarter of a default solve's
time. So :func:`load_object <milpgrasp.objects.load_object>` keeps what it made of a mesh file:
the finished mesh's arrays (:class:`~milpgrasp.objects.rigid.MeshArrays`: vertices, faces, outward
normals, centres, areas), its centre of mass, scale, watertightness and the warnings of its load.
A later load of the same bytes builds the object from them; its trimesh mesh is made from the
arrays when something first reads ``RigidObject.mesh`` (a plot, ``scheme="surface"``, a motion).

The key (:func:`entry_key`) hashes the file's bytes, the name it is loaded under (the warnings
name it), ``repair`` and the format read, the sources of the code that finishes a mesh
(``files``, ``meshes``, ``rigid``, this module, ``tolerances``), trimesh's installed files and
numpy's version: an edit or an upgrade never reads an old result. A GLTF file is not kept (it
may read side files that its bytes do not show).

Where: ``objects/`` in the compile cache's place (:func:`milpgrasp._jit_cache.cache_root`, with
its rules: ``MILPGRASP_CACHE_DIR`` (``none``: no cache), a read-only install falls back to the
user's cache directory). Each entry is one ``.npz`` (no pickles) sealed with a SHA-256 as the
compile cache's files are: a damaged entry is removed and the file read again; a write that
fails is skipped in silence (the load itself never depends on the cache). Entries unused for
two weeks are removed when a new one is written.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import tempfile
import time
import warnings
from typing import Any

import numpy as np

from .. import _jit_cache
from .rigid import MeshArrays, MeshWarning, PointCloudWarning, RigidObject

__all__ = ["entry_key", "load_entry", "store_entry", "cache_dir"]

_FORMAT = 1
#: Days an entry stays unused before :func:`store_entry` removes it (as for the compile cache's keys).
_STALE_DAYS = _jit_cache._STALE_DAYS
_HERE = os.path.dirname(os.path.abspath(__file__))
_SOURCES = (os.path.join(_HERE, "files.py"), os.path.join(_HERE, "meshes.py"), os.path.join(_HERE, "rigid.py"),
            os.path.join(_HERE, "cache.py"), os.path.join(os.path.dirname(_HERE), "tolerances.py"))
_CATEGORIES = {c.__name__: c for c in (MeshWarning, PointCloudWarning)}
_code_stamp: list[bytes] = []


def cache_dir() -> str | None:
    """The directory of the mesh cache, or None (no cache: ``MILPGRASP_CACHE_DIR=none``, nowhere writable)."""
    root = _jit_cache.cache_root()
    return None if root is None else os.path.join(root, "objects")


def _stamp() -> bytes:
    """What, besides the file, decides the finished mesh: this code's sources, trimesh's files, numpy."""
    if not _code_stamp:
        import importlib.util

        h = hashlib.sha256(f"{_FORMAT}\0{np.__version__}\0".encode())
        for path in _SOURCES:
            with open(path, "rb") as f:
                h.update(f.read() + b"\0")
        spec = importlib.util.find_spec("trimesh")  # its files, not its (slow) import
        origin = spec.origin if spec is not None and spec.origin else ""
        folder = os.path.dirname(origin)
        for name in ("__init__.py", "version.py", "base.py"):
            try:
                st = os.stat(os.path.join(folder, name))
                h.update(f"{folder}/{name}:{st.st_size}:{st.st_mtime_ns}\0".encode())
            except OSError:
                h.update(b"-\0")
        _code_stamp.append(h.digest())
    return _code_stamp[0]


def entry_key(data: bytes, *, name: str, repair: bool, file_type: str) -> str:
    """The key of the finished mesh of a file holding `data`, loaded as `name` with `repair`."""
    h = hashlib.sha256(_stamp())
    h.update(f"{name}\0{bool(repair)}\0{file_type}\0".encode())
    h.update(hashlib.sha256(data).digest())
    return h.hexdigest()[:32]


def _path(key: str) -> str | None:
    folder = cache_dir()
    return None if folder is None else os.path.join(folder, key + ".npz")


def load_entry(key: str, *, source: str) -> tuple[RigidObject, list[tuple[type[Warning], str]]] | None:
    """The object kept under `key` and the warnings of its first load, or None (no entry, or a damaged one)."""
    path = _path(key)
    if path is None:
        return None
    try:
        with open(path, "rb") as f:
            blob = f.read()
    except OSError:
        return None
    try:
        with np.load(io.BytesIO(_jit_cache._unseal(blob, path)), allow_pickle=False) as z:
            arrays = {n: z[n] for n in z.files}
        meta = json.loads(str(arrays.pop("meta")))
        mesh = MeshArrays(*(arrays[n] for n in ("vertices", "faces", "face_normals", "triangles_center",
                                                "area_faces")))
        caught: list[tuple[type[Warning], str]] = [(_CATEGORIES[c], str(m)) for c, m in meta["warnings"]]
        com = np.array(arrays["center_of_mass"], dtype=np.float64)
        obj = RigidObject(name=str(meta["name"]), center_of_mass=com, scale=float(meta["scale"]), mesh=mesh,
                          watertight=bool(meta["watertight"]), com_method=str(meta["com_method"]), source=source)
    except Exception:  # noqa: BLE001  (a damaged or foreign entry: whatever reading it raises)
        _jit_cache._remove(path)
        return None
    for a in (*(getattr(mesh, n) for n in ("vertices", "faces", "face_normals", "triangles_center", "area_faces")),
              com):
        a.flags.writeable = False
    try:  # an entry's time says when it was last used
        os.utime(path)
    except OSError:
        pass
    return obj, caught


def store_entry(key: str, obj: RigidObject, caught: list[tuple[type[Warning], str]]) -> bool:
    """Keep `obj` (a finished mesh) and the warnings of its load under `key`; False when not kept."""
    path = _path(key)
    if path is None or obj.mesh is None or any(c.__name__ not in _CATEGORIES for c, _ in caught):
        return False
    mesh = obj._arrays or MeshArrays.of(obj.mesh)
    meta = {"name": obj.name, "scale": obj.scale, "watertight": obj.watertight, "com_method": obj.com_method,
            "warnings": [[c.__name__, m] for c, m in caught]}
    buffer = io.BytesIO()
    arrays: dict[str, Any] = {n: getattr(mesh, n) for n in ("vertices", "faces", "face_normals",
                                                                    "triangles_center", "area_faces")}
    arrays.update(meta=np.array(json.dumps(meta)), center_of_mass=np.asarray(obj.center_of_mass))
    np.savez(buffer, **arrays)  # numbers and one string: nothing pickled (read with allow_pickle=False)
    folder = os.path.dirname(path)
    try:
        os.makedirs(folder, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=".tmp-", suffix=".npz")
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(_jit_cache._seal(buffer.getvalue()))
            os.replace(tmp, path)  # whole or not at all, for a reader in another process
        except BaseException:
            _jit_cache._remove(tmp)
            raise
    except OSError:
        return False
    _prune(folder)
    return True


def _prune(folder: str) -> None:
    now = time.time()
    try:
        names = os.listdir(folder)
    except OSError:
        return
    for n in names:
        file = os.path.join(folder, n)
        try:
            if now - os.path.getmtime(file) >= _STALE_DAYS * 86400.0:
                _jit_cache._remove(file)
        except OSError:
            pass



def replay(caught: list[tuple[type[Warning], str]], *, stacklevel: int) -> None:
    """Warn again what a load warned (`stacklevel` counted from the caller of this function)."""
    for category, message in caught:
        warnings.warn(message, category, stacklevel=stacklevel + 1)
