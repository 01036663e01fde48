"""The true-metric loop's cheap looks and oracle economy with friction (solvers/lazy.py, _probe.py).

Independent references: the oracle's certified brackets (no direction a look finds may lie
below a certified lower end; a look's rows must be the model's exact support values), the
NumPy descent against the compiled one, and dense random sampling.
"""

import itertools
import math
import time

import numpy as np
import pytest

import milpgrasp as mg
from milpgrasp.oracle import direction_rows, fast_cells, true_quality
from milpgrasp.oracle.separation import separate
from milpgrasp.solvers import _probe, lazy
from milpgrasp.tolerances import TOL

FRICTIONS = {
    "coulomb": lambda: mg.Coulomb(0.5),
    "soft": lambda: mg.SoftFinger(0.5, 0.1),
    "pyramid": lambda: mg.PyramidFriction(0.5, 4),
}


def _spatial(friction, k=3, n=10, metric="qinf"):
    return mg.problem_from_model("gun", k=k, n_candidates=n, friction=friction, resolution=2, seed=1, metric=metric)


def _grid_best(problem):
    """The grid optimum (brute force on the table): a force-closure set the grid over-estimates."""
    return np.array(max(itertools.combinations(range(problem.n_candidates), problem.k), key=problem.margin))


@pytest.mark.parametrize("metric", ["qinf", "q1"])
@pytest.mark.parametrize("name", list(FRICTIONS))
def test_the_compiled_descent_follows_the_numpy_one(name, metric):
    problem = _spatial(FRICTIONS[name](), metric=metric)
    model = _probe.SetModel(problem.geometry, _grid_best(problem), metric)
    starts = np.random.default_rng(3).standard_normal((16, problem.geometry.dim))
    d0, f0 = _probe.descend(model, starts.copy(), steps=20, compiled=False)
    d1, f1 = _probe.descend(model, starts.copy(), steps=20, compiled=True)
    np.testing.assert_allclose(f1, f0, rtol=0, atol=1e-8)
    np.testing.assert_allclose(d1, d0, rtol=0, atol=1e-6)
    # the closed-form value is the model's support function, the one the table rows use
    np.testing.assert_allclose(f1, model.phi(d1), rtol=0, atol=1e-10)
    assert np.all(f1 <= model.phi(starts / np.linalg.norm(starts, axis=1, keepdims=True)) + 1e-12)  # a descent


def test_the_compiled_descent_takes_one_specialisation_whatever_its_arrays_writability():
    """numba compiles (and caches) one specialisation per array type, read-only or not: the warm
    (milpgrasp.solvers._warm.probe) passes writable arrays where a solve's model holds the
    geometry's read-only centre, so the first solve after a warm compiled the descent again
    (2.5 s). Every call now passes the one kind (_probe._descend_compiled)."""
    from types import SimpleNamespace

    from milpgrasp.solvers import _probe_kernel

    problem = _spatial(FRICTIONS["coulomb"]())
    model = _probe.SetModel(problem.geometry, _grid_best(problem), "qinf")
    assert not model.center.flags.writeable  # (the geometry's arrays are read-only)
    starts = np.random.default_rng(3).standard_normal((4, problem.geometry.dim))
    d0, f0 = _probe.descend(model, starts.copy(), steps=5, compiled=True)
    copy = SimpleNamespace(**{n: getattr(model, n) for n in ("gens", "bases", "scales", "metric")},
                           flat=np.array(model.flat), center=np.array(model.center))  # writable copies
    d1, f1 = _probe._descend_compiled(copy, starts.copy(), 5)
    np.testing.assert_array_equal(f1, f0)
    assert len(_probe_kernel.descend.signatures) == 1, _probe_kernel.descend.signatures


@pytest.mark.parametrize("name", list(FRICTIONS))
def test_the_deep_look_finds_valid_cuts_never_below_the_certified_value(name):
    problem = _spatial(FRICTIONS[name]())
    geo = problem.geometry
    sel = _grid_best(problem)
    values = problem.values(sel)
    margin = float(values.min())
    truth = true_quality(problem, sel)
    assert truth.upper < margin - 1e-6  # the coarse grid over-estimates the set: there is a cut to find
    dirs = _probe.violated_directions(geo, problem.metric, sel, geo.directions, values, count=8,
                                      n_starts=_probe.DEEP_STARTS, steps=_probe.DEEP_STEPS,
                                      random_starts=_probe.DEEP_RANDOM, rng=np.random.default_rng(0))
    assert dirs is not None and 1 <= len(dirs) <= 8
    support, offset = direction_rows(problem, dirs)
    row_values = support[:, sel].sum(axis=1) - offset
    assert np.all(row_values < margin - TOL.bound * max(1.0, abs(margin)))  # each a valid cut of the set
    assert np.all(row_values >= truth.lower - 1e-9)  # and none below the certified lower end


def test_the_separator_spends_no_oracle_call_on_sets_that_cannot_matter(monkeypatch):
    """Inside an exact method's search: a set whose table value is at most the incumbent's certified
    lower end, and the converged incumbent itself, are answered without the oracle; a set
    above it gets rows that are the exact support values, each cutting it."""
    import milpgrasp.oracle as oracle
    import milpgrasp.oracle.separation as separation

    problem = _spatial(mg.Coulomb(0.5), k=3, n=10)
    loop = lazy._Loop(problem, time.perf_counter(), None)
    loop.heuristic(None, {}, polish=True, starts=lazy._saturate_starts({}))
    best, truth = loop.best
    assert loop.complete(truth)
    calls = []  # every bracket the oracle returned to the separator, in order

    def _recording(func):
        def wrapped(*args, **kwargs):
            out = func(*args, **kwargs)
            calls.append(out)
            return out
        return wrapped

    for module, name in ((oracle, "true_quality"), (separation, "separate")):
        monkeypatch.setattr(module, name, _recording(getattr(module, name)))
    separate = loop.separator()
    table = loop.current
    sets = sorted(itertools.combinations(range(problem.n_candidates), problem.k), key=table.margin)
    low = np.array(sets[0])
    assert table.margin(low) <= truth.lower
    assert separate(low) is None and separate(best) is None and not calls
    # a set above the incumbent on the table: rows that cut it (the exact support), or its value is in its bracket
    high = np.array(sets[-1])
    margin = table.margin(high)
    assert margin > truth.lower
    out = separate(high)
    if out is None:
        # converged: its table value lies in the bracket the separator was given (the upper end of a
        # bracket is not unique: a fresh call may close on a lower one, hence no comparison of ends)
        # (the oracle's last answer, else the loop's record of the set from its heuristic)
        if calls:
            upper, lower = calls[-1].upper, calls[-1].lower
        else:
            upper, lower = loop.known[tuple(int(i) for i in high)][:2]
        assert margin <= upper + TOL.bound * max(1.0, abs(upper))
        t = true_quality(problem, high)  # an independent bracket: both hold the true value
        assert lower <= t.upper + TOL.bound and t.lower <= upper + TOL.bound
    else:
        rows, offsets = out
        support, offset = direction_rows(problem, loop.current.geometry.directions[table.n_directions:])
        np.testing.assert_array_equal(rows, support)
        np.testing.assert_array_equal(offsets, offset)
        assert np.all(rows[:, high].sum(axis=1) - offsets < margin)


def test_a_look_cut_short_by_its_effort_limit_is_left_to_the_final_effort():
    problem = _spatial(mg.Coulomb(0.5), k=3, n=10)
    loop = lazy._Loop(problem, time.perf_counter(), None)
    sel = _grid_best(problem)
    short = true_quality(problem, sel, time_limit=1e-9, count=8, warn=False)
    assert short.limited
    loop.keep(sel, short)
    loop.current = loop.current.with_directions(short.directions)
    assert not loop.settled(sel) and loop.settled(sel, limited=True)
    # the final effort brackets it properly, and the lower end stays certified
    loop.settle(None)
    final = loop.best[1]
    assert loop.complete(final) and not final.limited
    sampled = np.random.default_rng(0).standard_normal((20_000, problem.geometry.dim))
    support, offset = direction_rows(problem, sampled)
    assert final.lower <= float((support[:, sel].sum(axis=1) - offset).min()) + 1e-9


@pytest.mark.parametrize("name", list(FRICTIONS))
def test_the_default_solve_with_friction_is_certified_and_below_a_dense_sample(name):
    problem = _spatial(FRICTIONS[name](), k=3, n=12)
    res = mg.solve(problem)
    assert res.objective == "true"
    assert res.margin_upper - res.margin <= lazy.REL_TOL * abs(res.margin_upper) + 1e-9
    sampled = np.random.default_rng(1).standard_normal((20_000, problem.geometry.dim))
    support, offset = direction_rows(problem, sampled)
    assert res.margin <= float((support[:, res.selected].sum(axis=1) - offset).min()) + 1e-9


def _true_optimum(problem):
    """Brute force over the true metric: the k-sets' certified brackets (the oracle), visited by
    decreasing value on a dense random sample of directions (an upper bound on the true value:
    its rows are exact supports) until that value is below the best certified lower end.
    ``(best lower, best upper, set)``: a set left out could not beat the best lower end."""
    dense = problem.with_directions(np.random.default_rng(0).standard_normal((20_000, problem.geometry.dim)))
    sets = sorted(itertools.combinations(range(problem.n_candidates), problem.k), key=dense.margin, reverse=True)
    best_lower, best_upper, best = -np.inf, -np.inf, None
    for sel in sets:
        if dense.margin(sel) < best_lower:
            break
        t = true_quality(problem, sel, rel_tol=1e-5)
        best_upper = max(best_upper, t.upper)
        if t.lower > best_lower:
            best_lower, best = t.lower, np.array(sel)
    return best_lower, best_upper, best


@pytest.mark.parametrize("name", ["coulomb", "pyramid"])
def test_bnb_proves_the_true_optimum_with_friction_against_brute_force(name):
    """The default exact method on the true metric (the direction search inside it, with the
    separator's cheap looks, deferred pyramid sets and the proof without a converged round):
    ``optimal``, its set's certified value within the gap of the brute-force optimum, and its
    bound never below that optimum's certified lower end (a wrong certificate would be)."""
    problem = mg.problem_from_model("gun", k=3, n_candidates=20, friction=FRICTIONS[name](), resolution=2, seed=1)
    lower, upper, best = _true_optimum(problem)
    res = mg.solve(problem, "bnb", time_limit=60)
    assert res.objective == "true" and res.status is mg.Status.OPTIMAL, res.message
    assert res.bound >= lower - 1e-9
    rel_gap = 1e-4  # the method's default
    assert res.bound - res.margin <= rel_gap * abs(res.bound) + TOL.bound * max(1.0, abs(res.bound)) + 1e-12
    # the proof: the true optimum (at least `lower`) is at most the bound, within the gap of the set's lower end
    assert res.margin >= lower - rel_gap * abs(lower) - TOL.bound * max(1.0, abs(lower)) - 1e-12, (res.selected, best)
    assert res.margin <= upper + 1e-9
    # the reported lower end is certified: an independent oracle call brackets the set above it
    t = true_quality(problem, res.selected, rel_tol=1e-5)
    assert res.margin <= t.upper + 1e-9


def test_a_grown_direction_table_keeps_the_rounding_slack_of_the_whole_table():
    """dsearch's tables grow by the separator's rows; their slack comes from the parts' maxima."""
    from milpgrasp.solvers.dsearch.search import Tables, rounding_slack

    rng = np.random.default_rng(4)
    rows, offset = rng.standard_normal((30, 7)), rng.standard_normal(30)
    tables = Tables(rows[:20], offset[:20], 3, "qinf")
    for lo, hi in ((20, 25), (25, 30)):
        tables = tables.grow(5.0 * rows[lo:hi], 3.0 * offset[lo:hi])  # larger entries: the slack grows
    whole = np.vstack([rows[:20], 5.0 * rows[20:]]), np.concatenate([offset[:20], 3.0 * offset[20:]])
    assert tables.slack == rounding_slack(*whole, 3)
    np.testing.assert_array_equal(tables.rows, whole[0])


def _short_loop(problem):
    """A loop as a heuristic solve with friction runs it (short looks: :meth:`_Loop.cut_level`)."""
    loop = lazy._Loop(problem, time.perf_counter(), None)
    loop.short_looks = True
    return loop


def test_a_short_look_cuts_a_set_the_table_overstates_without_certifying_it():
    """A heuristic's look with friction stops at a direction 1% below the set's table value: the
    rows it adds are the exact supports and cut the set that far, none below its certified lower
    end, and the set is left uncertified (no lower end); full looks (an exact method's start,
    frictionless problems) never stop there."""
    problem = _spatial(mg.Coulomb(0.5))
    sel = _grid_best(problem)
    margin = problem.margin(sel)
    truth = true_quality(problem, sel)
    assert truth.upper < margin * (1 - 2 * lazy._LOOK_CUT)  # the coarse grid overstates it by more than the cut
    loop = _short_loop(problem)
    cut = loop.cut_level(margin)
    assert cut == pytest.approx(margin * (1 - lazy._LOOK_CUT))
    assert not loop.look(sel, 5.0)
    upper, lower, exact, limited = loop.known[tuple(int(i) for i in sel)]
    assert lower == -np.inf and not exact and not limited and upper <= cut
    added = loop.current.geometry.directions[problem.n_directions:]
    support, offset = direction_rows(problem, added)
    np.testing.assert_array_equal(loop.current.support[problem.n_directions:], support)
    row_values = support[:, sel].sum(axis=1) - offset
    assert row_values.min() <= cut and np.all(row_values >= truth.lower - 1e-9)
    # the full looks
    assert lazy._Loop(problem, time.perf_counter(), None).cut_level(margin) == -np.inf
    frictionless = _spatial(mg.Frictionless())
    assert _short_loop(frictionless).cut_level(frictionless.margin(_grid_best(frictionless))) == -np.inf


def test_the_final_effort_certifies_the_best_upper_end_and_skips_sets_that_cannot_win():
    """`settle`: the incumbent and the effort-limited sets, highest upper end first; a set whose
    upper end is below the best certified lower end is not asked, nor a set a look only cut;
    the winner's bracket is certified (below a dense sample) to the loop's width."""
    problem = _spatial(mg.Coulomb(0.5))
    values = {s: problem.margin(s) for s in itertools.combinations(range(problem.n_candidates), problem.k)}
    ranked = sorted(values, key=values.get, reverse=True)
    best, second = np.array(ranked[0]), np.array(ranked[1])
    full_best = true_quality(problem, best)

    def stopped(sel):
        fast_cells.forget()  # a fresh search (the oracle resumes the kept search of a set asked again)
        return true_quality(problem, sel, time_limit=1e-9, count=8, warn=False)

    # the weak set: the highest-ranked one the limit stopped (a set without force closure may be
    # decided at once, by projection, before the limit is looked at) whose upper end is below the
    # best's certified lower end; its stopped bracket is the one kept
    tried = ((np.array(s), stopped(s)) for s in ranked[2:])
    weak, weak_stopped = next((sel, t) for sel, t in tried if t.limited and t.upper < full_best.lower)
    loop = _short_loop(problem)
    limited = {tuple(best): stopped(best), tuple(weak): weak_stopped}
    for sel in (best, weak):
        assert limited[tuple(sel)].limited
        loop.keep(sel, limited[tuple(sel)])
    assert limited[tuple(weak)].upper < full_best.lower  # the weak set cannot win once the best is certified
    # a set a look only cut (stopped early, no limit): its upper end may be above, it is not a rival
    j = int(np.argmin(problem.values(second)))
    cut_only = separate(problem, second, threshold=values[ranked[1]], direction=problem.geometry.directions[j],
                        stop_below=values[ranked[1]] * (1 - lazy._LOOK_CUT), count=8)
    assert cut_only.lower == -np.inf and not cut_only.limited and cut_only.upper > full_best.lower
    loop.keep(second, cut_only)
    asked = []
    truth = loop.truth
    loop.truth = lambda sel, *a, **kw: asked.append(tuple(int(i) for i in sel)) or truth(sel, *a, **kw)
    loop.settle(None)
    assert asked == [tuple(best)]
    sel, final = loop.best
    assert tuple(sel) == tuple(best) and loop.complete(final) and not final.limited
    sampled = np.random.default_rng(0).standard_normal((20_000, problem.geometry.dim))
    support, offset = direction_rows(problem, sampled)
    assert final.lower <= float((support[:, best].sum(axis=1) - offset).min()) + 1e-9


def _best_and_rival(problem):
    """The set best on `problem`'s table and a rival the table ranks above the best's certified
    value whose truth is below it, each with its full certified bracket."""
    values = {s: problem.margin(s) for s in itertools.combinations(range(problem.n_candidates), problem.k)}
    ranked = sorted(values, key=values.get, reverse=True)
    best = np.array(ranked[0])
    full_best = true_quality(problem, best)
    rival = next(np.array(s) for s in ranked[1:40] if values[s] > full_best.lower
                 and true_quality(problem, s).upper < full_best.lower)
    return best, full_best, rival, true_quality(problem, rival)


def test_the_final_effort_drops_a_rival_once_it_is_shown_below_the_certified_incumbent():
    """`settle` asks a rival whose upper end is above the certified incumbent only until a direction
    shows it at most that incumbent's lower end: the rival's record is then an upper end only
    (no certified lower end), and its full certified bracket (an independent oracle call) is
    indeed below the answer's certified lower end."""
    import dataclasses

    problem = _spatial(mg.Coulomb(0.5))
    best, full_best, rival, full_rival = _best_and_rival(problem)
    fast_cells.forget()  # the settle's looks are fresh searches (the oracle resumes the kept search of a set)

    def provisional(sel, truth):  # a valid, uncertified bracket: the table's value above, the floor below
        return dataclasses.replace(truth, upper=problem.margin(sel), margin=problem.margin(sel), lower=0.0,
                                   quality=0.0, exact=False, limited=True)

    loop = _short_loop(problem)
    loop.keep(best, provisional(best, full_best))
    loop.keep(rival, provisional(rival, full_rival))
    asked, thresholded = [], []
    truth, threshold_truth = loop.truth, loop.threshold_truth
    loop.truth = lambda sel, *a, **kw: asked.append(tuple(int(i) for i in sel)) or truth(sel, *a, **kw)

    def thresholded_truth(sel, *a, **kw):
        thresholded.append((tuple(int(i) for i in sel), threshold_truth(sel, *a, **kw)))
        return thresholded[-1][1]

    loop.threshold_truth = thresholded_truth
    loop.settle(None)
    assert asked == [tuple(best)] and [key for key, _ in thresholded] == [tuple(rival)]
    sel, final = loop.best
    assert tuple(sel) == tuple(best) and loop.complete(final)
    stopped = thresholded[0][1]
    assert stopped.lower == -np.inf and not stopped.exact and stopped.upper <= final.lower  # it cannot win
    assert loop.known[tuple(rival)][0] == stopped.upper
    assert full_rival.upper <= final.lower  # and indeed it does not


def test_the_final_effort_ranks_a_set_by_its_grown_table_value_when_that_is_below_its_upper_end():
    """`settle` bounds each set's truth by the lower of its oracle upper end and its value on the
    grown table (valid rows only): a rival whose recorded upper end is far above everything, but
    whose table rows show it below the best set's truth, is ranked after the best set and, once
    that is certified, not asked at all (before, it was asked first and certified in vain)."""
    import dataclasses

    problem = _spatial(mg.Coulomb(0.5))
    best, full_best, rival, full_rival = _best_and_rival(problem)
    loop = _short_loop(problem)
    loop.current = problem.with_directions(full_rival.directions)  # the rival's weakest directions as rows
    assert float(loop.current.values(rival).min()) < full_best.lower
    floor = dict(lower=0.0, quality=0.0, exact=False, limited=True)
    top, far = problem.margin(best), problem.margin(rival) + 1.0
    loop.keep(best, dataclasses.replace(full_best, upper=top, margin=top, **floor))
    loop.keep(rival, dataclasses.replace(full_rival, upper=far, margin=far, **floor))
    asked = []
    truth, threshold_truth = loop.truth, loop.threshold_truth
    loop.truth = lambda sel, *a, **kw: asked.append(tuple(int(i) for i in sel)) or truth(sel, *a, **kw)
    loop.threshold_truth = lambda sel, *a, **kw: asked.append(tuple(int(i) for i in sel)) or threshold_truth(sel, *a,
                                                                                                          **kw)
    loop.settle(None)
    assert asked == [tuple(best)]
    sel, final = loop.best
    assert tuple(sel) == tuple(best) and loop.complete(final) and final.lower > full_rival.upper


def test_an_effort_limit_in_cpu_seconds_is_longer_on_a_loaded_machine():
    loop = lazy._Loop(_spatial(mg.Coulomb(0.5)), time.perf_counter() - 1.0, None)  # 1 s of wall, little CPU
    seconds = loop.cpu_seconds(0.2)
    assert 0.2 <= seconds <= 2.0 + 1e-12
    assert loop.cut_budget(0.1) == pytest.approx(0.1)  # never above the look's own budget


def test_the_looks_are_shortened_only_once_a_full_one_was_costly(monkeypatch):
    """A heuristic solve with friction keeps the full looks while they are cheap (a 3-set of 10
    candidates: milliseconds, against 0.5 CPU s); with the switches at 0 s the first full look is
    cut at once (the oracle's compiled loop loaded before its clock starts) and the short ones follow."""
    from milpgrasp.oracle import fast_cells

    problem = _spatial(mg.Coulomb(0.5))
    sel = _grid_best(problem)
    loop = lazy._Loop(problem, time.perf_counter(), None)
    loop.may_shorten = True
    loop.look(sel, 5.0)
    assert not loop.short_looks and loop.complete(loop.best[1])
    fast_cells.forget()  # the second loop's look a fresh search (not the first loop's, resumed)
    monkeypatch.setattr(lazy, "_SHORTEN_AFTER", 0.0)
    monkeypatch.setattr(lazy, "_FIRST_LOOK_CPU", 0.0)
    loaded = []
    monkeypatch.setattr(fast_cells, "load", lambda cone, metric="qinf": loaded.append((cone, metric)) or True)
    loop = lazy._Loop(problem, time.perf_counter(), None)
    loop.may_shorten = True
    loop.look(sel, 5.0)
    assert loaded == [(True, "qinf")]  # once, before the first look's clock
    known = loop.known[tuple(int(i) for i in sel)]
    assert loop.short_looks and (known[3] or loop.complete(loop.best[1]))
    assert math.isfinite(loop.cut_level(problem.margin(sel)))
    other = np.array(sorted(itertools.combinations(range(problem.n_candidates), problem.k), key=problem.margin)[-2])
    loop.look(other, 5.0)
    assert loaded == [(True, "qinf")]


def test_loading_the_compiled_cell_loop_makes_it_ready_for_a_short_search():
    from milpgrasp.oracle import fast_cells

    if not fast_cells.load(True):
        pytest.skip("the cell kernels are not compiled")
    assert fast_cells.kernels_ready(time.perf_counter() + 0.01)  # a search with 10 ms left takes the compiled loop


@pytest.mark.parametrize("name", ["coulomb", "pyramid"])
def test_the_default_solve_with_short_looks_from_the_start_is_certified(name, monkeypatch):
    """The default solve when every look is short (the switch at 0 s, as on a hard instance): the
    final effort still certifies the answer to the loop's width, below a dense sample."""
    monkeypatch.setattr(lazy, "_SHORTEN_AFTER", 0.0)
    monkeypatch.setattr(lazy, "_FIRST_LOOK_CPU", 0.0)
    problem = _spatial(FRICTIONS[name](), k=3, n=12)
    res = mg.solve(problem)
    assert res.objective == "true" and "effort limit" not in res.message, res.message
    assert res.margin_upper - res.margin <= lazy.REL_TOL * abs(res.margin_upper) + 1e-9
    sampled = np.random.default_rng(1).standard_normal((20_000, problem.geometry.dim))
    support, offset = direction_rows(problem, sampled)
    assert res.margin <= float((support[:, res.selected].sum(axis=1) - offset).min()) + 1e-9
def test_an_exact_solve_whose_start_used_the_time_limit_stops_without_calling_the_method(monkeypatch):
    """When no time is left for the method's round (here: a final reserve larger than the limit),
    the exact rounds return ``time_limit`` with the start's certified set and a valid bound;
    they used to call the method with ``time_limit=0``, which its options reject."""
    from milpgrasp.solvers import _lazy_exact

    problem = _spatial(FRICTIONS["pyramid"]())
    monkeypatch.setattr(_lazy_exact.ExactRounds, "final_reserve", lambda self: 1e9)
    res = mg.solve(problem, "bnb", time_limit=30)
    assert res.status is mg.Status.TIME_LIMIT and res.objective == "true"
    lower, _, _ = _true_optimum(problem)
    assert res.bound >= lower - 1e-9 and res.margin <= lower + 1e-9


def test_a_cone_set_that_becomes_the_incumbent_in_the_search_is_bracketed_to_the_proofs_width():
    """tighten_found: the loop's best, bracketed at REL_TOL, comes back to the exact method's width
    (its lower end still below a dense sample); a set that is not the best is left as it is."""
    from milpgrasp.solvers import _lazy_exact

    problem = _spatial(mg.Coulomb(0.5), k=3, n=10)
    loop = lazy._Loop(problem, time.perf_counter(), None)
    loop.rel_tol = _lazy_exact.exact_rel_tol(1e-4)
    sel = _grid_best(problem)
    wide = true_quality(problem, sel, rel_tol=_lazy_exact.REL_TOL, count=8, warn=False)
    other = np.array([i for i in range(problem.n_candidates) if i not in set(sel)][: problem.k])
    assert loop.tighten_found(other, wide) is wide and loop.best is None  # not the incumbent: untouched
    loop.keep(sel, wide)
    if loop.complete(wide):
        pytest.skip("the oracle's REL_TOL bracket is already within the proof's width here")
    tight = loop.tighten_found(sel, wide)
    assert loop.complete(tight) and loop.best[1] is tight and tight.directions.size
    sampled = np.random.default_rng(1).standard_normal((20_000, problem.geometry.dim))
    support, offset = direction_rows(problem, sampled)
    assert tight.lower <= float((support[:, sel].sum(axis=1) - offset).min()) + 1e-9
    assert tight.upper - tight.lower <= wide.upper - wide.lower


def test_the_first_of_each_distinct_row_is_numpys_unique_first_index():
    """`_probe._first_of_each` (the near-facet look's dedupe) against ``np.unique(..., axis=0,
    return_index=True)``: repeated rows, and -0.0 against 0.0, which are one value."""
    rng = np.random.default_rng(4)
    for trial in range(50):
        rows = np.round(rng.standard_normal((int(rng.integers(1, 30)), 6)), 1)
        if len(rows) > 3:
            rows[2], rows[3] = rows[0], -0.0 * rows[1]
            rows[1] = 0.0 * rows[1]
        _, first = np.unique(rows, axis=0, return_index=True)
        assert np.array_equal(_probe._first_of_each(rows), np.sort(first)), trial


def test_the_near_facets_of_a_pyramid_set_cut_it_below_its_table_margin():
    """`_probe._near_facets`: the facet normals it returns are exact rows below the set's table
    margin (the weakest first), found on the grid's weakest rows of a set the grid over-estimates."""
    problem = _spatial(mg.PyramidFriction(0.5, 4))
    sel = _grid_best(problem)
    dirs = _probe._near_facets(problem, sel, problem, count=8)
    assert dirs is not None and 1 <= len(dirs) <= 8
    support, offset = direction_rows(problem, dirs)
    values = support[:, sel].sum(axis=1) - offset
    assert np.all(values < problem.margin(sel)) and np.all(np.diff(values) >= 0)
