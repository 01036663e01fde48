"""Pictures of towing arrangements (the paper's Figure 6)."""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import check_bool
from .planner import TowingPlan

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["plot_arrangements"]


def _box_faces(size: ArrayLike) -> list[NDArray[np.float64]]:
    a, b, c = np.asarray(size) / 2
    v = np.array([[x, y, z] for x in (-a, a) for y in (-b, b) for z in (-c, c)])
    idx = [[0, 1, 3, 2], [4, 5, 7, 6], [0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4], [1, 3, 7, 5]]
    return [v[i] for i in idx]


def _plan_view(ax: Axes, p: TowingPlan, size: NDArray[np.float64], rad: float, show_candidates: bool) -> None:
    """The arrangement seen from above, vehicles labelled with their elevation angles."""
    from matplotlib.patches import Circle, Rectangle

    g = p.geometry
    extent = float(np.linalg.norm(g.positions, axis=1).max())
    for e in np.unique(np.round(g.elevations, 9)):
        if e < np.pi / 2 - 1e-9:
            ax.add_patch(Circle((0, 0), extent * np.cos(e), fill=False, color="0.85", linewidth=0.6, zorder=0))
    if show_candidates:
        ax.scatter(g.positions[:, 0], g.positions[:, 1], s=4, c="0.65", zorder=1)
    a, b = size[0] / 2, size[1] / 2
    ax.add_patch(Rectangle((-a, -b), 2 * a, 2 * b, facecolor=(0.72, 0.55, 0.33, 0.6), edgecolor="0.2", zorder=2))
    for q in p.positions:
        for r in g.points:
            ax.plot([q[0], r[0]], [q[1], r[1]], color="0.3", linewidth=0.7, zorder=3)
    ax.scatter(g.points[:, 0], g.points[:, 1], s=18, c="crimson", zorder=4)
    for q, e in zip(p.positions, p.elevations):
        ax.add_patch(Circle((q[0], q[1]), rad, facecolor="0.6", edgecolor="0.3", zorder=5))
        ax.annotate(f"{np.degrees(e):.0f}\N{DEGREE SIGN}", (q[0], q[1]), xytext=(6, 6), textcoords="offset points",
                    fontsize=8, zorder=6)
    lim = 1.12 * extent
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.set_xlabel("x (seen from above; labels: elevation)", fontsize=8)
    ax.set_ylabel("y", fontsize=8)
    ax.tick_params(labelsize=7)


def plot_arrangements(plans: TowingPlan | Sequence[TowingPlan], *, titles: Sequence[str] | None = None,
                      path: str | os.PathLike[str] | None = None, show_candidates: bool = True,
                      top_view: bool = True, vehicle_radius: float | None = None,
                      figsize: tuple[float, float] | None = None, dpi: int = 120) -> Figure:
    """Draw towing arrangements side by side (the paper's Figure 6).

    Each panel shows the payload box, its attachment points (red), the candidate positions
    (small dots), the chosen vehicles as grey spheres and their ropes as lines; below it
    (with `top_view`) the same seen from above, each vehicle labelled with its elevation.

    Parameters
    ----------
    plans : TowingPlan or sequence of TowingPlan
    titles : sequence of str, optional
        One per plan; by default the load and the mean elevation.
    path : str or path-like, optional
        Save the figure there (PNG, PDF, ... by extension).
    show_candidates : bool, default True
    top_view : bool, default True
        Add a plan view under each 3-D view (3-D pictures hide the heights).
    vehicle_radius : float, optional
        Radius of the vehicle spheres; 6 % of the hemisphere radius by default.
    figsize : (float, float), optional
    dpi : int, default 120

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    if isinstance(plans, TowingPlan):
        plans = [plans]
    plans = list(plans)
    if not plans or not all(isinstance(p, TowingPlan) for p in plans):
        raise TypeError("`plans` must be a TowingPlan or a non-empty sequence of TowingPlan")
    if titles is not None:
        titles = list(titles)
        if len(titles) != len(plans):
            raise ValueError(f"`titles` must hold one title per plan ({len(plans)}), got {len(titles)}")
    show_candidates = check_bool(show_candidates, "show_candidates")
    top_view = check_bool(top_view, "top_view")
    n = len(plans)
    fig = plt.figure(figsize=figsize or (5.0 * n, 8.0 if top_view else 5.0), dpi=dpi)
    grid = fig.add_gridspec(2 if top_view else 1, n, height_ratios=[5, 3.6] if top_view else [1])
    u, v = np.mgrid[0 : 2 * np.pi : 16j, 0 : np.pi : 10j]
    sphere = np.stack([np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)])
    for k, p in enumerate(plans):
        g = p.geometry
        ax = fig.add_subplot(grid[0, k], projection="3d")
        extent = float(np.linalg.norm(g.positions, axis=1).max())
        size = g.payload_size
        if size is None:
            lo, hi = g.points.min(axis=0), g.points.max(axis=0)
            size = np.maximum(2 * np.maximum(np.abs(lo), np.abs(hi)), 0.1 * extent)
        size = np.asarray(size, dtype=float)
        ax.add_collection3d(
            Poly3DCollection(_box_faces(size), facecolor=(0.72, 0.55, 0.33, 0.6), edgecolor="0.2", linewidth=0.7)
        )
        if show_candidates:
            c = g.positions
            ax.scatter(c[:, 0], c[:, 1], c[:, 2], s=5, c="0.65", depthshade=False, label="candidate positions")
        ax.scatter(g.points[:, 0], g.points[:, 1], g.points[:, 2], s=22, c="crimson", depthshade=False,
                   label="attachment points", zorder=5)
        rad = vehicle_radius if vehicle_radius is not None else 0.06 * extent
        for i, q in enumerate(p.positions):
            for j, r in enumerate(g.points):
                ax.plot([q[0], r[0]], [q[1], r[1]], [q[2], r[2]], color="0.3", linewidth=0.8,
                        label="ropes" if i == 0 and j == 0 else None)
            ax.plot_surface(q[0] + rad * sphere[0], q[1] + rad * sphere[1], q[2] + rad * sphere[2], color="0.6",
                            shade=True, linewidth=0)
        lim = 1.05 * extent
        z_low = -0.6 * float(size[2]) - 0.05 * lim
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_zlim(z_low, lim)
        ax.set_box_aspect((1, 1, (lim - z_low) / (2 * lim)), zoom=0.95)
        ax.view_init(elev=14, azim=-62)
        ax.set_xlabel("x")
        ax.set_ylabel("y")
        ax.set_zlabel("z")
        ax.tick_params(labelsize=7)
        if titles is None:
            weight = float(g.load[2])
            title = (f"load {weight:.3g} with k = {len(p.positions)} vehicles\n"
                     f"mean elevation {np.degrees(p.mean_elevation):.1f} deg, margin {p.margin:.3g}")
            if not p.can_lift:
                title += "\nCANNOT LIFT"
        else:
            title = titles[k]
        ax.set_title(title, fontsize=10, pad=0)
        if k == 0:
            ax.scatter([], [], [], s=60, c="0.6", edgecolors="0.35", label="vehicles")
            ax.legend(loc="upper left", fontsize=7, frameon=False)
        if top_view:
            _plan_view(fig.add_subplot(grid[1, k]), p, size, rad, show_candidates)
    fig.subplots_adjust(left=0.02, right=0.97, bottom=0.05, top=0.95, wspace=0.12, hspace=-0.02)
    if path is not None:
        fig.savefig(path)
    return fig
