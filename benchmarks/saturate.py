"""Benchmark "saturate": SATURATE's speed, its scaling, and its quality against the best known.

Instance (the issue's): 100 random faces of a bundled model, frictionless Q∞, the
2,916 directions of resolution n = 3 in 6-D, k = 20, built with
``problem_from_model(name, k=20, n_candidates=100, resolution=3, seed=seed)`` (that is
``load_object(name)``, ``sample_contacts(obj, 100, rng=seed)`` and
``SelectionProblem.from_contacts(contacts, 20, metric="qinf", resolution=3)``).

1. Speed: median time of ``solve(problem, "saturate")`` on each bundled model against a
   plain NumPy transcription of Algorithm 2 run in the same process (each greedy step
   re-evaluates every candidate's truncated objective ``sum_j min(f_j(S + i), c)`` from
   the table, in full).
2. Scaling: time against N (candidates), k and the number of directions, with the
   fitted log-log slope of each.
3. Quality for k = 7, 11, ..., 39: every heuristic's margin as a fraction of the best
   known value (the maximum over the heuristics and the branch-and-bound incumbent at a
   time limit; the table says which) averaged over the models.

Usage::

    python -m benchmarks saturate [--quick] [--no-write] [--exact-time S] [--no-exact]
"""

import argparse
import os
import statistics
import sys
import time

import numpy as np

from ._report import median_time, table, write_section

KS = tuple(range(7, 40, 4))


# -- instances ----------------------------------------------------------------------------
def instance(model, n_candidates=100, k=20, *, seed=0, resolution=3, directions=None):
    """The issue's instance on bundled model `model`."""
    import milpgrasp

    return milpgrasp.problem_from_model(
        model, k=k, n_candidates=n_candidates, metric="qinf", resolution=resolution, directions=directions, seed=seed
    )


# -- the baseline: a plain transcription of Algorithm 2 --------------------------------------
def saturate_plain(problem, n_iter=10):
    """Algorithm 2 as printed (with errata 6: the best set over all levels is kept).

    ``lb`` is the margin of the first k candidates, ``ub`` the margin of all of them
    (the paper's choices, valid for a non-negative table), and each greedy step
    evaluates ``sum_j min(f_j(S + i), c)`` for every candidate from the table.
    """
    H, off, k = problem.support, problem.offset, problem.k
    n = H.shape[1]
    agg = (lambda s: H[:, s].sum(axis=1)) if problem.metric == "qinf" else (lambda s: H[:, s].max(axis=1))

    def f(s):
        return agg(s) - off

    best = list(range(k))
    best_m = f(best).min()
    lb, ub = best_m, f(list(range(n))).min()
    for _ in range(n_iter):
        c = 0.5 * (lb + ub)
        chosen = []
        for _ in range(k):
            values = [
                np.minimum(f(chosen + [i]), c).sum() if i not in chosen else -np.inf for i in range(n)
            ]
            chosen.append(int(np.argmax(values)))
        m = f(chosen).min()
        if m > best_m:
            best, best_m = chosen, m
        if m >= c:
            lb = c
        else:
            ub = c
    return sorted(best), float(best_m)


def _times(func, repeat, clock=time.perf_counter):
    out = []
    for _ in range(repeat):
        t0 = clock()
        func()
        out.append(clock() - t0)
    return out


# -- sections --------------------------------------------------------------------------------
def _slope(xs, ts):
    return float(np.polyfit(np.log(xs), np.log(ts), 1)[0])


def speed(models, repeat, baseline_repeat):
    from ._suite import grid_solve as solve  # the grid table, as this section always measured

    rows = []
    ratios = []
    for name in models:
        p = instance(name)
        t_sat = median_time(lambda: solve(p, "saturate"), repeat=repeat)
        t_min = min(_times(lambda: solve(p, "saturate"), repeat))
        t_cpu = statistics.median(_times(lambda: solve(p, "saturate"), repeat, clock=time.process_time))
        t_full = median_time(lambda: solve(p, "saturate", lazy=False), repeat=repeat)
        t_pol = median_time(lambda: solve(p, "saturate+polish"), repeat=max(3, repeat // 3))
        m_sat = solve(p, "saturate").grid_margin
        if baseline_repeat:
            t_plain = median_time(lambda: saturate_plain(p), repeat=baseline_repeat, warmup=0)
            _, m_plain = saturate_plain(p)
            ratio = t_plain / t_sat
            ratios.append(ratio)
            plain = (f"{t_plain * 1e3:.0f}", f"{ratio:.0f}x", f"{m_plain:.4f}")
        else:
            plain = ("-", "-", "-")
        rows.append(
            (name, f"{t_sat * 1e3:.1f}", f"{t_min * 1e3:.1f}", f"{t_cpu * 1e3:.1f}", f"{t_full * 1e3:.1f}", f"{t_pol * 1e3:.1f}", *plain, f"{m_sat:.4f}")
        )
        print(f"  speed {name}: saturate {t_sat * 1e3:.1f} ms, plain {plain[0]} ms, ratio {plain[1]}", flush=True)
    body = table(
        ["model", "saturate (ms)", "saturate, fastest run (ms)", "saturate, median CPU time (ms)", "lazy=False (ms)", "saturate+polish (ms)", "plain Alg. 2 (ms)", "speed-up",
         "plain margin", "saturate margin"],
        rows,
    )
    return body, ratios


def _levels(p):
    """Number of greedy runs (bisection levels) SATURATE makes on `p`."""
    from milpgrasp.solvers.saturate import _saturate_core

    empty = np.zeros(0, dtype=np.intp)
    trace = []
    _saturate_core(p, empty, empty, 10, None, True, trace=trace)
    return len(trace) - 1


def scaling(model, repeat):
    import milpgrasp
    from ._suite import grid_solve as solve  # the grid table, as this section always measured

    p100 = instance(model, 100, 20)
    series = [
        ("N (k = 20, 2,916 directions)", [25, 50, 100, 200, 400], lambda n: instance(model, n, 20)),
        ("k (N = 100, 2,916 directions)", [5, 10, 20, 40, 80], lambda k: p100.with_k(k)),
        (
            "n_directions (N = 100, k = 20, random directions)",
            [500, 1000, 2000, 4000, 8000],
            lambda d: instance(model, 100, 20, directions=milpgrasp.random_directions(d, 6, rng=0)),
        ),
    ]
    rows = []
    for label, xs, make in series:
        ts, per = [], []
        for x in xs:
            p = make(x)
            t = median_time(lambda: solve(p, "saturate"), repeat=repeat)
            ts.append(t)
            per.append(t / max(_levels(p), 1))
        rows.append(
            (
                label,
                ", ".join(str(x) for x in xs),
                ", ".join(f"{t * 1e3:.1f}" for t in ts),
                f"{_slope(xs, ts):.2f}",
                ", ".join(f"{t * 1e3:.2f}" for t in per),
                f"{_slope(xs, per):.2f}",
            )
        )
        print(f"  scaling {label}: slope {_slope(xs, ts):.2f} (per level {_slope(xs, per):.2f})", flush=True)
    return table(
        ["grows with", "values", "time (ms)", "slope", "time per level (ms)", "slope per level"], rows
    )


def quality(models, ks, exact_time, seed=0):
    from ._suite import grid_solve as solve  # the grid table, as this section always measured

    runs = {
        "saturate": lambda p: solve(p, "saturate"),
        "saturate, polish=True": lambda p: solve(p, "saturate", polish=True),
        "saturate+polish (3 starts)": lambda p: solve(p, "saturate+polish"),
        "greedy": lambda p: solve(p, "greedy"),
        "random (100)": lambda p: solve(p, "random", rng=seed),
        "uniform": lambda p: solve(p, "uniform"),
    }
    heur = list(runs)
    exact = None
    if exact_time:
        try:
            from milpgrasp.solvers import bnb  # noqa: F401

            exact = "bnb"
        except ImportError:
            exact = None
    cols = heur + ([exact] if exact else [])
    frac = {m: {k: [] for k in ks} for m in cols}
    proven = {k: 0 for k in ks}
    times = {m: [] for m in cols}
    for name in models:
        base = instance(name, 100, ks[0], seed=seed)
        for k in ks:
            p = base.with_k(k)
            margins = {}
            for m in heur:
                r = runs[m](p)
                margins[m] = r.grid_margin
                times[m].append(r.wall_time)
            if exact:
                r = solve(p, exact, time_limit=exact_time)
                margins[exact] = r.grid_margin
                times[exact].append(r.wall_time)
                proven[k] += r.optimal
            best = max(margins.values())
            for m in cols:
                frac[m][k].append(margins[m] / best if best > 0 else float("nan"))
            print(f"  quality {name} k={k}: " + ", ".join(f"{m} {margins[m]:.3f}" for m in cols), flush=True)
    rows = []
    for k in ks:
        row = [str(k)] + [f"{100 * statistics.mean(frac[m][k]):.1f}%" for m in cols]
        if exact:
            row.append(f"{proven[k]}/{len(models)}")
        rows.append(row)
    rows.append(["mean time (ms)"] + [f"{1e3 * statistics.mean(times[m]):.1f}" for m in cols] + ([""] if exact else []))
    headers = ["k"] + cols + (["bnb proven optimal"] if exact else [])
    label = (
        f"best known = max over the heuristics and the branch-and-bound incumbent at {exact_time:g} s"
        if exact
        else "best known = best heuristic"
    )
    return table(headers, rows), label


def main(argv=()):
    parser = argparse.ArgumentParser(prog="python -m benchmarks saturate")
    parser.add_argument("--quick", action="store_true", help="fewer models, repeats and k values")
    parser.add_argument("--no-write", action="store_true", help="print only, leave docs/benchmarks.md alone")
    parser.add_argument("--exact-time", type=float, default=5.0, help="bnb time limit per quality instance")
    parser.add_argument("--no-exact", action="store_true", help="best known = best heuristic")
    parser.add_argument("--no-quality", action="store_true", help="skip the quality table (implies --no-write)")
    args = parser.parse_args(list(argv))
    import milpgrasp

    models = list(milpgrasp.bundled_models())
    source = "bundled models"
    repeat = 5 if args.quick else 21
    speed_models = models[:1] if args.quick else models
    speed_body, ratios = speed(speed_models, repeat, baseline_repeat=1 if args.quick else 3)
    scale_body = scaling(models[0], 3 if args.quick else 7)
    ks = KS[::4] if args.quick else KS
    q_models = models[:2] if args.quick else models
    if args.no_quality:
        args.no_write = True
        q_body, q_label = "(skipped)", "not run"
    else:
        q_body, q_label = quality(q_models, ks, None if args.no_exact else args.exact_time)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    body = "\n\n".join(
        [
            f"Load average at the end of the run: {load:.1f} on {os.cpu_count()} cores (other jobs share "
            "the machine: read the ratios and the fastest runs rather than absolute medians).",
            f"Instances: {source}; 100 random faces (seed 0), frictionless Q∞, resolution 3 "
            "(2,916 directions in 6-D), k = 20 unless stated.",
            "**Speed** (median wall time; the plain transcription of Algorithm 2 re-evaluates every "
            "candidate's truncated objective from the table at each greedy step):",
            speed_body,
            "**Scaling** of SATURATE (median times; slope of log time against log size; the bisection "
            "stops early once its best set reaches the upper value, so the time per greedy run, "
            "*per level*, is the cleaner measure of the O(N k D) cost):",
            scale_body,
            f"**Quality**: margin as a percentage of the best known value, mean over {len(q_models)} "
            f"model(s); {q_label}.",
            q_body,
        ]
    )
    print(body)
    if not args.no_write:
        write_section("saturate", body, argv=argv)
    if ratios:
        print(f"speed-up over the plain transcription: min {min(ratios):.0f}x", file=sys.stderr)


if __name__ == "__main__":
    main(sys.argv[1:])
