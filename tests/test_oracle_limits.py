"""The friction oracle under limits and thresholds: its cheap per-contact bound, its anytime lower
end, and the thresholded separation of cone and pyramid sets.

* :func:`milpgrasp.oracle.bounds._contact_bound` and :func:`~milpgrasp.oracle.bounds._floor_over_cell`
  against dense sampling of random cells (never above the sampled minimum);
* a time limit is held (generously: no timing asserts beyond a limit check) and leaves a finite,
  certified lower end (below a dense-sampled upper bound), with the warning and the message;
* :func:`milpgrasp.oracle.separation.separate` on cones and on pyramids too many for the scan: its
  bracket contains the full oracle's, and an early stop is flagged as the contract says.
"""

import warnings

import numpy as np
import pytest

from milpgrasp import SelectionProblem, load_object, sample_contacts
from milpgrasp.friction import Coulomb, Frictionless, PyramidFriction, SoftFinger
from milpgrasp.oracle import OracleLimitWarning, set_true_quality, true_quality
from milpgrasp.oracle.bounds import _cell_batch_geometry, _contact_bound, _floor_over_cell
from milpgrasp.oracle.separation import separate
from milpgrasp.oracle.sets import _make_sets


def _unit(x):
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def _cells_on_a_face(rng, n, dim, width):
    """`n` random boxes of the given width in the face coordinates, as bisection makes them
    (inside ``[-1, 1]``, on one side of 0 per coordinate unless they span it)."""
    level = int(round(np.log2(2.0 / width)))
    size = 2.0 / 2 ** level
    lo = -1.0 + size * rng.integers(0, 2 ** level, size=(n, dim - 1))
    return lo, lo + size


def _inside(rng, lo, hi, axis, sign, n):
    """Unit directions of a cell: uniform in its box, and its corners."""
    d1 = lo.size
    u = rng.uniform(lo, hi, size=(n, d1))
    corners = lo + (hi - lo) * np.array(np.meshgrid(*[[0.0, 1.0]] * d1)).reshape(d1, -1).T
    u = np.vstack([u, corners])
    y = np.empty((u.shape[0], d1 + 1))
    y[:, axis] = sign
    y[:, [b for b in range(d1 + 1) if b != axis]] = u
    return _unit(y)


MODELS = [("coulomb", Coulomb(0.5), 3), ("soft", SoftFinger(0.5, 0.2), 4), ("pyramid", PyramidFriction(0.5, 6), 3),
          ("frictionless", Frictionless(), 1)]


@pytest.mark.parametrize("metric", ["qinf", "q1"])
@pytest.mark.parametrize("name, model, m", MODELS, ids=[m[0] for m in MODELS])
def test_the_contact_bound_never_exceeds_dense_sampling(name, model, m, metric):
    rng = np.random.default_rng(len(name) + len(metric))
    dim, k = 6, 5
    bases = rng.normal(size=(k, dim, m))
    if m == 1:
        bases = bases[:, :, 0]
    center = 0.1 * rng.normal(size=dim)
    sets = _make_sets(bases if m > 1 else bases[:, :, None], model, center, metric)
    checked = positive = 0
    for width in (1.0, 0.5, 0.125, 0.03125):
        axis, sign = int(rng.integers(dim)), float(rng.choice([-1.0, 1.0]))
        lo, hi = _cells_on_a_face(rng, 12, dim, width)
        centre, cdirs, cnorm = _cell_batch_geometry(axis, sign, lo, hi)
        bound = _contact_bound(sets, centre, cdirs, cnorm)
        for i in range(lo.shape[0]):
            sampled = float(sets.phi(_inside(rng, lo[i], hi[i], axis, sign, 1500)).min())
            assert bound[i] <= sampled + 1e-12, (width, i, bound[i], sampled)
            checked += 1
            positive += bound[i] > 0.0
    assert checked == 48 and positive  # the bound says something on the narrow cells


def test_the_floor_of_a_linear_function_over_a_cell():
    rng = np.random.default_rng(3)
    axis, sign = 2, -1.0
    lo, hi = _cells_on_a_face(rng, 20, 4, 0.5)
    centre, cdirs, cnorm = _cell_batch_geometry(axis, sign, lo, hi)
    unit = cdirs / cnorm[:, :, None]
    cos_max = np.einsum("ncd,nd->nc", unit, centre).min(axis=1)
    for i in range(20):
        x = rng.normal(size=4) + (2.0 * centre[i] if i % 2 else 0.0)  # some positive on the whole cell
        floor = float(_floor_over_cell(unit[i] @ x, cos_max[i]))
        y = _inside(rng, lo[i], hi[i], axis, sign, 4000)
        least = float((y @ x).min())
        assert floor <= least + 1e-12
        if (unit[i] @ x).min() >= 0.0:  # exact where positive: attained at a corner
            assert floor == pytest.approx(least, abs=1e-12)


def _cone_case(seed=4, k=4):
    rng = np.random.default_rng(seed)
    bases = rng.normal(size=(k, 6, 3))
    gens = PyramidFriction(0.5, 8).generators(bases)
    center = 0.3 * (gens.mean(axis=1) * gens.shape[1] / (gens.shape[1] + 1)).sum(axis=0)
    return rng, bases, center


def test_a_time_limit_holds_and_leaves_a_certified_lower_end():
    rng, bases, center = _cone_case()
    with pytest.warns(OracleLimitWarning, match=r"effort limit reached \(time limit\)"):
        # (0.01 s: the compiled cell loop brackets this set in about 0.05 s)
        t = set_true_quality(bases, "qinf", friction=Coulomb(0.5), center=center, time_limit=0.01)
    assert t.limited and not t.exact and "effort limit reached (time limit)" in t.message
    assert t.wall_time <= 0.01 * 1.1 + 0.5  # generous: a shared machine
    assert np.isfinite(t.lower) and t.lower <= t.upper
    assert t.quality == max(t.lower, 0.0) == float(t) and t.quality_upper == max(t.upper, 0.0)
    # certified: never above a dense-sampled upper bound of the true minimum
    dirs = np.vstack([_unit(rng.normal(size=(100_000, 6))), _unit(t.directions[0] + 0.02 * rng.normal(size=(20_000, 6)))])
    table = Coulomb(0.5).support(bases, dirs)
    assert t.lower <= float((table.sum(axis=1) - dirs @ center).min()) + 1e-12
    full = set_true_quality(bases, "qinf", friction=Coulomb(0.5), center=center)
    assert t.lower <= full.upper + 1e-12 and full.lower <= t.upper + 1e-12


@pytest.fixture(scope="module")
def cone_problem():
    contacts = sample_contacts(load_object("gun"), 30, rng=0)
    return SelectionProblem.from_contacts(contacts, 4, friction=Coulomb(0.5), resolution=2)


def _weakest_row(p, sel):
    values = p.values(sel)
    j = int(np.argmin(values))
    return float(values[j]), p.geometry.directions[j]


def test_separate_serves_cones(cone_problem):
    p = cone_problem
    rng = np.random.default_rng(1)
    checked = 0
    for _ in range(40):
        sel = np.sort(rng.choice(p.n_candidates, p.k, replace=False))
        full = true_quality(p, sel, warn=False)
        if full.method == "projection":
            continue
        if checked == 2:
            break
        threshold, y = _weakest_row(p, sel)
        got = separate(p, sel, threshold=threshold, direction=y, count=3)
        assert got.method == "cells" and not got.limited
        # both brackets contain the truth, and this one is as tight as requested
        assert got.lower <= full.upper + 1e-12 and full.lower <= got.upper + 1e-12
        assert got.upper - got.lower <= 1e-3 * got.upper
        assert got.upper <= threshold + 1e-12 and 1 <= got.directions.shape[0] <= 3
        # an incumbent the set cannot beat: it stops early, flagged, with a direction below the stop
        early = separate(p, sel, threshold=threshold, direction=y, stop_below=full.upper * 1.2, count=1)
        assert not early.exact and early.lower == -np.inf and "stopped early" in early.message
        assert full.lower - 1e-12 <= early.upper <= full.upper * 1.2 + 1e-12
        phi = p.with_directions(early.directions).values(sel)[p.n_directions:]
        assert phi[0] == pytest.approx(early.upper, abs=1e-9)
        checked += 1
    assert checked >= 2


def test_separate_serves_pyramids_too_many_for_the_scan():
    contacts = sample_contacts(load_object("gun"), 30, rng=2)
    p = SelectionProblem.from_contacts(contacts, 6, friction=PyramidFriction(0.5, 8), resolution=2)
    rng = np.random.default_rng(5)
    for _ in range(8):
        sel = np.sort(rng.choice(p.n_candidates, p.k, replace=False))
        full = true_quality(p, sel, warn=False)
        if full.method != "cells":
            continue
        threshold, y = _weakest_row(p, sel)
        with warnings.catch_warnings():
            warnings.simplefilter("error", OracleLimitWarning)
            got = separate(p, sel, threshold=threshold, direction=y, count=2)
        assert got.exact and got.margin == pytest.approx(full.margin, abs=1e-8)
        return
    pytest.skip("no random set needed the cell search")


def test_the_limits_benchmark_prints_its_table(monkeypatch, capsys):
    from benchmarks import friction_oracle

    monkeypatch.setattr(friction_oracle, "FRICTIONS", friction_oracle.FRICTIONS[1:2])  # coulomb 0.5
    monkeypatch.setattr(friction_oracle, "LIMITS", (0.05,))
    friction_oracle.main(["--limits", "--models=gun", "--k=3", "--no-write"])
    out = capsys.readouterr().out
    body = out[out.index("Target (issue 25)"):]
    assert "| 0.05 | coulomb 0.5 | 1 |" in body
