"""Writing a virtual study folder: manifests, recordings in the real formats, and the truth.

Layout (docs/interfaces.md "Manifests")::

    study.toml
    S<i>/subject.json
    S<i>/truth/subject.json                 Table-1 stiffnesses, l, c, standing pose, ModelParams
    S<i>/<session>/session.json             files: kinect, insoles, treadmill
    S<i>/<session>/kinect.json.gz           (or kinect.json)  Azure Kinect offline_processor JSON
    S<i>/<session>/insoles.txt              Moticon text export
    S<i>/<session>/belt.csv                 treadmill log (Kinect clock)
    S<i>/<session>/truth/jumps.csv          per jump: target and distance flown, times on both clocks,
                                            touchdown state, labels
    S<i>/<session>/truth/session.json       clocks, camera pose, insole gains, subject constants
    S<i>/<session>/truth/com.csv            per Kinect frame: the true (de Leva) CoM, lab frame
    S<i>/<session>_mcap/session.json        the same recording as one MCAP file (not in
    S<i>/<session>_mcap/session.mcap        study.toml; ``--no-mcap`` skips it)

Sessions per subject: ``vertical`` (condition none, all vertical jumps) and ``forward_<c>`` for
each condition c, the forward jumps split as evenly as possible (the first conditions get the
remainder: 50 over none, buffer -> 25 + 25).

Randomness: every session draws from ``numpy.random.default_rng([seed, subject, session index])``,
so one session can be regenerated alone (:func:`generate_session`) and the same seed gives
byte-identical files.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.constants import GRAVITY_MPS2
from pipeline.io.atomic import write_csv, write_text
from pipeline.model.controllers import NO_CONTROL
from pipeline.synth.protocol import DEFAULT_TARGETS_M, INSOLE_RATE_HZ

STUDY_DATE = "2026-05-04"
DEFAULT_BELT_RESPONSE = 1.0
"""R of the virtual human's response to belt control (:func:`pipeline.synth.trial.landing_params`)."""
TRUTH_COLUMNS = (
    "jump", "type", "condition", "target_m", "distance_m", "takeoff_kinect_s", "touchdown_kinect_s", "takeoff_insole_s",
    "touchdown_insole_s", "flight_s", "jump_height_m", "x0_m", "vx0_mps", "vy0_mps", "r0_m",
    "y0_m", "observed_stable", "model_stable", "outcome", "step_foot", "arms_moved",
    "recovery_onset_s", "peak_knee_extensor_Nm", "peak_ankle_plantarflexor_Nm",
)  # fmt: skip
"""Per jump; the two peaks are the noise-free, unfiltered landing-phase moments
(:func:`pipeline.synth.landing_truth.noise_free_peaks`)."""


@dataclass(frozen=True)
class SessionSpec:
    """One session to generate."""

    subject: int
    index: int  # position among the subject's sessions (0 = vertical)
    name: str
    kind: str  # "vertical" | "forward"
    condition: str
    n_jumps: int
    imu: bool
    belt_response: float = DEFAULT_BELT_RESPONSE
    targets_m: tuple[float, ...] = DEFAULT_TARGETS_M


def session_specs(
    subject: int,
    vertical: int,
    forward: int,
    conditions: list[str],
    belt_response: float = DEFAULT_BELT_RESPONSE,
    targets_m: tuple[float, ...] = DEFAULT_TARGETS_M,
) -> list[SessionSpec]:
    """The sessions of one subject (module docstring); forward jumps aim at ``targets_m`` (m)."""
    specs = []
    if vertical > 0:
        specs.append(SessionSpec(subject, 0, "vertical", "vertical", NO_CONTROL, vertical, True))
    k = len(conditions)
    for i, cond in enumerate(conditions):
        n = forward // k + (1 if i < forward % k else 0)
        if n > 0:
            imu = i < k - 1 or k == 1
            specs.append(
                SessionSpec(
                    subject,
                    i + 1,
                    f"forward_{cond}",
                    "forward",
                    cond,
                    n,
                    imu,
                    belt_response,
                    tuple(targets_m),
                )
            )
    return specs


@dataclass
class GeneratedSession:
    """A session in memory: the device streams and the truth."""

    spec: SessionSpec
    subject: Any
    timeline: Any
    frames: list[dict]
    kinect_truth: dict
    insoles: Any
    insole_truth: dict
    treadmill: Any
    clocks: Any
    camera: Any
    camera_params: dict
    jumps_table: Any  # pandas DataFrame
    truth: dict


def generate_session(
    spec: SessionSpec, *, seed: int, insole_rate_hz: float = INSOLE_RATE_HZ, subject=None
) -> GeneratedSession:
    """Simulate one session (all streams and truth in memory; nothing written)."""
    from pipeline.synth.devices import draw_camera, draw_clocks, kinect_frames, treadmill_series
    from pipeline.synth.insoles import insole_series, session_start
    from pipeline.synth.landing_truth import noise_free_peaks
    from pipeline.synth.protocol import forward_plan, plan_jumps
    from pipeline.synth.subject import VirtualSubject
    from pipeline.synth.trial import build_timeline

    subj = subject or VirtualSubject.from_table1(spec.subject)
    rng = np.random.default_rng([seed, spec.subject, spec.index])
    if spec.kind == "forward":
        plans = forward_plan(subj, spec.condition, spec.n_jumps, seed, spec.targets_m)
    else:
        plans = plan_jumps(subj, spec.kind, spec.condition, spec.n_jumps, rng)
    timeline = build_timeline(subj, plans, rng, belt_response=spec.belt_response)
    clocks = draw_clocks(float(timeline.t_s[-1]), rng)
    camera, camera_params = draw_camera(rng)
    frames, ktruth = kinect_frames(subj, timeline, clocks, camera, rng, imu=spec.imu)
    date = STUDY_DATE
    start = session_start(date, 600 * spec.index + 3600 * (spec.subject - 1))
    insoles, itruth = insole_series(
        subj,
        timeline,
        clocks,
        rng,
        rate_hz=insole_rate_hz,
        start_time=start,
        name=f"{subj.id}_{spec.name}",
    )
    treadmill = treadmill_series(timeline, clocks, rng)
    table = _jumps_table(subj, spec, timeline, clocks)
    truth = _session_truth(subj, spec, clocks, camera, camera_params, ktruth, itruth, seed)
    gen = GeneratedSession(
        spec, subj, timeline, frames, ktruth, insoles, itruth, treadmill, clocks, camera,
        camera_params, table, truth,
    )  # fmt: skip
    peaks = noise_free_peaks(gen)
    for column in ("peak_knee_extensor_Nm", "peak_ankle_plantarflexor_Nm"):
        table[column] = peaks[column].to_numpy()
    return gen


def _jumps_table(subject, spec: SessionSpec, timeline, clocks):
    import pandas as pd

    from pipeline.model.domain import verdicts

    jumps = timeline.jumps
    x0 = np.array([j.plan.x0_m for j in jumps])
    vx0 = np.array([j.plan.vx0_mps for j in jumps])
    vy0 = np.array([j.plan.vy0_mps for j in jumps])
    y0 = np.array([j.y0_m for j in jumps])
    model = (
        np.asarray(verdicts(subject.params, spec.condition, x0, vx0, vy0_mps=vy0, y0_m=y0), bool)
        if jumps
        else np.zeros(0, bool)
    )
    rows = []
    for j, ok in zip(jumps, model, strict=True):
        to_k = float(clocks.kinect_from_session(j.takeoff_s))
        td_k = float(clocks.kinect_from_session(j.touchdown_s))
        rows.append(
            {
                "jump": j.plan.index,
                "type": j.plan.kind,
                "condition": j.plan.condition,
                "target_m": j.plan.target_m,
                "distance_m": j.plan.takeoff_x_m + j.plan.vx0_mps * j.flight_s - j.plan.x0_m,
                "takeoff_kinect_s": to_k,
                "touchdown_kinect_s": td_k,
                "takeoff_insole_s": float(clocks.insole_from_kinect(to_k)),
                "touchdown_insole_s": float(clocks.insole_from_kinect(td_k)),
                "flight_s": j.flight_s,
                "jump_height_m": j.jump_height_m,
                "x0_m": j.plan.x0_m,
                "vx0_mps": j.plan.vx0_mps,
                "vy0_mps": j.plan.vy0_mps,
                "r0_m": j.plan.r0_m,
                "y0_m": j.y0_m,
                "observed_stable": int(j.observed_stable),
                "model_stable": int(ok),
                "outcome": j.outcome,
                "step_foot": j.step_foot,
                "arms_moved": int(j.arms_moved),
                "recovery_onset_s": j.onset_s,
                "peak_knee_extensor_Nm": np.nan,  # filled by generate_session
                "peak_ankle_plantarflexor_Nm": np.nan,
            }
        )
    return pd.DataFrame(rows, columns=list(TRUTH_COLUMNS))


def _session_truth(subject, spec, clocks, camera, camera_params, ktruth, itruth, seed) -> dict:
    return {
        "subject": subject.id,
        "session": spec.name,
        "condition": spec.condition,
        "seed": seed,
        "belt_response": spec.belt_response,
        "clock": {
            "insole_to_kinect_offset_s": clocks.insole_offset_s,
            "insole_drift": clocks.insole_drift,
            "convention": "t_kinect = t_insole * (1 + drift) + offset_s",
            "kinect_first_frame_s": float(ktruth["time_kinect_s"][0]),
        },
        "camera": {
            "lab_from_camera_rotation": camera.rotation.tolist(),
            "lab_from_camera_translation_m": camera.translation.tolist(),
            "convention": "v_lab = rotation @ v_cam + translation (pipeline.align.LabFrame)",
            **camera_params,
            "imu": spec.imu,
            "imu_to_depth_rotation": ktruth["imu_to_depth_rotation"],
        },
        "insoles": {k: float(v) for k, v in itruth.items()},
        "body_weight_N": subject.mass_kg * GRAVITY_MPS2,
        "k1_ecc_N_per_m": subject.k1_ecc_N_per_m,
        "k1_con_N_per_m": subject.k1_con_N_per_m,
        "k2_ecc_Nm_per_rad": subject.k2_ecc_Nm_per_rad,
        "k2_con_Nm_per_rad": subject.k2_con_Nm_per_rad,
        "com_hip_offset_m": subject.com_hip_offset_m,
        "segment_length_m": subject.segment_length_m,
        "standing_com_height_m": subject.standing_com_height_m,
        "standing_r_m": subject.standing_r_m,
        "body_model": f"de Leva 1996 Table 4 ({subject.sex}); CoM per frame in com.csv",
        "kinect_frames": len(ktruth["time_kinect_s"]),
    }


def com_truth_table(kinect_truth: dict):
    """``truth/com.csv``: per captured Kinect frame, ``time_kinect_s`` and the CoM of the noise-free
    pose ``com_x_m``, ``com_y_m``, ``com_z_m`` (lab frame; the generator's de Leva body, which
    the pipeline does not share: docs/model.md §16), rounded to 1 µs and 1 µm."""
    import pandas as pd

    com = np.round(np.asarray(kinect_truth["com_lab_m"], dtype=float), 6)
    return pd.DataFrame(
        {
            "time_kinect_s": np.round(np.asarray(kinect_truth["time_kinect_s"]), 6),
            "com_x_m": com[:, 0],
            "com_y_m": com[:, 1],
            "com_z_m": com[:, 2],
        }
    )


def _dumps(obj: Any) -> str:
    return json.dumps(obj, indent=2, sort_keys=True) + "\n"


def write_session(
    folder: str | Path, gen: GeneratedSession, *, kinect_gzip: bool = True, mcap: bool = True
) -> Path:
    """Write one generated session into ``folder`` (and ``<folder>_mcap`` unless ``mcap`` off)."""
    from pipeline.io.kinect_write import write_kinect_json
    from pipeline.io.moticon import write_moticon
    from pipeline.io.treadmill import write_treadmill_csv

    folder = Path(folder)
    kinect_name = "kinect.json.gz" if kinect_gzip else "kinect.json"
    write_kinect_json(
        folder / kinect_name,
        gen.frames,
        extra={
            "source_file": f"C:/lab/{gen.subject.id}/{gen.spec.name}.mkv",
            "depth_mode": "NFOV_UNBINNED",
            "frames_per_second": 30,
        },
    )
    write_moticon(folder / "insoles.txt", gen.insoles)
    write_treadmill_csv(folder / "belt.csv", gen.treadmill)
    files = {"kinect": kinect_name, "insoles": "insoles.txt", "treadmill": "belt.csv"}
    write_text(folder / "session.json", _dumps(_manifest(gen, gen.spec.name, files)))
    write_csv(folder / "truth" / "jumps.csv", gen.jumps_table)
    write_text(folder / "truth" / "session.json", _dumps(gen.truth))
    write_csv(folder / "truth" / "com.csv", com_truth_table(gen.kinect_truth))
    if mcap:
        _write_mcap_copy(folder, gen, kinect_name)
    return folder


def _manifest(gen: GeneratedSession, session_id: str, files: dict[str, str]) -> dict:
    return {
        "id": session_id,
        "subject": gen.subject.id,
        "date": STUDY_DATE,
        "protocol": gen.spec.kind,
        "condition": gen.spec.condition,
        "files": files,
        "clock_offset_s": None,
        "labels": None,
        "notes": "virtual subject generated by jumplab simulate; truth in truth/",
    }


def _write_mcap_copy(folder: Path, gen: GeneratedSession, kinect_name: str) -> None:
    """The same recording as one MCAP file, in the sibling folder ``<session>_mcap``."""
    from pipeline.io.kinect import read_kinect_json
    from pipeline.io.mcap_io import write_mcap
    from pipeline.io.moticon import read_moticon
    from pipeline.io.treadmill import read_treadmill_csv

    target = folder.parent / f"{folder.name}_mcap"
    write_mcap(
        target / "session.mcap",
        kinect=read_kinect_json(folder / kinect_name),
        insoles=read_moticon(folder / "insoles.txt"),
        treadmill=read_treadmill_csv(folder / "belt.csv"),
        metadata={"subject": gen.subject.id, "session": gen.spec.name, "generator": "jumplab"},
    )
    manifest = _manifest(gen, f"{gen.spec.name}_mcap", {"mcap": "session.mcap"})
    manifest["notes"] = (
        f"the recording of ../{folder.name} as one MCAP file; truth in ../{folder.name}/truth/"
    )
    write_text(target / "session.json", _dumps(manifest))


def write_study(
    out: str | Path,
    *,
    subjects: list[int] = (1, 2, 3, 4),
    vertical: int = 20,
    forward: int = 50,
    conditions: list[str] = ("none", "buffer"),
    seed: int = 0,
    kinect_gzip: bool = True,
    mcap: bool = True,
    insole_rate_hz: float = INSOLE_RATE_HZ,
    belt_response: float = DEFAULT_BELT_RESPONSE,
    targets_m: tuple[float, ...] = DEFAULT_TARGETS_M,
    progress=None,
) -> Path:
    """Generate and write a whole study (module docstring); returns the ``study.toml`` path.

    Each subject's ``truth/torque_effect.csv`` is the effect of each control law planted in its
    noise-free forward landings (:func:`pipeline.synth.landing_truth.planted_effect`)."""
    import pandas as pd

    from pipeline.synth.landing_truth import planted_effect
    from pipeline.synth.subject import VirtualSubject

    out = Path(out)
    entries = []
    for number in subjects:
        subj = VirtualSubject.from_table1(number)
        write_text(out / subj.id / "subject.json", _dumps(subj.manifest()))
        write_text(out / subj.id / "truth" / "subject.json", _dumps(subj.truth()))
        names, forward_jumps = [], []
        for spec in session_specs(
            number, vertical, forward, list(conditions), belt_response, tuple(targets_m)
        ):
            gen = generate_session(spec, seed=seed, insole_rate_hz=insole_rate_hz, subject=subj)
            write_session(out / subj.id / spec.name, gen, kinect_gzip=kinect_gzip, mcap=mcap)
            names.append(f"{subj.id}/{spec.name}")
            if spec.kind == "forward":
                forward_jumps.append(gen.jumps_table)
            if progress:
                progress(f"{subj.id}/{spec.name}: {spec.n_jumps} jumps")
        if forward_jumps:
            effect = planted_effect(pd.concat(forward_jumps, ignore_index=True))
            write_csv(out / subj.id / "truth" / "torque_effect.csv", effect)
        entries.append((subj.id, names))
    lines = [
        "# Virtual study written by `jumplab simulate` (pipeline.synth); truth in */truth/.",
        "[study]",
        f'name = "virtual study (seed {seed})"',
        "",
    ]
    for sid, names in entries:
        lines += [
            "[[subjects]]",
            f'id = "{sid}"',
            f'subject = "{sid}/subject.json"',
            "sessions = [" + ", ".join(f'"{n}"' for n in names) + "]",
            "",
        ]
    path = out / "study.toml"
    write_text(path, "\n".join(lines))
    return path
