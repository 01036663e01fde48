"""Gurobi on the max-min selection MILP, as a benchmark column (not part of the package).

The model of a Q∞ table (``support[j, i]``, ``offset[j]``, ``k``)::

    max t   s.t.   t <= sum_i support[j, i] x_i - offset[j]   for every direction j,
                   sum_i x_i = k,   x binary.

``gurobipy`` from PyPI comes with a size-limited licence (models of up to 2,000 variables and
2,000 linear constraints), and the suite's tables have 2,916 directions. So the model holds
the cardinality row and the `max_rows` direction rows weakest at a start set (SATURATE with
its swap polish, solved inside the time limit and given to Gurobi as its MIP start); the other
rows are *lazy constraints*: at every new incumbent (callback ``MIPSOL``) all rows are
evaluated at it and the `per_round` most violated rows not yet in the model are added
(``cbLazy``). Every incumbent Gurobi accepts therefore satisfies every row (its table value
is re-evaluated here, not read from Gurobi), and its bound, proven over a subset of the rows,
is a valid upper bound of the whole table's optimum.

:func:`unavailable` says why the column cannot run (gurobipy missing, the licence refusing a
model), or None.
"""

import time

import numpy as np

#: The pip licence's limit on variables and on linear constraints.
SIZE_LIMIT = 2000
#: Direction rows in the model (the cardinality row and the k-free t are the rest).
MAX_ROWS = 1900
#: Violated rows added per new incumbent.
PER_ROUND = 50


def unavailable():
    """Why Gurobi cannot run here (a sentence), or None when a small model solves."""
    try:
        import gurobipy as gp
    except ImportError as exc:
        return f"gurobipy is not installed ({exc}; `pip install 'milpgrasp[gurobi]'`)"
    try:
        with gp.Env(empty=True) as env:
            env.setParam("OutputFlag", 0)
            env.start()
            with gp.Model(env=env) as m:
                x = m.addVars(2, vtype=gp.GRB.BINARY)
                m.addConstr(x[0] + x[1] == 1)
                m.setObjective(x[0], gp.GRB.MAXIMIZE)
                m.optimize()
                if m.Status != gp.GRB.OPTIMAL:
                    return f"Gurobi did not solve a 2-variable model (status {m.Status})"
    except gp.GurobiError as exc:
        return f"the Gurobi licence refused a model ({exc})"
    return None


def _start_set(problem):
    """SATURATE with its swap polish on the grid table: the MIP start, and what picks the model's rows."""
    from milpgrasp.solvers import solve

    return [int(i) for i in solve(problem, "saturate+polish", directions="grid").selected]


def solve_gurobi(problem, *, time_limit, rel_gap=1e-4, max_rows=MAX_ROWS, per_round=PER_ROUND, threads=None,
                 start=None):
    """Solve the grid table of `problem` (Q∞, no conflicts) with Gurobi; a dict of the result.

    Parameters
    ----------
    problem : SelectionProblem
        Metric ``"qinf"``, without conflicts.
    time_limit : float
        Seconds for everything (the start set and the model's build included).
    rel_gap : float
        Gurobi's ``MIPGap``.
    max_rows : int
        Direction rows in the model from the start (the rest are lazy); at most
        ``SIZE_LIMIT - 1``.
    per_round : int
        Violated rows added per new incumbent.
    threads : int, optional
        Gurobi's ``Threads`` (default: Gurobi's own choice).
    start : sequence of int, optional
        The start set (default: SATURATE with polish).

    Returns
    -------
    dict with ``status`` (``"optimal"``, ``"time_limit"``, ``"interrupted"`` or Gurobi's
    status code as text), ``optimal``, ``selected``, ``margin`` (the table's value of the set,
    evaluated here), ``bound`` (Gurobi's ``ObjBound``), ``gap`` (:func:`milpgrasp.relative_gap`),
    ``nodes``, ``rows`` (direction rows in the model at the end) and ``elapsed`` (seconds).
    """
    import gurobipy as gp
    from gurobipy import GRB

    from milpgrasp.result import relative_gap

    if problem.metric != "qinf" or problem.has_conflicts:
        raise ValueError("`problem` must be a Q∞ table without conflicts for the Gurobi column")
    if not 1 <= max_rows <= SIZE_LIMIT - 1:
        raise ValueError(f"`max_rows` must lie in [1, {SIZE_LIMIT - 1}], got {max_rows}")
    t0 = time.perf_counter()
    support = np.asarray(problem.support, dtype=np.float64)
    offset = np.asarray(problem.offset, dtype=np.float64)
    n_rows, n = support.shape
    start = _start_set(problem) if start is None else [int(i) for i in start]
    at_start = support[:, start].sum(axis=1) - offset
    in_model = np.zeros(n_rows, dtype=bool)
    in_model[np.argsort(at_start, kind="stable")[: min(max_rows, n_rows)]] = True
    scale = max(float(np.abs(support).max()), float(np.abs(offset).max()), 1e-300)
    lazy_added = [0]

    env = gp.Env(empty=True)
    env.setParam("OutputFlag", 0)
    env.start()
    model = gp.Model(env=env)
    try:
        x = model.addMVar(n, vtype=GRB.BINARY, name="x")
        t = model.addVar(lb=-GRB.INFINITY, ub=GRB.INFINITY, name="t")
        model.addConstr(x.sum() == problem.k)
        rows = np.flatnonzero(in_model)
        model.addConstr(support[rows] @ x - t >= offset[rows])
        model.setObjective(t, GRB.MAXIMIZE)
        x.Start = np.isin(np.arange(n), start).astype(float)
        t.Start = float(at_start.min())
        model.Params.MIPGap = rel_gap
        model.Params.MIPGapAbs = 0.0
        model.Params.FeasibilityTol = 1e-9
        model.Params.IntFeasTol = 1e-9
        model.Params.LazyConstraints = 1
        if threads is not None:
            model.Params.Threads = int(threads)
        model.Params.TimeLimit = max(float(time_limit) - (time.perf_counter() - t0), 0.01)
        xs = x.tolist()

        def callback(m, where):
            if where != GRB.Callback.MIPSOL:
                return
            xv = np.asarray(m.cbGetSolution(xs))
            tv = m.cbGetSolution(t)
            sel = np.flatnonzero(xv > 0.5)
            values = support[:, sel].sum(axis=1) - offset
            violated = np.flatnonzero((values < tv - 1e-9 * scale) & ~in_model)
            if violated.size == 0:
                return
            worst = violated[np.argsort(values[violated], kind="stable")[:per_round]]
            for j in worst:
                m.cbLazy(gp.quicksum(float(support[j, i]) * xs[i] for i in range(n)) - t >= float(offset[j]))
            in_model[worst] = True
            lazy_added[0] += worst.size

        model.optimize(callback)
        if model.SolCount > 0:
            selected = [int(i) for i in np.flatnonzero(np.asarray(x.X) > 0.5)]
        else:
            selected = start
        margin = float((support[:, selected].sum(axis=1) - offset).min())
        bound = float(model.ObjBound)
        status = {GRB.OPTIMAL: "optimal", GRB.TIME_LIMIT: "time_limit", GRB.INTERRUPTED: "interrupted"}.get(
            model.Status, f"gurobi status {model.Status}")
        gap = relative_gap(margin, bound)
        return {"status": status, "optimal": status == "optimal", "selected": selected, "margin": margin,
                "bound": bound, "gap": gap, "nodes": int(model.NodeCount), "rows": int(in_model.sum()),
                "lazy_rows": lazy_added[0], "elapsed": time.perf_counter() - t0}
    finally:
        model.dispose()
        env.dispose()
