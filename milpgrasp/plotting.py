"""Pictures of an object with its chosen contacts (the paper's Figure 4).

:func:`plot_selection` draws the object (a shaded mesh, or a filled polygon), every
candidate as a small grey dot, and the chosen contacts as red dots with arrows along
their inward normals (the direction the finger pushes) and, with friction, the friction
cone of half-angle ``atan(mu)`` about that normal (two rays in the plane), drawn ending at
the contact like the arrow. The title says what was solved and how well:
:func:`selection_title` builds it from the method, status, k, metric, true quality,
friction and gravity. The 3-D viewpoint is the
direction from which most chosen contacts face the viewer (their outward normals point
towards the eye); contacts on the far side are drawn hollow and faded, since matplotlib
has no depth test between a mesh and markers.

matplotlib is imported inside the functions, with the Agg backend when none is chosen.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:
    from matplotlib.figure import Figure
    from mpl_toolkits.mplot3d.axes3d import Axes3D

    from .contacts import ContactSet
    from .objects import RigidObject

__all__ = ["plot_selection", "best_view", "selection_title", "quality_text"]

_METRIC_LABEL = {"qinf": "Q∞", "q1": "Q1"}


def _short(x: float | None) -> str:
    return "none" if x is None else format(float(x), ".4g")


def quality_text(quality: float | tuple[float, float], *, exact: bool | None = None) -> str:
    """The true quality as the summary of ``milpgrasp select`` and a plot's title spell it.

    Parameters
    ----------
    quality : float or (float, float)
        The true quality, or its certified bracket ``(lower, upper)``.
    exact : bool, optional
        The quality is exact (:attr:`milpgrasp.SelectionResult.exact`): the lower end is
        the value, whatever rounding left in the upper one (``(0, 4.96e-16)`` is ``0``).

    Returns
    -------
    str
        ``"0.3912 (exact)"``, or ``"in [0.38, 0.41] (certified)"`` for a bracket.

    Examples
    --------
    >>> quality_text((0.0, 4.959e-16), exact=True)
    '0 (exact)'
    >>> quality_text((0.38, 0.41), exact=False)
    'in [0.38, 0.41] (certified)'
    """
    q = np.asarray(quality, dtype=np.float64)
    if q.ndim == 0 or exact:
        return _short(float(np.ravel(q)[0])) + (" (exact)" if exact else "")
    lo, hi = (float(v) for v in q)
    return f"in [{_short(lo)}, {_short(hi)}] (certified)"


def selection_title(
    name: str | None = None,
    *,
    method: str | None = None,
    status: object | None = None,
    k: int | None = None,
    metric: str | None = None,
    quality: float | tuple[float, float] | None = None,
    exact: bool | None = None,
    force_closure: bool | None = None,
    friction: str | None = None,
    mu: float | None = None,
    gravity: float | ArrayLike | None = None,
) -> str:
    """A two-line title for a picture of a selection.

    Parameters
    ----------
    name : str, optional
        The object's name (a short one: a file's stem, not its path).
    method, status : str, optional
        The method and the result's status (``"optimal"``, ``"interrupted"``, ...).
    k : int, optional
    metric : {"qinf", "q1"}, optional
    quality : float or (float, float), optional
        The true quality, or its certified bracket ``(lower, upper)``.
    exact : bool, optional
        Whether `quality` is exact (else "certified" is said of the bracket).
    force_closure : bool, optional
        False adds "not force closure".
    friction : str, optional
        ``"none"``, ``"coulomb"``, ``"pyramid"``, ``"soft"`` (or any label).
    mu : float, optional
        Shown with the friction model.
    gravity : float or sequence, optional
        The load's weight, shown when given.

    Returns
    -------
    str
        Line 1 the instance (object, k, metric, friction, gravity), line 2 the answer
        (method, status, quality). Pieces left as None are left out.
    """
    head = [p for p in (
        None if name is None else str(name),
        None if k is None else f"k={int(k)}",
        None if metric is None else _METRIC_LABEL.get(metric, str(metric)),
        None if friction is None else ("frictionless" if friction in ("none", "frictionless") else
                                       f"{friction} μ={mu:g}" if mu is not None else str(friction)),
        None if gravity is None else "gravity " + (f"{gravity:g}" if np.ndim(gravity) == 0 else
                                                   "(" + ", ".join(f"{g:g}" for g in np.ravel(gravity)) + ")"),
    ) if p]
    answer = []
    if method is not None:
        answer.append(str(method) + ("" if status is None else f" ({status})"))
    elif status is not None:
        answer.append(str(status))
    if quality is not None:
        answer.append("quality " + quality_text(quality, exact=exact))  # as the summary spells it
    if force_closure is False:
        answer.append("not force closure")
    return "\n".join(line for line in (", ".join(head), ", ".join(answer)) if line)


def _fibonacci_sphere(m: int) -> NDArray[np.float64]:
    i = np.arange(m) + 0.5
    z = 1.0 - 2.0 * i / m
    phi = np.pi * (1.0 + 5.0**0.5) * i
    r = np.sqrt(1.0 - z * z)
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


def best_view(normals: ArrayLike, *, max_elevation: float = 40.0) -> tuple[float, float]:
    """The viewing direction that sees the most contacts (3-D).

    Parameters
    ----------
    normals : (n, 3) float
        Inward unit normals of the contacts to show.
    max_elevation : float, default 40
        Views steeper than this (degrees) are not considered: they flatten the picture.

    Returns
    -------
    elev, azim : float
        matplotlib's ``view_init`` angles, in degrees. A contact counts as seen when its
        outward normal makes an angle below 80 degrees with the direction to the eye; ties
        go to the view that faces them most squarely on average.
    """
    views = _fibonacci_sphere(400)
    views = views[np.abs(views[:, 2]) <= np.sin(np.radians(max_elevation))]
    facing = -np.asarray(normals) @ views.T  # cos(angle) between outward normal and eye
    seen = (facing > np.cos(np.radians(80.0))).sum(axis=0)
    score = seen + 1e-3 * np.clip(facing, 0, None).mean(axis=0)
    v = views[int(np.argmax(score))]
    return float(np.degrees(np.arcsin(np.clip(v[2], -1, 1)))), float(np.degrees(np.arctan2(v[1], v[0])))


def _view_vector(elev: float, azim: float) -> NDArray[np.float64]:
    e, a = np.radians(elev), np.radians(azim)
    return np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])


def plot_selection(
    obj: RigidObject,
    contacts: ContactSet,
    selected: Sequence[int] | NDArray[np.integer] = (),
    *,
    path: str | os.PathLike[str] | None = None,
    title: str | None = None,
    show_candidates: bool = True,
    view: tuple[float, float] | None = None,
    gravity: ArrayLike | None = None,
    mu: float | None = None,
    dpi: int = 120,
    ax: Any = None,
    **title_pieces: Any,
) -> Figure:
    """Draw `obj` with its candidate contacts and the `selected` ones with their normals.

    Parameters
    ----------
    obj : RigidObject
    contacts : ContactSet
        The candidates (indices in `selected` refer to them).
    selected : sequence of int, default ()
    path : str or path-like or binary file, optional
        Write the figure there (the format by the file's extension; PNG for a file
        object) and close it.
    title : str, optional
        Default :func:`selection_title` of `title_pieces` (none: no title).
    show_candidates : bool, default True
        Draw the unselected candidates as small grey dots.
    view : (float, float), optional
        ``(elev, azim)`` in degrees of the first panel; default :func:`best_view` of the
        selected contacts. A 3-D object gets a second panel from the opposite side.
    gravity : (dim,) float, optional
        Draw the direction of gravity as a blue arrow through the object.
    mu : float, optional
        Friction coefficient: draw the friction cone (half-angle ``atan(mu)``) about the
        inward normal of each chosen contact. None or 0: normals only.
    dpi : int, default 120
    ax : matplotlib Axes, optional
        Draw into this axes of an existing figure (a 2-D axes for a planar object, a 3-D
        one, ``projection="3d"``, for a mesh: one view, from `view` or the best one)
        instead of a new figure; the title is then the axes' title.
    **title_pieces
        ``name``, ``method``, ``status``, ``k``, ``metric``, ``quality``, ``exact``,
        ``force_closure``, ``friction``, passed to :func:`selection_title` with `mu`
        (``name`` defaults to the object's name).

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "module://matplotlib_inline.backend_inline") and path:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sel = np.asarray(selected, dtype=np.int64).reshape(-1)
    if sel.size and (sel.min() < 0 or sel.max() >= len(contacts)):
        raise ValueError(f"`selected` indices must lie in [0, {len(contacts) - 1}]")
    unknown = set(title_pieces) - {"name", "method", "status", "k", "metric", "quality", "exact", "force_closure",
                                   "friction"}
    if unknown:
        raise TypeError(f"plot_selection() got unexpected keyword argument(s) {', '.join(sorted(unknown))}")
    if mu is not None and not (np.isfinite(mu) and mu >= 0):
        raise ValueError(f"`mu` must be a finite number >= 0, got {mu!r}")
    cone = float(mu) if mu else None
    if ax is not None:
        three_d = getattr(ax, "name", "") == "3d"
        if obj.is_planar == three_d:
            raise ValueError("`ax` must be a 2-D axes for a planar object and a 3-D axes (projection='3d') "
                             f"for a mesh; got a {'3-D' if three_d else '2-D'} axes for a "
                             f"{'planar object' if obj.is_planar else 'mesh'}")
        fig = ax.figure
        if obj.is_planar:
            _draw_planar(ax, obj, contacts, sel, show_candidates, cone)
        else:
            if view is None:
                view = best_view(contacts.normals[sel] if sel.size else contacts.normals)
            _draw_mesh_view(ax, plt, obj, contacts, sel, show_candidates, view[0], view[1], gravity, legend=True,
                            mu=cone)
    elif obj.is_planar:
        fig = _plot_planar(plt, obj, contacts, sel, show_candidates, cone)
    else:
        fig = _plot_mesh(plt, obj, contacts, sel, show_candidates, view, gravity, cone)
    if title is None and title_pieces:
        friction = title_pieces.get("friction")
        title_pieces.setdefault("name", obj.name)
        title = selection_title(**title_pieces, mu=mu if friction not in (None, "none", "frictionless") else None,
                                gravity=None)
    if title:
        if ax is not None:
            ax.set_title(title, fontsize=9)
        else:
            fig.suptitle(title, fontsize=10.5)
    if path is not None:
        fig.savefig(path, dpi=dpi)
        if ax is None:  # a figure of the caller's stays open
            plt.close(fig)
    return fig


def _cone_rays(normal: NDArray[np.float64], mu: float) -> list[NDArray[np.float64]]:
    """The two unit directions, outwards from a planar contact, of its friction cone's edges."""
    t = np.array([normal[1], -normal[0]])
    c = 1.0 / np.hypot(1.0, mu)
    return [-(c * normal + s * c * mu * t) for s in (1.0, -1.0)]


def _cone_surface(point: NDArray[np.float64], normal: NDArray[np.float64], mu: float, height: float, segments: int = 18) -> list[NDArray[np.float64]]:
    """Triangles of the friction cone with apex at `point`, opening outwards along -`normal`."""
    from .contacts import tangent_frames

    t1, t2 = tangent_frames(normal[None, :])[0]
    phi = np.linspace(0.0, 2.0 * np.pi, segments + 1)
    rim = point - height * normal + height * mu * (np.cos(phi)[:, None] * t1 + np.sin(phi)[:, None] * t2)
    return [np.array([point, rim[i], rim[i + 1]]) for i in range(segments)]


def _plot_planar(
    plt: Any, obj: RigidObject, contacts: ContactSet, sel: NDArray[np.int64], show_candidates: bool,
    mu: float | None = None,
) -> Figure:
    fig, ax = plt.subplots(figsize=(6.5, 6))
    _draw_planar(ax, obj, contacts, sel, show_candidates, mu)
    fig.tight_layout()
    return fig


def _draw_planar(
    ax: Any, obj: RigidObject, contacts: ContactSet, sel: NDArray[np.int64], show_candidates: bool,
    mu: float | None = None,
) -> None:
    polygon = obj.vertices  # a planar object's vertices are its polygon
    poly = np.vstack([polygon, polygon[:1]])
    ax.fill(poly[:, 0], poly[:, 1], color="0.85", edgecolor="0.3", linewidth=1.2)
    com = obj.center_of_mass
    ax.plot(*com, marker="+", color="k", markersize=10, label="centre of mass")
    rest = np.setdiff1d(np.arange(len(contacts)), sel)
    if show_candidates and rest.size:
        ax.plot(*contacts.points[rest].T, ".", color="0.45", markersize=4, label="candidates")
    if sel.size:
        p, n = contacts.points[sel], contacts.normals[sel]
        length = 0.18 * obj.scale
        tail = p - length * n
        ax.quiver(tail[:, 0], tail[:, 1], length * n[:, 0], length * n[:, 1], angles="xy", scale_units="xy",
                  scale=1.0, color="tab:red", width=0.006)
        if mu is not None:
            for i, (pi, ni) in enumerate(zip(p, n)):
                for j, ray in enumerate(_cone_rays(ni, mu)):
                    end = pi + 0.8 * length * ray
                    ax.plot([pi[0], end[0]], [pi[1], end[1]], color="tab:orange", linewidth=1.3,
                            label=f"friction cone (μ={mu:g})" if i == j == 0 else None)
        ax.plot(*p.T, "o", color="tab:red", markersize=6, label=f"selected ({sel.size})")
    ax.set_aspect("equal")
    pad = 0.3 * obj.scale
    lo, hi = polygon.min(axis=0) - pad, polygon.max(axis=0) + pad
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.legend(loc="upper right", fontsize=8)


def _plot_mesh(
    plt: Any, obj: RigidObject, contacts: ContactSet, sel: NDArray[np.int64], show_candidates: bool,
    view: tuple[float, float] | None, gravity: ArrayLike | None, mu: float | None = None,
) -> Figure:
    fig = plt.figure(figsize=(11, 5.6))
    if view is None:
        normals_for_view = contacts.normals[sel] if sel.size else contacts.normals
        view = best_view(normals_for_view)
    elev, azim = view
    views = [(elev, azim), (-elev, azim + 180.0)]
    for i, (e, a) in enumerate(views):
        ax = fig.add_subplot(1, 2, i + 1, projection="3d")
        _draw_mesh_view(ax, plt, obj, contacts, sel, show_candidates, e, a, gravity, legend=(i == 0), mu=mu)
        ax.set_title(("best view" if i == 0 else "opposite side") + f" (elev {e:.0f}, azim {a % 360:.0f})",
                     fontsize=9)
    fig.subplots_adjust(left=0.0, right=1.0, bottom=0.0, top=0.86, wspace=0.0)  # room for a two-line title
    return fig


def _draw_mesh_view(
    ax: Axes3D, plt: Any, obj: RigidObject, contacts: ContactSet, sel: NDArray[np.int64], show_candidates: bool,
    elev: float, azim: float, gravity: ArrayLike | None, legend: bool, mu: float | None = None,
) -> None:
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    ax.computed_zorder = False
    mesh = obj.mesh
    eye = _view_vector(elev, azim)
    light = eye + np.array([0.0, 0.0, 0.6])
    light /= np.linalg.norm(light)
    if mesh is None:  # a point cloud: its points, shaded by their normals, far ones first
        cloud = np.asarray(obj.vertices)
        shade = 0.35 + 0.6 * np.clip(-np.asarray(obj.inward_normals) @ light, 0.0, 1.0)
        order = np.argsort(cloud @ eye)
        ax.scatter(*cloud[order].T, s=3, c=plt.cm.Greys_r(0.15 + 0.7 * shade[order]), depthshade=False, zorder=1)
    else:
        _draw_triangles(ax, plt, mesh, eye, light, Poly3DCollection)
    _draw_contacts(ax, obj, contacts, sel, show_candidates, eye, gravity, legend, mu, elev, azim, Poly3DCollection)


def _draw_triangles(ax: Axes3D, plt: Any, mesh: Any, eye: NDArray[np.float64], light: NDArray[np.float64],
                    Poly3DCollection: Any) -> None:
    outward = np.asarray(mesh.face_normals)
    shade = 0.35 + 0.6 * np.clip(outward @ light, 0.0, 1.0)
    colors = plt.cm.Greys_r(0.15 + 0.7 * shade)
    colors[:, 3] = 1.0
    tri = np.asarray(mesh.triangles)
    # painter's order within the mesh: far faces first
    order = np.argsort(tri.mean(axis=1) @ eye)
    ax.add_collection3d(Poly3DCollection(tri[order], facecolors=colors[order], edgecolors="none", zorder=1))


def _draw_contacts(ax: Axes3D, obj: RigidObject, contacts: ContactSet, sel: NDArray[np.int64], show_candidates: bool,
                   eye: NDArray[np.float64], gravity: ArrayLike | None, legend: bool, mu: float | None,
                   elev: float, azim: float, Poly3DCollection: Any) -> None:
    pts, nrm = contacts.points, contacts.normals
    facing = -(nrm @ eye) > 0.0
    rest = np.setdiff1d(np.arange(len(contacts)), sel)
    if show_candidates and rest.size:
        front = rest[facing[rest]]
        ax.scatter(*pts[front].T, s=6, color="0.2", depthshade=False, zorder=3, label="candidates")
    if sel.size:
        length = 0.25 * obj.scale
        front, back = sel[facing[sel]], sel[~facing[sel]]
        if front.size:
            tail = pts[front] - length * nrm[front]
            ax.quiver(*tail.T, *(length * nrm[front]).T, color="tab:red", linewidth=1.8,
                      arrow_length_ratio=0.3, zorder=4)
            if mu is not None:
                cones = [tri for i in front for tri in _cone_surface(pts[i], nrm[i], mu, 0.8 * length)]
                ax.add_collection3d(Poly3DCollection(cones, facecolors=(1.0, 0.55, 0.1, 0.35),
                                                     edgecolors="none", zorder=4))
                ax.plot([], [], color="tab:orange", alpha=0.6, linewidth=6, label=f"friction cone (μ={mu:g})")
            ax.scatter(*pts[front].T, s=40, color="tab:red", edgecolor="k", linewidth=0.6, depthshade=False,
                       zorder=5, label="chosen contact + normal force")
        if back.size:
            ax.scatter(*pts[back].T, s=30, facecolor="none", edgecolor="tab:red", alpha=0.45, linewidth=1.0,
                       depthshade=False, zorder=5, label="chosen, far side")
    verts = np.asarray(obj.vertices)
    lo, hi = verts.min(axis=0), verts.max(axis=0)
    centre = 0.5 * (lo + hi)
    half = 0.5 * float(np.max(hi - lo)) * 1.0 + 0.1 * obj.scale
    if gravity is not None and np.linalg.norm(gravity) > 0:
        g = np.asarray(gravity, dtype=float) / np.linalg.norm(gravity)
        start = centre - 0.5 * half * g
        ax.quiver(*start, *(0.9 * half * g), color="tab:blue", linewidth=2.2, arrow_length_ratio=0.2, zorder=6,
                  label="gravity")
    ax.view_init(elev=elev, azim=azim)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1, 1, 1), zoom=1.25)
    ax.set_axis_off()
    if legend:
        ax.legend(loc="lower left", fontsize=8, framealpha=0.9)
