"""Insole clock -> Kinect clock by matching CoM acceleration with insole force
(docs/interfaces.md "Clock convention")."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from pipeline.engine.declare import Param, StageSkipped
from pipeline.stages.common import write_json

if TYPE_CHECKING:
    from pipeline.sync import ClockSync
    from pipeline.timeseries import TimeSeries

TITLE = "Clock synchronisation"
NEEDS = ("ingest", "com")
PARAMS = {
    "max_offset_s": Param(
        10.0, "largest insole/Kinect clock offset searched (s)", gt=0.0, le=3600.0
    )
}


@dataclass(frozen=True)
class SyncResult:
    """The estimated clock map and the insole record put on the Kinect clock (with warnings)."""

    clock: ClockSync
    insoles: TimeSeries


RESULT = SyncResult


def run(inputs: dict, params: dict, out: Path) -> SyncResult:
    from pipeline.errors import JumplabError
    from pipeline.events import body_weight_warning
    from pipeline.session import add_warnings, coverage_warning
    from pipeline.sync import RELIABLE_CONFIDENCE, estimate_clock

    session, com = inputs["ingest"].session, inputs["com"].series
    if session.insoles is None:
        raise StageSkipped("the session has no insole stream")
    clock = estimate_clock(
        com,
        session.insoles,
        session.subject.mass_kg,
        max_offset_s=params["max_offset_s"],
        manual_offset_s=session.clock_offset_s,
    )
    source = session.insoles.info.get("source")
    if not math.isfinite(clock.offset_s):
        flat_com = "CoM" in clock.details[0]
        raise JumplabError(
            f"cannot put the insoles on the Kinect clock: {clock.details[0]} over the "
            f"{len(com if flat_com else session.insoles)} samples "
            f"({'is the skeleton frozen?' if flat_com else 'is the insole force stuck?'}); "
            "clock_offset_s in session.json sets the offset by hand",
            path=session.kinect.info.get("source") if flat_com else source,
        )
    write_json(out / "sync.json", clock.as_dict())
    insoles = clock.apply(session.insoles)
    manual = clock.method == "manual"
    warnings = [
        coverage_warning(
            com,
            insoles,
            what="the insole record",
            path=session.root / "session.json" if manual else source,
            where="field clock_offset_s" if manual else None,
        ),
        body_weight_warning(insoles, session.subject.mass_kg),
    ]
    if not clock.reliable:
        warnings.append(
            f"clock sync confidence {clock.confidence:.2f} (below {RELIABLE_CONFIDENCE}): the "
            f"force matches the CoM acceleration with correlation {clock.peak_correlation:.2f} "
            f"at the offset used but also {clock.second_correlation:.2f} at another lag, as "
            "evenly spaced jumps do; compare the force with the CoM in the QC sheets (CoM check) "
            "and set clock_offset_s in session.json if they disagree"
        )
    return SyncResult(clock, add_warnings(insoles, [w for w in warnings if w]))
