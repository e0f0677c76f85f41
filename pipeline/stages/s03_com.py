"""Hanavan whole-body and segment CoM, filtered, with velocities and accelerations
(docs/model.md §10)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from pipeline.engine.declare import Param
from pipeline.stages.common import write_json

if TYPE_CHECKING:
    from pipeline.body import BodyModel
    from pipeline.timeseries import TimeSeries

TITLE = "Hanavan centre of mass"
NEEDS = ("ingest", "align")
PARAMS = {
    "cutoff_hz": Param(6.0, "zero-lag Butterworth low-pass of the joints (Hz); 0 = off", ge=0.0),
    "max_gap_s": Param(0.15, "longest joint gap bridged by interpolation (s)", ge=0.0, le=10.0),
    "min_confidence": Param(1, "lowest Kinect joint confidence kept (0-3)", ge=0, le=3),
}


@dataclass(frozen=True)
class ComResult:
    """Lab-frame filtered joints, segment and whole-body CoM (``com_m``, m) on the Kinect
    clock (the segments' parameters in ``series.info["segments"]``), and the body model fitted
    to the skeleton."""

    series: TimeSeries
    body: BodyModel


RESULT = ComResult


def run(inputs: dict, params: dict, out: Path) -> ComResult:
    import pandas as pd

    from pipeline.body import BodyModel
    from pipeline.com import compute_com
    from pipeline.errors import JumplabError
    from pipeline.io.atomic import write_csv

    session, lab = inputs["ingest"].session, inputs["align"].kinect_lab
    nyquist_hz = 0.5 * lab.rate_hz
    if not params["cutoff_hz"] < nyquist_hz:
        raise JumplabError(
            f"cutoff_hz = {params['cutoff_hz']:g} Hz must be below the Kinect record's Nyquist "
            f"frequency ({nyquist_hz:.1f} Hz); 0 turns the filter off",
            where="[parameters.com]",
        )
    s = session.subject
    body = BodyModel.for_subject(
        s.height_m,
        s.mass_kg,
        segment_lengths_m=s.segment_lengths_m or None,
        circumferences_m=s.circumferences_m or None,
        foot_length_m=s.foot_length_m,
    ).fitted_to({name: lab[name] for name in lab.info["joint_names"]})
    com, fitted = compute_com(
        lab,
        body,
        cutoff_hz=params["cutoff_hz"],
        max_gap_s=params["max_gap_s"],
        min_confidence=params["min_confidence"],
    )
    xyz = com["com_m"]
    write_csv(
        out / "com.csv",
        pd.DataFrame(
            {
                "time_s": com.time,
                "com_x_m": xyz[:, 0],
                "com_y_m": xyz[:, 1],
                "com_z_m": xyz[:, 2],
                "in_gap": com["gap"].astype(int),
            }
        ),
    )
    write_json(out / "body.json", {"quality": com.info.get("quality"), **fitted.summary()})
    return ComResult(com, fitted)
