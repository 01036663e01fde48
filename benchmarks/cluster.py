"""Benchmark "cluster": one exact solve spread over Dask workers, and its replay at scale.

On this machine, in one run: the single-machine search (``dsearch`` with ``workers=1``,
one core, and with its default two processes), then ``solve(..., cluster=...)`` on a
``LocalCluster`` of 1 and of 2 worker processes (one thread each), every worker warmed
(its compiled kernels loaded) before the clock starts. Each cluster solve records its task
tree (each task's cost, parent, start: :mod:`milpgrasp.solvers.cluster.replay`), written
to ``benchmarks/results/cluster_<model>_k<k>.json``; the replay then schedules the same
tasks with the same costs on 1, 2, 8, 32 and 128 virtual workers (list scheduling, best
bound first, as the driver does), and the critical path (the longest chain of tasks) says
what no number of workers beats. The replay at 1 and 2 workers, against the measured
times, is its own check.

Instances: the benchmark suite (:mod:`._suite`: 100 random faces, seed 0, frictionless
Q∞, the grid objective at resolution 3, 2,916 directions).

Usage::

    python -m benchmarks cluster [--models=gun] [--ks=11] [--method=dsearch] [--time-limit=S]
                                 [--slice=S] [--subtrees=N] [--replay-only] [--extrapolate=CORE_S]
                                 [--no-write]
"""

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

from ._report import machine, table, write_section
from ._suite import suite_problem, timed_solve

RESULTS = Path(__file__).resolve().parent / "results"
SCALES = (1, 2, 8, 32, 128)


def _warm(dask_worker=None):
    """Load the compiled kernels in a worker (a small solve of each method)."""
    import milpgrasp as mg
    from milpgrasp.report import table_results

    problem = mg.problem_from_model("brain", k=7, n_candidates=20, resolution=2)
    with table_results():
        mg.solve(problem, "dsearch", directions="grid", workers=1)
        mg.solve(problem, "bnb", directions="grid", race=None)
    return True


def _local_cluster(n_workers):
    from distributed import Client, LocalCluster

    root = str(Path(__file__).resolve().parent.parent)
    os.environ["PYTHONPATH"] = root + os.pathsep + os.environ.get("PYTHONPATH", "")
    cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True, dashboard_address=None)
    client = Client(cluster)
    client.run(_warm)
    return cluster, client


def _cluster_run(problem, method, n_workers, args):
    from milpgrasp.solvers.cluster import ClusterOptions

    cluster, client = _local_cluster(n_workers)
    try:
        record = []
        spec = ClusterOptions(client, slice_seconds=args.slice, subtrees=args.subtrees, record=record)
        res, wall = timed_solve(problem, method, cluster=spec, time_limit=args.time_limit)
    finally:
        client.close()
        cluster.close()
    return res, wall, record


def _row(label, res, wall):
    return {"column": label, "status": res.status.value, "wall": wall, "margin": res.grid_margin,
            "bound": res.bound, "gap": res.gap, "nodes": res.nodes, "message": res.message}


def record_instance(model, k, args):
    """Run the columns on one instance; the results dict (also written to the results file)."""
    problem = suite_problem(model, k)
    _warm()
    rows, records = [], {}
    single = {"dsearch": {"workers": 1}, "bnb": {"race": None}}[args.method]
    for label, options in ((f"{args.method} (1 core)", single), (f"{args.method} (2 processes)", {})):
        res, wall = timed_solve(problem, args.method, time_limit=args.time_limit, **options)
        rows.append(_row(label, res, wall))
        print(f"{model} k={k} {label}: {res.status.value} {wall:.1f} s gap {res.gap:.3g}", flush=True)
    for n in (1, 2):
        res, wall, record = _cluster_run(problem, args.method, n, args)
        rows.append(_row(f"cluster, {n} worker(s)", res, wall))
        records[n] = {"record": record, "wall": wall}
        print(f"{model} k={k} cluster {n}: {res.status.value} {wall:.1f} s gap {res.gap:.3g}; {res.message}",
              flush=True)
    out = {"model": model, "k": k, "method": args.method, "time_limit": args.time_limit, "slice": args.slice,
           "subtrees": args.subtrees, "rows": rows, "records": records,
           "finished": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "load": os.getloadavg()[0]}
    path = RESULTS / f"cluster_{model}_k{k}.json"
    path.write_text(json.dumps(out, indent=1, default=float))
    return out


def replay_rows(out):
    """The replay of each recorded tree at every scale (predicted seconds), and its critical path."""
    from milpgrasp.solvers.cluster.replay import critical_path, replay

    rows = []
    for n, rec in sorted(out["records"].items(), key=lambda kv: int(kv[0])):
        record = rec["record"]
        if not record:
            continue
        tail = max(0.0, rec["wall"] - max(r["finished"] for r in record))
        cost = sum(r["cost"] for r in record if r.get("cost") is not None)
        predicted = [replay(record, p, tail=tail) for p in SCALES]
        nodes = sum(r.get("nodes", 0) for r in record)
        rows.append([f"{out['model']} {out['k']}", f"{n} worker(s)", str(len(record)), f"{cost:.0f}",
                     f"{nodes / 1e3:.0f} k", f"{nodes / max(cost, 1e-9) / 1e3:.1f} k",
                     f"{rec['wall']:.1f}"] + [f"{t:.1f}" for t in predicted]
                    + [f"{critical_path(record):.1f}"])
    return rows


def main(argv=()):
    parser = argparse.ArgumentParser(prog="python -m benchmarks cluster")
    parser.add_argument("--models", default="gun")
    parser.add_argument("--ks", default="11")
    parser.add_argument("--method", default="dsearch", choices=("dsearch", "bnb"))
    parser.add_argument("--time-limit", type=float, default=120.0)
    parser.add_argument("--slice", type=float, default=4.0)
    parser.add_argument("--subtrees", type=int, default=None)
    parser.add_argument("--replay-only", action="store_true", help="replay the results files, run nothing")
    parser.add_argument("--extrapolate", type=float, default=1000.0,
                        help="core-seconds of a solve not recorded (default: vase k = 11's estimate)")
    parser.add_argument("--no-write", action="store_true", help="do not write docs/benchmarks.md")
    args = parser.parse_args(list(argv))
    outs = []
    for model in args.models.split(","):
        for k in (int(x) for x in args.ks.split(",")):
            path = RESULTS / f"cluster_{model}_k{k}.json"
            if args.replay_only:
                if path.exists():
                    outs.append(json.loads(path.read_text()))
                continue
            outs.append(record_instance(model, k, args))
    measured, replayed = [], []
    for out in outs:
        by = {r["column"]: r for r in out["rows"]}
        base = next(r for label, r in by.items() if "1 core" in label)
        for r in out["rows"]:
            ratio = base["wall"] / r["wall"] if r["wall"] else float("nan")
            measured.append([f"{out['model']} {out['k']}", r["column"], r["status"], f"{r['wall']:.1f}",
                             f"{r['gap']:.2g}", f"{ratio:.2f}"])
        one, two = by.get("cluster, 1 worker(s)"), by.get("cluster, 2 worker(s)")
        if one and two:
            print(f"{out['model']} {out['k']}: 2 workers {one['wall'] / two['wall']:.2f}x faster than 1", flush=True)
        replayed += replay_rows(out)
    for row in measured + replayed:
        print(" | ".join(row))
    # the work a cluster solve did, over the single-machine one-core search's time
    factors = []
    for out in outs:
        base = next(r for r in out["rows"] if "1 core" in r["column"])
        for n, rec in out["records"].items():
            cost = sum(r["cost"] for r in rec["record"] if r.get("cost") is not None)
            row = next(r for r in out["rows"] if r["column"] == f"cluster, {n} worker(s)")
            if base["status"] == "optimal" and row["status"] == "optimal":
                factors.append(cost / base["wall"])
    factor = statistics.median(factors) if factors else float("nan")
    core_seconds = args.extrapolate
    extrapolated = {p: core_seconds * factor / p for p in SCALES}
    if args.no_write or not outs:
        return
    load = statistics.median(out["load"] for out in outs)
    limits = ", ".join(f"{o['time_limit']:g} s ({o['model']} {o['k']})" for o in outs)
    body = (
        f"One exact solve (`{outs[0]['method']}`) spread over a Dask `LocalCluster` on this machine "
        f"({machine()}; other jobs were running: load average {load:.1f} at the end), beside the single-machine "
        f"search in the same run. Suite instances (100 random faces, seed 0, frictionless Q∞, grid objective, "
        f"2,916 directions), time limits {limits}, "
        f"slices of {outs[0]['slice']:g} s, the root split into {outs[0]['subtrees'] or 'four per thread'} pieces. "
        "'vs 1 core' is the single-machine one-core time over the row's time.\n\n"
        + table(["instance", "column", "status", "wall s", "gap", "vs 1 core"], measured)
        + "\n\nThe recorded task trees (`benchmarks/results/cluster_<model>_k<k>.json`) replayed on a virtual "
        "clock (list scheduling, best bound first; the same tasks and costs, so the same tree: on more workers "
        "the incumbent could come sooner or later and prune other subtrees): predicted seconds on P workers, and "
        "the critical path (the longest chain of tasks, which no number of workers beats).\n\n"
        + table(["instance", "recorded on", "tasks", "task s", "nodes", "nodes / task s", "measured s"]
                + [f"P={p}" for p in SCALES]
                + ["critical path s"], replayed)
        + f"\n\nThe cluster solves' task seconds over the one-core search's time, where both proved: median "
        f"{factor:.1f}x ({', '.join(f'{f:.1f}' for f in factors)}): the price of the split (each task's set-up, "
        "slices that run out, incumbents seen only when a task starts). At that price a solve of "
        f"{core_seconds:g} core-seconds on one core (vase k = 11 by the measured growth of the direction search, "
        "issue 30; not recorded here: it does not fit in this session on 2 shared cores) needs about "
        f"{core_seconds * factor:,.0f} task-seconds: at best "
        + ", ".join(f"{extrapolated[p]:.0f} s on {p}" for p in SCALES if p >= 8)
        + " workers (perfect balance; the critical path of that tree is not known without recording it)."
    )
    command = " ".join(["python -m benchmarks cluster", *(a for a in argv if a != "--replay-only")])
    write_section("exact at scale", "**Exact at scale.** " + body, command=command)


if __name__ == "__main__":
    main(sys.argv[1:])
