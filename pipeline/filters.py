"""Signal conditioning shared by the stages: gap filling, zero-lag low-pass, derivatives.

All functions take arrays whose first axis is time, sampled uniformly at ``rate_hz``.
"""

from __future__ import annotations

import functools

import numpy as np


def runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start and stop (exclusive) indices of the runs of True in the 1-D ``mask``."""
    edges = np.diff(np.concatenate([[0], np.asarray(mask).astype(np.int8), [0]]))
    return np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)


def fill_short_gaps(values: np.ndarray, max_gap: int) -> tuple[np.ndarray, np.ndarray]:
    """Linearly interpolate runs of NaN no longer than ``max_gap`` samples.

    Returns ``(filled, long_gap)`` where ``long_gap`` (bool, shape ``(n,)``) marks samples still
    missing in any column: runs longer than ``max_gap``, or at either end of the record.
    """
    values = np.asarray(values, dtype=float)
    flat = values.reshape(len(values), -1).copy()
    idx = np.arange(len(flat))
    for col in range(flat.shape[1]):
        y = flat[:, col]
        bad = np.isnan(y)
        if not bad.any() or bad.all():
            continue
        starts, stops = runs(bad)
        good = ~bad
        interp = np.interp(idx, idx[good], y[good])
        for s, e in zip(starts, stops, strict=True):
            if e - s <= max_gap and s > 0 and e < len(y):
                y[s:e] = interp[s:e]
    still = np.isnan(flat).any(axis=1)
    return flat.reshape(values.shape), still


def zero_lag_design_hz(cutoff_hz: float, rate_hz: float, order: int = 2) -> float:
    """Design cut-off (Hz) of a Butterworth of ``order`` that, run forward and back, is down
    3 dB (amplitude 1/sqrt(2)) exactly at ``cutoff_hz`` (docs/model.md §11).

    One pass has |H|² = 1 / (1 + (tan(pi f / fs) / tan(pi f_d / fs))^(2 order)) (bilinear
    transform); two passes square |H|, so |H|² = 1/sqrt(2) at ``cutoff_hz`` needs
    tan(pi f_d / fs) = tan(pi f_c / fs) / C with C = (sqrt(2) - 1)^(1 / (2 order)), Winter's
    correction (C = 0.802 for the 2nd order: a 6 Hz cut-off is designed at 7.0 Hz at 30 Hz).
    """
    if not 0 < cutoff_hz < 0.5 * rate_hz:
        raise ValueError(f"cutoff {cutoff_hz} Hz must be in (0, {0.5 * rate_hz}) Hz (Nyquist)")
    c = (np.sqrt(2.0) - 1.0) ** (1.0 / (2 * order))
    return float(rate_hz / np.pi * np.arctan(np.tan(np.pi * cutoff_hz / rate_hz) / c))


def lowpass(values: np.ndarray, rate_hz: float, cutoff_hz: float, order: int = 2) -> np.ndarray:
    """Zero-lag Butterworth low-pass: ``filtfilt`` of an ``order`` filter designed so that the
    two-pass response is -3 dB at ``cutoff_hz`` (:func:`zero_lag_design_hz`); the effective
    order is ``2 * order``.

    ``cutoff_hz <= 0`` returns the input unchanged. NaN samples are bridged by linear
    interpolation for filtering and put back as NaN afterwards, so a gap does not spread.
    Records too short for the filter's padding are returned unchanged. Columns with the same
    missing samples are filtered together (one ``filtfilt`` along axis 0: the same arithmetic
    per column as one call per column, in a fraction of the time).
    """
    from scipy.signal import filtfilt

    values = np.asarray(values, dtype=float)
    if cutoff_hz <= 0:
        return values.copy()
    b, a = _butter(order, zero_lag_design_hz(cutoff_hz, rate_hz, order) / (0.5 * rate_hz))
    flat = values.reshape(len(values), -1)
    out = np.full_like(flat, np.nan)
    pad = 3 * max(len(a), len(b))
    idx = np.arange(len(flat))
    finite = np.isfinite(flat)
    groups: dict[bytes, list[int]] = {}
    for col in range(flat.shape[1]):
        groups.setdefault(np.packbits(finite[:, col]).tobytes(), []).append(col)
    for cols in groups.values():
        good = finite[:, cols[0]]
        if good.sum() <= pad:
            out[:, cols] = flat[:, cols]
            continue
        first, last = np.flatnonzero(good)[[0, -1]]
        seg = np.column_stack(
            [np.interp(idx[first : last + 1], idx[good], flat[good, c]) for c in cols]
        )
        if len(seg) > pad:
            seg = filtfilt(b, a, seg, axis=0)
        out[first : last + 1, cols] = seg
        out[np.ix_(~good, cols)] = np.nan
    return out.reshape(values.shape)


@functools.lru_cache(maxsize=64)
def _butter(order: int, wn: float) -> tuple[np.ndarray, np.ndarray]:
    """Butterworth low-pass coefficients (b, a), designed once per order and cut-off."""
    from scipy.signal import butter

    b, a = butter(order, wn)
    b.setflags(write=False)
    a.setflags(write=False)
    return b, a


def derivative(values: np.ndarray, rate_hz: float, order: int = 1) -> np.ndarray:
    """Time derivative of ``order`` 1 or 2 (per second, per second²) along the first axis.

    Differentiates the interpolating quintic spline through each run of finite samples (rows
    with a NaN stay NaN; runs under six samples fall back to central differences). Central
    differences attenuate: at a fifth of the sample rate (20 Hz on a 100 Hz grid) they keep
    0.76 of a first and 0.57 of a second derivative; the spline is within 0.1 % and 0.5 %
    (docs/model.md §11, ``tests/test_filters.py``).
    """
    from scipy.interpolate import make_interp_spline

    if order not in (1, 2):
        raise ValueError(f"order must be 1 or 2, got {order}")
    values = np.asarray(values, dtype=float)
    out = np.full_like(values, np.nan)
    finite = np.isfinite(values.reshape(len(values), -1)).all(axis=1)
    dt = 1.0 / rate_hz
    for a, b in zip(*runs(finite), strict=True):
        t = np.arange(b - a) * dt
        if b - a < 2:
            out[a:b] = 0.0
        elif b - a < 6:
            first = np.gradient(values[a:b], dt, axis=0)
            out[a:b] = first if order == 1 else np.gradient(first, dt, axis=0)
        else:
            out[a:b] = make_interp_spline(t, values[a:b], k=5, axis=0)(t, order)
    return out
