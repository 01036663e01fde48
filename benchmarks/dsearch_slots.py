"""Benchmark "dsearch_slots": what the Lagrangian rows of the node LPs buy the direction search.

The direction search keeps the row weights of its latest node LPs as rows of its table
(option ``surrogate_rows``, :mod:`milpgrasp.solvers.dsearch.surrogate`): every node below
tests them, and a node they rule out is pruned before its LP. Two parts, each against
``surrogate_rows=0`` (the search before them, the baseline) in the same process, one
process each (CPU seconds, ``time.process_time``, which the load of a shared machine
changes less than wall time; node counts do not depend on it):

1. **Level searches**: one fixed level (just above the optimum, or for vase k = 11 above
   the best value known, where the search takes tens of seconds), tuned node LPs.
2. **Whole solves**: ``dsearch`` with ``workers=1`` on the given instances, to proof or the
   limit (``--directions=true``: the true metric, rows added by the separator).

Usage::

    python -m benchmarks dsearch_slots [--time-limit=S] [--solves=gun:11,brain:11]
                                       [--directions=grid|true] [--levels=none] [--no-write]
"""

import argparse
import sys
import time

from ._report import cpu_body, table, write_section
from ._suite import level_outcome, suite_problem, timed_solve

# (model, k, level): just above the optima of section "dsearch" (rel gap 1e-4), and two
# levels above vase k = 11's best value known (1.313518), where the search is still provable
LEVELS = (("gun", 11, 1.139202), ("brain", 11, 1.241611), ("shark", 11, 1.211202), ("vase", 11, 1.45),
          ("vase", 11, 1.40))
VARIANTS = (("surrogate_rows=0 (baseline)", 0), ("surrogate_rows=16 (default)", 16))


def level_search(problem, level, slots, cpu_limit):
    """``(proven or None, nodes, CPU seconds, LP checks, LP cuts, cuts by slots)`` of one level search."""
    from milpgrasp.solvers.dsearch import Tables
    from milpgrasp.solvers.dsearch.nodelp import NodeLP

    tables = Tables(problem.support, problem.offset, problem.k, problem.metric,
                    directions=getattr(problem.geometry, "directions", None), slots=slots)
    lp = NodeLP(tables)
    outcome, nodes, cpu = level_outcome(tables, lp, level, cpu_limit, clock=time.process_time)
    return outcome, nodes, cpu, lp.checks, lp.cuts, lp.slot_cuts


def _ratio(value, base):
    return f"{value / base:.2f}" if base else "-"


def bench_levels(cpu_limit):
    rows = []
    for name, k, level in LEVELS:
        problem = suite_problem(name, k)
        base = None
        for label, slots in VARIANTS:
            proven, nodes, cpu, checks, cuts, slot_cuts = level_search(problem, level, slots, cpu_limit)
            result = {True: f"proven, {cpu:.1f} CPU s", False: "a set found", None: f"open after {cpu:.0f} CPU s"}[proven]
            if base is None:
                base = (nodes, cpu) if proven else None
            done = base is not None and proven
            rows.append([f"{name} k={k}", f"{level:g}", label, result, nodes, checks, cuts, slot_cuts,
                         _ratio(nodes, base[0]) if done else "-", _ratio(cpu, base[1]) if done else "-"])
            print(" | ".join(map(str, rows[-1])), flush=True)
    return rows


def bench_solves(pairs, directions, time_limit):
    rows = []
    for name, k in pairs:
        problem = suite_problem(name, k)
        base = None
        for label, slots in VARIANTS:
            start = time.process_time()
            res, elapsed = timed_solve(problem, "dsearch", directions=directions, workers=1, time_limit=time_limit,
                                       rel_gap=1e-4, surrogate_rows=slots)
            cpu = time.process_time() - start
            value = res.grid_margin if directions == "grid" else res.margin
            cell = f"proven, {cpu:.1f} CPU s" if res.optimal else f"gap {res.gap:.2g} after {cpu:.0f} CPU s"
            if base is None:
                base = (res.nodes, cpu) if res.optimal else None
            done = base is not None and res.optimal
            rows.append([f"{name} k={k}", label, cell, res.nodes, f"{value:.6f}",
                         _ratio(res.nodes, base[0]) if done else "-", _ratio(cpu, base[1]) if done else "-"])
            print(" | ".join(map(str, rows[-1])), flush=True)
    return rows


def main(argv=()):
    parser = argparse.ArgumentParser(prog="python -m benchmarks dsearch_slots")
    parser.add_argument("--time-limit", type=float, default=300.0,
                        help="seconds per whole solve (wall), and CPU seconds per level search")
    parser.add_argument("--solves", default="gun:11,brain:11,shark:11", help="model:k pairs for the whole solves")
    parser.add_argument("--directions", choices=("grid", "true"), default="grid")
    parser.add_argument("--levels", choices=("all", "none"), default="all", help="none: skip the level searches")
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args(list(argv))
    try:
        pairs = [(m, int(k)) for m, k in (p.split(":") for p in args.solves.split(",") if p)]
    except ValueError:
        parser.error(f"--solves: expected model:k pairs separated by commas, got {args.solves!r}")
    parts = []
    if args.levels == "all":
        rows = bench_levels(args.time_limit)
        parts += ["**Level searches** (one process, tuned node LPs; '-': the baseline did not finish):",
                  table(["instance", "level", "slots", "result", "nodes", "LP checks", "pruned by LP",
                         "of them by slots", "nodes / baseline", "CPU / baseline"], rows)]
    if pairs:
        rows = bench_solves(pairs, args.directions, args.time_limit)
        parts += [f"**Whole solves** (`dsearch`, `workers=1`, the {args.directions} metric, time limit "
                  f"{args.time_limit:g} s, rel gap 1e-4):",
                  table(["instance", "slots", "result", "nodes", "value", "nodes / baseline", "CPU / baseline"], rows)]
    body = cpu_body(parts)
    print(body)
    if not args.no_write:
        section = "dsearch_slots" if args.directions == "grid" else "dsearch_slots_true"
        write_section(section, body, command=" ".join(["python -m benchmarks dsearch_slots", *argv]))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
