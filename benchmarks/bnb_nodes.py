"""Benchmark "bnb_nodes": the LP search's node throughput at equal nodes, this tree against another.

Issue 30's lever is the nodes a CPU second of the LP search (Gurobi proved shark k = 15 at about
2,900 nodes a second). One process (``engine="lp"``, ``race=None``, ``handoff=None``), a fixed
node budget, the default options otherwise: for each instance and repetition a fresh interpreter
runs the search from each tree in turn (interleaved, so both see the same load), after a 30-node
solve that loads the kernels; it reports the CPU seconds (``time.process_time``), the nodes per
CPU second, the bound reached (the same tree gives the same bound) and the median ratio of the
rates::

    python -m benchmarks bnb_nodes --against=/work/main [--instances=shark:15,airplane:23,brain:15]
                                   [--nodes=4000] [--reps=3] [--no-write]

Both trees must have their kernels cached (``python -m milpgrasp._jit warm`` in each): a tree
without them runs its node LPs by HiGHS.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

from ._report import table, write_section
from ._suite import model_ks

HERE = Path(__file__).resolve().parent.parent

_ONE = """
import json, sys, time
sys.path.insert(0, '.')
from benchmarks._suite import suite_problem
from milpgrasp.solvers.bnb import branch_and_bound
name, k, nodes = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
problem = suite_problem(name, k)
options = dict(engine='lp', race=None, handoff=None)
branch_and_bound(problem, node_limit=30, **options)
c0 = time.process_time()
res = branch_and_bound(problem, node_limit=nodes, **options)
print(json.dumps({'nodes': res.nodes, 'cpu': time.process_time() - c0, 'bound': res.bound}))
"""


def _run(tree, name, k, nodes):
    out = subprocess.run([sys.executable, "-c", _ONE, name, str(k), str(nodes)], cwd=tree, capture_output=True,
                         text=True, check=True, env={**os.environ, "PYTHONPATH": str(tree)})
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=()):
    parser = argparse.ArgumentParser(prog="python -m benchmarks bnb_nodes")
    parser.add_argument("--against", required=True, help="the other tree (a checkout of the package)")
    parser.add_argument("--instances", default="shark:15,airplane:23,brain:15")
    parser.add_argument("--nodes", type=int, default=4000)
    parser.add_argument("--reps", type=int, default=3)
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args(list(argv))
    trees = (("this tree", HERE), ("other", Path(args.against).resolve()))
    instances = model_ks(args.instances)
    runs = {}
    for _ in range(args.reps):
        for name, k in instances:
            for label, tree in reversed(trees):  # the other tree first in each pair
                got = _run(tree, name, k, args.nodes)
                runs.setdefault((name, k, label), []).append(got)
                print(name, k, label, got, flush=True)
    rows = []
    for name, k in instances:
        rate = {}
        for label, _ in trees:
            got = runs[(name, k, label)]
            rate[label] = [g["nodes"] / g["cpu"] for g in got]
            bounds = sorted({f"{g['bound']:.6f}" for g in got})
            rows.append([f"{name} k={k}", label, f"{statistics.median(g['cpu'] for g in got):.2f}",
                         f"{statistics.median(rate[label]):.0f}", " / ".join(bounds)])
        ratios = [a / b for a, b in zip(rate["this tree"], rate["other"])]
        rows[-2].append(f"{statistics.median(ratios):.2f} ({min(ratios):.2f}-{max(ratios):.2f})")
        rows[-1].append("")
    headers = ["instance", "tree", "median CPU s", "median nodes per CPU s", "bounds at the node limit",
               "rate ratio this / other, median (range)"]
    body = (
        f"One process (`engine=\"lp\"`, `race=None`, `handoff=None`, the defaults otherwise), {args.nodes:,} nodes, "
        f"{args.reps} repetitions, each a fresh interpreter per tree, the two trees interleaved; other: "
        f"`{args.against}`. CPU seconds from `time.process_time` (comparable under load, wall times are not); "
        "the rate includes the root phase and its heuristics.\n\n" + table(headers, rows)
    )
    print(body)
    if not args.no_write:
        write_section("bnb_nodes", body, argv=argv)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
