"""Leg compression of a landing from the insole force (force-platform method; docs/model.md §2–3).

The stiffness fit (:mod:`pipeline.stiffness`) needs the leg compression ``r_td - r(t)`` to well
under a millimetre over a descent of about 0.1 s, which the Kinect (30 Hz, 6 Hz zero-lag
low-pass in the com stage) cannot give. Here the vertical CoM motion comes from Newton's law on
the insoles' total normal force F, at the insoles' own sample times (no resampling of the
force). The accuracy of each step on generated jumps, and why each choice was made:
docs/validation.md "Leg compression".

1. Force scale, per jump. The unloaded reading (offset, N) is the mean force during the
   flight (its first and last sample left out; a mean, not a median, of the 1 N-quantised
   export); the quiet standing before the jump is the last ``QUIET_S`` (1 s) before take-off in
   which the total force stays within ``QUIET_BAND`` (±5 %) of the record's body weight
   (:func:`pipeline.events.estimate_body_weight_N`), less its last ``QUIET_MARGIN_S``; its
   mean, offset removed, is the standing force S (= m g). The vertical CoM acceleration is
   ``a = g ((F - offset) / S - 1)``: the insoles' gain error and slow drift cancel, and no mass
   is needed. The force kept (``grf_N``) is ``F - offset`` on the insoles' scale;
   :mod:`pipeline.stiffness` converts it to newtons with the subject's mass, ``grf_N m g / S``.
2. Take-off: the root of the cubic through the last four loaded samples (force above
   ``CONTACT_FORCE_N``); touchdown: the time from which the compression makes F/compression of
   the first four contact samples a straight line in the compression (a spring whose stiffness
   changes smoothly with the compression, as docs/model.md §2 has it; the force rises from zero
   at touchdown). Both are sub-sample times.
3. Touchdown velocity from the flight time T: ``vy_td = -g T / 2`` (ballistic flight landing at
   the take-off height, as a vertical jump does).
4. Contact: one cubic spline of F through (touchdown, 0) and the contact samples, integrated
   exactly twice from (touchdown, vy_td). A person's force is smooth through the lowest point
   of the CoM (and so is the virtual human's: its eccentric stiffness fades as the leg stops
   lengthening, docs/model.md §3), so one spline serves descent and ascent alike. The lowest
   point is where the integrated velocity turns upward, between two samples.
5. Ascent: the samples after the lowest point are anchored where the subject stands still
   again: from
   ``STILL_AFTER_S`` after the ascent velocity, past its peak, first falls below ``SLOW_MPS``, to
   the end of the series (the paper's subjects stood still 3-5 s after each jump), provided the
   force stays there within ``QUIET_BAND`` of S, as in the quiet standing of step 1 (after an
   unstable landing — a step, a fall — it does not, and there is no anchor). Errors are
   modelled (:class:`_Errors`): the force noise, white with the SD of the quiet standing's first
   differences, makes the velocity error a random walk from touchdown on; the flight time and
   touchdown have SDs ``FLIGHT_TIME_SD_S`` and ``TOUCHDOWN_SD_S``. The mean integrated velocity
   in the still window, z, is an error (the true one is zero, ± ``STILL_SPEED_SD_MPS``); each
   ascent sample's velocity error is estimated from it by its covariance with z under that
   model, Cov(e, z) / Var(z) z, and removed (with its integral from the drop). Early samples,
   whose error is mostly the one inherited at the lowest point, get part of z; samples near the
   window get all of it.

Outputs are the CoM drop below its touchdown height ``com_drop_m`` (= r_td - r for a vertical
jump, whose CoM moves along the leg), its modelled 1-σ error ``com_drop_sd_m`` (step 5, before
the anchor: the stiffness fit weights the ascent with it) and the vertical CoM velocity
``com_vy_mps`` (= r'), SI units, at the insole sample times from the first loaded sample for
``LANDING_SERIES_S``.

The absolute leg length comes from the Kinect at low frequency (:func:`touchdown_radius`),
which also checks the integration against an independent measurement.
"""

from __future__ import annotations

import math

import numpy as np

from pipeline.constants import GRAVITY_MPS2
from pipeline.errors import JumplabError
from pipeline.timeseries import TimeSeries

CONTACT_FORCE_N = 10.0
"""Offset-corrected total force above which a foot loads the insole (N): 5x the noise of two."""
PARTIAL_NOISE_SDS = 2.0
"""A sample below ``CONTACT_FORCE_N`` but more than this many force-noise SDs above zero is
partly loaded: the take-off may lie after it, the touchdown before it."""
QUIET_S = 1.0
QUIET_BAND = 0.05
QUIET_MARGIN_S = 0.2
"""The quiet window ends this long (s) before the force leaves the band: a countermovement
starts smoothly, and its first tens of ms inside the band would bias S."""
TOUCHDOWN_SAMPLES = 4
SLOW_MPS = 0.05
STILL_AFTER_S = 0.2
"""The subject stands still from this long (s) after the ascent velocity, past its peak, first
falls below ``SLOW_MPS`` (m/s) (module docstring, step 5)."""
STILL_SPEED_SD_MPS = 0.001
"""SD of the true vertical CoM velocity while standing still (m/s): the anchor's own error."""
FLIGHT_TIME_SD_S = 0.43e-3
TOUCHDOWN_SD_S = 0.25e-3
"""SDs (s) of the refined flight time and touchdown: the touchdown velocity's and the drop's
error (step 5). Constants, not per-jump estimates (docs/validation.md "Leg compression")."""
LANDING_SERIES_S = 1.2
FUSION_S = (0.0, 0.6)
"""Interval after touchdown (s) over which the Kinect leg length is matched (touchdown_radius)."""
FUSION_TOLERANCE_M = 0.025
"""Largest 90th-percentile disagreement (m) between the Kinect r and r_td - drop: beyond it the
force-derived drop is not trusted (above what the 6 Hz Kinect misses at the lowest point)."""


class _Spline:
    """Cubic spline of the force (N) on sample times; velocity and height from (t0, vy0, 0)."""

    def __init__(self, t: np.ndarray, force: np.ndarray, scale: float, t0: float, vy0: float):
        from scipy.interpolate import CubicSpline

        self.f = CubicSpline(t, force, extrapolate=True)
        self.i1, self.i2 = self.f.antiderivative(1), self.f.antiderivative(2)
        self.scale, self.t0, self.vy0 = scale, t0, vy0

    def vy(self, t):
        """Vertical CoM velocity (m/s): vy0 + ∫ a, a = g (F / S - 1)."""
        g = GRAVITY_MPS2
        return self.vy0 + g * (self.i1(t) - self.i1(self.t0)) / self.scale - g * (t - self.t0)

    def y(self, t):
        """Vertical CoM position relative to t0 (touchdown) (m), up positive."""
        g, dt = GRAVITY_MPS2, np.asarray(t) - self.t0
        area = self.i2(t) - self.i2(self.t0) - self.i1(self.t0) * dt
        return self.vy0 * dt + g * area / self.scale - 0.5 * g * dt**2


def quiet_before(
    force: np.ndarray, takeoff_index: int, body_weight_N: float, n_quiet: int, n_margin: int
):
    """Indices (start, stop) of the quiet standing before ``takeoff_index``: the last run of
    at least ``n_quiet + n_margin`` samples whose force (N) all lie within ``QUIET_BAND`` of
    ``body_weight_N``, without its last ``n_margin``; None when there is no such run."""
    ok = np.isfinite(force[:takeoff_index]) & (
        np.abs(force[:takeoff_index] - body_weight_N) <= QUIET_BAND * body_weight_N
    )
    run, end = 0, takeoff_index
    for i in range(takeoff_index - 1, -1, -1):
        if not ok[i]:
            run, end = 0, i
            continue
        run += 1
        if run == n_quiet + n_margin:
            return end - n_margin - n_quiet, end - n_margin
    return None


def _takeoff_time(t: np.ndarray, force: np.ndarray, k: int, partial_N: float) -> float:
    """Root (s) after t_k of the cubic through samples k-3..k (last loaded sample k).

    The root is sought up to the next sample, or the one after it when the next one is partly
    loaded (force above ``partial_N``, N). A cubic, not a quadratic
    (docs/validation.md "Leg compression").
    """
    end = t[k + 2] if force[k + 1] > partial_N and k + 2 < t.size else t[k + 1]
    coef = np.polyfit(t[k - 3 : k + 1] - t[k], force[k - 3 : k + 1], 3)
    roots = np.roots(coef)
    roots = roots[np.isreal(roots)].real + t[k]
    roots = roots[(roots >= t[k]) & (roots <= end)]
    if roots.size:
        return float(roots.min())
    slope = (force[k] - force[k - 1]) / (t[k] - t[k - 1])
    return float(np.clip(t[k] - force[k] / slope, t[k], end)) if slope < 0 else float(t[k])


def _contact(t, force, i1, n, td, t_to, scale) -> _Spline:
    """Contact spline through (td, 0) and samples i1..i1+n-1, from vy = -g T / 2 at td."""
    vy_td = -GRAVITY_MPS2 * (td - t_to) / 2
    ts = np.concatenate([[td], t[i1 : i1 + n]])
    return _Spline(ts, np.concatenate([[0.0], force[i1 : i1 + n]]), scale, td, vy_td)


def _touchdown_time(t, force, i1, t_to, scale, n_spline, partial_N: float) -> float:
    """Touchdown (s) in [t_i1-1, t_i1): F/drop of the first samples straight in the drop.

    From t_i1-2 on when sample i1-1 is partly loaded (force above ``partial_N``, N).
    """
    n = TOUCHDOWN_SAMPLES

    def misfit(td: float) -> float:
        drop = -_contact(t, force, i1, n_spline, td, t_to, scale).y(t[i1 : i1 + n])
        k = force[i1 : i1 + n] / drop
        design = np.column_stack([np.ones(n), drop])
        coef, *_ = np.linalg.lstsq(design, k, rcond=None)
        return float(np.sum((k - design @ coef) ** 2) / np.mean(k) ** 2)

    partial = force[i1 - 1] > partial_N and i1 >= 2
    lo, hi = float(t[i1 - 2] if partial else t[i1 - 1]), float(t[i1]) - 1e-5
    grid = np.linspace(lo, hi, 81 if partial else 41)
    best = int(np.argmin([misfit(g) for g in grid]))
    a, b = grid[max(best - 1, 0)], grid[min(best + 1, len(grid) - 1)]
    from scipy.optimize import minimize_scalar

    return float(minimize_scalar(misfit, bounds=(a, b), method="bounded").x)


def landing_from_force(
    time_s: np.ndarray,
    total_N: np.ndarray,
    takeoff_s: float,
    touchdown_s: float,
    body_weight_N: float,
) -> TimeSeries | None:
    """Vertical CoM drop and velocity after one touchdown from the insole force (module doc).

    Parameters
    ----------
    time_s, total_N
        Insole sample times (s, any clock) and total normal force (N); NaN samples (empty
        export rows) are left out, not bridged: a bridged sample next to touchdown would be
        taken for the first contact.
    takeoff_s, touchdown_s
        The jump's take-off and touchdown (s) from :func:`pipeline.events.detect_jumps`.
    body_weight_N
        The record's body weight on the insoles' scale (N), to find the quiet standing.

    Returns
    -------
    TimeSeries or None
        Time = seconds since the refined touchdown at the insole samples from the first loaded
        one for ``LANDING_SERIES_S``; channels ``grf_N`` (offset removed, insole scale),
        ``com_drop_m``, ``com_drop_sd_m``, ``com_vy_mps``. ``info``: ``touchdown_s``,
        ``takeoff_s`` (refined, on the input clock), ``touchdown_vy_mps``, ``lowest_s`` (since
        touchdown), ``com_drop_lowest_m``, ``standing_force_N`` (S), ``force_offset_N``,
        ``quiet_s`` (start, stop on the input clock), ``force_noise_N`` (quiet standing),
        ``still_velocity_mps`` (z of step 5; NaN when the subject is not still in the series).
        None when the jump lacks a quiet standing before it, four loaded samples before the
        flight, three after it, or finite samples after touchdown.
    """
    measured = np.isfinite(np.asarray(total_N, dtype=float))
    t = np.asarray(time_s, dtype=float)[measured]
    f = np.asarray(total_N, dtype=float)[measured]
    rate = 1.0 / float(np.median(np.diff(t)))
    i_to, i_td = int(np.searchsorted(t, takeoff_s)), int(np.searchsorted(t, touchdown_s))
    flight = f[i_to:i_td]
    n_after = int(round(LANDING_SERIES_S * rate))
    if i_to < 3 or i_td + n_after > len(t) or flight.size < 2 or not np.isfinite(flight).any():
        return None
    inner = flight[1:-1] if flight.size > 4 else flight  # the end samples may still be loaded
    offset = float(np.nanmean(inner))
    quiet = quiet_before(
        f,
        i_to,
        body_weight_N,
        max(int(round(QUIET_S * rate)), 2),
        int(round(QUIET_MARGIN_S * rate)),
    )
    if quiet is None:
        return None
    force = f - offset
    scale = float(np.mean(force[quiet[0] : quiet[1]]))
    noise_N = float(np.std(np.diff(force[quiet[0] : quiet[1]])) / math.sqrt(2.0))
    partial_N = PARTIAL_NOISE_SDS * noise_N
    mid = (i_to + i_td) // 2
    loaded = force > CONTACT_FORCE_N
    before = np.flatnonzero(loaded[:mid])
    after = np.flatnonzero(loaded[mid:]) + mid
    if before.size == 0 or after.size == 0 or before[-1] < quiet[1] + 2:
        return None
    k_to, i1 = int(before[-1]), int(after[0])
    idx = np.arange(i1, i1 + n_after)
    if not np.isfinite(force[k_to - 3 : k_to + 1]).all() or not np.isfinite(force[idx]).all():
        return None
    t_to = _takeoff_time(t, force, k_to, partial_N)
    n_spline = TOUCHDOWN_SAMPLES + 2
    td = _touchdown_time(t, force, i1, t_to, scale, n_spline, partial_N)

    contact = _contact(t, force, i1, n_after, td, t_to, scale)
    t_low = _turning(contact, td, float(t[idx[-1]]))
    if t_low is None:
        return None
    y_low = float(contact.y(t_low))
    n_ecc = int(np.sum(t[idx] < t_low))
    con_t = t[idx[n_ecc:]]
    errors = _Errors(noise_N, scale, rate, td - t_to, t_low - td)
    vy, y = contact.vy(t[idx]), contact.y(t[idx])
    still = _still(con_t, vy[n_ecc:], force[idx[n_ecc:]], scale)
    z = math.nan
    if still.any():  # the ascent anchored where the subject stands still (step 5)
        z = float(np.mean(vy[n_ecc:][still]))
        vy[n_ecc:], y[n_ecc:] = errors.anchored(
            con_t - t_low, vy[n_ecc:], y[n_ecc:], con_t[still] - t_low, z
        )
    drop_sd = errors.drop_sd(t[idx] - td)
    return TimeSeries(
        t[idx] - td,
        {"grf_N": force[idx], "com_drop_m": -y, "com_vy_mps": vy, "com_drop_sd_m": drop_sd},
        {"grf_N": "N", "com_drop_m": "m", "com_vy_mps": "m/s", "com_drop_sd_m": "m"},
        info={
            "touchdown_s": td,
            "takeoff_s": t_to,
            "touchdown_vy_mps": -GRAVITY_MPS2 * (td - t_to) / 2,
            "lowest_s": t_low - td,
            "com_drop_lowest_m": -y_low,
            "standing_force_N": scale,
            "force_offset_N": offset,
            "quiet_s": (float(t[quiet[0]]), float(t[quiet[1] - 1])),
            "force_noise_N": errors.force_noise_N,
            "still_velocity_mps": z,
        },
    )


def _still(t: np.ndarray, vy: np.ndarray, force: np.ndarray, scale: float) -> np.ndarray:
    """Mask of the ascent samples (times ``t``, s; velocity ``vy``, m/s) where the subject stands
    still: from ``STILL_AFTER_S`` after the first sample past the peak of vy with vy <
    ``SLOW_MPS`` to the end of the series (module docstring, step 5). All False without one, or
    when the force (N, offset removed) there leaves ``QUIET_BAND`` of the standing force
    ``scale``: a subject stepping or falling after the landing is not standing still, whatever
    the integrated velocity says (docs/validation.md "Leg compression")."""
    peak = int(np.argmax(vy))
    slow = np.flatnonzero((np.arange(vy.size) > peak) & (vy < SLOW_MPS))
    if slow.size == 0:
        return np.zeros(t.size, dtype=bool)
    still = t >= t[slow[0]] + STILL_AFTER_S
    if np.any(np.abs(force[still] - scale) > QUIET_BAND * scale):
        return np.zeros(t.size, dtype=bool)
    return still


class _Errors:
    """Error model of the force-integrated CoM motion of one landing (module docstring, step 5).

    The insole force noise (SD ``noise_N``, white: from the first differences of the quiet
    standing) integrates into a random walk of the velocity error with rate
    ``q = (g noise / S)^2 dt`` (m²/s³). The touchdown velocity -g T/2 has the error
    g/2 ``FLIGHT_TIME_SD_S``, and ``TOUCHDOWN_SD_S`` of touchdown time puts |vy_td| times it into
    the drop. ``flight_s`` (s), ``lowest_s`` (s after touchdown).
    """

    def __init__(self, noise_N: float, scale: float, rate_hz: float, flight_s, lowest_s):
        self.force_noise_N = float(noise_N)
        self.q = (GRAVITY_MPS2 * self.force_noise_N / scale) ** 2 / rate_hz
        self.vy_td = GRAVITY_MPS2 * flight_s / 2
        self.sd_vy_td = GRAVITY_MPS2 * FLIGHT_TIME_SD_S / 2
        self.lowest_s = lowest_s
        self.var_vy_low = self.sd_vy_td**2 + self.q * lowest_s

    def _var_descent(self, tau):
        """Drop error variance (m²) ``tau`` s after touchdown, from the touchdown state on."""
        return (self.vy_td * TOUCHDOWN_SD_S) ** 2 + self.sd_vy_td**2 * tau**2 + self.q * tau**3 / 3

    def drop_sd(self, tau_s: np.ndarray) -> np.ndarray:
        """1-σ error (m) of the drop at ``tau_s`` s after touchdown, before the still anchor."""
        tau = np.asarray(tau_s, dtype=float)
        after = np.clip(tau - self.lowest_s, 0.0, None)
        var = np.where(
            tau < self.lowest_s,
            self._var_descent(np.clip(tau, 0.0, None)),
            self._var_descent(self.lowest_s) + self.var_vy_low * after**2 + self.q * after**3 / 3,
        )
        return np.sqrt(var)

    def anchored(self, tau, vy, y, still_tau, z: float):
        """Ascent (vy, y) at ``tau`` s after the lowest point with the still-standing anchor.

        ``z`` (m/s) is the mean integrated velocity at the still samples ``still_tau`` (s after
        the lowest point), whose true velocity is 0 (SD ``STILL_SPEED_SD_MPS``); each sample's
        velocity error is estimated as Cov(e(tau), z) / Var(z) z (the random-walk model above),
        subtracted, and its integral from the lowest point subtracted from y.
        """
        s = np.asarray(still_tau, dtype=float)
        var_z = self.var_vy_low + self.q * np.mean(np.minimum.outer(s, s)) + STILL_SPEED_SD_MPS**2
        cov = self.var_vy_low + self.q * np.mean(np.minimum.outer(tau, s), axis=1)
        correction = cov / var_z * z
        knots = np.concatenate([[0.0], tau])
        shift = np.concatenate([[self.var_vy_low / var_z * z], correction])
        drift = np.concatenate([[0.0], np.cumsum(0.5 * (shift[1:] + shift[:-1]) * np.diff(knots))])
        return vy - correction, y - drift[1:]


def _turning(contact: _Spline, td: float, t_end: float) -> float | None:
    """Time (s) at which the contact's integrated velocity first turns upward after ``td``
    (the lowest point, step 4); None if it never does before ``t_end``."""
    from scipy.optimize import brentq

    grid = np.linspace(td, t_end, int((t_end - td) * 2000) + 2)
    rising = np.flatnonzero(contact.vy(grid) > 0)
    if rising.size == 0 or rising[0] == 0:
        return None
    j = int(rising[0])
    return float(brentq(lambda x: float(contact.vy(x)), grid[j - 1], grid[j], xtol=1e-10))


def com_hip_offset(standing: TimeSeries) -> float:
    """CoM offset above the hip line c (m) from quiet standing (docs/model.md §2).

    ``standing`` is the com-stage series over quiet standing (lab frame, m): ``com_m`` and the
    ``HIP_LEFT``, ``HIP_RIGHT``, ``ANKLE_LEFT``, ``ANKLE_RIGHT`` joints. c is the median over its
    samples of |CoM − ankle midpoint| − |hip midpoint − ankle midpoint| in the sagittal (x, y)
    plane, so that the model's leg length L = r − c equals the measured hip–ankle distance.
    """
    ankle = 0.5 * (standing["ANKLE_LEFT"] + standing["ANKLE_RIGHT"])[:, :2]
    hip = 0.5 * (standing["HIP_LEFT"] + standing["HIP_RIGHT"])[:, :2]
    com = standing["com_m"][:, :2]
    offset = np.linalg.norm(com - ankle, axis=1) - np.linalg.norm(hip - ankle, axis=1)
    offset = offset[np.isfinite(offset)]
    if offset.size == 0:
        raise JumplabError("the quiet-standing record has no frame with CoM, hips and ankles")
    return float(np.median(offset))


def touchdown_radius(
    window_time_s: np.ndarray, r_kinect_m: np.ndarray, landing: TimeSeries, offset_s: float
) -> float:
    """CoM–ankle distance at touchdown r_td (m): Kinect r fused with the force-derived drop.

    ``r_kinect_m`` on ``window_time_s`` (s since the window's touchdown, which lies
    ``offset_s`` after the refined touchdown of ``landing``); r_td is the median over
    ``FUSION_S`` of r_kinect + drop, the drop linearly interpolated (0 before touchdown).
    NaN (the landing is not used) when the two disagree by more than ``FUSION_TOLERANCE_M``
    (90th percentile): a check of the force integration against an independent measurement.
    """
    t = np.asarray(window_time_s, dtype=float) + offset_s
    drop = np.interp(
        t,
        np.concatenate([[0.0], landing.time]),
        np.concatenate([[0.0], landing["com_drop_m"]]),
        left=0.0,
        right=np.nan,
    )
    use = (t >= FUSION_S[0]) & (t <= FUSION_S[1]) & np.isfinite(drop) & np.isfinite(r_kinect_m)
    if not use.any():
        return math.nan
    both = r_kinect_m[use] + drop[use]
    r_td = float(np.median(both))
    spread = float(np.percentile(np.abs(both - r_td), 90))
    return r_td if spread <= FUSION_TOLERANCE_M else math.nan
