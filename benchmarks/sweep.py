"""Benchmark "sweep" (section "paper"): the paper's Section 7 experiment through milpgrasp.bench.

Five bundled models, 100 random faces (seed 0), frictionless Q∞ at resolution n = 3
(2,916 directions in 6-D), k = 7, 11, ..., 39, methods saturate, saturate+polish, random,
uniform, bnb and milp, each exact run with a time limit. Writes the tables behind
Figure 2 (Q∞ against k) and Figure 3 (run time against k) to the "paper" section of
docs/benchmarks.md, with the findings set against the paper's claims in numbers, and the
figures to docs/figures/.

Usage::

    python -m benchmarks sweep [--time-limit S] [--workers N] [--models a,b] [--k 7:39:4]
                               [--methods m1,m2] [--results FILE] [--quick] [--no-write]

The results file (default benchmarks/results/paper.jsonl) makes the run resumable:
rerunning the same command skips the runs already there.
"""

import argparse
import math
import statistics
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from ._report import table, write_section

ROOT = Path(__file__).resolve().parent.parent
METHODS = ("saturate", "saturate+polish", "random", "uniform", "bnb", "milp")
EXACT = ("bnb", "milp")


def parse(argv):
    ap = argparse.ArgumentParser(prog="python -m benchmarks sweep")
    ap.add_argument("--time-limit", type=float, default=60.0, help="seconds per exact run (default 60)")
    ap.add_argument("--workers", type=int, default=1, help="worker processes (default 1: clean timings)")
    ap.add_argument("--models", default=None, help="comma-separated models (default: every bundled model)")
    ap.add_argument("--k", default="7:39:4")
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--candidates", type=int, default=100)
    ap.add_argument("--resolution", type=int, default=3)
    ap.add_argument("--results", default=str(ROOT / "benchmarks" / "results" / "paper.jsonl"))
    ap.add_argument("--figures", default=str(ROOT / "docs" / "figures"))
    ap.add_argument("--quick", action="store_true", help="two models, k = 7, 23, 39, 5 s limit (a smoke run)")
    ap.add_argument("--no-write", action="store_true", help="do not touch docs/")
    return ap.parse_args(argv)


def _fmt(x, digits=3):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return f"{x:.{digits}g}"


def _slope(ks, ts):
    """Fitted exponent b of t ~ k^b (least squares in log-log)."""
    ks, ts = np.log(np.asarray(ks, float)), np.log(np.maximum(np.asarray(ts, float), 1e-6))
    if len(ks) < 2:
        return float("nan")
    return float(np.polyfit(ks, ts, 1)[0])


def summarise(rows, methods):
    """Tables and findings from the rows of one sweep (one seed, one setting)."""
    inst = defaultdict(dict)  # (model, k) -> method -> row
    for r in rows:
        if r["status"] != "error":
            inst[(r["model"], r["k"])][r["method"]] = r
    ks = sorted({k for _, k in inst})
    models = sorted({m for m, _ in inst})
    best = {key: max(r["quality"] for r in per.values()) for key, per in inst.items()}
    # the best proven upper bound on each instance, when an exact method gave one
    bound = {}
    for key, per in inst.items():
        bs = [per[m]["bound"] for m in EXACT if m in per and per[m].get("bound") is not None]
        if bs:
            bound[key] = min(bs)
    present = [m for m in methods if any(m in per for per in inst.values())]

    def cell(m, k, f):
        vals = [f(inst[(o, k)][m], (o, k)) for o in models if m in inst.get((o, k), {})]
        vals = [v for v in vals if v is not None]
        return vals

    q_rows, t_rows, r_rows = [], [], []
    for k in ks:
        q_rows.append([k] + [_fmt(statistics.mean(v)) if (v := cell(m, k, lambda r, _: r["quality"])) else "-" for m in present])
        t_rows.append([k] + [_fmt(statistics.median(v), 2) if (v := cell(m, k, lambda r, _: r["wall_time"])) else "-" for m in present])
        r_rows.append(
            [k]
            + [
                _fmt(100 * statistics.mean(v), 3) if (v := cell(m, k, lambda r, key: r["quality"] / best[key] if best[key] > 0 else None)) else "-"
                for m in present
            ]
        )
    status_rows = []
    for m in [m for m in EXACT if m in present]:
        rs = [per[m] for per in inst.values() if m in per]
        proven = [r for r in rs if r["status"] == "optimal"]
        gaps = [r["gap"] for r in rs if r["status"] != "optimal" and r.get("gap") is not None]
        status_rows.append(
            [
                m,
                f"{len(proven)}/{len(rs)}",
                _fmt(statistics.median([r["wall_time"] for r in proven]), 3) if proven else "-",
                _fmt(max(r["wall_time"] for r in proven), 3) if proven else "-",
                _fmt(max(gaps), 3) if gaps else "-",
                sum(r["nodes"] for r in rs),
            ]
        )
    return dict(inst=inst, ks=ks, models=models, best=best, bound=bound, present=present, q_rows=q_rows, t_rows=t_rows, r_rows=r_rows, status_rows=status_rows)


def findings(s, time_limit):
    """Sentences setting the measurements against the paper's claims, in numbers."""
    inst, ks, present = s["inst"], s["ks"], s["present"]
    out = []

    def ratio(m, k=None):
        vals = [per[m]["quality"] / s["best"][key] for key, per in inst.items() if m in per and s["best"][key] > 0 and (k is None or key[1] == k)]
        return statistics.mean(vals) if vals else None

    def times(m):
        return {k: statistics.median([per[m]["wall_time"] for key, per in inst.items() if key[1] == k and m in per]) for k in ks if any(m in inst.get((o, k), {}) for o in s["models"])}

    exact_all = [m for m in EXACT if m in present]
    proven_keys = {key for key, per in inst.items() if any(per[m]["status"] == "optimal" for m in exact_all if m in per)}
    if "saturate" in present:
        r_all, r7, r39 = ratio("saturate"), ratio("saturate", ks[0]), ratio("saturate", ks[-1])
        out.append(
            f"**Quality (Figure 2).** The paper presents SATURATE as near-optimal against its branch-and-bound. Here SATURATE "
            f"reaches on average {100 * r_all:.1f}% of the best value any method found ({100 * r7:.1f}% at k = {ks[0]}, "
            f"{100 * r39:.1f}% at k = {ks[-1]}); the best value is proven optimal on {len(proven_keys)} of {len(inst)} instances."
        )
        lb = [per["saturate"]["quality"] / s["bound"][key] for key, per in inst.items() if "saturate" in per and key in s["bound"] and s["bound"][key] > 0]
        if lb:
            out.append(
                f"Against the proven upper bounds of the exact methods (valid even where they stopped at the time limit), "
                f"SATURATE is within {100 * statistics.mean(lb):.1f}% of the optimum on average at least "
                f"(worst instance {100 * min(lb):.1f}%)."
            )
        if "saturate+polish" in present:
            rp, rp7 = ratio("saturate+polish"), ratio("saturate+polish", ks[0])
            out.append(
                f"The swap polish lifts that to {100 * rp:.1f}% on average ({100 * rp7:.1f}% at k = {ks[0]})."
            )
        for base in ("random", "uniform"):
            if base in present:
                rb = ratio(base)
                out.append(
                    f"{base.upper()} reaches {100 * rb:.1f}% of the best on average, "
                    f"{'below' if rb < r_all else 'not below'} SATURATE (the paper includes it in Figure 2 as the weaker baseline)."
                )
    if "saturate" in present:
        ts = times("saturate")
        b = _slope(list(ts), list(ts.values()))
        out.append(
            f"**Run time (Figure 3).** SATURATE takes {_fmt(min(ts.values()), 2)} s to {_fmt(max(ts.values()), 2)} s "
            f"(median over the objects per k) against the paper's seconds in Matlab; its time grows like k^{b:.2f} "
            f"(the paper: roughly linear in k)."
        )
    for m in exact_all:
        tm = times(m)
        if not tm:
            continue
        b = _slope(list(tm), list(tm.values()))
        rs = [per[m] for per in inst.values() if m in per]
        proven = sum(r["status"] == "optimal" for r in rs)
        sat = times("saturate") if "saturate" in present else {}
        ratios = [tm[k] / sat[k] for k in tm if k in sat and sat[k] > 0]
        line = (
            f"`{m}` proves {proven} of {len(rs)} instances within the {time_limit:g} s limit; its median time goes from "
            f"{_fmt(tm[ks[0]], 2)} s at k = {ks[0]} to {_fmt(tm[ks[-1]], 2)} s at k = {ks[-1]} (fitted exponent {b:.2f}; the paper "
            "found branch-and-bound no more expensive as k grows)"
        )
        if ratios:
            line += f", {statistics.median(ratios):.0f}x the SATURATE time (median over k; the paper: a couple of orders of magnitude)"
        out.append(line + ".")
    if "bnb" in present and "milp" in present:
        both = [(per["bnb"]["wall_time"], per["milp"]["wall_time"]) for per in inst.values() if "bnb" in per and "milp" in per and per["bnb"]["status"] == "optimal" and per["milp"]["status"] == "optimal"]
        if both:
            out.append(f"On the {len(both)} instances both exact methods prove, HiGHS MILP takes {statistics.median([m / b for b, m in both]):.2g}x the time of `bnb` (median ratio).")
        disagree = [key for key, per in inst.items() if "bnb" in per and "milp" in per and per["bnb"]["status"] == per["milp"]["status"] == "optimal" and abs(per["bnb"]["margin"] - per["milp"]["margin"]) > 1e-6 * max(1, abs(per["milp"]["margin"])) + max(per["bnb"]["gap"] or 0, per["milp"]["gap"] or 0) * abs(per["milp"]["margin"])]
        out.append(f"Where both prove optimality they agree on the optimal value within their gaps on {len(both) - len(disagree)} of {len(both)} instances.")
    return out


def main(argv=()):
    args = parse(list(argv))
    from milpgrasp.bench import Sweep, read_results, run_sweep
    from milpgrasp.objects import bundled_models

    if args.quick:
        models = args.models.split(",") if args.models else bundled_models()[:2]
        k, limit = "7,23,39", min(args.time_limit, 5.0)
    else:
        models = args.models.split(",") if args.models else bundled_models()
        k, limit = args.k, args.time_limit
    methods = args.methods.split(",")
    options = {"time_limit": limit} if any(m in EXACT for m in methods) else {}
    sweep = Sweep(models, k, methods, seeds=[0], candidates=args.candidates, resolution=args.resolution, options=options)
    print(f"paper sweep: {len(sweep.runs())} runs, results in {args.results}", file=sys.stderr)
    run_sweep(sweep, args.results, workers=args.workers)
    keys = {r.key for r in sweep.runs()}
    rows = [r for r in read_results(args.results) if r["key"] in keys]
    errors = [r for r in rows if r["status"] == "error"]
    s = summarise(rows, methods)
    head = ["k"] + s["present"]
    body = [
        f"The paper's Section 7 experiment: {len(s['models'])} model(s) ({', '.join(s['models'])}), "
        f"{args.candidates} random faces (seed 0), frictionless Q∞, resolution n = {args.resolution} "
        f"({rows[0].get('n_directions', '?') if rows else '?'} directions), k = {', '.join(map(str, s['ks']))}; "
        f"exact methods with a {limit:g} s time limit and their default relative gap; one run at a time "
        f"(`--workers {args.workers}`). {len(rows)} runs" + (f", {len(errors)} failed: " + "; ".join(f"{r['model']} k={r['k']} {r['method']}: {r['message'][:100]}" for r in errors[:5]) if errors else "") + ".",
        "",
        "**Figure 2: Q∞ against k** (mean over the objects, normalised wrench units):",
        "",
        table(head, s["q_rows"]),
        "",
        "**Percent of the best value found on the instance** (mean over the objects):",
        "",
        table(head, s["r_rows"]),
        "",
        "**Figure 3: wall time in seconds against k** (median over the objects):",
        "",
        table(head, s["t_rows"]),
        "",
    ]
    if s["status_rows"]:
        body += [
            "**Exact methods:**",
            "",
            table(["method", "proven", "median s (proven)", "max s (proven)", "largest gap left", "nodes"], s["status_rows"]),
            "",
        ]
    body += ["**Against the paper.**", ""] + [f"- {line}" for line in findings(s, limit)]
    text = "\n".join(body)
    print(text)
    if not args.no_write:
        from milpgrasp.figures import plot_results

        written = plot_results(rows, args.figures, gravity_model="brain" if "brain" in bundled_models() else None)
        rel = {n: Path(p).resolve().relative_to(ROOT / "docs") for n, p in written.items()}
        text += "\n\nFigures: " + ", ".join(f"[{n}]({p})" for n, p in rel.items())
        cmd = "python -m benchmarks sweep " + " ".join(a for a in argv)
        write_section("paper", text, command=cmd.strip())
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
