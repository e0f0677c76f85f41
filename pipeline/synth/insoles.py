"""Moticon OpenGo insole samples of the virtual subject (docs/formats.md "Moticon OpenGo insoles").

Per foot, on the insole's own clock (:class:`pipeline.synth.devices.Clocks`) at the insole rate:

- total force = gain_side x (vertical GRF x that foot's share) + an offset of 2–5 N + 1.5 N noise,
  never negative; gain ~ N(1, 0.03) per foot. The share is 50 % ± a slow asymmetry (about
  48/52 %, two slow sines), and all of it on the stance foot while the other is lifted;
- CoP: X (heel → toe, normalised to the insole length) = (u - u_heel) / L_insole - 0.5, u the
  timeline's CoP along the foot relative to the ankle and u_heel = -0.25 L_foot, the insole's heel
  edge under the heel; Y (medio-lateral) ~ N(0, 0.02). (0, 0) below 20 N, as the device reports.
  Axis order as in the real exports of ``tests/data`` (docs/validation.md "Virtual sessions");
- 16 pressure cells at the fixed positions of :data:`CELL_XY` (normalised insole coordinates,
  heel to toe), each of area ``CELL_AREA_SHARE`` / 16 of the insole outline
  (:func:`pipeline.io.moticon.insole_outline_m`). The force is spread with Gaussian weights
  (SD 0.18 along, 0.30 across) whose centre is iterated until the force-weighted centroid of the
  cells equals the CoP (clipped to the cells' reach); pressure = cell force / cell area, so
  sum(pressure x area) = force before the writer's 0.25 N/cm² quantisation;
- IMU: acceleration in g in foot axes (X to the subject's right, Y toward the toe, Z up): +1 g
  on Z at rest plus the foot's acceleration (from the timeline's ankle path), bias 0.02 g, noise
  0.01 g; gyro noise 0.5 dps and a bias of up to 1 dps;
- now and then (0.3 % of rows per side) and on the first row of one side, that side's fields
  are empty, as in real exports.
"""

from __future__ import annotations

import math
from datetime import UTC, datetime, timedelta

import numpy as np

from pipeline.constants import STANDARD_GRAVITY_MPS2
from pipeline.timeseries import TimeSeries

CELL_XY = np.array(
    [
        (-0.42, -0.10), (-0.42, 0.10), (-0.30, -0.15), (-0.30, 0.15),
        (-0.15, -0.20), (-0.15, 0.20),
        (0.02, -0.25), (0.02, 0.00), (0.02, 0.25),
        (0.15, -0.25), (0.15, 0.00), (0.15, 0.25),
        (0.28, -0.20), (0.28, 0.15), (0.40, -0.10), (0.40, 0.15),
    ]
)  # fmt: skip
"""Pressure cell centres 1..16 (X heel -> toe, Y across), normalised insole coordinates."""

CELL_AREA_SHARE = 0.5
WEIGHT_SD = (0.18, 0.30)
LOW_FORCE_N = 20.0


def cell_area_cm2(size: int) -> float:
    """Area of one pressure cell (cm²) for an insole size."""
    from pipeline.io.moticon import insole_outline_m

    w, length = insole_outline_m(size)
    return CELL_AREA_SHARE * w * length * 1e4 / len(CELL_XY)


def spread_force(force_N: np.ndarray, cop_xy: np.ndarray, area_cm2: float) -> np.ndarray:
    """Cell pressures (n, 16) in N/cm² whose sum x area is ``force_N`` and centroid ``cop_xy``.

    ``cop_xy`` (n, 2) normalised; targets outside the cells' reach are clipped to it.
    """
    lo, hi = CELL_XY.min(axis=0) + 0.04, CELL_XY.max(axis=0) - 0.04
    target = np.clip(cop_xy, lo, hi)
    mu = target.copy()
    sd = np.asarray(WEIGHT_SD)
    for _ in range(12):
        w = np.exp(-0.5 * np.sum(((CELL_XY[None] - mu[:, None]) / sd) ** 2, axis=-1))
        w /= w.sum(axis=1, keepdims=True)
        centroid = w @ CELL_XY
        mu += target - centroid
    return force_N[:, None] * w / area_cm2


def insole_series(
    subject,
    timeline,
    clocks,
    rng: np.random.Generator,
    *,
    rate_hz: float,
    start_time: datetime,
    name: str,
) -> tuple[TimeSeries, dict]:
    """The insole recording as :func:`pipeline.io.moticon.read_moticon` would return it.

    Returns (series, truth) with truth ``gain_left``, ``gain_right``, ``offset_left_N``,
    ``offset_right_N``.
    """
    from pipeline.io.moticon import insole_outline_m

    t_end = clocks.insole_from_kinect(clocks.kinect_from_session(clocks.insole_stop_session_s))
    n = int(t_end * rate_hz)
    t_ins = np.round(np.arange(n) / rate_hz, 6)
    s = clocks.session_from_insole(t_ins)
    st = timeline.at(s)
    # foot accelerations from the ankle paths (central differences, 10 ms)
    h = 0.005
    acc_feet = {}
    for side in ("left", "right"):
        a = timeline.at(s - h)[f"ankle_{side}_m"]
        b = timeline.at(s + h)[f"ankle_{side}_m"]
        acc_feet[side] = (a - 2 * st[f"ankle_{side}_m"] + b) / h**2
    phase = rng.uniform(0, 2 * np.pi, 2)
    share_left = (
        0.5
        + 0.015 * np.sin(2 * np.pi * s / 37.0 + phase[0])
        + 0.01 * np.sin(2 * np.pi * s / 11.0 + phase[1])
    )
    w_l = share_left * (1 - st["unload_left"])
    w_r = (1 - share_left) * (1 - st["unload_right"])
    total = w_l + w_r
    frac = {
        "left": np.where(total > 1e-9, w_l / np.where(total > 1e-9, total, 1.0), 0.5),
        "right": np.where(total > 1e-9, w_r / np.where(total > 1e-9, total, 1.0), 0.5),
    }
    width, length = insole_outline_m(subject.insole_size)
    area = cell_area_cm2(subject.insole_size)
    heel = -0.25 * subject.foot_length_m
    data: dict[str, np.ndarray] = {}
    units: dict[str, str] = {}
    truth: dict[str, float] = {}
    empty_first = "left" if rng.random() < 0.5 else "right"
    for side in ("left", "right"):
        gain = float(rng.normal(1.0, 0.03))
        offset = float(rng.uniform(2.0, 5.0))
        truth[f"gain_{side}"] = gain
        truth[f"offset_{side}_N"] = offset
        force = gain * st["grf_N"] * frac[side] + offset + rng.normal(0.0, 1.5, n)
        force = np.maximum(force, 0.0)
        cop_along = (st[f"cop_{side}_m"] - heel) / length - 0.5 + rng.normal(0.0, 0.005, n)
        cop_across = rng.normal(0.0, 0.02, n)
        cop = np.column_stack([cop_along, cop_across])
        pressure = spread_force(force, cop, area)
        low = force < LOW_FORCE_N
        cop[low] = 0.0
        sign = 1.0 if side == "right" else -1.0
        a = acc_feet[side]
        acc_g = np.column_stack(
            [np.zeros(n), a[:, 0] / STANDARD_GRAVITY_MPS2, 1.0 + a[:, 1] / STANDARD_GRAVITY_MPS2]
        ) + rng.normal(0.0, 0.02, 3)
        acc_g += rng.normal(0.0, 0.01, (n, 3))
        acc_g[:, 0] *= sign
        gyro_dps = rng.uniform(-1.0, 1.0, 3) + rng.normal(0.0, 0.5, (n, 3))
        empty = rng.random(n) < 0.003
        if side == empty_first:
            empty[0] = True
        chans = {
            f"{side}_pressure_kPa": pressure * 10.0,
            f"{side}_acc_mps2": acc_g * STANDARD_GRAVITY_MPS2,
            f"{side}_gyro_radps": np.deg2rad(gyro_dps),
            f"{side}_force_N": force,
            f"{side}_cop": cop,
        }
        for key, v in chans.items():
            v = v.astype(float)
            v[empty] = np.nan
            data[key] = v
        units.update(
            {
                f"{side}_pressure_kPa": "kPa",
                f"{side}_acc_mps2": "m/s^2",
                f"{side}_gyro_radps": "rad/s",
                f"{side}_force_N": "N",
                f"{side}_cop": "1",
            }
        )
    start_ms = int(round(start_time.timestamp() * 1000))
    info = {
        "sides": ["left", "right"],
        "start_time": (start_time).isoformat(timespec="milliseconds"),
        "start_timestamp_ms": start_ms,
        "duration_s": float(t_ins[-1]) if n else 0.0,
        "serial_left": f"SN{int(rng.integers(1000, 9999))}",
        "serial_right": f"SN{int(rng.integers(1000, 9999))}",
        "insole_size": subject.insole_size,
        "recording_type": "normal",
        "name": name,
        "notes": "",
        "tag": "",
    }
    truth["width_m"], truth["length_m"] = width, length
    truth["cell_area_cm2"] = area
    return TimeSeries(t_ins, data, units, info=info), truth


def session_start(date: str, seconds_after_nine: float) -> datetime:
    """Wall-clock start (UTC) of a recording on ``date`` (YYYY-MM-DD), 09:00 + the given seconds."""
    start = datetime.fromisoformat(date).replace(tzinfo=UTC)
    return start + timedelta(hours=9, seconds=math.floor(seconds_after_nine))
