"""Benchmark "bnb_large": the LP search's tree at k = 15-23, HiGHS node LPs against the compiled dual simplex.

Issue 30 compares ``bnb`` with Gurobi at k = 15-23, where ``bnb`` runs its LP engine. This
benchmark isolates the search's tree from the machine's load: one process (``race=None``,
``handoff=None``, ``engine="lp"``), a fixed node budget, and for each run the bound reached,
the CPU seconds it took (``time.process_time``), nodes per CPU second and the bound's gap to
the best margin found by any run. The baseline is the node LPs by HiGHS (``lp_solver="highs"``,
the default until the compiled dual simplex of ``relax/_simplex_kernel.py``), run first in the
same process on the same instances; a third run gives the default (compiled) about the CPU
seconds the baseline took (a node budget in proportion)::

    python -m benchmarks bnb_large [--models=airplane,shark,brain] [--ks=15] [--nodes=3000]
                                   [--time-limit=300] [--no-write]
"""

import argparse
import sys
import time

from ._report import table, write_section
from ._suite import suite_problem

OLD = {"lp_solver": "highs"}
NEW = {"lp_solver": "compiled"}  # what "auto" takes once the kernels are cached (warmed first here)
SEARCH = {"engine": "lp", "race": None, "handoff": None, "rel_gap": 1e-4}


def _run(problem, options, nodes, time_limit):
    from milpgrasp.solvers.bnb import branch_and_bound

    c0 = time.process_time()
    res = branch_and_bound(problem, node_limit=nodes, time_limit=time_limit, **SEARCH, **options)
    return res, time.process_time() - c0


def main(argv=()):
    parser = argparse.ArgumentParser(prog="python -m benchmarks bnb_large")
    parser.add_argument("--models", default="airplane,shark,brain")
    parser.add_argument("--ks", default="15")
    parser.add_argument("--nodes", type=int, default=3000)
    parser.add_argument("--time-limit", type=float, default=300.0)
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args(list(argv))
    from milpgrasp.solvers._warm import simplex

    simplex()  # the kernels loaded before any clock starts
    rows = []
    for name in args.models.split(","):
        for k in (int(v) for v in args.ks.split(",")):
            problem = suite_problem(name, k)
            old, old_cpu = _run(problem, OLD, args.nodes, args.time_limit)
            new, new_cpu = _run(problem, NEW, args.nodes, args.time_limit)
            # the new defaults again with about the old defaults' CPU seconds (nodes in proportion)
            more = int(min(20, max(1.0, old_cpu / max(new_cpu, 1e-9))) * args.nodes)
            same, same_cpu = _run(problem, NEW, more, args.time_limit) if more > args.nodes else (new, new_cpu)
            best = max(old.grid_margin, new.grid_margin, same.grid_margin)
            runs = (("HiGHS LPs", old, old_cpu), ("compiled LPs", new, new_cpu),
                    ("compiled LPs, HiGHS's CPU", same, same_cpu))
            for label, res, cpu in runs:
                rows.append([f"{name} k={k}", label, res.nodes, f"{cpu:.1f}", f"{res.bound:.5f}",
                             f"{(res.bound - best) / abs(best):.4f}", f"{res.nodes / max(cpu, 1e-9):.0f}",
                             f"{cpu / max(old_cpu, 1e-9):.2f}"])
                print(rows[-1], flush=True)
    headers = ["instance", "search", "nodes", "CPU s", "bound", "bound over best margin - 1", "nodes per CPU s",
               "CPU / HiGHS CPU"]
    body = (
        f"One process (`race=None`, `handoff=None`, `engine=\"lp\"`), {args.nodes:,} nodes at most, time limit "
        f"{args.time_limit:g} s, rel gap 1e-4; the baseline `lp_solver=\"highs\"` (node LPs by HiGHS) run first "
        "on each instance in the same process, then the default (the compiled dual simplex); the third row gives "
        "the default the baseline's CPU seconds "
        "(a node budget in proportion). CPU seconds from `time.process_time` (the figures are "
        "comparable under load; wall times are not).\n\n" + table(headers, rows)
    )
    print(body)
    if not args.no_write:
        write_section("bnb_large", body, argv=argv)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
