"""Benchmark "dsearch_kicks": the incumbents the direction search's kicks find, and what they buy.

The direction search proves levels just above its incumbent; its kicks
(:mod:`milpgrasp.solvers.dsearch.kicks`: 2-swap polishes of the incumbent and of SATURATE's
starts, then random 3-kicks) look for better sets beside it. Two parts, CPU seconds of this
process (``time.process_time``, which the load of a shared machine changes less than wall
time), one process:

1. **Starts**: on each suite instance, SATURATE + swap polish (the search's seed) and the
   kicks alone from it (:class:`~milpgrasp.solvers.dsearch.kicks.Kicker`, until they stop or
   `--kick-cpu` CPU seconds): the value reached and the CPU seconds to it.
2. **Whole solves** (`--solves`): ``dsearch`` with ``workers=1``, ``kicks=False`` (the
   baseline) and the default, to proof or the limit.

Usage::

    python -m benchmarks dsearch_kicks [--models=a,b] [--ks=7,11] [--kick-cpu=S]
                                       [--solves=vase:11,brain:11] [--time-limit=S] [--no-write]
"""

import argparse
import sys
import time

from ._report import cpu_body, table, write_section
from ._suite import model_ks, suite_problem, timed_solve

MODELS = ("airplane", "shark", "brain", "gun", "vase")


def bench_starts(pairs, kick_cpu):
    """Rows ``[instance, seed value, seed CPU, kicks' value, CPU to it, kicks, better sets]``."""
    from milpgrasp.report import table_results
    from milpgrasp.solvers.dsearch import kicks
    from milpgrasp.solvers.dsearch.kicks import Kicker
    from milpgrasp.solvers.saturate import stoppable_saturate_polish

    rows = []
    for name, k in pairs:
        problem = suite_problem(name, k)
        while not kicks.polish_ready():  # the kernels' load (a thread) is not the kicks' time
            time.sleep(0.01)
        kicker = Kicker(problem)
        start = time.process_time()
        with table_results():
            seed = stoppable_saturate_polish(problem).selected
        seed_cpu = time.process_time() - start
        value, at = problem.margin(seed), 0.0
        best = seed
        start = time.process_time()
        while not kicker.done and time.process_time() - start < kick_cpu:
            got = kicker.kick(best, value)
            if got is not None:
                best, value, at = got, problem.margin(got), time.process_time() - start
        rows.append([f"{name} k={k}", f"{problem.margin(seed):.5f}", f"{seed_cpu:.2f}", f"{value:.5f}", f"{at:.2f}",
                     kicker.kicks, kicker.found])
        print(" | ".join(map(str, rows[-1])), flush=True)
    return rows


def bench_solves(pairs, time_limit):
    rows = []
    for name, k in pairs:
        problem = suite_problem(name, k)
        base = None
        for label, kicks in (("kicks=False (baseline)", False), ("kicks (default)", None)):
            start = time.process_time()
            res, _ = timed_solve(problem, "dsearch", workers=1, time_limit=time_limit, rel_gap=1e-4, kicks=kicks)
            cpu = time.process_time() - start
            cell = f"proven, {cpu:.1f} CPU s" if res.optimal else f"gap {res.gap:.2g} after {cpu:.0f} CPU s"
            if base is None:
                base = (res.nodes, cpu) if res.optimal else None
            done = base is not None and res.optimal
            rows.append([f"{name} k={k}", label, cell, res.nodes, f"{res.grid_margin:.5f}",
                         f"{res.nodes / base[0]:.2f}" if done else "-", f"{cpu / base[1]:.2f}" if done else "-"])
            print(" | ".join(map(str, rows[-1])), flush=True)
    return rows


def main(argv=()):
    parser = argparse.ArgumentParser(prog="python -m benchmarks dsearch_kicks")
    parser.add_argument("--models", default=",".join(MODELS))
    parser.add_argument("--ks", default="7,11")
    parser.add_argument("--kick-cpu", type=float, default=3.0, help="CPU seconds of kicks per instance at most")
    parser.add_argument("--solves", default="", help="model:k pairs for the whole solves (none by default)")
    parser.add_argument("--time-limit", type=float, default=60.0, help="seconds per whole solve (wall)")
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args(list(argv))
    try:
        ks = [int(k) for k in args.ks.split(",") if k]
        solves = model_ks(args.solves)
    except ValueError:
        parser.error(f"--ks / --solves: expected integers and model:k pairs, got {args.ks!r}, {args.solves!r}")
    pairs = [(m, k) for m in args.models.split(",") if m for k in ks]
    parts = ["**Starts** (SATURATE + swap polish, the search's seed; then the kicks alone from it, at most "
             f"{args.kick_cpu:g} CPU s or until they stop):",
             table(["instance", "seed", "seed CPU s", "after the kicks", "CPU s to it", "kicks", "better sets"],
                   bench_starts(pairs, args.kick_cpu))]
    if solves:
        rows = bench_solves(solves, args.time_limit)
        parts += [f"**Whole solves** (`dsearch`, `workers=1`, grid, time limit {args.time_limit:g} s, rel gap 1e-4; "
                  "'-': the baseline did not prove):",
                  table(["instance", "kicks", "result", "nodes", "value", "nodes / baseline", "CPU / baseline"], rows)]
    body = cpu_body(parts)
    print(body)
    if not args.no_write:
        write_section("dsearch_kicks", body, command=" ".join(["python -m benchmarks dsearch_kicks", *argv]))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
