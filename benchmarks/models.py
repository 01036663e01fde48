"""Benchmark "models": the three model routes, HiGHS MILP on the paper-like suite, Q1 cover vs assignment.

``python -m benchmarks models [--quick] [--time-limit=S] [--q1-time-limit=S] [--models=a,b]
[--ks=7,11] [--q1-ks=7] [--no-write]`` (options with ``=``: ``python -m benchmarks`` passes
only the arguments that start with ``-``).

1. Build and solve times of the Q∞ model at 2,916 directions x 100 candidates through
   highspy (CSC arrays), cvxpy and Pyomo (LinearExpression rows; the naive
   ``sum(coef * var)`` Pyomo build as its baseline), LP relaxation and MILP.
2. HiGHS MILP (method "milp", rel. gap 1e-4, warm-started with SATURATE) on the
   paper-like suite: the five bundled models, 100 random faces, frictionless Q∞,
   resolution n = 3, k = 7, 11, ..., 39: time to the proven gap, or the gap at the limit.
   SATURATE's margin is the baseline (ratio = MILP margin / SATURATE margin).
3. Q1: "cover" (bisection with set-cover MILPs) against the assignment MILP ("milp").
"""

import argparse
import sys
import time

from ._report import median_time, table, write_section
from ._suite import KS as SUITE_KS
from ._suite import suite_problem



def _log(*args):
    print(*args, flush=True)


# -- 1. model routes -------------------------------------------------------------------
def _pyomo_naive(problem):
    """The Pyomo model built the naive way: rows as sums of coef * var terms."""
    import pyomo.environ as pyo

    m, n = problem.n_directions, problem.n_candidates
    s, off = problem.support, problem.offset
    model = pyo.ConcreteModel()
    model.z = pyo.Var(range(n), domain=pyo.Binary)
    model.t = pyo.Var()
    model.cardinality = pyo.Constraint(expr=sum(model.z[i] for i in range(n)) == problem.k)
    model.margin = pyo.Constraint(
        range(m), rule=lambda mdl, j: sum(s[j, i] * mdl.z[i] for i in range(n) if s[j, i] != 0) - mdl.t >= off[j]
    )
    model.objective = pyo.Objective(expr=model.t, sense=pyo.maximize)
    return model


def bench_routes(problem, *, repeat, milp_time_limit):
    import cvxpy as cp
    from pyomo.contrib.solver.solvers.highs import Highs as PyomoHighs
    import pyomo.environ as pyo

    from milpgrasp.modeling import to_cvxpy, to_pyomo
    from milpgrasp.solvers import _highs

    from ._suite import grid_solve as solve  # the grid table, as this section always measured

    def highspy_build(relax=False):
        h = _highs.new_highs()
        _highs.pass_model(h, _highs.selection_arrays(problem, relax=relax))
        return h

    def highspy_lp():
        h = highspy_build(relax=True)
        _highs.run_highs(h)
        return h.getInfo().objective_function_value

    def cvxpy_build():
        model = to_cvxpy(problem)
        model.get_problem_data(cp.HIGHS)  # cvxpy's canonicalisation: the real build cost
        return model

    def cvxpy_lp():
        model = to_cvxpy(problem, relax=True)
        model.solve(solver=cp.HIGHS)
        return model.value

    def pyomo_lp():
        model = to_pyomo(problem, relax=True)
        PyomoHighs().solve(model)
        return pyo.value(model.objective)

    rows = []
    base_build = median_time(highspy_build, repeat=repeat)
    base_lp = median_time(highspy_lp, repeat=repeat)
    lp_values = {"highspy (CSC arrays)": highspy_lp(), "cvxpy": cvxpy_lp(), "pyomo (LinearExpression)": pyomo_lp()}
    timings = {
        "highspy (CSC arrays)": (base_build, base_lp, "milp"),
        "cvxpy": (median_time(cvxpy_build, repeat=repeat), median_time(cvxpy_lp, repeat=repeat), "cvxpy"),
        "pyomo (LinearExpression)": (median_time(lambda: to_pyomo(problem), repeat=repeat),
                                     median_time(pyomo_lp, repeat=repeat), "pyomo"),
    }
    naive = median_time(lambda: _pyomo_naive(problem), repeat=max(1, repeat // 2))
    for route, (build, lp, method) in timings.items():
        _log(f"routes: {route}: build {build:.3f} s, LP {lp:.3f} s; MILP ({milp_time_limit:g} s limit) ...")
        r = solve(problem, method, time_limit=milp_time_limit)
        rows.append([route, f"{build:.3f}", f"{build / base_build:.1f}", f"{lp:.3f}", f"{lp / base_lp:.1f}",
                     f"{lp_values[route]:.6f}", f"{r.wall_time:.1f}", r.status.value, f"{r.grid_margin:.6f}",
                     f"{r.gap:.2e}"])
        _log("   ", rows[-1])
    rows.append(["pyomo, naive sum(coef * var) rows", f"{naive:.3f}", f"{naive / base_build:.1f}", "", "", "", "",
                 "", "", ""])
    headers = ["route", "build s", "x highspy", "LP solve s (incl. build)", "x highspy", "LP value",
               "MILP wall s", "MILP status", "MILP margin", "MILP gap"]
    return table(headers, rows)


# -- 2. the paper-like suite -----------------------------------------------------------
def bench_suite(models, ks, *, time_limit):
    from ._suite import grid_solve as solve  # the grid table, as this section always measured

    rows = []
    for name in models:
        for k in ks:
            p = suite_problem(name, k, "qinf")
            sat = solve(p, "saturate")
            r = solve(p, "milp", time_limit=time_limit, rel_gap=1e-4)
            proven = r.status.value == "optimal"
            ratio = r.grid_margin / sat.grid_margin if sat.grid_margin > 0 else float("nan")
            rows.append([name, k, f"{r.wall_time:.1f}" if proven else f"> {time_limit:g}", r.status.value,
                         f"{r.gap:.2e}", f"{r.grid_margin:.5f}", f"{r.bound:.5f}", f"{sat.grid_margin:.5f}",
                         f"{ratio:.3f}", r.nodes])
            _log("suite:", rows[-1])
    headers = ["model", "k", "time to gap 1e-4 (s)", "status", "gap at end", "MILP margin", "bound",
               "SATURATE margin", "MILP / SATURATE", "nodes"]
    return table(headers, rows)


# -- 3. Q1: cover vs assignment --------------------------------------------------------
def bench_q1(models, ks, *, time_limit):
    from ._suite import grid_solve as solve  # the grid table, as this section always measured

    rows = []
    for name in models:
        for k in ks:
            p = suite_problem(name, k, "q1")
            c = solve(p, "cover", time_limit=time_limit)
            a = solve(p, "milp", time_limit=time_limit)
            rows.append([name, k, f"{c.wall_time:.1f}", c.status.value, f"{c.grid_margin:.5f}", f"{c.bound:.5f}",
                         f"{a.wall_time:.1f}", a.status.value, f"{a.grid_margin:.5f}", f"{a.bound:.5f}",
                         f"{a.wall_time / c.wall_time:.1f}" if c.optimal else ""])
            _log("q1:", rows[-1])
    headers = ["model", "k", "cover s", "cover status", "cover margin", "cover bound", "assignment MILP s",
               "status", "margin", "bound", "time ratio"]
    return table(headers, rows)


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m benchmarks models", description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small subset, short limits, no docs update")
    parser.add_argument("--time-limit", type=float, default=60.0, help="seconds per suite MILP (default 60)")
    parser.add_argument("--q1-time-limit", type=float, default=30.0, help="seconds per Q1 solve (default 30)")
    parser.add_argument("--models", default=None, help="comma-separated bundled models (default all five)")
    parser.add_argument("--ks", default=None, help="comma-separated k for the Q-inf suite (default 7,11,...,39)")
    parser.add_argument("--q1-ks", default="7,11", help="comma-separated k for the Q1 comparison")
    parser.add_argument("--q1-models", default=None, help="models for the Q1 comparison (default: --models)")
    parser.add_argument("--repeat", type=int, default=3, help="timing repeats for the route table")
    parser.add_argument("--no-write", action="store_true", help="print only, leave docs/benchmarks.md alone")
    args = parser.parse_args(argv)
    if args.quick:
        args.time_limit = min(args.time_limit, 5.0)
        args.q1_time_limit = min(args.q1_time_limit, 5.0)
        args.repeat = 1
        args.no_write = True

    from milpgrasp import bundled_models

    all_models = bundled_models()
    models = args.models.split(",") if args.models else (all_models[:1] if args.quick else all_models)
    q1_models = args.q1_models.split(",") if args.q1_models else models
    ks = [int(k) for k in args.ks.split(",")] if args.ks else ([7, 39] if args.quick else list(SUITE_KS))
    q1_ks = [int(k) for k in args.q1_ks.split(",")] if not args.quick else [7]

    route_problem = suite_problem(models[0], 7, "qinf")
    source = "milpgrasp.load_object + sample_contacts(100, rng=0)"
    _log(f"routes on {models[0]} k=7: {route_problem}")
    t0 = time.perf_counter()
    routes = bench_routes(route_problem, repeat=args.repeat, milp_time_limit=args.time_limit)
    suite = bench_suite(models, ks, time_limit=args.time_limit)
    q1 = bench_q1(q1_models, q1_ks, time_limit=args.q1_time_limit)
    total = time.perf_counter() - t0

    full = models == all_models and ks == list(SUITE_KS)
    body = f"""
Instances: {source}, frictionless, resolution n = 3 (2,916 directions x 100 candidates).
HiGHS through highspy; MILP rel. gap 1e-4 (milpgrasp's definition), warm start SATURATE.

**Model routes** (Q-inf, `{models[0]}`, k = 7; build = model object ready for HiGHS, cvxpy
including its canonicalisation; medians of {args.repeat}; MILP with a {args.time_limit:g} s limit):

{routes}

**HiGHS MILP on the paper-like suite** (Q-inf, {args.time_limit:g} s limit per instance;
{"all 45 instances" if full else f"a subset: models {', '.join(models)}; k = {', '.join(map(str, ks))} (the full 45 x 60 s did not fit the session)"}).
These are the figures the branch-and-bound must beat.

{suite}

**Q1: cover (bisection over thresholds, set-cover MILPs) vs the assignment MILP** ({args.q1_time_limit:g} s
limit each; models {', '.join(q1_models)}; k = {', '.join(map(str, q1_ks))}):

{q1}

Total benchmark time {total / 60:.1f} min.
"""
    _log(body)
    if not args.no_write:
        write_section("models", body, argv=argv if argv is not None else sys.argv[1:])
    return 0


if __name__ == "__main__":
    sys.exit(main())
