"""Benchmark "friction": the true metric optimised and proven with friction, against the grid and Dex-Net's score.

Instances: the bundled models x {Coulomb mu 0.3, 0.5; pyramid 4, 8 edges (mu 0.5); soft finger
mu 0.5} x k in {3, 4, 6, 8}; 100 random faces (seed 0), Q∞, directions at resolution 3 (2,916
in 6-D), built by :func:`milpgrasp.problem_from_model`. Columns of one instance, each a row of
the results file:

- ``default``: ``mg.solve(problem)`` (saturate+polish on the true metric, the default for every
  friction model now): wall time, the certified bracket of its set, and the oracle's wall time
  per call inside the solve (median, max; measured by wrapping :func:`milpgrasp.true_quality`,
  which the loop calls through the package);
- ``grid``: ``mg.solve(problem, directions="grid")``, the paper's setting (the search on the
  sampled directions only), its set's certified true value reported the same way;
- ``exact``: the default exact method (``"bnb"``) on the true metric within ``--time-limit``
  (default 60 s): proven or not, bound, gap;
- ``fc``: the default solve's set scored the way Dex-Net scores grasps (the sampled
  Ferrari-Canny epsilon): ``scipy.spatial.ConvexHull`` of the friction-cone edge wrenches
  (the model's own pyramid edges, or an inscribed 8-edge pyramid of the cone with the model's
  mu; a soft finger's torsion is dropped) with the origin, the smallest facet offset from
  the disturbance centre, in the problem's wrench coordinates. That is Q1 of the pyramid
  approximation; beside it the certified Q1 of the true model (the oracle, ``rel_tol=1e-3``)
  and the times of both.

"Best known" of an instance is the largest certified lower end among its columns (default,
grid, exact); the default's share of it is the target's "95% of the best true value known".

Each solve is appended to a JSON-lines results file (``--results``) as it ends; a run with the
same settings skips the rows already there, so the grid (100 instances; the exact column at 60 s
is about 1.5 hours alone) can be run in parts and resumed::

    python -m benchmarks friction [--models=a,b] [--frictions=coulomb-0.3,...] [--k=3,4,6,8]
                                  [--columns=default,grid,fc,exact] [--time-limit=60]
                                  [--results=FILE] [--baseline=FILE] [--no-write] [--report-only]
"""

import argparse
import os
import statistics
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from ._report import table, write_section

MODELS = ("airplane", "brain", "gun", "shark", "vase")
FRICTIONS = {
    "coulomb-0.3": dict(friction="coulomb", mu=0.3),
    "coulomb-0.5": dict(friction="coulomb", mu=0.5),
    "pyramid-4": dict(friction="pyramid", mu=0.5, edges=4),
    "pyramid-8": dict(friction="pyramid", mu=0.5, edges=8),
    "soft-0.5": dict(friction="soft", mu=0.5),
}
KS = (3, 4, 6, 8)
COLUMNS = ("default", "grid", "fc", "exact")
EXACT_METHOD = "bnb"
_FC_EDGES = 8


def _problem(model, friction, k, metric="qinf"):
    import milpgrasp as mg

    return mg.problem_from_model(model, k=k, n_candidates=100, metric=metric, resolution=3, seed=0,
                                 **FRICTIONS[friction])


class _OracleClock:
    """Wall time of every oracle call (:func:`milpgrasp.true_quality`, and the loop's thresholded
    :func:`milpgrasp.oracle.separation.separate`) while active: an instrument, not a
    stand-in, the calls run unchanged."""

    def __init__(self):
        self.times = []

    def __enter__(self):
        import milpgrasp.oracle as oracle
        import milpgrasp.oracle.separation as separation

        # the loop's looks go through separation.separate (which may call the api's own
        # true_quality, not this wrapper: one call, timed once)
        self._saved = [(oracle, "true_quality", oracle.true_quality), (separation, "separate", separation.separate)]
        for module, name, func in self._saved:
            setattr(module, name, self._timed(func))
        return self

    def _timed(self, func):
        def timed(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return func(*args, **kwargs)
            finally:
                self.times.append(time.perf_counter() - t0)

        return timed

    def __exit__(self, *exc):
        for module, name, func in self._saved:
            setattr(module, name, func)


def _solve_row(problem, column, args):
    import milpgrasp as mg

    row = {}
    if column in ("default", "grid"):
        with _OracleClock() as clock:
            t0, c0 = time.perf_counter(), time.process_time()
            res = mg.solve(problem) if column == "default" else mg.solve(problem, directions="grid")
            elapsed, cpu = time.perf_counter() - t0, time.process_time() - c0
        # CPU seconds of this process: on a loaded machine, close to what the solve takes idle (the
        # heuristic's work is single-threaded)
        row.update(oracle_times=clock.times, cpu=cpu)
    else:
        from .cluster import _cpu

        t0, c0 = time.perf_counter(), _cpu()
        res = mg.solve(problem, EXACT_METHOD, time_limit=args.time_limit)
        elapsed = time.perf_counter() - t0
        # CPU seconds of this process and of the direction search's second process (reaped by the
        # end of the solve): the wall limit is what a loaded machine leaves of it
        row.update(cpu=_cpu() - c0)
    row.update(status=res.status.value, optimal=bool(res.optimal), elapsed=elapsed, lower=res.margin,
               upper=res.margin_upper, grid_margin=res.grid_margin, bound=res.bound,
               gap=res.gap if np.isfinite(res.gap) else None,
               selected=[int(i) for i in res.selected], objective=res.objective, message=res.message[:400])
    return row


def _hull_q1(points, center):
    """Dex-Net's epsilon: the smallest facet offset of ConvexHull(points, origin) from `center`."""
    from scipy.spatial import ConvexHull, QhullError

    pts = np.vstack([points, np.zeros((1, points.shape[1]))])
    try:
        hull = ConvexHull(pts)
    except QhullError:  # flat: no interior, epsilon 0
        return 0.0
    offsets = -(hull.equations[:, :-1] @ center + hull.equations[:, -1])
    return float(offsets.min())


def _fc_row(model, friction, k, selected):
    import milpgrasp as mg

    problem = _problem(model, friction, k, metric="q1")
    geo = problem.geometry
    bases = geo.bases[np.asarray(selected)]
    mu = FRICTIONS[friction]["mu"]
    pyramid = geo.friction if isinstance(geo.friction, mg.PyramidFriction) else mg.PyramidFriction(mu, _FC_EDGES)
    t0 = time.perf_counter()
    edges = pyramid.generators(bases[:, :, :3]).reshape(-1, geo.dim)
    sampled = _hull_q1(edges, np.asarray(geo.center))
    t_hull = time.perf_counter() - t0
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        truth = mg.true_quality(problem, selected, rel_tol=1e-3, time_limit=10.0)
    t_oracle = time.perf_counter() - t0
    return dict(status="done", sampled=sampled, hull_time=t_hull, q1_lower=truth.lower, q1_upper=truth.upper,
                q1_time=t_oracle, q1_limited=bool(getattr(truth, "limited", False)))


def _key(model, friction, k, column, args):
    limit = f"|limit={args.time_limit:g}" if column == "exact" else ""
    return f"friction|{model}|{friction}|k={k}|{column}{limit}"


def _run(instances, columns, args):
    from milpgrasp.sweeps import read_results, repair_results
    from milpgrasp.sweeps.lock import ResultsLock
    from milpgrasp.sweeps.results import ResultsWriter
    from milpgrasp.sweeps.run import _versions

    path = Path(args.results)
    repair_results(path)
    with ResultsLock(path):
        done = {r["key"]: r for r in read_results(path) if r["status"] != "interrupted"} if path.exists() else {}
        writer = ResultsWriter(path)
        new = 0
        try:
            for model, friction, k in instances:
                problem = None
                for column in columns:
                    key = _key(model, friction, k, column, args)
                    if key in done:
                        continue
                    if column == "fc":
                        base = done.get(_key(model, friction, k, "default", args))
                        if base is None:
                            continue  # scores the default's set
                        row = _fc_row(model, friction, k, base["selected"])
                    else:
                        problem = problem or _problem(model, friction, k)
                        row = _solve_row(problem, column, args)
                    if row["status"] == "interrupted":
                        raise KeyboardInterrupt
                    # a results-file row starts with its key and names model, k, method and status
                    row = {"key": key, "model": model, "k": k, "method": column, "friction": friction,
                           "column": column, **row,
                           "finished": time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime()),
                           "load": os.getloadavg()[0], "versions": _versions()}
                    done[key] = row
                    writer.write(row)
                    new += 1
                    print(f"{model:9s} {friction:12s} k={k} {column:8s} {_brief(row)}", flush=True)
        finally:
            writer.close()
    print(f"{new} new rows; results in {path}", file=sys.stderr)
    return done


def _brief(row):
    if row["column"] == "fc":
        return (f"sampled {row['sampled']:.4g} ({row['hull_time'] * 1e3:.1f} ms), certified Q1 "
                f"[{row['q1_lower']:.4g}, {row['q1_upper']:.4g}] ({row['q1_time'] * 1e3:.0f} ms)")
    return (f"{row['status']} {row['elapsed']:.2f} s" + (f" ({row['cpu']:.1f} CPU s)" if "cpu" in row else "")
            + f" [{row['lower']:.5g}, {row['upper']:.5g}]"
            + (f" gap {row['gap']:.2g}" if row["gap"] is not None else ""))


def _width(row):
    return (row["upper"] - row["lower"]) / abs(row["upper"]) if row["upper"] > 0 else 0.0


def _med(values, fmt="{:.2f}"):
    return fmt.format(statistics.median(values)) if values else "-"


def _exact_cell(row):
    cpu = f" ({row['cpu']:.0f} CPU s)" if "cpu" in row else ""
    return ("proven " if row["optimal"] else f"gap {row['gap']:.2g} ") + f"{row['elapsed']:.0f} s{cpu}"


def report(done, instances, args, baseline=None):
    """The section's targets line, summary and per-instance tables; `baseline` (key -> row, e.g. an
    earlier code's exact rows, ``--baseline``) adds its exact column beside this run's."""
    rows_of = {(r["model"], r["friction"], r["k"], r["column"]): r for r in done.values()
               if r["key"] == _key(r["model"], r["friction"], r["k"], r["column"], args)}
    base_of = {} if baseline is None else {(r["model"], r["friction"], r["k"]): r for r in baseline.values()
                                           if r["column"] == "exact" and r["key"] == _key(
                                               r["model"], r["friction"], r["k"], "exact", args)}
    base_small = [0, 0, 0]  # the baseline's proven, run at k <= 6 where this run has the instance too; this run's proven
    per_friction = []
    detail = []
    all_default = []
    exact_small = [0, 0]  # proven, run at k <= 6
    for friction in dict.fromkeys(f for _, f, _ in instances):
        mine = [(m, k) for m, f, k in instances if f == friction]
        d = [rows_of[(m, friction, k, "default")] for m, k in mine if (m, friction, k, "default") in rows_of]
        g = [rows_of[(m, friction, k, "grid")] for m, k in mine if (m, friction, k, "grid") in rows_of]
        e = [rows_of[(m, friction, k, "exact")] for m, k in mine if (m, friction, k, "exact") in rows_of]
        fc = [rows_of[(m, friction, k, "fc")] for m, k in mine if (m, friction, k, "fc") in rows_of]
        shares = []
        for m, k in mine:
            cols = [rows_of.get((m, friction, k, c)) for c in ("default", "grid", "exact")]
            best = max((c["lower"] for c in cols if c is not None), default=None)
            dr = cols[0]
            if dr is not None and best is not None and best > 0:
                shares.append(dr["lower"] / best)
            if dr is not None:
                all_default.append((dr, shares[-1] if shares and best and best > 0 else None))
            er = cols[2]
            if er is not None and k <= 6:
                exact_small[0] += er["optimal"]
                exact_small[1] += 1
            br = base_of.get((m, friction, k))
            if br is not None and er is not None and k <= 6:
                base_small[0] += br["optimal"]
                base_small[1] += 1
                base_small[2] += er["optimal"]
            detail.append([m, friction, k]
                          + ([f"{dr['elapsed']:.2f}", f"{dr['cpu']:.2f}" if "cpu" in dr else "-", f"{dr['lower']:.4f}",
                              f"{_width(dr):.1e}",
                              f"{max(dr['oracle_times']) * 1e3:.0f}" if dr["oracle_times"] else "-"]
                             if dr else ["-"] * 5)
                          + ([f"{cols[1]['elapsed']:.2f}", f"{cols[1]['lower']:.4f}"] if cols[1] else ["-"] * 2)
                          + ([_exact_cell(er), f"{er['lower']:.4f}"] if er else ["-"] * 2)
                          + ([_exact_cell(br) if br else "-"] if base_of else [])
                          + [f"{best:.4f}" if best is not None else "-",
                             f"{dr['lower'] / best:.3f}" if dr and best and best > 0 else "-"])
        otimes = [t for r in d for t in r["oracle_times"]]
        per_friction.append([
            friction, len(d),
            _med([r["elapsed"] for r in d]), f"{max(r['elapsed'] for r in d):.2f}" if d else "-",
            _med([r["cpu"] for r in d if "cpu" in r]),
            _med(otimes, "{:.0f}") if not otimes else f"{statistics.median(otimes) * 1e3:.0f}",
            f"{max(otimes) * 1e3:.0f}" if otimes else "-",
            f"{max(_width(r) for r in d):.1e}" if d else "-",
            f"{min(shares):.3f}" if shares else "-", _med(shares, "{:.3f}"),
            _med([r["elapsed"] for r in g]),
            f"{sum(r['optimal'] for r in e)}/{len(e)}" if e else "-",
            _med([r["hull_time"] * 1e3 for r in fc], "{:.1f}"), _med([r["q1_time"] * 1e3 for r in fc], "{:.0f}"),
            _med([(r["sampled"] - r["q1_lower"]) / r["q1_lower"] for r in fc if r["q1_lower"] > 0], "{:+.3f}"),
        ])
    n = len(all_default)
    fast = sum(r["elapsed"] < 2.0 for r, _ in all_default)
    with_cpu = [r for r, _ in all_default if "cpu" in r]
    fast_cpu = sum(r["cpu"] < 2.0 for r in with_cpu)
    tight = sum(_width(r) <= 1e-3 + 1e-12 for r, _ in all_default)
    good = sum(s is not None and s >= 0.95 for _, s in all_default)
    targets = (
        f"Targets (issue 25). Default solve, 100 candidates, k <= 8: under 2 s in {fast}/{n}"
        + (f" (under 2 CPU s in {fast_cpu}/{len(with_cpu)}: CPU time {_med([r['cpu'] for r in with_cpu])} s "
           f"median, its wall time on a loaded machine {_med([r['elapsed'] for r in with_cpu])} s)" if with_cpu else "")
        + f", certified to 1e-3 in "
        f"{tight}/{n}, at least 95% of the best true value known in {good}/{n}. Default exact method ({EXACT_METHOD}, "
        f"true metric, {args.time_limit:g} s): {exact_small[0]}/{exact_small[1]} of the k <= 6 instances run proven"
        + (f"; on the {base_small[1]} of them in the baseline run (`--baseline`, code "
           f"{', '.join(sorted(set(r['versions'].get('milpgrasp_commit', '?') for r in base_of.values())))}): "
           f"{base_small[0]} proven there, {base_small[2]} here." if base_of else ".")
    )
    summary = table(["friction", "instances", "default median s", "default max s", "default median CPU s",
                     "oracle median ms",
                     "oracle max ms", "widest bracket", "min share of best", "median share", "grid median s",
                     f"{EXACT_METHOD} proven", "Dex-Net hull ms", "certified Q1 ms",
                     "median (sampled - certified) / certified"], per_friction)
    details = table(["model", "friction", "k", "default s", "default CPU s", "default lower", "width", "oracle max ms", "grid s",
                     "grid lower", f"{EXACT_METHOD}", f"{EXACT_METHOD} lower"]
                    + ([f"{EXACT_METHOD} baseline"] if base_of else []) + ["best known", "default / best"],
                    detail)
    return targets, summary, details


def main(argv=()):
    parser = argparse.ArgumentParser(prog="python -m benchmarks friction")
    parser.add_argument("--models", default=",".join(MODELS))
    parser.add_argument("--frictions", default=",".join(FRICTIONS))
    parser.add_argument("--k", default=",".join(map(str, KS)))
    parser.add_argument("--columns", default=",".join(COLUMNS))
    parser.add_argument("--time-limit", type=float, default=60.0, help="of the exact column")
    parser.add_argument("--results", default=None, help="JSON-lines results file (resume); default a temporary one")
    parser.add_argument("--no-write", action="store_true")
    parser.add_argument("--baseline", default=None,
                        help="a results file of an earlier code (e.g. the same instances' exact column before a "
                             "change): its exact rows are reported beside this run's")
    parser.add_argument("--report-only", action="store_true",
                        help="solve nothing: report the rows already in --results (e.g. parts run separately, "
                             "their files concatenated)")
    args = parser.parse_args(list(argv))
    frictions = [f for f in args.frictions.split(",") if f]
    bad = [f for f in frictions if f not in FRICTIONS]
    if bad:
        parser.error(f"unknown --frictions {', '.join(bad)}; choose from {', '.join(FRICTIONS)}")
    columns = [c for c in args.columns.split(",") if c]
    bad = [c for c in columns if c not in COLUMNS]
    if bad:
        parser.error(f"unknown --columns {', '.join(bad)}; choose from {', '.join(COLUMNS)}")
    if "fc" in columns:  # it scores the default's set: after it
        columns = [c for c in columns if c != "fc"] + ["fc"]
    instances = [(m, f, int(k)) for m in args.models.split(",") if m for f in frictions
                 for k in args.k.split(",") if k]
    if args.results is None:
        args.results = tempfile.mkstemp(prefix="friction-", suffix=".jsonl")[1]
    if args.report_only:
        from milpgrasp.sweeps import read_results

        done = {r["key"]: r for r in read_results(Path(args.results)) if r["status"] != "interrupted"}
    else:
        done = _run(instances, columns, args)
    # the report covers every instance of the grid found in the results file (earlier parts of a resumed run)
    everything = [(m, f, k) for m in MODELS for f in FRICTIONS for k in KS
                  if any(_key(m, f, k, c, args) in done for c in COLUMNS)]
    baseline = None
    if args.baseline:
        from milpgrasp.sweeps import read_results

        baseline = {r["key"]: r for r in read_results(Path(args.baseline)) if r["status"] != "interrupted"}
    targets, summary, details = report(done, everything, args, baseline)
    rows = list(done.values())
    loads = [r["load"] for r in rows]
    commits = sorted(set(r["versions"].get("milpgrasp_commit", "?") for r in rows))
    finished = sorted(r["finished"] for r in rows)
    counts = {c: sum(r["column"] == c for r in rows) for c in COLUMNS}
    body = "\n\n".join([
        f"What was run: {len(everything)} instances of the 100 (models x frictions x k), rows per column: "
        + ", ".join(f"{c} {n}" for c, n in counts.items())
        + f". Rows from {finished[0]} to {finished[-1]}, code {', '.join(commits)}; 1-min load average at the end of "
        f"each row: median {statistics.median(loads):.1f}, max {max(loads):.1f} (a shared 2-core machine with other "
        "jobs running: read the times as upper figures). Instances: 100 random faces (seed 0), Q∞, resolution 3. "
        "Columns: *default* = `mg.solve(problem)` (the true metric); *grid* = `directions=\"grid\"` (the paper's); "
        f"*{EXACT_METHOD}* = the default exact method on the true metric, {args.time_limit:g} s; *share* = the "
        "default's certified lower end over the best certified lower end known (default, grid, exact); *oracle* "
        "= wall time per `true_quality` call inside the default solve; *Dex-Net hull* = ConvexHull of the "
        "pyramid edge wrenches and the origin (8 edges for the cones, the model's own for pyramids; the soft "
        "finger's torsion dropped), smallest facet offset from the centre, i.e. a sampled Q1, against the "
        "certified Q1 of the true model on the same set.",
        targets,
        summary,
        "**Per instance:**",
        details,
    ])
    print(body)
    if not args.no_write:
        write_section("friction", body, command=" ".join(["python -m benchmarks friction", *argv]))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
