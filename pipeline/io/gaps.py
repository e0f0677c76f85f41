"""Missing samples in a stream's time axis: where they are, as reader warnings, and the stream
put back on its uniform grid (docs/formats.md "Reading files: common rules").

A step between two consecutive times longer than ``GAP_FACTOR`` nominal intervals (the median
interval) holds ``round(step / interval) - 1`` missing samples. Readers report each gap with its
place ("2 missing samples between 41.07 and 41.10 s"); stages that need uniform sampling call
:func:`on_uniform_grid`, which inserts the missing rows as NaN at evenly spaced times, so that
sample counts are durations again and a gap is a run of NaN like an empty field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from pipeline.timeseries import TimeSeries

GAP_FACTOR = 1.5
"""A step longer than this many nominal intervals is a gap (jitter of real exports: < 1.01)."""
MAX_LISTED = 5
"""Gaps listed one warning each; more are summed up in one further warning."""


@dataclass(frozen=True)
class Gap:
    """Samples missing between two consecutive rows: the times (s) of the rows around the gap
    and how many samples of the nominal interval fit between them."""

    before_s: float
    after_s: float
    missing: int


def nominal_interval_s(time: np.ndarray) -> float:
    """The median interval between consecutive times (s); NaN with fewer than two times."""
    time = np.asarray(time, dtype=float)
    return float(np.median(np.diff(time))) if len(time) > 1 else math.nan


def _missing_per_step(time: np.ndarray) -> np.ndarray:
    """Samples missing after each row (n - 1,), 0 where the step is nominal."""
    time = np.asarray(time, dtype=float)
    if len(time) < 3:
        return np.zeros(max(len(time) - 1, 0), dtype=np.int64)
    dt = nominal_interval_s(time)
    steps = np.diff(time)
    missing = np.where(steps > GAP_FACTOR * dt, np.rint(steps / dt) - 1, 0)
    return np.maximum(missing, 0).astype(np.int64)


def find_gaps(time: np.ndarray) -> list[Gap]:
    """Every gap in ``time`` (s, increasing), in time order."""
    time = np.asarray(time, dtype=float)
    missing = _missing_per_step(time)
    return [
        Gap(float(time[i]), float(time[i + 1]), int(missing[i])) for i in np.flatnonzero(missing)
    ]


def _decimals(interval_s: float) -> int:
    """Decimals that tell two neighbouring samples apart (at least 2)."""
    if not math.isfinite(interval_s) or interval_s <= 0:
        return 3
    return max(2, math.ceil(-math.log10(interval_s) - 1e-9))


def gap_warnings(time: np.ndarray, *, what: str = "sample") -> list[str]:
    """One warning per gap of ``time`` ("2 missing samples between 41.07 and 41.10 s"; ``what``
    names the unit, e.g. ``"capture"``), the first ``MAX_LISTED``; one more sums up the rest."""
    gaps = find_gaps(time)
    d = _decimals(nominal_interval_s(time))
    out = [
        f"{g.missing} missing {what}{'s' if g.missing != 1 else ''} between "
        f"{g.before_s:.{d}f} and {g.after_s:.{d}f} s"
        for g in gaps[:MAX_LISTED]
    ]
    rest = gaps[MAX_LISTED:]
    if rest:
        out.append(
            f"{len(rest)} more gaps ({sum(g.missing for g in rest)} missing {what}s) between "
            f"{rest[0].before_s:.{d}f} and {rest[-1].after_s:.{d}f} s"
        )
    return out


def empty_rows_warning(time: np.ndarray, empty: np.ndarray, what: str) -> str | None:
    """``"<what> empty on N of M rows (longest: K rows, a–b s)"`` for the rows marked in
    ``empty`` (bool, n), or None when none is."""
    empty = np.asarray(empty, dtype=bool)
    n_empty = int(empty.sum())
    if not n_empty:
        return None
    edges = np.diff(np.concatenate([[0], empty.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    k = int(np.argmax(stops - starts))
    a, b = int(starts[k]), int(stops[k]) - 1
    d = _decimals(nominal_interval_s(time))
    where = f"{time[a]:.{d}f} s" if a == b else f"{time[a]:.{d}f}–{time[b]:.{d}f} s"
    longest = f"longest: {b - a + 1} row{'s' if b > a else ''}, {where}"
    return f"{what} empty on {n_empty} of {len(empty)} rows ({longest})"


def on_uniform_grid(ts: TimeSeries) -> TimeSeries:
    """``ts`` with a NaN row inserted for every missing sample (:func:`find_gaps`), at times
    evenly spaced across each gap; the present rows keep their times. Integer and boolean
    channels become float (NaN in the new rows). Returns ``ts`` itself when nothing is
    missing. ``info["inserted_samples"]`` counts the rows added."""
    missing = _missing_per_step(ts.time)
    total = int(missing.sum())
    if not total:
        return ts
    n = len(ts.time)
    # position of each present row in the new series
    pos = np.arange(n) + np.concatenate([[0], np.cumsum(missing)])
    m = n + total
    new_time = np.empty(m)
    new_time[pos] = ts.time
    for i in np.flatnonzero(missing):
        k = int(missing[i])
        frac = np.arange(1, k + 1) / (k + 1)
        new_time[pos[i] + 1 : pos[i] + 1 + k] = ts.time[i] + frac * (ts.time[i + 1] - ts.time[i])
    data = {}
    for name in ts.channels:
        values = np.asarray(ts[name])
        full = np.full((m, *values.shape[1:]), np.nan)
        full[pos] = values
        data[name] = full
    info = {**ts.info, "inserted_samples": int(ts.info.get("inserted_samples", 0)) + total}
    return replace(ts, time=new_time, data=data, info=info)


def counter_gap_places(counter: np.ndarray, time: np.ndarray) -> str:
    """Where a frame counter (n,) skips: ``": 3 between 12.345 and 12.478 s, ..."`` for the
    first ``MAX_LISTED`` skips (``", and N more"`` after them); ``""`` when it never does."""
    steps = np.diff(np.asarray(counter, dtype=np.int64))
    skips = np.flatnonzero(steps > 1)
    if not len(skips):
        return ""
    d = _decimals(nominal_interval_s(time))
    parts = [
        f"{int(steps[i]) - 1} between {time[i]:.{d}f} and {time[i + 1]:.{d}f} s"
        for i in skips[:MAX_LISTED]
    ]
    if len(skips) > MAX_LISTED:
        parts.append(f"and {len(skips) - MAX_LISTED} more")
    return ": " + ", ".join(parts)
