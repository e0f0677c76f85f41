"""The study's PDF: a summary page, per-session data quality, then one section per study stage
with its figures and the tables of :data:`TABLES`."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from pipeline.stages.common import figure_paths

TITLE = "Study report"
WANTS = ("stiffness", "clusters", "domain", "classify", "control", "torques")
TABLES = (  # (stage, result attribute, title, caption); shown in that stage's section
    (
        "stiffness",
        "table",
        "Table 1: leg stiffness",
        "Axial bone stiffness k1 and knee torsional stiffness k2 per subject and phase, with "
        "their 95 % bootstrap intervals over jumps (docs/model.md §2). R² is of the fit on 1/k: "
        "it is low in the concentric phase, where the leg angle varies little and 1/k hardly "
        "changes over the samples, so there is little variance to explain; the interval, not "
        "R², says how well k1 and k2 are determined.",
    ),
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
    from pipeline.report.pdf import Section, build_report
    from pipeline.stages import STAGES

    study = inputs["study"]
    quality = {u.unit: _session_quality(u) for u in inputs["sessions"]}
    for name, reason in (inputs.get("skipped") or {}).items():
        quality.setdefault("study stages", {})[f"{name} skipped"] = reason
    titles = {s.name: s.title for s in STAGES}
    sections = []
    for stage in WANTS:
        if stage not in inputs:
            continue
        figures = figure_paths(getattr(inputs[stage], "figures", ()), inputs["folders"][stage])
        tables = [
            (title, getattr(inputs[stage], attribute), caption)
            for name, attribute, title, caption in TABLES
            if name == stage
        ]
        if figures or tables:
            sections.append(Section(titles[stage], figures=figures, tables=tables, new_page=True))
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
        summary=summary_section(inputs),
        quality=quality,
        sections=sections,
    )
    return StudyReportResult(pdf.name)


def summary_section(inputs: dict):
    """The summary page: jumps kept and left out (and why), Table 1 beside the paper's,
    classification accuracy with its Wilson interval, control effects with their intervals."""
    from collections import Counter

    import pandas as pd

    from pipeline.model.params import table1_subjects
    from pipeline.report.pdf import Section

    rows: list[tuple[str, str]] = []
    units = inputs["sessions"]
    digests = _digests(units)
    jumps = sum(d.jumps for d in digests)
    landings = sum(d.landings or 0 for d in digests)
    reasons = Counter(r.split(" (")[0] for d in digests for r in d.rejected_reasons)
    rows.append(("sessions processed", str(len(units))))
    rows.append(("jumps found / landings", f"{jumps} / {landings}"))
    rows.append(
        (
            "flights not counted as jumps",
            (f"{sum(reasons.values())}: " + "; ".join(f"{n} {r}" for r, n in reasons.most_common()))
            if reasons
            else "none",
        )
    )
    if "torques" in inputs:
        excl = inputs["torques"].exclusions
        left_out = excl[excl["reason"] != "compared"]
        text = "; ".join(
            f"{n} {c}: {r}"
            for c, r, n in left_out[["condition", "reason", "n_landings"]].itertuples(index=False)
        )
        rows.append(("left out of the torque comparison", text or "none"))
    if "classify" in inputs:
        m = inputs["classify"].metrics
        overall = m[m["scope"] == "overall"]
        if len(overall):
            r = overall.iloc[0]
            n, low, high = int(r["n"]), r["accuracy_low"], r["accuracy_high"]
            rows.append(
                (
                    "classification accuracy",
                    f"{100 * r['accuracy']:.1f} % of {n} landings (95 % Wilson interval "
                    f"{100 * low:.1f}–{100 * high:.1f} %; the paper reports 93.0 %)",
                )
            )
    tables = []
    if "stiffness" in inputs:
        mine = inputs["stiffness"].table[["subject", "phase", "k1_N_per_m", "k2_Nm_per_rad"]]
        tables.append(
            (
                "Table 1, this study",
                mine,
                "Fitted per subject and phase; intervals in the stiffness section.",
            )
        )
        paper = pd.DataFrame(
            [
                {
                    "subject": f"paper {s['id']}",
                    "phase": phase,
                    "k1_N_per_m": s[f"k1_{short}_N_per_m"],
                    "k2_Nm_per_rad": s[f"k2_{short}_Nm_per_rad"],
                }
                for s in table1_subjects()
                for phase, short in (("eccentric", "ecc"), ("concentric", "con"))
            ]
        )
        tables.append(
            (
                "Table 1 of the paper",
                paper,
                "Qian, Yang & Zhu (2023) Table 1; k2 read as N·m/rad (docs/model.md §2).",
            )
        )
    if "torques" in inputs:
        cols = [
            "joint",
            "controller",
            "effect_pct",
            "ci_low_pct",
            "ci_high_pct",
            "p_value",
            "n_landings",
        ]
        comparison = inputs["torques"].comparison
        tables.append(
            (
                "Control effects on peak moments",
                comparison[[c for c in cols if c in comparison.columns]],
                "Effect of each law on the absorption-phase peak moment against no control, % of "
                "the uncontrolled peak, with its 95 % interval (mixed model; details in its section).",
            )
        )
    return Section("Summary", rows=tuple(rows), tables=tuple(tables))


def _session_quality(u) -> dict[str, str]:
    """One session's row of the study's data-quality page: its session report's digest and
    the stages that were skipped or failed."""
    report = u.result("report_session")
    digest = report.digest if report is not None else None
    row = dict(digest.quality) if digest is not None else {}
    if digest is not None and digest.landings is not None:
        row["landings"] = str(digest.landings)
    for o in u.outcomes:
        if o.status in ("skipped", "failed"):
            row[f"{o.stage} {o.status}"] = o.reason
    return row


def _digests(units) -> list:
    """The :class:`~pipeline.stages.s08_report_session.SessionDigest` of every session whose
    report was made."""
    reports = [u.result("report_session") for u in units]
    return [r.digest for r in reports if r is not None and r.digest is not None]
