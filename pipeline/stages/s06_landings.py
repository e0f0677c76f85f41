"""Touchdown state, landing windows and observed stability label per jump
(docs/model.md §6-7, docs/interfaces.md "Landings stage output")."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from pipeline.engine.declare import Param

if TYPE_CHECKING:
    from pipeline.landings import LandingSet

TITLE = "Landing states and observed stability"
NEEDS = ("ingest", "com", "sync", "events")
PARAMS = {
    "step_threshold_m": Param(0.08, "a foot moving more than this is a step (m)", gt=0.0, le=2.0),
    "trunk_threshold_deg": Param(
        15.0, "trunk excursion that counts as balancing (deg)", gt=0.0, le=180.0
    ),
    "arm_threshold_m": Param(0.25, "hand excursion that counts as balancing (m)", gt=0.0, le=3.0),
    "label_window_s": Param(
        1.5, "window after touchdown for the observed label (s)", gt=0.0, le=30.0
    ),
}


@dataclass(frozen=True)
class LandingsResult:
    """The session's landings: one table row and one window per jump."""

    landings: LandingSet


RESULT = LandingsResult


def run(inputs: dict, params: dict, out: Path) -> LandingsResult:
    from pipeline.io.atomic import write_csv
    from pipeline.landing_labels import read_manual_labels
    from pipeline.landings import extract_landings

    session = inputs["ingest"].session
    manual = read_manual_labels(session.labels_path) if session.labels_path else None
    landings = extract_landings(
        inputs["com"].series,
        inputs["sync"].insoles,
        inputs["events"].jumps,
        session.treadmill,
        subject=session.subject.id,
        session=session.id,
        condition=session.manifest.get("condition", "none"),
        protocol=session.manifest.get("protocol"),
        manual_labels=manual,
        step_threshold_m=params["step_threshold_m"],
        trunk_threshold_deg=params["trunk_threshold_deg"],
        arm_threshold_m=params["arm_threshold_m"],
        label_window_s=params["label_window_s"],
    )
    write_csv(out / "landings.csv", landings.table)
    return LandingsResult(landings)
