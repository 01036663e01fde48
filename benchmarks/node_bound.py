"""The direction search's node bounds, and its kernels' reload after an early Ctrl-C.

``python -m benchmarks node_bound`` measures two fixes of 2026-12-23 in one process:

1. :func:`milpgrasp.solvers.dsearch.node_upper_bound`, compiled (each row's sorted order)
   against its former NumPy form (a partition of every row over the free candidates, kept
   here as the baseline), on the suite's table (100 candidates) and on a 2,000-candidate one,
   at the root, at a node deep in the tree and at one with most candidates excluded. A
   stopped search needs one bound per level of its stack and, with two processes, one per
   task (the root has a task per candidate).
2. The wait for the compiled kernels in a fresh interpreter, plain and after a Ctrl-C that
   interrupted the first solve while they loaded (that wait spun and took 12-17 s).

Every compiled bound is checked against the baseline's (relative 1e-12).
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

import numpy as np

from ._report import table, write_section

#: (label, model, candidates)
TABLES = (("brain, 100 candidates", "brain", 100), ("random table, 2,000 candidates", "random-table", 2000))


def numpy_bound(tables, status):
    """The NumPy form the compiled bound replaced (the baseline)."""
    sel = np.flatnonzero(status == 1)
    free = np.flatnonzero(status == 0)
    r = tables.k - sel.size
    value = tables.rows[:, sel].sum(axis=1)
    if r > 0:
        block = tables.rows[:, free]
        if r < free.size:
            block = np.partition(block, free.size - r, axis=1)[:, free.size - r:]
        value = value + block.sum(axis=1)
    return float((value - tables.offset).min())


def _median_seconds(func, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        func()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _statuses(n, k, rng):
    deep = np.zeros(n, dtype=np.int8)
    deep[rng.choice(n, k - 1, replace=False)] = 1
    pruned = np.zeros(n, dtype=np.int8)
    picked = rng.choice(n, 3 + n // 2, replace=False)
    pruned[picked[:3]] = 1
    pruned[picked[3:]] = 2
    return (("root", np.zeros(n, dtype=np.int8)), (f"{k - 1} selected", deep),
            (f"3 selected, {n // 2} excluded", pruned))


_RELOAD_SCRIPT = r"""
import json, os, signal, sys, threading, time
import numpy as np
from milpgrasp.problem import SelectionProblem
from milpgrasp.solvers import solve
from milpgrasp.solvers.dsearch import loader

interrupt = sys.argv[1] == "interrupt"
rng = np.random.default_rng(0)
problem = SelectionProblem.from_table(np.maximum(rng.normal(size=(60, 12)), 0.0), 4)
t0 = time.perf_counter()
if interrupt:
    signal.signal(signal.SIGINT, signal.default_int_handler)
    threading.Timer(0.2, os.kill, args=(os.getpid(), signal.SIGINT)).start()
    solve(problem, "dsearch", directions="grid", time_limit=60.0)  # interrupted while the kernels load
t1 = time.perf_counter()
loader.wait()
print(json.dumps({"wait": time.perf_counter() - t1, "total": time.perf_counter() - t0}))
"""


def _reload(mode):
    env = dict(os.environ)
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env["PYTHONPATH"] = os.pathsep.join([root, env.get("PYTHONPATH", "")])
    out = subprocess.run([sys.executable, "-c", _RELOAD_SCRIPT, mode], env=env, capture_output=True, text=True,
                         timeout=300, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=()):
    import milpgrasp as mg
    from milpgrasp.solvers.dsearch import Tables, loader, node_upper_bound

    parser = argparse.ArgumentParser(prog="python -m benchmarks node_bound")
    parser.add_argument("--repeats", type=int, default=7, help="runs per timing (median)")
    parser.add_argument("--reload-runs", type=int, default=3, help="fresh interpreters per reload timing (0: none)")
    parser.add_argument("--no-write", action="store_true", help="do not write docs/benchmarks.md")
    args = parser.parse_args(list(argv))
    loader.wait()
    rng = np.random.default_rng(0)
    rows = []
    for label, model, n in TABLES:
        problem = mg.problem_from_model(model, k=7, n_candidates=n, metric="qinf")
        tables = Tables(problem.support, problem.offset, problem.k, problem.metric, pairs=False)
        for where, status in _statuses(n, problem.k, rng):
            fast, slow = node_upper_bound(tables, status), numpy_bound(tables, status)
            if not np.isclose(fast, slow, rtol=1e-12, atol=1e-12):
                raise AssertionError(f"{label}, {where}: compiled {fast!r}, NumPy {slow!r}")
            t_fast = _median_seconds(lambda: node_upper_bound(tables, status), 20 * args.repeats)
            t_slow = _median_seconds(lambda: numpy_bound(tables, status), args.repeats)
            rows.append([label, where, f"{t_slow * 1e3:.2f}", f"{t_fast * 1e3:.3f}", f"{t_fast / t_slow:.4f}"])
            print(" | ".join(rows[-1]), flush=True)
    reload_rows = []
    for mode, what in (("plain", "fresh interpreter, no Ctrl-C"), ("interrupt", "after a Ctrl-C 0.2 s into the "
                                                                               "first solve")):
        runs = [_reload(mode) for _ in range(args.reload_runs)]
        if not runs:
            break
        wait = statistics.median(r["wait"] for r in runs)
        reload_rows.append([what, f"{wait:.2f}", f"{statistics.median(r['total'] for r in runs):.2f}"])
        print(" | ".join(reload_rows[-1]), flush=True)
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    body = (
        "The direction search's node bound (frictionless Q∞, k = 7, 2,916 directions), compiled against the NumPy "
        f"partition it replaced (the baseline, same process): median ms per call over {args.repeats} runs "
        f"(the compiled one over {20 * args.repeats}); every pair of bounds agrees to 1e-12. Load average at the "
        f"end: {load}.\n\n" + table(["table", "node", "NumPy ms", "compiled ms", "ratio"], rows)
    )
    if reload_rows:
        body += (
            f"\n\nSeconds until the compiled kernels are ready in a fresh interpreter (median of {args.reload_runs}), "
            "plain and after a Ctrl-C interrupted the first solve while they loaded (before the fix that wait spun: "
            "12-17 s):\n\n" + table(["run", "wait s", "total s"], reload_rows)
        )
    print(body)
    if not args.no_write:
        write_section("node_bound", body, argv=argv)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
