"""The one time-series type used by every reader and stage.

In the spirit of Kinetics Toolkit's ``TimeSeries``: a time axis in seconds on one clock, a
dict of named channels whose first axis is time, a unit per channel, named events, and free
metadata. Functions that transform a series return a new one; arrays are never modified in place.

Conventions
-----------
- ``time`` is float64 seconds, strictly increasing (readers enforce this and raise
  :class:`~pipeline.errors.JumplabError` otherwise).
- Channel names say what they are and carry their unit where it is not obvious from the
  ``units`` entry: ``left_force_N``, ``com_m`` (n, 3), ``belt_speed_mps``.
- Missing values are NaN; readers keep every sample that holds something (the Kinect reader
  only counts, in ``info``, the frames that hold neither a body nor an IMU sample).
- ``events`` is a list of :class:`Event` sorted by time.
- ``info`` holds metadata from the source (device serials, joint names, file path...).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np


@dataclass(frozen=True, order=True)
class Event:
    """A named instant: ``time`` in seconds on the series' clock."""

    time: float
    name: str


@dataclass(frozen=True)
class TimeSeries:
    """Time axis (s) + named channels (first axis time) + units + events + metadata."""

    time: np.ndarray
    data: dict[str, np.ndarray] = field(default_factory=dict)
    units: dict[str, str] = field(default_factory=dict)
    events: list[Event] = field(default_factory=list)
    info: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        time = np.asarray(self.time, dtype=float)
        if time.ndim != 1:
            raise ValueError(f"time must be 1-D, got shape {time.shape}")
        object.__setattr__(self, "time", time)
        for name, values in self.data.items():
            if len(values) != len(time):
                raise ValueError(
                    f"channel {name!r} has {len(values)} samples but time has {len(time)}"
                )
        object.__setattr__(self, "events", sorted(self.events))

    # -- basic facts -------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.time)

    def __contains__(self, name: str) -> bool:
        return name in self.data

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.data[name]
        except KeyError:
            raise KeyError(f"no channel {name!r}; channels are {sorted(self.data)}") from None

    @property
    def channels(self) -> list[str]:
        return list(self.data)

    @property
    def start_s(self) -> float:
        return float(self.time[0]) if len(self.time) else float("nan")

    @property
    def duration_s(self) -> float:
        return float(self.time[-1] - self.time[0]) if len(self.time) > 1 else 0.0

    @property
    def rate_hz(self) -> float:
        """Nominal sampling rate (Hz) from the median sample interval; NaN if under 2 samples."""
        if len(self.time) < 2:
            return float("nan")
        return float(1.0 / np.median(np.diff(self.time)))

    def unit(self, name: str) -> str:
        return self.units.get(name, "")

    def event_times(self, name: str) -> np.ndarray:
        """Times (s) of all events called ``name``, sorted."""
        return np.array([e.time for e in self.events if e.name == name], dtype=float)

    # -- new series from this one ------------------------------------------------------------
    def with_channels(
        self, data: Mapping[str, np.ndarray], units: Mapping[str, str] | None = None
    ) -> TimeSeries:
        """A copy with channels added or replaced (units default to ``""``)."""
        new_units = dict(self.units)
        for name in data:
            new_units[name] = (units or {}).get(name, self.units.get(name, ""))
        return replace(self, data={**self.data, **data}, units=new_units)

    def select(self, names: Iterable[str]) -> TimeSeries:
        """A copy holding only the named channels."""
        names = list(names)
        return replace(
            self,
            data={n: self[n] for n in names},
            units={n: self.units.get(n, "") for n in names},
        )

    def with_events(self, events: Iterable[Event]) -> TimeSeries:
        """A copy with events added."""
        return replace(self, events=[*self.events, *events])

    def shifted(self, offset_s: float, drift: float = 0.0) -> TimeSeries:
        """Map the clock: ``t_new = t + offset_s + drift * t`` (drift dimensionless, e.g. 3e-5).

        Events move with the samples.
        """
        scale = 1.0 + drift
        return replace(
            self,
            time=self.time * scale + offset_s,
            events=[Event(e.time * scale + offset_s, e.name) for e in self.events],
        )

    def sliced(self, start_s: float, stop_s: float) -> TimeSeries:
        """Samples with ``start_s <= t < stop_s`` and the events in that interval."""
        keep = (self.time >= start_s) & (self.time < stop_s)
        return replace(
            self,
            time=self.time[keep],
            data={n: v[keep] for n, v in self.data.items()},
            events=[e for e in self.events if start_s <= e.time < stop_s],
        )

    def resampled(self, time: np.ndarray) -> TimeSeries:
        """Linear interpolation of every floating channel onto ``time`` (s).

        Samples outside the original span, or next to a NaN, become NaN; integer channels are
        taken from the nearest earlier sample.
        """
        time = np.asarray(time, dtype=float)
        out: dict[str, np.ndarray] = {}
        for name, values in self.data.items():
            out[name] = _interp(self.time, values, time)
        return replace(self, time=time, data=out)

    def __repr__(self) -> str:
        chans = ", ".join(
            f"{n}{list(v.shape[1:]) or ''}[{self.units.get(n, '')}]" for n, v in self.data.items()
        )
        return (
            f"TimeSeries({len(self)} samples, {self.start_s:.3f}+{self.duration_s:.3f} s, "
            f"{chans}; {len(self.events)} events)"
        )


def _interp(t: np.ndarray, values: np.ndarray, t_new: np.ndarray) -> np.ndarray:
    """Interpolate ``values`` (first axis ``t``) at ``t_new``; NaN outside and next to NaNs."""
    values = np.asarray(values)
    n = len(t)
    if n == 0:
        return np.full((len(t_new), *values.shape[1:]), np.nan)
    if not np.issubdtype(values.dtype, np.floating):
        idx = np.clip(np.searchsorted(t, t_new, side="right") - 1, 0, n - 1)
        return values[idx]
    flat = values.reshape(n, -1)
    i1 = np.clip(np.searchsorted(t, t_new, side="right"), 1, max(n - 1, 1))
    i0 = i1 - 1
    if n == 1:
        w = np.zeros(len(t_new))
        i0 = i1 = np.zeros(len(t_new), dtype=int)
    else:
        w = (t_new - t[i0]) / (t[i1] - t[i0])
    res = flat[i0] * (1.0 - w)[:, None] + flat[i1] * w[:, None]
    res = np.where((w == 0.0)[:, None], flat[i0], res)
    res = np.where((w == 1.0)[:, None], flat[i1], res)
    outside = (t_new < t[0]) | (t_new > t[-1])
    res[outside] = np.nan
    return res.reshape(len(t_new), *values.shape[1:])
