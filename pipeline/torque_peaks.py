"""Landing-phase peaks of the session torques (docs/model.md §8): per landing and leg, the
largest knee EXTENSOR moment (``knee_Nm``) and ankle PLANTARFLEXOR moment (``-ankle_Nm``) of
the curves of :func:`pipeline.torque_session.landing_curve`, over the landing phase
(:data:`PHASES`): ``absorption``, touchdown to the lowest point of the CoM
(:func:`absorption_end_s`), or ``window``, touchdown to ``window_s``. A peak on the phase's edge
where the moment goes on rising beyond it is flagged (``*_at_edge``): the phase cut it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

from pipeline.landings import LandingSet
from pipeline.timeseries import TimeSeries
from pipeline.torque_session import GRID_RATE_HZ, SIDES, LandingInputs, landing_curve

PHASES = ("absorption", "window")
LOWEST_SEARCH_S = 1.0
"""The lowest CoM point is looked for this long after touchdown (s) when the insoles give none."""
EDGE_LOOK_S = 0.03
"""A peak on the phase's edge is cut by it when the moment rises further within this (s)."""
TORQUE_COLUMNS = [
    "subject",
    "session",
    "condition",
    "jump",
    "type",
    "observed_stable",
    "x0_m",
    "vx0_mps",
    "vy0_mps",
    "leg",
    "cutoff_hz",
    "force_scale",
    "phase",
    "phase_end_s",
    "peak_knee_extensor_Nm",
    "peak_knee_extensor_time_s",
    "peak_knee_at_edge",
    "peak_ankle_plantarflexor_Nm",
    "peak_ankle_plantarflexor_time_s",
    "peak_ankle_at_edge",
    "knee_impulse_Nms",
    "ankle_impulse_Nms",
]
_LANDING_CONTEXT = ("subject", "session", "condition", "jump", "type", "observed_stable")
_STATE = ("x0_m", "vx0_mps", "vy0_mps")


def extensor_moments(curve: TimeSeries, leg: str) -> tuple[np.ndarray, np.ndarray]:
    """(knee extensor, ankle plantarflexor) moments (N·m) of ``leg`` (left/right/both)."""
    legs = SIDES if leg == "both" else (leg,)
    knee = sum(curve[f"{s}_knee_Nm"] for s in legs)
    ankle = -sum(curve[f"{s}_ankle_Nm"] for s in legs)
    return knee, ankle


def absorption_end_s(window: TimeSeries) -> float:
    """End of the absorption phase (s since touchdown): the lowest point of the CoM.

    From the insole-rate landing (``info["insole_landing"]``, docs/model.md §14) when there is
    one, else the lowest Kinect CoM height in the window's first ``LOWEST_SEARCH_S``; NaN when
    neither exists.
    """
    landing = window.info.get("insole_landing")
    if landing is not None and np.isfinite(landing.info.get("lowest_s", np.nan)):
        return float(landing.info["lowest_s"])
    if "com_rel_m" not in window:
        return float("nan")
    y = np.asarray(window["com_rel_m"], float)[:, 1]
    inside = (window.time >= 0.0) & (window.time <= LOWEST_SEARCH_S) & np.isfinite(y)
    if not inside.any():
        return float("nan")
    return float(window.time[inside][np.argmin(y[inside])])


def phase_end_s(window: TimeSeries, phase: str, window_s: float) -> float:
    """End (s since touchdown) of the landing phase over which peaks are taken."""
    if phase not in PHASES:
        raise ValueError(f"phase must be one of {PHASES}, not {phase!r}")
    return absorption_end_s(window) if phase == "absorption" else float(window_s)


def peak_in_phase(t: np.ndarray, m: np.ndarray, end_s: float) -> tuple[float, float, bool]:
    """(peak, its time, cut by the phase) of ``m`` over 0 <= t <= ``end_s`` (module docstring)."""
    inside = (t >= 0.0) & (t <= end_s) & np.isfinite(m)
    if not inside.any():
        return float("nan"), float("nan"), False
    idx = np.flatnonzero(inside)
    i = int(idx[np.argmax(m[idx])])
    peak = float(m[i])
    look = int(round(EDGE_LOOK_S * GRID_RATE_HZ))
    if i == idx[-1]:
        beyond = m[i + 1 : i + 1 + look]
    elif i == idx[0]:
        beyond = m[max(i - look, 0) : i]
    else:
        beyond = np.zeros(0)
    cut = bool(np.any(np.nan_to_num(beyond, nan=-np.inf) > peak))
    return peak, float(t[i]), cut


def _impulse(t: np.ndarray, m: np.ndarray, end_s: float) -> float:
    inside = (t >= 0.0) & (t <= end_s) & np.isfinite(m)
    if inside.sum() < 2:
        return float("nan")
    return float(np.trapezoid(m[inside], t[inside]))


def torques_table(
    landings: LandingSet, curves: Sequence[TimeSeries], *, phase: str, window_s: float
) -> pd.DataFrame:
    """Per landing and leg (left, right, both = sum of the legs): the landing's context and
    touchdown state, and the peak knee extensor and ankle plantarflexor moments (N·m), their
    times since touchdown (s), whether the phase cut them, and their impulses (N·m·s) over the
    landing ``phase`` (:data:`PHASES`)."""
    rows = []
    for (_, land), window, curve in zip(
        landings.table.iterrows(), landings.windows, curves, strict=True
    ):
        end = phase_end_s(window, phase, window_s)
        for leg in (*SIDES, "both"):
            knee, ankle = extensor_moments(curve, leg)
            pk, tk, ck = peak_in_phase(curve.time, knee, end)
            pa, ta, ca = peak_in_phase(curve.time, ankle, end)
            rows.append(
                {
                    **{c: land[c] for c in _LANDING_CONTEXT},
                    **{c: land[c] for c in _STATE},
                    "jump": int(land["jump"]),
                    "leg": leg,
                    "cutoff_hz": float(curve.info["cutoff_hz"]),
                    "force_scale": float(curve.info.get("force_scale", np.nan)),
                    "phase": phase,
                    "phase_end_s": end,
                    "peak_knee_extensor_Nm": pk,
                    "peak_knee_extensor_time_s": tk,
                    "peak_knee_at_edge": ck,
                    "peak_ankle_plantarflexor_Nm": pa,
                    "peak_ankle_plantarflexor_time_s": ta,
                    "peak_ankle_at_edge": ca,
                    "knee_impulse_Nms": _impulse(curve.time, knee, end),
                    "ankle_impulse_Nms": _impulse(curve.time, ankle, end),
                }
            )
    return pd.DataFrame(rows, columns=TORQUE_COLUMNS)


def sensitivity_table(
    landings: LandingSet,
    inputs: Sequence[LandingInputs],
    body,
    *,
    mass_kg: float,
    cutoffs_hz: Sequence[float],
    phase: str,
    window_s: float,
    horizontal_force: str,
    computed: Mapping[float, Sequence[TimeSeries]] | None = None,
) -> pd.DataFrame:
    """Per landing and cut-off: the both-legs peak knee extensor and ankle plantarflexor
    moments (N·m) over the landing phase, computed again with every input low-passed at that
    cut-off (0 = unfiltered). ``computed``: curves already computed at some cut-offs (Hz), one
    per landing in order (the stage's own curves), used instead of computing them again."""
    computed = computed or {}
    rows = []
    for i, ((_, land), window, inp) in enumerate(
        zip(landings.table.iterrows(), landings.windows, inputs, strict=True)
    ):
        end = phase_end_s(window, phase, window_s)
        for cutoff in cutoffs_hz:
            known = computed.get(float(cutoff))
            curve = (
                known[i]
                if known is not None
                else landing_curve(
                    inp,
                    body,
                    mass_kg=mass_kg,
                    cutoff_hz=float(cutoff),
                    horizontal_force=horizontal_force,
                )
            )
            knee, ankle = extensor_moments(curve, "both")
            rows.append(
                {
                    **{c: land[c] for c in _LANDING_CONTEXT},
                    "jump": int(land["jump"]),
                    "cutoff_hz": float(cutoff),
                    "peak_knee_extensor_Nm": peak_in_phase(curve.time, knee, end)[0],
                    "peak_ankle_plantarflexor_Nm": peak_in_phase(curve.time, ankle, end)[0],
                }
            )
    return pd.DataFrame(rows)
