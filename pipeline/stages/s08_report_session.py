"""QC contact sheets per landing and the session's PDF report."""

from __future__ import annotations

import datetime
from dataclasses import dataclass
from pathlib import Path

from pipeline.engine.declare import Param
from pipeline.stages.common import figure_paths

TITLE = "Session report"
NEEDS = ("ingest",)
WANTS = ("align", "com", "sync", "events", "landings", "torque")
PARAMS = {
    "qc_sheets": Param(True, "draw a QC contact sheet per landing"),
    "qc_video": Param(False, "also write a short MP4 per landing"),
    "date_on_cover": Param(False, "print today's date on the cover (breaks byte-identity)"),
}
SHEET_CAPTION = (
    "Sagittal skeleton, CoM, CoP and ground reaction force around touchdown, with the "
    "observed label and its evidence, and the CoM check against the insole force (QC contact sheet)."
)


@dataclass(frozen=True)
class SessionReportResult:
    """File names (in this stage's folder) of the PDF and of the QC sheets."""

    pdf: str
    sheets: tuple[str, ...]


RESULT = SessionReportResult


def run(inputs: dict, params: dict, out: Path) -> SessionReportResult:
    from pipeline import __version__
    from pipeline.qc import lab_forces, qc_landings
    from pipeline.report.pdf import build_report, quality_sections

    session = inputs["ingest"].session
    com = inputs["com"].series if "com" in inputs else None
    landings = inputs["landings"].landings if "landings" in inputs else None
    sync = inputs.get("sync")
    sheets: list[Path] = []
    if params["qc_sheets"] and com is not None and landings is not None and len(landings.table):
        forces = None
        if sync is not None:
            forces = lab_forces(sync.insoles, com, insole_size=session.subject.insole_size)
        sheets = qc_landings(
            out / "qc",
            joints_lab=com,
            com=com,
            forces=forces,
            landings=landings.table,
            windows=landings.windows,
            video=params["qc_video"],
        )
    events = inputs.get("events")
    quality = quality_sections(
        jump_detection=(
            {"jumps": events.jumps, "rejected": events.rejected, "body_weight": events.body_weight}
            if events
            else None
        ),
        kinect=session.kinect.info if session.kinect is not None else None,
        com=com.info.get("quality") if com is not None else None,
        lab_frame=inputs["align"].frame.as_dict() if "align" in inputs else None,
        sync=sync.clock.as_dict() if sync is not None else None,
        skipped=inputs.get("skipped") or None,
        recordings={
            name: ts.info.get("warnings", [])
            for name, ts in (
                ("insoles", sync.insoles if sync is not None else session.insoles),
                ("treadmill", session.treadmill),
            )
            if ts is not None
        },
    )
    tables = []
    if landings is not None and len(landings.table):
        cols = ["jump", "type", "touchdown_s", "x0_m", "vx0_mps", "vy0_mps", "observed_stable"]
        tables.append(("Landings", landings.table[cols], "Touchdown state and observed label."))
    figures = []
    if "torque" in inputs:
        torque = inputs["torque"]
        tables.append(("Torque peaks", torque.table, "Peak extensor moments per landing and leg."))
        figures = figure_paths(torque.figures, inputs["folders"]["torque"])
    if sheets:  # listed, not embedded: a PDF of dozens of full-page images is slow and heavy
        import pandas as pd

        pngs = [p.name for p in sheets if p.suffix == ".png"]
        listing = pd.DataFrame({"jump": landings.table["jump"], "file": pngs})
        tables.append(("QC contact sheets", listing, f"In qc/ beside this report. {SHEET_CAPTION}"))
    pdf = build_report(
        out / "report.pdf",
        title=f"jumplab session report: {session.subject.id} / {session.id}",
        cover={
            "subject": session.subject.id,
            "session": session.id,
            "condition": session.manifest.get("condition", "none"),
            "recorded": session.manifest.get("date", "unknown"),
            "software": f"jumplab {__version__}",
            "source": str(session.root),
            "report date": datetime.date.today().isoformat() if params["date_on_cover"] else "-",
        },
        quality=quality,
        figures=figures,
        tables=tables,
    )
    return SessionReportResult(pdf.name, tuple(p.name for p in sheets))
