"""The paper-like suite shared by the benchmarks: the bundled models, 100 random faces each.

Frictionless contacts at resolution n = 3 (2,916 directions in 6-D), wrenches normalised
by their minimum-volume ellipsoid (``SelectionProblem.from_contacts``'s default), built
by :func:`milpgrasp.problem_from_model` as ``milpgrasp select`` and the sweeps build them.
"""

import time

KS = tuple(range(7, 40, 4))


def suite_problem(name, k, metric="qinf", *, seed=0):
    """The suite instance for bundled model `name` at `k` contacts (100 random faces, seed `seed`)."""
    import milpgrasp

    return milpgrasp.problem_from_model(name, k=k, n_candidates=100, metric=metric, resolution=3, seed=seed)


def model_ks(text):
    """The ``model:k`` pairs of a comma-separated option (``"gun:11,brain:12"``): ``[(model, k)]``,
    empty items skipped; a ValueError for an item that is not ``model:k`` with an integer k."""
    return [(m, int(k)) for m, k in (item.split(":") for item in text.split(",") if item)]


def grid_solve(problem, method, *, directions="grid", **options):
    """:func:`milpgrasp.solve` on the problem's own direction grid by default.

    The solver sections of docs/benchmarks.md (bnb, dsearch, models, saturate, ...) measure
    the methods on the grid table, the paper's setting, and compare grid margins; the
    sections "true_quality" and "dsearch_true" measure the true metric
    (``directions="true"``).
    """
    from milpgrasp.solvers import solve

    return solve(problem, method, directions=directions, **options)


def timed_solve(problem, method, **options):
    """``(result, wall seconds)`` of one :func:`grid_solve`."""
    t0 = time.perf_counter()
    res = grid_solve(problem, method, **options)
    return res, time.perf_counter() - t0


def level_outcome(tables, lp, level, limit, clock=time.perf_counter):
    """``(proven or None, nodes, seconds of clock)`` of one direction-search level search in this
    process on `tables` with node LP `lp`, run for `limit` seconds of `clock`: True when the level
    is exhausted, False when a set reaches it, None when the limit came first."""
    from milpgrasp.solvers.dsearch import LevelSearch
    from milpgrasp.solvers.dsearch.codes import EXHAUSTED, FOUND

    search = LevelSearch(tables, lp=lp)
    start = clock()
    outcome = None
    while clock() - start < limit:
        code = search.run(level, 5000)
        if code in (EXHAUSTED, FOUND):
            outcome = code == EXHAUSTED
            break
    return outcome, search.nodes, clock() - start


def fmt_proof(res, elapsed):
    """A table cell: the time to proof, or the gap left at the limit ("-" without a run)."""
    if res is None:
        return "-"
    return proof_cell(res.optimal, res.gap, elapsed)


def proof_cell(optimal, gap, elapsed):
    """The cell of :func:`fmt_proof` from a result's fields (a results-file row, say)."""
    if optimal:
        return f"{elapsed:.2f} s"
    return f"gap {gap:.2g} @ {elapsed:.0f} s"


def variant_rows(instance, problem, method, variants, *, time_limit, digits=5):
    """One method's variants on one instance, the first the baseline: table rows
    ``[instance, label, result, nodes, incumbent, time / baseline time]`` (the ratio only
    when both proved), printed as they come."""
    rows = []
    base = None
    for label, options in variants:
        res, elapsed = timed_solve(problem, method, time_limit=time_limit, **options)
        if base is None:
            base = elapsed if res.optimal else None
        ratio = f"{elapsed / base:.2f}" if (base is not None and res.optimal) else "-"
        rows.append([instance, label, fmt_proof(res, elapsed), res.nodes, f"{res.grid_margin:.{digits}f}", ratio])
        print(" | ".join(map(str, rows[-1])), flush=True)
    return rows
