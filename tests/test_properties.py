"""Properties of the quality metrics (hypothesis, derandomised)."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from hypothesis.extra.numpy import arrays

from milpgrasp import Coulomb
from milpgrasp.metrics import certified_quality, quality

SETTINGS = settings(derandomize=True, max_examples=40, deadline=None)

# small integer-valued coordinates: exact degeneracies (coplanar, parallel, repeated) are common,
# which is what the exact code paths must survive
coords = st.integers(-3, 3).map(float)


def generator_sets(dim, min_k, max_k):
    return st.integers(min_k, max_k).flatmap(lambda k: arrays(np.float64, (k, dim), elements=coords))


METRICS = ["q1", "qinf"]
MODES = [{"exact": True}, {"directions": 3}]


@pytest.mark.parametrize("metric", METRICS)
@pytest.mark.parametrize("mode", MODES, ids=["exact", "sampled"])
@SETTINGS
@given(w=generator_sets(3, 2, 8), data=st.data())
def test_order_of_contacts_never_matters(metric, mode, w, data):
    perm = data.draw(st.permutations(range(len(w))))
    assert quality(w[list(perm)], metric, **mode) == pytest.approx(quality(w, metric, **mode), abs=1e-9)


@pytest.mark.parametrize("metric", METRICS)
@pytest.mark.parametrize("mode", MODES, ids=["exact", "sampled"])
@SETTINGS
@given(w=generator_sets(3, 2, 7), extra=arrays(np.float64, (3,), elements=coords))
def test_adding_a_generator_never_lowers_quality(metric, mode, w, extra):
    before = quality(w, metric, **mode)
    after = quality(np.vstack([w, extra]), metric, **mode)
    assert after >= before - 1e-9


@pytest.mark.parametrize("metric", METRICS)
@pytest.mark.parametrize("mode", MODES, ids=["exact", "sampled"])
@SETTINGS
@given(w=generator_sets(3, 2, 8), s=st.floats(0.01, 100.0))
def test_scaling_the_wrenches_scales_quality(metric, mode, w, s):
    assert quality(s * w, metric, **mode) == pytest.approx(s * quality(w, metric, **mode), rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("metric", METRICS)
@SETTINGS
@given(w=generator_sets(4, 4, 9))
def test_exact_lies_in_the_certified_interval(metric, w):
    lower, upper = certified_quality(w, metric, directions=3)
    exact = quality(w, metric, exact=True)
    assert lower - 1e-9 <= exact <= upper + 1e-9


@pytest.mark.parametrize("metric", METRICS)
@SETTINGS
@given(b=st.integers(2, 6).flatmap(lambda k: arrays(np.float64, (k, 6, 3), elements=coords)),
       mu=st.floats(0.0, 1.5), data=st.data())
def test_frictional_properties(metric, b, mu, data):
    q = quality(b, metric, friction=Coulomb(mu), directions=2)
    perm = data.draw(st.permutations(range(len(b))))
    assert quality(b[list(perm)], metric, friction=Coulomb(mu), directions=2) == pytest.approx(q, abs=1e-9)
    assert quality(2.5 * b, metric, friction=Coulomb(mu), directions=2) == pytest.approx(2.5 * q, rel=1e-9, abs=1e-9)
    # more friction never hurts
    assert quality(b, metric, friction=Coulomb(mu + 0.5), directions=2) >= q - 1e-9
