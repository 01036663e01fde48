"""The compiled fast paths of the true metric against their reference paths.

* the compiled facet scan (:mod:`milpgrasp.oracle.kernels`) against the numpy enumeration it
  replaces for large sets, and against an SVD per subset;
* the thresholded separation of the lazy-row loop (:func:`milpgrasp.oracle.separation.separate`)
  against the exact oracle: its bracket always contains the truth, and it is the truth
  whenever the scan completes;
* the compiled swap evaluation of the polish against the numpy one (same sets, same swaps).
"""

import itertools
import math

import numpy as np
import pytest

from milpgrasp import SelectionProblem, load_object, sample_contacts
from milpgrasp.friction import Frictionless, PyramidFriction
from milpgrasp.oracle import set_true_quality, true_quality
from milpgrasp.oracle.facets import _facets
from milpgrasp.oracle.separation import separate
from milpgrasp.oracle.result import _Best
from milpgrasp.oracle.sets import _make_sets
from milpgrasp.solvers.polish import polish_indices

TOL = 1e-9


def _scan(sets, compiled, count=4):
    best = _Best(count)
    n = _facets(sets, best, compiled=compiled)
    return best, n


def _random_sets(rng, dim, k, friction=None, center_scale=0.2):
    if friction is None:
        bases = rng.normal(size=(k, dim, 1))
        friction = Frictionless()
    else:
        bases = rng.normal(size=(k, dim, 3 if dim == 6 else 2))
    return _make_sets(bases, friction, center_scale * rng.normal(size=dim), "qinf")


# With the centre outside the set the minimum over the sphere need not be at a facet normal
# (the projection decides, :mod:`milpgrasp.oracle.projection`), and a nearly dependent subset's
# normal, which the numpy path keeps and the compiled one skips, may then be lower than every
# facet: the two are compared exactly only when the centre is inside (a positive minimum).


@pytest.mark.parametrize("dim", [3, 4, 6])
def test_compiled_scan_equals_the_numpy_enumeration(dim):
    rng = np.random.default_rng(dim)
    for trial in range(40):
        k = int(rng.integers(dim - 1, 12))
        sets = _random_sets(rng, dim, k, center_scale=float(rng.choice([0.0, 0.2, 1.0])))
        ref, n_ref = _scan(sets, False)
        fast, n_fast = _scan(sets, True)
        assert n_fast == n_ref, trial  # the same normals (random generators: no dependent subsets)
        # random generators: every subset is independent, so even outside the lowest values agree
        np.testing.assert_allclose(fast.values, ref.values, rtol=0, atol=TOL * max(1.0, abs(ref.value)))


def test_compiled_scan_on_pyramids_equals_the_numpy_enumeration():
    rng = np.random.default_rng(7)
    inside = 0
    for trial in range(16):
        k = int(rng.integers(2, 5))
        sets = _random_sets(rng, 6, k, friction=PyramidFriction(0.5, 4), center_scale=0.0)
        sets.center[:] = 0.3 * sets.verts.mean(axis=1).sum(axis=0)  # inside: a fraction of the centroids
        ref, _ = _scan(sets, False)
        fast, _ = _scan(sets, True)
        assert fast.value >= ref.value - TOL * max(1.0, abs(ref.value)), trial  # never below a facet
        if ref.value > 0:
            inside += 1
            assert abs(fast.value - ref.value) <= TOL * max(1.0, abs(ref.value)), trial
    assert inside >= 8


def test_compiled_scan_with_dependent_and_repeated_generators():
    """Repeated, parallel and coplanar generators: dependent subsets are skipped, the minimum stays."""
    rng = np.random.default_rng(11)
    for trial in range(20):
        base = rng.normal(size=(7, 6))
        gens = np.vstack([base, base[:2], 2.5 * base[2:3], base[0] + base[1], base[3] - 0.5 * base[4]])
        sets = _make_sets(gens[:, :, None], Frictionless(), 0.3 * np.maximum(gens, 0.0).sum(axis=0), "qinf")
        ref, _ = _scan(sets, False)
        fast, _ = _scan(sets, True)
        assert fast.value >= ref.value - TOL * max(1.0, abs(ref.value)), trial
        if ref.value > 0:
            assert abs(fast.value - ref.value) <= TOL * max(1.0, abs(ref.value)), trial


def test_compiled_scan_equals_an_svd_per_subset():
    rng = np.random.default_rng(3)
    for trial in range(10):
        gens = rng.normal(size=(10, 6))
        center = 0.3 * rng.normal(size=6)
        brute = np.inf
        for subset in itertools.combinations(range(10), 5):
            _, s, vt = np.linalg.svd(gens[list(subset)], full_matrices=True)
            if s[-1] <= 1e-12 * s[0]:
                continue
            for y in (vt[-1], -vt[-1]):
                brute = min(brute, float(np.maximum(gens @ y, 0.0).sum() - y @ center))
        fast, _ = _scan(_make_sets(gens[:, :, None], Frictionless(), center, "qinf"), True)
        assert abs(fast.value - brute) <= TOL * max(1.0, abs(brute)), trial


def test_the_oracle_uses_the_compiled_scan_for_large_sets_and_agrees():
    rng = np.random.default_rng(5)
    gens = rng.normal(size=(22, 6))  # C(22, 5) = 26,334 subsets: compiled
    center = 0.5 * rng.normal(size=6)
    t = set_true_quality(gens, center=center)
    assert t.exact and t.method == "facets"
    ref, _ = _scan(_make_sets(gens[:, :, None], Frictionless(), center, "qinf"), False)
    assert abs(t.margin - ref.value) <= TOL * max(1.0, abs(ref.value))


@pytest.fixture(scope="module")
def gun_problem():
    contacts = sample_contacts(load_object("gun"), 60, rng=0)
    return SelectionProblem.from_contacts(contacts, 22, resolution=2)


def test_separation_brackets_the_truth_and_is_exact_when_complete(gun_problem):
    """Random sets (and polished ones, whose table value is near the truth), several stops:
    ``lower <= truth <= upper`` always; equal to the truth when the scan completed."""
    p = gun_problem
    rng = np.random.default_rng(0)
    sets = [np.sort(rng.choice(p.n_candidates, p.k, replace=False)) for _ in range(6)]
    sets += [polish_indices(p, s)[0] for s in sets[:3]]
    checked_complete = checked_early = 0
    for sel in sets:
        truth = true_quality(p, sel)
        assert truth.exact
        values = p.values(sel)
        j = int(np.argmin(values))
        for stop in (-np.inf, truth.margin - 0.1, truth.margin + 0.1, np.inf):
            got = separate(p, sel, threshold=float(values[j]), direction=p.geometry.directions[j], stop_below=stop)
            slack = TOL * max(1.0, abs(truth.margin))
            assert got.lower <= truth.margin + slack
            assert got.upper >= truth.margin - slack
            if got.exact:
                checked_complete += 1
                assert abs(got.margin - truth.margin) <= slack
                assert got.lower >= truth.margin - 1.01 * slack
            else:
                checked_early += 1
                assert got.upper <= stop + slack  # it stopped because the set cannot beat `stop`
            # every direction handed out as a row is at or below the threshold
            phi = p.with_directions(got.directions).values(sel)[p.n_directions:]
            assert np.all(phi <= values[j] + slack)
    assert checked_complete and checked_early


def test_separation_falls_back_to_the_oracle_when_the_centre_is_outside():
    rng = np.random.default_rng(2)
    contacts = sample_contacts(load_object("gun"), 60, rng=1)
    p = SelectionProblem.from_contacts(contacts, 22, resolution=2)
    sel = np.sort(rng.choice(p.n_candidates, 22, replace=False))
    far = np.ones(p.geometry.dim)  # a direction with a (probably) high value: threshold above the truth
    far /= np.linalg.norm(far)
    truth = true_quality(p, sel)
    got = separate(p, sel, threshold=10.0 * max(1.0, abs(truth.margin)), direction=far)
    assert got.exact and abs(got.margin - truth.margin) <= TOL * max(1.0, abs(truth.margin))


def _random_polish_case(rng, n_low, n_high, m_high, ties, levels):
    """A random table (with `ties`: entries rounded to `levels` steps, ties and plateaus)
    and a random start."""
    n = int(rng.integers(n_low, n_high))
    m = int(rng.integers(2, m_high))
    k = int(rng.integers(1, n))
    support = rng.random((m, n))
    if ties:
        support = np.round(levels * support) / levels
    p = SelectionProblem(support, k, offset=rng.random(m))
    return p, rng.choice(n, k, replace=False)


def test_compiled_polish_equals_the_numpy_polish():
    rng = np.random.default_rng(1)
    for trial in range(150):
        p, start = _random_polish_case(rng, 4, 30, 300, trial % 3 == 0, 4)
        include = start[:1] if trial % 4 == 1 else ()
        exclude = np.setdiff1d(np.arange(p.n_candidates), start)[:2] if trial % 5 == 2 else ()
        ref = polish_indices(p, start, include=include, exclude=exclude)
        fast = polish_indices(p, start, include=include, exclude=exclude, compiled=True)
        assert np.array_equal(ref[0], fast[0]) and ref[1] == fast[1], trial


def test_the_compiled_q1_polish_equals_the_numpy_polish(gun_problem):
    """A ``"q1"`` table's search compiled whole (local_search_max) takes the numpy loop's swaps, to the
    same set and count: ties (plateaus), k = 1, sets held in or out, tall tables and a real Q1 table."""
    rng = np.random.default_rng(21)
    for trial in range(150):
        p, start = _random_polish_case(rng, 4, 30, 400, trial % 2 == 0, 4)
        p = SelectionProblem(p.support, p.k, metric="q1", offset=p.offset)
        include = start[:1] if trial % 4 == 1 else ()
        exclude = np.setdiff1d(np.arange(p.n_candidates), start)[:2] if trial % 5 == 2 else ()
        ref = polish_indices(p, start, include=include, exclude=exclude)
        fast = polish_indices(p, start, include=include, exclude=exclude, compiled=True)
        assert np.array_equal(ref[0], fast[0]) and ref[1] == fast[1], trial
    q1 = SelectionProblem(gun_problem.support, gun_problem.k, metric="q1", offset=gun_problem.offset)
    for _ in range(3):
        start = rng.choice(q1.n_candidates, q1.k, replace=False)
        ref, fast = polish_indices(q1, start), polish_indices(q1, start, compiled=True)
        assert np.array_equal(ref[0], fast[0]) and ref[1] == fast[1] and q1.margin(fast[0]) >= q1.margin(start)


def test_compiled_polish_on_a_real_table(gun_problem):
    p = gun_problem
    rng = np.random.default_rng(4)
    for _ in range(3):
        start = rng.choice(p.n_candidates, p.k, replace=False)
        ref = polish_indices(p, start)
        fast = polish_indices(p, start, compiled=True)
        assert np.array_equal(ref[0], fast[0]) and ref[1] == fast[1]



def test_separation_of_small_sets_takes_the_compiled_scan_and_is_exact():
    """Below the oracle's compiled size (C(n, 5) < 3,000 edge subsets) the separation still scans
    compiled; with no stop it returns the exact value, and every row it gives is below the table."""
    from milpgrasp.oracle import facets

    contacts = sample_contacts(load_object("gun"), 40, rng=3)
    rng = np.random.default_rng(7)
    checked = 0
    for k in (7, 9, 11):
        p = SelectionProblem.from_contacts(contacts, k, resolution=2)
        for _ in range(4):
            # polished on the table: sets good enough to hold the centre inside (a positive value)
            sel = polish_indices(p, rng.choice(p.n_candidates, k, replace=False))[0]
            assert math.comb(k, 5) < facets._COMPILED_FROM
            truth = true_quality(p, sel)
            if truth.margin <= 0.01:
                continue  # the centre outside: the full oracle answers (tested elsewhere)
            values = p.values(sel)
            j = int(np.argmin(values))
            got = separate(p, sel, threshold=float(values[j]), direction=p.geometry.directions[j])
            assert got.method == "facets" and "abandoned early" in got.message
            assert got.exact and abs(got.margin - truth.margin) <= TOL * max(1.0, abs(truth.margin))
            phi = p.with_directions(got.directions).values(sel)[p.n_directions:]
            assert np.all(phi <= values[j] + TOL * max(1.0, abs(values[j])))
            checked += 1
    assert checked >= 4


def test_the_whole_compiled_search_equals_the_per_swap_compiled_search():
    """The compiled search runs whole (local_search) unless a callback needs the loop between
    swaps; both take the numpy loop's swaps, on tables with ties and tall tables alike."""
    rng = np.random.default_rng(11)
    for trial in range(60):
        p, start = _random_polish_case(rng, 5, 40, 700, trial % 2 == 0, 3)
        gains = []
        whole = polish_indices(p, start, compiled=True)
        per_swap = polish_indices(p, start, compiled=True, on_improve=gains.append)
        ref = polish_indices(p, start)
        assert np.array_equal(whole[0], per_swap[0]) and whole[1] == per_swap[1] == len(gains), trial
        assert np.array_equal(whole[0], ref[0]) and whole[1] == ref[1], trial
        assert p.margin(whole[0]) >= p.margin(start)


def test_a_known_scale_gives_the_same_polish_and_is_checked():
    rng = np.random.default_rng(12)
    support = np.round(3 * rng.random((400, 25)), 1)
    p = SelectionProblem(support, 6, offset=rng.random(400))
    start = rng.choice(25, 6, replace=False)
    scale = max(1.0, float(support.max()), -float(support.min()))
    assert np.array_equal(polish_indices(p, start, compiled=True, scale=scale)[0],
                          polish_indices(p, start, compiled=True)[0])
    with pytest.raises(ValueError, match="scale"):
        polish_indices(p, start, compiled=True, scale=0.5)
