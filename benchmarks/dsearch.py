"""Benchmark "dsearch": the direction search against bnb (both engines) and HiGHS MILP on the suite.

The suite of :mod:`benchmarks._suite`: bundled models, 100 random faces (seed 0),
frictionless Q∞, directions at resolution n = 3 (2,916 in 6-D). Every instance is solved
by each method column in the same run, each with the same time limit and relative gap
1e-4: the time to proof or the gap left, and per column the proven count, the median
time to proof and the median gap left at the limit. The columns:

- ``dsearch``: the direction search;
- ``bnb``: method "bnb" with its defaults (``engine="auto"``: the direction search when
  the root LP leaves a large gap, else the LP search handing small nodes to it);
- ``bnb-lp``: ``engine="lp", handoff=None``, the LP search alone (bnb before the hybrid);
- ``bnb-hybrid``: ``engine="lp"``, the LP search with its default hand-off;
- ``milp``: HiGHS.

The column "root gap" is the relative gap between the root LP bound and the incumbent
of a one-node LP search (the quantity engine "auto" decides on). A bound below a margin
that another column found would be a wrong certificate: the column "certificates"
checks every bound against the best margin of all columns.

Usage::

    python -m benchmarks dsearch [--time-limit=S] [--models=a,b] [--ks=7,11]
                                 [--methods=dsearch,bnb,bnb-lp,bnb-hybrid,milp] [--workers=N] [--no-write]
"""

import argparse
import os
import re
import statistics
import sys

from ._report import table, write_section
from ._suite import KS, fmt_proof, suite_problem, timed_solve

MODELS = ("airplane", "shark", "brain", "gun", "vase")
METHODS = ("dsearch", "bnb", "bnb-lp", "milp")
#: method column -> (registry method, options)
COLUMNS = {
    "dsearch": ("dsearch", {}),
    "bnb": ("bnb", {}),
    "bnb-lp": ("bnb", {"engine": "lp", "handoff": None}),
    "bnb-hybrid": ("bnb", {"engine": "lp"}),
    "milp": ("milp", {}),
}


def root_gap(problem):
    """The relative gap between the root LP bound and the incumbent of a one-node LP search."""
    res, _ = timed_solve(problem, "bnb", engine="lp", handoff=None, race=None, node_limit=1, time_limit=20.0)
    from milpgrasp.result import relative_gap

    return relative_gap(res.grid_margin, res.bound)


def engine_of(res):
    """Which engine a "bnb" result ran ("directions" or "lp"), read off its message."""
    return "directions" if re.search(r"engine '(auto|directions)' chose|engine 'directions'", res.message) else "lp"


def main(argv=()):
    parser = argparse.ArgumentParser(prog="python -m benchmarks dsearch")
    parser.add_argument("--time-limit", type=float, default=60.0)
    parser.add_argument("--models", default=",".join(MODELS))
    parser.add_argument("--ks", default=",".join(str(k) for k in KS))
    parser.add_argument("--methods", default=",".join(METHODS))
    parser.add_argument("--workers", type=int, default=None, help="dsearch processes (default: its own)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--directions", choices=("grid", "true"), default="grid",
                        help="grid: the problem's table (section dsearch); true: the true metric, directions "
                             "added on demand (section dsearch_true)")
    parser.add_argument("--no-write", action="store_true", help="do not write docs/benchmarks.md")
    parser.add_argument("--root-gap", action="store_true", help="add the column 'root gap' (a one-node LP search)")
    parser.add_argument("--instances", default="",
                        help="model:k pairs, e.g. airplane:7,gun:23 (instead of --models x --ks)")
    args = parser.parse_args(list(argv))
    models = [m for m in args.models.split(",") if m]
    ks = [int(k) for k in args.ks.split(",") if k]
    try:
        pairs = [(m, int(k)) for m, k in (p.split(":") for p in args.instances.split(",") if p)]
    except ValueError:
        parser.error(f"--instances: expected model:k pairs separated by commas, got {args.instances!r}")
    if pairs:
        models = list(dict.fromkeys(m for m, _ in pairs))
        ks = sorted(set(k for _, k in pairs))
    else:
        pairs = [(m, k) for m in models for k in ks]
    methods = [m for m in args.methods.split(",") if m]
    unknown = [m for m in methods if m not in COLUMNS]
    if unknown:
        parser.error(f"unknown --methods {', '.join(unknown)}; choose from {', '.join(COLUMNS)}")
    options = {m: dict(COLUMNS[m][1]) for m in methods}
    if args.workers is not None and "dsearch" in options:
        options["dsearch"]["workers"] = args.workers
    rows = []
    per_method = {m: {"proved": 0, "times": [], "gaps": []} for m in methods}
    wrong = 0
    n_total = 0
    small_proved = 0  # dsearch proofs at k <= 11 (the target)
    small_any = 0  # instances with k <= 11 that some column proved
    for name, k in pairs:
        problem = suite_problem(name, k, seed=args.seed)
        n_total += 1
        results = {}
        for method in methods:
            res, elapsed = timed_solve(problem, COLUMNS[method][0], time_limit=args.time_limit, rel_gap=1e-4,
                                       directions=args.directions, **options[method])
            results[method] = (res, elapsed)
            stats = per_method[method]
            if res.optimal:
                stats["proved"] += 1
                small_proved += method == "dsearch" and k <= 11
                stats["times"].append(elapsed)
            else:
                stats["gaps"].append(res.gap)
        small_any += k <= 11 and any(res.optimal for res, _ in results.values())
        # the value each method's bound is about: the grid's, or the true one
        value = (lambda r: r.grid_margin) if args.directions == "grid" else (lambda r: r.margin)
        best = max(value(res) for res, _ in results.values())
        bad = [m for m, (res, _) in results.items() if res.bound is not None and res.bound < best - 1e-7]
        wrong += len(bad)
        row = [name, k, f"{best:.6f}"]
        if args.root_gap:
            row.append(f"{root_gap(problem):.3f}")
        for method in methods:
            res, elapsed = results[method]
            cell = fmt_proof(res, elapsed)
            if method == "bnb":
                cell += f" ({engine_of(res)})"
            row.append(cell)
        row.append(results["dsearch"][0].nodes if "dsearch" in results else "-")
        row.append("ok" if not bad else "WRONG: " + ", ".join(bad))
        rows.append(row)
        print(" | ".join(str(c) for c in row), flush=True)
    headers = ["model", "k", "best margin"] + (["root gap"] if args.root_gap else []) + list(methods) + [
        "dsearch nodes", "certificates"]
    summary_rows = []
    for method in methods:
        stats = per_method[method]
        med_t = f"{statistics.median(stats['times']):.2f} s" if stats["times"] else "-"
        med_g = f"{statistics.median(stats['gaps']):.2g}" if stats["gaps"] else "-"
        summary_rows.append([method, f"{stats['proved']}/{n_total}", med_t, med_g])
    small = [(r[0], r[1]) for r in rows if r[1] <= 11]
    engines = ""
    if "bnb" in methods:
        engines = " Engine of `bnb` (default, `engine=\"auto\"`) per instance in brackets."
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    scope = (", ".join(f"{m} k = {k}" for m, k in pairs) if args.instances
             else f"models {', '.join(models)}; k in {', '.join(str(k) for k in ks)}")
    text = [
        (
            f"Instances: {n_total} ({scope}; "
            f"100 candidates, 2,916 directions, frictionless Q∞; objective: the {args.directions} metric); time limit {args.time_limit:g} s per method "
            f"and instance, relative gap 1e-4. Bounds below the best margin found (wrong certificates): {wrong}."
            + engines
        ),
    ]
    if small and "dsearch" in methods:
        text.append(
            f"Target (every instance with k <= 11 proven by dsearch within the limit): "
            f"{'met' if small_proved == len(small) else 'NOT met'} ({small_proved}/{len(small)}); "
            f"proven by some column: {small_any}/{len(small)}."
        )
    text.append(
        f"Load average at the end: {load} (a shared 2-core machine; dsearch and bnb use both cores, "
        "HiGHS its own threads). Columns: bnb = the default (engine auto), bnb-lp = engine='lp', handoff=None "
        "(bnb before the hybrid), bnb-hybrid = engine='lp' with the default hand-off."
    )
    body = "\n\n".join([" ".join(text), table(["method", "proven", "median time to proof", "median gap left"],
                                              summary_rows), table(headers, rows)])
    print(body)
    if not args.no_write:
        write_section("dsearch" if args.directions == "grid" else "dsearch_true", body,
                      command=" ".join(["python -m benchmarks dsearch", *argv]))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
