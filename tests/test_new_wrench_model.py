"""A new wrench-set model is one class (issue 27, item 3; the worked example of docs/architecture.md).

`Anisotropic` below is anisotropic Coulomb friction (a different coefficient along each tangent
direction, as for brushed or grooved surfaces): it defines its support function and describes
its sets to the oracle as second-order cones, and nothing else in the package changes. The
tests check it against independent facts: with equal coefficients it is Coulomb; its cone lies
between the isotropic cones of its two coefficients, so its true quality does too; the oracle's
certified lower end is below a dense sample of its exact support; the default solve runs on it.
"""

from dataclasses import dataclass

import numpy as np
import pytest

import milpgrasp as mg
from milpgrasp.friction import ConeSets, FrictionModel
from milpgrasp.problem import direction_rows
from milpgrasp.sphere import sphere_directions


@dataclass(frozen=True)
class Anisotropic(FrictionModel):
    """``(f_1 / mu_1)^2 + (f_2 / mu_2)^2 <= f_perp^2``, truncated at ``f_perp <= 1`` (spatial contacts)."""

    mu_1: float = 0.6
    mu_2: float = 0.3
    name = "anisotropic"
    min_columns = 3
    max_columns = 3

    def _support(self, b, dirs):
        normal = dirs @ b[:, :, 0].T
        along = np.hypot(self.mu_1 * (dirs @ b[:, :, 1].T), self.mu_2 * (dirs @ b[:, :, 2].T))
        return np.maximum(normal + along, 0.0)

    def _radius(self, b):
        return np.linalg.norm(b[:, :, 0], axis=1) + max(self.mu_1, self.mu_2) * np.linalg.norm(b[:, :, 1:], ord=2, axis=(1, 2))

    def wrench_sets(self, basis):
        b = self.check_basis(basis)
        return ConeSets(np.ascontiguousarray(b[:, :, 0]), np.ascontiguousarray(b[:, :, 1:] * [self.mu_1, self.mu_2]))


def _problem(friction):
    return mg.problem_from_model("gun", k=4, n_candidates=40, resolution=2, seed=3, friction=friction)


@pytest.fixture(scope="module")
def selected():
    """A force-closure set: SATURATE's on the grid of Coulomb mu 0.4 (the table alone)."""
    from milpgrasp.report import table_results

    with table_results():
        return [int(i) for i in mg.solve(_problem(mg.Coulomb(0.4)), "saturate").selected]


def test_equal_coefficients_are_coulomb(selected):
    iso, ani = _problem(mg.Coulomb(0.5)), _problem(Anisotropic(0.5, 0.5))
    np.testing.assert_allclose(ani.support, iso.support, rtol=0, atol=1e-12)
    a, b = mg.true_quality(ani, selected), mg.true_quality(iso, selected)
    assert a.lower == pytest.approx(b.lower, rel=2e-3) and a.upper == pytest.approx(b.upper, rel=2e-3)


def test_the_certified_bracket_of_the_new_model(selected):
    p = _problem(Anisotropic(0.6, 0.2))
    truth = mg.true_quality(p, selected)
    assert truth.lower > 0.0 and not truth.limited
    assert truth.upper - truth.lower <= 1e-3 * truth.upper + 1e-12
    # a dense sample of the exact support (rows of 20,000 random directions and the grid's)
    dirs = np.vstack([np.random.default_rng(0).normal(size=(20_000, 6)), sphere_directions(6, 6)])
    rows, offsets = direction_rows(p, dirs)
    sampled = float((rows[:, selected].sum(axis=1) - offsets).min())
    assert truth.lower <= sampled + 1e-12  # certified: never above any direction's value
    assert truth.upper >= truth.lower
    # the cone lies between the isotropic cones of mu 0.2 and 0.6: so does the quality
    low, high = (mg.true_quality(_problem(mg.Coulomb(mu)), selected) for mu in (0.2, 0.6))
    assert low.lower <= truth.upper + 1e-9 and truth.lower <= high.upper + 1e-9


def test_the_default_solve_runs_on_the_new_model():
    p = _problem(Anisotropic(0.6, 0.2))
    res = mg.solve(p, "saturate")
    assert res.objective == "true" and res.quality > 0.0
    truth = mg.true_quality(p, res.selected)  # the quality reported is the certified lower end
    assert res.quality == pytest.approx(truth.lower, rel=2e-3)
    assert res.quality <= res.margin_upper + 1e-12
