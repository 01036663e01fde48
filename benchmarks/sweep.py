"""Benchmark "sweep" (section "paper"): the paper's Section 7 experiment through milpgrasp.sweeps.

Five bundled models, 100 random faces (seed 0), frictionless Q∞ at resolution n = 3
(2,916 directions in 6-D), k = 7, 11, ..., 39, methods saturate, saturate+polish, random,
uniform and the exact methods bnb, dsearch and milp (each on one core, with a time limit),
every method optimising the grid of directions as the paper does (``--directions true``: the
true metric). Writes the tables behind Figure 2 (Q∞ against k) and Figure 3 (run time, for
the exact methods the time to proof, against k) to the "paper" section of docs/benchmarks.md
(``paper_true`` for the true metric), with the findings set against the paper's claims in
numbers, and the figures to docs/figures/.

Usage::

    python -m benchmarks sweep [--time-limit S] [--workers N] [--models a,b] [--k 7:39:4]
                               [--methods m1,m2] [--directions grid|true] [--results FILE]
                               [--quick] [--no-run] [--no-write]

The results file (default benchmarks/results/paper_grid.jsonl, or paper_true.jsonl) makes
the run resumable: rerunning the same command skips the runs already there, and
``--no-run`` summarises and draws what is there without running the rest.
(benchmarks/results/paper.jsonl holds the first sweep, of the first bnb at 60 s.)
"""

import argparse
import math
import os
import statistics
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from ._report import table, write_section

ROOT = Path(__file__).resolve().parent.parent
METHODS = ("saturate", "saturate+polish", "random", "uniform", "bnb", "dsearch", "milp")
EXACT = ("bnb", "dsearch", "milp")


def parse(argv):
    ap = argparse.ArgumentParser(prog="python -m benchmarks sweep")
    ap.add_argument("--time-limit", type=float, default=60.0, help="seconds per exact run (default 60)")
    ap.add_argument("--workers", type=int, default=1, help="worker processes (default 1: clean timings)")
    ap.add_argument("--models", default=None, help="comma-separated models (default: every bundled model)")
    ap.add_argument("--k", default="7:39:4")
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--candidates", type=int, default=100)
    ap.add_argument("--resolution", type=int, default=3)
    ap.add_argument("--results", default=None,
                    help="the results file (default benchmarks/results/paper_grid.jsonl or paper_true.jsonl)")
    ap.add_argument("--figures", default=None,
                    help="where the figures go (default docs/figures, or docs/figures/true for the true metric)")
    ap.add_argument("--quick", action="store_true", help="two models, k = 7, 23, 39, 5 s limit (a smoke run)")
    ap.add_argument("--no-write", action="store_true", help="do not touch docs/")
    ap.add_argument("--note", default="", help="a sentence on how the runs were made, added to the section")
    ap.add_argument("--no-run", action="store_true",
                    help="run nothing: summarise (and draw) the runs of this sweep already in the results file")
    ap.add_argument("--directions", choices=("grid", "true"), default="grid",
                    help="the objective: the grid of directions as in the paper (default), or the true metric")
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


def summarise(rows, methods, value="quality"):
    """Tables and findings from the rows of one sweep (one seed, one setting).

    `value` is the row field compared: ``"grid_margin"`` for a sweep on the grid (the value
    the sets were chosen for and the exact methods' bounds are about), ``"quality"`` (the true
    value) otherwise.
    """
    inst = defaultdict(dict)  # (model, k) -> method -> row
    for r in rows:
        if r["status"] != "error":
            inst[(r["model"], r["k"])][r["method"]] = r
    ks = sorted({k for _, k in inst})
    models = sorted({m for m, _ in inst})
    best = {key: max(r[value] for r in per.values()) for key, per in inst.items()}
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
        q_rows.append([k] + [_fmt(statistics.mean(v)) if (v := cell(m, k, lambda r, _: r[value])) else "-" for m in present])
        t_rows.append([k] + [_fmt(statistics.median(v), 2) if (v := cell(m, k, lambda r, _: r["wall_time"])) else "-" for m in present])
        r_rows.append(
            [k]
            + [
                _fmt(100 * statistics.mean(v), 3) if (v := cell(m, k, lambda r, key: r[value] / best[key] if best[key] > 0 else None)) else "-"
                for m in present
            ]
        )
    gap_rows = []
    for k in ks:
        row = [k]
        for m in [m for m in EXACT if m in present]:
            v = cell(m, k, lambda r, _: r["gap"] if r.get("gap") is not None else None)
            row.append(f"{100 * statistics.median(v):.2f}%" if v else "-")
        gap_rows.append(row)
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
    return dict(value=value, inst=inst, ks=ks, models=models, best=best, bound=bound, present=present, q_rows=q_rows, t_rows=t_rows, r_rows=r_rows, gap_rows=gap_rows, status_rows=status_rows)


def findings(s, time_limit):
    """Sentences setting the measurements against the paper's claims, in numbers."""
    inst, ks, present = s["inst"], s["ks"], s["present"]
    out = []

    def ratio(m, k=None):
        vals = [per[m][s["value"]] / s["best"][key] for key, per in inst.items() if m in per and s["best"][key] > 0 and (k is None or key[1] == k)]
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
        lb = [per["saturate"][s["value"]] / s["bound"][key] for key, per in inst.items() if "saturate" in per and key in s["bound"] and s["bound"][key] > 0]
        if lb:
            out.append(
                f"Against the proven upper bounds of the exact methods (valid even where they stopped at the time limit), "
                f"SATURATE's value is on average at least {100 * statistics.mean(lb):.1f}% of the optimum "
                f"(worst instance: at least {100 * min(lb):.1f}%)."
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
        rs = [per[m] for per in inst.values() if m in per]
        proven = [r for r in rs if r["status"] == "optimal"]
        stopped = [r for r in rs if r["status"] != "optimal" and r.get("gap") is not None]
        line = f"`{m}` proves {len(proven)} of {len(rs)} instances within the {time_limit:g} s limit"
        if len(proven) == 1:
            line += f" ({proven[0]['model']} k = {proven[0]['k']}, in {_fmt(proven[0]['wall_time'], 2)} s)"
        elif proven:
            line += f" (in {_fmt(min(r['wall_time'] for r in proven), 2)} s to {_fmt(max(r['wall_time'] for r in proven), 2)} s)"
        if stopped:
            gaps = sorted(r["gap"] for r in stopped)
            paper_rule = sum((r["bound"] - r["margin"]) <= 0.01 for r in stopped)
            line += (
                f"; where it stops at the limit the relative gap left has median {100 * statistics.median(gaps):.1f}% "
                f"(largest {100 * gaps[-1]:.1f}%, on k = {min((r for r in stopped), key=lambda r: -r['gap'])['k']}), "
                f"and {paper_rule} of those {len(stopped)} already meet the published code's stopping rule "
                "(bound - incumbent <= 0.01, absolute)"
            )
            by_k = defaultdict(list)
            for r in stopped:
                by_k[r["k"]].append(r["gap"])
            if len(by_k) >= 2:
                k0, k1 = min(by_k), max(by_k)
                line += (
                    f"; the median gap left falls from {100 * statistics.median(by_k[k0]):.1f}% at k = {k0} to "
                    f"{100 * statistics.median(by_k[k1]):.1f}% at k = {k1}, so here the small k are the hard instances"
                )
        if len(proven) >= max(3, len(rs) // 2):
            pk = defaultdict(list)
            for r in proven:
                pk[r["k"]].append(r["wall_time"])
            kk = sorted(pk)
            b = _slope(kk, [statistics.median(pk[k]) for k in kk])
            line += f"; the time to proof grows like k^{b:.2f} (the paper found branch-and-bound no more expensive as k grows)"
        else:
            line += (
                "; with most runs stopped by the limit, the times in the Figure 3 table are the limit, not a measurement, "
                "and the paper's claims that branch-and-bound finishes in minutes and gets no harder with k can be "
                "neither confirmed nor refuted at this limit"
            )
        out.append(line + ".")
    checked = [(key, m) for key, per in inst.items() for m in exact_all if m in per and per[m].get("bound") is not None]
    if checked:
        wrong = [(key, m) for key, m in checked if inst[key][m]["bound"] < s["best"][key] - 1e-7]
        out.append(
            f"Every exact method's proven bound against the best value any method found on the instance: "
            f"{len(wrong)} of {len(checked)} below it (wrong certificates)"
            + (": " + ", ".join(f"{m} on {o} k = {k}" for (o, k), m in wrong[:5]) if wrong else "") + "."
        )
    if "bnb" in present and "milp" in present:
        pairs = [(per["bnb"], per["milp"]) for per in inst.values() if "bnb" in per and "milp" in per]
        both = [(b["wall_time"], m["wall_time"]) for b, m in pairs if b["status"] == m["status"] == "optimal"]
        if both:
            out.append(
                f"On the {len(both)} instance(s) both exact methods prove, HiGHS MILP takes "
                f"{statistics.median([m / b for b, m in both]):.2g}x the time of `bnb` (median ratio)."
            )
        better_inc = sum(b["margin"] > m["margin"] + 1e-9 for b, m in pairs)
        worse_inc = sum(b["margin"] < m["margin"] - 1e-9 for b, m in pairs)
        tighter = sum(b["bound"] is not None and m["bound"] is not None and b["bound"] < m["bound"] - 1e-9 for b, m in pairs)
        out.append(
            f"At the limit `bnb` holds the better incumbent on {better_inc} of {len(pairs)} instances (HiGHS on {worse_inc}) "
            f"and the tighter proven bound on {tighter}."
        )
        conflict = [
            key
            for key, per in inst.items()
            if "bnb" in per and "milp" in per and per["bnb"]["bound"] is not None and per["milp"]["bound"] is not None
            and (per["bnb"]["margin"] > per["milp"]["bound"] + 1e-7 or per["milp"]["margin"] > per["bnb"]["bound"] + 1e-7)
        ]
        out.append(
            f"The two exact methods' certificates are consistent on {len(pairs) - len(conflict)} of {len(pairs)} instances "
            "(neither incumbent above the other's proven bound)."
        )
    return out


def main(argv=()):
    args = parse(list(argv))
    if args.results is None:
        args.results = str(ROOT / "benchmarks" / "results" / f"paper_{args.directions}.jsonl")
    from milpgrasp.sweeps import Sweep, read_results, run_sweep
    from milpgrasp.objects import bundled_models

    if args.quick:
        models = args.models.split(",") if args.models else bundled_models()[:2]
        k, limit = "7,23,39", min(args.time_limit, 5.0)
    else:
        models = args.models.split(",") if args.models else bundled_models()
        k, limit = args.k, args.time_limit
    methods = args.methods.split(",")
    options = {"directions": args.directions}
    if any(m in EXACT for m in methods):
        options["time_limit"] = limit
    if "dsearch" in methods:
        options["dsearch"] = {"workers": 1}  # one core per run, as bnb (race=None) and milp (threads=1)
    sweep = Sweep(models, k, methods, seeds=[0], candidates=args.candidates, resolution=args.resolution, options=options)
    print(f"paper sweep: {len(sweep.runs())} runs, results in {args.results}", file=sys.stderr)
    load_before = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    written = [] if args.no_run else run_sweep(sweep, args.results, workers=args.workers)
    load_after = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    keys = {r.key for r in sweep.runs()}
    rows = [r for r in read_results(args.results) if r["key"] in keys]
    errors = [r for r in rows if r["status"] == "error"]
    value = "grid_margin" if args.directions == "grid" else "quality"
    s = summarise(rows, methods, value)
    head = ["k"] + s["present"]
    body = [
        f"The paper's Section 7 experiment: {len(s['models'])} model(s) ({', '.join(s['models'])}), "
        f"{args.candidates} random faces (seed 0), frictionless Q∞, resolution n = {args.resolution} "
        f"({rows[0].get('n_directions', '?') if rows else '?'} directions), k = {', '.join(map(str, s['ks']))}; "
        f"exact methods with a {limit:g} s time limit and their default relative gap (1e-4); "
        f"{args.workers} run(s) at a time (`--workers {args.workers}`, one thread each). {len(rows)} runs" + (f", {len(errors)} failed: " + "; ".join(f"{r['model']} k={r['k']} {r['method']}: {r['message'][:100]}" for r in errors[:5]) if errors else "") + ".",
        "",
        (
            f"This invocation ran {len(written)} new runs (1-min load average {load_before:.1f} before, {load_after:.1f} after, "
            f"on {os.cpu_count()} cores shared with other work: times are noisy and exact runs got less than a full core). "
            if written
            else f"This invocation summarised the {len(rows)} runs of the sweep's {len(sweep.runs())} that are in the "
            "results file" + (" (the rest are not run yet: the same command without `--no-run` resumes)"
                              if len(rows) < len(sweep.runs()) else "") + ". "
        )
        + (args.note.strip() + " " if args.note else "")
        + "Versions and commit of each run are in its row of the results file "
        f"(`{Path(args.results).resolve().relative_to(ROOT) if Path(args.results).resolve().is_relative_to(ROOT) else args.results}`).",
        "",
        f"**Figure 2: Q∞ against k** ({'the grid value, as the paper' if value == 'grid_margin' else 'the true value'}; "
        "mean over the objects, normalised wrench units):",
        "",
        table(head, s["q_rows"]),
        "",
        "**Percent of the best value found on the instance** (mean over the objects):",
        "",
        table(head, s["r_rows"]),
        "",
        "**Figure 3: wall time in seconds against k** (median over the objects; for an exact method the time to "
        "proof, or the limit where it stopped without one):",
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
            "**Relative gap (bound - incumbent) / bound left at the end** (median over the objects; 0.01% is the target):",
            "",
            table(["k"] + [m for m in EXACT if m in s["present"]], s["gap_rows"]),
            "",
        ]
    body += ["**Against the paper.**", ""] + [f"- {line}" for line in findings(s, limit)]
    text = "\n".join(body)
    print(text)
    if not args.no_write:
        from milpgrasp.figures import plot_results

        grid = args.directions == "grid"
        figures = args.figures or str(ROOT / "docs" / "figures" / ("" if grid else "true"))
        written = plot_results(rows, figures, gravity_model="brain" if grid and "brain" in bundled_models() else None)
        rel = {n: Path(p).resolve().relative_to(ROOT / "docs") for n, p in written.items()}
        text += "\n\nFigures: " + ", ".join(f"[{n}]({p})" for n, p in rel.items())
        cmd = "python -m benchmarks sweep " + " ".join(a for a in argv)
        write_section("paper" if args.directions == "grid" else "paper_true", text, command=cmd.strip())
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
