"""Gap filling, zero-lag low-pass and differentiation."""

import numpy as np
import pytest

from pipeline.filters import derivative, fill_short_gaps, lowpass


def test_fill_short_gaps_only_short_runs():
    y = np.arange(20.0)
    y[3:5] = np.nan  # 2 samples: filled
    y[10:16] = np.nan  # 6 samples: kept
    filled, long_gap = fill_short_gaps(y, max_gap=3)
    np.testing.assert_allclose(filled[3:5], [3.0, 4.0])
    assert np.isnan(filled[10:16]).all()
    assert long_gap[10:16].all() and not long_gap[:10].any()


def test_lowpass_is_zero_lag_and_passes_low_frequencies():
    rate = 100.0
    t = np.arange(0, 4, 1 / rate)
    slow = np.sin(2 * np.pi * 1.0 * t)
    fast = 0.3 * np.sin(2 * np.pi * 30.0 * t)
    out = lowpass(slow + fast, rate, cutoff_hz=6.0)
    core = slice(50, -50)
    assert np.max(np.abs(out[core] - slow[core])) < 0.02  # no phase lag, fast part removed


def test_lowpass_keeps_gaps_local():
    rate = 50.0
    y = np.cos(np.arange(200) / rate)
    y[100:103] = np.nan
    out = lowpass(y, rate, 5.0)
    assert np.isnan(out[100:103]).all() and np.isfinite(out[:100]).all()


def test_derivative_of_polynomials_is_exact_to_the_ends():
    rate = 30.0
    t = np.arange(60) / rate
    np.testing.assert_allclose(derivative(t**2, rate), 2 * t, atol=1e-9)
    np.testing.assert_allclose(derivative(t**3, rate, order=2), 6 * t, atol=1e-7)


@pytest.mark.parametrize("order", [1, 2])
def test_derivative_keeps_a_sine_at_a_fifth_of_the_sample_rate(order):
    # 20 Hz on a 100 Hz grid (the torque stage's default cut-off): central differences keep
    # 0.76 (first) and 0.57 (second derivative) of the amplitude; the spline must keep 0.99.
    rate, f = 100.0, 20.0
    t = np.arange(400) / rate
    w = 2 * np.pi * f
    got = derivative(np.sin(w * t), rate, order=order)[50:-50]
    want = (w * np.cos(w * t) if order == 1 else -(w**2) * np.sin(w * t))[50:-50]
    assert np.max(np.abs(got - want)) < 0.01 * w**order


def test_derivative_keeps_gaps_and_differentiates_each_run():
    rate = 50.0
    t = np.arange(100) / rate
    y = np.column_stack([t**2, 3 * t])
    y[40:45, 0] = np.nan
    d = derivative(y, rate)
    assert np.isnan(d[40:45]).all()  # a row with any NaN is NaN in every column
    np.testing.assert_allclose(d[:40, 0], 2 * t[:40], atol=1e-9)
    np.testing.assert_allclose(d[45:, 1], 3.0, atol=1e-9)


@pytest.mark.parametrize(
    ("rate", "cutoff"), [(30.0, 6.0), (100.0, 6.0), (100.0, 15.0), (50.0, 20.0)]
)
def test_a_sine_at_the_cutoff_keeps_0707_of_its_amplitude(rate, cutoff):
    """The stated cut-off is the -3 dB point of the two-pass filter (Winter's correction)."""
    t = np.arange(0, 40, 1 / rate)
    out = lowpass(np.sin(2 * np.pi * cutoff * t), rate, cutoff_hz=cutoff)
    core = out[len(t) // 4 : -len(t) // 4]  # away from the ends' transients
    amplitude = np.sqrt(2) * np.sqrt(np.mean(core**2))
    assert amplitude == pytest.approx(1 / np.sqrt(2), abs=0.01)
    # an uncorrected design (the two passes at the design cut-off) would keep only 0.5
    from scipy.signal import butter, filtfilt

    b, a = butter(2, cutoff / (0.5 * rate))
    plain = filtfilt(b, a, np.sin(2 * np.pi * cutoff * t))[len(t) // 4 : -len(t) // 4]
    assert np.sqrt(2 * np.mean(plain**2)) == pytest.approx(0.5, abs=0.01)


def test_design_cutoff_closed_form():
    from pipeline.filters import zero_lag_design_hz

    c = (np.sqrt(2) - 1) ** 0.25
    assert c == pytest.approx(0.802, abs=5e-4)  # Winter (2009) for a 2nd-order filter, 2 passes
    # far below Nyquist the bilinear warping vanishes: f_design -> f_c / C
    assert zero_lag_design_hz(1.0, 1000.0) == pytest.approx(1.0 / c, rel=1e-4)
    with pytest.raises(ValueError):
        zero_lag_design_hz(15.0, 30.0)


def test_lowpass_of_many_columns_equals_the_one_column_filter_bit_for_bit():
    """Columns are filtered together when their gaps match: the same numbers as one column at
    a time, for gapless columns, columns sharing a gap and columns with gaps of their own."""
    rng = np.random.default_rng(7)
    values = np.cumsum(rng.standard_normal((300, 3, 4)), axis=0)
    values[40:45, 0] = np.nan  # a gap shared by the 4 columns of row 0
    values[100:102, 2, 1] = np.nan  # a gap of one column
    values[:20, 1, 3] = np.nan  # a late start
    together = lowpass(values, 30.0, 6.0)
    flat = values.reshape(300, -1)
    one_by_one = np.column_stack([lowpass(flat[:, c], 30.0, 6.0) for c in range(flat.shape[1])])
    np.testing.assert_array_equal(together.reshape(300, -1), one_by_one)
    assert np.isnan(together[40:45, 0]).all() and np.isfinite(together[50:, 1, :3]).all()
    # and a gapless column is scipy's one-dimensional filtfilt of it, exactly
    from scipy.signal import butter, filtfilt

    from pipeline.filters import zero_lag_design_hz

    b, a = butter(2, zero_lag_design_hz(6.0, 30.0) / 15.0)
    np.testing.assert_array_equal(together[:, 1, 1], filtfilt(b, a, values[:, 1, 1]))
