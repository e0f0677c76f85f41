"""``jumplab inspect`` and ``jumplab validate`` through click's CliRunner."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from click.testing import CliRunner

from cli.main import cli
from pipeline.io.kinect_write import write_kinect_json
from pipeline.io.mcap_io import write_mcap
from pipeline.io.moticon import read_moticon
from tests.common import DATA

WALK = DATA / "230927_102231.txt"


def data_rows(path: Path) -> int:
    return sum(1 for ln in path.read_text(encoding="utf-8").splitlines() if ln and ln[0] != "#")


def test_inspect_moticon_json():
    res = CliRunner().invoke(cli, ["inspect", str(WALK), "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    assert out["format"] == "moticon-txt"
    assert out["sides"] == ["left", "right"]
    (stream,) = out["streams"]
    assert stream["samples"] == data_rows(WALK)
    assert abs(stream["rate_hz"] - 100.0) < 1e-6
    assert out["insole_size"] == 7 and out["start_time"] == "2023-09-27T10:22:31.707"


def test_inspect_detects_by_content_not_extension(tmp_path):
    disguised = tmp_path / "recording.csv"
    shutil.copy(DATA / "kinect_variants.json", disguised)
    res = CliRunner().invoke(cli, ["inspect", str(disguised), "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    assert out["format"] == "azure-kinect-json"
    assert out["frames"] == 3 and out["frames_without_body"] == 1 and out["body_ids"] == [1]
    assert any("missing" in w for w in out["warnings"])
    gz = tmp_path / "k.dat"
    frames = [
        {"bodies": [], "frame_id": i, "num_bodies": 0, "timestamp_usec": 1000 + 33333 * i}
        for i in range(3)
    ]
    write_kinect_json(tmp_path / "k.json.gz", frames)
    gz.write_bytes((tmp_path / "k.json.gz").read_bytes())
    out = json.loads(CliRunner().invoke(cli, ["inspect", str(gz), "--json"]).output)
    assert out["format"] == "azure-kinect-json" and out["frames_without_body"] == 3


def test_inspect_mcap_and_text_output(tmp_path):
    path = write_mcap(tmp_path / "x.bin", insoles=read_moticon(WALK))
    res = CliRunner().invoke(cli, ["inspect", str(path)])
    assert res.exit_code == 0, res.output
    assert res.output.startswith(f"{path}: mcap")
    assert f"insoles: {data_rows(WALK)} samples at 100.00 Hz" in res.output


def test_inspect_bad_input_exits_2_with_one_sentence(tmp_path):
    unknown = tmp_path / "notes.txt"
    unknown.write_text("hello world\n")
    for target in (unknown, tmp_path / "missing.json", tmp_path):
        res = CliRunner().invoke(cli, ["inspect", str(target)])
        assert res.exit_code == 2
        assert res.output.startswith("jumplab: error: ") and "Traceback" not in res.output
        assert res.output.strip().count("\n") == 0


def test_validate_exit_codes(tmp_path):
    res = CliRunner().invoke(cli, ["validate", str(WALK)])
    assert res.exit_code == 0 and "no problems" in res.output
    bad = tmp_path / "subject.json"
    bad.write_text(json.dumps({"id": "S1", "height_m": 178, "mass_kg": 74000}))
    res = CliRunner().invoke(cli, ["validate", str(bad)])
    assert res.exit_code == 2
    assert "height_m is 178: expected metres (e.g. 1.78)" in res.output
    assert "mass_kg is 74000: expected kilograms" in res.output
    truncated = tmp_path / "k.json"
    truncated.write_text((DATA / "kinect_variants.json").read_text()[:5000])
    res = CliRunner().invoke(cli, ["validate", str(truncated)])
    assert res.exit_code == 2 and "invalid JSON" in res.output


def insole_session(folder: Path, insoles: Path) -> dict:
    """A session folder with a subject and one insole export (a copy of ``insoles``); returns
    the session.json written."""
    subject = {"id": "S1", "height_m": 1.78, "mass_kg": 74.0}
    (folder / "subject.json").write_text(json.dumps(subject))
    shutil.copy(insoles, folder / "insoles.txt")
    session = {"id": "vertical", "subject": "S1", "protocol": "vertical", "condition": "none",
               "files": {"insoles": "insoles.txt"}}  # fmt: skip
    (folder / "session.json").write_text(json.dumps(session))
    return session


def test_validate_session_folder(tmp_path):
    session = insole_session(tmp_path, WALK)
    res = CliRunner().invoke(cli, ["validate", str(tmp_path)])
    assert res.exit_code == 0, res.output
    session["files"]["kinect"] = "kinect.json"
    session["condition"] = "brake"
    (tmp_path / "session.json").write_text(json.dumps(session))
    res = CliRunner().invoke(cli, ["validate", str(tmp_path)])
    assert res.exit_code == 2
    lines = [ln for ln in res.output.splitlines() if "session.json" in ln]
    assert len(lines) == 2
    assert any("field condition: 'brake' is not one of" in ln for ln in lines)
    assert any("field files.kinect: kinect.json does not exist" in ln for ln in lines)


GAPPED = DATA / "230927_102114.txt"  # the export skips the row at 16.44 s


def test_inspect_reports_missing_samples_with_their_place():
    out = json.loads(CliRunner().invoke(cli, ["inspect", str(GAPPED), "--json"]).output)
    assert "insoles: 1 missing sample between 16.43 and 16.45 s" in out["warnings"]
    (stream,) = out["streams"]
    assert stream["samples"] == data_rows(GAPPED)  # rows as read, none filled in
    text = CliRunner().invoke(cli, ["inspect", str(GAPPED)]).output
    assert "  warning: insoles: 1 missing sample between 16.43 and 16.45 s" in text


def test_validate_prints_warnings_and_keeps_status_0(tmp_path):
    res = CliRunner().invoke(cli, ["validate", str(GAPPED)])
    assert res.exit_code == 0, res.output
    lines = res.output.splitlines()
    assert f"warning: {GAPPED}: insoles: 1 missing sample between 16.43 and 16.45 s" in lines
    assert lines[-1] == f"{GAPPED}: no problems found."
    # in a session folder too, naming the file
    insole_session(tmp_path, GAPPED)
    res = CliRunner().invoke(cli, ["validate", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert (
        f"warning: {tmp_path / 'insoles.txt'}: insoles: 1 missing sample between 16.43 and 16.45 s"
        in res.output
    )
