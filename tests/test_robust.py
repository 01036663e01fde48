"""Robustness: critical mu against a dense scan, robust quality's statistics, robust selection vs brute force."""

import itertools

import numpy as np
import pytest

import milpgrasp as mg


def _grasps(m, seed, spread=0.5):
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(m, 4, 3))
    p /= np.linalg.norm(p, axis=2, keepdims=True)
    return p, p + spread * rng.normal(size=(m, 4, 3))


def test_critical_mu_matches_a_dense_scan():
    p, nout = _grasps(5, seed=1)
    crit = mg.critical_mu(p, nout, edges=8, tol=1e-4)
    grid = np.linspace(0.0, 2.0, 101)
    # every (mu, grasp) pair in one batch, by the facet enumeration: (grid, grasps)
    fc = mg.score_grasps(np.tile(p, (len(grid), 1, 1)), np.tile(nout, (len(grid), 1, 1)),
                         friction=mg.PyramidFriction(1.0, edges=8), mu=np.repeat(grid, 5),
                         center=[0, 0, 0]).force_closure.reshape(len(grid), 5)
    for g in range(5):
        if not fc[:, g].any():
            assert crit[g] > 2.0 - 1e-3
            continue
        first = grid[np.argmax(fc[:, g])]
        assert first - 0.02 - 1e-4 <= crit[g] <= first + 1e-9  # the scan's step is 0.02
        assert fc[grid >= crit[g] + 1e-3, g].all()  # monotone: closure at every mu above


@pytest.mark.parametrize("ready_after", [10**6, 5])
def test_critical_mu_first_run_uses_qhull_until_kernels_compile(monkeypatch, ready_after):
    """While the closure kernels compile (a first run) Qhull's facets decide closure, so a
    first call does not wait for the compile; the answers are the kernels' within `tol`,
    whether the kernels never become available or do so half-way through the bisection."""
    import milpgrasp._jit as jit

    p, nout = _grasps(6, seed=1)
    ref = mg.critical_mu(p, nout, edges=8, tol=1e-4)
    looks = []

    def available(name):
        looks.append(name)
        return len(looks) > ready_after

    monkeypatch.setattr(jit, "available", available)
    crit = mg.critical_mu(p, nout, edges=8, tol=1e-4)
    assert set(looks) == {"milpgrasp._score_kernels"} and len(looks) > 5
    assert np.isfinite(ref).sum() >= 3
    assert np.array_equal(np.isinf(crit), np.isinf(ref))
    fin = np.isfinite(ref)
    assert np.abs(crit[fin] - ref[fin]).max() <= 2e-4  # two bisections, each to 1e-4


def test_critical_mu_zero_for_frictionless_closure_and_inf_when_never():
    p, nout = _grasps(16, seed=2, spread=0.8)
    p = np.concatenate([p, p[::-1] * [1, -1, 1]], axis=1)  # 8 contacts
    nout = np.concatenate([nout, nout[::-1] * [1, -1, 1]], axis=1)
    closed = mg.score_grasps(p, nout, center=[0, 0, 0]).force_closure
    assert closed.any() and not closed.all()
    crit = mg.critical_mu(p, nout)
    assert np.all(crit[closed] == 0.0) and np.all(crit[~closed] > 0.0)
    rng = np.random.default_rng(3)
    same = np.tile([[1.0, 0, 0]], (1, 3, 1))  # three contacts at one point: never force closure
    assert np.isinf(mg.critical_mu(same + 1e-3 * rng.normal(size=(1, 3, 3)), same)[0])


def test_robust_quality_statistics_and_seed():
    p, nout = _grasps(6, seed=3, spread=0.2)
    kw = dict(friction=mg.PyramidFriction(0.6, edges=8), center=[0, 0, 0], position_noise=0.05, normal_noise=0.05,
              mu_noise=0.05, n_samples=30, rng=5)
    r = mg.robust_quality(p, nout, **kw)
    assert r.samples.shape == (30, 6)
    assert np.allclose(r.mean, r.samples.mean(axis=0)) and np.all(r.worst <= r.quantile + 1e-12)
    assert np.all(r.worst <= r.mean + 1e-12) and np.allclose(r.stderr, r.std / np.sqrt(30))
    again = mg.robust_quality(p, nout, **kw)
    assert np.array_equal(again.samples, r.samples)
    # no noise: every sample is the nominal value
    r0 = mg.robust_quality(p, nout, friction=mg.PyramidFriction(0.6, edges=8), center=[0, 0, 0], n_samples=3)
    assert np.allclose(r0.samples, r0.nominal.quality)
    with pytest.raises(ValueError, match="`mu_noise` is given"):
        mg.robust_quality(p, nout, center=[0, 0, 0], mu_noise=0.1)
    with pytest.raises(ValueError, match="`position_noise` must be >= 0"):
        mg.robust_quality(p, nout, center=[0, 0, 0], position_noise=-1.0)


def test_robust_selection_matches_brute_force_worst_case():
    obj = mg.load_object("brain")
    c = mg.sample_contacts(obj, 10, rng=0)
    opts = dict(metric="qinf", resolution=1)
    prob = mg.robust_problem(c, 3, n_scenarios=4, position_noise=0.02 * obj.scale, normal_noise=0.1, rng=1, **opts)
    nominal = mg.SelectionProblem.from_contacts(c, 3, **opts)
    assert prob.n_directions == 5 * nominal.n_directions
    res = mg.solve(prob, method="milp")
    best = max(prob.margin(list(s)) for s in itertools.combinations(range(10), 3))
    assert res.margin == pytest.approx(best, abs=1e-9)
    # the stacked margin is the worst scenario's
    s = list(res.selected)
    rows = nominal.n_directions
    per = [prob.support[i * rows:(i + 1) * rows][:, s].sum(axis=1) - prob.offset[i * rows:(i + 1) * rows]
           for i in range(5)]
    assert prob.margin(s) == pytest.approx(min(v.min() for v in per))
