"""Benchmark "friction_oracle": the true-quality oracle with friction, time per set and bracket width.

For each bundled model, friction model (Coulomb mu 0.3 and 0.5, pyramid 4 and 8 edges, soft
finger mu 0.5) and k, the set SATURATE picks on the grid table (100 candidates, seed 0) and one
random set (fixed seed) are evaluated by :func:`milpgrasp.true_quality` with its defaults
(``rel_tol=1e-3``) and a 10 s effort limit. Reported: the oracle's wall time per set (median,
max), the bracket width ``(upper - lower) / upper`` and how many sets hit the effort limit.

The former cone method (inscribed polytopes refined round by round, kept as
``set_true_quality(..., method="inner")``) runs as the baseline on the cone sets of one model in
the same process (``--baseline MODEL``; ``--baseline none`` skips it), with its own default
width of that time (``rel_tol=0.01``). ``--baseline numpy`` instead runs every set again on the
oracle's NumPy path (no compiled cell loop, :data:`milpgrasp.oracle.fast_cells.ENABLED` off)
right after the compiled run: the before/after of the compiled loop in one process.

``--limits`` instead measures the effort limit (section "friction oracle limits"): the k = 6 and
8 (unless ``--k`` says otherwise) SATURATE sets of every model and friction model under ``time_limit`` 0.1 s and 0.5 s, the wall
time over the limit, whether the result says ``limited``, and the certified lower end over the
upper end (0 when the limit left ``[0, U]``).

Run::

    python -m benchmarks friction_oracle [--models gun,shark] [--k 3,4,6,8] [--metric qinf] [--no-write]
    python -m benchmarks friction_oracle --limits [--models ...] [--no-write]
"""

import argparse
import os
import sys
import time

import numpy as np

MODELS = ("airplane", "brain", "gun", "shark", "vase")
FRICTIONS = (
    ("coulomb 0.3", dict(friction="coulomb", mu=0.3)),
    ("coulomb 0.5", dict(friction="coulomb", mu=0.5)),
    ("pyramid 4", dict(friction="pyramid", mu=0.5, edges=4)),
    ("pyramid 8", dict(friction="pyramid", mu=0.5, edges=8)),
    ("soft 0.5", dict(friction="soft", mu=0.5)),
)
KS = (3, 4, 6, 8)
LIMIT = 10.0


def _sets(problem, k, seed):
    from milpgrasp import solve
    from milpgrasp.report import table_results

    with table_results():
        sat = solve(problem, "saturate").selected
    rng = np.random.default_rng(seed)
    return [("saturate", np.asarray(sat)), ("random", np.sort(rng.choice(problem.n_candidates, k, replace=False)))]


def _fresh(oracle, *args, **kwargs):
    """`oracle` on a fresh search: the oracle resumes the kept search of a set it was asked before (the
    SATURATE loop that picked the set certified it already), which would time a look-up."""
    from milpgrasp.oracle import fast_cells

    fast_cells.forget()
    return oracle(*args, **kwargs)


def measure(models, ks, metric, baseline_model):
    import warnings

    from milpgrasp import problem_from_model
    from milpgrasp.oracle import OracleLimitWarning, set_true_quality, true_quality

    rows = []
    base = []
    for model in models:
        for label, kw in FRICTIONS:
            for k in ks:
                problem = problem_from_model(model, k=k, metric=metric, **kw)
                for kind, sel in _sets(problem, k, seed=1000 * k + 7):
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore", OracleLimitWarning)
                        t = _fresh(true_quality, problem, sel, time_limit=LIMIT)
                    rec = dict(model=model, friction=label, k=k, kind=kind, time=t.wall_time, lower=t.lower,
                               upper=t.upper, width=t.width if t.upper > 0 else 0.0, limited=t.limited,
                               method=t.method, exact=t.exact)
                    rows.append(rec)
                    if baseline_model == "numpy":
                        from milpgrasp.oracle import fast_cells

                        fast_cells.ENABLED = False
                        try:
                            with warnings.catch_warnings():
                                warnings.simplefilter("ignore", OracleLimitWarning)
                                old = _fresh(true_quality, problem, sel, time_limit=LIMIT)
                        finally:
                            fast_cells.ENABLED = True
                        base.append(dict(friction=label, k=k, kind=kind, model=model, new=t.wall_time, old=old.wall_time,
                                         new_width=rec["width"], old_width=old.width if old.upper > 0 else 0.0,
                                         limited=old.limited, numpy=True,
                                         agree=max(t.lower, old.lower)
                                         <= min(t.upper, old.upper) + 1e-9 * max(1.0, abs(t.upper))))
                        print(f"    NumPy path (baseline): {old.wall_time:7.3f} s width {base[-1]['old_width']:.2e}"
                              f"{' LIMIT' if old.limited else ''}", flush=True)
                    print(f"{model:9s} {label:12s} k={k} {kind:8s} {t.wall_time:7.3f} s  {t.method:10s} "
                          f"[{t.lower:.6g}, {t.upper:.6g}] width {rec['width']:.2e}{' LIMIT' if t.limited else ''}",
                          flush=True)
                    if model == baseline_model and kw["friction"] != "pyramid" and t.method == "cells":
                        geo = problem.geometry
                        start = time.perf_counter()
                        with warnings.catch_warnings():
                            warnings.simplefilter("ignore", OracleLimitWarning)
                            old = _fresh(set_true_quality, geo.bases[sel], metric, center=geo.center,
                                         friction=geo.friction, method="inner", rel_tol=0.01, time_limit=30.0)
                        elapsed = time.perf_counter() - start
                        base.append(dict(friction=label, k=k, kind=kind, new=t.wall_time, old=elapsed,
                                         new_width=rec["width"], old_width=old.width, limited=old.limited,
                                         agree=max(t.lower, old.lower) <= min(t.upper, old.upper) + 1e-12))
                        print(f"    inner (baseline): {elapsed:7.3f} s width {old.width:.2e}", flush=True)
    return rows, base


LIMITS = (0.1, 0.5)


def measure_limits(models, ks, metric):
    import warnings

    from milpgrasp import problem_from_model
    from milpgrasp.oracle import OracleLimitWarning, true_quality

    rows = []
    for model in models:
        for label, kw in FRICTIONS:
            for k in ks:
                problem = problem_from_model(model, k=k, metric=metric, **kw)
                sel = _sets(problem, k, seed=1000 * k + 7)[0][1]
                for limit in LIMITS:
                    with warnings.catch_warnings(record=True) as caught:
                        warnings.simplefilter("always", OracleLimitWarning)
                        start = time.perf_counter()
                        t = _fresh(true_quality, problem, sel, time_limit=limit)
                        wall = time.perf_counter() - start
                    if t.method == "projection":
                        continue
                    warned = any(issubclass(w.category, OracleLimitWarning) for w in caught)
                    rows.append(dict(model=model, friction=label, k=k, limit=limit, wall=wall, limited=t.limited,
                                     warned=warned, said="effort limit" in t.message,
                                     ratio=max(t.lower, 0.0) / t.upper if t.upper > 0 else 0.0))
                    print(f"{model:9s} {label:12s} k={k} limit {limit:g}: {wall:6.3f} s "
                          f"{'limited' if t.limited else 'done   '} lower/upper {rows[-1]['ratio']:.3f}", flush=True)
    return rows


def report_limits(rows):
    from benchmarks._report import table

    out = []
    for limit in LIMITS:
        for label, _ in FRICTIONS:
            sub = [r for r in rows if r["limit"] == limit and r["friction"] == label]
            if not sub:
                continue
            over = np.array([r["wall"] / limit for r in sub])
            lim = [r for r in sub if r["limited"]]
            ratios = np.array([r["ratio"] for r in lim], dtype=float)
            known = ratios[np.isfinite(ratios)]
            out.append([f"{limit:g}", label, str(len(sub)), str(len(lim)), f"{np.median(over):.2f}", f"{over.max():.2f}",
                        str(sum(r["limited"] and r["warned"] and r["said"] for r in sub)),
                        *([f"{np.median(known):.3f}", f"{known.min():.3f}"] if known.size else ["-", "-"]),
                        str(int(np.sum(ratios <= 0.0)))])
    return table(["time limit s", "friction", "sets", "limited", "median wall / limit", "max wall / limit",
                  "limited with warning and message", "median lower / upper (limited)", "min lower / upper",
                  "lower end 0"], out)


def report(rows, base):
    from benchmarks._report import table

    out = []
    for label, _ in FRICTIONS:
        sub = [r for r in rows if r["friction"] == label]
        if not sub:
            continue
        times = np.array([r["time"] for r in sub])
        widths = np.array([r["width"] for r in sub])
        for k in sorted({r["k"] for r in sub}):
            kk = [r for r in sub if r["k"] == k]
            t = np.array([r["time"] for r in kk])
            w = np.array([r["width"] for r in kk])
            out.append([label, str(k), str(len(kk)), f"{np.median(t) * 1e3:.0f}", f"{t.max() * 1e3:.0f}",
                        f"{np.median(w):.1e}", f"{w.max():.1e}", str(sum(r["limited"] for r in kk)),
                        str(sum(r["method"] == "projection" for r in kk))])
        out.append([f"**{label}**", "all", str(len(sub)), f"**{np.median(times) * 1e3:.0f}**",
                    f"**{times.max() * 1e3:.0f}**", f"{np.median(widths):.1e}", f"{widths.max():.1e}",
                    str(sum(r["limited"] for r in sub)), str(sum(r["method"] == "projection" for r in sub))])
    main = table(["friction", "k", "sets", "median ms", "max ms", "median width", "max width", "limited",
                  "outside (projection)"], out)
    if not base:
        return main, None
    if base[0].get("numpy"):
        brow = []
        for label, _ in FRICTIONS:
            sub = [b for b in base if b["friction"] == label]
            if not sub:
                continue
            new = np.array([b["new"] for b in sub])
            old = np.array([b["old"] for b in sub])
            brow.append([label, str(len(sub)), f"{np.median(new) * 1e3:.0f}", f"{new.max() * 1e3:.0f}",
                         f"{np.median(old) * 1e3:.0f}", f"{old.max() * 1e3:.0f}", f"{np.median(old) / np.median(new):.2f}",
                         f"{np.median(old / new):.2f}", str(sum(b["limited"] for b in sub)),
                         "yes" if all(b["agree"] for b in sub) else "NO"])
        return main, table(["friction", "sets", "compiled median ms", "compiled max ms", "NumPy median ms",
                            "NumPy max ms", "ratio of medians", "median ratio", "NumPy limited", "brackets meet"], brow)
    brow = [[b["friction"], str(b["k"]), b["kind"], f"{b['new'] * 1e3:.0f}", f"{b['old'] * 1e3:.0f}",
             f"{b['old'] / b['new']:.1f}", f"{b['new_width']:.1e}", f"{b['old_width']:.1e}",
             "yes" if b["agree"] else "NO"] for b in base]
    ratios = np.array([b["old"] / b["new"] for b in base])
    brow.append(["**median**", "", "", "", "", f"**{np.median(ratios):.1f}**", "", "", ""])
    return main, table(["friction", "k", "set", "cells ms", "inner ms", "inner / cells", "cells width",
                        "inner width", "brackets meet"], brow)


def main(argv=()):
    from benchmarks._report import write_section

    parser = argparse.ArgumentParser(prog="python -m benchmarks friction_oracle")
    parser.add_argument("--models", default=",".join(MODELS))
    parser.add_argument("--k", default=",".join(map(str, KS)))
    parser.add_argument("--metric", default="qinf", choices=("qinf", "q1"))
    parser.add_argument("--baseline", default="gun", help="model whose cone sets also run the former method; "
                        "'numpy': every set also on the oracle's NumPy path (no compiled cell loop)")
    parser.add_argument("--no-write", action="store_true")
    parser.add_argument("--limits", action="store_true", help="measure the effort limit instead")
    args = parser.parse_args(list(argv))
    models = [m for m in args.models.split(",") if m]
    ks = [int(k) for k in args.k.split(",") if k]
    if args.limits:
        ks = [6, 8] if args.k == ",".join(map(str, KS)) else ks  # the larger sets unless told
        rows = measure_limits(models, ks, args.metric)
        load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
        body = "\n\n".join([
            f"Load average at the end of the run: {load:.1f} on {os.cpu_count()} cores (wall times of one run on a "
            "shared machine, with other jobs running).",
            f"Instances: {', '.join(models)}; 100 random faces (seed 0), {args.metric}, k = {', '.join(map(str, ks))}; "
            "per instance the set SATURATE picks on the grid, under `mg.true_quality(..., time_limit=T)` "
            "(sets whose centre lies outside, answered by the projection, left out). Target (issue 25): the limit "
            "held to about 10% + 50 ms, and a certified lower end (never a silent `[0, U]`), said by `limited`, "
            "the `OracleLimitWarning` and the message.",
            report_limits(rows),
        ])
        print(body)
        if not args.no_write:
            write_section("friction oracle limits", body,
                          command=" ".join(["python -m benchmarks friction_oracle", *argv]))
        return
    rows, base = measure(models, ks, args.metric, args.baseline)
    main_table, base_table = report(rows, base)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    cones = [r for r in rows if not r["friction"].startswith("pyramid") and r["method"] == "cells"]
    pyr = [r for r in rows if r["friction"].startswith("pyramid") and r["method"] != "projection"]
    summary = (
        f"Targets (issue 25): pyramids exact, cones within 1e-3, median under 50 ms and max under 1 s per set. "
        f"Measured: cones (sets inside the wrench set) median {np.median([r['time'] for r in cones]) * 1e3:.0f} ms, "
        f"max {max(r['time'] for r in cones) * 1e3:.0f} ms, widest bracket {max(r['width'] for r in cones):.1e}; "
        f"pyramids exact in {sum(r['exact'] for r in pyr)} of {len(pyr)}, median "
        f"{np.median([r['time'] for r in pyr]) * 1e3:.0f} ms, max {max(r['time'] for r in pyr) * 1e3:.0f} ms."
        if cones and pyr else ""
    )
    body = "\n\n".join(p for p in [
        f"Load average at the end of the run: {load:.1f} on {os.cpu_count()} cores (wall times of one run on a "
        "shared machine, with other jobs running).",
        f"Instances: {', '.join(models)}; 100 random faces (seed 0), {args.metric}, k = {', '.join(map(str, ks))}; "
        "per instance the set SATURATE picks on the grid and one random set. `mg.true_quality` with its defaults "
        f"(`rel_tol=1e-3`) and `time_limit={LIMIT:g}`; *width* = (upper - lower) / upper (0 when exact); "
        "*outside*: the disturbance centre outside the set (the projection, exact to solver precision).",
        summary,
        main_table,
        None if base_table is None or args.baseline != "numpy" else
        "**Baseline** in the same process: the same oracle on its NumPy path (no compiled cell loop: "
        "`milpgrasp.oracle.fast_cells.ENABLED = False`), on the same sets, each right after the compiled run "
        "(*ratio* = NumPy / compiled):",
        None if base_table is None or args.baseline == "numpy" else
        f"**Baseline** in the same process: the former cone method (`method=\"inner\"`, inscribed polytopes "
        f"refined round by round, its default `rel_tol=0.01`) on the {args.baseline} cone sets:",
        base_table,
    ] if p)
    print(body)
    if not args.no_write:
        write_section("friction oracle", body, command=" ".join(["python -m benchmarks friction_oracle", *argv]))


if __name__ == "__main__":
    main(sys.argv[1:])
