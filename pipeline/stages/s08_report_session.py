"""QC contact sheets per landing and the session's PDF report."""

from __future__ import annotations

import datetime
from dataclasses import dataclass
from pathlib import Path

from pipeline.engine.declare import Param
from pipeline.stages.common import Figure, figure_paths, save_figure

TITLE = "Session report"
NEEDS = ("ingest",)
WANTS = ("align", "com", "sync", "events", "landings", "torque")
PARAMS = {
    "qc_sheets": Param(True, "draw a QC contact sheet per landing"),
    "qc_video": Param(False, "also write a short MP4 per landing"),
    "date_on_cover": Param(False, "print today's date on the summary page (breaks byte-identity)"),
}
SHEET_CAPTION = (
    "Sagittal skeleton, CoM, CoP and ground reaction force around touchdown, with the "
    "observed label and its evidence, and the CoM check against the insole force (QC contact sheet)."
)


TRACES_CAPTION = (
    "Top: total normal force of both insoles (N) on the Kinect clock, with each detected jump's "
    "take-off (▼) and touchdown (▲) at the flight's noise floor. Bottom: whole-body CoM height "
    "y and forward position x (m, lab frame); red lines at the touchdowns."
)
LANDING_COLUMNS = (
    "jump", "type", "touchdown_s", "x0_m", "vx0_mps", "vy0_mps", "peak_landing_force_N",
    "observed_stable", "label_source", "com_grf_rmse_m",
)  # fmt: skip
LANDINGS_CAPTION = (
    "Touchdown state per landing (CoM-ankle offset x0, CoM velocity vx0, vy0; "
    "docs/model.md §6), the observed stability label and where it came from, and the RMS "
    "difference between the Kinect CoM and the force-integrated CoM over the first second."
)
TORQUE_COLUMNS = (
    "jump", "leg", "phase", "peak_knee_extensor_Nm", "peak_knee_extensor_time_s",
    "peak_ankle_plantarflexor_Nm", "peak_ankle_plantarflexor_time_s", "knee_impulse_Nms",
    "ankle_impulse_Nms",
)  # fmt: skip
TORQUE_CAPTION = (
    "Absorption-phase peak extensor moments per landing and leg (left, right, and both legs "
    "summed), with the time of each peak since touchdown and the moment impulses; all columns "
    "in torques.csv."
)


@dataclass(frozen=True)
class SessionDigest:
    """What the study report shows of a session (its summary counts and data-quality row),
    so that the study report need not read the session's large stored results."""

    quality: dict[str, str]  # sync, lab frame, missing frames
    jumps: int
    landings: int | None  # None: the landings stage gave no result
    rejected_reasons: tuple[str, ...]  # why each flight was not counted as a jump


@dataclass(frozen=True)
class SessionReportResult:
    """File names (in this stage's folder) of the PDF and of the QC sheets, the figures, and
    the session's digest for the study report."""

    pdf: str
    sheets: tuple[str, ...]
    figures: tuple[Figure, ...] = ()
    digest: SessionDigest | None = None


RESULT = SessionReportResult


def run(inputs: dict, params: dict, out: Path) -> SessionReportResult:
    from pipeline import __version__
    from pipeline.figures import session_traces
    from pipeline.qc import lab_forces, qc_landings
    from pipeline.report.pdf import Section, build_report
    from pipeline.report.quality import quality_sections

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
    insoles = sync.insoles if sync is not None else None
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
                ("insoles", insoles if insoles is not None else session.insoles),
                ("treadmill", session.treadmill),
            )
            if ts is not None
        },
    )
    sections = []
    figures = []
    if events is not None or com is not None:
        traces = session_traces(insoles, com, events.jumps if events else [])
        figures.append(save_figure(traces, out, "session_traces.png", TRACES_CAPTION))
        sections.append(Section("Force, events and CoM", figures=figure_paths(figures, out)))
    if landings is not None and len(landings.table):
        table = landings.table[[c for c in LANDING_COLUMNS if c in landings.table.columns]]
        sections.append(
            Section(
                "Landings", tables=[("Touchdown state and observed label", table, LANDINGS_CAPTION)]
            )
        )
    if "torque" in inputs:
        torque = inputs["torque"]
        table = torque.table[[c for c in TORQUE_COLUMNS if c in torque.table.columns]]
        sections.append(
            Section(
                "Joint moments",
                figures=figure_paths(torque.figures, inputs["folders"]["torque"]),
                tables=[("Torque peaks", table, TORQUE_CAPTION)],
            )
        )
    pngs = [p for p in sheets if p.suffix == ".png"]
    if pngs:
        sections.append(
            Section(
                "QC contact sheets",
                thumbnails=[(p, f"jump {p.stem.split('_')[-1].lstrip('0')}") for p in pngs],
                thumbnail_caption=f"{SHEET_CAPTION} Full size in qc/ beside this report.",
            )
        )
    n_landings = 0 if landings is None else len(landings.table)
    summary = {
        "jumps found": str(len(events.jumps)) if events else "– (no events stage)",
        "landings analysed": str(n_landings),
    }
    if n_landings:
        observed = landings.table["observed_stable"]
        summary["observed stable / unstable"] = f"{int((observed == 1).sum())} / " + str(
            int((observed == 0).sum())
        )
    if sync is not None:
        summary["insole clock offset"] = f"{sync.clock.offset_s:+.4f} s ({sync.clock.method})"
    skipped = inputs.get("skipped") or {}
    summary["stages skipped"] = "; ".join(f"{k}: {v}" for k, v in skipped.items()) or "none"
    cover = {
        "subject": session.subject.id,
        "session": session.id,
        "condition": session.manifest.get("condition", "none"),
        "recorded": session.manifest.get("date", "not given in session.json"),
        "software": f"jumplab {__version__}",
        "source": str(session.root),
    }
    if params["date_on_cover"]:
        cover["report date"] = datetime.date.today().isoformat()
    pdf = build_report(
        out / "report.pdf",
        title=f"jumplab session report: {session.subject.id} / {session.id}",
        cover=cover,
        summary=Section("Summary", rows=tuple(summary.items())),
        quality=quality,
        sections=sections,
    )
    return SessionReportResult(
        pdf.name, tuple(p.name for p in sheets), tuple(figures), digest(inputs)
    )


def digest(inputs: dict) -> SessionDigest:
    """The session's :class:`SessionDigest` from this stage's inputs."""
    quality: dict[str, str] = {}
    sync = inputs.get("sync")
    if sync is not None:
        c = sync.clock
        quality["sync offset"] = f"{c.offset_s:.3f} s (confidence {c.confidence:.2f}, {c.method})"
    if "align" in inputs:
        f = inputs["align"].frame
        quality["frame"] = (
            f"{f.method}; standing tilt {f.tilt_residual_deg:.2f}° (posture, not a frame error)"
        )
    com = inputs.get("com")
    if com is not None and com.series.info.get("quality"):
        q = com.series.info["quality"]
        quality["missing frames"] = f"{100 * q.get('missing_share', 0):.1f} %"
    landings = inputs.get("landings")
    events = inputs.get("events")
    return SessionDigest(
        quality=quality,
        jumps=len(events.jumps) if events is not None else 0,
        landings=len(landings.landings.table) if landings is not None else None,
        rejected_reasons=tuple(r.reason for r in events.rejected) if events is not None else (),
    )
