"""The benchmark's Gurobi column (benchmarks/_gurobi.py) against brute force: the rows beyond
the model's are lazy constraints, so a wrong callback would show as a set above the optimum."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

pytest.importorskip("gurobipy")

from benchmarks import _gurobi  # noqa: E402

if _gurobi.unavailable() is not None:  # pragma: no cover - a licence that refuses
    pytest.skip(_gurobi.unavailable(), allow_module_level=True)


@pytest.mark.parametrize("max_rows", [1, 6, 40])
def test_gurobi_with_lazy_rows_agrees_with_brute_force(max_rows):
    from milpgrasp import SelectionProblem, solve

    rng = np.random.default_rng(3)
    problem = SelectionProblem.from_table(rng.random((40, 9)) - 0.35, 3, offset=rng.random(40) * 0.1)
    brute = solve(problem, "brute")
    # start from the worst set (so the lazy rows must cut off Gurobi's own better-looking sets)
    res = _gurobi.solve_gurobi(problem, time_limit=30.0, rel_gap=0.0, max_rows=max_rows, start=[0, 1, 2])
    assert res["status"] == "optimal"
    assert res["margin"] == pytest.approx(brute.margin, abs=1e-9)
    assert res["margin"] == pytest.approx(problem.margin(res["selected"]), abs=0)
    assert res["bound"] >= brute.margin - 1e-7
    assert res["rows"] >= max_rows and (max_rows == 40 or res["lazy_rows"] > 0)


def test_gurobi_refuses_a_q1_table():
    from milpgrasp import SelectionProblem

    problem = SelectionProblem.from_table(np.ones((4, 5)), 2, metric="q1")
    with pytest.raises(ValueError, match="`problem` must be a Q∞ table"):
        _gurobi.solve_gurobi(problem, time_limit=1.0)
