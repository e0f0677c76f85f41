"""Take-off and touchdown at the flight's own noise floor, with sub-sample timing (docs/model.md
§13, step 5).

The threshold crossings of :func:`pipeline.events.detect_jumps` find a flight robustly but lag
the physical events by the time the force needs to change by the threshold (tens of N): on a
slow take-off that is 10–14 ms. Here each event is moved to where the force leaves (take-off)
or meets (touchdown) the noise floor of the flight itself:

1. **Floor.** The flight's interior — the samples between the coarse take-off and touchdown,
   ``margin_s`` in from each (the force is still settling there) — gives the unloaded reading
   of this flight (an insole's offset, wherever it has drifted to): its mean and SD. A sample
   is loaded above ``mean + max(floor_sd x SD, largest excess in the interior, floor_min_N)``.
2. **Last and first loaded samples.** From the interior's first sample back, the first sample
   above the level is the last loaded sample before take-off (A); from the interior's last
   sample forward, the first sample above it is the first loaded sample after touchdown (A).
   Walking outward from inside the flight, noise spikes within the flight never end it.
3. **Sub-sample time.** With ``samples = "interval_mean"`` each sample is read as the mean
   force over its interval, centred on its time (a sensor that integrates over its sampling
   interval; at 1 kHz the difference from a point sample is below 1 ms). The event lies inside A or, at take-off, possibly in the next
   sample, whose small share of the tail is below the level. Near the event the force above
   the floor is modelled as a power of the time from it, ``F - floor ∝ |t - t*|^p``:
   ``p = TAKEOFF_EXPONENT`` (2: the foot rolls off the toes, force and its rate vanish
   together) and ``p = TOUCHDOWN_EXPONENT`` (1: the impact loads at a finite rate). The ratio
   of the excess in A (plus the non-negative excess of its neighbour on the flight side, which
   may hold a sliver of the event below the level) to the excess in a fully loaded reference
   sample — the one before A at take-off, the second after A at touchdown, since the first
   after A still holds the heel-strike transient — fixes the loaded share ``s`` of A (in sample
   intervals) by that model; when the force has already peaked in the first sample after A (at
   10–25 Hz the rise is shorter than two samples), that first one is the reference. ``s`` is bounded to [0, 1] at
   touchdown (the sample before an impact shows no load at all) and at take-off to 1 plus the
   sliver the next sample's own excess implies by the same model (at most 2): a push that does
   not fall towards its end (its peak in A, at 10–20 Hz) is released at the end of A.

With ``samples = "point"`` (the default) each sample is the force at its time: the same power
laws and reference samples give the event's distance ``u`` (in intervals, within [0, 1]) from
the event sample directly, ``(u / (u + ref))^p`` = the ratio of their excesses, no slivers.
Point samples are the default because the leg compression (:mod:`pipeline.leg_kinematics`)
reads the same force as instants: one reading of an insole sample in the whole pipeline
(docs/model.md §13). Moticon does not document which one the OpenGo's is.

The exponents and the choice of reference samples were set on the force-plate jumps of
``tests/data`` (docs/validation.md "Event timing against force plates"), the only real jumps
the project has; the residual errors are listed there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

SAMPLE_KINDS = ("point", "interval_mean")
TAKEOFF_EXPONENT = 2.0
"""Power of the time to take-off with which the force falls to the floor (1)."""
TOUCHDOWN_EXPONENT = 1.0
"""Power of the time since touchdown with which the force rises from the floor (1)."""
_BISECTIONS = 60


@dataclass(frozen=True)
class FlightFloor:
    """The unloaded reading of one flight: mean ``floor_N`` and SD ``sd_N`` of its interior
    (N), the height ``level_above_N`` (N) above the floor from which a sample counts as loaded,
    and the ``interior`` (start, stop) sample range they come from; ``samples`` says what a
    sample is: ``"point"`` (the force at its time) or ``"interval_mean"`` (step 3)."""

    floor_N: float
    sd_N: float
    level_above_N: float
    interior: tuple[int, int]
    samples: str

    def loaded(self, value: float) -> bool:
        """Whether a force (N) is above the floor's level (False for NaN)."""
        return bool(value > self.floor_N + self.level_above_N)


def flight_floor(
    t: np.ndarray,
    f: np.ndarray,
    first_flight: int,
    first_contact: int,
    *,
    margin_s: float,
    floor_sd: float,
    floor_min_N: float,
    samples: str,
) -> FlightFloor | None:
    """The floor of the flight whose coarse flight samples are ``first_flight`` up to (not
    including) ``first_contact`` on the uniform times ``t`` (s) and force ``f`` (N); None when
    the flight holds no finite sample. The interior drops ``margin_s`` at each end, or nothing
    when fewer than 3 samples would remain. The level is the largest of ``floor_sd`` SDs, the
    interior's largest excess over its mean and ``floor_min_N``: no sample of the flight's
    interior counts as loaded, however few samples estimate the SD."""
    dt = float(np.median(np.diff(t)))
    m = int(math.ceil(margin_s / dt - 1e-9))
    a, b = first_flight + m, first_contact - m
    if b - a < 3:
        a, b = first_flight, first_contact
    fi = f[a:b][np.isfinite(f[a:b])]
    if not len(fi):
        return None
    floor = float(np.mean(fi))
    sd = float(np.std(fi, ddof=1)) if len(fi) > 1 else 0.0
    level = max(floor_sd * sd, float(np.max(fi)) - floor, floor_min_N)
    if samples not in SAMPLE_KINDS:
        raise ValueError(f"samples must be one of {SAMPLE_KINDS}, got {samples!r}")
    return FlightFloor(floor, sd, level, (a, b), samples)


def _share(ratio: float, p: float, ref: int, cap: float) -> float:
    """Loaded share ``s`` (sample intervals) of the event sample whose excess, over that of the
    sample ``ref`` intervals further into the contact, is ``ratio``, for a force ∝ distance^p
    from the event: ``s^(p+1) / ((s+ref)^(p+1) - (s+ref-1)^(p+1)) = ratio``, s in [0, cap]."""

    def h(s: float) -> float:
        return s ** (p + 1) / ((s + ref) ** (p + 1) - (s + ref - 1) ** (p + 1)) - ratio

    if not ratio > 0:
        return 0.0
    if h(cap) <= 0:
        return cap
    lo, hi = 0.0, cap
    for _ in range(_BISECTIONS):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if h(mid) < 0 else (lo, mid)
    return 0.5 * (lo + hi)


def _point_share(excess: float, ref_excess: float, p: float, ref: int) -> float:
    """Distance ``u`` (sample intervals, in [0, 1]) from the event to a point sample whose
    excess over that of the sample ``ref`` intervals further into the contact is the ratio
    for a force ∝ distance^p from the event: ``(u / (u + ref))^p = ratio``."""
    if not excess > 0:
        return 0.0
    if not ref_excess > excess:  # no rise to read (a plateau, or the record ends): halfway
        return 0.5
    q = (excess / ref_excess) ** (1.0 / p)
    return min(1.0, ref * q / (1.0 - q))


def _excess(f: np.ndarray, floor: FlightFloor, i: int) -> float:
    """Force above the floor at sample ``i`` (N); NaN outside the record."""
    if not 0 <= i < len(f):
        return math.nan
    return float(f[i] - floor.floor_N)


def _positive(x: float) -> float:
    """``x`` where it is a positive number, else 0."""
    return x if x > 0 else 0.0


def takeoff_time(t: np.ndarray, f: np.ndarray, floor: FlightFloor) -> float | None:
    """The time (s) the force leaves the floor going into the flight (module docstring); None
    when no loaded sample precedes the flight (it starts the record or follows a gap)."""
    i = floor.interior[0]
    while i > 0 and np.isfinite(f[i - 1]) and not floor.loaded(f[i - 1]):
        i -= 1
    a = i - 1
    if a < 0 or not np.isfinite(f[a]):
        return None
    dt = float(t[a + 1] - t[a]) if a + 1 < len(t) else float(t[a] - t[a - 1])
    if floor.samples == "point":
        return float(
            t[a]
            + dt * _point_share(_excess(f, floor, a), _excess(f, floor, a - 1), TAKEOFF_EXPONENT, 1)
        )
    e_a, sliver = _excess(f, floor, a), _positive(_excess(f, floor, a + 1))
    ref = _excess(f, floor, a - 1)
    # the next sample's own excess bounds how far the tail can reach into it
    cap = 1.0 + _share(sliver / e_a, TAKEOFF_EXPONENT, 1, 1.0)
    s = _share((e_a + sliver) / ref if ref > 0 else math.inf, TAKEOFF_EXPONENT, 1, cap)
    return float(t[a] - dt / 2 + s * dt)


def touchdown_time(t: np.ndarray, f: np.ndarray, floor: FlightFloor) -> float | None:
    """The time (s) the force meets the floor and rises out of it (module docstring); None when
    no loaded sample follows the flight (the record or a gap ends it)."""
    n = len(f)
    k = floor.interior[1]
    while k < n and np.isfinite(f[k]) and not floor.loaded(f[k]):
        k += 1
    if k >= n or not np.isfinite(f[k]):
        return None
    dt = float(t[k] - t[k - 1]) if k > 0 else float(t[k + 1] - t[k])
    if floor.samples == "point":
        e_k, nxt, ref = (_excess(f, floor, i) for i in (k, k + 1, k + 2))
        if ref >= nxt > 0:  # still rising two samples on: past the heel-strike transient
            return float(t[k] - dt * _point_share(e_k, ref, TOUCHDOWN_EXPONENT, 2))
        return float(t[k] - dt * _point_share(e_k, nxt, TOUCHDOWN_EXPONENT, 1))
    here = _excess(f, floor, k) + _positive(_excess(f, floor, k - 1))
    nxt, ref = _excess(f, floor, k + 1), _excess(f, floor, k + 2)
    if ref >= nxt > 0:  # still rising two samples on: past the heel-strike transient
        s = _share(here / ref, TOUCHDOWN_EXPONENT, 2, 1.0)
    elif nxt > 0:  # peaked within the next sample (or the record ends): that one
        s = _share(here / nxt, TOUCHDOWN_EXPONENT, 1, 1.0)
    else:
        s = 1.0
    return float(t[k] + dt / 2 - s * dt)
