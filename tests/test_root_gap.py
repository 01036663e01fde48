"""The cuts of the "root_gap" benchmark are valid: brute force on small random tables."""

import itertools
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from benchmarks.root_gap import cardinality_cuts, cut_bound, cut_level_feasible, root_lp_bound  # noqa: E402

TOL = 1e-9


def _table(seed, n_dirs=30, n=9):
    rng = np.random.default_rng(seed)
    support = np.maximum(rng.normal(size=(n_dirs, n)), 0.0)  # frictionless Q∞: max(0, d . w)
    offset = rng.uniform(-0.2, 0.2, size=n_dirs)
    return support, offset


def _margins(support, offset, k):
    n = support.shape[1]
    subsets = list(itertools.combinations(range(n), k))
    return subsets, np.array([(support[:, list(s)].sum(axis=1) - offset).min() for s in subsets])


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("k", [2, 3, 5])
def test_cuts_hold_for_every_selection_reaching_the_level(seed, k):
    support, offset = _table(seed)
    subsets, margins = _margins(support, offset, k)
    for level in np.quantile(margins, [0.5, 0.9, 1.0]):
        cuts = cardinality_cuts(support, offset, k, level, sizes=(1, 2, 3, 4, 6))
        assert cuts is not None  # the best selection reaches the top quantile
        rows, rhs = cuts
        for s, m in zip(subsets, margins):
            if m >= level:
                z = np.zeros(support.shape[1])
                z[list(s)] = 1.0
                assert np.all(rows @ z <= rhs + TOL), (s, level)


@pytest.mark.parametrize("seed", range(6))
def test_bounds_are_never_below_the_brute_force_optimum(seed):
    support, offset = _table(seed)
    k = 3
    _, margins = _margins(support, offset, k)
    opt = margins.max()
    root = root_lp_bound(support, offset, k)
    assert root >= opt - 1e-7
    assert cut_level_feasible(support, offset, k, opt)
    bound = cut_bound(support, offset, k, opt, root, steps=10)
    assert opt - 1e-7 <= bound <= root + 1e-12


def test_a_level_no_direction_can_reach_has_no_cuts():
    support, offset = _table(0)
    k = 2
    top = np.sort(support, axis=1)[:, -k:].sum(axis=1) - offset
    assert cardinality_cuts(support, offset, k, top.min() + 1e-6) is None
    assert not cut_level_feasible(support, offset, k, top.min() + 1e-6)
