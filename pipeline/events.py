"""Jump events from the insoles' normal force: take-off, touchdown, landing peak, settling, and
the jump measures of force-plate tools (docs/model.md §13; body weight and measures §18).

A robust detection finds the flights; each event is then refined to the flight's own noise
floor (:mod:`pipeline.jump_timing`); body weight comes from quiet standing and the measures from
flight time and impulse (:mod:`pipeline.jump_measures`). Insoles read a few to ~20 N unloaded
and drift, so every level is relative to the flight's own baseline and to body weight BW:

1. The force is put on its uniform grid (missing rows become NaN,
   :func:`pipeline.io.gaps.on_uniform_grid`); ``total = left_force_N + right_force_N`` (or
   ``total_force_N``); NaN runs of at most ``max_gap_s`` are bridged linearly, longer ones stay
   unknown (never flight, never contact).
2. BW: given, else the stillest quiet standing, else ``mass_kg`` x g when given, else unknown
   (:func:`pipeline.jump_measures.record_body_weight`; where it came from is reported).
3. Candidate flights: runs with ``total < max(flight_level_N, flight_level_bw x BW)``; loaded
   runs shorter than ``min_contact_s`` inside them are noise and merged. A candidate is a jump
   when it has a take-off and a touchdown (it touches neither the record's ends nor a long gap)
   and lasts ``min_flight_s``–``max_flight_s``.
4. Coarse events: the first downward and last upward crossing of the candidate's median +
   ``max(threshold_N, threshold_bw x BW)``, linearly interpolated.
5. Refined events at the flight's noise floor, sub-sample (:mod:`pipeline.jump_timing`); per
   foot the same on each insole, with the flight's interior as that foot's floor. Where no floor
   crossing is found the coarse time stays and the jump is flagged ``"coarse_timing"``.
6. ``peak_landing_force_N``: the largest total force within ``peak_window_s`` after touchdown
   (stopping at the next take-off). ``settled_s``: the first sample after touchdown from which
   the force stays within ``±settle_band`` x BW for ``settle_hold_s``; None and the flag
   ``"not_settled"`` when that never happens before the next take-off or the end (and with an
   unknown BW, flag ``"no_body_weight"``).
7. Measures (:mod:`pipeline.jump_measures`): ``jump_height_flight_m``; with quiet standing
   before the jump, ``takeoff_velocity_mps``, ``jump_height_impulse_m`` and
   ``impulse_start_s``; for a rebound within ``max_contact_s`` of a landing,
   ``contact_time_s`` and ``rsi``.

Candidates that are not jumps and last at least ``min_contact_s`` are returned as
:class:`RejectedFlight` with their reason, so that nothing vanishes without a trace.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pipeline.constants import GRAVITY_MPS2
from pipeline.errors import JumplabError
from pipeline.filters import fill_short_gaps
from pipeline.flight_candidates import Flight, candidates, per_foot_times, time_events
from pipeline.io.gaps import on_uniform_grid
from pipeline.jump_measures import (
    BodyWeight,
    QuietWindows,
    flight_height_m,
    impulse_height_m,
    impulse_takeoff_velocity_mps,
    record_body_weight,
)
from pipeline.timeseries import Event, TimeSeries

QUIET_WINDOW_S = 1.0
"""Length of a quiet-standing window (s): the weighing second of force-plate protocols."""
QUIET_MAX_SD = 0.025
"""Quiet standing: SD of the total force at most this share of its mean (1). Force plates read
0.2–0.4 % in a weighing second; walking exports vary by 3.6 % and more even where the subject
stands between walks (docs/model.md §18)."""
WEIGHT_RATIO_RANGE = (0.6, 1.5)
"""Plausible standing insole force / (subject mass x g); outside it :func:`body_weight_warning`
warns (a mass in pounds reads about 0.45, a dead insole about 0.5)."""

REASON_SHORT = "shorter than min_flight_s"
REASON_LONG = "longer than max_flight_s"
REASON_STARTS_UNLOADED = "recording starts unloaded: no take-off observed"
REASON_ENDS_UNLOADED = "no touchdown before the end of the recording"
REASON_GAP_BEFORE = "missing samples before it: no take-off observed"
REASON_GAP_AFTER = "missing samples after it: no touchdown observed"


@dataclass(frozen=True)
class Jump:
    """One whole jump found in the insole force: times (s, the series' clock), forces (N),
    heights (m), velocities (m/s). ``None`` means "not available" (see ``flags``)."""

    takeoff_s: float
    touchdown_s: float
    flight_s: float
    peak_landing_force_N: float | None
    settled_s: float | None
    left_takeoff_s: float | None = None
    left_touchdown_s: float | None = None
    right_takeoff_s: float | None = None
    right_touchdown_s: float | None = None
    jump_height_flight_m: float | None = None
    takeoff_velocity_mps: float | None = None
    jump_height_impulse_m: float | None = None
    impulse_start_s: float | None = None
    contact_time_s: float | None = None
    rsi: float | None = None
    flags: tuple[str, ...] = ()

    def as_dict(self) -> dict[str, float | None | list[str]]:
        """Plain dict (JSON-ready; ``None`` stays ``None``)."""
        out: dict[str, float | None | list[str]] = {
            k: getattr(self, k) for k in self.__dataclass_fields__ if k != "flags"
        }
        out["flags"] = list(self.flags)
        return out


@dataclass(frozen=True)
class RejectedFlight:
    """A low-force interval not counted as a jump: start (s, the series' clock), duration (s)
    and why (one of the ``REASON_*`` sentences)."""

    start_s: float
    duration_s: float
    reason: str


@dataclass(frozen=True)
class JumpDetection:
    """What :func:`detect_jumps` found: the jumps, the intervals not counted, the body weight."""

    jumps: list[Jump]
    not_counted: list[RejectedFlight]
    body_weight: BodyWeight


def total_force_N(force: TimeSeries, *, max_gap_s: float) -> dict[str, np.ndarray]:
    """``{"total": (n,), "left": (n,), "right": (n,)}`` force (N), NaN runs of at most
    ``max_gap_s`` (s) bridged. Uses ``left_force_N`` + ``right_force_N`` when both exist (then a
    sample is NaN when either side is missing), otherwise ``total_force_N`` (no per-foot
    entries). ``force`` should be uniform (:func:`pipeline.io.gaps.on_uniform_grid`)."""
    rate = force.rate_hz
    max_gap = int(round(max_gap_s * rate)) if math.isfinite(rate) else 0
    if "left_force_N" in force and "right_force_N" in force:
        left, _ = fill_short_gaps(np.asarray(force["left_force_N"], dtype=float), max_gap)
        right, _ = fill_short_gaps(np.asarray(force["right_force_N"], dtype=float), max_gap)
        return {"total": left + right, "left": left, "right": right}
    if "total_force_N" in force:
        total, _ = fill_short_gaps(np.asarray(force["total_force_N"], dtype=float), max_gap)
        return {"total": total}
    raise JumplabError(
        "expected insole force channels left_force_N and right_force_N (or total_force_N), "
        f"found {', '.join(force.channels) or 'none'}",
        path=force.info.get("source"),
    )


def estimate_body_weight_N(time_s: np.ndarray, total_N: np.ndarray) -> float | None:
    """Body weight (N): the mean total force of the stillest quiet standing (``QUIET_WINDOW_S``,
    SD at most ``QUIET_MAX_SD`` of the mean; :mod:`pipeline.jump_measures`), None when the
    record has none."""
    windows = QuietWindows(
        time_s, total_N, quiet_window_s=QUIET_WINDOW_S, quiet_max_sd=QUIET_MAX_SD
    )
    return record_body_weight(windows, given_N=None, mass_kg=None).value_N


def body_weight_warning(force: TimeSeries, mass_kg: float) -> str | None:
    """A warning when the quiet-standing insole force (N, :func:`estimate_body_weight_N`) is not
    about ``mass_kg`` x g: outside ``WEIGHT_RATIO_RANGE``, ``mass_kg`` (subject.json) or an
    insole is wrong. None when it agrees or no quiet standing is found (the events stage
    reports that)."""
    grid = on_uniform_grid(force)
    weight = estimate_body_weight_N(grid.time, total_force_N(grid, max_gap_s=0.0)["total"])
    if weight is None:
        return None
    ratio = weight / (mass_kg * GRAVITY_MPS2)
    low, high = WEIGHT_RATIO_RANGE
    if low <= ratio <= high:
        return None
    return (
        f"the standing insole force ({weight:.0f} N) is {ratio:.2f} x mass_kg x g "
        f"({mass_kg:g} kg x g = {mass_kg * GRAVITY_MPS2:.0f} N), expected {low:g} to {high:g}: "
        "check mass_kg in subject.json (pounds?) and that both insoles read"
    )


def _settle_index(ok: np.ndarray, start: int, stop: int, hold: int) -> int | None:
    """First index ``s`` in ``[start, stop - hold]`` with ``ok[s : s + hold]`` all True."""
    if stop - start < hold:
        return None
    window = np.lib.stride_tricks.sliding_window_view(ok[start:stop], hold).all(axis=1)
    hits = np.flatnonzero(window)
    return start + int(hits[0]) if len(hits) else None


def _reason(c: Flight, n: int) -> str | None:
    """Why candidate ``c`` has no take-off or no touchdown, or None when it has both."""
    if c.takeoff_s is None:
        return REASON_STARTS_UNLOADED if c.a == 0 else REASON_GAP_BEFORE
    if c.touchdown_s is None:
        return REASON_ENDS_UNLOADED if c.b == n else REASON_GAP_AFTER
    return None


def detect_jumps(
    force: TimeSeries,
    *,
    body_weight_N: float | None = None,
    mass_kg: float | None = None,
    min_flight_s: float,
    max_flight_s: float,
    min_contact_s: float,
    flight_level_N: float,
    flight_level_bw: float,
    threshold_N: float,
    threshold_bw: float,
    floor_margin_s: float,
    floor_sd: float,
    floor_min_N: float,
    insole_samples: str,
    peak_window_s: float,
    settle_band: float,
    settle_hold_s: float,
    max_gap_s: float,
    max_contact_s: float,
) -> JumpDetection:
    """Jumps (whole flight phases) in an insole force record; see the module docstring.

    ``force``: ``left_force_N`` and ``right_force_N`` (or ``total_force_N``), N, on one clock
    (s). ``body_weight_N`` (N) replaces the quiet-standing estimate; ``mass_kg`` (kg) is used
    (x g) when there is no quiet standing. The other arguments are the events stage's
    parameters (pipeline/stages/s05_events.py, docs/interfaces.md "Manifests").
    """
    force = on_uniform_grid(force)
    t = force.time
    chans = total_force_N(force, max_gap_s=max_gap_s) if len(t) else {"total": np.zeros(0)}
    f = chans["total"]
    windows = QuietWindows(t, f, quiet_window_s=QUIET_WINDOW_S, quiet_max_sd=QUIET_MAX_SD)
    bw = record_body_weight(windows, given_N=body_weight_N, mass_kg=mass_kg)
    if len(t) < 3:
        return JumpDetection([], [], bw)
    dt = float(np.median(np.diff(t)))
    w = bw.value_N
    level = max(flight_level_N, flight_level_bw * w) if w else flight_level_N
    threshold = max(threshold_N, threshold_bw * w) if w else threshold_N
    floor_kw = {
        "margin_s": floor_margin_s,
        "floor_sd": floor_sd,
        "floor_min_N": floor_min_N,
        "samples": insole_samples,
    }

    rejected: list[RejectedFlight] = []
    flights: list[Flight] = []  # every candidate with a take-off or a touchdown, in order
    for c in candidates(f, level, int(math.ceil(min_contact_s / dt - 1e-9))):
        duration = (c.b - c.a) * dt
        if duration < min_contact_s:
            continue
        cut = c.a == 0 or not np.isfinite(f[c.a - 1]) or c.b == len(f) or not np.isfinite(f[c.b])
        if not cut and not min_flight_s <= duration <= max_flight_s:
            reason = REASON_SHORT if duration < min_flight_s else REASON_LONG
            rejected.append(RejectedFlight(float(t[c.a]), duration, reason))
            continue
        time_events(t, f, c, level=level, threshold=threshold, floor_kw=floor_kw)
        reason = _reason(c, len(f))
        if reason is None:
            flight = c.touchdown_s - c.takeoff_s
            if not min_flight_s <= flight <= max_flight_s:
                reason = REASON_SHORT if flight < min_flight_s else REASON_LONG
                rejected.append(RejectedFlight(c.takeoff_s, flight, reason))
                continue
        else:
            start = c.takeoff_s if c.takeoff_s is not None else float(t[c.a])
            stop = c.touchdown_s if c.touchdown_s is not None else float(t[c.b - 1]) + dt
            rejected.append(RejectedFlight(start, stop - start, reason))
        flights.append(c)

    jumps = _finish(
        t,
        f,
        chans,
        flights,
        windows,
        w,
        floor_kw=floor_kw,
        peak_window_s=peak_window_s,
        settle_band=settle_band,
        settle_hold_s=settle_hold_s,
        max_contact_s=max_contact_s,
    )
    rejected.sort(key=lambda r: r.start_s)
    return JumpDetection(jumps, rejected, bw)


def _finish(
    t: np.ndarray,
    f: np.ndarray,
    chans: dict[str, np.ndarray],
    flights: list[Flight],
    windows: QuietWindows,
    weight_N: float | None,
    *,
    floor_kw: dict,
    peak_window_s: float,
    settle_band: float,
    settle_hold_s: float,
    max_contact_s: float,
) -> list[Jump]:
    """The :class:`Jump` of every whole flight (steps 6 and 7); ``flights`` also holds the cut
    ones, whose touchdown may start a rebound's contact."""
    n = len(f)
    dt = float(np.median(np.diff(t)))
    hold = max(int(math.ceil(settle_hold_s / dt - 1e-9)), 1)
    ok = np.isfinite(f) & (np.abs(f - weight_N) <= settle_band * weight_N) if weight_N else None
    jumps: list[Jump] = []
    for j, c in enumerate(flights):
        if c.takeoff_s is None or c.touchdown_s is None:
            continue
        prev = flights[j - 1] if j > 0 else None
        next_start = flights[j + 1].first_flight if j + 1 < len(flights) else n
        flags = list(c.flags)
        k_td = c.first_contact
        stop = min(next_start, k_td + max(int(round(peak_window_s / dt)), 1))
        peak = float(np.nanmax(f[k_td:stop])) if stop > k_td else None
        settled = None
        if ok is None:
            flags.append("no_body_weight")
        else:
            s = _settle_index(ok, k_td, next_start, hold)
            settled = None if s is None else float(t[s])
            if settled is None:
                flags.append("not_settled")
        flight = c.touchdown_s - c.takeoff_s
        measures = _measures(t, f, c, prev, windows, flight, max_contact_s)
        jumps.append(
            Jump(
                takeoff_s=c.takeoff_s,
                touchdown_s=c.touchdown_s,
                flight_s=flight,
                peak_landing_force_N=peak,
                settled_s=settled,
                **per_foot_times(t, chans, c, floor_kw),
                **measures,
                flags=tuple(flags),
            )
        )
    return jumps


def _measures(
    t: np.ndarray,
    f: np.ndarray,
    c: Flight,
    prev: Flight | None,
    windows: QuietWindows,
    flight_s: float,
    max_contact_s: float,
) -> dict[str, float | None]:
    """Step 7 for the whole flight ``c`` after ``prev`` (the candidate before it, or None)."""
    height = flight_height_m(flight_s)
    out: dict[str, float | None] = {"jump_height_flight_m": height}
    contact_from = prev.first_contact if prev is not None else 0
    quiet = windows.latest_still(contact_from, c.first_flight)
    if quiet is not None and c.floor is not None:
        v = impulse_takeoff_velocity_mps(
            t,
            f,
            start=quiet,
            weight_N=float(windows.mean[quiet]),
            floor_N=c.floor.floor_N,
            takeoff_s=c.takeoff_s,
            flight_index=c.floor.interior[0],
        )
        out["takeoff_velocity_mps"] = v
        out["jump_height_impulse_m"] = impulse_height_m(v)
        out["impulse_start_s"] = float(t[quiet])
    elif prev is not None and prev.touchdown_s is not None:
        contact = c.takeoff_s - prev.touchdown_s
        if contact <= max_contact_s:
            out["contact_time_s"] = contact
            out["rsi"] = height / contact
    return out


def with_jump_events(series: TimeSeries, jumps: list[Jump]) -> TimeSeries:
    """A copy of ``series`` with ``takeoff``, ``touchdown`` and ``settled`` Events (s) added for
    every observed time of ``jumps``."""
    events = [
        Event(value, name)
        for jump in jumps
        for name, value in (
            ("takeoff", jump.takeoff_s),
            ("touchdown", jump.touchdown_s),
            ("settled", jump.settled_s),
        )
        if value is not None
    ]
    return series.with_events(events)


def classify_jump_direction(
    jumps: list[Jump], com: TimeSeries | None, *, min_forward_m: float = 0.15
) -> list[str]:
    """Per jump ``"forward"``, ``"vertical"`` or ``"unknown"`` from the CoM's forward travel.

    The forward displacement is ``com_x(touchdown) - com_x(takeoff)`` (m, lab frame x forward,
    channel ``com_m`` (n, 3) or ``com_x_m`` (n,), same clock as the jumps, linear
    interpolation). ``>= min_forward_m`` is forward, ``|dx| < min_forward_m`` vertical;
    backward travel, a jump without both times, a missing CoM or NaN at either time is unknown.
    """
    if com is None:
        return ["unknown"] * len(jumps)
    if "com_m" in com:
        x = np.asarray(com["com_m"], dtype=float)[:, 0]
    elif "com_x_m" in com:
        x = np.asarray(com["com_x_m"], dtype=float)
    else:
        raise JumplabError(
            f"expected a CoM channel com_m or com_x_m, found {', '.join(com.channels) or 'none'}"
        )
    out = []
    for jump in jumps:
        if jump.takeoff_s is None or jump.touchdown_s is None:
            out.append("unknown")
            continue
        x0, x1 = np.interp(
            [jump.takeoff_s, jump.touchdown_s], com.time, x, left=np.nan, right=np.nan
        )
        dx = x1 - x0
        if not np.isfinite(dx) or dx <= -min_forward_m:
            out.append("unknown")
        else:
            out.append("forward" if dx >= min_forward_m else "vertical")
    return out
