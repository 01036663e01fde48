"""Benchmark "dsearch": the direction search against bnb and HiGHS MILP on the paper-like suite.

The suite of :mod:`benchmarks._suite`: bundled models, 100 random faces (seed 0),
frictionless Q∞, directions at resolution n = 3 (2,916 in 6-D). Every instance is solved
by "dsearch", "bnb" and "milp" in the same run, each with the same time limit and
relative gap 1e-4: the time to proof or the gap left, and per method the proven count,
the median time to proof and the median gap left at the limit. A bound below a margin
that another method found would be a wrong certificate: the column "certificates"
checks every bound against the best margin of the three.

Usage::

    python -m benchmarks dsearch [--time-limit=S] [--models=a,b] [--ks=7,11] [--methods=dsearch,bnb,milp]
                                 [--workers=N] [--no-write]
"""

import argparse
import os
import statistics
import sys

from ._report import table, write_section
from ._suite import KS, fmt_proof, suite_problem, timed_solve

MODELS = ("airplane", "shark", "brain", "gun", "vase")
METHODS = ("dsearch", "bnb", "milp")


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
    args = parser.parse_args(list(argv))
    models = [m for m in args.models.split(",") if m]
    ks = [int(k) for k in args.ks.split(",") if k]
    methods = [m for m in args.methods.split(",") if m]
    options = {"dsearch": {} if args.workers is None else {"workers": args.workers}}
    rows = []
    per_method = {m: {"proved": 0, "times": [], "gaps": []} for m in methods}
    wrong = 0
    n_total = 0
    small_proved = 0  # dsearch proofs at k <= 11 (the target)
    for name in models:
        for k in ks:
            problem = suite_problem(name, k, seed=args.seed)
            n_total += 1
            results = {}
            for method in methods:
                res, elapsed = timed_solve(problem, method, time_limit=args.time_limit, rel_gap=1e-4,
                                           directions=args.directions, **options.get(method, {}))
                results[method] = (res, elapsed)
                stats = per_method[method]
                if res.optimal:
                    stats["proved"] += 1
                    small_proved += method == "dsearch" and k <= 11
                    stats["times"].append(elapsed)
                else:
                    stats["gaps"].append(res.gap)
            # the value each method's bound is about: the grid's, or the true one
            value = (lambda r: r.grid_margin) if args.directions == "grid" else (lambda r: r.margin)
            best = max(value(res) for res, _ in results.values())
            bad = [m for m, (res, _) in results.items() if res.bound is not None and res.bound < best - 1e-7]
            wrong += len(bad)
            row = [name, k, f"{best:.6f}"]
            for method in methods:
                res, elapsed = results[method]
                row.append(fmt_proof(res, elapsed))
            row.append(results["dsearch"][0].nodes if "dsearch" in results else "-")
            row.append("ok" if not bad else "WRONG: " + ", ".join(bad))
            rows.append(row)
            print(" | ".join(str(c) for c in row), flush=True)
    headers = ["model", "k", "best margin"] + list(methods) + ["dsearch nodes", "certificates"]
    summary_rows = []
    for method in methods:
        stats = per_method[method]
        med_t = f"{statistics.median(stats['times']):.2f} s" if stats["times"] else "-"
        med_g = f"{statistics.median(stats['gaps']):.2g}" if stats["gaps"] else "-"
        summary_rows.append([method, f"{stats['proved']}/{n_total}", med_t, med_g])
    small = [(r[0], r[1]) for r in rows if r[1] <= 11]
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    text = [
        (
            f"Instances: {n_total} (models {', '.join(models)}; k in {', '.join(str(k) for k in ks)}; "
            f"100 candidates, 2,916 directions, frictionless Q∞; objective: the {args.directions} metric); time limit {args.time_limit:g} s per method "
            f"and instance, relative gap 1e-4. Bounds below the best margin found (wrong certificates): {wrong}."
        ),
    ]
    if small and "dsearch" in methods:
        text.append(
            f"Target (every instance with k <= 11 proven by dsearch within the limit): "
            f"{'met' if small_proved == len(small) else 'NOT met'} ({small_proved}/{len(small)})."
        )
    text.append(
        f"Load average at the end: {load} (a shared 2-core machine; dsearch and bnb use both cores, "
        "HiGHS its own threads)."
    )
    body = "\n\n".join([" ".join(text), table(["method", "proven", "median time to proof", "median gap left"],
                                              summary_rows), table(headers, rows)])
    print(body)
    if not args.no_write:
        write_section("dsearch" if args.directions == "grid" else "dsearch_true", body, argv=argv)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
