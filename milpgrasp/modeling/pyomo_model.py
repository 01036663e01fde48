"""The selection models stated in Pyomo, solved with HiGHS through Pyomo (method ``"pyomo"``).

The same models as :mod:`milpgrasp.modeling.cvxpy_model`, with named components:

* ``z[i]`` (Binary, or UnitInterval when relaxed), ``t`` (Reals), for Q1 ``u[j, i]``
  (continuous in ``[0, 1]``);
* ``margin[j]``: ``sum_i support[j, i] z[i] - t >= offset[j]`` (Q1: ``u[j, i]`` in
  place of ``z[i]``), ``cardinality``: ``sum_i z[i] == k``, and for Q1 ``assign[j]``:
  ``sum_i u[j, i] == 1`` and ``link[j, i]``: ``u[j, i] - z[i] <= 0``;
* ``conflict[p]``, only for a problem with conflicts: ``z[a] + z[b] <= 1`` for its
  ``p``-th pair ``(a, b)`` (:attr:`SelectionProblem.conflicts`);
* ``objective``: maximise ``t``.

Rows are built as :class:`pyomo.core.expr.numeric_expr.LinearExpression` objects from
coefficient and variable lists (zero coefficients dropped) and passed as
``(lower, body, upper)`` tuples: summing ``coef * var`` terms one by one builds a
nested expression tree per row, several times slower at thousands of rows (measured in
``benchmarks/models.py``).
"""

import contextlib
import functools
import gc
import logging
import re
import threading
import time

from .._validation import check_bool
from ..problem import SelectionProblem
from ..solvers._memory import memory_safe

__all__ = ["to_pyomo", "solve_pyomo"]


def _import_pyomo():
    try:
        import pyomo.environ as pyo
        from pyomo.core.expr.numeric_expr import LinearExpression
    except ImportError as exc:
        raise ImportError("the Pyomo model needs pyomo: `pip install pyomo highspy`") from exc
    return pyo, LinearExpression


def to_pyomo(problem, relax=False):
    """The selection model of `problem` as a :class:`pyomo.environ.ConcreteModel`.

    Parameters
    ----------
    problem : SelectionProblem
    relax : bool, default False
        ``z`` in ``[0, 1]`` instead of binary (for Q∞ this is the paper's eq. 27).

    Returns
    -------
    pyomo.environ.ConcreteModel
        With the components listed in the module docstring.

    Examples
    --------
    >>> import numpy as np
    >>> from milpgrasp import SelectionProblem
    >>> from milpgrasp.modeling import to_pyomo
    >>> p = SelectionProblem.from_table(np.array([[1.0, 0.0, 0.5], [0.0, 1.0, 0.5]]), 1)
    >>> m = to_pyomo(p)
    >>> len(m.z), len(m.margin)
    (3, 2)
    """
    if not isinstance(problem, SelectionProblem):
        raise TypeError(f"`problem` must be a SelectionProblem, got {type(problem).__name__}")
    relax = check_bool(relax, "relax")
    return _build(problem, relax, check=None)


def _build(problem, relax, *, check):
    """:func:`to_pyomo`'s body; `check` (or None) is called once per row, to stop a long build."""
    pyo, LinearExpression = _import_pyomo()
    m, n = problem.n_directions, problem.n_candidates
    support, offset = problem.support, problem.offset
    model = pyo.ConcreteModel(name=f"selection_{problem.metric}")
    model.I = pyo.RangeSet(0, n - 1)
    model.J = pyo.RangeSet(0, m - 1)
    model.z = pyo.Var(model.I, domain=pyo.UnitInterval if relax else pyo.Binary)
    model.t = pyo.Var(domain=pyo.Reals)
    z = [model.z[i] for i in range(n)]
    t = model.t
    k = float(problem.k)
    model.cardinality = pyo.Constraint(expr=(k, LinearExpression(constant=0.0, linear_coefs=[1.0] * n, linear_vars=z), k))

    def margin_row(j, var):
        # offset[j] <= sum_i support[j, i] var(i) - t, over the nonzero entries of row j
        if check is not None:
            check()
        row = support[j]
        nz = row.nonzero()[0]
        body = LinearExpression(
            constant=0.0,
            linear_coefs=row[nz].tolist() + [-1.0],
            linear_vars=[var(i) for i in nz] + [t],
        )
        return (float(offset[j]), body, None)

    if problem.metric == "qinf":

        def margin_rule(_, j):
            return margin_row(j, lambda i: z[i])

        model.margin = pyo.Constraint(model.J, rule=margin_rule)
    else:
        model.u = pyo.Var(model.J, model.I, bounds=(0.0, 1.0))
        u = model.u

        def margin_rule(_, j):
            return margin_row(j, lambda i: u[j, i])

        def assign_rule(_, j):
            if check is not None:
                check()
            body = LinearExpression(constant=0.0, linear_coefs=[1.0] * n, linear_vars=[u[j, i] for i in range(n)])
            return (1.0, body, 1.0)

        def link_rule(_, j, i):
            if check is not None and i == 0:
                check()
            return (None, LinearExpression(constant=0.0, linear_coefs=[1.0, -1.0], linear_vars=[u[j, i], z[i]]), 0.0)

        model.margin = pyo.Constraint(model.J, rule=margin_rule)
        model.assign = pyo.Constraint(model.J, rule=assign_rule)
        model.link = pyo.Constraint(model.J, model.I, rule=link_rule)
    if problem.has_conflicts:
        pairs = problem.conflicts.tolist()
        model.P = pyo.RangeSet(0, len(pairs) - 1)

        def conflict_rule(_, p):
            a, b = pairs[p]
            return (None, LinearExpression(constant=0.0, linear_coefs=[1.0, 1.0], linear_vars=[z[a], z[b]]), 1.0)

        model.conflict = pyo.Constraint(model.P, rule=conflict_rule)
    model.objective = pyo.Objective(expr=model.t, sense=pyo.maximize)
    return model


@memory_safe("pyomo")
def solve_pyomo(problem, *, time_limit=None, rel_gap=1e-4, abs_gap=0.0, verbose=False):
    """Solve the Pyomo statement of the selection model with HiGHS (a cross-check of ``"milp"``).

    Uses Pyomo's highspy-based interface (``pyomo.contrib.solver``'s ``Highs``, the
    ``"highs"`` solver of Pyomo >= 6.9).

    Parameters
    ----------
    problem : SelectionProblem
    time_limit : float, optional
        Seconds for the whole call (the model build included); None for no limit.
    rel_gap, abs_gap : float
        HiGHS's ``mip_rel_gap`` and ``mip_abs_gap`` (default 1e-4 and 0: absolute gaps are in
        the table's units, and none keeps the test relative at every scale); the status is OPTIMAL only when the
        re-evaluated margin and HiGHS's bound meet milpgrasp's gap test.
    verbose : bool, default False
        Show the HiGHS log on stderr even when logging is not configured (it is always
        on the ``milpgrasp.solvers.highs`` logger at DEBUG; never on stdout).

    Returns
    -------
    SelectionResult
        TIME_LIMIT or INTERRUPTED (Ctrl-C) with the best of HiGHS's set and the SATURATE
        set and a valid bound when the call was stopped.

    Notes
    -----
    The clock and Ctrl-C are checked while the model is built (per row) and loaded (per
    chunk of rows). HiGHS runs on Pyomo's highspy instance as for ``"milp"``
    (:func:`milpgrasp.solvers._highs.run_highs`: in a worker thread, so that a stop in
    presolve or the root LP, where HiGHS makes no interrupt checks, returns within a
    second); Pyomo then reads HiGHS's answer. Python's cyclic garbage collector is
    kept from its full passes during the call (over a large Pyomo model each holds the
    GIL for over half a second).
    """
    from ..solvers import _highs
    from ..solvers._highs_common import check_limits, finish_highs_result, stopped_before_highs

    start = time.perf_counter()
    time_limit, rel_gap, abs_gap, _, verbose = check_limits(time_limit, rel_gap, abs_gap, None, verbose)
    work, factor = _highs.scaled_for_highs(problem)
    with _highs.SolveGuard(time_limit, start=start) as guard:
        try:
            # a first import of Pyomo takes seconds: in a worker thread, so that Ctrl-C
            # and the clock stop the call meanwhile
            Highs = _highs.call_guarded(_import_highs_interface, guard)
        except _highs.Stopped as stop:
            return stopped_before_highs(problem, work, factor, stop, "while importing Pyomo", method="pyomo",
                                        start_time=start, rel_gap=rel_gap, abs_gap=abs_gap)
        opt = Highs()
        if not opt.available():  # pragma: no cover - highspy is a dependency
            raise ImportError("Pyomo cannot find HiGHS: `pip install highspy`")
        _highs.new_highs()  # absorbs HiGHS's banner before Pyomo creates its instance
        with _full_collections_paused():
            result = _solve_pyomo(opt, work, guard, rel_gap=rel_gap, abs_gap=abs_gap / factor, verbose=verbose,
                                  finish=finish_highs_result)
    return _highs.unscaled_result(problem, result, factor, start_time=start, work=work)


_gc_lock = threading.Lock()
_gc_pauses = [0, None]  # pauses in progress, the thresholds before the first


@contextlib.contextmanager
def _full_collections_paused():
    """No full (oldest-generation) pass of Python's cyclic garbage collector meanwhile.

    A full pass walks every live object holding the GIL: among the millions of
    components of a large Pyomo model each took up to 0.64 s (brain Q1, 400 candidates:
    15 of them while building, freeing 23 objects in all), during which neither Ctrl-C
    nor the clock is seen. The young generations are still collected (cheap: they hold
    only recent objects), so nothing piles up; the oldest generation's threshold is
    restored when the last pause ends (the solve's, or that of a build thread left
    running after a stop).
    """
    with _gc_lock:
        if _gc_pauses[0] == 0:
            _gc_pauses[1] = gc.get_threshold()
            gc.set_threshold(*_gc_pauses[1][:2], 2**30)
        _gc_pauses[0] += 1
    try:
        yield
    finally:
        with _gc_lock:
            _gc_pauses[0] -= 1
            if _gc_pauses[0] == 0:
                gc.set_threshold(*_gc_pauses[1])


def _paused_build(problem, guard):
    # the pause lasts as long as the build, also when the solve has returned without it
    with _full_collections_paused():
        return _build(problem, False, check=guard.check)


@functools.lru_cache(maxsize=1)
def _stopped_build_pattern():
    from ..result import Status
    from ..solvers._budget import stop_words

    reasons = "|".join(re.escape(stop_words(s)) for s in (Status.TIME_LIMIT, Status.NODE_LIMIT, Status.INTERRUPTED))
    return re.compile(rf"Stopped: ({reasons})|BuildCancelled")


def _drop_stopped_builds(record):
    # Pyomo logs "Rule failed ... Stopped: time limit reached" (the guard's words, from
    # `stop_words`: a pattern of its own went stale and let these through as ERRORs) when a
    # rule raises, and "... BuildCancelled" when call_guarded ends the build thread; the
    # thread may do so after the call has returned
    return _stopped_build_pattern().search(record.getMessage()) is None


def _install_build_filter():
    logger = logging.getLogger("pyomo.core")
    if _drop_stopped_builds not in logger.filters:
        logger.addFilter(_drop_stopped_builds)


class _QuietWhenStopped(logging.Filter):
    """Drop Pyomo's log records once the guard has stopped the run on purpose."""

    def __init__(self, guard):
        super().__init__()
        self.guard = guard

    def filter(self, record):
        return self.guard.stop_reason() is None


def _import_highs_interface():
    _import_pyomo()
    try:
        from pyomo.contrib.solver.solvers.highs import Highs
    except ImportError as exc:  # pragma: no cover - older Pyomo
        raise ImportError("the Pyomo route needs Pyomo >= 6.9 (its highspy interface): `pip install -U pyomo`") from exc
    return Highs


# rows handed to Pyomo's HiGHS interface per call while loading, the clock checked between
_LOAD_CHUNK = 2000


def _solve_pyomo(opt, problem, guard, *, rel_gap, abs_gap, verbose, finish):
    """The body of :func:`solve_pyomo` under its guard."""
    from pyomo.contrib.solver.common.results import SolutionStatus

    from ..solvers import _highs
    from ..solvers._highs_common import highs_gaps

    pyo, _ = _import_pyomo()
    _install_build_filter()
    try:
        # built in a worker thread: Pyomo's construction of the u variables (180,000 for
        # Q1 at 1,800 directions) is one uninterruptible step; the rows check the guard
        model = _highs.call_guarded(lambda: _paused_build(problem, guard), guard, cancel=True)
        # Pyomo's set_instance loads every row in one uninterruptible pass (17 s for the
        # Q1 model of brain, 100 faces): load the variables, the objective and the
        # cardinality row first, then the row blocks in chunks through the persistent
        # interface's add_constraints, checking the clock and Ctrl-C in between.
        blocks = [model.margin] + ([model.assign, model.link] if problem.metric == "q1" else [])
        for block in blocks:
            block.deactivate()
        opt.set_instance(model)
        # HiGHS's log routed before the rows are loaded: its warnings about tiny coefficients
        # ("HighsSparseMatrix ... at/below tolerance") went to the console, i.e. stdout
        _highs.route_log(opt._solver_model, verbose=verbose, level=logging.DEBUG)
        for block in blocks:
            block.activate()
            rows = list(block.values())
            for first in range(0, len(rows), _LOAD_CHUNK):
                guard.check()
                opt.add_constraints(rows[first : first + _LOAD_CHUNK])
        guard.check()
    except _highs.Stopped as stop:
        return finish(problem, None, None, stop.status, f"{stop.reason} while building the Pyomo model",
                      method="pyomo", start_time=guard.start, rel_gap=rel_gap, abs_gap=abs_gap)
    # HiGHS runs under milpgrasp's guard, as for "milp" (in a worker thread, stopped at
    # HiGHS's interrupt checks, or left behind after a grace when it is in presolve or
    # the root LP, which make none), on Pyomo's own highspy instance (`_solver_model`),
    # with its log routed to the milpgrasp logger. Pyomo then reads the answer through
    # its solve(), the instance's run() standing for the run just made. (Pyomo's solve()
    # would run HiGHS on this thread, where Ctrl-C waits for presolve and the root LP,
    # and capture file descriptors 1 and 2 meanwhile, swallowing the log.)
    highs = opt._solver_model  # its log already routed (above)
    highs_rel, highs_abs = highs_gaps(problem, rel_gap, abs_gap)
    highs.setOptionValue("mip_rel_gap", float(highs_rel))
    highs.setOptionValue("mip_abs_gap", float(highs_abs))
    if guard.remaining() is not None:
        highs.setOptionValue("time_limit", float(guard.remaining()))
    status, message, model_status = _highs.run_highs(highs, guard)
    if model_status is None:  # left running: nothing may be read from the instance
        return finish(problem, None, None, status, message, method="pyomo", start_time=guard.start,
                      rel_gap=rel_gap, abs_gap=abs_gap)
    off = {name: False for name in ("check_for_new_or_removed_constraints", "check_for_new_or_removed_vars",
                                    "check_for_new_or_removed_params", "check_for_new_objective",
                                    "update_constraints", "update_vars", "update_parameters",
                                    "update_named_expressions", "update_objective")}
    quiet = _QuietWhenStopped(guard)
    highs_log = logging.getLogger("pyomo.contrib.solver.solvers.highs")
    highs_log.addFilter(quiet)  # its "unhandled status kInterrupt" for a run stopped on purpose
    done = _highs.highspy.HighsStatus.kOk
    highs.run = lambda: done  # what Pyomo's solve() calls: HiGHS has run already
    try:
        results = opt.solve(
            model,
            tee=False,
            load_solutions=False,
            raise_exception_on_nonoptimal_result=False,
            auto_updates=off,  # the instance is loaded already: no rescan of 300,000 rows
        )
    finally:
        del highs.run
        highs_log.removeFilter(quiet)
    z = None
    if results.solution_status in (SolutionStatus.optimal, SolutionStatus.feasible):
        results.solution_loader.load_vars([model.z[i] for i in model.I])
        z = [pyo.value(model.z[i]) for i in model.I]
    bound = results.objective_bound
    nodes = getattr(results.extra_info, "mip_node_count", 0)
    return finish(
        problem,
        z,
        bound,
        status,
        message,
        method="pyomo",
        start_time=guard.start,
        rel_gap=rel_gap,
        abs_gap=abs_gap,
        nodes=nodes,
        prefix=f"Pyomo {getattr(results.termination_condition, 'name', results.termination_condition)}",
    )
