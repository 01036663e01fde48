"""Reading shape files: the format from a file's first bytes (:func:`sniff_format`), meshes
through trimesh (or from the mesh cache, :mod:`.cache`, when the same file was read before),
point clouds (a PLY without faces, ``.xyz`` / ``.txt``, ``.npy``)."""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from .._interrupt import import_deferred
from .._logging import get_logger
from . import cache
from .rigid import RigidObject
from .clouds import point_cloud_object
from .meshes import _build

__all__ = ["sniff_format", "MESH_FORMATS", "CLOUD_FORMATS"]

#: File extensions load_object reads (through trimesh).
MESH_FORMATS = ("obj", "stl", "off", "ply", "glb", "gltf")
#: Point-cloud files load_object reads (a PLY without faces is a point cloud too).
CLOUD_FORMATS = ("xyz", "txt", "npy")

_log = get_logger("milpgrasp.objects")  # the name its records had before the package was split


def _one_line(text: object) -> str:
    return " ".join(str(text).split())


_OBJ_KEYWORDS = (b"v", b"vn", b"vt", b"vp", b"f", b"o", b"g", b"s", b"l", b"p", b"mtllib", b"usemtl")


def sniff_format(path: str | os.PathLike[str]) -> str | None:
    """The mesh format of the file at `path` from its first bytes, or None.

    Parameters
    ----------
    path : str or path-like

    Returns
    -------
    {"ply", "off", "glb", "gltf", "stl", "obj"} or None
        A binary STL is recognised by its size (84 bytes plus 50 per triangle, the count
        stored at byte 80), an ASCII one by ``solid`` followed by ``facet``; OBJ by its
        first statements (``v``, ``f``, ``o``, ...); None when nothing matches. The
        file's extension is not consulted: a PLY file named ``.stl`` is a PLY mesh.
    """
    path = Path(path)
    size = path.stat().st_size
    with open(path, "rb") as fh:
        head = fh.read(4096)
    if head.startswith(b"glTF"):
        return "glb"
    if size >= 84:
        count = int.from_bytes(head[80:84], "little")
        if 84 + 50 * count == size:
            return "stl"
    text = head.lstrip()
    if text.startswith(b"ply") and text[3:4] in (b"\n", b"\r"):
        return "ply"
    first = text.split(None, 1)[0] if text else b""
    if first in (b"OFF", b"COFF", b"NOFF", b"CNOFF", b"STOFF", b"4OFF", b"nOFF"):
        return "off"
    if first == b"solid" and b"facet" in text:
        return "stl"
    if text.startswith(b"{") and b'"asset"' in head:
        return "gltf"
    statements = [line.split(None, 1)[0] for line in text.splitlines()[:-1] if line.strip()
                  and not line.lstrip().startswith(b"#")]
    if statements and all(s in _OBJ_KEYWORDS for s in statements) and (b"v" in statements or b"f" in statements):
        return "obj"
    if not statements and text.startswith(b"#") and b"\nv " in head:
        return "obj"
    return None


def _load_file(path: Path, *, name: str, repair: bool, center_of_mass: NDArray[np.float64] | None = None) -> RigidObject:
    if path.is_dir():
        raise IsADirectoryError(f"`source` {str(path)!r} is a directory; expected a mesh file")
    suffix = path.suffix.lower().lstrip(".")
    if suffix not in MESH_FORMATS:
        raise ValueError(
            f"`source` {str(path)!r}: unknown mesh format {suffix!r}; expected one of "
            + ", ".join(MESH_FORMATS)
        )
    try:
        size = path.stat().st_size
        with open(path, "rb") as fh:
            data = fh.read()
    except OSError as exc:
        raise OSError(f"`source` {str(path)!r} cannot be read ({_one_line(exc.strerror or exc)})") from None
    if size == 0:
        raise ValueError(f"`source` {str(path)!r} is empty; expected a {suffix.upper()} mesh")
    file_type = sniff_format(path)
    if file_type is None:
        raise ValueError(
            f"`source` {str(path)!r} does not look like a mesh file: its first bytes are those of none of "
            "PLY, OFF, OBJ, STL (ASCII or binary), GLB or GLTF"
        )
    if file_type != suffix and {file_type, suffix} != {"glb", "gltf"}:
        _log.info("%s holds a %s mesh despite its .%s name; reading it as %s", path, file_type.upper(), suffix,
                  file_type.upper())
    key = None
    if file_type != "gltf":  # (a GLTF may read side files its bytes do not show)
        key = cache.entry_key(data, name=name, repair=repair, file_type=file_type)
        kept = cache.load_entry(key, source=str(path))
        if kept is not None:  # read before: no trimesh
            cache.replay(kept[1], stacklevel=3)
            return kept[0]
    trimesh = import_deferred("trimesh")  # trimesh's imports swallow a Ctrl-C (see _interrupt)
    if file_type == "ply":
        cloud = _ply_cloud(path, trimesh)
        if cloud is not None:
            return point_cloud_object(cloud[0], cloud[1], center_of_mass=center_of_mass, name=name,
                                      source=str(path), stacklevel=4)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if file_type == "gltf":  # may reference side files: let trimesh resolve them from the path
                loaded = trimesh.load(str(path), force="mesh", process=False)
            else:
                with open(path, "rb") as fh:
                    loaded = trimesh.load(fh, file_type=file_type, force="mesh", process=False)
    except Exception as exc:  # trimesh's loaders raise anything from IndexError to KeyError
        raise ValueError(
            f"`source` {str(path)!r} is not a readable {file_type.upper()} mesh "
            f"({type(exc).__name__}: {_one_line(exc)[:200]})"
        ) from None
    if not isinstance(loaded, trimesh.Trimesh) or len(getattr(loaded, "faces", ())) == 0:
        raise ValueError(f"`source` {str(path)!r} holds no triangles; expected a {suffix.upper()} triangle mesh")
    vertices = np.asarray(loaded.vertices, dtype=np.float64)
    faces = np.asarray(loaded.faces, dtype=np.int64)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        obj = _build(vertices, faces, name=name, source=str(path), repair=repair, label=f"`source` {str(path)!r}",
                     stacklevel=5)
    said = [(w.category, str(w.message)) for w in caught]
    if key is not None:
        cache.store_entry(key, obj, said)
    cache.replay(said, stacklevel=3)
    return obj


def _ply_cloud(path: Path, trimesh: object) -> tuple[NDArray[np.float64], NDArray[np.float64] | None] | None:
    """A PLY file without faces: ``(points, normals or None)``; None for a mesh."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            with open(path, "rb") as fh:
                loaded = trimesh.load(fh, file_type="ply", process=False)  # type: ignore[attr-defined]
    except Exception:
        return None  # the mesh path reports what is wrong
    if type(loaded).__name__ != "PointCloud":
        return None
    points = np.asarray(loaded.vertices, dtype=np.float64)
    normals = None
    raw = loaded.metadata.get("_ply_raw", {}).get("vertex", {}).get("data")
    names = (raw.keys() if isinstance(raw, dict) else (getattr(getattr(raw, "dtype", None), "names", None) or ()))
    if raw is not None and all(c in names for c in ("nx", "ny", "nz")):
        normals = np.column_stack([np.asarray(raw[c], dtype=np.float64).reshape(-1) for c in ("nx", "ny", "nz")])
    return points, normals


def _load_cloud_text(path: Path, center_of_mass: NDArray[np.float64] | None) -> RigidObject:
    """A ``.xyz`` / ``.txt`` (3 or 6 columns, whitespace or commas) or ``.npy`` point cloud."""
    if path.is_dir():
        raise IsADirectoryError(f"`source` {str(path)!r} is a directory; expected a point-cloud file")
    suffix = path.suffix.lower()
    try:
        if suffix == ".npy":
            data = np.load(path, allow_pickle=False)
        else:
            text = path.read_text()
            rows = [line.replace(",", " ").split() for line in text.splitlines()
                    if line.strip() and not line.lstrip().startswith(("#", "//"))]
            widths = {len(r) for r in rows}
            if len(widths) > 1:
                raise ValueError(f"rows have {sorted(widths)} columns")
            data = np.array(rows, dtype=np.float64)
    except OSError as exc:
        raise OSError(f"`source` {str(path)!r} cannot be read ({_one_line(exc.strerror or exc)})") from None
    except ValueError as exc:
        raise ValueError(f"`source` {str(path)!r} is not a point cloud of 3 or 6 numeric columns ({_one_line(exc)})") from None
    if data.ndim != 2 or data.shape[1] not in (3, 6):
        raise ValueError(f"`source` {str(path)!r} must hold an (n, 3) or (n, 6) array (x y z [nx ny nz]), "
                         f"got shape {data.shape}")
    normals = data[:, 3:6] if data.shape[1] == 6 else None
    return point_cloud_object(data[:, :3], normals, center_of_mass=center_of_mass, name=path.stem,
                              source=str(path), stacklevel=4)
