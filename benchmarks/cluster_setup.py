"""Benchmark "cluster_setup": a cluster dsearch task's set-up, per task and per worker.

On the open frontier of a one-core search of a suite instance stopped after a few seconds
(its subtrees, as a cluster task gets them), in this process: the CPU seconds a task spends
before its first node when it builds a sub-problem and the direction search's tables of it
(the former tasks, ``ClusterOptions(worker_tables=False)``: a ``dsearch`` call stopped at
its first node), against a task on the worker's tables of the whole problem
(:mod:`milpgrasp.solvers.cluster.tables`: the cache looked up, the subtree's node bound,
its search allocated), and the build of those tables once per worker. Twice each,
interleaved; prints, writes nothing.

Usage::

    python -m benchmarks cluster_setup [--instance=gun:11] [--seconds=3]
"""

import argparse
import time

import numpy as np

from ._suite import suite_problem


def main(argv=()):
    import milpgrasp as mg
    from milpgrasp.report import table_results
    from milpgrasp.solvers.cluster.subtree import sub_problem
    from milpgrasp.solvers.cluster.tables import worker_tables
    from milpgrasp.solvers.dsearch import DsearchOptions, search_frontier
    from milpgrasp.solvers.dsearch.codes import EXCLUDED, FREE, SELECTED
    from milpgrasp.solvers.dsearch.search import LevelSearch, node_upper_bound

    parser = argparse.ArgumentParser(prog="python -m benchmarks cluster_setup")
    parser.add_argument("--instance", default="gun:11")
    parser.add_argument("--seconds", type=float, default=3.0, help="the stopped search's time limit")
    args = parser.parse_args(list(argv))
    model, k = args.instance.split(":")
    problem = suite_problem(model, int(k))
    worker_tables(problem, "warm")  # the kernels loaded
    with table_results():
        _, lp_r, frontier = search_frontier(problem, DsearchOptions(workers=1, time_limit=args.seconds))
    if frontier is None:
        print("the search finished within --seconds: no frontier (raise --seconds? no: lower it)")
        return
    n = problem.n_candidates
    subs = [(np.asarray(inc, dtype=np.int64), np.setdiff1d(np.arange(n), np.union1d(inc, exc)))
            for inc, exc, _ in frontier[1]]
    node_lp = lp_r or True
    c0 = time.process_time()
    worker_tables(problem, "bench", node_lp=node_lp)
    print(f"{args.instance}: {len(subs)} frontier subtrees; the tables built once per worker: "
          f"{time.process_time() - c0:.3f} CPU s")
    for rep in range(2):
        c0 = time.process_time()
        for inside, cols in subs:
            sub = sub_problem(problem, inside, cols)
            with table_results():
                mg.solve(sub, "dsearch", workers=1, node_limit=1, incumbent=sub.largest_columns(),
                         node_lp=min(lp_r or 1, sub.k), polish=False)
        old = (time.process_time() - c0) / len(subs)
        c0 = time.process_time()
        for inside, cols in subs:
            tables, lp, _, _ = worker_tables(problem, "bench", node_lp=node_lp)
            status = np.full(n, EXCLUDED, dtype=np.int8)
            status[cols] = FREE
            status[inside] = SELECTED
            node_upper_bound(tables, status)
            LevelSearch(tables, inside, np.flatnonzero(status == EXCLUDED), lp=lp)
        new = (time.process_time() - c0) / len(subs)
        print(f"set-up a task, run {rep + 1}: a sub-problem's tables {old:.4f} CPU s, the worker's tables "
              f"{new:.4f} CPU s ({old / max(new, 1e-9):.0f}x)", flush=True)


if __name__ == "__main__":
    import sys

    main(sys.argv[1:])
