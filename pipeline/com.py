"""The com stage: whole-body and segment centres of mass from a lab-frame Kinect stream.

Steps (docs/model.md §10 for the body model):

1. Uniform time grid at the nominal rate (``rate_hz``; default from the median frame interval,
   snapped to the Azure Kinect rates 5, 15 or 30 Hz when within 5 %), spanning the record on the
   device clock. Each frame goes to its nearest grid slot (Azure Kinect timestamps are regular to
   well under half a frame); slots without a frame (``frame_id`` gaps) or without a body are
   missing.
2. Confidence: a joint whose K4ABT confidence is below ``min_confidence`` is missing. The
   default (1) treats NONE (0, out of range) as missing and keeps LOW (1, occluded: predicted by
   the tracker) as measured, because predicted joints are continuous and the low-pass below
   removes their extra jitter; ``min_confidence=2`` treats LOW as missing too, so that runs of
   LOW frames are bridged (or flagged) like any other gap.
3. Gaps: per joint, runs of missing samples up to ``max_gap_s`` (0.15 s) are interpolated
   linearly (:func:`pipeline.filters.fill_short_gaps`); frames still missing a joint the body
   model uses are NaN and flagged in the ``gap`` channel.
4. Low-pass: zero-lag Butterworth (:func:`pipeline.filters.lowpass`, 2nd order run forward and
   back, ``cutoff_hz`` 6 Hz) of every joint coordinate, separately on each run of gap-free
   frames so a gap does not leak into its neighbours.
5. Body model: the subject's :class:`~pipeline.body.BodyModel` fitted to the skeleton's median
   segment lengths (:meth:`~pipeline.body.BodyModel.fitted_to`); whole-body CoM, its velocity and
   acceleration by quintic-spline derivatives (:func:`pipeline.filters.derivative`), and every
   segment's CoM and orientation.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from pipeline.body import BodyModel
from pipeline.errors import JumplabError
from pipeline.filters import derivative, fill_short_gaps, lowpass, runs
from pipeline.timeseries import TimeSeries

KINECT_RATES_HZ = (5.0, 15.0, 30.0)


def nominal_rate_hz(time: np.ndarray) -> float:
    """Sampling rate (Hz) from the median interval, snapped to 5/15/30 Hz when within 5 %."""
    dt = np.diff(np.asarray(time, float))
    dt = dt[dt > 0]
    if not len(dt):
        raise JumplabError("the Kinect stream has fewer than two distinct timestamps")
    rate = 1.0 / float(np.median(dt))
    for nominal in KINECT_RATES_HZ:
        if abs(rate - nominal) <= 0.05 * nominal:
            return nominal
    return rate


@dataclass(frozen=True)
class GridJoints:
    """The Kinect joints on a uniform grid, gaps bridged, not filtered (:func:`grid_joints`)."""

    time: np.ndarray  # (n,) s, Kinect clock, uniform at ``rate_hz``
    rate_hz: float
    joints: dict[str, np.ndarray]  # name -> (n, 3) m, lab frame; NaN where ``gap``
    gap: np.ndarray  # (n,) bool: a joint the body model needs is still missing
    quality: dict[str, Any]


def grid_joints(
    kinect_lab: TimeSeries,
    needed: Sequence[str],
    *,
    rate_hz: float | None = None,
    max_gap_s: float,
    min_confidence: int,
) -> GridJoints:
    """Steps 1-3 of the module docstring: the joints on a uniform grid, low-confidence joints
    missing, short gaps interpolated; frames still missing one of ``needed`` are NaN."""
    src = kinect_lab.info.get("source")
    names = list(kinect_lab.info.get("joint_names", []))
    if not names:
        raise JumplabError("the Kinect stream lists no joint names", path=src)
    if len(kinect_lab) < 2:
        raise JumplabError("the Kinect stream has fewer than two frames", path=src)
    rate = float(rate_hz) if rate_hz else nominal_rate_hz(kinect_lab.time)
    t = kinect_lab.time
    n_grid = int(np.floor((t[-1] - t[0]) * rate + 0.5)) + 1
    grid = t[0] + np.arange(n_grid) / rate
    slot = np.rint((t - t[0]) * rate).astype(np.int64)
    first = np.concatenate([[True], slot[1:] != slot[:-1]])  # one frame per slot (the first)
    slot_rows = np.flatnonzero(first)
    missing_joint = [n for n in needed if n not in kinect_lab]
    if missing_joint:
        raise JumplabError(f"the Kinect stream lacks joints {missing_joint}", path=src)
    if "joint_confidence" in kinect_lab:
        conf = np.asarray(kinect_lab["joint_confidence"])
    else:
        conf = np.full((len(t), len(names)), 2, dtype=np.int8)
    col = {n: i for i, n in enumerate(names)}
    raw: dict[str, np.ndarray] = {}
    for name in names:
        if name not in kinect_lab:
            continue
        values = np.array(kinect_lab[name], dtype=float)
        values[conf[:, col[name]] < min_confidence] = np.nan
        on_grid = np.full((n_grid, 3), np.nan)
        on_grid[slot[slot_rows]] = values[slot_rows]
        raw[name] = on_grid
    stack = np.stack([raw[n] for n in needed], axis=1)  # (n, joints, 3)
    tracked = np.isfinite(stack).all(axis=2).any(axis=1)
    max_gap = int(np.floor(max_gap_s * rate + 1e-9))
    joints: dict[str, np.ndarray] = {}
    was_missing = np.zeros(n_grid, bool)
    for name, values in raw.items():
        filled, _ = fill_short_gaps(values, max_gap)
        if name in needed:
            was_missing |= np.isnan(values).any(axis=1) & np.isfinite(filled).all(axis=1)
        joints[name] = filled
    gap = ~np.all([np.isfinite(joints[n]).all(axis=1) for n in needed], axis=0)
    for values in joints.values():
        values[gap] = np.nan
    model_cols = [col[n] for n in needed if n in col]
    conf_tracked = conf[slot_rows][:, model_cols]
    conf_tracked = conf_tracked[conf_tracked >= 0]
    runs_missing = [b - a for a, b in zip(*runs(~tracked), strict=True)]
    quality: dict[str, Any] = {
        "missing_share": float(np.mean(~tracked)),
        "low_confidence_share": float(np.mean(conf_tracked == 1)) if conf_tracked.size else 0.0,
        "filled_share": float(np.mean(was_missing & ~gap)),
        "gap_share": float(np.mean(gap)),
        "longest_gap_s": float(max(runs_missing, default=0) / rate),
        "duplicate_frames": int(len(t) - len(slot_rows)),
    }
    return GridJoints(grid, rate, joints, gap, quality)


def model_joints(body: BodyModel) -> list[str]:
    """The joints the body model's segments use (and PELVIS, NECK), sorted."""
    names = {"PELVIS", "NECK"}
    for s in body.segments:
        names.update((s.proximal, s.distal, *s.lateral))
    return sorted(names)


def unfiltered_model_joints(kinect_lab: TimeSeries, body: BodyModel, com_parameters: dict):
    """The body model's joints on the com stage's grid, gap-filled as the com stage does it
    (``com_parameters``: its ``rate_hz``, ``max_gap_s``, ``min_confidence``) but not low-passed:
    the inverse dynamics filters kinematics and forces together (docs/model.md §8)."""
    return grid_joints(
        kinect_lab,
        model_joints(body),
        rate_hz=com_parameters["rate_hz"],
        max_gap_s=com_parameters["max_gap_s"],
        min_confidence=com_parameters["min_confidence"],
    )


def compute_com(
    kinect_lab: TimeSeries,
    body: BodyModel,
    *,
    rate_hz: float | None = None,
    cutoff_hz: float,
    max_gap_s: float,
    min_confidence: int,
) -> tuple[TimeSeries, BodyModel]:
    """Whole-body and segment CoM kinematics on a uniform grid (module docstring), and the
    body model fitted to the filtered skeleton that they were computed with.

    Parameters
    ----------
    kinect_lab
        Kinect stream in the lab frame (:func:`pipeline.align.to_lab`): joint channels (n, 3) m,
        ``joint_confidence`` (n, 32) ordered as ``info["joint_names"]``.
    body
        The subject's body model (:meth:`BodyModel.for_subject`).
    rate_hz
        Output rate (Hz); default: the stream's nominal rate.
    cutoff_hz
        Low-pass cut-off (Hz, the -3 dB point) applied to the joints before differentiation;
        0 disables it.
    max_gap_s
        Longest run of missing samples (s) that is interpolated.
    min_confidence
        Lowest K4ABT joint confidence kept (0 NONE, 1 LOW, 2 MEDIUM, 3 HIGH).

    Returns
    -------
    TimeSeries
        Channels: each joint (filtered, m); ``com_m``, ``com_vel_mps``, ``com_acc_mps2`` (n, 3);
        ``seg_<name>_com_m`` (n, 3) per segment (its axes, which no later stage reads, are
        :meth:`~pipeline.body.BodyModel.segment_states` of the joints); ``gap`` (n,) bool, True where a joint the model
        needs is missing after gap filling (all outputs NaN there). ``info`` adds ``segments``
        (mass, lengths, inertia per segment), ``quality`` (``missing_share``: grid slots with no
        tracked body; ``low_confidence_share``: LOW joints among the model's tracked joints;
        ``filled_share``: slots whose values were interpolated; ``gap_share``;
        ``longest_gap_s``: the longest run of slots with no tracked body) and ``com_parameters``.
    """
    g = grid_joints(
        kinect_lab,
        model_joints(body),
        rate_hz=rate_hz,
        max_gap_s=max_gap_s,
        min_confidence=min_confidence,
    )
    rate, gap, joints = g.rate_hz, g.gap, dict(g.joints)
    if cutoff_hz > 0:
        for name in joints:
            out = np.full_like(joints[name], np.nan)
            for a, b in zip(*runs(~gap), strict=True):
                out[a:b] = lowpass(joints[name][a:b], rate, cutoff_hz)
            joints[name] = out
    fitted = body.fitted_to(joints)
    com = fitted.com(joints)
    vel = derivative(com, rate)
    acc = derivative(com, rate, order=2)
    data: dict[str, np.ndarray] = dict(joints)
    units = {n: "m" for n in joints}
    data.update(com_m=com, com_vel_mps=vel, com_acc_mps2=acc, gap=gap)
    units.update(com_m="m", com_vel_mps="m/s", com_acc_mps2="m/s^2", gap="")
    for seg_name, state in fitted.segment_states(joints).items():
        data[f"seg_{seg_name}_com_m"] = state["com_m"]
        units[f"seg_{seg_name}_com_m"] = "m"
    info = {
        **kinect_lab.info,
        "segments": fitted.summary(),
        "quality": g.quality,
        "com_parameters": {
            "rate_hz": rate,
            "cutoff_hz": cutoff_hz,
            "max_gap_s": max_gap_s,
            "min_confidence": min_confidence,
        },
    }
    return TimeSeries(g.time, data, units, list(kinect_lab.events), info), fitted
