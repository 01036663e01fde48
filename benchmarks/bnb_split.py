"""Benchmark "bnb_split": bnb's second process searching a share of the tree against the race.

Issue 30 compares ``bnb`` with Gurobi on the suite at k = 15-23 (frictionless Q∞, the grid
objective, 100 random faces, seed 0: :func:`._suite.suite_problem`), where ``bnb`` runs its
LP engine on two processes. Each instance is solved twice in the same process, back to back
and in alternating order: the default (``split_k=12``: at these k the second process takes
a share of the main search's open nodes, module ``milpgrasp.solvers.bnb.race``) and the
baseline ``split_k=None`` (the second process races the other branching rule over the whole
tree, the default before the split). Per run: the time to proof or the relative gap left,
both processes' nodes, this process's CPU seconds and the children's (``resource``), and
per variant the proven count and the median gap; the ratio column is the split's gap over
the race's, per instance.

Each solve is a row of a JSON-lines results file (``--results``), appended as it ends; a run
with the same settings skips the solves already there::

    python -m benchmarks bnb_split [--models=shark,brain,gun] [--ks=15,19,23] [--instances=shark:15,gun:23]
                                   [--time-limit=30] [--nodes=N] [--variants=split,race] [--results=FILE]
                                   [--no-write]
"""

import argparse
import json
import os
import resource
import statistics
import sys
import time
from pathlib import Path

from ._report import table, write_section
from ._suite import model_ks, suite_problem, timed_solve

#: the default (split from k = 12), the race at every k (the default before), the split at every k
VARIANTS = {"split": {}, "race": {"split_k": None}, "split-all": {"split_k": 1}}


def _cpu():
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime, kids.ru_utime + kids.ru_stime


def _solve(problem, variant, time_limit, nodes):
    from milpgrasp.result import relative_gap

    (c0, k0) = _cpu()
    res, wall = timed_solve(problem, "bnb", time_limit=time_limit, node_limit=nodes, **VARIANTS[variant])
    (c1, k1) = _cpu()
    return dict(status=res.status.name, optimal=bool(res.optimal), wall=wall, margin=float(res.grid_margin),
                bound=float(res.bound), gap=float(relative_gap(res.grid_margin, res.bound)), nodes=int(res.nodes),
                cpu=c1 - c0, child_cpu=k1 - k0, message=res.message[-400:])


def _key(name, k, variant, limit, nodes=None):
    return f"bnb_split|{name}|k={k}|limit={limit:g}|{variant}" + ("" if nodes is None else f"|nodes={nodes}")


def _load(path):
    rows = {}
    if path is not None and Path(path).exists():
        for line in Path(path).read_text().splitlines():
            if line.strip():
                row = json.loads(line)
                rows[row["key"]] = row
    return rows


def main(argv=()):
    parser = argparse.ArgumentParser(prog="python -m benchmarks bnb_split")
    parser.add_argument("--models", default="shark,brain,gun")
    parser.add_argument("--ks", default="15,19,23")
    parser.add_argument("--instances", default="", help="model:k pairs (e.g. shark:15,gun:23) instead of the product")
    parser.add_argument("--time-limit", type=float, default=30.0)
    parser.add_argument("--nodes", type=int, default=None,
                        help="the main search's node limit (the comparison then depends less on the load)")
    parser.add_argument("--variants", default="split,race")
    parser.add_argument("--results", default=None, help="JSON-lines file of the solves (resumed)")
    parser.add_argument("--note", default="", help="a sentence on the run's conditions, for the section")
    parser.add_argument("--section", default="bnb_split", help="the section of docs/benchmarks.md to write")
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args(list(argv))
    variants = args.variants.split(",")
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown:
        parser.error(f"unknown variants {unknown}; valid: {sorted(VARIANTS)}")
    from milpgrasp.solvers._warm import simplex

    simplex()  # the kernels loaded before any clock starts
    done = _load(args.results)
    instances = [(name, int(k)) for name in args.models.split(",") for k in args.ks.split(",")]
    if args.instances:
        instances = model_ks(args.instances)
    for index, (name, k) in enumerate(instances):
        problem = None
        order = variants if index % 2 == 0 else variants[::-1]
        for variant in order:
            key = _key(name, k, variant, args.time_limit, args.nodes)
            if key in done:
                continue
            problem = problem or suite_problem(name, k)
            row = dict(key=key, model=name, k=k, variant=variant, limit=args.time_limit,
                       load=os.getloadavg()[0], **_solve(problem, variant, args.time_limit, args.nodes),
                       end=time.strftime("%H:%M", time.gmtime()))
            done[key] = row
            print(f"{name} k={k} {variant}: {row['status']} gap {row['gap']:.4g} nodes {row['nodes']} "
                  f"wall {row['wall']:.1f} s cpu {row['cpu']:.1f}+{row['child_cpu']:.1f} s", flush=True)
            if args.results is not None:
                with open(args.results, "a") as fh:
                    fh.write(json.dumps(row) + "\n")
    ends = sorted(r["end"] for r in done.values() if "end" in r)
    span = f"solves ending {ends[0]}-{ends[-1]} UTC" if ends else "times not recorded"
    rows, ratios = [], []
    for name, k in instances:
        got = {v: done.get(_key(name, k, v, args.time_limit, args.nodes)) for v in variants}
        if any(r is None for r in got.values()):
            continue
        cells = [f"{name} k={k}"]
        for v in variants:
            r = got[v]
            cells.append(f"{r['wall']:.1f} s" if r["optimal"] else f"gap {r['gap']:.4f}")
            cells.append(f"{r['nodes']:,}")
        first = "split" if "split" in got else "split-all"
        if first in got and "race" in got:
            a, b = got[first]["gap"], got["race"]["gap"]
            ratio = a / b if b > 0 else (1.0 if a == 0 else float("inf"))
            ratios.append(ratio)
            cells.append(f"{ratio:.2f}")
        rows.append(cells)
    headers = ["instance"] + [h for v in variants for h in (v, f"{v} nodes")]
    if len(rows) and ratios:
        headers.append("gap split / race")
    summary = []
    for v in variants:
        rs = [done[_key(n, k, v, args.time_limit, args.nodes)] for n, k in instances if _key(n, k, v, args.time_limit, args.nodes) in done]
        if rs:
            summary.append(f"{v}: {sum(r['optimal'] for r in rs)}/{len(rs)} proven, median gap "
                           f"{statistics.median(r['gap'] for r in rs):.4f}, median nodes "
                           f"{statistics.median(r['nodes'] for r in rs):,.0f}")
    if ratios:
        summary.append(f"median gap ratio split / race {statistics.median(ratios):.2f}")
    body = (
        f"Instances: {', '.join(f'{n} k={k}' for n, k in instances)} (suite, grid objective, frictionless Q∞); "
        f"time limit {args.time_limit:g} s"
        + ("" if args.nodes is None else f", node limit {args.nodes:,} (the main search's)")
        + "; `bnb` defaults, variant `split` (`split_k=12`: the second process "
        "searches a share of the tree) against `race` (`split_k=None`: it races the other rule over the whole "
        f"tree), back to back per instance in alternating order ({span}). "
        f"{args.note}\n\n" + table(headers, rows) + "\n\n" + "; ".join(summary) + "."
    )
    print(body)
    if not args.no_write:
        write_section(args.section, body, command=" ".join(["python -m benchmarks bnb_split", *argv]))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
