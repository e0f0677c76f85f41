"""Candidate flights in a total insole force and their take-off and touchdown times (docs/model.md
§13, steps 3–5): the robust threshold detection, then the refinement at the flight's noise
floor of :mod:`pipeline.jump_timing`, on the total force and per foot."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pipeline.filters import runs
from pipeline.jump_timing import FlightFloor, flight_floor, takeoff_time, touchdown_time


@dataclass
class Flight:
    """One candidate while it is worked on: sample range ``[a, b)`` below the flight level."""

    a: int
    b: int
    takeoff_s: float | None = None
    touchdown_s: float | None = None
    first_flight: int = 0
    first_contact: int = 0
    floor: FlightFloor | None = None
    flags: list[str] = field(default_factory=list)


def crossing(t: np.ndarray, f: np.ndarray, i: int, level: float) -> float | None:
    """Time (s) where ``f`` passes ``level`` between samples ``i`` and ``i + 1`` (linear)."""
    if not 0 <= i < len(f) - 1:
        return None
    f0, f1 = f[i], f[i + 1]
    if not (np.isfinite(f0) and np.isfinite(f1)) or f0 == f1:
        return None
    return float(t[i] + (level - f0) / (f1 - f0) * (t[i + 1] - t[i]))


def candidates(f: np.ndarray, level: float, min_contact: int) -> list[Flight]:
    """Runs below ``level`` with loaded runs shorter than ``min_contact`` samples merged."""
    finite = np.isfinite(f)
    low = finite & (f < level)
    c_start, c_stop = runs(finite & ~low)
    for a, b in zip(c_start, c_stop, strict=True):
        if a > 0 and b < len(f) and low[a - 1] and low[b] and b - a < min_contact:
            low[a:b] = True
    return [Flight(int(a), int(b)) for a, b in zip(*runs(low), strict=True)]


def time_events(
    t: np.ndarray, f: np.ndarray, c: Flight, *, level: float, threshold: float, floor_kw: dict
) -> None:
    """Coarse (step 4) then refined (step 5) take-off and touchdown of candidate ``c`` on the
    uniform times ``t`` (s) and total force ``f`` (N), in place; either stays None where the
    record or a gap hides it. ``level``: the candidate level (N); ``threshold``: the coarse
    events' height above the candidate's median (N); ``floor_kw``: the keywords of
    :func:`pipeline.jump_timing.flight_floor`."""
    n = len(f)
    cut_start = c.a == 0 or not np.isfinite(f[c.a - 1])
    cut_end = c.b == n or not np.isfinite(f[c.b])
    lvl = min(float(np.median(f[c.a : c.b])) + threshold, level)
    below = np.flatnonzero(f[c.a : c.b] < lvl) + c.a
    c.first_flight, c.first_contact = int(below[0]), int(below[-1]) + 1
    c.floor = flight_floor(t, f, c.first_flight, c.first_contact, **floor_kw)
    if not cut_start:
        coarse = crossing(t, f, c.first_flight - 1, lvl)
        fine = takeoff_time(t, f, c.floor) if c.floor is not None else None
        c.takeoff_s = fine if fine is not None else coarse
        if fine is None:
            c.flags.append("coarse_timing")
    if not cut_end:
        coarse = crossing(t, f, c.first_contact - 1, lvl)
        fine = touchdown_time(t, f, c.floor) if c.floor is not None else None
        c.touchdown_s = fine if fine is not None else coarse
        if fine is None and "coarse_timing" not in c.flags:
            c.flags.append("coarse_timing")


def per_foot_times(
    t: np.ndarray, chans: dict[str, np.ndarray], c: Flight, floor_kw: dict
) -> dict[str, float | None]:
    """Per-foot refined take-off and touchdown (step 5): each insole's floor over the flight."""
    out: dict[str, float | None] = {}
    for side in ("left", "right") if "left" in chans else ():
        fs = chans[side]
        floor = flight_floor(t, fs, c.first_flight, c.first_contact, **floor_kw)
        out[f"{side}_takeoff_s"] = takeoff_time(t, fs, floor) if floor is not None else None
        out[f"{side}_touchdown_s"] = touchdown_time(t, fs, floor) if floor is not None else None
    return out
