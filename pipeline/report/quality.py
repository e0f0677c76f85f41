"""The data-quality sections of the reports from the stages' plain summaries."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

MAX_REJECTED_ROWS = 10


def quality_text(value: Any) -> str:
    """A value as report text: floats to 4 significant digits, NaN as "–"."""
    if isinstance(value, float | np.floating):
        return "–" if np.isnan(value) else f"{value:.4g}"
    return str(value)


def _pct(share: float) -> str:
    return f"{100.0 * share:.1f} %"


def quality_sections(
    *,
    jump_detection: Mapping[str, Any] | None = None,
    kinect: Mapping[str, Any] | None = None,
    com: Mapping[str, Any] | None = None,
    lab_frame: Mapping[str, Any] | None = None,
    sync: Mapping[str, Any] | None = None,
    skipped: Mapping[str, str] | None = None,
    recordings: Mapping[str, Sequence[str]] | None = None,
) -> dict[str, dict[str, str]]:
    """The ``quality`` argument of :func:`build_report` from the stages' plain summaries.

    Parameters (each optional; a missing one gives no section, except ``skipped``)
    ----------
    jump_detection
        The events stage's result: ``jumps`` (the jumps found), ``rejected``
        (:class:`pipeline.events.RejectedFlight`, the low-force intervals not counted as jumps;
        the first ``MAX_REJECTED_ROWS`` are listed) and optionally ``body_weight``
        (:class:`pipeline.jump_measures.BodyWeight`: value, source and the quiet standing it
        was taken from, or why there is none).
    kinect
        The Kinect series' ``info`` (:func:`pipeline.io.kinect.read_kinect_json`): ``frames``,
        ``frames_without_body``, ``frame_id_gaps``, ``body_ids``, ``chosen_body_id``,
        ``warnings``.
    com
        The com stage's ``info["quality"]``: shares (0-1) ``missing_share``,
        ``low_confidence_share``, ``filled_share``, ``gap_share``; ``longest_gap_s``;
        ``duplicate_frames``.
    lab_frame
        ``LabFrame.as_dict()`` of the align stage: ``method``, ``tilt_residual_deg``,
        ``foot_height_m``.
    sync
        ``ClockSync.as_dict()`` of the sync stage: ``offset_s``, ``drift`` (dimensionless),
        ``confidence``, ``method``, ``peak_correlation``, ``windows_used``.
    skipped
        Stage name -> the reason it was skipped; "none" when empty.
    recordings
        Stream name (``"insoles"``, ``"treadmill"``) -> its ``info["warnings"]``, including
        those the stages added (e.g. the sync stage's coverage and body-weight checks).
    """
    out: dict[str, dict[str, str]] = {}
    if jump_detection is not None:
        rejected = list(jump_detection["rejected"])
        rows = {
            "jumps found": str(len(jump_detection["jumps"])),
            "low-force intervals not counted": str(len(rejected)),
        }
        bw = jump_detection.get("body_weight")
        if bw is not None:
            value = "unknown" if bw.value_N is None else f"{bw.value_N:.0f} N"
            rows["body weight"] = f"{value} ({bw.source}): {bw.note}"
        for r in rejected[:MAX_REJECTED_ROWS]:
            rows[f"not counted at {r.start_s:.2f} s"] = f"{1000 * r.duration_s:.0f} ms, {r.reason}"
        if len(rejected) > MAX_REJECTED_ROWS:
            rows["not counted, further"] = f"{len(rejected) - MAX_REJECTED_ROWS} (events stage CSV)"
        out["Jump detection"] = rows
    if kinect is not None:
        rows = {}
        if "frames" in kinect:
            frames = int(kinect["frames"])
            missing = int(kinect.get("frames_without_body", 0))
            share = missing / frames if frames else 0.0
            rows["body frames"] = str(frames)
            rows["frames without a body"] = f"{missing} ({_pct(share)})"
        if "frame_id_gaps" in kinect:
            rows["dropped captures (frame id gaps)"] = str(kinect["frame_id_gaps"])
        if kinect.get("body_ids"):
            ids = ", ".join(str(i) for i in kinect["body_ids"])
            rows["body ids seen"] = f"{ids} (chosen: {kinect.get('chosen_body_id')})"
        for k, warning in enumerate(kinect.get("warnings", []), start=1):
            rows[f"warning {k}"] = str(warning)
        out["Kinect body tracking"] = rows
    if com is not None:
        labels = {
            "missing_share": "tracked joints missing",
            "low_confidence_share": "low-confidence joints",
            "filled_share": "samples filled (short gaps)",
            "gap_share": "samples in long gaps (NaN)",
        }
        rows = {label: _pct(com[key]) for key, label in labels.items() if key in com}
        if "longest_gap_s" in com:
            rows["longest gap"] = f"{com['longest_gap_s']:.3f} s"
        if "duplicate_frames" in com:
            rows["duplicate frames dropped"] = str(com["duplicate_frames"])
        out["Skeleton and CoM"] = rows
    if lab_frame is not None:
        rows = {"method": str(lab_frame.get("method", ""))}
        if "tilt_residual_deg" in lab_frame:
            rows["standing tilt"] = (
                f"{lab_frame['tilt_residual_deg']:.2f}° between the lab's up and the standing "
                "body axis (the subject's posture, not an error of the frame)"
            )
        if "foot_height_m" in lab_frame:
            rows["foot height above the floor"] = f"{1000 * lab_frame['foot_height_m']:.0f} mm"
        out["Lab frame"] = rows
    if sync is not None:
        out["Clock synchronisation"] = sync_rows(sync)
    rows = {
        f"{name} warning {k}": str(warning)
        for name, warnings in (recordings or {}).items()
        for k, warning in enumerate(warnings, start=1)
    }
    if rows:
        out["Recording warnings"] = rows
    out["Skipped stages"] = {str(k): str(v) for k, v in (skipped or {}).items()} or {
        "none": "every stage ran"
    }
    return out


def sync_rows(sync: Mapping[str, Any]) -> dict[str, str]:
    """The clock-synchronisation rows: offset, drift (or that it was not estimated) and what
    the confidence measures (docs/model.md and :mod:`pipeline.sync`)."""
    rows = {"method": str(sync.get("method", ""))}
    if "offset_s" in sync:
        rows["insole clock offset"] = f"{sync['offset_s']:+.4f} s"
    if "drift" in sync:
        used = int(sync.get("windows_used", 0))
        rows["insole clock drift"] = (
            f"{1e6 * sync['drift']:+.1f} ppm from {used} windows"
            if used >= 3 or sync.get("method") == "manual"
            else "not estimated (needs 3 usable 60 s windows, i.e. over 180 s of overlap); "
            "taken as 0"
        )
    if "confidence" in sync:
        peak, second = sync.get("peak_correlation"), sync.get("second_correlation")
        text = f"{sync['confidence']:.2f}"
        if peak is not None and second is not None:
            text += (
                f" (correlation {quality_text(peak)} at the offset, {quality_text(second)} at the "
                "best lag over 0.5 s away; low when the jumps are evenly spaced and another lag "
                "fits almost as well: a measure of ambiguity, not of the offset's error)"
            )
        rows["confidence"] = text
    return rows
