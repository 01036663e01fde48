"""Benchmark "bnb_options": what the branch-and-bound's speed options buy, measured.

1. The persistent LP (:class:`milpgrasp.solvers.relax.CardinalityLP`): the median time
   of a HiGHS re-solve against the number of direction rows in the LP, with nothing
   changed and after one column-bound change (rows: the suite table of airplane, k = 7).
   The baseline is the 500-row LP, the ratio is baseline / time: why ``max_rows`` exists.
2. ``bnb`` with its default options against one option changed at a time, on a few suite
   instances, each run with the same time limit: the time to proof or the gap left.
   The baseline is the default run on the same instance in the same process.

Usage::

    python -m benchmarks bnb_options [--time-limit=S] [--no-write]
"""

import argparse
import sys

import numpy as np

from ._report import median_time, table, write_section
from ._suite import suite_problem, variant_rows

INSTANCES = (("airplane", 7), ("airplane", 39), ("shark", 7))
VARIANTS = (
    ("default", {}),
    ("reliability=None (strong branching at every node)", {"reliability": None}),
    ("strong_fix_rate=0.1 (strong-branch all while it fixes; the old default)", {"strong_fix_rate": 0.1}),
    ("inherit_order=True (remainders keep the parent's order; the old default)", {"inherit_order": True}),
    ("max_rows=None (keep every generated row)", {"max_rows": None}),
    ("race=None (one search: reliability branching alone, one core)", {"race": None}),
    ('branching="row", race=None (row branching alone, one core)', {"branching": "row", "race": None}),
)


def bench_lp(problem):
    from milpgrasp.solvers.relax import CardinalityLP

    n = problem.n_candidates
    rng = np.random.default_rng(0)
    out, base = [], None
    for n_rows in (500, 200, 100, 50):
        ids = rng.choice(problem.n_directions, n_rows, replace=False)
        lp = CardinalityLP(n, problem.k)
        lp.add_rows(problem.support[ids], problem.offset[ids])
        lo, hi = np.zeros(n), np.ones(n)
        lp.set_bounds(lo, hi)
        lp.solve()
        same = median_time(lp.solve, repeat=50)
        stored = lp.get_basis()
        j = iter(range(10**6))

        def one_change():
            upper = hi.copy()
            upper[next(j) % n] = 0.0
            lp.set_basis(stored)
            lp.set_bounds(lo, upper)
            lp.solve()

        changed = median_time(one_change, repeat=50)
        base = base or (same, changed)
        out.append([n_rows, f"{same * 1e3:.3f}", f"{base[0] / same:.1f}x", f"{changed * 1e3:.3f}",
                    f"{base[1] / changed:.1f}x"])
        print(out[-1], flush=True)
    headers = ["rows", "re-solve, unchanged (ms)", "vs 500 rows", "re-solve after one bound change (ms)",
               "vs 500 rows"]
    return table(headers, out)


def bench_variants(time_limit):
    rows = []
    for name, k in INSTANCES:
        variants = [(label, dict(options, rel_gap=1e-4)) for label, options in VARIANTS]
        rows += variant_rows(f"{name} k={k}", suite_problem(name, k), "bnb", variants, time_limit=time_limit)
    headers = ["instance", "options", "result", "nodes", "incumbent", "time / default time"]
    return table(headers, rows)


def main(argv=()):
    parser = argparse.ArgumentParser(prog="python -m benchmarks bnb_options")
    parser.add_argument("--time-limit", type=float, default=60.0)
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args(list(argv))
    lp_body = bench_lp(suite_problem("airplane", 7))
    var_body = bench_variants(args.time_limit)
    body = (
        "**The persistent LP: HiGHS re-solve time against rows** (airplane k = 7 table rows, "
        "101 columns; medians of 50):\n\n" + lp_body
        + f"\n\n**`bnb` options, one changed at a time** (time limit {args.time_limit:g} s, rel gap 1e-4; "
        "times are wall-clock on a shared 2-core machine):\n\n" + var_body
    )
    print(body)
    if not args.no_write:
        write_section("bnb_options", body, argv=argv)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
