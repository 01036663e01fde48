"""Benchmark "cluster": one exact solve spread over Dask workers, and its replay at scale.

On this machine, in one run: the single-machine search (``dsearch`` with ``workers=1``,
one core, and with its default two processes), then ``solve(..., cluster=...)`` on a
``LocalCluster`` of 1 and of 2 worker processes (one thread each), every worker warmed
(its compiled kernels loaded) before the clock starts. Each cluster solve records its task
tree (each task's wall and CPU seconds, parent, start, nodes:
:mod:`milpgrasp.solvers.cluster.replay`), written to
``benchmarks/results/cluster_<model>_k<k>.json``.

What it prints, for each instance: wall seconds, CPU seconds (the single-machine search's
own process and its children; a cluster solve's tasks summed) and nodes per CPU second,
then "2 workers vs 1": the wall ratio (the target: at least 1.7x), the ratio of the CPU
work the two solves did (1.0: the split did not add work) and the ratio of their
CPU-cost replays at P = 1 and 2. On a machine shared with other jobs the wall ratio
measures the load as much as the solve; the CPU figures do not, which is why they are
printed beside it (and the load average at the start and end of each run).

The replay schedules the recorded tasks with their CPU costs (what a task takes on a core
of its own) on 1, 2, 8, 32 and 128 virtual workers (list scheduling, best bound first, as
the driver does); the critical path (the longest chain of tasks) says what no number of
workers beats. A solve stopped by its time limit has a partial tree: its replay is a
lower bound on the work (the subtrees still open are not in it).

Instances: the benchmark suite (:mod:`._suite`: 100 random faces, seed 0, frictionless
Q∞, the grid objective at resolution 3, 2,916 directions).

Usage::

    python -m benchmarks cluster [--models=gun] [--ks=11] [--instances=gun:11,...] [--method=dsearch] [--time-limit=S]
                                 [--slice=S] [--subtrees=N] [--workers=1,2] [--no-single] [--no-ceiling]
                                 [--include=vase:11,...] [--replay-only] [--no-write] [--record-log=PATH]
                                 [--verbose] [--tables=worker,task] [--rest-pieces=N]
                                 [--replay-log=model:k:workers:PATH,...]

``--include`` adds recorded instances (their results files) to the tables without running
them again (a long recording, say ``nice -n 19 python -m benchmarks cluster --models=vase
--ks=11 --workers=1 --no-single --subtrees=128 --time-limit=900 --no-write``).
"""

import argparse
import json
import os
import resource
import statistics
import sys
import time
from pathlib import Path

from ._report import machine, table, write_section
from ._suite import model_ks, suite_problem, timed_solve

RESULTS = Path(__file__).resolve().parent / "results"
SCALES = (1, 2, 8, 32, 128)
#: the single-machine search on one core
_SINGLE = {"dsearch": {"workers": 1}, "bnb": {"race": None}}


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


def _cpu():
    """CPU seconds of this process and its ended children."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def _one_core(problem, method, time_limit):
    """One one-core search in a worker: ``(wall, CPU seconds, nodes, status)``."""
    c0, t0 = _cpu(), time.perf_counter()
    res, _ = timed_solve(problem, method, time_limit=time_limit, **_SINGLE[method])
    return time.perf_counter() - t0, _cpu() - c0, res.nodes, res.status.value


def _ceiling(problem, method, args):
    """What two worker processes of this machine give two independent one-core searches: the
    same search alone on one worker, then on both workers at once (the machine's ceiling for
    a 2-worker speedup: two cores, shared with whatever else runs). Rows of
    ``(label, wall, cpu, nodes, status)``."""
    cluster, client = _local_cluster(2)
    try:
        data = client.scatter(problem, broadcast=True)
        addresses = sorted(client.nthreads())
        alone = client.submit(_one_core, data, method, args.time_limit, workers=[addresses[0]], pure=False).result()
        both = client.gather([client.submit(_one_core, data, method, args.time_limit, workers=[a], pure=False)
                              for a in addresses])
    finally:
        client.close()
        cluster.close()
    return [("alone", *alone)] + [(f"2 at once, #{i + 1}", *b) for i, b in enumerate(both)]


class _LoggedRecord(list):
    """A task record that also writes each task as a JSON line as it arrives (``--record-log``:
    a long recording stopped before its end keeps the tasks finished so far)."""

    def __init__(self, path):
        super().__init__()
        self.path = path
        Path(path).write_text("")

    def append(self, item):
        super().append(item)
        with open(self.path, "a") as fh:
            fh.write(json.dumps(item, default=float) + "\n")


def _cluster_run(problem, method, n_workers, args, worker_tables=True):
    from milpgrasp.solvers.cluster import ClusterOptions, driver

    if args.rest_pieces is not None:
        driver.REST_PIECES = args.rest_pieces

    cluster, client = _local_cluster(n_workers)
    try:
        record = _LoggedRecord(f"{args.record_log}.w{n_workers}.jsonl") if args.record_log else []
        spec = ClusterOptions(client, slice_seconds=args.slice, subtrees=args.subtrees, record=record,
                              verbose=args.verbose, worker_tables=worker_tables)
        res, wall = timed_solve(problem, method, cluster=spec, time_limit=args.time_limit)
    finally:
        client.close()
        cluster.close()
    return res, wall, record


def _row(label, res, wall, cpu, load):
    return {"column": label, "status": res.status.value, "wall": wall, "cpu": cpu, "margin": res.grid_margin,
            "bound": res.bound, "gap": res.gap, "nodes": res.nodes, "message": res.message, "load": load}


def _task_cpu(record):
    return sum(r["cpu"] for r in record if r.get("cpu") is not None)


def record_instance(model, k, args):
    """Run the columns on one instance; the results dict (also written to the results file)."""
    problem = suite_problem(model, k)
    _warm()
    rows, records = [], {}
    single = _SINGLE[args.method]
    columns = () if args.no_single else ((f"{args.method} (1 core)", single), (f"{args.method} (2 processes)", {}))
    for label, options in columns:
        load = os.getloadavg()[0]
        c0 = _cpu()
        res, wall = timed_solve(problem, args.method, time_limit=args.time_limit, **options)
        rows.append(_row(label, res, wall, _cpu() - c0, (load, os.getloadavg()[0])))
        print(f"{model} k={k} {label}: {res.status.value} {wall:.1f} s, {rows[-1]['cpu']:.1f} CPU s, "
              f"gap {res.gap:.3g}, load {load:.1f} -> {os.getloadavg()[0]:.1f}", flush=True)
    ceiling = []
    if args.ceiling:
        load = os.getloadavg()[0]
        ceiling = _ceiling(problem, args.method, args)
        for label, wall, cpu, nodes, status in ceiling:
            print(f"{model} k={k} one-core search in a worker, {label}: {status} {wall:.1f} s, {cpu:.1f} CPU s, "
                  f"load {load:.1f} -> {os.getloadavg()[0]:.1f}", flush=True)
    for n in args.workers:
        for tables in args.tables:
            load = os.getloadavg()[0]
            res, wall, record = _cluster_run(problem, args.method, n, args, worker_tables=tables == "worker")
            suffix = "" if tables == "worker" else ", per-task tables"
            rows.append(_row(f"cluster, {n} worker(s){suffix}", res, wall, _task_cpu(record),
                             (load, os.getloadavg()[0])))
            records[f"{n}{'' if tables == 'worker' else '-task'}"] = {"record": record, "wall": wall}
            done = [r for r in record if r.get("cost") is not None]
            print(f"{model} k={k} cluster {n}{suffix}: {res.status.value} {wall:.1f} s, {rows[-1]['cpu']:.1f} task "
                  f"CPU s, {len(done)} tasks ({len(done) / max(wall, 1e-9):.1f} a second, "
                  f"{rows[-1]['cpu'] / max(len(done), 1):.3f} CPU s a task), "
                  f"gap {res.gap:.3g}, load {load:.1f} -> {os.getloadavg()[0]:.1f}; {res.message}", flush=True)
    out = {"model": model, "k": k, "method": args.method, "time_limit": args.time_limit, "slice": args.slice,
           "subtrees": args.subtrees, "rest_pieces": args.rest_pieces, "tables": args.tables, "rows": rows, "records": records, "ceiling": ceiling,
           "finished": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "load": os.getloadavg()[0]}
    path = RESULTS / f"cluster_{model}_k{k}.json"
    path.write_text(json.dumps(out, indent=1, default=float))
    return out


def _workers_of(key):
    """The workers of a records key ("2", or "2-task" for the per-task tables)."""
    return int(str(key).split("-")[0])


def _from_log(item):
    """``model:k:workers:PATH`` (a ``--record-log`` file, the tasks finished so far) as a results
    dict whose solve is marked unfinished unless the log's last task closed the proof (not
    known from the log: its predictions are those of a partial tree, lower bounds)."""
    model, k, n, path = item.split(":", 3)
    record = [json.loads(line) for line in Path(path).read_text().splitlines() if line.strip()]
    wall = max((r["finished"] for r in record), default=0.0)
    row = {"column": f"cluster, {int(n)} worker(s)", "status": "unfinished", "wall": wall,
           "cpu": _task_cpu(record), "margin": max((r["best"] for r in record), default=float("nan")),
           "bound": float("nan"), "gap": float("nan"), "nodes": sum(r.get("nodes", 0) for r in record),
           "message": f"record log {path}", "load": None}
    return {"model": model, "k": int(k), "method": "dsearch", "time_limit": float("nan"), "slice": float("nan"),
            "subtrees": None, "rows": [row], "records": {str(int(n)): {"record": record, "wall": wall}},
            "ceiling": [], "finished": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "load": os.getloadavg()[0]}


def _has_cpu(record):
    return bool(record) and all(r.get("cpu") is not None for r in record if r.get("cost") is not None)


def replay_rows(out):
    """The CPU-cost replay of each recorded tree at every scale (predicted seconds), its
    critical path, and the wall-cost replay on as many workers as it was recorded on, beside
    the measured time (the check)."""
    from milpgrasp.solvers.cluster.replay import critical_path, replay

    rows = []
    by = {r["column"]: r for r in out["rows"]}
    for n, rec in sorted(out["records"].items(), key=lambda kv: (_workers_of(kv[0]), str(kv[0]))):
        record = rec["record"]
        if not record:
            continue
        key = "cpu" if _has_cpu(record) else "cost"
        tail = max(0.0, rec["wall"] - max(r["finished"] for r in record))
        done = [r for r in record if r.get("cost") is not None]
        cost = sum(r[key] for r in done)
        predicted = [replay(record, p, tail=tail, cost=key) for p in SCALES]
        nodes = sum(r.get("nodes", 0) for r in record)
        name = f"cluster, {_workers_of(n)} worker(s)" + (", per-task tables" if str(n).endswith("-task") else "")
        status = by.get(name, {}).get("status", "?")
        label = name[len("cluster, "):] + ("" if status == "optimal" else f" ({status}: partial tree)")
        rows.append([f"{out['model']} {out['k']}", label, str(len(done)), key, f"{cost:.0f}",
                     f"{nodes / 1e3:.0f} k", f"{nodes / max(cost, 1e-9) / 1e3:.1f} k",
                     f"{rec['wall']:.1f}", f"{replay(record, _workers_of(n), tail=tail):.1f}"]
                    + [f"{t:.1f}" for t in predicted] + [f"{critical_path(record, cost=key):.1f}"])
    return rows


def _two_vs_one(out):
    """``(wall ratio, CPU work ratio, CPU-replay ratio)`` of 2 workers against 1, or None (not
    both run, or not both proven)."""
    from milpgrasp.solvers.cluster.replay import replay

    by = {r["column"]: r for r in out["rows"]}
    one, two = by.get("cluster, 1 worker(s)"), by.get("cluster, 2 worker(s)")
    recs = {int(n): rec for n, rec in out["records"].items() if str(n).isdigit()}
    if not (one and two and 1 in recs and 2 in recs):
        return None
    if one["status"] != "optimal" or two["status"] != "optimal":  # times at the limit compare nothing
        return None
    wall = one["wall"] / two["wall"]
    work = two["cpu"] / one["cpu"] if one.get("cpu") else float("nan")
    r1, r2 = recs[1]["record"], recs[2]["record"]
    if _has_cpu(r1) and _has_cpu(r2):
        rep = replay(r1, 1, cost="cpu") / replay(r2, 2, cost="cpu")
    else:
        rep = float("nan")
    return wall, work, rep


def _ceiling_ratio(ceiling):
    """Two one-core searches at once over one alone: ``2 * alone wall / mean wall at once``."""
    if not ceiling:
        return None
    alone = [c[1] for c in ceiling if c[0] == "alone"]
    both = [c[1] for c in ceiling if c[0] != "alone"]
    if not alone or not both:
        return None
    return 2 * alone[0] / statistics.mean(both)


def _fmt_load(load):
    if isinstance(load, (list, tuple)):
        return f"{load[0]:.1f}-{load[1]:.1f}"
    return "?" if load is None else f"{load:.1f}"


def main(argv=()):
    parser = argparse.ArgumentParser(prog="python -m benchmarks cluster")
    parser.add_argument("--models", default="gun")
    parser.add_argument("--ks", default="11")
    parser.add_argument("--instances", default="",
                        help="model:k,... to run instead of every model at every k (say gun:11,brain:12)")
    parser.add_argument("--method", default="dsearch", choices=("dsearch", "bnb"))
    parser.add_argument("--time-limit", type=float, default=120.0)
    parser.add_argument("--slice", type=float, default=4.0, help="a task's CPU seconds before its subtree is split")
    parser.add_argument("--subtrees", type=int, default=None)
    parser.add_argument("--workers", default="1,2", help="LocalCluster sizes to run (comma-separated)")
    parser.add_argument("--no-single", action="store_true", help="skip the single-machine columns")
    parser.add_argument("--no-ceiling", dest="ceiling", action="store_false",
                        help="skip the ceiling (one-core searches in workers, alone and two at once)")
    parser.add_argument("--include", default="", help="model:k,... results files to add to the tables, not run")
    parser.add_argument("--replay-only", action="store_true", help="replay the results files, run nothing")
    parser.add_argument("--no-write", action="store_true", help="do not write docs/benchmarks.md")
    parser.add_argument("--record-log", default="",
                        help="write each cluster task's record as it arrives to PATH.w<workers>.jsonl")
    parser.add_argument("--tables", default="worker",
                        help="dsearch tasks on each worker's tables ('worker', the default), on a sub-problem's "
                             "tables built per task ('task'), or both in one run ('worker,task')")
    parser.add_argument("--replay-log", default="",
                        help="model:k:workers:PATH,... record logs (--record-log) to replay as they stand")
    parser.add_argument("--rest-pieces", type=int, default=None,
                        help="pieces a handed-back top-level rest is split into (driver.REST_PIECES; 1: whole)")
    parser.add_argument("--verbose", action="store_true", help="the cluster solve's progress line every second")
    args = parser.parse_args(list(argv))
    args.workers = [int(x) for x in args.workers.split(",") if x]
    args.tables = [x for x in args.tables.split(",") if x]
    if not args.tables or set(args.tables) - {"worker", "task"}:
        parser.error("--tables takes worker, task or both (comma-separated)")
    outs = []
    if args.instances:
        instances = model_ks(args.instances)
    else:
        instances = [(m, int(k)) for m in args.models.split(",") for k in args.ks.split(",")]
    for model, k in instances:
        path = RESULTS / f"cluster_{model}_k{k}.json"
        if args.replay_only:
            if path.exists():
                outs.append(json.loads(path.read_text()))
            continue
        outs.append(record_instance(model, k, args))
    for item in filter(None, args.replay_log.split(",")):
        outs.append(_from_log(item))
    for item in filter(None, args.include.split(",")):
        model, k = item.split(":")
        path = RESULTS / f"cluster_{model}_k{int(k)}.json"
        if path.exists():
            outs.append(json.loads(path.read_text()))
        else:
            print(f"--include {item}: no {path.name}", file=sys.stderr)
    measured, replayed, ratios = [], [], []
    for out in outs:
        by = {r["column"]: r for r in out["rows"]}
        base = next((r for label, r in by.items() if "1 core" in label), None)
        for r in out["rows"]:
            ratio = base["wall"] / r["wall"] if base and r["wall"] else float("nan")
            cpu = r.get("cpu")
            cpu_ratio = cpu / base["cpu"] if base and cpu and base.get("cpu") else None
            measured.append([f"{out['model']} {out['k']}", r["column"], r["status"], f"{r['wall']:.1f}",
                             "-" if cpu is None else f"{cpu:.1f}", "-" if cpu_ratio is None else f"{cpu_ratio:.2f}",
                             f"{r['nodes'] / 1e3:.0f} k",
                             "-" if not cpu else f"{r['nodes'] / cpu / 1e3:.1f} k", f"{r['gap']:.2g}",
                             "-" if base is None else f"{ratio:.2f}", _fmt_load(r.get("load"))])
        two = _two_vs_one(out)
        if two is not None:
            wall, work, rep = two
            ceil = _ceiling_ratio(out.get("ceiling"))
            ratios.append([f"{out['model']} {out['k']}", f"{wall:.2f}", f"{work:.2f}", f"{rep:.2f}",
                           "-" if ceil is None else f"{ceil:.2f}"])
            print(f"{out['model']} {out['k']}: 2 workers vs 1: {wall:.2f}x faster (wall), {work:.2f}x the CPU work, "
                  f"CPU-cost replay {rep:.2f}x faster; this machine's ceiling now: "
                  + ("-" if ceil is None else f"{ceil:.2f}x"), flush=True)
        replayed += replay_rows(out)
    for row in measured + ratios + replayed:
        print(" | ".join(row))
    if args.no_write or not outs:
        return
    run = [o for o in outs if any(r.get("load") is not None for r in o["rows"])]
    loads = [r["load"] for o in run for r in o["rows"] if isinstance(r.get("load"), (list, tuple))]
    load_text = (f"load average {min(x[0] for x in loads):.1f}-{max(x[1] for x in loads):.1f} during the runs"
                 if loads else f"load average {statistics.median(o['load'] for o in outs):.1f} at the end")
    limits = ", ".join(f"{o['time_limit']:g} s ({o['model']} {o['k']}, {o['finished']})" for o in outs)
    body = (
        f"One exact solve (`{outs[0]['method']}`) spread over a Dask `LocalCluster` of 1-thread worker "
        f"processes on this machine ({machine()}; {load_text}), beside the single-machine search in the same "
        f"run. Suite instances (100 random faces, seed 0, frictionless Q∞, grid objective, 2,916 directions), "
        f"time limits {limits}; slices of {outs[0]['slice']:g} CPU seconds, the root split into "
        f"{outs[0]['subtrees'] or 'four per thread'} pieces. CPU s: the single-machine search's process and "
        "children, or the cluster solve's tasks summed; 'CPU / 1 core': over the one-core search's (the cost of "
        "splitting the search, on the cluster rows). 'vs 1 core': the one-core search's wall time over the "
        "row's. Load: the 1-minute load average at the start and end of the row (other jobs were running: "
        "wall times measure the load as much as the solve).\n\n"
        + table(["instance", "column", "status", "wall s", "CPU s", "CPU / 1 core", "nodes", "nodes / CPU s", "gap",
                 "vs 1 core", "load"], measured)
        + ("\n\n2 workers against 1 (the target: at least 1.7x faster): the wall ratio in this run, the CPU work "
           "of the 2-worker solve over the 1-worker one's (1.0: no work added by the split), and the ratio of "
           "their CPU-cost replays (1 worker's tree on P = 1 over 2 workers' on P = 2: the wall ratio on cores "
           "of their own; instances where both proved), beside this machine's ceiling in the same run: the "
           "one-core search run on one worker alone, then on both at once (twice the time alone over the mean "
           "time at once: the speedup two independent searches get from the two worker processes here, with "
           "the other jobs running).\n\n"
           + table(["instance", "wall 1 / wall 2", "CPU work 2 / 1", "replay 1 / replay 2", "ceiling 2 at once"],
                   ratios)
           if ratios else "")
        + "\n\nThe recorded task trees (`benchmarks/results/cluster_<model>_k<k>.json`) replayed on a virtual "
        "clock (list scheduling, best bound first; the same tasks with their CPU costs, so the same tree: on more "
        "workers the incumbent could come sooner or later and prune other subtrees): predicted seconds on P "
        "workers and the critical path (the longest chain of tasks, which no number of workers beats). 'replay "
        "as recorded' replays the recorded wall costs on the recorded number of workers, beside the measured wall "
        "time: the replay's own check. A "
        "partial tree (a solve stopped by its limit) lacks the subtrees left open: its predictions are lower "
        "bounds.\n\n"
        + table(["instance", "recorded on", "tasks", "cost", "task s", "nodes", "nodes / task s", "measured s",
                 "replay as recorded"] + [f"P={p}" for p in SCALES] + ["critical path s"], replayed)
    )
    command = " ".join(["python -m benchmarks cluster", *(a for a in argv if a != "--replay-only")])
    write_section("exact at scale", "**Exact at scale.** " + body, command=command)


if __name__ == "__main__":
    main(sys.argv[1:])
