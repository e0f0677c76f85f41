"""Body weight from quiet standing, and the jump measures of force-plate tools (docs/model.md
§18; used by steps 2 and 7 of §13).

**Quiet standing** is a window of ``quiet_window_s`` whose samples are all present, whose mean
total force is at least ``MIN_BODY_WEIGHT_N`` and whose SD is at most ``quiet_max_sd`` times
that mean. The record's body weight is the mean of its stillest such window (smallest SD per
mean), reported with the interval and its SD; when there is none, none is guessed.

**Jump height from flight time**: ``h = g T² / 8`` (a ballistic flight, take-off and landing
at the same height). **Impulse–momentum**: when quiet standing precedes the jump within its
contact, ``v = (1/m) ∫ (F - W) dt`` from the start of the weighing window — the last quiet window
of that contact nearly as still as its stillest (``STILL_FACTOR``), so that it holds no part of
the movement; the subject is still there: v = 0 — through the take-off, with ``W`` that window's mean force and
``m = (W - floor)/g`` (``floor`` the flight's unloaded reading: the insoles' offset); the
integral is run on into the flight, where the net force is exactly ``-m g``, and ``g`` times the
time past the take-off added back, so the result does not depend on how the take-off sample
is split. ``h = v² / (2 g)``. **Contact time** of a rebound (drop jump, repeated hops: a
landing not followed by quiet standing before the next take-off): take-off minus the preceding
touchdown; **RSI** = flight height / contact time (m/s).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from pipeline.constants import GRAVITY_MPS2

MIN_BODY_WEIGHT_N = 150.0
"""Lowest mean force of quiet standing (N, about 15 kg): below it the subject is not on both
insoles."""
STILL_FACTOR = 1.5
"""The weighing before a jump: the last quiet window whose SD is at most this many times the
smallest SD of the quiet windows in that contact (1)."""


@dataclass(frozen=True)
class QuietStanding:
    """A window of quiet standing: ``start_s``–``stop_s`` (s), mean and SD of the total force
    (N)."""

    start_s: float
    stop_s: float
    mean_N: float
    sd_N: float

    @property
    def sd_share(self) -> float:
        """SD over mean (1): how still."""
        return self.sd_N / self.mean_N


@dataclass(frozen=True)
class BodyWeight:
    """The body weight used (N, None when unknown) and where it comes from: ``source`` is
    ``"given"``, ``"quiet standing"`` (then ``quiet``), ``"subject mass"`` (mass_kg x g, when
    no quiet standing was found) or ``"none"``; ``note`` says why in words."""

    value_N: float | None
    source: str
    note: str
    quiet: QuietStanding | None = None

    def as_dict(self) -> dict:
        """JSON-ready: value, source, note and the quiet interval (or None)."""
        out = asdict(self)
        if self.quiet is not None:
            out["quiet"]["sd_share"] = self.quiet.sd_share
        return out


class QuietWindows:
    """Mean, SD and "quiet" of every window of ``quiet_window_s`` of a uniform record (time
    ``t`` s, total force ``f`` N, NaN where missing); window ``i`` covers samples
    ``i .. i + width - 1``. Running sums: O(n) time and memory."""

    def __init__(
        self, t: np.ndarray, f: np.ndarray, *, quiet_window_s: float, quiet_max_sd: float
    ) -> None:
        self.t = np.asarray(t, dtype=float)
        f = np.asarray(f, dtype=float)
        dt = float(np.median(np.diff(self.t))) if len(self.t) > 1 else np.inf
        self.width = w = max(int(round(quiet_window_s / dt)), 2)
        self.window_s = quiet_window_s
        self.max_sd = quiet_max_sd
        if len(f) < w:
            self.mean = self.sd = np.zeros(0)
            self.ok = np.zeros(0, dtype=bool)
            return
        good = np.isfinite(f)
        x = np.where(good, f, 0.0)
        c1, c2, cn = (np.concatenate([[0.0], np.cumsum(v)]) for v in (x, x * x, (~good) * 1.0))
        finite = (cn[w:] - cn[:-w]) == 0
        self.mean = (c1[w:] - c1[:-w]) / w
        self.sd = np.sqrt(np.maximum((c2[w:] - c2[:-w]) / w - self.mean**2, 0.0))
        self.ok = finite & (self.mean >= MIN_BODY_WEIGHT_N) & (self.sd <= quiet_max_sd * self.mean)

    def _range(self, lo: int, hi: int | None) -> np.ndarray:
        """Quiet windows starting at or after sample ``lo`` and ending before sample ``hi``."""
        stop = len(self.ok) if hi is None else max(min(hi - self.width + 1, len(self.ok)), 0)
        return np.flatnonzero(self.ok[max(lo, 0) : stop]) + max(lo, 0)

    def stillest(self, lo: int = 0, hi: int | None = None) -> int | None:
        """The quiet window of smallest SD per mean in the range, or None."""
        idx = self._range(lo, hi)
        if not len(idx):
            return None
        return int(idx[np.argmin(self.sd[idx] / self.mean[idx])])

    def latest_still(self, lo: int = 0, hi: int | None = None) -> int | None:
        """The last quiet window in the range that is nearly as still as the stillest there (SD
        at most ``STILL_FACTOR`` times the smallest): the weighing just before a movement,
        without the movement's first, slow part. None when the range has no quiet window."""
        idx = self._range(lo, hi)
        if not len(idx):
            return None
        still = idx[self.sd[idx] <= STILL_FACTOR * float(np.min(self.sd[idx]))]
        return int(still[-1])

    def standing(self, i: int) -> QuietStanding:
        """Window ``i`` as :class:`QuietStanding` (times of its first and last sample)."""
        return QuietStanding(
            float(self.t[i]),
            float(self.t[i + self.width - 1]),
            float(self.mean[i]),
            float(self.sd[i]),
        )

    def describe_none(self) -> str:
        """Why no body weight: no window quiet enough (with the stillest one seen)."""
        crit = (
            f"no {self.window_s:g} s of quiet standing (all samples present, mean >= "
            f"{MIN_BODY_WEIGHT_N:g} N, SD <= {100 * self.max_sd:g} % of the mean)"
        )
        loaded = self.mean >= MIN_BODY_WEIGHT_N
        if not loaded.any():
            return crit
        share = np.where(loaded, self.sd / np.where(loaded, self.mean, 1.0), np.inf)
        i = int(np.argmin(share))
        return (
            f"{crit}; the stillest window, from {self.t[i]:.2f} s, varies by {100 * share[i]:.1f} %"
        )


def record_body_weight(
    windows: QuietWindows, *, given_N: float | None, mass_kg: float | None
) -> BodyWeight:
    """The body weight of a record: ``given_N`` when given, else the stillest quiet standing,
    else ``mass_kg`` x g when given, else unknown (module docstring)."""
    if given_N is not None:
        return BodyWeight(float(given_N), "given", "given by the caller")
    i = windows.stillest()
    if i is not None:
        q = windows.standing(i)
        note = (
            f"mean total force of the stillest {windows.window_s:g} s of quiet standing, "
            f"{q.start_s:.2f}–{q.stop_s:.2f} s (SD {q.sd_N:.1f} N, {100 * q.sd_share:.1f} %)"
        )
        return BodyWeight(q.mean_N, "quiet standing", note, q)
    why = windows.describe_none()
    if mass_kg is not None:
        return BodyWeight(
            float(mass_kg) * GRAVITY_MPS2, "subject mass", f"{why}: mass_kg x g used instead"
        )
    return BodyWeight(None, "none", why)


def flight_height_m(flight_s: float) -> float:
    """Jump height (m) of a ballistic flight of ``flight_s`` (s): ``g T² / 8``."""
    return GRAVITY_MPS2 * flight_s**2 / 8.0


def impulse_takeoff_velocity_mps(
    t: np.ndarray,
    f: np.ndarray,
    *,
    start: int,
    weight_N: float,
    floor_N: float,
    takeoff_s: float,
    flight_index: int,
) -> float | None:
    """Vertical take-off velocity (m/s) by impulse–momentum (module docstring): net force
    ``f - weight_N`` (N) summed over samples ``start .. flight_index`` (each the mean over its
    interval; ``flight_index`` a sample inside the flight), divided by the mass
    ``(weight_N - floor_N) / g``, plus ``g`` times the time from ``takeoff_s`` to the end of
    ``flight_index``'s interval. None when a sample is missing or the mass is not positive."""
    seg = np.asarray(f[start : flight_index + 1], dtype=float)
    mass = (weight_N - floor_N) / GRAVITY_MPS2
    if not np.isfinite(seg).all() or not mass > 0 or flight_index + 1 >= len(t):
        return None
    dt = float(np.median(np.diff(t[start : flight_index + 2])))
    impulse = float(np.sum(seg - weight_N)) * dt
    end_s = float(t[flight_index]) + dt / 2
    return impulse / mass + GRAVITY_MPS2 * (end_s - takeoff_s)


def impulse_height_m(takeoff_velocity_mps: float | None) -> float | None:
    """``v² / (2 g)`` (m) for an upward take-off velocity, else None."""
    if takeoff_velocity_mps is None or not takeoff_velocity_mps > 0:
        return None
    return takeoff_velocity_mps**2 / (2.0 * GRAVITY_MPS2)
