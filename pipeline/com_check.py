"""An independent check of the Kinect CoM on every landing: the vertical CoM from the insole force
(docs/model.md §17).

The com stage's CoM (Hanavan/Barter body on the filtered skeleton, docs/model.md §10–11) and the
vertical CoM motion from Newton's law on the insoles' total normal force share no data and no
body model. The force side is the landing of :func:`pipeline.leg_kinematics.landing_from_force`
(docs/model.md §14), the same double integration the stiffness fit uses: acceleration
``g ((F - offset) / S - 1)`` with S the quiet standing's force before the jump (the subject at
rest: zero velocity), integrated from touchdown with the ballistic flight's velocity ``-g T / 2``
and anchored again where the subject stands still after the landing. Its vertical CoM relative
to touchdown is ``-com_drop_m``.

Both are taken relative to their value at the landing's refined touchdown (Kinect clock), at
the insole sample times: ``kinect_dy_m`` is the com stage's vertical CoM ``com_m[:, 1]``
linearly interpolated there. The check is the RMS of their difference over ``CHECK_S``
(0–1 s after touchdown), on the samples where the Kinect CoM exists; NaN, with a reason, when
the force gives no landing, the Kinect CoM is missing at touchdown, or it is missing on more than
``1 - MIN_COVERAGE`` of the interval. What it measures on generated sessions, and how much of
it is the 6 Hz low-pass, the joint noise and the body model: docs/validation.md "CoM check".
"""

from __future__ import annotations

import math

import numpy as np

from pipeline.timeseries import TimeSeries

CHECK_S = (0.0, 1.0)
"""Interval after touchdown (s) over which the force and Kinect vertical CoM are compared."""
MIN_COVERAGE = 0.9
"""Share of the interval's insole samples that must have a Kinect CoM for an RMSE."""


def com_height_change(com: TimeSeries, ref_s: float, times_s: np.ndarray) -> np.ndarray:
    """The com stage's vertical CoM (m) at ``times_s`` minus its value at ``ref_s`` (s, on
    ``com``'s clock), linearly interpolated; NaN where the Kinect CoM is missing."""
    times = np.concatenate([[ref_s], np.asarray(times_s, dtype=float)])
    y = com.select(["com_m"]).resampled(times)["com_m"][:, 1]
    return y[1:] - y[0]


def kinect_dy_on(landing: TimeSeries, com: TimeSeries) -> np.ndarray:
    """The com stage's vertical CoM (m) at the landing's sample times minus its value at the
    landing's touchdown (``landing.info["touchdown_s"]``, on ``com``'s clock); NaN where the
    Kinect CoM is missing (and everywhere when it is missing at touchdown)."""
    td = float(landing.info["touchdown_s"])
    return com_height_change(com, td, td + np.asarray(landing.time, dtype=float))


def force_vs_kinect(landing: TimeSeries) -> tuple[float, str]:
    """(RMSE (m), reason) of ``-com_drop_m`` against ``kinect_dy_m`` over ``CHECK_S``.

    ``landing`` carries both channels (time: s since its touchdown). The reason is ``""`` when
    the RMSE was computed, else why it is NaN (module docstring).
    """
    t = np.asarray(landing.time, dtype=float)
    inside = (t >= CHECK_S[0]) & (t <= CHECK_S[1])
    diff = landing["kinect_dy_m"] + landing["com_drop_m"]
    ok = inside & np.isfinite(diff)
    if not inside.any():
        return math.nan, "no insole sample in the check interval"
    share = ok.sum() / inside.sum()
    if share < MIN_COVERAGE:
        where = "at touchdown or after it" if not ok.any() else f"on {100 * (1 - share):.0f} %"
        return math.nan, f"Kinect CoM missing {where} of the check interval"
    return float(np.sqrt(np.mean(diff[ok] ** 2))), ""
