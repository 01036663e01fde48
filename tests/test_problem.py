import numpy as np
import pytest

from milpgrasp import SelectionProblem, Status, solve, methods
from milpgrasp.result import relative_gap
from milpgrasp.report import make_result


def small():
    support = np.array([[1.0, 0.0, 0.5], [0.0, 1.0, 0.5], [0.2, 0.2, 0.9]])
    return support


def test_margin_qinf_and_q1_by_hand():
    p = SelectionProblem.from_table(small(), 2)
    assert p.margin([0, 1]) == pytest.approx(0.4)  # rows: 1, 1, 0.4
    assert p.values([0, 2]).tolist() == pytest.approx([1.5, 0.5, 1.1])
    q1 = SelectionProblem.from_table(small(), 2, metric="q1")
    assert q1.margin([0, 1]) == pytest.approx(0.2)
    assert q1.margin([1, 2]) == pytest.approx(0.5)


def test_offset_and_negative_margin_clipped_quality():
    p = SelectionProblem.from_table(small(), 1, offset=[2.0, 0.0, 0.0])
    assert p.margin([0]) == pytest.approx(-1.0)
    assert p.quality([0]) == 0.0


def test_tables_are_read_only_copies():
    s = small()
    p = SelectionProblem.from_table(s, 2)
    s[0, 0] = 99.0
    assert p.support[0, 0] == 1.0
    with pytest.raises(ValueError):
        p.support[0, 0] = 3.0


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(support=[[np.nan, 1.0]], k=1), "`support` must contain only finite"),
        (dict(support=[1.0, 2.0], k=1), "`support` must be a 2-D"),
        (dict(support=np.zeros((0, 3)), k=1), "at least one direction"),
        (dict(support=small(), k=0), "`k` must be >= 1"),
        (dict(support=small(), k=4), "`k` must be <= 3"),
        (dict(support=small(), k=1, metric="q2"), "`metric` must be one of"),
        (dict(support=small(), k=1, offset=[1.0, 2.0]), "`offset` must have shape"),
    ],
)
def test_from_table_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SelectionProblem.from_table(**kwargs)


def test_k_must_be_integer():
    with pytest.raises(TypeError, match="`k` must be an integer"):
        SelectionProblem.from_table(small(), 1.5)


@pytest.mark.parametrize(
    "selected, match",
    [([0, 0], "distinct"), ([0, 3], r"lie in \[0, 2\]"), ([0], "exactly k=2"), ([[0, 1]], "1-D")],
)
def test_check_selection(selected, match):
    p = SelectionProblem.from_table(small(), 2)
    with pytest.raises(ValueError, match=match):
        p.check_selection(selected)


def test_relative_gap_conventions():
    assert relative_gap(1.0, None) == float("inf")
    assert relative_gap(1.0, 1.0) == 0.0
    assert relative_gap(0.0, 0.0) == 0.0
    assert relative_gap(1.0, 2.0) == pytest.approx(0.5)
    assert relative_gap(-2.0, -1.0) == pytest.approx(0.5)


def test_make_result_re_evaluates_and_rejects_invalid_bounds():
    import time

    p = SelectionProblem.from_table(small(), 2)
    r = make_result(p, [1, 0], method="x", status=Status.OPTIMAL, bound=0.4 + 1e-12, start_time=time.perf_counter())
    assert r.selected.tolist() == [0, 1]
    assert r.margin == pytest.approx(0.4) and r.bound >= r.margin and r.gap < 1e-9
    with pytest.raises(RuntimeError, match="below the re-evaluated margin"):
        make_result(p, [0, 1], method="x", status=Status.OPTIMAL, bound=0.3, start_time=time.perf_counter())


def test_unknown_method_lists_valid_ones():
    p = SelectionProblem.from_table(small(), 2)
    with pytest.raises(ValueError, match="`method` must be one of 'saturate'"):
        solve(p, method="simplex")
    assert "bnb" in methods() and "saturate" in methods()


@pytest.mark.parametrize("name", ["support", "offset"])
def test_complex_tables_are_refused_naming_the_parameter(name):
    import warnings

    tables = {"support": small(), "offset": np.zeros(3)}
    tables[name] = tables[name] + 1j
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no ComplexWarning on the way to the error
        with pytest.raises(ValueError, match=f"`{name}` must be an array of real numbers, got complex"):
            SelectionProblem.from_table(tables["support"], 2, offset=tables["offset"])


def test_ragged_lists_are_refused_naming_the_parameter():
    """A ragged nested list gets the parameter's name, not numpy's own "inhomogeneous shape" alone."""
    import milpgrasp as mg

    with pytest.raises(ValueError, match="`support` must be an array of real numbers"):
        SelectionProblem([[1.0, 2.0], [3.0]], 1)
    with pytest.raises(ValueError, match="`offset` must be an array of real numbers"):
        SelectionProblem(np.ones((2, 2)), 1, offset=[[1.0], []])
    with pytest.raises(ValueError, match="`points` must be an array of real numbers"):
        mg.min_volume_ellipsoid([[0, 0], [1]])


@pytest.mark.parametrize("gravity", [1e300, (0.0, 0.0, -1e300), 1e160])
def test_from_contacts_refuses_an_overflowing_gravity(gravity):
    import warnings

    from milpgrasp.instances import problem_from_model

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # it was a numpy overflow warning, then a margin of -inf
        with pytest.raises(ValueError, match=r"`gravity` is too large"):
            problem_from_model("brain", k=3, n_candidates=12, resolution=2, gravity=gravity)
        problem = problem_from_model("brain", k=3, n_candidates=12, resolution=2, gravity=9.81)
    assert np.all(np.isfinite(problem.offset))


def test_with_directions_chains_and_branches_share_nothing_they_should_not():
    # the rows grow in shared buffers: a branch of the chain (appending to an older problem)
    # must copy, and every problem keeps exactly its own rows, read-only, through a pickle too
    import pickle

    from milpgrasp.instances import problem_from_model
    from milpgrasp.oracle import direction_rows

    p = problem_from_model("shark", k=5, resolution=2)
    rng = np.random.default_rng(0)
    a = p.with_directions(rng.normal(size=(3, 6)))
    b = a.with_directions(rng.normal(size=(2, 6)))
    c = a.with_directions(rng.normal(size=(4, 6)))  # a branch: must not overwrite b's rows
    e = b.with_directions(rng.normal(size=(1, 6)))
    n0 = p.n_directions
    assert [q.n_directions for q in (a, b, c, e)] == [n0 + 3, n0 + 5, n0 + 7, n0 + 6]
    for q in (a, b, c, e):
        assert not q.support.flags.writeable and not q.offset.flags.writeable
        assert np.array_equal(q.support[:n0], p.support)
        rows, offsets = direction_rows(p, q.geometry.directions[n0:])
        np.testing.assert_allclose(q.support[n0:], rows, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(q.offset[n0:], offsets, rtol=1e-12, atol=1e-12)
        assert q.geometry.directions.shape == (q.n_directions, 6)
    assert np.array_equal(b.support[: a.n_directions], a.support)
    assert np.array_equal(e.support[: b.n_directions], b.support)
    back = pickle.loads(pickle.dumps(e))
    assert np.array_equal(back.support, e.support) and not back.support.flags.writeable
    assert back.margin([0, 1, 2, 3, 4]) == e.margin([0, 1, 2, 3, 4])
    more = back.with_directions(rng.normal(size=(2, 6)))  # an unpickled problem grows too
    assert np.array_equal(more.support[: e.n_directions], e.support)
