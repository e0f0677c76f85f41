"""Camera frame -> lab frame (x forward, y up), from IMU gravity or quiet standing
(docs/interfaces.md "Lab frame")."""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pipeline.engine.declare import Param, StageSkipped
from pipeline.stages.common import write_json

if TYPE_CHECKING:
    from pipeline.align import LabFrame
    from pipeline.stages.s01_ingest import IngestResult
    from pipeline.timeseries import TimeSeries

TITLE = "Lab frame"
NEEDS = ("ingest",)
PARAMS = {"use_imu": Param(True, "use the Kinect IMU's gravity for 'up' when present")}


@dataclass(frozen=True)
class AlignResult:
    """The camera -> lab transform and the session it maps (``ingest``); ``kinect_lab``, the
    Kinect joints in the lab frame (m), is mapped when first asked for.

    Stored as the transform and ``ingest`` (itself stored as its folder): mapping the joints
    again costs less than reading them, and a stage that needs only the frame reads nothing.
    """

    frame: LabFrame
    ingest: IngestResult = field(repr=False, compare=False)

    @functools.cached_property
    def kinect_lab(self) -> TimeSeries:
        """The session's Kinect stream with every joint in the lab frame."""
        from pipeline.align import to_lab

        return to_lab(self.ingest.session.kinect, self.frame)

    def __getstate__(self) -> dict[str, Any]:
        return {"frame": self.frame, "ingest": self.ingest}


RESULT = AlignResult


def run(inputs: dict, params: dict, out: Path) -> AlignResult:
    from pipeline.align import find_lab_frame

    session = inputs["ingest"].session
    if session.kinect is None:
        raise StageSkipped("the session has no Kinect body-tracking stream")
    axis = session.manifest.get("treadmill_axis_cam")
    frame = find_lab_frame(session.kinect, treadmill_axis_cam=axis, use_imu=params["use_imu"])
    write_json(out / "lab_frame.json", frame.as_dict())
    return AlignResult(frame, inputs["ingest"])
