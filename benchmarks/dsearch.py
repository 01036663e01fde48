"""Benchmark "dsearch": the direction search against bnb (both engines) and HiGHS MILP on the suite.

The suite of :mod:`benchmarks._suite`: bundled models, 100 random faces (seed 0),
frictionless Q∞, directions at resolution n = 3 (2,916 in 6-D). Every instance is solved
by each method column in the same run, each with the same time limit and relative gap
1e-4: the time to proof or the gap left, and per column the proven count, the median
time to proof and the median gap left at the limit. The columns:

- ``dsearch``: the direction search;
- ``bnb``: method "bnb" with its defaults (``engine="auto"``: the direction search when
  the root LP leaves a large gap, else the LP search handing small nodes to it);
- ``bnb-lp``: ``engine="lp", handoff=None``, the LP search alone (bnb before the hybrid);
- ``bnb-hybrid``: ``engine="lp"``, the LP search with its default hand-off;
- ``bnb-filed``: method "bnb" as it was when issue 16 was filed (the issue's "today's
  bnb"), run from that commit's own code in a fresh interpreter (:mod:`._filed`);
- ``milp``: HiGHS;
- ``gurobi``: Gurobi under the size limit of its pip licence, the rows beyond it lazy
  constraints added in a callback (:mod:`._gurobi`); skipped, with a note printed and written
  to the section, where gurobipy is not installed or its licence refuses (grid objective only).

The column "root gap" is the relative gap between the root LP bound and the incumbent
of a one-node LP search (the quantity engine "auto" decides on). A bound below a margin
that another column found would be a wrong certificate: the column "certificates"
checks every bound against the best margin of all columns.

Each solve is a row of a JSON-lines results file (``--results``), appended as the solve
ends; a run with the same settings skips the solves already in the file, so a long run
(the whole suite, four columns, 60 s: about 2.5 hours) can be stopped and resumed. The
report names the code commits and the time span of its rows.

Usage::

    python -m benchmarks dsearch [--time-limit=S] [--models=a,b] [--ks=7,11]
                                 [--methods=dsearch,bnb,bnb-lp,bnb-hybrid,milp,bnb-filed,gurobi] [--workers=N]
                                 [--results=FILE] [--section=NAME] [--no-write]
"""

import argparse
import os
import re
import statistics
import sys
import tempfile
import time
from pathlib import Path

from ._report import table, write_section
from ._suite import KS, model_ks, proof_cell, suite_problem, timed_solve

MODELS = ("airplane", "shark", "brain", "gun", "vase")
METHODS = ("dsearch", "bnb", "bnb-lp", "milp", "bnb-filed", "gurobi")
#: method column -> (registry method, options)
COLUMNS = {
    "dsearch": ("dsearch", {}),
    "bnb": ("bnb", {}),
    "bnb-lp": ("bnb", {"engine": "lp", "handoff": None}),
    "bnb-hybrid": ("bnb", {"engine": "lp"}),
    "bnb-filed": ("bnb", None),  # the old commit's code: benchmarks/_filed.py
    "milp": ("milp", {}),
    "gurobi": ("gurobi", None),  # not a milpgrasp method: benchmarks/_gurobi.py
}


def root_gap(problem):
    """The relative gap between the root LP bound and the incumbent of a one-node LP search."""
    res, _ = timed_solve(problem, "bnb", engine="lp", handoff=None, race=None, node_limit=1, time_limit=20.0)
    from milpgrasp.result import relative_gap

    return relative_gap(res.grid_margin, res.bound)


def engine_of(res):
    """Which engine a "bnb" result ran ("directions" or "lp"), read off its message."""
    return "directions" if re.search(r"engine '(auto|directions)' chose|engine 'directions'", res.message) else "lp"


def _row_key(name, k, method, args):
    """The results-file key of one solve: the instance, the column and the run's settings."""
    workers = "" if args.workers is None else f"|workers={args.workers}"
    return f"dsearch|{args.directions}|{name}|k={k}|seed={args.seed}|limit={args.time_limit:g}|{method}{workers}"


def _solve_row(problem, name, k, method, options, args):
    """Solve one instance with one column; the results-file row."""
    from milpgrasp.sweeps.run import _versions

    row = {"key": _row_key(name, k, method, args), "model": name, "k": k, "method": method}
    if method == "bnb-filed":
        from ._filed import FILED_COMMIT, solve_filed

        fields, elapsed = solve_filed(problem, name, k, time_limit=args.time_limit, seed=args.seed)
        row.update(fields, elapsed=elapsed, grid_margin=fields["margin"], engine="lp", code=FILED_COMMIT)
    elif method == "gurobi":
        from importlib.metadata import version

        from ._gurobi import solve_gurobi

        fields = solve_gurobi(problem, time_limit=args.time_limit, rel_gap=1e-4)
        fields.pop("selected")
        row.update(fields, grid_margin=fields["margin"], engine=None, code=f"gurobipy {version('gurobipy')}")
    else:
        res, elapsed = timed_solve(problem, COLUMNS[method][0], time_limit=args.time_limit, rel_gap=1e-4,
                                   directions=args.directions, **options)
        row.update(status=res.status.value, optimal=bool(res.optimal), elapsed=elapsed, gap=res.gap, bound=res.bound,
                   grid_margin=res.grid_margin, margin=res.margin, nodes=res.nodes,
                   engine=engine_of(res) if method == "bnb" else None)
    if row["status"] == "interrupted":
        raise KeyboardInterrupt  # a stopped solve is no measurement: not written, solved again on resume
    row.update({
        "finished": time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime()), "load": os.getloadavg()[0],
        "versions": _versions(),
    })
    return row


def _run(pairs, methods, options, args):
    """Solve every (instance, column) not yet in the results file; the rows of this run.

    Each row is appended (and fsynced) as soon as its solve returns, so a stopped run
    loses at most the solve in progress and the next one with the same settings resumes.
    """
    from milpgrasp.sweeps import read_results, repair_results
    from milpgrasp.sweeps.lock import ResultsLock
    from milpgrasp.sweeps.results import ResultsWriter

    path = Path(args.results)
    repair_results(path)  # a line torn by a kill goes to the quarantine file, not under the next row
    with ResultsLock(path):
        # rows of interrupted solves (none are written now) are solved again
        done = {r["key"]: r for r in read_results(path) if r["status"] != "interrupted"} if path.exists() else {}
        writer = ResultsWriter(path)
        new = 0
        try:
            for name, k in pairs:
                keys = [_row_key(name, k, m, args) for m in methods + (["root-gap"] if args.root_gap else [])]
                if all(key in done for key in keys):
                    continue
                problem = suite_problem(name, k, seed=args.seed)
                for method in methods:
                    key = _row_key(name, k, method, args)
                    if key not in done:
                        done[key] = _solve_row(problem, name, k, method, options[method], args)
                        writer.write(done[key])
                        new += 1
                if args.root_gap and keys[-1] not in done:
                    done[keys[-1]] = {"key": keys[-1], "model": name, "k": k, "method": "root-gap", "status": "done",
                                      "root_gap": root_gap(problem)}
                    writer.write(done[keys[-1]])
                cells = [done[key] for key in keys if key in done]
                print(" | ".join([name, str(k)] + [f"{r['method']}: {_cell(r)}" for r in cells]), flush=True)
        finally:
            writer.close()
    print(f"{new} new solves; results in {path}", file=sys.stderr)
    return done


def _cell(row):
    if "root_gap" in row:
        return f"{row['root_gap']:.3f}"
    return proof_cell(row["optimal"], row["gap"], row["elapsed"])


def _median(values, fmt):
    return fmt.format(statistics.median(values)) if values else "-"


#: method "bnb" when issue 16 was filed (section "bnb" of docs/benchmarks.md, 2026-12-15):
#: the issue's "today's bnb", a baseline for the grid, 60 s, seed 0 only
FILED = Path(__file__).resolve().parent / "results" / "bnb_at_filing.json"


def _filed_baseline(args):
    """``{(model, k): row}`` of bnb as filed, when this run has the baseline's settings."""
    import json

    if not FILED.exists():
        return None
    doc = json.loads(FILED.read_text())
    want = doc["settings"]
    if (args.directions, args.time_limit, args.seed) != (want["directions"], want["time_limit"], want["seed"]):
        return None
    return {(r["model"], r["k"]): r for r in doc["rows"]}


def _verdict(mine, theirs, n):
    """One k of the target: "better", "equal (all proven)" (nothing left to improve), "equal" or "NOT better"."""
    (p, g), (p0, g0) = mine, theirs
    if p == p0 == n:
        return "equal (all proven)"
    if (p, g) == (p0, g0):
        return "equal"
    return "better" if p >= p0 and g <= g0 else "NOT better"


def _k_stats(rows):
    """(proven count, median gap with 0 for a proof) of some rows."""
    return sum(r["optimal"] for r in rows), statistics.median(0.0 if r["optimal"] else r["gap"] for r in rows)


def _per_k(rows_of, pairs, methods, filed=None):
    """Per k and column: the proven count and the median gap left over every instance of that k
    (0 for a proven one: its gap is within the tolerance).

    Also the verdicts of the issue's target at k >= 15 (bnb against bnb-lp of this run and
    against bnb as filed, `filed`, when given).
    """
    out = []
    verdicts = {}  # baseline label -> [(word, text with a slot for the word)] per k
    for k in sorted(set(k for _, k in pairs)):
        names = [n for n, kk in pairs if kk == k]
        line = [k]
        stats = {}
        for method in methods:
            rs = [rows_of[(n, k, method)] for n in names]
            stats[method] = _k_stats(rs)
            line.append(f"{stats[method][0]}/{len(rs)}, {stats[method][1]:.2g}")
        if filed is not None:
            rs = [filed[(n, k)] for n in names if (n, k) in filed]
            stats["filed"] = _k_stats(rs) if rs else None
            line.append(f"{stats['filed'][0]}/{len(rs)}, {stats['filed'][1]:.2g}" if rs else "-")
        out.append(line)
        if k >= 15 and "bnb" in stats:
            for other, label in (("bnb-lp", "bnb-lp"), ("bnb-filed", "bnb-filed"), ("filed", "bnb as filed"),
                                 ("gurobi", "gurobi")):
                if stats.get(other) is not None:
                    (p, g), (p0, g0) = stats["bnb"], stats[other]
                    verdicts.setdefault(label, []).append(
                        (_verdict(stats["bnb"], stats[other], len(names)),
                         f"k = {k}: {{}} ({p} vs {p0} proven, median gap {g:.2g} vs {g0:.2g})"))
    return out, verdicts


def main(argv=()):
    parser = argparse.ArgumentParser(prog="python -m benchmarks dsearch")
    parser.add_argument("--time-limit", type=float, default=60.0)
    parser.add_argument("--models", default=",".join(MODELS))
    parser.add_argument("--ks", default=",".join(str(k) for k in KS))
    parser.add_argument("--methods", default=",".join(METHODS))
    parser.add_argument("--workers", type=int, default=None, help="dsearch processes (default: its own)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--directions", choices=("grid", "true"), default="grid",
                        help="grid: the problem's table (section dsearch); true: the true metric, directions "
                             "added on demand (section dsearch_true)")
    parser.add_argument("--no-write", action="store_true", help="do not write docs/benchmarks.md")
    parser.add_argument("--section", default=None,
                        help="the section of docs/benchmarks.md to write (default: dsearch, or dsearch_true)")
    parser.add_argument("--root-gap", action="store_true", help="add the column 'root gap' (a one-node LP search)")
    parser.add_argument("--instances", default="",
                        help="model:k pairs, e.g. airplane:7,gun:23 (instead of --models x --ks)")
    parser.add_argument("--results", default=None,
                        help="JSON-lines file of the solves: a row per solve, appended as it ends; a run with "
                             "the same settings skips the solves already in it (resume). Default: a fresh "
                             "temporary file")
    args = parser.parse_args(list(argv))
    models = [m for m in args.models.split(",") if m]
    ks = [int(k) for k in args.ks.split(",") if k]
    try:
        pairs = model_ks(args.instances)
    except ValueError:
        parser.error(f"--instances: expected model:k pairs separated by commas, got {args.instances!r}")
    if pairs:
        models = list(dict.fromkeys(m for m, _ in pairs))
        ks = sorted(set(k for _, k in pairs))
    else:
        pairs = [(m, k) for m in models for k in ks]
    methods = [m for m in args.methods.split(",") if m]
    unknown = [m for m in methods if m not in COLUMNS]
    if unknown:
        parser.error(f"unknown --methods {', '.join(unknown)}; choose from {', '.join(COLUMNS)}")
    if "bnb-filed" in methods and args.directions != "grid":
        parser.error("--methods bnb-filed needs --directions=grid (the filed code knew only the grid)")
    skipped = []  # notes on columns that cannot run here
    if "gurobi" in methods:
        from ._gurobi import unavailable

        reason = "it solves the grid table only" if args.directions != "grid" else unavailable()
        if reason is not None:
            methods.remove("gurobi")
            skipped.append(f"Column gurobi skipped: {reason}.")
            print(skipped[-1], file=sys.stderr)
    options = {m: dict(COLUMNS[m][1] or {}) for m in methods}
    if args.workers is not None and "dsearch" in options:
        options["dsearch"]["workers"] = args.workers
    if args.results is None:
        args.results = tempfile.mkstemp(prefix="dsearch-", suffix=".jsonl")[1]
    done = _run(pairs, methods, options, args)
    rows_of = {(r["model"], r["k"], r["method"]): r for r in done.values()
               if r["key"] == _row_key(r["model"], r["k"], r["method"], args)}
    # the value each method's bound is about: the grid's, or the true one
    value = "grid_margin" if args.directions == "grid" else "margin"
    rows = []
    per_method = {m: {"proved": 0, "times": [], "gaps": []} for m in methods}
    wrong = 0
    small_proved = 0  # dsearch proofs at k <= 11 (the target)
    small_any = 0  # instances with k <= 11 that some column proved
    for name, k in pairs:
        results = {m: rows_of[(name, k, m)] for m in methods}
        for method, r in results.items():
            stats = per_method[method]
            if r["optimal"]:
                stats["proved"] += 1
                small_proved += method == "dsearch" and k <= 11
                stats["times"].append(r["elapsed"])
            else:
                stats["gaps"].append(r["gap"])
        small_any += k <= 11 and any(r["optimal"] for r in results.values())
        best = max(r[value] for r in results.values())
        bad = [m for m, r in results.items() if r["bound"] is not None and r["bound"] < best - 1e-7]
        wrong += len(bad)
        row = [name, k, f"{best:.6f}"]
        if args.root_gap:
            row.append(_cell(rows_of[(name, k, "root-gap")]))
        for method in methods:
            row.append(_cell(results[method]) + (f" ({results[method]['engine']})" if method == "bnb" else ""))
        row.append(results["dsearch"]["nodes"] if "dsearch" in results else "-")
        row.append("ok" if not bad else "WRONG: " + ", ".join(bad))
        rows.append(row)
    headers = ["model", "k", "best margin"] + (["root gap"] if args.root_gap else []) + list(methods) + [
        "dsearch nodes", "certificates"]
    summary_rows = [[m, f"{s['proved']}/{len(pairs)}", _median(s["times"], "{:.2f} s"), _median(s["gaps"], "{:.2g}")]
                    for m, s in per_method.items()]
    filed = None if "bnb-filed" in methods else _filed_baseline(args)  # the column, when run, is the baseline
    per_k, verdicts = _per_k(rows_of, pairs, methods, filed)
    small = [(r[0], r[1]) for r in rows if r[1] <= 11]
    engines = ""
    if "bnb" in methods:
        engines = " Engine of `bnb` (default, `engine=\"auto\"`) per instance in brackets."
    solves = [rows_of[(n, k, m)] for n, k in pairs for m in methods]
    loads = [r["load"] for r in solves]
    commits = sorted(set(r["versions"].get("milpgrasp_commit", "?") for r in solves))
    finished = sorted(r["finished"] for r in solves)
    scope = (", ".join(f"{m} k = {k}" for m, k in pairs) if args.instances
             else f"models {', '.join(models)}; k in {', '.join(str(k) for k in ks)}")
    text = [
        (
            f"Instances: {len(pairs)} ({scope}; "
            f"100 candidates, 2,916 directions, frictionless Q∞; objective: the {args.directions} metric); time limit {args.time_limit:g} s per method "
            f"and instance, relative gap 1e-4. Bounds below the best margin found (wrong certificates): {wrong}."
            + engines
        ),
    ]
    if small and "dsearch" in methods:
        text.append(
            f"Target (every instance with k <= 11 proven by dsearch within the limit): "
            f"{'met' if small_proved == len(small) else 'NOT met'} ({small_proved}/{len(small)}); "
            f"proven by some column: {small_any}/{len(small)}."
        )
    for label, mine in verdicts.items():
        met = all(word in ("better", "equal (all proven)") for word, _ in mine)
        text.append(f"Target (at k >= 15, bnb better than {label} in proven count and median gap on every k): "
                    + ("met" if met else "NOT met") + "; " + "; ".join(t.format(word) for word, t in mine) + ".")
    text.append(
        f"Solves from {finished[0]} to {finished[-1]}, code {', '.join(commits)}; 1-min load average at the end of "
        f"each solve: median {statistics.median(loads):.1f}, max {max(loads):.1f} (a shared 2-core machine; dsearch "
        "and bnb use both cores, HiGHS its own threads). Columns: bnb = the default (engine auto), bnb-lp = "
        "engine='lp', handoff=None (bnb before the hybrid), bnb-hybrid = engine='lp' with the default hand-off."
        + (" gurobi = Gurobi under its pip licence (size-limited: the model holds the 1,900 direction rows weakest at "
           "a SATURATE+polish start, which is also its MIP start and counts in its time; the other rows are lazy "
           "constraints, the most violated added at each new incumbent; Gurobi's own threads)."
           if "gurobi" in methods else "")
    )
    text += skipped
    body = "\n\n".join([
        " ".join(text),
        table(["method", "proven", "median time to proof", "median gap left"], summary_rows),
        "**Per k** (proven count, median gap left over the k's instances, 0 for a proof)"
        + (f"; *bnb as filed*: method bnb when issue 16 was filed, from `{FILED.relative_to(FILED.parents[2])}` "
           "(section \"bnb\", run 2026-12-15, not this run; its gaps rounded to 2 digits)"
           if filed is not None else "") + ":",
        table(["k"] + list(methods) + (["bnb as filed"] if filed is not None else []), per_k),
        table(headers, rows),
    ])
    print(body)
    if not args.no_write:
        section = args.section or ("dsearch" if args.directions == "grid" else "dsearch_true")
        write_section(section, body,
                      command=" ".join(["python -m benchmarks dsearch", *argv]))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
