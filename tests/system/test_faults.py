"""Bad input through the real CLI: every fault gives a located one-sentence error or a
processed result with the problem reported (the catalogue is docs/faults.md).

One tiny study (1 subject, 2 vertical + 2 forward jumps, Kinect JSON uncompressed, MCAP copies)
is generated once for the module; each case mutates a copy of one session and runs
``inspect`` / ``validate`` / ``run`` / ``study`` through click's CliRunner.
"""

from __future__ import annotations

import csv
import gzip
import json
import shutil
from collections.abc import Callable
from pathlib import Path

import orjson
import pandas as pd
import pytest

from pipeline.io.kinect_write import write_kinect_json
from pipeline.synth.study import write_study
from tests.common import invoke, stage_dir, stage_result

NL = b"\n"


# -- the generated study and its copies -------------------------------------------------------
@pytest.fixture(scope="module")
def base(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("faults_study")
    write_study(
        root,
        subjects=[1],
        vertical=2,
        forward=2,
        conditions=["none"],
        kinect_gzip=False,
        mcap=True,
    )
    return root


def session_copy(base: Path, dst: Path, name: str = "vertical") -> Path:
    """``dst/S1/subject.json`` and ``dst/S1/<name>/`` (without truth) copied from ``base``."""
    (dst / "S1").mkdir(parents=True)
    shutil.copy(base / "S1" / "subject.json", dst / "S1" / "subject.json")
    shutil.copytree(base / "S1" / name, dst / "S1" / name, ignore=shutil.ignore_patterns("truth"))
    return dst / "S1" / name


def truth_jumps(base: Path, name: str = "vertical") -> list[dict]:
    with open(base / "S1" / name / "truth" / "jumps.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def edit_kinect(session: Path, change: Callable[[list[dict]], list[dict] | None]) -> Path:
    """Rewrite the session's Kinect JSON (the SDK layout) after ``change(frames)``."""
    path = session / "kinect.json"
    doc = orjson.loads(path.read_bytes())
    extra = {k: v for k, v in doc.items() if k not in ("frames", "joint_names", "bone_list")}
    frames = change(doc["frames"])
    write_kinect_json(path, doc["frames"] if frames is None else frames, extra=extra)
    return path


def edit_lines(path: Path, change: Callable[[list[str]], list[str]]) -> Path:
    lines = path.read_text(encoding="utf-8").split("\n")
    path.write_text("\n".join(change(lines)), encoding="utf-8")
    return path


def edit_json(path: Path, **fields) -> Path:
    data = json.loads(path.read_text(encoding="utf-8"))
    data.update(fields)
    path.write_text(json.dumps(data, indent=2), encoding="utf-8")
    return path


def moticon_header_index(lines: list[str]) -> int:
    return next(i for i, line in enumerate(lines) if line.startswith("# time\t"))


def edit_moticon_columns(path: Path, keep: Callable[[str], bool]) -> Path:
    """Keep only the insole columns whose header name passes ``keep``."""

    def change(lines):
        h = moticon_header_index(lines)
        names = lines[h][2:].split("\t")
        cols = [i for i, name in enumerate(names) if keep(name)]
        out = lines[:h] + ["# " + "\t".join(names[i] for i in cols)]
        for line in lines[h + 1 :]:
            cells = line.split("\t")
            out.append("\t".join(cells[i] for i in cols) if line else line)
        return out

    return edit_lines(path, change)


def edit_moticon_values(path: Path, column: Callable[[str], bool], value: str) -> Path:
    """Set every non-empty cell of the matching columns to ``value``."""

    def change(lines):
        h = moticon_header_index(lines)
        cols = [i for i, name in enumerate(lines[h][2:].split("\t")) if column(name)]
        out = lines[: h + 1]
        for line in lines[h + 1 :]:
            cells = line.split("\t")
            for i in cols if line else ():
                if cells[i]:
                    cells[i] = value
            out.append("\t".join(cells))
        return out

    return edit_lines(path, change)


def cut_session(session: Path, kinect_stop_s: float, insole_stop_s: float) -> None:
    """End every recording early (Kinect and belt at ``kinect_stop_s``, insoles at their own
    clock's ``insole_stop_s``), as when the recording was stopped."""
    edit_kinect(session, lambda fr: [f for f in fr if f["timestamp_usec"] * 1e-6 < kinect_stop_s])
    edit_lines(
        session / "insoles.txt",
        lambda lines: [
            ln for ln in lines if not ln or ln[0] == "#" or float(ln.split("\t")[0]) < insole_stop_s
        ],
    )
    edit_lines(
        session / "belt.csv",
        lambda lines: (
            lines[:1] + [ln for ln in lines[1:] if ln and float(ln.split(",")[0]) < kinect_stop_s]
        ),
    )


def shift_belt(session: Path, seconds: float) -> Path:
    return edit_lines(
        session / "belt.csv",
        lambda lines: (
            lines[:1]
            + [
                f"{float(ln.split(',')[0]) + seconds:.6f},{ln.split(',', 1)[1]}" if ln else ln
                for ln in lines[1:]
            ]
        ),
    )


def clean(res) -> None:
    """No traceback, no internal error, whatever the exit status."""
    assert "Traceback" not in res.output and "internal error" not in res.output, res.output
    assert res.exception is None or isinstance(res.exception, SystemExit), res.exception


def error_line(res) -> str:
    """The ``jumplab: error: ...`` line of a run that exited with status 2."""
    clean(res)
    assert res.exit_code == 2, res.output
    last = res.stderr.strip().splitlines()[-1]
    assert last.startswith("jumplab: error: ") and last.endswith("."), last
    return last


# -- faults in one data file: located error from every command ------------------------------
def _kinect_truncated(s: Path, base: Path):
    path = s / "kinect.json"
    data = path.read_bytes()
    path.write_bytes(data[: len(data) * 6 // 10])  # an unfinished writer
    return path, "line ", "truncated?"


def _kinect_bytes_flipped(s: Path, base: Path):
    path = s / "kinect.json"
    data = bytearray(path.read_bytes())
    i = len(data) // 3
    data[i] ^= 0xFF
    path.write_bytes(bytes(data))
    line = data[:i].count(NL) + 1
    return path, f"line {line}:", "not UTF-8"


def _kinect_character_flipped(s: Path, base: Path):
    path = s / "kinect.json"
    data = bytearray(path.read_bytes())
    i = data.find(b'"timestamp_usec": ', len(data) // 2) + len(b'"timestamp_usec": ') + 2
    data[i] = ord("x")
    path.write_bytes(bytes(data))
    return path, f"line {data[:i].count(NL) + 1}:", "invalid JSON"


def _kinect_gzip_truncated(s: Path, base: Path):
    plain = s / "kinect.json"
    path = s / "kinect.json.gz"
    path.write_bytes(gzip.compress(plain.read_bytes(), mtime=0)[:100_000])
    plain.unlink()
    edit_json(s / "session.json", files={"kinect": "kinect.json.gz", "insoles": "insoles.txt",
                                         "treadmill": "belt.csv"})  # fmt: skip
    return path, "", "gzip data ends early"


def _kinect_missing_joints(s: Path, base: Path):
    def change(frames):
        for frame in frames[100:110]:
            for body in frame["bodies"]:
                for key in ("joint_positions", "joint_orientations", "confidence_level"):
                    body[key].pop()

    return edit_kinect(s, change), "frame 100 (frame_id", "expected 32 joint positions"


def _kinect_in_metres(s: Path, base: Path):
    def change(frames):
        for frame in frames:
            for body in frame["bodies"]:
                body["joint_positions"] = [[c / 1000 for c in p] for p in body["joint_positions"]]

    return edit_kinect(s, change), "joint_positions", "look like metres"


def _kinect_in_centimetres(s: Path, base: Path):
    def change(frames):
        for frame in frames:
            for body in frame["bodies"]:
                body["joint_positions"] = [[c / 10 for c in p] for p in body["joint_positions"]]

    return edit_kinect(s, change), "joint_positions", "another unit (centimetres?)"


def _kinect_time_backwards(s: Path, base: Path):
    def change(frames):
        a, b = frames[300], frames[301]
        a["timestamp_usec"], b["timestamp_usec"] = b["timestamp_usec"], a["timestamp_usec"]

    return edit_kinect(s, change), "frame 301 (t = ", "timestamps must increase"


def _kinect_id_beyond_64_bits(s: Path, base: Path):
    def change(frames):
        frames[50]["frame_id"] = 2**63 + 5  # orjson reads it (uint64), int64 arrays cannot

    return edit_kinect(s, change), "frame 50 (frame_id", "does not fit in 64 bits"


def _moticon_absurd_number(s: Path, base: Path):
    def change(lines):
        i = moticon_header_index(lines) + 30
        cells = lines[i].split("\t")
        cells[5] = "1e308"
        lines[i] = "\t".join(cells)
        return lines

    path = edit_lines(s / "insoles.txt", change)
    line = moticon_header_index(path.read_text(encoding="utf-8").split("\n")) + 31
    return path, f"line {line}:", "holds 1e+308, expected a finite number of plausible size"


def _moticon_missing_column(s: Path, base: Path):
    path = edit_moticon_columns(s / "insoles.txt", lambda name: name != "left total force[N]")
    line = moticon_header_index(path.read_text(encoding="utf-8").split("\n")) + 1
    return path, f"line {line}:", "missing column 'left total force[N]'"


def _moticon_decimal_comma(s: Path, base: Path):
    path = edit_lines(
        s / "insoles.txt",
        lambda lines: [ln if ln[:1] == "#" else ln.replace(".", ",") for ln in lines],
    )
    line = moticon_header_index(path.read_text(encoding="utf-8").split("\n")) + 2
    return path, f"line {line}:", "holds '0,00', expected a number with a decimal point"


def _moticon_time_backwards(s: Path, base: Path):
    def change(lines):
        i = moticon_header_index(lines) + 400
        lines[i], lines[i + 1] = lines[i + 1], lines[i]
        return lines

    path = edit_lines(s / "insoles.txt", change)
    line = moticon_header_index(path.read_text(encoding="utf-8").split("\n")) + 402
    return path, f"line {line}:", "time goes back"


def _moticon_truncated(s: Path, base: Path):
    path = s / "insoles.txt"
    data = path.read_bytes()
    cut = data.rfind(b"\t", 0, len(data) * 2 // 3)  # mid-row, as a killed exporter leaves it
    path.write_bytes(data[:cut])
    return path, f"line {data[:cut].count(NL) + 1}:", "tab-separated fields"


def _belt_time_backwards(s: Path, base: Path):
    def change(lines):
        lines[100], lines[101] = lines[101], lines[100]
        return lines

    return edit_lines(s / "belt.csv", change), "line 102:", "time goes back"


def _belt_truncated(s: Path, base: Path):
    path = s / "belt.csv"
    data = path.read_bytes()
    cut = data.find(b",", len(data) // 2)
    path.write_bytes(data[:cut])
    return path, f"line {data[:cut].count(NL) + 1}:", "comma-separated fields"


def _belt_not_csv(s: Path, base: Path):
    def change(lines):
        lines[40] = "12.5\r0,1"  # a bare carriage return inside a row
        return lines

    return edit_lines(s / "belt.csv", change), "line 41:", "not CSV text"


def _belt_speed_empty(s: Path, base: Path):
    path = edit_lines(
        s / "belt.csv",
        lambda lines: lines[:1] + [f"{ln.split(',')[0]},," if ln else ln for ln in lines[1:]],
    )
    return path, "line 2:", "'belt_speed_mps' is empty on every row"


def _mcap_damaged(s: Path, base: Path):
    mcap = s.parent / f"{s.name}_mcap"
    shutil.copytree(base / "S1" / mcap.name, mcap)
    path = mcap / "session.mcap"
    data = bytearray(path.read_bytes())
    for k in range(5):
        data[len(data) // 3 + 1013 * k] ^= 0xFF
    path.write_bytes(bytes(data))
    return path, "message ", "damaged file"


def _mcap_header_only(s: Path, base: Path):
    mcap = s.parent / f"{s.name}_mcap"
    shutil.copytree(base / "S1" / mcap.name, mcap)
    path = mcap / "session.mcap"
    path.write_bytes(path.read_bytes()[:100])
    return path, "", "no jumplab messages found"


FILE_FAULTS = {
    "kinect-truncated": _kinect_truncated,
    "kinect-bytes-flipped": _kinect_bytes_flipped,
    "kinect-character-flipped": _kinect_character_flipped,
    "kinect-gzip-truncated": _kinect_gzip_truncated,
    "kinect-missing-joints": _kinect_missing_joints,
    "kinect-in-metres": _kinect_in_metres,
    "kinect-in-centimetres": _kinect_in_centimetres,
    "kinect-time-backwards": _kinect_time_backwards,
    "kinect-id-beyond-64-bits": _kinect_id_beyond_64_bits,
    "moticon-absurd-number": _moticon_absurd_number,
    "belt-not-csv": _belt_not_csv,
    "moticon-missing-column": _moticon_missing_column,
    "moticon-decimal-comma": _moticon_decimal_comma,
    "moticon-time-backwards": _moticon_time_backwards,
    "moticon-truncated": _moticon_truncated,
    "belt-time-backwards": _belt_time_backwards,
    "belt-truncated": _belt_truncated,
    "belt-speed-empty": _belt_speed_empty,
    "mcap-bytes-flipped": _mcap_damaged,
    "mcap-header-only": _mcap_header_only,
}


@pytest.mark.parametrize("fault", sorted(FILE_FAULTS))
def test_bad_file_is_named_with_its_place(fault, base, tmp_path):
    session = session_copy(base, tmp_path)
    path, place, problem = FILE_FAULTS[fault](session, base)
    session = path.parent  # the MCAP faults live in their own session folder
    head = f"{path}, {place}" if place else f"{path}: "

    line = error_line(invoke("inspect", path))
    assert line.startswith(f"jumplab: error: {head}") and problem in line, line

    res = invoke("validate", session)
    clean(res)
    assert res.exit_code == 2
    assert any(ln.startswith(head) and problem in ln for ln in res.stdout.splitlines()), res.output

    line = error_line(invoke("run", session, "--out", tmp_path / "out", "--until", "ingest"))
    assert line.startswith(f"jumplab: error: stage ingest: {head}") and problem in line, line


# -- faults in the manifests -----------------------------------------------------------------
def _missing_file(s: Path):
    (s / "belt.csv").unlink()
    return s / "session.json", "field files.treadmill", "belt.csv does not exist"


def _height_in_cm(s: Path):
    return edit_json(s.parent / "subject.json", height_m=178), "field height_m", "expected metres"


def _mass_in_grams(s: Path):
    path = edit_json(s.parent / "subject.json", mass_kg=74000)
    return path, "field mass_kg", "expected kilograms"


def _manifest_truncated(s: Path):
    path = s / "session.json"
    text = path.read_text(encoding="utf-8")
    path.write_text(text[: len(text) // 2], encoding="utf-8")
    return path, "line ", "invalid JSON"


def _subject_id_mismatch(s: Path):
    return edit_json(s / "session.json", subject="S9"), "field subject", "has id 'S1'"


MANIFEST_FAULTS = {
    "missing-file": _missing_file,
    "height-in-cm": _height_in_cm,
    "mass-in-grams": _mass_in_grams,
    "session-json-truncated": _manifest_truncated,
    "subject-id-mismatch": _subject_id_mismatch,
}


@pytest.mark.parametrize("fault", sorted(MANIFEST_FAULTS))
def test_bad_manifest_is_named_with_its_field(fault, base, tmp_path):
    session = session_copy(base, tmp_path)
    path, place, problem = MANIFEST_FAULTS[fault](session)
    head = f"{path}, {place}"
    res = invoke("validate", session)
    clean(res)
    assert res.exit_code == 2
    assert any(ln.startswith(head) and problem in ln for ln in res.stdout.splitlines()), res.output
    line = error_line(invoke("run", session, "--out", tmp_path / "out"))
    assert line.startswith(f"jumplab: error: {head}") and problem in line, line
    assert not (tmp_path / "out" / "S1").exists()  # nothing computed from a bad manifest


def test_bad_study_toml(base, tmp_path):
    study = tmp_path / "in" / "study.toml"
    study.parent.mkdir()
    for target, found in ((study, "nothing"), (study.parent, "a folder")):
        line = error_line(invoke("study", target, "--out", tmp_path / "in" / "out"))
        assert line == f"jumplab: error: {target}: expected a study.toml file, found {found}."
    study.write_text('[study]\nname = "x"\n[[subjects]]\nid = "S1"\nsubject = ', encoding="utf-8")
    line = error_line(invoke("study", study, "--out", tmp_path / "out"))
    assert line.startswith(f"jumplab: error: {study}: invalid TOML"), line
    session_copy(base, study.parent)
    study.write_text(
        '[study]\nname = "x"\n[[subjects]]\nid = "S1"\nsubject = "S1/subject.json"\n'
        'sessions = ["S1/vertical", "S1/nowhere"]\n',
        encoding="utf-8",
    )
    res = invoke("validate", study)
    clean(res)
    assert res.exit_code == 2 and "S1/nowhere" in res.stdout, res.output
    line = error_line(invoke("study", study, "--out", tmp_path / "out"))
    assert "S1/nowhere" in line, line
    shutil.copytree(study.parent / "S1" / "vertical", study.parent / "S1" / "day2" / "vertical")
    study.write_text(
        '[study]\nname = "x"\n[[subjects]]\nid = "S1"\nsubject = "S1/subject.json"\n'
        'sessions = ["S1/vertical", "S1/day2/vertical"]\n',
        encoding="utf-8",
    )
    line = error_line(invoke("study", study, "--out", tmp_path / "out"))
    assert line.startswith(f"jumplab: error: {study}, field subjects.0.sessions.1: "), line
    assert "share the folder name 'vertical'" in line
    assert not (tmp_path / "out" / "S1").exists()


# -- faults that stop a stage: the stage fails with a located sentence ----------------------
def _no_body_tracked(s: Path):
    def change(frames):
        for frame in frames:
            frame["bodies"], frame["num_bodies"] = [], 0

    return edit_kinect(s, change), "align", "no 2 s window with a tracked body"


def _force_stuck_at_zero(s: Path):
    path = edit_moticon_values(
        s / "insoles.txt", lambda n: "total force" in n or "pressure" in n, "0.00"
    )
    return path, "sync", "no variation in the insole force over the "


def _left_insole_only(s: Path):
    path = edit_moticon_columns(s / "insoles.txt", lambda name: not name.startswith("right"))
    return path, "sync", "both sides are needed"


def _belt_log_elsewhere(s: Path):
    return shift_belt(s, 5000.0), "ingest", "overlap by 0 %"


def _insole_offset_elsewhere(s: Path):
    path = edit_json(s / "session.json", clock_offset_s=5000.0)
    return path, "sync", "overlap by 0 %"


def _frozen_skeleton(s: Path):
    def change(frames):
        first = next(b["joint_positions"] for f in frames for b in f["bodies"])
        for frame in frames:
            for body in frame["bodies"]:
                body["joint_positions"] = first

    return edit_kinect(s, change), "sync", "no variation in the CoM acceleration"


def _labels_without_label_column(s: Path):
    labels = s / "labels.csv"
    labels.write_text("jump,stable\n1,yes\n", encoding="utf-8")
    edit_json(s / "session.json", labels="labels.csv")
    return labels, "landings", "line 1: missing column(s) observed_stable"


def _single_frame(s: Path):
    return edit_kinect(s, lambda frames: frames[:1]), "align", "lasts 0.00 s (1 frames): too short"


def _cutoff_above_nyquist(s: Path):
    study = s.parent.parent / "study.toml"
    study.write_text(
        '[study]\nname = "x"\n[[subjects]]\nid = "S1"\nsubject = "S1/subject.json"\n'
        'sessions = ["S1/vertical"]\n[parameters.com]\ncutoff_hz = 20.0\n',
        encoding="utf-8",
    )
    return study, "com", "[parameters.com]: cutoff_hz = 20 Hz must be below the Kinect"


STAGE_FAULTS = {
    "single-kinect-frame": _single_frame,
    "frozen-skeleton": _frozen_skeleton,
    "labels-without-label-column": _labels_without_label_column,
    "cutoff-above-nyquist": _cutoff_above_nyquist,
    "no-body-tracked": _no_body_tracked,
    "force-stuck-at-zero": _force_stuck_at_zero,
    "left-insole-only": _left_insole_only,
    "belt-log-does-not-overlap": _belt_log_elsewhere,
    "insole-offset-does-not-overlap": _insole_offset_elsewhere,
}


def test_validate_finds_streams_that_do_not_overlap(base, tmp_path):
    session = session_copy(base, tmp_path)
    path = shift_belt(session, 5000.0)
    res = invoke("validate", session)
    clean(res)
    assert res.exit_code == 2
    assert res.stdout.startswith(f"{path}: the belt log spans t = 50"), res.output
    assert "overlap by 0 %" in res.stdout


@pytest.mark.parametrize("fault", sorted(STAGE_FAULTS))
def test_fault_stops_its_stage_with_a_reason(fault, base, tmp_path):
    session = session_copy(base, tmp_path)
    path, stage, problem = STAGE_FAULTS[fault](session)
    if path.suffix == ".toml":  # a study parameter: the session fails in the study run
        out = tmp_path.with_name(f"{tmp_path.name}-out")
        res = invoke("study", path, "--out", out, "--until", "events")
        line = error_line(res)
        assert line.startswith("jumplab: error: 1 of 1 sessions failed; first, S1/")
        assert f": stage {stage}: " in line, line
        assert problem in line, line
        return
    res = invoke("run", session, "--out", tmp_path / "out", "--until", "torque")
    line = error_line(res)
    assert line.startswith(f"jumplab: error: stage {stage}: {path}") and problem in line, line
    assert f"{stage:<10} failed: {path}" in res.stderr  # the progress line names it too
    assert "torque     skipped: needs" in res.stderr  # downstream skipped, not run on garbage


@pytest.mark.parametrize(
    ("parameters", "problem"),
    [
        ('[parameters.com]\ncutoff_hz = "six"', "cutoff_hz = 'six' must be a number like its"),
        ("[parameters.events]\nmin_flight_s = [1]", "min_flight_s = [1] must be a number"),
        ("[parameters.report_session]\nqc_sheets = 1", "qc_sheets = 1 must be true or false"),
        ("[parameters.com]\ncutof_hz = 5.0", "stage 'com' has no parameter 'cutof_hz'"),
        ("[parameters.comm]\ncutoff_hz = 5.0", "unknown stage 'comm' in [parameters]"),
    ],
)
def test_bad_study_parameter_names_the_file_before_any_work(parameters, problem, base, tmp_path):
    study = tmp_path / "in" / "study.toml"
    session_copy(base, study.parent)
    study.write_text(
        '[study]\nname = "x"\n[[subjects]]\nid = "S1"\nsubject = "S1/subject.json"\n'
        f'sessions = ["S1/vertical"]\n{parameters}\n',
        encoding="utf-8",
    )
    line = error_line(invoke("study", study, "--out", tmp_path / "out"))
    assert line.startswith(f"jumplab: error: {study}") and problem in line, line
    assert not (tmp_path / "out" / "S1").exists()


@pytest.mark.parametrize("streams", [("kinect",), ("insoles",), ("kinect", "insoles")])
def test_session_with_missing_streams_skips_what_needs_them(streams, base, tmp_path):
    session = session_copy(base, tmp_path, "forward_none")
    names = {"kinect": "kinect.json", "insoles": "insoles.txt", "treadmill": "belt.csv"}
    edit_json(session / "session.json", files={k: names[k] for k in streams})
    res = invoke("run", session, "--out", tmp_path / "out")
    clean(res)
    assert res.exit_code == 0, res.output
    if "insoles" not in streams:
        assert "sync       skipped: the session has no insole stream" in res.stderr
    if "kinect" not in streams:
        assert "align      skipped: the session has no Kinect body-tracking stream" in res.stderr
    unit = tmp_path / "out/S1/forward_none"
    if streams == ("kinect", "insoles"):  # no belt log on a forward session: said so
        warnings = json.loads((stage_dir(unit, "ingest") / "ingest.json").read_text())["streams"][
            "kinect"
        ]
        assert any("without a belt log" in w for w in warnings["warnings"])
        assert (
            len(stage_result(tmp_path / "out" / "S1" / session.name, "landings").landings.table)
            == 2
        )
    assert (stage_dir(unit, "report_session") / "report.pdf").is_file()


# -- faults that are processed and reported ---------------------------------------------------
def test_body_swap_mid_session_is_followed_and_reported(base, tmp_path):
    session = session_copy(base, tmp_path)

    def change(frames):
        for frame in frames[300:]:
            for body in frame["bodies"]:
                if body["body_id"] == 1:
                    body["body_id"] = 7

    path = edit_kinect(session, change)
    res = invoke("inspect", path, "--json")
    clean(res)
    summary = json.loads(res.stdout)
    assert res.exit_code == 0 and summary["body_ids"][:1] == [1] and 7 in summary["body_ids"]
    assert any("followed ids [1, 7]" in w for w in summary["warnings"])
    out = tmp_path / "out"
    res = invoke("run", session, "--out", out, "--until", "landings")
    clean(res)
    assert res.exit_code == 0, res.output
    ingest = json.loads((stage_dir(out / "S1/vertical", "ingest") / "ingest.json").read_text())
    assert any("followed ids [1, 7]" in w for w in ingest["streams"]["kinect"]["warnings"])
    landings = stage_result(out / "S1" / session.name, "landings").landings.table
    assert len(landings) == 2  # both jumps kept: the second one is after the swap


def test_kinect_without_imu_takes_up_from_the_skeleton(base, tmp_path):
    session = session_copy(base, tmp_path)

    def change(frames):
        for frame in frames:
            frame.pop("imu", None)

    edit_kinect(session, change)
    out = tmp_path / "out"
    res = invoke("run", session, "--out", out, "--until", "align")
    clean(res)
    assert res.exit_code == 0, res.output
    frame = json.loads((stage_dir(out / "S1/vertical", "align") / "lab_frame.json").read_text())
    assert frame["method"] == "feet"


def test_insole_size_disagreeing_with_the_subject_is_reported(base, tmp_path):
    session = session_copy(base, tmp_path)
    subject = json.loads((session.parent / "subject.json").read_text())
    edit_json(session.parent / "subject.json", insole_size=subject["insole_size"] + 2)
    out = tmp_path / "out"
    res = invoke("run", session, "--out", out, "--until", "ingest")
    clean(res)
    assert res.exit_code == 0, res.output
    ingest = json.loads((stage_dir(out / "S1/vertical", "ingest") / "ingest.json").read_text())
    expected = (
        f"the export says insole size {subject['insole_size']}, subject.json says "
        f"{subject['insole_size'] + 2}"
    )
    assert any(w.startswith(expected) for w in ingest["streams"]["insoles"]["warnings"])


def test_missing_joint_values_are_gaps_not_numbers(base, tmp_path):
    """``null`` joint coordinates (what the SDK's writer makes of NaN) are missing samples."""
    session = session_copy(base, tmp_path)

    def change(frames):
        for frame in frames[200:215]:
            for body in frame["bodies"]:
                body["joint_positions"][0] = [None, None, None]

    edit_kinect(session, change)
    out = tmp_path / "out"
    res = invoke("run", session, "--out", out, "--until", "com")
    clean(res)
    assert res.exit_code == 0, res.output
    quality = json.loads((stage_dir(out / "S1/vertical", "com") / "body.json").read_text())[
        "quality"
    ]
    assert quality["missing_share"] > 0


def test_dead_right_insole_and_mass_in_pounds_are_reported(base, tmp_path):
    session = session_copy(base, tmp_path)
    path = edit_moticon_values(
        session / "insoles.txt",
        lambda n: n.startswith("right") and ("total force" in n or "pressure" in n),
        "0.00",
    )
    res = invoke("inspect", path, "--json")
    clean(res)
    assert any(
        "right total force is 0 N on every row" in w for w in json.loads(res.stdout)["warnings"]
    )
    out = tmp_path / "out"
    res = invoke("run", session, "--out", out, "--until", "sync")
    clean(res)
    assert res.exit_code == 0, res.output
    warnings = stage_result(out / "S1" / session.name, "sync").insoles.info["warnings"]
    assert any("standing insole force" in w and "0.5" in w for w in warnings), warnings

    pounds = session_copy(base, tmp_path / "lb")
    edit_json(pounds.parent / "subject.json", mass_kg=round(74.0 / 0.45359237, 1))
    res = invoke("run", pounds, "--out", out / "lb", "--until", "sync")
    clean(res)
    assert res.exit_code == 0, res.output
    warnings = stage_result(out / "lb" / "S1" / pounds.name, "sync").insoles.info["warnings"]
    assert any("check mass_kg in subject.json (pounds?)" in w for w in warnings), warnings


def test_recording_warnings_reach_the_data_quality_page(base, tmp_path):
    pypdf = pytest.importorskip("pypdf")
    session = session_copy(base, tmp_path)
    edit_json(session.parent / "subject.json", mass_kg=163.1)
    out = tmp_path / "out"
    res = invoke("run", session, "--out", out)
    clean(res)
    assert res.exit_code == 0, res.output
    pdf = stage_dir(out / "S1/vertical", "report_session") / "report.pdf"
    text = " ".join(page.extract_text() for page in pypdf.PdfReader(pdf).pages)
    text = " ".join(text.split())
    assert "Recording warnings" in text and "pounds?" in text


def test_session_without_jumps(base, tmp_path):
    session = session_copy(base, tmp_path)
    first = truth_jumps(base)[0]
    cut_session(
        session, float(first["takeoff_kinect_s"]) - 1.5, float(first["takeoff_insole_s"]) - 1.5
    )
    out = tmp_path / "out"
    res = invoke("run", session, "--out", out, "--until", "torque")
    clean(res)
    assert res.exit_code == 0, res.output
    assert "torque     skipped: no landings in this session" in res.stderr
    events = (stage_dir(out / "S1/vertical", "events") / "events.csv").read_text().splitlines()
    assert events[0].startswith("jump,takeoff_s,touchdown_s") and len(events) == 1
    assert (
        len((stage_dir(out / "S1/vertical", "landings") / "landings.csv").read_text().splitlines())
        == 1
    )


def test_jump_cut_in_flight_is_not_counted_and_not_measured(base, tmp_path):
    session = session_copy(base, tmp_path)
    last = truth_jumps(base)[-1]
    cut_session(
        session, float(last["takeoff_kinect_s"]) + 0.15, float(last["takeoff_insole_s"]) + 0.15
    )
    out = tmp_path / "out"
    res = invoke("run", session, "--out", out, "--until", "landings")
    clean(res)
    assert res.exit_code == 0, res.output
    folder = stage_dir(out / "S1/vertical", "events")
    with open(folder / "events.csv", newline="") as fh:
        events = list(csv.DictReader(fh))
    assert [e["flags"] for e in events] == [""]  # only whole jumps are jumps
    with open(folder / "rejected_flights.csv", newline="") as fh:
        reasons = [r["reason"] for r in csv.DictReader(fh)]
    assert reasons[-1] == "no touchdown before the end of the recording"
    assert len(stage_result(out / "S1" / session.name, "landings").landings.table) == 1


def test_landing_cut_by_the_end_of_the_recording_is_not_labelled(base, tmp_path):
    session = session_copy(base, tmp_path)
    last = truth_jumps(base)[-1]
    cut_session(
        session, float(last["touchdown_kinect_s"]) + 0.3, float(last["touchdown_insole_s"]) + 0.3
    )
    out = tmp_path / "out"
    res = invoke("run", session, "--out", out, "--until", "landings")
    clean(res)
    assert res.exit_code == 0, res.output
    table = stage_result(out / "S1" / session.name, "landings").landings.table
    assert len(table) == 2
    assert pd.isna(table["observed_stable"].iloc[1])
    assert "not labelled" in table["evidence"].iloc[1]


def test_tracking_lost_around_one_jump_loses_only_that_jump(base, tmp_path):
    session = session_copy(base, tmp_path)
    takeoff = float(truth_jumps(base)[-1]["takeoff_kinect_s"])

    edit_kinect(  # the recorder dropped 2.4 s of frames up to the second take-off
        session,
        lambda frames: [
            f for f in frames if not takeoff - 2.2 <= f["timestamp_usec"] * 1e-6 < takeoff + 0.2
        ],
    )
    out = tmp_path / "out"
    res = invoke("run", session, "--out", out, "--until", "landings")
    clean(res)
    assert res.exit_code == 0, res.output
    table = stage_result(out / "S1" / session.name, "landings").landings.table
    assert table["x0_m"].notna().iloc[0]  # the first jump, well tracked, is measured


def test_unfinished_mcap_is_read_up_to_its_last_record(base, tmp_path):
    mcap = tmp_path / "S1" / "vertical_mcap"
    shutil.copytree(base / "S1" / "vertical_mcap", mcap)
    shutil.copy(base / "S1" / "subject.json", tmp_path / "S1" / "subject.json")
    path = mcap / "session.mcap"
    data = path.read_bytes()
    path.write_bytes(data[: len(data) * 2 // 3])  # the writer was killed: no summary, no footer
    res = invoke("inspect", path, "--json")
    clean(res)
    summary = json.loads(res.stdout)
    assert res.exit_code == 0
    assert {"kinect", "insoles", "treadmill"} == {
        w.split(":")[0] for w in summary["warnings"] if "never finished" in w
    }
    kinect = next(s for s in summary["streams"] if s["name"] == "kinect")
    full = json.loads(invoke("inspect", base / "S1/vertical_mcap/session.mcap", "--json").stdout)
    assert (
        0 < kinect["samples"] < next(s for s in full["streams"] if s["name"] == "kinect")["samples"]
    )
    out = tmp_path / "out"
    res = invoke("run", mcap, "--out", out, "--until", "ingest")
    clean(res)
    assert res.exit_code == 0, res.output
    ingest = json.loads((stage_dir(out / "S1/vertical_mcap", "ingest") / "ingest.json").read_text())
    assert any("never finished" in w for w in ingest["streams"]["kinect"]["warnings"])


def test_one_bad_session_fails_the_study_but_not_the_others(base, tmp_path):
    study_dir = tmp_path / "study"
    shutil.copytree(base, study_dir, ignore=shutil.ignore_patterns("*_mcap", "truth"))
    _kinect_time_backwards(study_dir / "S1" / "forward_none", base)
    out = tmp_path / "out"
    res = invoke("study", study_dir / "study.toml", "--out", out, "--until", "events")
    line = error_line(res)
    assert line.startswith("jumplab: error: 1 of 2 sessions failed; first, S1/forward_none: ")
    assert ": stage ingest: " in line, line
    assert str(study_dir / "S1" / "forward_none" / "kinect.json") in line
    assert (stage_dir(out / "S1/vertical", "events") / "events.csv").is_file()
