"""Jumps (take-off, flight, touchdown, settled) and their measures from the insoles' total
normal force (docs/model.md §13)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from pipeline.engine.declare import Param
from pipeline.stages.common import write_json

if TYPE_CHECKING:
    import pandas as pd

    from pipeline.events import Jump, RejectedFlight
    from pipeline.jump_measures import BodyWeight

TITLE = "Jump events"
NEEDS = ("ingest", "sync")
PARAMS = {
    "min_flight_s": Param(0.1, "shortest flight counted as a jump (s)", gt=0.0, le=5.0),
    "max_flight_s": Param(
        1.0, "longest flight counted as a jump (s); longer unloading is not", gt=0.0, le=10.0
    ),
    "min_contact_s": Param(
        0.015, "loaded runs shorter than this inside a flight are noise (s)", ge=0.0, le=1.0
    ),
    "flight_level_N": Param(
        60.0, "candidate flight: total force below this (N) ...", gt=0.0, le=5000.0
    ),
    "flight_level_bw": Param(
        0.15, "... or below this share of body weight, if higher", ge=0.0, lt=1.0
    ),
    "threshold_N": Param(
        20.0, "coarse events: this far above the flight's median (N) ...", gt=0.0, le=5000.0
    ),
    "threshold_bw": Param(0.05, "... or this share of body weight, if higher", ge=0.0, lt=1.0),
    "floor_margin_s": Param(
        0.03, "flight floor: the flight less this much at each end (s)", ge=0.0, le=1.0
    ),
    "floor_sd": Param(
        4.0, "refined events: the floor plus this many SDs of its noise ...", ge=0.0, le=100.0
    ),
    "floor_min_N": Param(2.0, "... and at least this much (N)", ge=0.0, le=5000.0),
    "insole_samples": Param(
        "point",
        "what an insole sample is: 'point' (the force at its time, as the leg compression reads "
        "it) or 'interval_mean' (the mean force over its interval); sets the sub-sample event "
        "timing (docs/model.md §13)",
        choices=("point", "interval_mean"),
    ),
    "peak_window_s": Param(
        0.5, "window after touchdown searched for the landing peak (s)", gt=0.0, le=10.0
    ),
    "settle_band": Param(
        0.10, "settled: total force within this fraction of weight", gt=0.0, lt=1.0
    ),
    "settle_hold_s": Param(0.5, "settled: ... for at least this long (s)", gt=0.0, le=10.0),
    "max_gap_s": Param(
        0.05, "longest run of missing insole samples bridged linearly (s)", ge=0.0, le=10.0
    ),
    "max_contact_s": Param(
        1.0, "longest contact after a landing reported as a rebound's (s)", gt=0.0, le=10.0
    ),
}


@dataclass(frozen=True)
class EventsResult:
    """The jumps found (``events.csv``), the low-force intervals not counted as jumps with their
    reason (``rejected_flights.csv``) and the body weight used, with its source
    (``body_weight.json``); times on the Kinect clock (s)."""

    jumps: list[Jump]
    rejected: list[RejectedFlight]
    body_weight: BodyWeight | None = None


RESULT = EventsResult


def run(inputs: dict, params: dict, out: Path) -> EventsResult:
    from pipeline.events import detect_jumps
    from pipeline.io.atomic import write_csv

    found = detect_jumps(
        inputs["sync"].insoles,
        mass_kg=inputs["ingest"].session.subject.mass_kg,
        min_flight_s=params["min_flight_s"],
        max_flight_s=params["max_flight_s"],
        min_contact_s=params["min_contact_s"],
        flight_level_N=params["flight_level_N"],
        flight_level_bw=params["flight_level_bw"],
        threshold_N=params["threshold_N"],
        threshold_bw=params["threshold_bw"],
        floor_margin_s=params["floor_margin_s"],
        floor_sd=params["floor_sd"],
        floor_min_N=params["floor_min_N"],
        insole_samples=params["insole_samples"],
        peak_window_s=params["peak_window_s"],
        settle_band=params["settle_band"],
        settle_hold_s=params["settle_hold_s"],
        max_gap_s=params["max_gap_s"],
        max_contact_s=params["max_contact_s"],
    )
    write_csv(out / "rejected_flights.csv", rejected_frame(found.not_counted))
    write_csv(out / "events.csv", events_frame(found.jumps))
    write_json(out / "body_weight.json", found.body_weight.as_dict())
    return EventsResult(found.jumps, found.not_counted, found.body_weight)


def events_frame(jumps: list[Jump]) -> pd.DataFrame:
    """The ``events`` table (schemas/tables/events.json): one row per jump, a header even with
    none; flags ``;``-separated."""
    import pandas as pd

    from pipeline.events import Jump

    rows = [{"jump": i + 1, **j.as_dict()} for i, j in enumerate(jumps)]
    frame = pd.DataFrame(rows, columns=["jump", *(f.name for f in dataclasses.fields(Jump))])
    frame["flags"] = frame["flags"].map(lambda f: ";".join(f)).astype(object)
    return frame.astype({"jump": "int64"})


def rejected_frame(rejected: list[RejectedFlight]) -> pd.DataFrame:
    """The ``rejected_flights`` table (schemas/tables/rejected_flights.json)."""
    import pandas as pd

    from pipeline.events import RejectedFlight

    return pd.DataFrame(
        [dataclasses.asdict(r) for r in rejected],
        columns=[f.name for f in dataclasses.fields(RejectedFlight)],
    )
