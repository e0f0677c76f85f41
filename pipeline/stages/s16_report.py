"""The study's PDF: cover, per-session data quality, every study figure and table."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from pipeline.stages.common import figure_paths

TITLE = "Study report"
WANTS = ("stiffness", "clusters", "domain", "classify", "control", "torques")
TABLES = (  # (stage, result attribute, title, caption)
    ("stiffness", "table", "Table 1: leg stiffness", "k1 (N/m), k2 (N·m/rad), R²."),
    (
        "clusters",
        "centres",
        "Landing clusters",
        "Per subject and cluster: jumps assigned, stable (clustered), with a recovery step (not "
        "compared), core; centre x0 (m), vx0, vy0 (m/s), y0 (m); RMSE of the core mean against "
        "the model simulated from the centre (m, m/s).",
    ),
    (
        "classify",
        "metrics",
        "Classification",
        "Predicted vs observed stability, positive class = unstable: confusion counts tp/fp/tn/fn, "
        "accuracy with Wilson 95 % interval over landings (unit of analysis: the landing; a "
        "subject's landings are not independent subjects), per condition and per subject.",
    ),
    ("control", "settling", "Settling time", "Mean |vx| below 0.05 m/s, per condition."),
    (
        "torques",
        "comparison",
        "Control effects on peak moments",
        "Effect of each law on the absorption-phase peak knee extensor and ankle plantarflexor "
        "moments against no control, adjusted for the touchdown state, subject as a random "
        "effect (method column); percentages of the uncontrolled peak at the mean state.",
    ),
    (
        "torques",
        "exclusions",
        "Landings compared and left out",
        "Forward landings per condition: compared, or left out and why.",
    ),
    (
        "torques",
        "sensitivity",
        "Peak moments against the low-pass cut-off",
        "Mean peaks of the compared landings with kinematics and forces low-passed at each "
        "cut-off (0 Hz: unfiltered).",
    ),
)


@dataclass(frozen=True)
class StudyReportResult:
    """File name of the study PDF in this stage's folder."""

    pdf: str


RESULT = StudyReportResult


def run(inputs: dict, params: dict, out: Path) -> StudyReportResult:
    from pipeline import __version__
    from pipeline.report.pdf import build_report

    study = inputs["study"]
    quality = {u.unit: _session_quality(u) for u in inputs["sessions"]}
    for name, reason in (inputs.get("skipped") or {}).items():
        quality.setdefault("study stages", {})[f"{name} skipped"] = reason
    tables = [
        (title, getattr(inputs[stage], attribute), caption)
        for stage, attribute, title, caption in TABLES
        if stage in inputs
    ]
    figures = []
    for stage in WANTS:
        if stage in inputs and hasattr(inputs[stage], "figures"):
            figures += figure_paths(inputs[stage].figures, inputs["folders"][stage])
    pdf = build_report(
        out / "study_report.pdf",
        title=f"jumplab study report: {study.name}",
        cover={
            "study": study.name,
            "subjects": ", ".join(study.subjects),
            "sessions": str(sum(len(v) for v in study.session_dirs.values())),
            "software": f"jumplab {__version__}",
            "source": str(study.path),
        },
        quality=quality,
        figures=figures,
        tables=tables,
    )
    return StudyReportResult(pdf.name)


def _session_quality(u) -> dict[str, str]:
    """One session's row of the study's data-quality page."""
    row: dict[str, str] = {}
    sync = u.result("sync")
    if sync is not None:
        c = sync.clock
        row["sync offset"] = f"{c.offset_s:.3f} s (confidence {c.confidence:.2f}, {c.method})"
    align = u.result("align")
    if align is not None:
        f = align.frame
        row["frame"] = f"{f.method}, residual tilt {f.tilt_residual_deg:.2f} deg"
    com = u.result("com")
    if com is not None and com.series.info.get("quality"):
        q = com.series.info["quality"]
        row["missing frames"] = f"{100 * q.get('missing_share', 0):.1f} %"
    landings = u.result("landings")
    if landings is not None:
        row["landings"] = str(len(landings.landings.table))
    for o in u.outcomes:
        if o.status in ("skipped", "failed"):
            row[f"{o.stage} {o.status}"] = o.reason
    return row
