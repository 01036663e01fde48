"""Generate the five bundled models (airplane, shark, brain, gun, vase) deterministically.

Run from the repository root::

    python models/generate.py            # rewrites models/*.ply and the table in models/README.md
    python models/generate.py --check    # regenerates in memory and compares with the files

Each model is a watertight, consistently wound, outward-facing triangle mesh with a few
thousand faces, written as binary little-endian PLY. No boolean operations are used:

* ``vase``: a profile curve revolved about the z axis (``trimesh.creation.revolve``).
* ``brain``: a subdivided icosphere whose vertices are moved along their rays (a radial
  graph, so it cannot self-intersect): an ellipsoid with a longitudinal fissure, a
  flattened base and gyri made of a few fixed-seed spherical waves.
* ``airplane``, ``shark``, ``gun``: lofts along the x axis. At each station x the cross
  section is a star-shaped curve about the axis, ``r(x, phi)``, the ray-exit distance of
  a union of convex pieces that all contain the axis point: a super-ellipse (fuselage,
  body, slide) and thin plates (wings, fins, grip). The surface
  ``(x, r cos phi, r sin phi)`` is a graph over (x, phi) in cylindrical coordinates, so
  it is embedded; the two ends are closed by apex vertices on the axis.

Up is +z for every model (the grip of the gun points down, the fins of the shark and the
tail of the airplane up), which is what ``milpgrasp select --gravity`` assumes.
"""

import argparse
import sys
from pathlib import Path

import numpy as np
import trimesh

HERE = Path(__file__).resolve().parent
NAMES = ("airplane", "brain", "gun", "shark", "vase")


# -- lofts ---------------------------------------------------------------------------
def _superellipse_exit(phi, a, b, p):
    c, s = np.abs(np.cos(phi)), np.abs(np.sin(phi))
    return ((c / a) ** p + (s / b) ** p) ** (-1.0 / p)


def _plate_exit(phi, direction, length, half_thickness):
    """Ray-exit distance of the plate [0, length] x [-t, t] lying along angle `direction`."""
    alpha = np.angle(np.exp(1j * (phi - direction)))
    c, s = np.cos(alpha), np.abs(np.sin(alpha))
    with np.errstate(divide="ignore"):
        along = np.where(c > 1e-12, length / np.maximum(c, 1e-12), 0.0)
        across = np.where(s > 1e-12, half_thickness / np.maximum(s, 1e-12), np.inf)
    out = np.minimum(along, across)
    return np.where((c > 0) & (length > 0), out, 0.0)


def _angle_grid(n_uniform, plates, extra_radii):
    """Uniform angles plus, for each plate direction, rays that trace its flat sides."""
    phis = [np.linspace(-np.pi, np.pi, n_uniform, endpoint=False)]
    for direction, t in plates:
        offsets = np.arctan(t / np.asarray(extra_radii, dtype=float))
        phis.append(direction + np.concatenate([[0.0], offsets, -offsets]))
    phi = np.angle(np.exp(1j * np.concatenate(phis)))
    phi = np.sort(phi)
    keep = np.concatenate([[True], np.diff(phi) > 1e-3])
    phi = phi[keep]
    if phi[-1] - phi[0] > 2 * np.pi - 1e-3:
        phi = phi[:-1]
    return phi


def _loft(xs, phi, radius, apex_gap):
    """Close the loft ``(x, r cos phi, r sin phi)``; `radius` is (n_stations, n_angles)."""
    n_s, n_a = radius.shape
    ring = np.stack(
        [np.repeat(xs, n_a), (radius * np.cos(phi)).ravel(), (radius * np.sin(phi)).ravel()], axis=1
    )
    front = np.array([[xs[0] - apex_gap[0], 0.0, 0.0]])
    back = np.array([[xs[-1] + apex_gap[1], 0.0, 0.0]])
    vertices = np.vstack([ring, front, back])
    i_front, i_back = n_s * n_a, n_s * n_a + 1
    faces = []
    j = np.arange(n_a)
    jn = (j + 1) % n_a
    for s in range(n_s - 1):
        a, b = s * n_a + j, s * n_a + jn
        c, d = (s + 1) * n_a + j, (s + 1) * n_a + jn
        faces.append(np.stack([a, c, b], axis=1))
        faces.append(np.stack([b, c, d], axis=1))
    faces.append(np.stack([np.full(n_a, i_front), j, jn], axis=1))
    last = (n_s - 1) * n_a
    faces.append(np.stack([np.full(n_a, i_back), last + jn, last + j], axis=1))
    return _finish(vertices, np.vstack(faces))


def _finish(vertices, faces):
    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=True)
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def _ramp(x, x0, x1):
    return np.clip((x - x0) / (x1 - x0), 0.0, 1.0)


def airplane():
    """Fuselage, swept wings with a straight trailing edge, fin and tailplane (length 10)."""
    xs = np.linspace(0.05, 9.95, 60)
    u = xs / 10.0
    fus = 0.52 * np.clip(u / 0.14, 0, 1) ** 0.5 * np.clip((1 - u) / 0.3, 0.08, 1) ** 0.9
    fus = np.maximum(fus, 0.04)
    wing_span = np.where((xs >= 3.5) & (xs <= 6.0), np.minimum(4.6, (xs - 3.5) / 0.45), 0.0)
    fin_height = np.where((xs >= 8.2) & (xs <= 9.8), np.minimum(1.7, (xs - 8.2) / 0.4), 0.0)
    stab_span = np.where((xs >= 8.5) & (xs <= 9.8), np.minimum(1.9, (xs - 8.5) / 0.35), 0.0)
    t_wing, t_fin, t_stab = 0.09, 0.06, 0.05
    phi = _angle_grid(
        28,
        [(0.0, t_wing), (np.pi, t_wing), (np.pi / 2, t_fin)],
        [0.25, 0.6, 1.5, 3.5],
    )
    base = _superellipse_exit(phi[None, :], fus[:, None], 1.08 * fus[:, None], 2.0)
    wing = np.where(wing_span > 0, fus + wing_span, 0.0)[:, None]
    fin = np.where(fin_height > 0, fus + fin_height, 0.0)[:, None]
    stab = np.where(stab_span > 0, fus + stab_span, 0.0)[:, None]
    r = np.maximum.reduce(
        [
            base,
            _plate_exit(phi, 0.0, wing, t_wing),
            _plate_exit(phi, np.pi, wing, t_wing),
            _plate_exit(phi, np.pi / 2, fin, t_fin),
            _plate_exit(phi, 0.0, stab, t_stab),
            _plate_exit(phi, np.pi, stab, t_stab),
        ]
    )
    return _loft(xs, phi, r, (0.05, 0.05))


def shark():
    """Spindle body, raked dorsal fin, two pectoral fins and a two-lobed tail (length 10)."""
    xs = np.linspace(0.05, 9.9, 56)
    u = xs / 10.0
    body = np.sin(np.pi * np.clip(u, 0, 1) ** 0.75) ** 0.8
    a_y, a_z = 0.62 * body + 0.03, 0.8 * body + 0.03
    dorsal = np.where(xs < 5.1, 1.6 * _ramp(xs, 3.8, 5.1), 1.6 * (1 - _ramp(xs, 5.1, 5.6)))
    pectoral = np.where(xs < 3.5, 1.5 * _ramp(xs, 2.6, 3.5), 1.5 * (1 - _ramp(xs, 3.5, 3.9)))
    upper = 1.9 * _ramp(xs, 8.5, 9.9) ** 1.3
    lower = 1.0 * _ramp(xs, 8.9, 9.9) ** 1.3
    t_fin, t_tail = 0.09, 0.07
    down_l, down_r = -np.pi / 2 - 1.1, -np.pi / 2 + 1.1
    phi = _angle_grid(
        28,
        [(np.pi / 2, t_fin), (-np.pi / 2, t_tail), (down_l, t_fin), (down_r, t_fin)],
        [0.3, 0.9, 2.0],
    )
    base = _superellipse_exit(phi[None, :], a_y[:, None], a_z[:, None], 2.0)
    pieces = [base]
    for direction, length, t in [
        (np.pi / 2, np.where(dorsal > 0, a_z + dorsal, 0.0), t_fin),
        (np.pi / 2, np.where(upper > 0, a_z + upper, 0.0), t_tail),
        (-np.pi / 2, np.where(lower > 0, a_z + lower, 0.0), t_tail),
    ]:
        pieces.append(_plate_exit(phi, direction, length[:, None], t))
    for direction in (down_l, down_r):
        rb = _superellipse_exit(direction, a_y, a_z, 2.0)
        length = np.where(pectoral > 0, rb + pectoral, 0.0)
        pieces.append(_plate_exit(phi, direction, length[:, None], t_fin))
    return _loft(xs, phi, np.maximum.reduce(pieces), (0.12, 0.1))


def gun():
    """A pistol: slide and barrel, solid trigger guard, raked grip, hammer (length 7)."""
    xs = np.concatenate([np.linspace(0.0, 0.2, 3), np.linspace(0.3, 6.9, 44), [7.0]])
    slide_w, slide_h = 0.45, 0.55
    grip = np.where(
        xs < 5.9, 0.55 + 3.05 * _ramp(xs, 5.0, 5.9), np.where(xs <= 6.85, 3.6, 3.6 * (1 - _ramp(xs, 6.85, 7.0)) + 0.6)
    )
    grip = np.where(xs >= 5.0, grip, 0.0)
    guard = np.where((xs >= 3.6) & (xs <= 5.0), slide_h + 0.8 * np.sin(np.pi * _ramp(xs, 3.6, 5.0)) ** 0.5, 0.0)
    hammer = np.where((xs >= 6.5) & (xs <= 6.95), slide_h + 0.25, 0.0)
    t_grip, t_guard, t_hammer = 0.42, 0.18, 0.15
    phi = _angle_grid(32, [(-np.pi / 2, t_grip), (-np.pi / 2, t_guard)], [0.8, 1.6, 3.0])
    base = _superellipse_exit(phi[None, :], slide_w, slide_h, 4.0) * np.ones((len(xs), 1))
    r = np.maximum.reduce(
        [
            base,
            _plate_exit(phi, -np.pi / 2, grip[:, None], t_grip),
            _plate_exit(phi, -np.pi / 2, guard[:, None], t_guard),
            _plate_exit(phi, np.pi / 2, hammer[:, None], t_hammer),
        ]
    )
    return _loft(xs, phi, r, (0.04, 0.04))


def vase():
    """A solid vase: a foot, a bulging body, a narrow neck and a flared lip (height 6)."""
    z = np.linspace(0.0, 6.0, 41)
    radius = (
        0.9
        + 0.9 * np.exp(-(((z - 1.9) / 1.2) ** 2))
        - 0.45 * np.exp(-(((z - 4.7) / 0.6) ** 2))
        + 0.35 * _ramp(z, 5.2, 6.0) ** 2
    )
    radius[:3] = [0.95, 1.0, 1.02]  # a foot
    profile = np.vstack([[0.0, 0.0], np.column_stack([radius, z]), [0.0, 6.0]])
    return _finish(*_revolved(profile, 48))


def _revolved(profile, sections):
    mesh = trimesh.creation.revolve(profile, sections=sections)
    return np.asarray(mesh.vertices), np.asarray(mesh.faces)


def brain():
    """An ellipsoid with a longitudinal fissure, a flattened base and gyri (length 2)."""
    sphere = trimesh.creation.icosphere(subdivisions=4)
    u = np.asarray(sphere.vertices)
    u = u / np.linalg.norm(u, axis=1, keepdims=True)
    axes = np.array([1.0, 0.8, 0.68])
    base = 1.0 / np.sqrt(((u / axes) ** 2).sum(axis=1))
    rng = np.random.default_rng(540)  # the paper's brain is Princeton model 540
    dirs = rng.normal(size=(14, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    freq = rng.uniform(7.0, 13.0, size=14)
    phase = rng.uniform(0, 2 * np.pi, size=14)
    gyri = np.sin(u @ dirs.T * freq + phase).mean(axis=1)
    fissure = 1.0 - 0.16 * np.exp(-((u[:, 1] / 0.07) ** 2)) * np.clip((u[:, 2] + 0.3) / 0.6, 0, 1)
    flat = 1.0 - 0.18 * np.clip(-u[:, 2] - 0.45, 0, None)
    r = base * (1.0 + 0.06 * gyri) * fissure * flat
    return _finish(u * r[:, None], np.asarray(sphere.faces))


BUILDERS = {"airplane": airplane, "brain": brain, "gun": gun, "shark": shark, "vase": vase}


def check(mesh, name):
    """Raise if `mesh` is not a valid bundled model."""
    problems = []
    if not mesh.is_watertight:
        problems.append("not watertight")
    if not mesh.is_winding_consistent:
        problems.append("inconsistent winding")
    if not mesh.volume > 0:
        problems.append(f"volume {mesh.volume}")
    extent = np.linalg.norm(mesh.extents)
    if (mesh.area_faces <= 1e-9 * extent**2).any():
        problems.append("zero-area faces")
    if not 1000 <= len(mesh.faces) <= 12000:
        problems.append(f"{len(mesh.faces)} faces")
    if problems:
        raise RuntimeError(f"{name}: " + ", ".join(problems))


def build_all():
    meshes = {}
    for name in NAMES:
        mesh = BUILDERS[name]()
        check(mesh, name)
        meshes[name] = mesh
    return meshes


def _ply_bytes(mesh):
    return trimesh.exchange.ply.export_ply(mesh, encoding="binary", include_attributes=False)


def write_readme(meshes):
    rows = [
        "| model | faces | vertices | volume | extents (x, y, z) | made by |",
        "| --- | ---: | ---: | ---: | --- | --- |",
    ]
    for name in NAMES:
        m = meshes[name]
        ext = ", ".join(f"{e:.2f}" for e in m.extents)
        doc = " ".join(BUILDERS[name].__doc__.split())
        rows.append(f"| {name} | {len(m.faces)} | {len(m.vertices)} | {m.volume:.4f} | {ext} | `{name}()`: {doc} |")
    table = "\n".join(rows)
    readme = HERE / "README.md"
    text = readme.read_text() if readme.exists() else ""
    start, end = "<!-- table:start -->", "<!-- table:end -->"
    if start in text and end in text:
        head, rest = text.split(start, 1)
        _, tail = rest.split(end, 1)
        text = f"{head}{start}\n{table}\n{end}{tail}"
    else:
        text = text + f"\n{start}\n{table}\n{end}\n"
    readme.write_text(text)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="compare with the committed files instead of writing")
    args = parser.parse_args(argv)
    meshes = build_all()
    status = 0
    for name, mesh in meshes.items():
        path = HERE / f"{name}.ply"
        data = _ply_bytes(mesh)
        if args.check:
            same = path.exists() and path.read_bytes() == data
            print(f"{name}: {'ok' if same else 'DIFFERS'}")
            status |= 0 if same else 1
        else:
            path.write_bytes(data)
            print(f"{name}: {len(mesh.faces)} faces, volume {mesh.volume:.4f}, {len(data)} bytes -> {path.name}")
    if not args.check:
        write_readme(meshes)
    return status


if __name__ == "__main__":
    sys.exit(main())
