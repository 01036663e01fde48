"""Benchmark "true_quality": every method's grid value against its true value, and the best known.

Instances: the suite's (``benchmarks/_suite.py``): each bundled model, 100 random faces
(seed 0), frictionless Q∞, the 2,916 directions of resolution 3 in 6-D, k = 7, 11, ..., 39.

For each instance every method runs once:

* the heuristics ``saturate``, ``saturate+polish``, ``greedy`` and ``random`` (the paper's
  baseline: the best of 100 random sets, ``rng`` = the seed), each with
  ``directions="grid"`` (the paper's setting: optimise the sampled table) and
  ``directions="true"`` (directions added on demand until the set's table value is its true
  value);
* the exact methods ``bnb`` and ``milp`` with ``directions="true"`` at a short time limit
  (``--exact-time-limit``, default 10 s; 0 skips them).

A run records its set's **grid value** (``grid_margin``: the margin on the 2,916 sampled
directions), its **true value** (``quality``: the exact minimum over the whole sphere, by
:func:`milpgrasp.true_quality`) and its wall time. The **best known** true value of an
instance is the maximum over every method run, the optima proven (:data:`KNOWN_OPTIMA`) and
the best values earlier runs found (:data:`BEST_FOUND`); each method's ratio is its true
value over that.

Usage::

    python -m benchmarks true_quality [--models airplane,gun] [--k 7,11 | --k 7:39:4]
                                      [--exact-time-limit S] [--no-write] [--figure PNG]
                                      [--section NAME] [--methods saturate+polish]

The true-metric loop runs compiled code (numba: the facet scan of the oracle and the polish's
swap evaluation); its one-time load in a fresh process (about half a second on an idle
machine) is paid once before the timed runs (:func:`warm_up`) and reported on its own.
``--methods`` restricts the heuristics run (a quick timing of the target method alone).

With ``--figure`` (default ``docs/figures/fig2_true.png`` when the section is written) the
paper's Figure 2 is drawn from the same runs in three panels: the grid value of the sets
chosen with ``directions="grid"`` (the paper's figure), the true value of those same sets,
and the true value of the sets chosen for the true metric
(:func:`milpgrasp.figures.figure_quality` with ``value=``).
"""

import argparse
import math
import os
import statistics
import sys
from pathlib import Path

from ._report import table, write_section
from ._suite import KS, suite_problem, timed_solve

MODELS = ("airplane", "shark", "brain", "gun", "vase")

#: True optima (frictionless Q∞, 100 faces, seed 0, resolution 3) proven on the true metric:
#: gun k = 7, 11 and airplane k = 7, 11 first by an independent exhaustive search (issue 15),
#: all of these by the default ``bnb`` (section "dsearch_true" of ``docs/benchmarks.md``,
#: 2026-12-21: ``python -m benchmarks dsearch --directions=true ...``). They enter the best
#: known value of their instance.
KNOWN_OPTIMA = {
    ("airplane", 7): 0.377514,
    ("airplane", 11): 0.656286,
    ("airplane", 15): 0.723318,
    ("airplane", 19): 0.76204,
    ("airplane", 23): 0.790836,
    ("airplane", 27): 0.812947,
    ("airplane", 31): 0.828864,
    ("airplane", 35): 0.837326,
    ("airplane", 39): 0.839033,
    ("shark", 7): 0.503468,
    ("brain", 7): 0.393927,
    ("gun", 7): 0.284355,
    ("gun", 11): 0.969291,
    ("gun", 35): 3.337334,
    ("gun", 39): 3.337334,
    ("vase", 7): 0.569105,
}

#: The best true values found by earlier runs on the other instances (sections "true_quality",
#: "true_quality_fast" and "dsearch_true" of ``docs/benchmarks.md``, 2026-12-21; 4 or 6
#: digits as printed there), so that a run is compared with what is known, not with itself.
BEST_FOUND = {
    ("shark", 11): 0.990697,
    ("shark", 15): 1.3436,
    ("shark", 19): 1.6311,
    ("shark", 23): 1.9185,
    ("shark", 27): 2.1551,
    ("shark", 31): 2.378717,
    ("shark", 35): 2.6153,
    ("shark", 39): 2.820255,
    ("brain", 11): 1.0119,
    ("brain", 15): 1.497563,
    ("brain", 19): 1.928,
    ("brain", 23): 2.357408,
    ("brain", 27): 2.7603,
    ("brain", 31): 3.126566,
    ("brain", 35): 3.4148,
    ("brain", 39): 3.7062,
    ("gun", 15): 1.385733,
    ("gun", 19): 1.838237,
    ("gun", 23): 2.210144,
    ("gun", 27): 2.6839,
    ("gun", 31): 3.067647,
    ("vase", 11): 1.0744,
    ("vase", 15): 1.693,
    ("vase", 19): 2.18183,
    ("vase", 23): 2.7388,
    ("vase", 27): 3.290217,
    ("vase", 31): 3.8131,
    ("vase", 35): 4.325602,
    ("vase", 39): 4.8551,
}

HEURISTICS = ("saturate", "saturate+polish", "greedy", "random")
EXACT = ("bnb", "milp")

FIGURE = Path(__file__).resolve().parent.parent / "docs" / "figures" / "fig2_true.png"

#: The method the issue's target is about: at least 95% of the best known, under 1 s.
TARGET = "saturate+polish (true)"


def parse_ks(text):
    """``"7,11,15"`` or ``"7:39:4"`` (stop inclusive) to a tuple of ints."""
    if ":" in text:
        start, stop, step = (int(x) for x in text.split(":"))
        return tuple(range(start, stop + 1, step))
    return tuple(int(x) for x in text.split(","))


def warm_up():
    """Load the compiled code of the true-metric loop once (seconds): the facet scan of a set
    large enough to take it, the compiled polish on a small table, and a small true-metric
    ``saturate+polish`` (the loop's own calls: the thresholded scan, the table sums)."""
    import time

    import numpy as np

    import milpgrasp
    from milpgrasp import SelectionProblem
    from milpgrasp.oracle import set_true_quality
    from milpgrasp.solvers.polish import polish_indices

    small = milpgrasp.problem_from_model("gun", k=7, n_candidates=20, resolution=2, seed=0)  # (not timed)
    t0 = time.perf_counter()
    rng = np.random.default_rng(0)
    set_true_quality(rng.normal(size=(15, 6)), center=np.zeros(6))  # C(15, 5) subsets: the compiled scan
    table = SelectionProblem(rng.random((8, 5)), 2)
    polish_indices(table, [0, 1], compiled=True)
    milpgrasp.solve(small, method="saturate+polish", directions="true")
    return time.perf_counter() - t0


def runs(exact_time_limit, *, seed=0, methods=HEURISTICS):
    """``[(label, method, options)]``: the runs made on every instance."""
    out = []
    for method in methods:
        extra = {"rng": seed} if method == "random" else {}
        for directions in ("grid", "true"):
            out.append((f"{method} ({directions})", method, {"directions": directions, **extra}))
    if exact_time_limit > 0:
        for method in EXACT:
            out.append((f"{method} (true, {exact_time_limit:g} s)", method, {"directions": "true", "time_limit": exact_time_limit}))
    return out


def measure(models, ks, exact_time_limit, *, seed=0, methods=HEURISTICS):
    """``{(model, k): {label: record}}`` with record = dict(grid, true, exact, time, status)."""
    plan = runs(exact_time_limit, seed=seed, methods=methods)
    data = {}
    for name in models:
        for k in ks:
            problem = suite_problem(name, k, seed=seed)
            cell = {}
            for label, method, options in plan:
                res, elapsed = timed_solve(problem, method, **options)
                cell[label] = dict(
                    grid=res.grid_margin, true=res.quality, upper=res.quality_bracket[1], exact=res.exact,
                    time=elapsed, status=res.status.value, optimal=res.optimal,
                )
            data[name, k] = cell
            print(
                f"  {name} k={k}: " + ", ".join(f"{lab} {r['true']:.3f}/{r['grid']:.3f} {r['time']:.2f}s" for lab, r in cell.items()),
                flush=True,
            )
    return data, plan


def best_known(data):
    """``{(model, k): (value, source)}``: the largest true value run, found earlier or proven."""
    out = {}
    for key, cell in data.items():
        label, rec = max(cell.items(), key=lambda item: item[1]["true"])
        value, source = rec["true"], label
        known = KNOWN_OPTIMA.get(key)
        if known is not None and known > value + 1e-6:
            value, source = known, "proven optimum"
        elif known is not None:
            source = f"{label} (= proven optimum)"
        elif BEST_FOUND.get(key, -math.inf) > value + 1e-6:
            value, source = BEST_FOUND[key], "an earlier run"
        out[key] = (value, source)
    return out


def _ratio(value, best):
    return value / best if best > 0 else float("nan")


def _pct(x):
    return "-" if math.isnan(x) else f"{100 * x:.1f}%"


def report(data, labels, exact_time_limit):
    best = best_known(data)
    keys = list(data)
    # per instance: true value (ratio to best) of every method
    rows_true, rows_grid = [], []
    for key in keys:
        b, source = best[key]
        cell = data[key]
        rows_true.append(
            [key[0], key[1], f"{b:.4f}", source]
            + [f"{cell[lab]['true']:.4f}{'' if cell[lab]['exact'] else '+'} ({_pct(_ratio(cell[lab]['true'], b))})" for lab in labels]
        )
        rows_grid.append([key[0], key[1]] + [f"{cell[lab]['grid']:.4f}" for lab in labels])
    # per method: ratios and times over the instances
    rows_sum = []
    for lab in labels:
        ratios = [_ratio(data[key][lab]["true"], best[key][0]) for key in keys]
        ratios = [r for r in ratios if not math.isnan(r)]
        times = [data[key][lab]["time"] for key in keys]
        over = [data[key][lab]["grid"] / data[key][lab]["true"] for key in keys if data[key][lab]["true"] > 0]
        closed = sum(data[key][lab]["true"] <= 0 for key in keys)
        proven = sum(data[key][lab]["optimal"] for key in keys)
        rows_sum.append(
            [
                lab,
                _pct(min(ratios)) if ratios else "-",
                _pct(statistics.median(ratios)) if ratios else "-",
                f"{statistics.median(times):.2f}",
                f"{max(times):.2f}",
                f"{statistics.median(over):.2f}" if over else "-",
                f"{closed}/{len(keys)}",
                f"{proven}/{len(keys)}" if lab.startswith(EXACT) else "-",
            ]
        )
    target = None
    if TARGET in labels:
        ratios = [(_ratio(data[key][TARGET]["true"], best[key][0]), key) for key in keys]
        times = [data[key][TARGET]["time"] for key in keys]
        worst, worst_key = min(ratios)
        per_k = {}
        for r, key in ratios:
            per_k.setdefault(key[1], []).append(r)
        target = (
            f"**{TARGET}**: min ratio to the best known {_pct(worst)} ({worst_key[0]} k = {worst_key[1]}), "
            f"{sum(r >= 0.95 for r, _ in ratios)}/{len(ratios)} instances at >= 95% "
            f"(min per k: {', '.join(f'{k}: {_pct(min(v))}' for k, v in sorted(per_k.items()))}); "
            f"time median {statistics.median(times):.2f} s, max {max(times):.2f} s, "
            f"{sum(t < 1.0 for t in times)}/{len(times)} under 1 s. Issue 15's target: >= 95% at every k, < 1 s."
        )
    return rows_true, rows_grid, rows_sum, target


def sweep_rows(data, plan, *, seed=0):
    """The runs as sweep-like rows (:mod:`milpgrasp.sweeps` fields the figures read), per mode.

    ``{"grid": rows, "true": rows}``: the runs with ``directions="grid"`` and those for the
    true metric (the exact methods included), each row named by its plain method.
    """
    out = {"grid": [], "true": []}
    for (model, k), cell in data.items():
        for label, method, options in plan:
            rec = cell[label]
            out[options["directions"]].append(
                dict(model=model, k=k, seed=seed, method=method, metric="qinf", candidates=100, status=rec["status"],
                     quality=rec["true"], grid_margin=rec["grid"], wall_time=rec["time"])
            )
    return out


def draw_figure(data, plan, path, *, seed=0):
    """Figure 2 in grid values (sets chosen on the grid) beside true values (sets chosen for the truth)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from milpgrasp.figures import figure_quality

    rows = sweep_rows(data, plan, seed=seed)
    fig, (left, middle, right) = plt.subplots(1, 3, figsize=(17, 4.8), dpi=100, sharey=True)
    figure_quality(rows["grid"], ax=left, value="grid_margin")
    figure_quality(rows["grid"], ax=middle, value="quality")
    figure_quality(rows["true"], ax=right, value="quality")
    for ax in (left, middle):
        ax.get_legend().remove()
    left.set_title('grid value of the sets chosen with directions="grid"\n(the paper\'s Figure 2)', fontsize=10)
    middle.set_title('true value of the same sets\n(directions="grid")', fontsize=10)
    right.set_title("true value of the sets chosen for the true metric\n(the default)", fontsize=10)
    for ax in (middle, right):
        ax.yaxis.set_tick_params(labelleft=True)
    fig.suptitle(
        f"Q∞ against k, mean over {len({m for m, _ in data})} objects (bars: min-max), 100 faces, seed {seed}, "
        "frictionless, 2,916 directions",
        fontsize=10,
    )
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    print(f"wrote {path}", file=sys.stderr)


def main(argv=()):
    parser = argparse.ArgumentParser(prog="python -m benchmarks true_quality")
    parser.add_argument("--models", default=",".join(MODELS), help="bundled models, comma separated")
    parser.add_argument("--k", default=f"{KS[0]}:{KS[-1]}:{KS[1] - KS[0]}", help="7,11,15 or 7:39:4 (stop inclusive)")
    parser.add_argument("--seed", type=int, default=0, help="candidate sample seed")
    parser.add_argument(
        "--exact-time-limit", type=float, default=10.0, help="time limit of bnb and milp per instance; 0 skips them"
    )
    parser.add_argument("--no-write", action="store_true", help="print only, leave docs/benchmarks.md alone")
    parser.add_argument(
        "--methods", default=",".join(HEURISTICS), help="the heuristics to run, comma separated (default: all)"
    )
    parser.add_argument(
        "--section", default="true_quality",
        help="the section of docs/benchmarks.md to write (another name keeps a partial run beside the full one)",
    )
    parser.add_argument(
        "--figure", type=Path, default=None,
        help=f"where to draw Figure 2 in grid and true values (default {FIGURE} unless --no-write)",
    )
    args = parser.parse_args(list(argv))
    models = [m for m in args.models.split(",") if m]
    ks = parse_ks(args.k)
    methods = tuple(m for m in args.methods.split(",") if m)
    unknown = sorted(set(methods) - set(HEURISTICS))
    if unknown:
        parser.error(f"--methods: unknown {', '.join(unknown)}; choose from {', '.join(HEURISTICS)}")
    warm = warm_up()
    print(f"compiled code loaded in {warm:.2f} s (before the timed runs)", flush=True)
    data, plan = measure(models, ks, args.exact_time_limit, seed=args.seed, methods=methods)
    labels = [label for label, _, _ in plan]
    figure = args.figure or (None if args.no_write or args.section != "true_quality" else FIGURE)
    rows_true, rows_grid, rows_sum, target = report(data, labels, args.exact_time_limit)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    exact_note = (
        f"`bnb` and `milp` on the true metric at {args.exact_time_limit:g} s each (defaults otherwise: `bnb` races a "
        "second search on the other core after 0.25 s)"
        if args.exact_time_limit > 0
        else "exact methods not run (`--exact-time-limit 0`)"
    )
    body = "\n\n".join(
        part
        for part in [
            f"Load average at the end of the run: {load:.1f} on {os.cpu_count()} cores (times are wall times of one run "
            f"on a shared machine). The compiled code of the true-metric loop (numba) was loaded once before the "
            f"timed runs, in {warm:.2f} s; a fresh process pays that once.",
            f"Instances: {', '.join(models)}; 100 random faces (seed {args.seed}), frictionless Q∞, resolution 3 "
            f"(2,916 directions in 6-D), k = {', '.join(map(str, ks))}. Each heuristic runs with "
            "`directions=\"grid\"` (optimise the sampled table, the paper's setting) and `directions=\"true\"` "
            f"(directions added on demand); {exact_note}. *True value*: the set's exact quality over the whole "
            "sphere (`result.quality`); *grid value*: its margin on the 2,916 directions (`result.grid_margin`); "
            "*best known*: the largest true value this run found, an earlier run found (`BEST_FOUND` in "
            "`benchmarks/true_quality.py`), or the optimum proven on the true metric "
            f"({len(KNOWN_OPTIMA)} instances: {', '.join(f'{m} {k}' for m, k in KNOWN_OPTIMA)}).",
            target,
            "**Per method** (ratio = true value / best known; overstatement = grid value / true value, median over "
            "the sets with a positive true value; *not closure*: sets with true quality 0, which cannot hold the "
            "object against every disturbance):",
            table(
                ["method", "min ratio", "median ratio", "median time (s)", "max time (s)", "grid overstatement",
                 "not closure", "proven optimal"],
                rows_sum,
            ),
            "**True value** per instance (ratio to the best known in brackets; `+` marks a certified lower end):",
            table(["model", "k", "best known", "found by"] + labels, rows_true),
            "**Grid value** per instance (the number the paper's setting reports for the same sets):",
            table(["model", "k"] + labels, rows_grid),
            None
            if figure != FIGURE
            else "**Figure 2** of the paper redrawn from these runs (`docs/figures/fig2_true.png`, drawn by the same "
            "command): left, the grid value of the sets chosen with `directions=\"grid\"` (what the paper plots); "
            "middle, the true value of those same sets; right, the true value of the sets chosen for the true "
            "metric (the default).\n\n"
            "![Figure 2 in grid values and in true values](figures/fig2_true.png)",
        ]
        if part
    )
    print(body)
    if figure is not None:
        draw_figure(data, plan, figure, seed=args.seed)
    if not args.no_write:
        write_section(args.section, body, command=" ".join(["python -m benchmarks true_quality", *argv]))


if __name__ == "__main__":
    main(sys.argv[1:])
