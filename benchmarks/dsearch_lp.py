"""Benchmark "dsearch_lp": what the LP checks at the top of the direction search buy.

Method dsearch checks a node's LP relaxation before evaluating it when many contacts are
left to choose (option ``node_lp``, :mod:`milpgrasp.solvers.dsearch.nodelp`). Two parts,
each against the search without checks (``node_lp=False``, the baseline) in the same
process:

1. **Level searches**: one process, one fixed level (just above the best value known, or
   a level above it where the plain search takes tens of seconds), the tuned checks and
   fixed depths against none. Node counts do not depend on the load; times do.
2. **Whole solves**: ``dsearch`` (both cores, 60 s) on the suite instances with k <= 11,
   the default (tuned checks) against ``node_lp=False``: time to proof or gap left.

Usage::

    python -m benchmarks dsearch_lp [--time-limit=S] [--solves=LIST] [--no-write]
"""

import argparse
import sys

from ._report import table, write_section
from ._suite import level_outcome, suite_problem, variant_rows

# (model, k, level): levels just above the best margins of the side-by-side run (section
# "dsearch"), and for vase k = 11 (best known 1.313518, not provable here) three above it
LEVELS = (
    ("gun", 7, 0.40745), ("vase", 7, 0.73327), ("brain", 11, 1.24150), ("gun", 11, 1.13910),
    ("vase", 11, 1.5), ("vase", 11, 1.45), ("vase", 11, 1.40),
)
VARIANTS = (("no checks (baseline)", False), ("tuned (default)", True), ("fixed lp_r = k - 6", "k-6"))
SOLVES = ("airplane:7", "shark:7", "brain:7", "gun:7", "vase:7", "airplane:11", "shark:11", "brain:11", "gun:11",
          "vase:11")


def level_search(problem, level, node_lp, time_limit):
    """``(proven or None, nodes, seconds, checks, cuts)`` of one level search in this process."""
    from milpgrasp.solvers.dsearch import Tables
    from milpgrasp.solvers.dsearch.nodelp import make_node_lp

    tables = Tables(problem.support, problem.offset, problem.k, problem.metric,
                    directions=getattr(problem.geometry, "directions", None))
    lp = make_node_lp(tables, node_lp)
    outcome, nodes, elapsed = level_outcome(tables, lp, level, time_limit)
    return outcome, nodes, elapsed, 0 if lp is None else lp.checks, 0 if lp is None else lp.cuts


def bench_levels(time_limit):
    rows = []
    for name, k, level in LEVELS:
        problem = suite_problem(name, k)
        base = None
        for label, option in VARIANTS:
            node_lp = k - 6 if option == "k-6" else option
            if option == "k-6" and k < 11:
                continue
            proven, nodes, elapsed, checks, cuts = level_search(problem, level, node_lp, time_limit)
            done = proven is not None
            result = ("proven" if proven else "a set found") + f" in {elapsed:.1f} s" if done else \
                f"open after {elapsed:.0f} s"
            if base is None:
                base = (elapsed if done else None, nodes)
            ratio = f"{elapsed / base[0]:.2f}" if (done and base[0] is not None) else (
                f"< {elapsed / time_limit:.2f}" if done else "-")
            rows.append([f"{name} k={k}", f"{level:g}", label, result, nodes, checks, cuts, ratio])
            print(" | ".join(map(str, rows[-1])), flush=True)
    headers = ["instance", "level", "checks", "result", "nodes", "LP checks", "pruned by LP",
               "time / baseline time"]
    return table(headers, rows)


def bench_solves(instances, time_limit):
    rows = []
    for spec in instances:
        name, k = spec.split(":")
        variants = (("no checks (baseline)", {"node_lp": False}), ("tuned (default)", {"node_lp": True}))
        rows += variant_rows(f"{name} k={k}", suite_problem(name, int(k)), "dsearch", variants, time_limit=time_limit,
                             digits=6)
    headers = ["instance", "checks", "result", "nodes", "incumbent", "time / baseline time"]
    return table(headers, rows)


def main(argv=()):
    parser = argparse.ArgumentParser(prog="python -m benchmarks dsearch_lp")
    parser.add_argument("--time-limit", type=float, default=60.0, help="seconds per search and per solve")
    parser.add_argument("--solves", default=",".join(SOLVES), help="model:k instances of part 2 ('' for none)")
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args(list(argv))
    if args.time_limit <= 0:
        parser.error("--time-limit must be > 0")
    solves = [s for s in args.solves.split(",") if s]
    for s in solves:
        name, _, k = s.partition(":")
        if not k.isdigit():
            parser.error(f"--solves: expected model:k items, got {s!r}")
    levels = bench_levels(args.time_limit)
    body = ("**Level searches** (one process; the tables of the suite, 100 candidates, 2,916 directions; "
            f"about {args.time_limit:g} s each at most; a node pruned by its check counts as a node; "
            "'<': the baseline did not finish):\n\n"
            + levels)
    if solves:
        body += (f"\n\n**Whole solves** (`dsearch`, both cores, time limit {args.time_limit:g} s, rel gap 1e-4; "
                 "wall-clock on a shared 2-core machine, single runs):\n\n" + bench_solves(solves, args.time_limit))
    print(body)
    if not args.no_write:
        write_section("dsearch_lp", body, argv=argv)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
