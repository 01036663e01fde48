"""Benchmark "bnb": the custom branch-and-bound against HiGHS MILP on the paper-like suite.

The suite: five bundled models x k in {7, 11, ..., 39}, 100 random faces, frictionless
Q∞, directions at resolution n = 3 (2,916 in 6-D), ellipsoid normalisation of the contact
wrenches. For every instance "bnb" and "milp" run in the same process, each with the same
time limit and relative gap: the time to proof, or the gap left at the limit.

Usage::

    python -m benchmarks bnb [--quick] [--time-limit=S] [--models=a,b] [--ks=7,11]
                             [--abs-gap=G] [--abs-time-limit=S] [--no-milp] [--no-write]

(write options with ``=``: ``python -m benchmarks`` treats bare words as benchmark names).

The instances come from :mod:`benchmarks._suite` (shared with the "models" benchmark).
"""

import argparse
import os
import statistics
import sys

from ._report import table, write_section
from ._suite import KS, fmt_proof, suite_problem, timed_solve

MODELS = ("airplane", "shark", "brain", "gun", "vase")

def main(argv=()):
    parser = argparse.ArgumentParser(prog="python -m benchmarks bnb")
    parser.add_argument("--quick", action="store_true", help="a few instances only")
    parser.add_argument("--time-limit", type=float, default=60.0)
    parser.add_argument("--models", default=",".join(MODELS))
    parser.add_argument("--ks", default=",".join(str(k) for k in KS))
    parser.add_argument("--abs-gap", type=float, default=None, help="also run bnb with this absolute gap")
    parser.add_argument("--abs-time-limit", type=float, default=None, help="time limit of the absolute-gap runs")
    parser.add_argument("--no-milp", action="store_true", help="skip the HiGHS MILP baseline")
    parser.add_argument("--no-write", action="store_true", help="do not write docs/benchmarks.md")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(list(argv))
    models = [m for m in args.models.split(",") if m]
    ks = [int(k) for k in args.ks.split(",") if k]
    if args.quick:
        models, ks = models[:2], [k for k in ks if k in (7, 19)] or ks[:2]
    from milpgrasp.solvers import methods  # noqa: F401  (fail early if the package is broken)

    abs_limit = args.time_limit if args.abs_time_limit is None else args.abs_time_limit
    rows, ratios = [], []
    n_bnb_proved = n_milp_proved = n_total = 0
    for name in models:
        for k in ks:
            problem = suite_problem(name, k, seed=args.seed)
            n_total += 1
            res_b, t_b = timed_solve(problem, "bnb", time_limit=args.time_limit, rel_gap=1e-4)
            n_bnb_proved += res_b.optimal
            res_a = t_a = None
            if args.abs_gap is not None:
                res_a, t_a = timed_solve(problem, "bnb", time_limit=abs_limit, rel_gap=0.0, abs_gap=args.abs_gap)
            res_m = t_m = None
            if not args.no_milp:
                try:
                    res_m, t_m = timed_solve(problem, "milp", time_limit=args.time_limit, rel_gap=1e-4)
                    n_milp_proved += res_m.optimal
                except (ImportError, ModuleNotFoundError, AttributeError) as exc:
                    print(f"milp unavailable: {exc}", file=sys.stderr)
            ratio = "-"
            if res_m is not None and res_m.optimal and res_b.optimal:
                r = t_m / t_b
                ratios.append(r)
                ratio = f"{r:.1f}x"
            agree = "-"
            if res_m is not None:
                agree = f"{res_m.grid_margin - res_b.grid_margin:+.1e}"
            row = [
                name,
                k,
                f"{res_b.grid_margin:.5f}",
                fmt_proof(res_b, t_b),
                res_b.nodes,
                fmt_proof(res_m, t_m),
                ratio,
                agree,
            ]
            if args.abs_gap is not None:
                row.insert(5, fmt_proof(res_a, t_a))
            rows.append(row)
            print(" | ".join(str(c) for c in row), flush=True)
    headers = ["model", "k", "margin (bnb)", "bnb (rel 1e-4)", "bnb nodes", "milp (rel 1e-4)", "milp/bnb", "milp - bnb margin"]
    if args.abs_gap is not None:
        headers.insert(5, f"bnb (abs {args.abs_gap:g}, limit {abs_limit:g} s)")
    summary = [
        f"Instances: {n_total} (mesh tables; 100 candidates, 2,916 directions, "
        f"frictionless Q∞); time limit {args.time_limit:g} s per method and instance.",
        f"bnb proved {n_bnb_proved}/{n_total}" + ("" if args.no_milp else f", milp proved {n_milp_proved}/{n_total}") + ".",
    ]
    if ratios:
        summary.append(
            f"Median milp/bnb time ratio over the {len(ratios)} instances both proved: "
            f"{statistics.median(ratios):.1f}x (min {min(ratios):.1f}x, max {max(ratios):.1f}x)."
        )
    met_all = n_bnb_proved == n_total
    met_ratio = bool(ratios) and statistics.median(ratios) >= 10.0
    summary.append(
        f"Target (every instance proven within the limit, median ratio >= 10x): "
        f"{'met' if met_all and met_ratio else 'NOT met'} "
        f"({n_bnb_proved}/{n_total} proven; ratio {'met' if met_ratio else 'not met'})."
    )
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    summary.append(f"Load average at the end: {load} (HiGHS uses both cores; bnb races its second search on the other core).")
    body = "\n\n".join([" ".join(summary), table(headers, rows)])
    print(body)
    if not args.no_write:
        write_section("bnb", body, argv=argv)
    return 0

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
