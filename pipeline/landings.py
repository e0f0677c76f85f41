"""Landings stage: touchdown state, landing windows and observed stability labels per jump.

docs/model.md §7 (landing conditions), §6 (observed label, :mod:`pipeline.landing_labels`);
the output: docs/interfaces.md "Landings stage output".

Inputs are on the Kinect clock and in the lab frame (x forward, y up, z to the subject's left):
``com_ts`` holds the filtered joints (``"ANKLE_LEFT"`` ... (n, 3), m), ``com_m`` and
``com_vel_mps`` (n, 3) on a uniform grid; ``insoles`` the per-foot normal force
(``left_force_N``, ``right_force_N``); ``jumps`` the list of :class:`pipeline.events.Jump` of
:func:`pipeline.events.detect_jumps` (``takeoff_s, touchdown_s, flight_s, peak_landing_force_N``).
Insole gaps of up to 0.05 s (empty rows of the export) are bridged linearly before resampling.

Belt convention
---------------
The landing model's trajectories are relative to the ankle, which rides on the belt during
contact (docs/model.md §4): absolute CoM velocity = ``v_t + x'`` with ``v_t`` the velocity of the
belt surface along +x. ``belt_speed_mps`` here (treadmill log, windows, ``belt_speed_td_mps``) is
that ``v_t``: the lab-frame velocity of the belt surface along +x. Belt surface displacement since
touchdown is ``D(t) = ∫ v_t dt``; a foot resting on the belt moves by ``D(t)`` in the lab.

Touchdown state (docs/model.md §7)
----------------------------------
Each ankle's touchdown position is where it rests on the belt once planted: the mean over
``plant_s`` (default 0.10-0.25 s after touchdown) of ``ankle(t) - D(t) e_x``, i.e. its position
carried back to the touchdown instant with the belt, which avoids the low-pass filter's
smearing of the foot's abrupt stop at impact. The reference ankle point at time t is the
midpoint of the two planted positions moved with the belt, ``a(t) = a_td + D(t) e_x``, so
``com_rel(t) = com(t) - a(t)`` and its velocity is ``com_vel(t) - v_t(t) e_x`` exactly. ``x0, y0``
are ``com_rel`` at the insole touchdown time (linear interpolation of the filtered series),
``r0 = hypot(x0, y0)``. The velocities come from the ballistic flight between take-off ``t_to``
and touchdown ``t_td`` (flight time ``T``), where the CoM moves at constant horizontal velocity:
``vx0 = (x(t_td) - x(t_to)) / T - v_t(t_td)`` and ``vy0 = (y(t_td) - y(t_to)) / T - g T / 2``,
because the filtered velocity at touchdown is biased by the landing's deceleration leaking
through the 6 Hz low-pass (docs/validation.md "Touchdown state"). Without a take-off time the
filtered velocity at touchdown is used.

Jump type: the session's protocol when it is ``"vertical"`` or ``"forward"``; for a ``"mixed"``
session :func:`pipeline.events.classify_jump_direction` on the lab-frame CoM: ``"forward"`` when
the CoM moves forward by at least ``forward_threshold_m`` (default 0.05 m) between take-off and
touchdown (the belt does not act during flight), ``"vertical"`` when it moves less, ``"unknown"``
without a take-off time. Jumps without a touchdown time (cut by the end of the record) have no
landing and get no row; ``jump`` keeps the jump's number in the events list (1-based), so
numbers match the events stage.

Insole-rate landing (docs/model.md §2–3, :mod:`pipeline.leg_kinematics`)
------------------------------------------------------------------------
For the stiffness fit, each window's ``info["insole_landing"]`` holds the landing at the
insoles' own sample times (no force sample is interpolated): the force-platform CoM drop and
vertical velocity of :func:`pipeline.leg_kinematics.landing_from_force` (time = s since its
refined touchdown; channels ``grf_N``, ``com_drop_m``, ``com_drop_sd_m``, ``com_vy_mps``), the
window's Kinect knee angle as a function of that drop (:func:`knee_angle_on_drop`) at those
times (``knee_angle_rad``; ``info`` ``knee_angle_td_rad`` and ``knee_angle_lowest_rad`` at
touchdown and at the lowest point), and
``r_m`` = r_td − drop with r_td from :func:`pipeline.leg_kinematics.touchdown_radius`
(``info["r_td_m"]``; NaN when the Kinect r and the force-derived drop disagree). None when the
force does not allow it (no quiet standing before the jump, the record ends within 1.2 s of
touchdown).

CoM check (docs/model.md §17, :mod:`pipeline.com_check`): the insole landing also carries
``kinect_dy_m``, the com stage's vertical CoM relative to the landing's touchdown at the same
sample times; ``com_grf_rmse_m`` is its RMS difference from the force-integrated ``-com_drop_m``
over 0–1 s after touchdown, NaN with the reason in ``com_grf_note`` when it cannot be computed.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from pipeline.com_check import force_vs_kinect, kinect_dy_on
from pipeline.constants import GRAVITY_MPS2
from pipeline.errors import JumplabError
from pipeline.events import Jump, classify_jump_direction, estimate_body_weight_N
from pipeline.filters import fill_short_gaps
from pipeline.landing_labels import (
    check_manual_labels,
    observed_label,
    with_manual_label,
)
from pipeline.leg_kinematics import landing_from_force, touchdown_radius
from pipeline.timeseries import TimeSeries

SIDES = ("left", "right")
WINDOW_RATE_HZ = 100.0
WINDOW_START_S = -0.2
WINDOW_STOP_S = 2.0
INSOLE_MAX_GAP_S = 0.05  # insole gaps bridged (s), as the events stage does
KNEE_FIT_S = 0.6
"""The insole landing's knee angle is fitted on the drop over this long after touchdown (s)."""
KNEE_FIT_MIN_SAMPLES = 10
WINDOW_UNITS = {
    "com_rel_m": "m",
    "com_rel_vel_mps": "m/s",
    "r_m": "m",
    "knee_angle_rad": "rad",
    "grf_N": "N",
    "grf_left_N": "N",
    "grf_right_N": "N",
    "belt_speed_mps": "m/s",
    "com_abs_vx_mps": "m/s",
}
"""Channels and units of a landing window (docs/interfaces.md "Landings stage output")."""

TABLE_COLUMNS = [
    "subject",
    "session",
    "condition",
    "jump",
    "type",
    "takeoff_s",
    "touchdown_s",
    "flight_s",
    "peak_landing_force_N",
    "x0_m",
    "y0_m",
    "vx0_mps",
    "vy0_mps",
    "r0_m",
    "knee_angle_td_deg",
    "left_ankle_x_m",
    "right_ankle_x_m",
    "belt_speed_td_mps",
    "observed_stable",
    "label_source",
    "evidence",
    "step_left_m",
    "step_right_m",
    "trunk_excursion_deg",
    "arm_excursion_m",
    "com_grf_rmse_m",
    "com_grf_note",
]


@dataclass(frozen=True)
class LandingSet:
    """Per-jump landing table and windows (docs/interfaces.md "Landings stage output").

    ``table`` has one row per jump (columns ``TABLE_COLUMNS``); ``windows[i]`` is the 100 Hz
    window of row ``i``, time in seconds since touchdown from -0.2 s to +2.0 s.
    """

    table: pd.DataFrame
    windows: list[TimeSeries]


def knee_angle_rad(hip: np.ndarray, knee: np.ndarray, ankle: np.ndarray) -> np.ndarray:
    """Included knee angle (rad; pi = straight) between knee→hip and knee→ankle, (n, 3) in m."""
    a = np.asarray(hip, float) - np.asarray(knee, float)
    b = np.asarray(ankle, float) - np.asarray(knee, float)
    cos = np.sum(a * b, axis=-1) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))
    return np.arccos(np.clip(cos, -1.0, 1.0))


def mean_knee_angle_rad(joints: Mapping[str, np.ndarray]) -> np.ndarray:
    """Mean of the left and right included knee angles (rad), (n,)."""
    angles = [
        knee_angle_rad(joints[f"HIP_{S}"], joints[f"KNEE_{S}"], joints[f"ANKLE_{S}"])
        for S in ("LEFT", "RIGHT")
    ]
    return 0.5 * (angles[0] + angles[1])


def quiet_standing_weight_N(bridged_insoles: TimeSeries) -> float | None:
    """The record's quiet-standing weight (N, :func:`~pipeline.events.estimate_body_weight_N`)
    from the left + right ``force_N`` of :func:`bridge_insole_gaps`; None without one."""
    total = bridged_insoles["left_force_N"] + bridged_insoles["right_force_N"]
    finite = np.isfinite(total)
    if finite.sum() <= 100:
        return None
    return estimate_body_weight_N(bridged_insoles.time[finite], total[finite])


def bridge_insole_gaps(insoles: TimeSeries, max_gap_s: float = INSOLE_MAX_GAP_S) -> TimeSeries:
    """A copy whose floating channels have NaN runs of at most ``max_gap_s`` (s) linearly
    bridged (:func:`pipeline.filters.fill_short_gaps`): real exports leave a side's fields empty
    on single rows now and then."""
    max_gap = int(round(max_gap_s * insoles.rate_hz)) if len(insoles) > 1 else 0
    filled = {
        name: fill_short_gaps(values, max_gap)[0]
        for name, values in insoles.data.items()
        if np.issubdtype(np.asarray(values).dtype, np.floating)
    }
    return insoles.with_channels(filled)


def belt_speed_on(treadmill: TimeSeries | None, time_s: np.ndarray) -> np.ndarray:
    """Belt surface velocity ``v_t`` (m/s, along +x) at ``time_s``; 0 without a treadmill log.

    Linear interpolation; the first/last logged speed is held outside the log.
    """
    time_s = np.asarray(time_s, dtype=float)
    if treadmill is None:
        return np.zeros_like(time_s)
    speed = np.asarray(treadmill["belt_speed_mps"], dtype=float)
    good = np.isfinite(speed)
    if not good.any():
        return np.zeros_like(time_s)
    return np.interp(time_s, treadmill.time[good], speed[good])


def _nanmean_rows(values: np.ndarray) -> np.ndarray:
    """Mean over rows ignoring rows with NaN; NaN when no row is complete. (k, d) -> (d,)."""
    good = np.isfinite(values).all(axis=1)
    if not good.any():
        return np.full(values.shape[1], np.nan)
    return values[good].mean(axis=0)


def _float(value: float | None) -> float:
    return float("nan") if value is None else float(value)


def _window_grid(touchdown_s: float) -> tuple[np.ndarray, np.ndarray, int]:
    """Seconds since touchdown, Kinect-clock times, index of touchdown (exact)."""
    n0 = int(round(-WINDOW_START_S * WINDOW_RATE_HZ))
    n1 = int(round(WINDOW_STOP_S * WINDOW_RATE_HZ))
    rel = np.arange(-n0, n1 + 1) / WINDOW_RATE_HZ
    return rel, touchdown_s + rel, n0


def extract_landings(
    com_ts: TimeSeries,
    insoles: TimeSeries,
    jumps: Sequence[Jump],
    treadmill: TimeSeries | None = None,
    *,
    subject: str,
    session: str,
    condition: str,
    protocol: str | None = None,
    manual_labels: Mapping[int, int] | None = None,
    forward_threshold_m: float = 0.05,
    plant_s: tuple[float, float] = (0.10, 0.25),
    absorb_s: float = 0.25,
    label_window_s: float,
    step_threshold_m: float,
    trunk_threshold_deg: float,
    arm_threshold_m: float,
) -> LandingSet:
    """Touchdown state, 100 Hz windows and observed labels of every jump (module docstring).

    Parameters
    ----------
    com_ts
        Lab-frame filtered joints (m), ``com_m`` (m) and ``com_vel_mps`` (m/s), Kinect clock (s).
    insoles
        ``left_force_N``, ``right_force_N`` on the Kinect clock (s).
    jumps
        :func:`pipeline.events.detect_jumps` output (times in s on the Kinect clock); jump
        numbers are positions in this list from 1.
    treadmill
        ``belt_speed_mps`` (m/s, belt surface velocity along +x) on the Kinect clock, or None.
    subject, session, condition
        Copied into the table and the windows' ``info``.
    protocol
        The session's protocol (session.json): ``"vertical"`` or ``"forward"`` sets every
        jump's type; ``"mixed"`` or None classifies each jump.
    manual_labels
        ``{jump: observed_stable}`` overriding the automatic labels (see
        :func:`pipeline.landing_labels.read_manual_labels`).
    forward_threshold_m
        CoM forward displacement in flight (m) from which a jump is ``"forward"``.
    plant_s
        Interval after touchdown (s) over which the planted ankle positions are averaged.
    absorb_s, label_window_s
        The label cues are looked for from ``absorb_s`` to ``label_window_s`` after touchdown (s)
        (:func:`pipeline.landing_labels.observed_label`).
    step_threshold_m, trunk_threshold_deg, arm_threshold_m
        Thresholds of the foot (m), trunk (deg) and hand (m) cues.
    """
    if not 0.0 <= absorb_s < label_window_s <= WINDOW_STOP_S:
        raise JumplabError(
            f"the label window must satisfy 0 <= absorb_s < label_window_s <= {WINDOW_STOP_S} s, "
            f"got {absorb_s} and {label_window_s}"
        )
    manual = dict(manual_labels or {})
    check_manual_labels(manual, len(jumps))
    if protocol in ("vertical", "forward"):
        types = [protocol] * len(jumps)
    else:
        types = classify_jump_direction(
            list(jumps), com_ts.select(["com_m"]), min_forward_m=forward_threshold_m
        )
    forces = bridge_insole_gaps(insoles.select(["left_force_N", "right_force_N"]))
    body_weight = quiet_standing_weight_N(forces)
    rows, windows = [], []
    for number, (jump, jump_type) in enumerate(zip(jumps, types, strict=True), start=1):
        if jump.touchdown_s is None:
            continue
        row, window = _one_landing(
            com_ts,
            forces,
            treadmill,
            jump,
            raw_total_N=(insoles.time, insoles["left_force_N"] + insoles["right_force_N"]),
            body_weight_N=body_weight,
            plant_s=plant_s,
            absorb_s=absorb_s,
            label_window_s=label_window_s,
            step_threshold_m=step_threshold_m,
            trunk_threshold_deg=trunk_threshold_deg,
            arm_threshold_m=arm_threshold_m,
        )
        row.update(
            subject=subject, session=session, condition=condition, jump=number, type=jump_type
        )
        if number in manual:
            row = with_manual_label(row, manual[number])
        info = {
            "jump": number,
            "type": row["type"],
            "condition": condition,
            "subject": subject,
            "session": session,
            "touchdown_s": row["touchdown_s"],
            "insole_landing": window.info["insole_landing"],
        }
        windows.append(TimeSeries(window.time, window.data, window.units, [], info))
        rows.append(row)
    table = pd.DataFrame(rows, columns=TABLE_COLUMNS)
    table["observed_stable"] = table["observed_stable"].astype("Int64")  # <NA>: not labelled
    table["jump"] = table["jump"].astype(int)
    return LandingSet(table=table, windows=windows)


def _one_landing(
    com_ts: TimeSeries,
    insoles: TimeSeries,
    treadmill: TimeSeries | None,
    jump: Jump,
    *,
    raw_total_N: tuple[np.ndarray, np.ndarray],
    body_weight_N: float | None,
    plant_s: tuple[float, float],
    absorb_s: float,
    label_window_s: float,
    step_threshold_m: float,
    trunk_threshold_deg: float,
    arm_threshold_m: float,
) -> tuple[dict, TimeSeries]:
    td = float(jump.touchdown_s)
    rel, grid, i_td = _window_grid(td)
    needed = [
        "com_m",
        "com_vel_mps",
        "PELVIS",
        "NECK",
        "SPINE_CHEST",
        *(f"{j}_{S}" for j in ("HIP", "KNEE", "ANKLE", "HAND") for S in ("LEFT", "RIGHT")),
    ]
    w = com_ts.select(needed).resampled(grid)
    belt = belt_speed_on(treadmill, grid)
    # belt surface displacement since touchdown (m), trapezoid on the window grid
    step = np.diff(grid)
    disp = np.concatenate([[0.0], np.cumsum(0.5 * (belt[1:] + belt[:-1]) * step)])
    disp -= disp[i_td]
    shift = np.zeros((len(grid), 3))
    shift[:, 0] = disp

    plant = (rel >= plant_s[0]) & (rel <= plant_s[1])
    on_belt = {s: w[f"ANKLE_{s.upper()}"] - shift for s in SIDES}  # ankle carried back to td
    ankle_td = {s: _nanmean_rows(on_belt[s][plant]) for s in SIDES}
    ankle_mid_td = 0.5 * (ankle_td["left"] + ankle_td["right"])

    com = w["com_m"]
    com_rel = com[:, :2] - (ankle_mid_td[:2] + shift[:, :2])
    com_rel_vel = w["com_vel_mps"][:, :2].copy()
    com_rel_vel[:, 0] -= belt
    x0, y0 = com_rel[i_td]
    vx0, vy0 = com_rel_vel[i_td]
    if jump.takeoff_s is not None:
        # ballistic flight: mean horizontal velocity, and the parabola's vertical velocity
        flight = td - float(jump.takeoff_s)
        com_to = com_ts.select(["com_m"]).resampled(np.array([float(jump.takeoff_s)]))["com_m"][0]
        if np.isfinite(com_to).all() and flight > 0:
            vx0 = (com[i_td, 0] - com_to[0]) / flight - belt[i_td]
            vy0 = (com[i_td, 1] - com_to[1]) / flight - 0.5 * GRAVITY_MPS2 * flight
    knee = mean_knee_angle_rad(w.data)

    on_grid = insoles.resampled(grid)
    grf_left, grf_right = on_grid["left_force_N"], on_grid["right_force_N"]
    r_window = np.hypot(com_rel[:, 0], com_rel[:, 1])
    label = observed_label(
        rel,
        on_belt,
        ankle_td,
        w.data,
        np.isfinite(com_rel).all(axis=1),
        absorb_s=absorb_s,
        label_window_s=label_window_s,
        step_threshold_m=step_threshold_m,
        trunk_threshold_deg=trunk_threshold_deg,
        arm_threshold_m=arm_threshold_m,
    )
    landing, no_landing = _insole_landing(
        raw_total_N, jump, body_weight_N, rel, r_window, knee, com_ts
    )
    rmse, note = force_vs_kinect(landing) if landing is not None else (float("nan"), no_landing)
    window = TimeSeries(
        rel,
        {
            "com_rel_m": com_rel,
            "com_rel_vel_mps": com_rel_vel,
            "r_m": r_window,
            "knee_angle_rad": knee,
            "grf_N": grf_left + grf_right,
            "grf_left_N": grf_left,
            "grf_right_N": grf_right,
            "belt_speed_mps": belt,
            "com_abs_vx_mps": belt + com_rel_vel[:, 0],
        },
        dict(WINDOW_UNITS),
        info={"insole_landing": landing},
    )
    row = {
        "takeoff_s": _float(jump.takeoff_s),
        "touchdown_s": td,
        "flight_s": _float(jump.flight_s),
        "peak_landing_force_N": _float(jump.peak_landing_force_N),
        "x0_m": float(x0),
        "y0_m": float(y0),
        "vx0_mps": float(vx0),
        "vy0_mps": float(vy0),
        "r0_m": float(np.hypot(x0, y0)),
        "knee_angle_td_deg": float(np.degrees(knee[i_td])),
        "left_ankle_x_m": float(ankle_td["left"][0]),
        "right_ankle_x_m": float(ankle_td["right"][0]),
        "belt_speed_td_mps": float(belt[i_td]),
        **label,
        "com_grf_rmse_m": rmse,
        "com_grf_note": note,
    }
    return row, window


def knee_angle_on_drop(window_s: np.ndarray, knee_rad: np.ndarray, landing: TimeSeries):
    """The knee angle (rad) as a quadratic in the force-derived CoM drop (m), fitted to the
    window's Kinect knee angle over the contact's first ``KNEE_FIT_S`` (docs/model.md §14).

    ``window_s``: the window's times in s since the landing's touchdown; ``knee_rad``: its knee
    angle; ``landing``: the insole landing (``com_drop_m`` at its own times). Returns a function
    of the drop; it gives NaN when fewer than ``KNEE_FIT_MIN_SAMPLES`` window samples have both.
    """
    drop = np.interp(window_s, landing.time, landing["com_drop_m"], left=np.nan, right=np.nan)
    use = (window_s >= 0.0) & (window_s <= KNEE_FIT_S) & np.isfinite(drop) & np.isfinite(knee_rad)
    if use.sum() < KNEE_FIT_MIN_SAMPLES:
        return lambda d: np.full(np.shape(d), np.nan)[()]
    coef = np.polyfit(drop[use], knee_rad[use], 2)
    return lambda d: np.polyval(coef, d)


def _insole_landing(
    raw_total_N: tuple[np.ndarray, np.ndarray],
    jump: Jump,
    body_weight_N: float | None,
    rel_s: np.ndarray,
    r_window_m: np.ndarray,
    knee_rad: np.ndarray,
    com_ts: TimeSeries,
) -> tuple[TimeSeries | None, str]:
    """The insole-rate landing of one jump (module docstring) and ``""``, or None and why not.

    ``raw_total_N``: (insole times, left + right force) with empty export rows left NaN (not
    bridged: :func:`~pipeline.leg_kinematics.landing_from_force` uses the measured samples only);
    ``rel_s``, ``r_window_m``, ``knee_rad``: the window's time (s since its touchdown), Kinect
    r (m) and knee angle (rad); ``com_ts`` the com stage's series, whose vertical CoM relative
    to touchdown becomes the channel ``kinect_dy_m`` (:func:`pipeline.com_check.kinect_dy_on`).
    """
    if body_weight_N is None:
        return None, "no body weight in the insole record"
    if jump.takeoff_s is None:
        return None, "no take-off (the flight is cut)"
    landing = landing_from_force(
        *raw_total_N, float(jump.takeoff_s), float(jump.touchdown_s), body_weight_N
    )
    if landing is None:
        return None, "no force landing (no quiet standing before the jump, or the record ends)"
    shift = float(jump.touchdown_s) - landing.info["touchdown_s"]
    r_td = touchdown_radius(rel_s, r_window_m, landing, shift)
    on_window = rel_s + shift  # window times in s since the landing's touchdown
    knee_on_drop = knee_angle_on_drop(on_window, knee_rad, landing)
    info = {
        **landing.info,
        "r_td_m": r_td,
        "knee_angle_td_rad": float(knee_on_drop(0.0)),
        "knee_angle_lowest_rad": float(knee_on_drop(landing.info["com_drop_lowest_m"])),
    }
    data = {
        **landing.data,
        "r_m": r_td - landing["com_drop_m"],
        "knee_angle_rad": knee_on_drop(landing["com_drop_m"]),
        "kinect_dy_m": kinect_dy_on(landing, com_ts),
    }
    units = {**landing.units, "r_m": "m", "knee_angle_rad": "rad", "kinect_dy_m": "m"}
    return TimeSeries(landing.time, data, units, info=info), ""
