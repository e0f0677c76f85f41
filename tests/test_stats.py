"""Wilson score interval: published values and limiting cases."""

import math

import pytest

from pipeline.stats import wilson_interval


def test_wilson_matches_the_closed_form_at_the_edges():
    # With no successes the lower bound is 0 and the upper bound is z²/(n + z²).
    z = 1.959963984540054
    low, high = wilson_interval(0, 10)
    assert low == pytest.approx(0.0, abs=1e-15)
    assert high == pytest.approx(z * z / (10 + z * z), rel=1e-12)
    low, high = wilson_interval(10, 10)
    assert high == pytest.approx(1.0, abs=1e-15)
    assert low == pytest.approx(10 / (10 + z * z), rel=1e-12)


def test_wilson_is_symmetric_and_contains_the_estimate():
    low, high = wilson_interval(3, 20)
    low2, high2 = wilson_interval(17, 20)
    assert low == pytest.approx(1 - high2) and high == pytest.approx(1 - low2)
    assert low < 3 / 20 < high


def test_wilson_of_nothing_is_nan_and_bad_counts_are_refused():
    assert all(math.isnan(v) for v in wilson_interval(0, 0))
    with pytest.raises(ValueError):
        wilson_interval(5, 4)
