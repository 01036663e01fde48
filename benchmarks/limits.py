"""How well the exact methods keep their time limits and answer Ctrl-C.

``python -m benchmarks limits`` solves the same instances with every exact method twice:
once with ``time_limit`` (default 3 s), reporting the wall time over the limit; once with a
SIGINT sent to this process after ``--interrupt-after`` seconds (a ``threading.Timer``
calling ``os.kill``, as a user's Ctrl-C), reporting how long the solve took to return after
the signal. Each result's bound is checked against the best margin any run found (a bound
below it would be a wrong certificate). It measures; the guarantees are tested in
tests/test_faults.py and tests/test_bnb_faults.py.
"""

import argparse
import os
import signal
import statistics
import sys
import threading

from ._report import table, write_section
from ._suite import timed_solve

METHODS = ("bnb", "dsearch", "milp", "cover", "cvxpy", "pyomo")
#: (label, model, metric, candidates, k)
INSTANCES = (("brain Q1 k=7, 100", "brain", "q1", 100, 7), ("brain Q1 k=7, 400", "brain", "q1", 400, 7),
             ("brain Q-inf k=7, 100", "brain", "qinf", 100, 7),
             # a big table: bnb's switch to the direction search, its table build, LP checks
             # and polish ran 2 s over a 2 s limit here (2026-12-23)
             ("random Q-inf k=7, 2000", "random-table", "qinf", 2000, 7))


def _interrupted(problem, method, after, limit):
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)  # a background job ignores it
    timer = threading.Timer(after, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    try:
        res, elapsed = timed_solve(problem, method, time_limit=limit)
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, previous)
    return res, elapsed


def main(argv=()):
    import milpgrasp as mg

    parser = argparse.ArgumentParser(prog="python -m benchmarks limits")
    parser.add_argument("--time-limit", type=float, default=3.0)
    parser.add_argument("--interrupt-after", type=float, default=1.0)
    parser.add_argument("--methods", default=",".join(METHODS))
    parser.add_argument("--no-write", action="store_true", help="do not write docs/benchmarks.md")
    args = parser.parse_args(list(argv))
    methods = [m for m in args.methods.split(",") if m]
    mg.solve(mg.problem_from_model("brain", k=7, n_candidates=20, resolution=2), "dsearch")  # compile once
    rows, overruns, latencies, wrong = [], [], [], 0
    for label, model, metric, n, k in INSTANCES:
        problem = mg.problem_from_model(model, k=k, n_candidates=n, metric=metric)
        runs = {}
        for method in methods:
            if metric not in mg.solvers.method_info(method).metrics:
                continue
            limited = timed_solve(problem, method, time_limit=args.time_limit)
            stopped = _interrupted(problem, method, args.interrupt_after, 10 * args.time_limit)
            runs[method] = (limited, stopped)
        best = max(r.grid_margin for pair in runs.values() for r, _ in pair)
        for method, ((res_l, t_l), (res_i, t_i)) in runs.items():
            bad = [r for r, _ in ((res_l, t_l), (res_i, t_i)) if r.bound is not None and r.bound < best - 1e-7]
            wrong += len(bad)
            overruns.append(t_l - args.time_limit)
            latencies.append(t_i - args.interrupt_after)
            rows.append([label, method, f"{t_l:.2f}", res_l.status.value, f"{t_i - args.interrupt_after:.2f}",
                         res_i.status.value, "ok" if not bad else "WRONG"])
            print(" | ".join(rows[-1]), flush=True)
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    text = (
        f"Every exact method on {len(INSTANCES)} instances (grid table, resolution 3; the random table has "
        f"2,000 candidates and 2,916 rows): wall time with "
        f"`time_limit={args.time_limit:g}` (including building the model, excluding building the table), and the "
        f"seconds from a SIGINT sent {args.interrupt_after:g} s into the solve until it returned. Over the limit: "
        f"median {statistics.median(overruns):+.2f} s, max {max(overruns):+.2f} s; after Ctrl-C: median "
        f"{statistics.median(latencies):.2f} s, max {max(latencies):.2f} s. Bounds below the best margin found: "
        f"{wrong}. Load average at the end: {load}."
    )
    body = text + "\n\n" + table(["instance", "method", "limited: wall s", "status", "Ctrl-C: s to return",
                                  "status", "bounds"], rows)
    print(body)
    if not args.no_write:
        write_section("limits", body, argv=argv)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
