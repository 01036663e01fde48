"""The selection models in highspy arrays, cvxpy and Pyomo: sizes, relaxations, formulations."""

import sys

import numpy as np
import pytest

from bank import bank, random_table
from milpgrasp.modeling import to_cvxpy, to_pyomo
from milpgrasp.problem import SelectionProblem
from milpgrasp.result import Status
from milpgrasp.solvers import _highs
from milpgrasp.solvers.brute import brute_force

cp = pytest.importorskip("cvxpy")
pyo = pytest.importorskip("pyomo.environ")

BANK = bank()
# raw MILP objectives (not re-evaluated margins) carry HiGHS's 1e-6 feasibility
# tolerances on rows such as u <= z: they may exceed the optimum by a few 1e-6
RAW = 1e-5
SMALL = BANK[::5]  # both metrics, random and geometric tables (MILP routes: tests/test_exact.py)
TINY = SelectionProblem.from_table(np.array([[1.0, 0.0], [0.0, 1.0]]), 1)


def _highs_value(problem, *, relax, binary_assignment=False):
    model = _highs.selection_arrays(problem, relax=relax, binary_assignment=binary_assignment)
    h = _highs.new_highs(mip_rel_gap=0.0, mip_abs_gap=1e-12)
    _highs.pass_model(h, model)
    status, message, _ = _highs.run_highs(h)
    assert status is not None and status.value == "optimal", message
    return h.getInfo().objective_function_value


def _cvxpy_value(problem, *, relax):
    model = to_cvxpy(problem, relax=relax)
    model.solve(solver=cp.HIGHS, mip_rel_gap=0.0)
    assert model.status == "optimal"
    return model.value


def _pyomo_value(problem, *, relax):
    from pyomo.contrib.solver.solvers.highs import Highs

    model = to_pyomo(problem, relax=relax)
    Highs().solve(model, rel_gap=0.0)
    return pyo.value(model.objective)


# -- sizes -----------------------------------------------------------------------------
@pytest.mark.parametrize("metric", ["qinf", "q1"])
def test_highspy_arrays_sizes(metric):
    p = random_table(3, n_directions=7, n_candidates=5, k=2, metric=metric)
    m, n = p.n_directions, p.n_candidates
    nnz = int(np.count_nonzero(p.support))
    model = _highs.selection_arrays(p)
    assert model.matrix.format == "csc"
    assert model.t == n and model.z == slice(0, n)
    assert model.cost.tolist() == [0.0] * n + [1.0] + [0.0] * (model.n_cols - n - 1)
    if metric == "qinf":
        assert (model.n_rows, model.n_cols) == (m + 1, n + 1)
        assert model.matrix.nnz == nnz + m + n
        assert model.u is None
        assert model.integrality.tolist() == [True] * n + [False]
    else:
        assert (model.n_rows, model.n_cols) == (2 * m + m * n + 1, n + 1 + m * n)
        assert model.matrix.nnz == nnz + m + m * n + 2 * m * n + n
        assert model.u == slice(n + 1, n + 1 + m * n)
        assert model.integrality.sum() == n  # u continuous
        assert _highs.selection_arrays(p, binary_assignment=True).integrality.sum() == n + m * n
    assert not _highs.selection_arrays(p, relax=True).integrality.any()


@pytest.mark.parametrize("metric", ["qinf", "q1"])
def test_cvxpy_model_sizes(metric):
    p = random_table(3, n_directions=7, n_candidates=5, k=2, metric=metric)
    m, n = p.n_directions, p.n_candidates
    model = to_cvxpy(p)
    z, t = model.var_dict["z"], model.var_dict["t"]
    assert z.shape == (n,) and z.attributes["boolean"]
    assert t.shape == ()
    sizes = sorted(c.size for c in model.constraints)
    if metric == "qinf":
        assert set(model.var_dict) == {"z", "t"}
        assert sizes == [1, m]
    else:
        assert model.var_dict["u"].shape == (m, n)
        assert sizes == [1, m, m, m * n, m * n]
    relaxed = to_cvxpy(p, relax=True)
    assert not relaxed.var_dict["z"].attributes["boolean"]
    assert len(relaxed.constraints) == len(model.constraints) + 2


@pytest.mark.parametrize("metric", ["qinf", "q1"])
def test_pyomo_model_sizes_and_linear_rows(metric):
    from pyomo.core.expr.numeric_expr import LinearExpression

    p = random_table(3, n_directions=7, n_candidates=5, k=2, metric=metric)
    m, n = p.n_directions, p.n_candidates
    model = to_pyomo(p)
    assert len(model.z) == n and len(model.margin) == m
    assert all(model.z[i].is_binary() for i in model.I)
    n_vars = sum(1 for _ in model.component_data_objects(pyo.Var))
    n_cons = sum(1 for _ in model.component_data_objects(pyo.Constraint))
    if metric == "qinf":
        assert (n_vars, n_cons) == (n + 1, m + 1)
    else:
        assert len(model.u) == m * n and len(model.link) == m * n and len(model.assign) == m
        assert (n_vars, n_cons) == (n + 1 + m * n, 2 * m + m * n + 1)
    # rows are flat linear expressions, one term per nonzero of the row plus t
    body = model.margin[0].body
    assert isinstance(body, LinearExpression)
    assert body.nargs() == int(np.count_nonzero(p.support[0])) + 1
    assert model.margin[0].lower == pytest.approx(p.offset[0]) and model.margin[0].upper is None
    relaxed = to_pyomo(p, relax=True)
    assert not any(relaxed.z[i].is_binary() for i in relaxed.I)
    assert relaxed.z[0].bounds == (0, 1)


# -- values ----------------------------------------------------------------------------
def test_tiny_closed_forms():
    # two orthogonal unit columns, k = 1: every set has margin 0; the relaxation splits
    # z = (1/2, 1/2) and reaches 1/2 (eq. 27 for qinf, the assignment LP for q1)
    for metric in ("qinf", "q1"):
        p = SelectionProblem.from_table(TINY.support, 1, metric=metric)
        assert _highs_value(p, relax=False) == pytest.approx(0.0, abs=1e-9)
        assert _highs_value(p, relax=True) == pytest.approx(0.5, abs=1e-9)
        assert _cvxpy_value(p, relax=True) == pytest.approx(0.5, abs=1e-7)
        assert _pyomo_value(p, relax=True) == pytest.approx(0.5, abs=1e-7)


@pytest.mark.parametrize("name, problem", SMALL, ids=[n for n, _ in SMALL])
def test_three_routes_agree_and_relaxation_bounds_the_milp(name, problem):
    best = brute_force(problem).margin
    milp = _highs_value(problem, relax=False)
    lps = [_highs_value(problem, relax=True), _cvxpy_value(problem, relax=True), _pyomo_value(problem, relax=True)]
    assert milp == pytest.approx(best, abs=RAW)
    assert max(lps) - min(lps) <= 1e-7
    assert lps[0] >= best - 1e-9
    # the LP is at least the value of the uniform fractional selection z = k/n
    uniform = problem.k / problem.n_candidates * problem.support.sum(axis=1) - problem.offset
    if problem.metric == "qinf":
        assert lps[0] >= uniform.min() - 1e-9


def test_q1_continuous_assignment_is_exact_and_as_tight_as_binary():
    small_q1 = [(n, p) for n, p in BANK if p.metric == "q1" and p.n_directions * p.n_candidates <= 300]
    assert len(small_q1) >= 6
    for name, p in small_q1[::2]:
        best = brute_force(p).margin
        cont = _highs_value(p, relax=False)
        binary = _highs_value(p, relax=False, binary_assignment=True)
        assert cont == pytest.approx(best, abs=RAW), name
        assert binary == pytest.approx(best, abs=RAW), name
        lp_cont = _highs_value(p, relax=True)
        lp_binary = _highs_value(p, relax=True, binary_assignment=True)
        assert lp_cont == pytest.approx(lp_binary, abs=1e-9)


def test_q1_relaxation_is_weak_where_the_cover_is_exact():
    # k = 1 of n orthogonal columns: every set has margin 0, the assignment LP reaches 1/n
    n = 4
    p = SelectionProblem.from_table(np.eye(n), 1, metric="q1")
    assert _highs_value(p, relax=True) == pytest.approx(1.0 / n, abs=1e-9)
    assert brute_force(p).margin == 0.0


# -- errors ----------------------------------------------------------------------------
@pytest.mark.parametrize("build", [to_cvxpy, to_pyomo])
def test_model_argument_errors(build):
    with pytest.raises(TypeError, match="`problem` must be a SelectionProblem, got ndarray"):
        build(np.eye(2))
    with pytest.raises(TypeError, match="`relax` must be True or False"):
        build(TINY, relax="no")


def test_missing_cvxpy_says_what_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "cvxpy", None)
    with pytest.raises(ImportError, match=r"needs cvxpy: `pip install cvxpy`"):
        to_cvxpy(TINY)


def test_missing_pyomo_says_what_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "pyomo.environ", None)
    with pytest.raises(ImportError, match=r"needs pyomo: `pip install pyomo highspy`"):
        to_pyomo(TINY)


def test_pyomo_log_filter_drops_the_records_of_a_build_stopped_on_purpose():
    """Pyomo logs a rule that raises as an ERROR; for the guard's own stops (its exception's
    words, whatever they are now) the filter drops the record, and keeps any other error."""
    import logging

    from milpgrasp.modeling.pyomo_model import _drop_stopped_builds
    from milpgrasp.solvers._highs import BuildCancelled, Stopped

    def record(exc):
        return logging.makeLogRecord({"name": "pyomo.core", "levelno": logging.ERROR,
                                      "msg": f"Rule failed when generating expression for Constraint link with "
                                             f"index (405, 0): {type(exc).__name__}: {exc}"})

    for status in (Status.TIME_LIMIT, Status.NODE_LIMIT, Status.INTERRUPTED):
        assert not _drop_stopped_builds(record(Stopped(status))), status
    assert not _drop_stopped_builds(record(BuildCancelled()))
    assert _drop_stopped_builds(record(ValueError("a real error in a rule")))
