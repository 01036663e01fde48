"""SelectionResult: JSON round trip, repr, and the one convergence test."""

import json

import numpy as np
import pytest

import milpgrasp as mg
from milpgrasp.result import gap_closed, relative_gap
from milpgrasp.solvers import DEFAULT_METHOD, method_info, method_options


def _table_problem(k=2):
    rng = np.random.default_rng(3)
    return mg.SelectionProblem.from_table(rng.random((12, 6)), k, offset=0.1 * rng.random(12))


@pytest.mark.parametrize("method", ["saturate", "brute", "milp", "random"])
def test_json_round_trip(method):
    res = mg.solve(_table_problem(), method)
    text = json.dumps(res.to_dict(), allow_nan=False)
    back = mg.SelectionResult.from_dict(json.loads(text))
    assert back == res
    assert back.status is res.status
    np.testing.assert_array_equal(back.selected, res.selected)
    assert back.gap == res.gap  # inf survives as null -> inf


def test_heuristic_gap_is_none_in_repr_and_json():
    res = mg.solve(_table_problem(), "saturate")
    assert res.bound is None and res.gap == float("inf")
    assert res.to_dict()["gap"] is None
    assert "gap=None" in repr(res)


def test_repr_shows_selected():
    res = mg.solve(_table_problem(), "brute")
    assert f"selected={res.selected.tolist()}" in repr(res)


def test_from_dict_errors():
    with pytest.raises(TypeError, match="`data` must be a dict"):
        mg.SelectionResult.from_dict([1, 2])
    with pytest.raises(ValueError, match="lacks the key"):
        mg.SelectionResult.from_dict({"selected": [0]})
    good = mg.solve(_table_problem(), "brute").to_dict()
    with pytest.raises(ValueError, match=r"`data\['status'\]` must be one of"):
        mg.SelectionResult.from_dict({**good, "status": "done"})


def test_one_default_method():
    p = _table_problem()
    assert DEFAULT_METHOD == "saturate+polish"
    assert mg.solve(p).method == mg.solve(p, DEFAULT_METHOD).method


def test_polish_is_refused_for_exact_methods_before_solving():
    with pytest.raises(ValueError, match="`polish` applies to heuristic methods only"):
        mg.solve(_table_problem(), "milp", polish=True)
    with pytest.raises(TypeError, match="`polish` must be True or False"):
        mg.solve(_table_problem(), "saturate", polish="yes")


def test_registry_capabilities():
    assert method_info("cover").metrics == ("q1",)
    assert method_info("bnb").exact and not method_info("greedy").exact
    assert "polish" in method_options("greedy") and "polish" not in method_options("milp")
    with pytest.raises(ValueError, match="`method` must be one of"):
        method_options("gurobi")


@pytest.mark.parametrize(
    "incumbent, bound, rel, abs_, closed",
    [
        (1.0, 1.0, 0.0, 0.0, True),
        (1.0, 1.0 + 5e-11, 0.0, 0.0, True),  # equal up to rounding
        (1.0, 1.01, 0.0, 0.0, False),
        (1.0, 1.01, 0.0, 0.011, True),
        (1.0, 1.01, 0.01, 0.0, True),
        (1.0, None, 1.0, 1.0, False),
    ],
)
def test_gap_closed(incumbent, bound, rel, abs_, closed):
    assert gap_closed(incumbent, bound, rel, abs_) is closed
    if bound is not None:
        assert relative_gap(incumbent, bound) >= 0


def test_quality_report_on_a_problem_says_what_to_call():
    p = _table_problem()
    with pytest.raises(TypeError, match="got a SelectionProblem"):
        mg.quality_report(p, [0, 1])


def test_an_effort_limited_cone_bracket_is_finite_and_contains_the_truth():
    # with no effort at all the oracle has only its floor -|x_c| (every support is >= 0)
    import milpgrasp as mg

    contacts = mg.sample_contacts(mg.load_object("brain"), 30, rng=0)
    p = mg.SelectionProblem.from_contacts(contacts, k=5, friction=mg.Coulomb(0.5), gravity=2.0, resolution=2)
    sel = [0, 5, 11, 17, 23]
    with pytest.warns(mg.OracleLimitWarning, match="effort limit reached"):
        quick = mg.true_quality(p, sel, time_limit=0.0)
    assert quick.limited and quick.quality == max(quick.lower, 0.0)
    assert np.isfinite(quick.lower) and quick.lower <= quick.upper <= p.margin(sel) + 1e-12
    longer = mg.true_quality(p, sel, time_limit=5.0)
    assert longer.lower >= quick.lower - 1e-9 and longer.upper <= quick.upper + 1e-9
    assert longer.lower <= quick.upper + 1e-9 and quick.lower <= longer.upper + 1e-9


def test_the_report_of_an_interrupted_solve_waits_for_the_oracle_briefly():
    """Ctrl-C returns promptly: the oracle gets 0.3 s for an interrupted solve's set.

    The set is one a bnb interrupted 1.2 ms in reported (brain, 14 contacts, Q1, k = 4):
    its exact true quality takes about 2 s, most of it in one cell's facet enumeration,
    which now stops at the deadline and leaves the cell open.
    """
    import time

    from test_bnb_faults import SMALL

    from milpgrasp.result import Status
    from milpgrasp.report import make_result

    problem = dict(SMALL)["brain-14-k4-q1"]
    sel = [2, 6, 9, 12]
    t0 = time.perf_counter()
    quick = make_result(problem, sel, method="bnb", status=Status.INTERRUPTED, start_time=t0)
    quick_seconds = time.perf_counter() - t0
    t0 = time.perf_counter()
    full = make_result(problem, sel, method="bnb", status=Status.TIME_LIMIT, start_time=t0)
    full_seconds = time.perf_counter() - t0
    assert quick_seconds < 1.0, quick_seconds
    assert full.exact and full_seconds > quick_seconds
    # the quick bracket holds the exact value
    assert quick.margin <= full.margin + 1e-9 and full.margin <= quick.margin_upper + 1e-9


def test_from_dict_refuses_a_nan_or_negative_time_count_or_history():
    """A NaN or negative `wall_time`, a `nodes` of -1 or 1.5 and a NaN in `history` are refused by name, as
    the guarantees say (they were taken as they were)."""
    import json

    problem = mg.SelectionProblem.from_table(np.eye(3), 2)
    doc = json.loads(json.dumps(mg.solve(problem, "bnb").to_dict()))
    assert doc["history"]
    for key, bad, said in (("wall_time", float("nan"), "NaN"), ("wall_time", -1.0, "seconds >= 0"),
                           ("nodes", -1, "non-negative integer"), ("nodes", 1.5, "non-negative integer"),
                           ("history", [[0.0, float("nan"), None]], "NaN")):
        with pytest.raises(ValueError, match=rf"`data\['{key}'\]`.*{said}"):
            mg.SelectionResult.from_dict({**doc, key: bad})
