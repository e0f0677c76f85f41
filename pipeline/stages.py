"""The stage list: what each step of the pipeline reads, which parameters it uses, and its files.

Session stages run once per session folder, in number order; study stages run once per study on
the results of every session. Each stage's ``run`` imports its module lazily, so listing the
stages (``jumplab study --help``) imports nothing heavy. Parameters are documented here and
overridden in ``study.toml`` under ``[parameters.<stage>]``; the resolved values are written
beside the outputs. See design.md "Data flow" and :mod:`pipeline.orchestrate`.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

from pipeline.orchestrate import Param, Stage, StageSkipped

REJECTED_FLIGHTS_CSV = "rejected_flights.csv"
"""Events stage table of the low-force intervals not counted as jumps
(:class:`pipeline.events.RejectedFlight`)."""


def _write_json(path: Path, data: Any) -> None:
    from pipeline.io.atomic import write_text

    write_text(path, json.dumps(data, indent=2, sort_keys=True, default=_json_default) + "\n")


def _json_default(value: Any) -> Any:
    import numpy as np

    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return str(value)


def _stream_summary(ts) -> dict[str, Any] | None:
    if ts is None:
        return None
    return {
        "samples": len(ts),
        "rate_hz": round(ts.rate_hz, 3),
        "start_s": ts.start_s,
        "duration_s": round(ts.duration_s, 3),
        "warnings": list(ts.info.get("warnings", [])),
    }


# -- session stages -------------------------------------------------------------------------
def run_ingest(inputs: dict, params: dict, out: Path):
    """Read and validate the session's manifest and recordings."""
    from pipeline.session import load_session

    session = load_session(inputs["session_dir"], subject=inputs.get("subject"))
    _write_json(
        out / "ingest.json",
        {
            "session": session.id,
            "subject": session.subject.id,
            "condition": session.manifest.get("condition", "none"),
            "protocol": session.manifest.get("protocol", "mixed"),
            "streams": {
                name: _stream_summary(getattr(session, name))
                for name in ("kinect", "insoles", "treadmill")
            },
        },
    )
    return session


def run_align(inputs: dict, params: dict, out: Path):
    """Camera frame -> lab frame (x forward, y up), from IMU gravity or quiet standing."""
    from pipeline.align import find_lab_frame, to_lab

    session = inputs["ingest"]
    if session.kinect is None:
        raise StageSkipped("the session has no Kinect body-tracking stream")
    axis = session.manifest.get("treadmill_axis_cam")
    frame = find_lab_frame(session.kinect, treadmill_axis_cam=axis, use_imu=params["use_imu"])
    _write_json(out / "lab_frame.json", frame.as_dict())
    return {"frame": frame, "kinect_lab": to_lab(session.kinect, frame)}


def run_com(inputs: dict, params: dict, out: Path):
    """Hanavan whole-body and segment CoM, filtered, with velocities and accelerations."""
    import pandas as pd

    from pipeline.body import BodyModel
    from pipeline.com import compute_com
    from pipeline.errors import JumplabError
    from pipeline.io.atomic import write_csv

    session, lab = inputs["ingest"], inputs["align"]["kinect_lab"]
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
    com = compute_com(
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
                "gap": com["gap"].astype(int),
            }
        ),
    )
    _write_json(out / "body.json", {"quality": com.info.get("quality"), **body.summary()})
    return com


def run_sync(inputs: dict, params: dict, out: Path):
    """Insole clock -> Kinect clock by matching CoM acceleration with insole force."""
    from pipeline.errors import JumplabError
    from pipeline.events import body_weight_warning
    from pipeline.session import add_warnings, coverage_warning
    from pipeline.sync import RELIABLE_CONFIDENCE, estimate_clock

    session, com = inputs["ingest"], inputs["com"]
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
    _write_json(out / "sync.json", clock.as_dict())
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
            f"clock sync confidence {clock.confidence:.2f} is below {RELIABLE_CONFIDENCE}: "
            "event times may be off; clock_offset_s in session.json sets the offset by hand"
        )
    insoles = add_warnings(insoles, [w for w in warnings if w])
    return {"clock": clock, "insoles": insoles}


def run_events(inputs: dict, params: dict, out: Path):
    """Jumps (take-off, flight, touchdown, settled) from the insoles' total normal force.

    Returns ``{"jumps": [Jump], "rejected": [RejectedFlight]}`` (both also written as CSV)."""
    import pandas as pd

    from pipeline.events import Jump, RejectedFlight, detect_jumps
    from pipeline.io.atomic import write_csv

    insoles = inputs["sync"]["insoles"]
    rejected: list[RejectedFlight] = []
    jumps = detect_jumps(
        insoles,
        body_weight_N=None,
        min_flight_s=params["min_flight_s"],
        settle_band=params["settle_band"],
        settle_hold_s=params["settle_hold_s"],
        rejected=rejected,
    )
    write_csv(
        out / REJECTED_FLIGHTS_CSV,
        pd.DataFrame(
            [dataclasses.asdict(r) for r in rejected],
            columns=[f.name for f in dataclasses.fields(RejectedFlight)],
        ),
    )
    rows = [{"jump": i + 1, **j.as_dict()} for i, j in enumerate(jumps)]
    columns = ["jump", *(f.name for f in dataclasses.fields(Jump))]  # a header even with none
    frame = pd.DataFrame(rows, columns=columns)
    frame["flags"] = frame["flags"].map(lambda f: ";".join(f))
    write_csv(out / "events.csv", frame)
    return {"jumps": jumps, "rejected": rejected}


def run_landings(inputs: dict, params: dict, out: Path):
    """Touchdown state, landing windows and observed stability label per jump."""
    from pipeline.io.atomic import write_csv
    from pipeline.landings import extract_landings, read_manual_labels

    session = inputs["ingest"]
    manual = read_manual_labels(session.labels_path) if session.labels_path else None
    landings = extract_landings(
        inputs["com"],
        inputs["sync"]["insoles"],
        inputs["events"]["jumps"],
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
    return landings


def run_torque(inputs: dict, params: dict, out: Path):
    """Per-leg ankle, knee and hip moments over each landing (Hof 1992, model.md §8)."""
    from pipeline.io.atomic import write_csv
    from pipeline.torque_session import landing_moments, plot_torque_comparison, torques_table

    session, com, landings = inputs["ingest"], inputs["com"], inputs["landings"]
    if not len(landings.table):
        raise StageSkipped("no landings in this session")
    size = session.subject.insole_size or session.insoles.info.get("insole_size")
    curves = landing_moments(
        com,
        inputs["sync"]["insoles"],
        landings,
        segments=com.info["segments"],
        mass_kg=session.subject.mass_kg,
        insole_size=size,
    )
    table = torques_table(landings, curves, window_s=params["window_s"])
    write_csv(out / "torques.csv", table)
    plot_torque_comparison(curves, out / "torques.png")
    return {"curves": curves, "table": table}


FIGURE_CAPTIONS: dict[str, str] = {
    "torques": "Knee and ankle extensor moments after touchdown, both legs summed, mean ± SD by "
    "condition (paper Fig. 13).",
    "jump": "Sagittal skeleton, CoM, CoP and ground reaction force around touchdown, with the "
    "observed label and its evidence (QC contact sheet).",
    "stiffness": "Leg stiffness after touchdown, mean ± SD over the vertical jumps, and stiffness "
    "against knee angle with the fitted model per phase (paper Fig. 3).",
    "clusters": "Landing clusters: mean ± SD measured CoM trajectories relative to the ankle "
    "against the model simulated from each cluster's mean touchdown state (paper Fig. 4).",
    "domain": "Stable domain of the landing model with the observed landings (paper Fig. 5, 11).",
    "control_simulated": "A typical landing simulated with no control, force compensation and "
    "buffer control (paper Fig. 7).",
    "control_domains": "Stable-domain boundaries of the three control laws (paper Fig. 8).",
    "control_belt": "Belt speed, belt acceleration and absolute CoM velocity after touchdown "
    "under buffer control, mean ± SD (paper Fig. 9).",
    "control_effect": "CoM motion of stable landings with and without control, mean ± SD; "
    "dashed lines mark the settling time (paper Fig. 10).",
    "torque_comparison": "Knee and ankle extensor moments by condition, mean ± SD over all "
    "subjects' forward landings (paper Fig. 13).",
}


def _figures_in(folders) -> list[tuple[Path, str]]:
    """Every PNG in the given stage folders with its caption (by file-name prefix)."""
    figures = []
    for folder in folders:
        for png in sorted(Path(folder).glob("*.png")):
            stem = png.stem
            prefix = max((k for k in FIGURE_CAPTIONS if stem.startswith(k)), key=len, default="")
            subject = stem[len(prefix) :].strip("_")
            caption = FIGURE_CAPTIONS.get(prefix, stem)
            figures.append((png, f"{caption} [{subject}]" if subject else caption))
    return figures


def run_session_report(inputs: dict, params: dict, out: Path):
    """QC contact sheets per landing and the session's PDF report."""
    import datetime

    from pipeline import __version__
    from pipeline.qc import lab_forces, qc_landings
    from pipeline.report.pdf import build_report, quality_sections

    session = inputs["ingest"]
    com, landings = inputs.get("com"), inputs.get("landings")
    sheets: list[Path] = []
    if params["qc_sheets"] and com is not None and landings is not None and len(landings.table):
        forces = None
        if "sync" in inputs:
            forces = lab_forces(
                inputs["sync"]["insoles"], com, insole_size=session.subject.insole_size
            )
        sheets = qc_landings(
            out / "qc",
            joints_lab=com,
            com=com,
            forces=forces,
            landings=landings.table,
            video=params["qc_video"],
        )
    quality = quality_sections(
        jump_detection=inputs.get("events"),
        kinect=session.kinect.info if session.kinect is not None else None,
        com=com.info.get("quality") if com is not None else None,
        lab_frame=inputs["align"]["frame"].as_dict() if "align" in inputs else None,
        sync=inputs["sync"]["clock"].as_dict() if "sync" in inputs else None,
        skipped=inputs.get("skipped") or None,
        recordings={
            name: ts.info.get("warnings", [])
            for name, ts in (
                ("insoles", inputs["sync"]["insoles"] if "sync" in inputs else session.insoles),
                ("treadmill", session.treadmill),
            )
            if ts is not None
        },
    )
    tables = []
    if landings is not None and len(landings.table):
        cols = ["jump", "type", "touchdown_s", "x0_m", "vx0_mps", "vy0_mps", "observed_stable"]
        tables.append(("Landings", landings.table[cols], "Touchdown state and observed label."))
    if "torque" in inputs:
        t = inputs["torque"]["table"]
        tables.append(("Torque peaks", t, "Peak extensor moments per landing and leg."))
    figures = _figures_in([out.parent / s.folder for s in SESSION_STAGES if s.name == "torque"])
    figures = figures if "torque" in inputs else []
    if sheets:  # listed, not embedded: a PDF of dozens of full-page images is slow and heavy
        import pandas as pd

        pngs = [p.name for p in sheets if p.suffix == ".png"]
        listing = pd.DataFrame({"jump": landings.table["jump"], "file": pngs})
        tables.append(
            ("QC contact sheets", listing, f"In qc/ beside this report. {FIGURE_CAPTIONS['jump']}")
        )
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
    return {"pdf": pdf.name, "sheets": [p.name for p in sheets]}


SESSION_STAGES: tuple[Stage, ...] = (
    Stage(1, "ingest", "session", run_ingest, title="Read and validate the recordings"),
    Stage(
        2,
        "align",
        "session",
        run_align,
        needs=("ingest",),
        params={"use_imu": Param(True, "use the Kinect IMU's gravity for 'up' when present")},
        title="Lab frame",
    ),
    Stage(
        3,
        "com",
        "session",
        run_com,
        needs=("ingest", "align"),
        params={
            "cutoff_hz": Param(6.0, "zero-lag Butterworth low-pass of the joints (Hz)"),
            "max_gap_s": Param(0.15, "longest joint gap bridged by interpolation (s)"),
            "min_confidence": Param(1, "lowest Kinect joint confidence kept (0-3)"),
        },
        title="Hanavan centre of mass",
    ),
    Stage(
        4,
        "sync",
        "session",
        run_sync,
        needs=("ingest", "com"),
        params={"max_offset_s": Param(10.0, "largest insole/Kinect clock offset searched (s)")},
        title="Clock synchronisation",
    ),
    Stage(
        5,
        "events",
        "session",
        run_events,
        needs=("sync",),
        params={
            "min_flight_s": Param(0.1, "shortest flight counted as a jump (s)"),
            "settle_band": Param(0.10, "settled: total force within this fraction of weight"),
            "settle_hold_s": Param(0.5, "settled: ... for at least this long (s)"),
        },
        title="Jump events",
    ),
    Stage(
        6,
        "landings",
        "session",
        run_landings,
        needs=("ingest", "com", "sync", "events"),
        params={
            "step_threshold_m": Param(0.08, "a foot moving more than this is a step (m)"),
            "trunk_threshold_deg": Param(15.0, "trunk excursion that counts as balancing (deg)"),
            "arm_threshold_m": Param(0.25, "hand excursion that counts as balancing (m)"),
            "label_window_s": Param(1.5, "window after touchdown for the observed label (s)"),
        },
        title="Landing states and observed stability",
    ),
    Stage(
        7,
        "torque",
        "session",
        run_torque,
        needs=("ingest", "com", "sync", "landings"),
        params={"window_s": Param(1.0, "window after touchdown for peaks and impulses (s)")},
        title="Knee and ankle torques",
    ),
    Stage(
        8,
        "report_session",
        "session",
        run_session_report,
        needs=("ingest",),
        wants=("align", "com", "sync", "events", "landings", "torque"),
        params={
            "qc_sheets": Param(True, "draw a QC contact sheet per landing"),
            "qc_video": Param(False, "also write a short MP4 per landing"),
            "date_on_cover": Param(False, "print today's date on the cover (breaks byte-identity)"),
        },
        title="Session report",
    ),
)


# -- study stages --------------------------------------------------------------------------
def _subject_units(inputs: dict, subject_id: str) -> list:
    """The session results of one subject that reached the landings stage."""
    return [
        u
        for u in inputs["sessions"]
        if u.unit.split("/")[0] == subject_id and u.result("landings") is not None
    ]


def _landings_of(units, jump_type: str | None = None):
    """(table, windows) of the given session results, optionally of one jump type."""
    import pandas as pd

    tables, windows = [], []
    for u in units:
        ls = u.result("landings")
        keep = ls.table["type"] == jump_type if jump_type else pd.Series(True, index=ls.table.index)
        tables.append(ls.table[keep])
        windows.extend(w for w, k in zip(ls.windows, keep, strict=True) if k)
    table = pd.concat(tables, ignore_index=True) if tables else pd.DataFrame()
    return table, windows


def _save(fig, path: Path) -> None:
    import matplotlib.pyplot as plt

    from pipeline.io.atomic import save_figure

    save_figure(path, fig)
    plt.close(fig)


def run_stiffness(inputs: dict, params: dict, out: Path):
    """Leg stiffness k1, k2 per subject and phase from the vertical jumps (model.md §2)."""
    import pandas as pd

    from pipeline.errors import JumplabError
    from pipeline.io.atomic import write_csv
    from pipeline.stiffness import (
        all_series,
        fit_stiffness,
        segment_length,
        stiffness_figure,
        subject_model_params,
    )

    fits, model_params, problems = [], {}, {}
    for subject_id, subject in inputs["study"].subjects.items():
        units = _subject_units(inputs, subject_id)
        _, windows = _landings_of(units, "vertical")
        if not windows:
            problems[subject_id] = "no vertical jumps"
            continue
        length = segment_length(subject)
        fit = fit_stiffness(
            windows, length, mass_kg=subject.mass_kg, n_boot=params["n_boot"], seed=params["seed"]
        )
        fit["subject"] = subject_id
        fits.append(fit)
        fig = stiffness_figure(
            all_series(windows), fit, length, mass_kg=subject.mass_kg, title=f"Subject {subject_id}"
        )
        _save(fig, out / f"stiffness_{subject_id}.png")
        standing = _standing(units)
        table, _ = _landings_of(units)
        try:
            mp = subject_model_params(subject, fit, standing, table)
        except JumplabError as err:
            problems[subject_id] = str(err)
            continue
        mp.to_toml(out / f"params_{subject_id}.toml")
        model_params[subject_id] = mp
    if not fits:
        raise StageSkipped("no subject has vertical jumps")
    write_csv(out / "stiffness.csv", pd.concat(fits, ignore_index=True))
    _write_json(out / "problems.json", problems)
    return {"params": model_params, "problems": problems}


def _standing(units):
    """The com-stage series over the first quiet standing of the subject's first session."""
    for u in units:
        frame, com = u.result("align")["frame"], u.result("com")
        t0, t1 = frame.standing_s
        if t1 > t0:
            return com.sliced(t0, t1)
    raise StageSkipped("no quiet standing found in any session")


def _subject_params(inputs: dict, subject_id: str):
    return inputs["stiffness"]["params"].get(subject_id)


def run_clusters(inputs: dict, params: dict, out: Path):
    """K-means landing conditions and model-vs-measured CoM trajectories (model.md §7)."""
    import pandas as pd

    from pipeline.clusters import cluster_landings, compare_with_model, comparison_figure
    from pipeline.io.atomic import write_csv

    summaries, rmses, results = [], [], {}
    for subject_id in inputs["study"].subjects:
        mp = _subject_params(inputs, subject_id)
        units = _subject_units(inputs, subject_id)
        table, windows = _landings_of(units, "forward")
        table = table[table["condition"] == "none"].reset_index(drop=True)
        windows = [w for w in windows if w.info.get("condition") == "none"]
        if mp is None or len(table) < params["min_jumps"]:
            continue
        result = cluster_landings(
            table, n_clusters=params["n_clusters"] or None, seed=params["seed"]
        )
        summaries.append(result.summary.assign(subject=subject_id))
        rmse = compare_with_model(result, windows, mp, "none")
        rmses.append(rmse.assign(subject=subject_id))
        _save(
            comparison_figure(result, windows, mp, "none", title=f"Subject {subject_id}"),
            out / f"clusters_{subject_id}.png",
        )
        results[subject_id] = result
    if not summaries:
        raise StageSkipped("no subject has fitted parameters and enough forward jumps")
    write_csv(out / "clusters.csv", pd.concat(summaries, ignore_index=True))
    write_csv(out / "cluster_rmse.csv", pd.concat(rmses, ignore_index=True))
    return results


def run_domain(inputs: dict, params: dict, out: Path):
    """Stable domains per subject and control law over the range the data covers (§6)."""
    import numpy as np
    import pandas as pd

    from pipeline.classify import subject_domain
    from pipeline.io.atomic import write_csv

    domains, grids, bounds = {}, [], []
    for subject_id in inputs["study"].subjects:
        mp = _subject_params(inputs, subject_id)
        table, _ = _landings_of(_subject_units(inputs, subject_id), "forward")
        if mp is None or not len(table):
            continue
        doms = subject_domain(
            mp, table, tuple(params["controllers"]), n=params["grid_n"], margin=params["margin"]
        )
        domains[subject_id] = doms
        for law, d in doms.items():
            xx, vv = (a.ravel() for a in np.meshgrid(d.x0_m, d.vx0_mps))
            grids.append(
                pd.DataFrame(
                    {
                        "subject": subject_id,
                        "controller": law,
                        "x0_m": xx,
                        "vx0_mps": vv,
                        "stable": d.stable.ravel().astype(int),
                    }
                )
            )
            bounds.append(d.boundaries.assign(subject=subject_id, controller=law))
    if not domains:
        raise StageSkipped("no subject has fitted parameters and forward jumps")
    write_csv(out / "domain.csv", pd.concat(grids, ignore_index=True))
    write_csv(out / "boundaries.csv", pd.concat(bounds, ignore_index=True))
    return domains


def run_classify(inputs: dict, params: dict, out: Path):
    """Predicted vs observed stability of every forward landing (Fig. 5, 11)."""
    import pandas as pd

    from pipeline.classify import classification_metrics, classify_landings, domain_figure
    from pipeline.io.atomic import write_csv

    tables = []
    for subject_id, doms in inputs["domain"].items():
        mp = _subject_params(inputs, subject_id)
        table, _ = _landings_of(_subject_units(inputs, subject_id))
        table = classify_landings(mp, table)
        tables.append(table)
        fig = domain_figure(doms, table[table["type"] == "forward"], title=f"Subject {subject_id}")
        _save(fig, out / f"domain_{subject_id}.png")
    if not tables:
        raise StageSkipped("no stable domain was computed")
    landings = pd.concat(tables, ignore_index=True)
    metrics = classification_metrics(landings)
    write_csv(out / "landings.csv", landings)
    write_csv(out / "classification.csv", metrics)
    return {"landings": landings, "metrics": metrics}


def run_control(inputs: dict, params: dict, out: Path):
    """Control laws compared: simulated (Fig. 7, 8) and measured (Fig. 9, 10, settling)."""
    import pandas as pd

    from pipeline.classify import domain_ranges
    from pipeline.control import (
        belt_response_figure,
        control_effect_figure,
        domain_boundaries_overlay,
        settling_time,
        simulate_control_comparison,
    )
    from pipeline.io.atomic import write_csv

    settling = []
    for subject_id in inputs["study"].subjects:
        mp = _subject_params(inputs, subject_id)
        table, windows = _landings_of(_subject_units(inputs, subject_id), "forward")
        if mp is None or not len(table):
            continue
        typical = table[table["observed_stable"] == 1]
        typical = typical if len(typical) else table
        x0, vx0 = float(typical["x0_m"].median()), float(typical["vx0_mps"].median())
        fig, _ = simulate_control_comparison(mp, x0, vx0)
        _save(fig, out / f"control_simulated_{subject_id}.png")
        fig, _ = domain_boundaries_overlay(mp, domain_ranges(table), n=params["grid_n"])
        _save(fig, out / f"control_domains_{subject_id}.png")
        stable_windows = [
            w for w, ok in zip(windows, table["observed_stable"], strict=True) if ok == 1
        ]
        buffer = [w for w in windows if w.info.get("condition") == "buffer"]
        if buffer:
            _save(belt_response_figure(buffer), out / f"control_belt_{subject_id}.png")
        _save(control_effect_figure(stable_windows), out / f"control_effect_{subject_id}.png")
        settling.append(settling_time(stable_windows).assign(subject=subject_id))
    if not settling:
        raise StageSkipped("no subject has fitted parameters and forward jumps")
    table = pd.concat(settling, ignore_index=True)
    write_csv(out / "settling.csv", table)
    return table


def run_torque_compare(inputs: dict, params: dict, out: Path):
    """Peak knee and ankle torques by condition, with Welch's t and Hedges' g (§8)."""
    import pandas as pd

    from pipeline.io.atomic import write_csv
    from pipeline.torque_session import compare_conditions, plot_torque_comparison

    tables, curves = [], []
    for u in inputs["sessions"]:
        res = u.result("torque")
        if res is not None:
            tables.append(res["table"])
            curves.extend(res["curves"])
    if not tables:
        raise StageSkipped("no session produced torques")
    torques = pd.concat(tables, ignore_index=True)
    comparison = compare_conditions(torques)
    write_csv(out / "torques.csv", torques)
    write_csv(out / "torque_comparison.csv", comparison)
    plot_torque_comparison(curves, out / "torque_comparison.png")
    return comparison


STUDY_STAGES: tuple[Stage, ...] = (
    Stage(
        10,
        "stiffness",
        "study",
        run_stiffness,
        params={
            "n_boot": Param(200, "bootstrap resamples over jumps for the confidence intervals"),
            "seed": Param(0, "seed of the bootstrap"),
        },
        title="Leg stiffness (Table 1, Fig. 3)",
    ),
    Stage(
        11,
        "clusters",
        "study",
        run_clusters,
        needs=("stiffness",),
        params={
            "n_clusters": Param(0, "number of K-means clusters; 0 = chosen by silhouette (2-6)"),
            "seed": Param(0, "K-means random_state"),
            "min_jumps": Param(6, "fewest uncontrolled forward jumps to cluster"),
        },
        title="Landing clusters and model vs experiment (Fig. 4)",
    ),
    Stage(
        12,
        "domain",
        "study",
        run_domain,
        needs=("stiffness",),
        params={
            "controllers": Param(["none", "force", "buffer"], "control laws simulated"),
            "grid_n": Param(121, "grid points per axis of the stable domain"),
            "margin": Param(0.2, "grid margin beyond the landings, as a fraction of their span"),
        },
        title="Stable domains (Fig. 5, 8)",
    ),
    Stage(
        13,
        "classify",
        "study",
        run_classify,
        needs=("stiffness", "domain"),
        title="Stability classification (Fig. 5, 11)",
    ),
    Stage(
        14,
        "control",
        "study",
        run_control,
        needs=("stiffness",),
        params={"grid_n": Param(61, "grid points per axis of the boundary overlay")},
        title="Treadmill control compared (Fig. 7-10)",
    ),
    Stage(
        15,
        "torques",
        "study",
        run_torque_compare,
        title="Joint torques by condition (Fig. 13)",
    ),
)


def run_study_report(inputs: dict, params: dict, out: Path):
    """The study's PDF: cover, per-session data quality, every study figure and table."""
    import pandas as pd

    from pipeline import __version__
    from pipeline.report.pdf import build_report

    study = inputs["study"]
    quality: dict[str, dict[str, str]] = {}
    for u in inputs["sessions"]:
        row: dict[str, str] = {}
        sync = u.result("sync")
        if sync is not None:
            c = sync["clock"]
            row["sync offset"] = f"{c.offset_s:.3f} s (confidence {c.confidence:.2f}, {c.method})"
        align = u.result("align")
        if align is not None:
            f = align["frame"]
            row["frame"] = f"{f.method}, residual tilt {f.tilt_residual_deg:.2f} deg"
        com = u.result("com")
        if com is not None and com.info.get("quality"):
            q = com.info["quality"]
            row["missing frames"] = f"{100 * q.get('missing_share', 0):.1f} %"
        landings = u.result("landings")
        if landings is not None:
            row["landings"] = str(len(landings.table))
        for o in u.outcomes:
            if o.status in ("skipped", "failed"):
                row[f"{o.stage} {o.status}"] = o.reason
        quality[u.unit] = row
    for name, reason in (inputs.get("skipped") or {}).items():
        quality.setdefault("study stages", {})[f"{name} skipped"] = reason
    tables = []
    folders = [out.parent / s.folder for s in STUDY_STAGES if s.name in inputs]
    for name, title, caption in (
        ("10_stiffness/stiffness.csv", "Table 1: leg stiffness", "k1 (N/m), k2 (N·m/rad), R²."),
        ("13_classify/classification.csv", "Classification", "Predicted vs observed labels."),
        ("14_control/settling.csv", "Settling time", "Mean |vx| below 0.05 m/s, per condition."),
        ("15_torques/torque_comparison.csv", "Torque peaks by condition", "Welch t, Hedges g."),
    ):
        path = out.parent / name
        if path.is_file():
            tables.append((title, pd.read_csv(path), caption))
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
        figures=_figures_in(folders),
        tables=tables,
    )
    return {"pdf": pdf.name}


STUDY_STAGES = STUDY_STAGES + (
    Stage(
        16,
        "report",
        "study",
        run_study_report,
        wants=tuple(s.name for s in STUDY_STAGES),
        title="Study report",
    ),
)

STAGES: tuple[Stage, ...] = SESSION_STAGES + STUDY_STAGES
