"""The paper's figures from sweep results (:mod:`milpgrasp.sweeps` rows).

* :func:`figure_quality` -- Figure 2: Q∞ against k per method, averaged over the objects,
  with the spread over the objects shaded;
* :func:`figure_time` -- Figure 3: wall time against k per method, log scale; for the exact
  methods the time to proof, each run drawn (hollow: stopped at its limit without a proof);
* :func:`figure_anytime` -- incumbent and proven bound against time for the exact methods
  on the instances where they took longest;
* :func:`figure_gravity` -- Figure 4: the contacts SATURATE chooses on an object without
  and with gravity.

:func:`plot_results` writes the first three (and Figure 4 on request) as PNGs. Every
function takes the rows as dictionaries (see :func:`milpgrasp.sweeps.read_results`) and
returns the matplotlib Figure; nothing is shown on screen.
"""

from __future__ import annotations

import math
import os
from collections import defaultdict
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

from ._logging import get_logger, progress

_log = get_logger(__name__)

#: A sweep row (see :mod:`milpgrasp.sweeps`): settings and outcome of one run, as read from JSON.
Row = dict[str, Any]

__all__ = [
    "method_color",
    "select_rows",
    "figure_quality",
    "figure_time",
    "figure_anytime",
    "figure_gravity",
    "plot_results",
    "short_name",
]

_COLORS = {
    "saturate": "#1f77b4",
    "saturate+polish": "#17becf",
    "greedy": "#9467bd",
    "random": "#7f7f7f",
    "uniform": "#bcbd22",
    "bnb": "#d62728",
    "dsearch": "#2f4f4f",
    "milp": "#ff7f0e",
    "cover": "#8c564b",
    "cvxpy": "#e377c2",
    "pyomo": "#2ca02c",
    "brute": "#000000",
}
_ORDER = list(_COLORS)
_MARKERS = {"bnb": "s", "dsearch": "P", "milp": "D", "saturate": "o", "saturate+polish": "^", "random": "x",
            "uniform": "v"}
_QLABEL = {"qinf": "Q∞", "q1": "Q1"}
# what figure_quality can plot, and its name on the axis
_VALUES = {"quality": "true value", "grid_margin": "grid value"}


def method_color(method: str) -> str:
    """The colour a method has in every figure."""
    if method in _COLORS:
        return _COLORS[method]
    return f"C{abs(hash(method)) % 10}"


def _plt() -> Any:
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "pdf", "svg", "cairo", "module://matplotlib_inline.backend_inline"):
        try:
            matplotlib.use("Agg")
        except Exception:  # pragma: no cover - backend already fixed by the user
            pass
    import matplotlib.pyplot as plt

    return plt


def select_rows(rows: Iterable[Row], **where: Any) -> list[Row]:
    """Rows without errors whose settings equal every ``where`` value.

    A ``where`` value of None is ignored. Example: ``select_rows(rows, metric="qinf",
    gravity=0.0)``.
    """
    out = []
    for row in rows:
        if row.get("status") == "error" or row.get("quality") is None:
            continue
        if all(v is None or row.get(k) == v for k, v in where.items()):
            out.append(row)
    return out


def _methods_in(rows: Iterable[Row]) -> list[str]:
    found = {row["method"] for row in rows}
    return [m for m in _ORDER if m in found] + sorted(found - set(_ORDER))


def _exact_methods(rows: Iterable[Row]) -> list[str]:
    """The methods of `rows` that prove bounds (a row of theirs carries one), in the figures' order."""
    rows = list(rows)
    return [m for m in _methods_in(rows) if any(r["method"] == m and r.get("bound") is not None for r in rows)]


def _per_model(
    rows: Sequence[Row], value: Callable[[Row], float | None]
) -> dict[str, dict[int, dict[Any, float]]]:
    """{method: {k: {instance: value}}}: the spread is over objects, or over seeds when
    there is a single object (several seeds of one object are averaged per object)."""
    acc: defaultdict[str, defaultdict[int, defaultdict[Any, list[float]]]] = defaultdict(
        lambda: defaultdict(lambda: defaultdict(list)))
    single = len({row["model"] for row in rows}) == 1
    for row in rows:
        v = value(row)
        if v is not None and np.isfinite(v):
            acc[row["method"]][row["k"]][row.get("seed") if single else row["model"]].append(v)
    return {m: {k: {o: float(np.mean(v)) for o, v in byk.items()} for k, byk in d.items()} for m, d in acc.items()}


def short_name(model: str | os.PathLike[str]) -> str:
    """A model's name for a title: a mesh path's file stem, a bundled name as it is."""
    text = str(model)
    path = Path(text)
    if "/" in text or "\\" in text or path.suffix.lower().lstrip(".") in ("obj", "stl", "off", "ply", "glb", "gltf"):
        return path.stem
    return text


def _integer_k_axis(ax: Axes, ks: Sequence[int] = ()) -> None:
    """Integer ticks on the k axis: the sweep's own k when there are few (one k: 6.96-7.04 otherwise)."""
    from matplotlib.ticker import MaxNLocator

    ks = sorted({int(k) for k in ks})
    if 0 < len(ks) <= 12:
        ax.set_xticks(ks)
        if len(ks) == 1:
            ax.set_xlim(ks[0] - 1, ks[0] + 1)
    else:
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))


def _dodge(i: int, n: int, step: float, one_k: bool) -> float:
    """The x offset of method `i` of `n`: the bars always, the markers too when the sweep has one k
    (where every method's marker would sit on the same spot)."""
    return (i - (n - 1) / 2) * (0.12 if one_k else 0.09) * step


def _title_suffix(rows: Sequence[Row]) -> tuple[str, str]:
    models = sorted({short_name(row["model"]) for row in rows})
    seeds = sorted({row.get("seed") for row in rows}, key=lambda s: (s is None, s or 0))  # (a hand-made row: none)
    # rows without a candidate count (None) last: None and int do not compare
    cands = sorted({row.get("candidates") for row in rows}, key=lambda c: (c is None, c or 0))
    if len(models) == 1:
        over = f"{models[0]}, {len(seeds)} seed{'s' if len(seeds) != 1 else ''}"
        spread = "seeds"
    else:
        over = f"{len(models)} objects" + (f" x {len(seeds)} seeds" if len(seeds) > 1 else "")
        spread = "objects"
    return f"{over}, {'/'.join(map(str, cands))} candidates", spread


def _single_setting(rows: Sequence[Row]) -> str:
    """The metric of the rows (the figures compare methods at one setting)."""
    metrics = sorted({row["metric"] for row in rows})
    if len(metrics) != 1:
        raise ValueError(f"`rows` mix metrics {metrics}: select one with select_rows(rows, metric=...)")
    return metrics[0]


def _sweep_axes(rows: Iterable[Row], ax: Axes | None) -> tuple[list[Row], Figure, Axes]:
    """The successful rows, and the figure and axes of a k-sweep plot (new ones unless `ax`)."""
    rows = select_rows(rows)
    if not rows:
        raise ValueError("`rows` holds no successful runs to plot")
    # an Axes of a SubFigure is not supported: the figures call the root figure's tight_layout
    fig = cast("Figure", ax.figure) if ax is not None else _plt().figure(figsize=(8.2, 4.6), dpi=120)
    return rows, fig, ax or fig.add_subplot()


def figure_quality(rows: Iterable[Row], *, ax: Axes | None = None, value: str = "quality") -> Figure:
    """Figure 2: mean quality against k per method, shaded between the objects' min and max.

    Parameters
    ----------
    rows : list of dict
        Sweep rows at one metric (filter with :func:`select_rows`).
    ax : matplotlib Axes, optional
    value : {"quality", "grid_margin"}, default "quality"
        The value plotted: the chosen sets' true quality, or their margin on the sampled
        directions (the grid value the paper's Figure 2 shows).

    Returns
    -------
    matplotlib.figure.Figure
    """
    if value not in _VALUES:
        raise ValueError(f"`value` must be one of {', '.join(map(repr, _VALUES))}, got {value!r}")
    rows, fig, ax = _sweep_axes(rows, ax)
    metric = _single_setting(rows)
    data = _per_model(rows, lambda r: r.get(value))
    methods = [m for m in _methods_in(rows) if m in data]  # rows written before grid_margin existed lack it
    if not methods:
        raise ValueError(f"`rows` hold no {value!r} values to plot")
    all_k = sorted({k for m in methods for k in data.get(m, {})})
    step = float(min(np.diff(all_k))) if len(all_k) > 1 else 1.0
    one_k = len(all_k) == 1
    for i, method in enumerate(methods):
        ks = sorted(data[method])
        vals = [list(data[method][k].values()) for k in ks]
        mean = np.array([np.mean(v) for v in vals])
        color = method_color(method)
        # the spread as dodged min-max bars, so that six methods stay readable
        dodge = _dodge(i, len(methods), step, one_k)
        ax.plot(np.asarray(ks) + (dodge if one_k else 0.0), mean, marker=_MARKERS.get(method, "."), color=color,
                label=method, lw=1.8, zorder=3)
        lo, hi = mean - [min(v) for v in vals], [max(v) for v in vals] - mean
        ax.errorbar(np.asarray(ks) + dodge, mean, yerr=[lo, hi], fmt="none", ecolor=color, elinewidth=1, capsize=2, alpha=0.6)
    ax.set_xlabel("k, number of contacts")
    _integer_k_axis(ax, all_k)
    ax.set_ylabel(f"{_QLABEL.get(metric, metric)}, {_VALUES[value]} (normalised wrench units)")
    over, spread = _title_suffix(rows)
    ax.set_title(f"Quality ({_VALUES[value]}) against k: mean over {over}\nbars: min-max over {spread}", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.set_ylim(bottom=0)
    ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=9)
    fig.tight_layout()
    return fig


def figure_time(rows: Iterable[Row], *, ax: Axes | None = None) -> Figure:
    """Figure 3: wall time against k per method (median over the objects), log scale.

    For a heuristic the line is its run time, shaded between the objects' min and max. For an
    exact method (one whose rows carry a proven bound) the time is the time to proof: each run
    is drawn too, filled where it proved its set optimal and hollow where it stopped at its
    limit without a proof (its time is then the limit, not a measurement); the legend counts
    the proofs, and a median at the limit means that at most half the objects were proven.
    The labels of the exact methods' lines say how many of their runs were proven.

    Parameters
    ----------
    rows : list of dict
    ax : matplotlib Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    rows, fig, ax = _sweep_axes(rows, ax)
    data = _per_model(rows, lambda r: max(r["wall_time"], 1e-5))
    limits = sorted({r["options"].get("time_limit") for r in rows if r.get("options", {}).get("time_limit")})
    methods = _methods_in(rows)
    exact = _exact_methods(rows)
    all_k = sorted({k for m in methods for k in data.get(m, {})})
    one_k = len(all_k) == 1
    step = float(min(np.diff(all_k))) if len(all_k) > 1 else 1.0
    for i, method in enumerate(methods):
        ks = sorted(data[method])
        vals = [list(data[method][k].values()) for k in ks]
        color = method_color(method)
        marker = _MARKERS.get(method, ".")
        if one_k:  # one k: dodged markers with min-max bars (a band of zero width shows nothing)
            x = ks[0] + _dodge(i, len(methods), 1.0, True)
            med = np.median(vals[0])
            ax.plot([x], [med], marker=marker, color=color, label=method, lw=1.8)
            ax.errorbar([x], [med], yerr=[[med - min(vals[0])], [max(vals[0]) - med]], fmt="none", ecolor=color,
                        elinewidth=1, capsize=2, alpha=0.6)
        else:
            label = method
            if method in exact:
                runs = [r for r in rows if r["method"] == method]
                label += f" ({sum(r.get('status') == 'optimal' for r in runs)}/{len(runs)} proven)"
            ax.plot(ks, [np.median(v) for v in vals], marker=marker, color=color, label=label, lw=1.8,
                    ms=4 if method in exact else 6)
            if method not in exact:
                ax.fill_between(ks, [min(v) for v in vals], [max(v) for v in vals], color=color, alpha=0.08, lw=0)
        if method in exact:
            runs = [r for r in rows if r["method"] == method]
            dodge = _dodge(exact.index(method), len(exact), step, True)
            proven = [r for r in runs if r.get("status") == "optimal"]
            stopped = [r for r in runs if r.get("status") != "optimal"]
            ax.scatter([r["k"] + dodge for r in proven], [max(r["wall_time"], 1e-5) for r in proven], marker=marker,
                       s=22, color=color, alpha=0.75, zorder=4)
            ax.scatter([r["k"] + dodge for r in stopped], [max(r["wall_time"], 1e-5) for r in stopped], marker=marker,
                       s=22, facecolors="none", edgecolors=color, alpha=0.75, zorder=4)
    for limit in limits:
        ax.axhline(limit, color="k", ls=":", lw=1)
        ax.annotate(f"time limit {limit:g} s", (ax.get_xlim()[0], limit), xytext=(4, 3), textcoords="offset points", fontsize=8)
    ax.set_yscale("log")
    ax.set_xlabel("k, number of contacts")
    _integer_k_axis(ax, all_k)
    ax.set_ylabel("wall time per run (s, log scale)")
    over, spread = _title_suffix(rows)
    title = f"Run time against k: median over {over}"
    if exact:
        title += "\nexact methods: time to proof, a marker per run (hollow: stopped at the limit)"
    elif not one_k:
        title += f"\nshaded: min-max over {spread}"
    ax.set_title(title, fontsize=10)
    ax.grid(True, which="both", alpha=0.25)
    ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=9)
    fig.tight_layout()
    return fig


def _instance(row: Row) -> tuple[Any, ...]:
    return (row["model"], row["k"], row.get("seed"), row.get("metric"), row.get("friction"), row.get("gravity"))


def figure_anytime(rows: Iterable[Row], *, methods: Sequence[str] = ("bnb", "dsearch", "milp"),
                   n_panels: int = 4) -> Figure:
    """Incumbent and proven bound against time for the exact methods.

    Panels are spread over k (for each chosen k, the instance where `methods` took longest
    or left the largest gap): the incumbent margin as a solid step line, the proven upper
    bound as a dashed one.

    Parameters
    ----------
    rows : list of dict
    methods : sequence of str, default ("bnb", "dsearch", "milp")
    n_panels : int, default 4

    Returns
    -------
    matplotlib.figure.Figure
    """
    rows = [r for r in select_rows(rows) if r["method"] in methods and r.get("history")]
    methods = [m for m in methods if any(r["method"] == m for r in rows)]
    if not rows:
        raise ValueError(f"`rows` holds no runs of {list(methods)} with an anytime history")
    by_instance: defaultdict[tuple[Any, ...], dict[str, Row]] = defaultdict(dict)
    for row in rows:
        by_instance[_instance(row)][row["method"]] = row
    def hardness(item: tuple[tuple[Any, ...], dict[str, Row]]) -> tuple[float, float]:
        runs = item[1].values()
        return (max(r["wall_time"] for r in runs), max((r.get("gap") or 0.0) for r in runs))

    # panels spread over k: for each chosen k, the instance where the exact methods struggled most
    ks = sorted({inst[1] for inst in by_instance})
    picks = [ks[int(round(i))] for i in np.linspace(0, len(ks) - 1, min(n_panels, len(ks)))]
    ranked = []
    for k in dict.fromkeys(picks):
        ranked.append(max(((i, pm) for i, pm in by_instance.items() if i[1] == k), key=hardness))
    if len(ranked) < n_panels:  # fewer distinct k than panels: fill with the hardest others
        rest = sorted((it for it in by_instance.items() if it not in ranked), key=hardness, reverse=True)
        ranked += rest[: n_panels - len(ranked)]
    plt = _plt()
    ncols = min(2, len(ranked))
    nrows = math.ceil(len(ranked) / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(6 * ncols, 3.6 * nrows), dpi=110, squeeze=False)
    for ax, (inst, per_method) in zip(axes.flat, ranked):
        tmin = 1e-3
        for method in [m for m in methods if m in per_method]:
            row = per_method[method]
            hist = np.array([[t, a if a is not None else np.nan, b if b is not None else np.nan] for t, a, b in row["history"]], dtype=float)
            end = max(row["wall_time"], hist[-1, 0])
            t = np.append(np.maximum(hist[:, 0], tmin), max(end, tmin))
            inc = np.append(hist[:, 1], hist[-1, 1])
            bnd = np.append(hist[:, 2], hist[-1, 2])
            color = method_color(method)
            ax.step(t, inc, where="post", color=color, lw=1.8, label=f"{method} incumbent")
            ax.step(t, bnd, where="post", color=color, lw=1.4, ls="--", label=f"{method} bound")
            ax.plot([t[-1]], [inc[-1]], marker="o" if row["status"] == "optimal" else "x", color=color, ms=6)
        ax.set_xscale("log")
        model, k, seed = inst[:3]
        ax.set_title(f"{short_name(model)}, k={k}, seed {seed} ({inst[3]})", fontsize=10)
        ax.set_xlabel("elapsed time (s, log scale)")
        ax.set_ylabel(f"{_QLABEL.get(inst[3], inst[3])} margin (normalised units)")
        ax.grid(True, which="both", alpha=0.25)
    for ax in list(axes.flat)[len(ranked):]:
        ax.set_visible(False)
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=9, frameon=False)
    fig.suptitle("Anytime behaviour: incumbent (solid) and proven upper bound (dashed); o = proven optimal, x = stopped", fontsize=10)
    fig.tight_layout(rect=(0, 0.07, 1, 0.95))
    return fig


def figure_gravity(
    model: str = "brain",
    *,
    gravity: Sequence[float] = (0.0, 3.0),
    k: int = 12,
    candidates: int = 100,
    method: str = "saturate",
    resolution: int = 3,
    rng: int | None = 0,
    view: tuple[float, float] = (12.0, -60.0),
) -> Figure:
    """Figure 4: the contacts `method` chooses on `model` for each gravity magnitude.

    Each row is drawn by :func:`milpgrasp.plotting.plot_selection` (the picture of
    ``milpgrasp select --plot``) from the same side view, so that "up" is up in every
    row and the contacts moving under the object as the weight grows are visible.

    Parameters
    ----------
    model : str
        A bundled model name or a mesh path.
    gravity : sequence of float, default (0.0, 3.0)
        Weights in unit contact forces, along -z, one panel each (as
        :meth:`SelectionProblem.from_contacts` takes them; 0 is the no-gravity case).
    k, candidates, resolution, rng
        The instance: `candidates` random faces (seed `rng`), `k` contacts, the direction
        grid resolution.
    method : str, default "saturate"
    view : (float, float), default (12, -60)
        ``(elev, azim)`` in degrees, the same for every panel.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from .instances import problem_from_model
    from .objects import load_object
    from .plotting import plot_selection
    from .solvers import solve

    obj = load_object(model)
    plt = _plt()
    images, info = [], []
    for g in gravity:
        problem = problem_from_model(obj, k=k, n_candidates=candidates, seed=rng, gravity=g or None, resolution=resolution)
        contacts = problem.geometry.contacts  # the same sample for every weight (one seed)
        result = solve(problem, method)
        sel = np.asarray(result.selected)
        height = float(np.mean(np.asarray(contacts.points)[sel, 2] - np.asarray(obj.center_of_mass)[2]))
        label = "no gravity" if not g else f"weight {g:g} unit contact forces, along -z"
        title = (
            f"{model}: {label}\n{method}, k={k}, {_QLABEL['qinf']}={result.quality:.3g}, "
            f"mean contact height {height:+.2f} (z above centre of mass)"
        )
        panel = plot_selection(obj, contacts, sel, view=view)
        # rasterised by Agg whatever the backend (a PDF or SVG canvas has no pixel buffer)
        canvas = FigureCanvasAgg(panel)
        canvas.draw()
        images.append(np.asarray(canvas.buffer_rgba()).copy())
        plt.close(panel)
        info.append((g, result, height, title))
    h, w = images[0].shape[:2]
    scale = min(1.0, 1400 / w)
    fig = plt.figure(figsize=(w * scale / 110, len(images) * (h * scale / 110 + 0.5)), dpi=110)
    for i, img in enumerate(images):
        ax = fig.add_subplot(len(images), 1, i + 1)
        ax.imshow(img)
        ax.set_axis_off()
        ax.set_title(info[i][3], fontsize=10)
    fig.suptitle("Contacts chosen as gravity varies (the paper's Figure 4); red: chosen contacts and normals", fontsize=10)
    fig.tight_layout()
    # (gravity, SelectionResult, mean contact height) per panel, an attribute of our own on the Figure
    fig.gravity_info = [i[:3] for i in info]
    return fig


def plot_results(
    rows: Iterable[Row],
    out: str | os.PathLike[str],
    *,
    metric: str = "qinf",
    gravity_model: str | None = None,
    gravity: Sequence[float] = (0.0, 3.0),
    verbose: bool = False,
) -> dict[str, Path]:
    """Write the figures for the sweep rows to directory `out`; returns the PNG paths.

    Parameters
    ----------
    rows : list of dict
        Sweep rows (several settings are fine: Figures 2 and 3 use the rows at `metric`,
        frictionless and without gravity when there are such rows, else all rows at
        `metric`). Figure 2 shows the grid value when every run optimised the grid
        (``directions="grid"``, the paper's objective), else the true value.
    out : str or Path
        Output directory (created).
    metric : {"qinf", "q1"}, default "qinf"
    gravity_model : str, optional
        Also draw Figure 4 on this model.
    gravity : sequence of float
        Figure 4's gravity magnitudes.
    verbose : bool, default False
        Also show each path written when logging is not configured (the paths are
        logged at INFO on ``milpgrasp.figures`` either way).

    Returns
    -------
    dict of str -> Path
        ``{"quality": ..., "time": ..., "anytime": ..., "gravity": ...}`` for the figures
        drawn (the anytime plot only when there are exact runs with a history).
    """
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    plt = _plt()
    chosen = select_rows(rows, metric=metric)
    plain = [r for r in chosen if r.get("friction") == "frictionless" and not r.get("gravity")]
    chosen = plain or chosen
    if not chosen:
        raise ValueError(f"`rows` holds no successful runs at metric {metric!r}")
    timeless = next((r for r in chosen if not isinstance(r.get("wall_time"), (int, float))), None)
    if timeless is not None:
        raise ValueError(f"results row {timeless.get('key')!r} has no number `wall_time` (the time figure plots it)")
    written: dict[str, Path] = {}
    # Figure 2 in the value the sets were chosen for: the grid's when every run optimised the grid
    grid = all(r.get("options", {}).get("directions") == "grid" and r.get("grid_margin") is not None for r in chosen)
    figures: tuple[tuple[str, Callable[[list[Row]], Figure]], ...] = (
        ("quality", lambda rs: figure_quality(rs, value="grid_margin" if grid else "quality")),
        ("time", figure_time),
    )
    for name, func in figures:
        fig = func(chosen)
        path = folder / f"fig{2 if name == 'quality' else 3}_{name}.png"
        fig.savefig(path)
        plt.close(fig)
        written[name] = path
    exact = _exact_methods(chosen)
    if any(r["method"] in exact and r.get("history") for r in chosen):
        fig = figure_anytime(chosen, methods=exact)
        path = folder / "anytime.png"
        fig.savefig(path)
        plt.close(fig)
        written["anytime"] = path
    if gravity_model is not None:
        fig = figure_gravity(gravity_model, gravity=gravity)
        path = folder / "fig4_gravity.png"
        fig.savefig(path)
        plt.close(fig)
        written["gravity"] = path
    for path in written.values():
        progress(_log, f"wrote {path}", verbose=verbose)
    return written
