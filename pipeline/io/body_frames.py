"""Body-tracking frames <-> the ``kinect`` TimeSeries.

Both containers of body frames use this module: the Kinect JSON reader
(:mod:`pipeline.io.kinect`) and the MCAP reader and writer (:mod:`pipeline.io.mcap_io`).
:class:`FrameAccumulator` turns frame dicts (file layout, mm) into the TimeSeries of
:func:`~pipeline.io.kinect.read_kinect_json` (metres, the depth-camera frame: +X right, +Y down,
+Z away from the camera; docs/formats.md "Azure Kinect body tracking");
:func:`timeseries_to_frames` is its inverse for the subject's data.

Positions that look like metres (median pelvis distance from the camera under
``METRES_SUSPECT_MM`` "mm") or like another unit (median PELVIS-HEAD distance outside
``TRUNK_RANGE_MM``) are refused: the SDK always writes millimetres.

The series has a row for each frame that holds the subject's body or an IMU sample, and for
the first and last frames (they bound the record); the other frames hold nothing and are only
counted in ``info`` (``frames``, ``frames_without_body``), so memory follows the content.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.errors import JumplabError
from pipeline.io.body_collect import FrameCollector, joint_order, normalise_floor
from pipeline.io.body_track import choose_chain, resolve_ambiguous
from pipeline.io.channels import JOINT_NAMES
from pipeline.io.files import (
    MAX_SPAN_S,
    first_beyond_span,
    first_not_increasing,
)
from pipeline.io.gaps import counter_gap_places, gap_warnings
from pipeline.timeseries import TimeSeries

METRES_SUSPECT_MM = 20.0
"""A median pelvis distance below this many "mm" means the positions are really metres."""
TRUNK_RANGE_MM = (250.0, 1500.0)
"""Plausible median PELVIS-HEAD distance (mm; about 700 for an adult). Outside it the positions
are in another unit (about 70: centimetres) or the file is not a person's skeleton."""


def frames_to_timeseries(
    source: Path,
    top: dict,
    frames: Iterable[Any],
    *,
    subject: str = "longest",
    expected: np.ndarray | None = None,
) -> TimeSeries:
    """The TimeSeries of :func:`read_kinect_json` from frame dicts in the file layout."""
    acc = FrameAccumulator(source, top)
    for frame in frames:
        acc.add(frame)
    return acc.finish(subject=subject, expected=expected)


class FrameAccumulator:
    """Builds the :func:`read_kinect_json` TimeSeries from frame dicts given one at a time
    (the JSON file's frames, the MCAP reader's ``/kinect/body`` messages). ``top`` holds the
    top-level keys (``joint_names``, ``k4abt_sdk_version``, ...); ``source`` names the file in
    messages."""

    def __init__(self, source: Path, top: dict):
        self.source, self.top = Path(source), top
        self.names = joint_order(top.get("joint_names"), self.source)
        self.collector = FrameCollector(self.source, self.names)

    def add(self, frame: Any) -> None:
        self.collector.add(frame)

    def finish(self, *, subject: str = "longest", expected: np.ndarray | None = None):
        return _build(self.source, self.top, self.names, self.collector, subject, expected)


def timeseries_to_frames(ts: TimeSeries) -> Iterator[dict]:
    """Frame dicts in the file layout (mm, one body per frame: the chosen subject) from a
    TimeSeries as :func:`read_kinect_json` returns it, one frame a row; the inverse of the
    reader for the subject's data (other bodies, and the frames that held nothing, were not
    kept by the reader)."""
    names = ts.info.get("joint_names", list(JOINT_NAMES))
    pos_mm = np.stack([ts[n] for n in names], axis=1) * 1000.0
    has_imu = "imu_acc_mps2" in ts
    for i in range(len(ts)):
        bid = int(ts["body_id"][i])
        bodies = []
        if bid >= 0:
            body = {
                "body_id": bid,
                "joint_orientations": ts["joint_orientation"][i].tolist(),
                "joint_positions": pos_mm[i].tolist(),
            }
            if ts.info.get("confidence_in_file", True):
                body["confidence_level"] = ts["joint_confidence"][i].tolist()
            bodies.append(body)
        frame = {
            "bodies": bodies,
            "frame_id": int(ts["frame_id"][i]),
            "num_bodies": len(bodies),
            "timestamp_usec": int(round(ts.time[i] * 1e6)),
        }
        if has_imu and not np.isnan(ts["imu_acc_mps2"][i]).any():
            frame["imu"] = {
                "acc_sample": ts["imu_acc_mps2"][i].tolist(),
                "gyro_sample": ts["imu_gyro_radps"][i].tolist(),
            }
        yield frame


def _build(
    path: Path,
    top: dict,
    names: list[str],
    col: FrameCollector,
    subject: str,
    expected: np.ndarray | None,
) -> TimeSeries:
    n = len(col.time_us)
    nj = len(names)
    time_us = np.asarray(col.time_us, dtype=np.int64)
    time_s = time_us * 1e-6
    i = first_not_increasing(time_us)
    if i is not None:
        kind = "repeats" if time_us[i] == time_us[i - 1] else "goes back from"
        raise JumplabError(
            f"timestamp_usec {kind} the previous frame ({col.time_us[i - 1]} -> "
            f"{col.time_us[i]}): timestamps must increase",
            path=path,
            where=f"frame {i} (t = {time_s[i]:.6f} s)",
        )
    i = first_beyond_span(time_s)
    if i is not None:
        raise JumplabError(
            f"timestamp_usec {col.time_us[i]} is {time_s[i] - time_s[0]:.3g} s after the first "
            f"frame: expected a recording shorter than {MAX_SPAN_S:g} s (a damaged timestamp?)",
            path=path,
            where=f"frame {i}",
        )
    frame_id = np.asarray(col.frame_id, dtype=np.int64)
    i = first_not_increasing(frame_id)
    if i is not None:
        raise JumplabError(
            f"frame_id does not increase ({frame_id[i - 1]} -> {frame_id[i]})",
            path=path,
            where=f"frame {i}",
        )
    warnings: list[str] = []
    fsteps = np.diff(frame_id)
    gaps = int(np.sum(fsteps[fsteps > 1] - 1))
    if gaps:
        places = counter_gap_places(frame_id, time_s)
        warnings.append(f"{gaps} captures missing (frame_id gaps){places}")
    else:  # no counter to tell: the timestamps may still skip frames
        warnings += gap_warnings(time_s, what="frame")

    pelvis = names.index("PELVIS")
    all_ids = sorted({b[0] for bodies in col.bodies.values() for b in bodies})
    for cands in col.ambiguous.values():
        all_ids = sorted(set(all_ids) | {c[0] for c in cands})
    chain, seed = choose_chain(col, time_s, pelvis, subject, expected)
    chain_set = set(chain)
    track = {}  # frame -> the subject's (body id, positions mm, orientations, confidence)
    for i, bodies in col.bodies.items():
        body = next((b for b in bodies if b[0] in chain_set), None)
        if body is not None:
            track[i] = body
    if col.ambiguous:
        refused = resolve_ambiguous(col, track, pelvis, expected, time_s)
        msg = f"{len(col.ambiguous)} frames hold several bodies with their ids lost"
        if refused:
            msg += f"; {refused} of them could not be told apart and are left empty"
        warnings.append(msg)
    body_frames = np.array(sorted(track), dtype=np.int64)
    ids = np.empty(len(body_frames), dtype=np.int64)
    pos = np.empty((len(body_frames), nj, 3))
    ori_rows = np.empty((len(body_frames), nj, 4))
    conf_rows = np.empty((len(body_frames), nj), dtype=np.int8)
    for k, i in enumerate(body_frames):
        ids[k], pos[k], ori_rows[k], conf_rows[k] = track[i]
    del track

    have = ids >= 0  # a body without body_id (-1) fills its frame but is not counted
    if have.any():
        median_mm = float(np.median(np.linalg.norm(pos[have, pelvis], axis=1)))
        if median_mm < METRES_SUSPECT_MM:
            raise JumplabError(
                f"joint positions look like metres (median pelvis distance {median_mm:.3g}), "
                "expected millimetres as the Body Tracking SDK writes them",
                path=path,
                where="joint_positions",
            )
        if "HEAD" in names:
            trunk = np.linalg.norm(pos[have, names.index("HEAD")] - pos[have, pelvis], axis=1)
            trunk = trunk[np.isfinite(trunk)]
            trunk_mm = float(np.median(trunk)) if len(trunk) else float("nan")
            low, high = TRUNK_RANGE_MM
            if not low <= trunk_mm <= high and len(trunk):
                unit = " (centimetres?)" if 25.0 <= trunk_mm <= 150.0 else ""
                raise JumplabError(
                    f"the skeleton measures {trunk_mm:.3g} from PELVIS to HEAD (median), expected "
                    f"{low:g} to {high:g} mm: joint positions in another unit{unit}",
                    path=path,
                    where="joint_positions",
                )
    followed = [b for b in chain if b != seed]
    if followed:
        warnings.append(f"body id changed mid-session; followed ids {chain} by position")
    ignored = [b for b in all_ids if b not in chain_set]
    if ignored:
        warnings.append(f"other bodies ignored: ids {ignored}")
    if col.imu_unreadable:
        warnings.append(f"{col.imu_unreadable} frames have an imu entry in an unknown layout")

    # the series' rows: the frames with the subject's body or an IMU sample, and the first and
    # last frames, which bound the record; the other frames carry nothing and are only counted
    imu_frames = np.fromiter(col.imu, dtype=np.int64, count=len(col.imu))
    ends = np.array([0, n - 1] if n else [], dtype=np.int64)
    kept = np.unique(np.concatenate([body_frames, imu_frames, ends]))
    m, at = len(kept), np.searchsorted(kept, body_frames)
    data = {name: _spread(m, at, pos[:, j] / 1000.0) for j, name in enumerate(names)}
    units = dict.fromkeys(names, "m")
    data["joint_confidence"] = _spread(m, at, conf_rows, fill=-1)
    data["joint_orientation"] = _spread(m, at, ori_rows)
    data["frame_id"] = frame_id[kept]
    data["body_id"] = _spread(m, at, ids, fill=-1)
    units.update(joint_confidence="", joint_orientation="", frame_id="", body_id="")
    if col.imu:
        samples = np.array(list(col.imu.values()), dtype=float)  # (k, 2, 3): acc, gyro
        imu_at = np.searchsorted(kept, imu_frames)
        data["imu_acc_mps2"] = _spread(m, imu_at, samples[:, 0])
        data["imu_gyro_radps"] = _spread(m, imu_at, samples[:, 1])
        units.update(imu_acc_mps2="m/s^2", imu_gyro_radps="rad/s")

    calib = top.get("camera_calibration")
    extras = {
        k: top[k]
        for k in ("start_time", "depth_mode", "color_resolution", "frames_per_second",
                  "temporal_smoothing")
        if k in top
    }  # fmt: skip
    info = {
        "joint_names": names,
        "source": str(path),
        "sdk_version": top.get("k4abt_sdk_version"),
        "source_file": top.get("source_file"),
        "frames": n,
        "frames_without_body": int(n - have.sum()),
        "body_ids": all_ids,
        "chosen_body_id": seed,
        "followed_body_ids": chain,
        "frame_id_gaps": gaps,
        "camera_calibration": calib if isinstance(calib, dict) else None,
        "floor": _top_floor(path, top) or col.floor,
        "confidence_in_file": col.has_confidence,
        "recording": extras,
        "warnings": warnings,
    }
    return TimeSeries(time_s[kept], data, units, [], info)


def _spread(n: int, rows: np.ndarray, values: np.ndarray, fill: float = np.nan) -> np.ndarray:
    """``values`` (one per row) at ``rows`` of an ``n``-row array filled with ``fill``."""
    out = np.full((n, *values.shape[1:]), fill, dtype=values.dtype)
    out[rows] = values
    return out


def _top_floor(path: Path, top: dict) -> dict | None:
    """The top-level ``floor`` record, normalised; a located error when it holds no numbers."""
    try:
        return normalise_floor(top.get("floor"))
    except (TypeError, ValueError):
        raise JumplabError(
            "floor.point and floor.normal must be lists of numbers", path=path, where="field floor"
        ) from None
