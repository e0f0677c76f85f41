"""The commands as a new user meets them: global flags anywhere, and one clear sentence (exit 2)
naming what the path is and what to pass instead (issue 17 items 8 and 9)."""

from __future__ import annotations

import shutil

import pytest

from tests.common import SAMPLE, invoke


@pytest.mark.parametrize("flag", ["-q", "--quiet", "-v", "--verbose"])
def test_global_flags_work_after_the_subcommand(tmp_path, flag):
    bad = tmp_path / "study.toml"
    bad.write_text("not toml [", encoding="utf-8")
    before = invoke(flag, "validate", bad)
    after = invoke("validate", bad, flag)
    assert "No such option" not in after.output
    assert after.exit_code == before.exit_code == 2
    assert after.output == before.output


def test_top_level_help_gives_whole_summaries():
    res = invoke("--help")
    assert res.exit_code == 0
    commands = res.output.split("Commands:")[1]
    assert "..." not in commands
    entries: list[str] = []  # one per command: its line and the indented lines continuing it
    for line in commands.strip("\n").splitlines():
        if line.startswith("  ") and not line.startswith("   "):
            entries.append(line.strip())
        else:
            entries[-1] += " " + line.strip()
    assert len(entries) >= 9
    for entry in entries:  # every summary is a whole sentence
        assert entry.endswith("."), entry


def test_until_help_lists_the_stages():
    for command, last in (("run", "report_session"), ("study", "report")):
        text = " ".join(invoke(command, "--help").output.split())
        assert "ingest, align, com" in text and last in text, command


def test_run_on_a_file_says_it_is_a_file(tmp_path):
    res = invoke("run", SAMPLE / "S1" / "vertical" / "belt.csv", "--out", tmp_path / "o")
    assert res.exit_code == 2
    assert "expected a session folder (holding session.json), found a file" in res.output
    assert "no such session folder" not in res.output


def test_run_refuses_an_unknown_stage_before_anything_is_written(tmp_path):
    res = invoke(
        "run", SAMPLE / "S1" / "vertical" / "session.json", "--out", tmp_path / "o", "--until", "x"
    )
    assert res.exit_code == 2 and "--until 'x' is not a stage" in res.output
    assert "jumplab: session" not in res.output and not (tmp_path / "o").exists()


def test_run_out_file_prints_no_plan_line_before_its_error(tmp_path):
    target = tmp_path / "afile"
    target.write_text("x")
    res = invoke("run", SAMPLE / "S1" / "vertical", "--out", target)
    assert res.exit_code == 2
    assert res.output.splitlines() == [
        f"jumplab: error: {target}: is a file, expected an output folder."
    ]


def test_validate_a_study_folder_checks_its_study_toml(tmp_path):
    (tmp_path / "study.toml").write_text("not toml [", encoding="utf-8")
    res = invoke("validate", tmp_path)
    assert res.exit_code == 2
    assert "study.toml" in res.output and "no session.json" not in res.output


def test_study_on_a_folder_suggests_its_study_toml(tmp_path):
    res = invoke("study", SAMPLE, "--out", tmp_path / "o")
    assert res.exit_code == 2
    assert f"found a folder; pass {SAMPLE / 'study.toml'}." in res.output


@pytest.mark.parametrize(
    ("name", "words"),
    [
        ("S1/vertical/session.json", "is a session manifest (session.json), not a recording"),
        ("S1/subject.json", "is a subject manifest (subject.json), not a recording"),
        ("study.toml", "is a study manifest, not a recording"),
        ("S1/vertical", "is a folder; inspect reads one recording"),
    ],
)
def test_inspect_says_what_a_non_recording_is(name, words):
    res = invoke("inspect", SAMPLE / name)
    assert res.exit_code == 2
    assert words in res.output and "Azure Kinect" not in res.output


def test_events_on_a_folder_or_a_file_without_insoles(tmp_path):
    res = invoke("events", SAMPLE / "S1" / "vertical")
    assert res.exit_code == 2
    assert res.output.startswith("jumplab: error: ") and "Usage:" not in res.output
    assert "is a folder; expected one insole recording" in res.output
    res = invoke("events", SAMPLE / "S1" / "vertical" / "belt.csv")
    assert res.exit_code == 2
    assert "holds no insole data (treadmill-csv format: treadmill belt log)" in res.output
    assert " a treadmill-csv file" not in res.output


EXPORTERS = [("export-mcap", "x.mcap"), ("export-c3d", "x.c3d"), ("export-opensim", "o")]


@pytest.mark.parametrize(("command", "target"), EXPORTERS)
def test_an_export_of_a_study_output_names_a_session_folder(tmp_path, command, target):
    out = tmp_path / "out"
    (out / "S1" / "vertical" / "01_ingest").mkdir(parents=True)
    res = invoke(command, out, "--out", tmp_path / target)
    assert res.exit_code == 2
    assert f"pass OUT/<subject>/<session>, e.g. {out / 'S1' / 'vertical'}." in res.output
    assert not (tmp_path / target).exists()


@pytest.mark.parametrize(("command", "target"), EXPORTERS)
def test_an_export_without_stage_results_is_a_clear_error(tmp_path, command, target):
    empty = tmp_path / "S1" / "vertical"
    empty.mkdir(parents=True)
    res = invoke(command, empty, "--out", tmp_path / target)
    assert res.exit_code == 2
    assert "no result of the " in res.output and "Traceback" not in res.output
    assert not (tmp_path / target).exists()


def test_only_a_study_stage_without_sessions_says_why(tmp_path):
    shutil.copytree(SAMPLE, tmp_path / "data")
    res = invoke(
        "study", tmp_path / "data" / "study.toml", "--out", tmp_path / "o", "--only", "stiffness"
    )
    assert res.exit_code == 2
    assert "6 of 6 sessions failed; first, S1/vertical:" in res.output
    assert "has no up-to-date output" in res.output and "run without --only first" in res.output
    assert "study: stiffness" not in res.output  # the study stages were not attempted
