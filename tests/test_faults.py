"""Robustness, second round (docs/faults.md "Robustness"): hostile cases through the real CLI.

One small generated study (1 subject, 2 vertical + 2 forward jumps) is written once for the
module; each case mutates a copy and runs ``validate`` / ``run`` / ``study`` through click's
CliRunner, or the ``jumplab`` process itself where signals or its peak memory are involved.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pipeline.synth.study import write_study
from tests.common import ROOT, invoke, stage_result, tree_hashes

LOCKED = "another jumplab run is writing to this output folder"


@pytest.fixture(scope="module")
def base(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("robust_study")
    write_study(root, subjects=[1], vertical=2, forward=2, conditions=["none"], kinect_gzip=False)
    return root


@pytest.fixture
def study(base, tmp_path) -> Path:
    """A private copy of the generated study (without truth); its study.toml."""
    shutil.copytree(base, tmp_path / "study", ignore=shutil.ignore_patterns("truth", "*_mcap"))
    return tmp_path / "study" / "study.toml"


def last_line(res) -> str:
    return res.stderr.strip().splitlines()[-1]


# -- stage parameters: ranges declared with the defaults (issue 20 item 7, issue 17 item 2) ----
@pytest.mark.parametrize(
    ("table", "problem"),
    [
        ("[parameters.com]\ncutoff_hz = -6", "key cutoff_hz: cutoff_hz = -6 must be >= 0"),
        ("[parameters.com]\nmax_gap_s = nan", "max_gap_s = nan must be a finite number"),
        ("[parameters.sync]\nmax_offset_s = inf", "max_offset_s = inf must be a finite number"),
        ("[parameters.domain]\ngrid_n = 1", "key grid_n: grid_n = 1 must be >= 2 and <= 2001"),
        ("[parameters.torque]\nwindow_s = -1", "window_s = -1 must be > 0 and <= 10"),
        ("[parameters.torque]\nphase = 'peak'", "phase = 'peak' must be one of 'absorption',"),
        ("[parameters.domain]\ncontrollers = ['none', 'pid']", "must be one of 'none', "),
        ('[parameters.com]\ncutoff_hz = "six"', "cutoff_hz = 'six' must be a number like its"),
        ("[parameters.com]\ncutof_hz = 5.0", "stage 'com' has no parameter 'cutof_hz'"),
    ],
)
def test_stage_parameter_outside_its_range_is_refused_by_validate_and_study(
    study, tmp_path, table, problem
):
    study.write_text(study.read_text() + "\n" + table + "\n")
    stage = table.split("]")[0].split(".")[1]
    head = f"{study}, [parameters.{stage}], key "
    res = invoke("validate", study)
    assert res.exit_code == 2, res.output
    lines = [line for line in res.stdout.splitlines() if not line.startswith("warning:")]
    assert len(lines) == 1 and lines[0].startswith(head) and problem in lines[0], lines
    out = tmp_path / "out"
    res = invoke("study", study, "--out", out)
    assert res.exit_code == 2, res.output
    assert last_line(res).startswith(f"jumplab: error: {head}") and problem in last_line(res)
    assert not (out / "S1").exists()  # refused before anything ran


def test_every_declared_default_lies_in_its_range():
    from pipeline.stages import STAGES

    for stage in STAGES:
        for name, param in stage.params.items():
            assert param.problem(param.default) is None, (stage.name, name)
            if isinstance(param.default, float) and param.ge is not None:
                assert param.problem(param.ge - 1e-9 * max(1.0, abs(param.ge))), (stage.name, name)


# -- the lock: dies with its run, removed by a finished run (issue 20 item 1, 17 item 10) ------
def _csvs(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*.csv"))}


def _children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")


def _jumplab(*args) -> list[str]:
    return [sys.executable, "-m", "cli", *map(str, args)]


def test_finished_run_leaves_no_lock_file(study, tmp_path):
    out = tmp_path / "out"
    res = invoke("study", study, "--out", out, "--until", "ingest")
    assert res.exit_code == 0, res.output
    assert (out / "S1" / "vertical" / "01_ingest").is_dir()
    assert not (out / ".jumplab.lock").exists()
    # a run that fails while holding the lock (--only com: com never ran) releases it too
    res = invoke("run", study.parent / "S1" / "vertical", "--out", out, "--only", "com")
    assert res.exit_code == 2 and "no up-to-date output" in res.output, res.output
    assert not (out / ".jumplab.lock").exists()


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM], ids=["SIGKILL", "SIGTERM"])
def test_killing_the_main_process_of_a_parallel_study_frees_the_folder(study, tmp_path, sig):
    args = ("study", study, "--until", "torque", "--jobs", "2")
    clean = tmp_path / "clean"
    done = subprocess.run(_jumplab(*args, "--out", clean), cwd=ROOT, capture_output=True)
    assert done.returncode == 0, done.stderr
    out = tmp_path / "killed"
    main = subprocess.Popen(_jumplab(*args, "--out", out), cwd=ROOT, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    while not list(out.glob("S1/*/03_com")):  # both workers are mid-session
        assert main.poll() is None and time.monotonic() < deadline, "the run ended early"
        time.sleep(0.1)
    workers = _children(main.pid)
    assert len(workers) >= 2, workers
    os.kill(main.pid, sig)
    main.wait(timeout=30)
    killed_at = time.monotonic()
    while True:  # a new run on the same folder must get the lock within 5 s
        again = subprocess.run(_jumplab(*args, "--out", out), cwd=ROOT, capture_output=True)
        if LOCKED.encode() not in again.stderr or time.monotonic() - killed_at > 5:
            break
        time.sleep(0.2)
    assert LOCKED.encode() not in again.stderr, again.stderr
    assert again.returncode == 0, again.stderr
    assert not any(_alive(w) for w in workers), "workers outlived the main process"
    assert _csvs(out) == _csvs(clean) and _csvs(clean)
    assert not (out / ".jumplab.lock").exists()
    assert not list(out.rglob(".*.tmp-*"))
    if sig == signal.SIGTERM:  # unwound like Ctrl-C, the lock file removed at once
        assert main.returncode == 143 and b"terminated (SIGTERM)" in main.stderr.read()
    else:
        assert b"taking over the lock of an earlier run" in again.stderr


# -- paths: ids are names, --out never meets an input folder (item 2) --------------------------
def _edit_json(path: Path, **fields) -> None:
    data = json.loads(path.read_text(encoding="utf-8"))
    data.update(fields)
    path.write_text(json.dumps(data, indent=2), encoding="utf-8")


@pytest.mark.parametrize("bad", ["..", "."])
def test_subject_or_session_id_dot_dot_is_refused(study, tmp_path, bad):
    folder = study.parent
    _edit_json(folder / "S1" / "subject.json", id=bad)
    study.write_text(study.read_text().replace('id = "S1"', f'id = "{bad}"'))
    for session in ("vertical", "forward_none"):
        _edit_json(folder / "S1" / session / "session.json", subject=bad)
    before = tree_hashes(folder)
    res = invoke("study", study, "--out", tmp_path / "o" / "inner")
    assert res.exit_code == 2, res.output
    assert f"id {bad!r} is not a name" in last_line(res), last_line(res)
    assert not (tmp_path / "o").exists() and tree_hashes(folder) == before
    _edit_json(folder / "S1" / "vertical" / "session.json", subject="S1", id=bad)
    res = invoke("validate", folder / "S1" / "vertical")
    assert res.exit_code == 2 and f"field id: id {bad!r} is not a name" in res.stdout


def test_out_inside_a_session_folder_outside_the_study_is_refused(study, tmp_path):
    """A session reached through ``..`` (raw data kept beside the study folder)."""
    raw = tmp_path / "raw"
    shutil.move(study.parent / "S1" / "forward_none", raw / "forward_none")
    study.write_text(study.read_text().replace('"S1/forward_none"', '"../raw/forward_none"'))
    (raw / "forward_none" / "subject.json").symlink_to(study.parent / "S1" / "subject.json")
    before = tree_hashes(raw)
    for out, problem in [
        (raw / "forward_none", "must not be inside an input folder"),
        (raw / "forward_none" / "out", "must not be inside an input folder"),
        (raw, "must not contain an input folder"),
    ]:
        res = invoke("study", study, "--out", out, "--until", "ingest")
        assert res.exit_code == 2, res.output
        assert last_line(res).startswith(f"jumplab: error: {out}: the output folder {problem}")
    assert tree_hashes(raw) == before and not list(raw.rglob(".jumplab.lock"))
    res = invoke("study", study, "--out", tmp_path / "out", "--until", "ingest")
    assert res.exit_code == 0, res.output
    assert (tmp_path / "out" / "S1" / "forward_none" / "01_ingest").is_dir()
    assert tree_hashes(raw) == before


# -- the cache key hashes every file a unit reads (item 3) -------------------------------------
def test_subject_file_named_by_the_study_is_in_the_cache_key(study, tmp_path):
    folder = study.parent
    (folder / "subjects").mkdir()
    shutil.move(folder / "S1" / "subject.json", folder / "subjects" / "S1.json")
    study.write_text(study.read_text().replace('"S1/subject.json"', '"subjects/S1.json"'))
    out = tmp_path / "out"
    res = invoke("study", study, "--out", out, "--until", "com")
    assert res.exit_code == 0, res.output
    _edit_json(folder / "subjects" / "S1.json", mass_kg=95.0)
    res = invoke("study", study, "--out", out, "--until", "com")
    assert res.exit_code == 0, res.output
    assert "S1/vertical: ingest ran, align ran, com ran" in res.stderr, res.stderr
    assert stage_result(out / "S1" / "vertical", "ingest").session.subject.mass_kg == 95.0
    res = invoke("study", study, "--out", out, "--until", "com")
    assert "S1/vertical: ingest cached, align cached, com cached" in res.stderr, res.stderr


# -- readers: tracebacks, wrong parses, impossible spans and coordinates (items 4-6) -----------
def _kinect(session: Path) -> Path:
    return session / json.loads((session / "session.json").read_text())["files"]["kinect"]


def _insole_lines(session: Path) -> tuple[Path, list[str]]:
    path = session / "insoles.txt"
    return path, path.read_text(encoding="utf-8").split("\n")


def _first_data_line(lines: list[str]) -> int:
    return next(k for k, line in enumerate(lines) if not line.startswith("#"))


def _validate_problem(path: Path) -> str:
    res = invoke("validate", path)
    assert res.exit_code == 2 and "Traceback" not in res.output, res.output
    problems = [line for line in res.stdout.splitlines() if not line.startswith("warning:")]
    return problems[0]


@pytest.mark.parametrize("key", ["point", "normal"])
def test_kinect_floor_of_strings_is_a_located_error(study, key):
    path = _kinect(study.parent / "S1" / "vertical")
    doc = json.loads(path.read_text())
    doc["floor"] = {"point": [0, 1, 2], "normal": [0, 1, 0], key: ["a", "b", "c"]}
    path.write_text(json.dumps(doc))
    problem = _validate_problem(path)
    assert problem == f"{path}, field floor: floor.point and floor.normal must be lists of numbers."


def _inspect(path: Path) -> dict:
    res = invoke("inspect", path, "--json")
    assert res.exit_code == 0 and "Traceback" not in res.output, res.output
    return json.loads(res.stdout)


@pytest.mark.parametrize(
    ("header", "value"),
    [("Size", "³"), ("Start timestamp", "²"), ("Start timestamp", "9" * 5000)],
)
def test_moticon_header_numbers_that_are_not_ascii_digits_are_ignored(study, header, value):
    path, lines = _insole_lines(study.parent / "S1" / "vertical")
    before = _inspect(path)
    lines = [f"# {header}: {value}" if line.startswith(f"# {header}:") else line for line in lines]
    path.write_text("\n".join(lines), encoding="utf-8")
    after = _inspect(path)
    assert after["streams"] == before["streams"]
    assert before["insole_size"] == 6
    assert after["insole_size"] == (None if header == "Size" else 6)


def test_moticon_line_separator_in_notes_keeps_the_header(study):
    path, lines = _insole_lines(study.parent / "S1" / "vertical")
    before = _inspect(path)
    lines = ["# Notes: before\u2028after" if x.startswith("# Notes:") else x for x in lines]
    path.write_text("\n".join(lines), encoding="utf-8")
    assert _inspect(path)["streams"] == before["streams"]


def test_moticon_number_with_underscores_is_refused(study):
    path, lines = _insole_lines(study.parent / "S1" / "vertical")
    k = _first_data_line(lines)
    fields = lines[k].split("\t")
    fields[1] = "3_7_5"
    lines[k] = "\t".join(fields)
    path.write_text("\n".join(lines), encoding="utf-8")
    problem = _validate_problem(path)
    assert problem == (
        f"{path}, line {k + 1}: column 'left pressure 1[N/cm²]' holds '3_7_5', expected a number."
    )


def test_belt_number_with_underscores_is_refused(study):
    path = study.parent / "S1" / "vertical" / "belt.csv"
    lines = path.read_text().split("\n")
    lines[1] = "2_9," + lines[1].split(",", 1)[1]
    path.write_text("\n".join(lines))
    assert _validate_problem(path) == (
        f"{path}, line 2: column 'time_s' holds '2_9', expected a number."
    )


def test_insole_row_a_day_later_is_refused_by_the_reader(study, tmp_path):
    session = study.parent / "S1" / "vertical"
    path, lines = _insole_lines(session)
    last = max(k for k, line in enumerate(lines) if line.strip())
    fields = lines[last].split("\t")
    fields[0] = "100000000.00"
    lines[last] = "\t".join(fields)
    path.write_text("\n".join(lines), encoding="utf-8")
    expected = f"{path}, line {last + 1}: time 1e+08 s is 1e+08 s after the first row: expected"
    assert _validate_problem(session).startswith(expected)
    res = invoke("run", session, "--out", tmp_path / "out")
    assert res.exit_code == 2 and "internal error" not in res.output, res.output
    assert f"stage ingest: {expected}" in last_line(res)


def _edit_frames(path: Path, change) -> None:
    doc = json.loads(path.read_text())
    change(doc["frames"])
    path.write_text(json.dumps(doc))


def test_kinect_frame_years_later_is_refused_by_the_reader(study):
    session = study.parent / "S1" / "forward_none"  # with a belt log: blame the Kinect file
    path = _kinect(session)

    def later(frames):
        frames[-1]["timestamp_usec"] = frames[-2]["timestamp_usec"] + 10**15

    _edit_frames(path, later)
    problem = _validate_problem(session)
    assert problem.startswith(f"{path}, frame ") and "s after the first frame: expected" in problem


def test_kinect_joint_far_away_is_refused_by_the_reader(study):
    session = study.parent / "S1" / "vertical"
    path = _kinect(session)
    hit = {}

    def far(frames):
        for i, frame in enumerate(frames):
            if frame["bodies"]:
                frame["bodies"][0]["joint_positions"][7][0] = 1e300  # WRIST_LEFT
                hit["frame"] = i
                return

    _edit_frames(path, far)
    problem = _validate_problem(session)
    assert problem.startswith(f"{path}, frame {hit['frame']}"), problem
    assert "WRIST_LEFT is at [1e+300" in problem and "within 100 m of the camera" in problem


EMPTY_FRAMES = 1_000_000
EMPTY_FRAMES_MAX_RSS_MIB = 256
"""Peak memory of ``validate`` on a session whose Kinect file (45 MB) holds ``EMPTY_FRAMES``
frames without a body: the interpreter and libraries (about 56 MiB), the file's text (mapped,
and decoded for the scan: 90 MiB) and 32 bytes a frame (timestamps, frame ids, where each frame
lies in the text) fit, measured 163 MiB; one full-length row a frame (1.8 kB, as the reader
kept until then) took 1.8 GiB."""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="ru_maxrss in KiB")
def test_many_kinect_frames_without_a_body_cost_only_what_they_hold(study):
    session = study.parent / "S1" / "vertical"
    manifest = json.loads((session / "session.json").read_text())
    (session / manifest["files"].pop("treadmill")).unlink()  # its log would not overlap
    (session / "session.json").write_text(json.dumps(manifest))
    path = _kinect(session)
    doc = json.loads(path.read_text())
    t0 = doc.pop("frames")[0]["timestamp_usec"]
    with path.open("w") as fh:  # one line, no frame separators: the scan cuts the frames
        fh.write(json.dumps(doc)[:-1] + ', "frames": [')
        for i in range(EMPTY_FRAMES):
            sep = ", " if i else ""
            fh.write(f'{sep}{{"bodies": [], "timestamp_usec": {t0 + i * 1_000_000 // 30}}}')
        fh.write("]}")
    peak = (  # the CLI in a child of a child, so that only its own peak is read
        "import resource, subprocess, sys; subprocess.run(sys.argv[1:], check=True); "
        "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)"
    )
    res = subprocess.run(
        [sys.executable, "-c", peak, *_jumplab("validate", session)],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stderr
    *output, kib = res.stdout.splitlines()
    assert not [line for line in output if f"{path}" in line], output  # no problem, no warning
    assert int(kib) / 1024 < EMPTY_FRAMES_MAX_RSS_MIB, output


@pytest.mark.parametrize("value", ["NaN", "Infinity", "-Infinity", "1e6"])
def test_clock_offset_not_finite_or_absurd_is_a_manifest_error(study, tmp_path, value):
    session = study.parent / "S1" / "vertical"
    manifest = session / "session.json"
    text = manifest.read_text().replace('"clock_offset_s": null', f'"clock_offset_s": {value}')
    manifest.write_text(text)
    problem = _validate_problem(session)
    assert problem.startswith(f"{manifest}, "), problem
    assert "clock_offset_s" in problem or "not a JSON number" in problem, problem
    res = invoke("run", session, "--out", tmp_path / "out")
    assert res.exit_code == 2 and last_line(res) == f"jumplab: error: {problem}"


# -- write failures under --out (item 8), the run's log (item 9) ------------------------------
def _limit_file_size(limit_bytes: int):
    def apply():
        import resource

        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails (EFBIG)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))

    return apply


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="RLIMIT_FSIZE semantics")
def test_a_write_that_fails_is_one_sentence_and_leaves_no_debris(study, tmp_path):
    """A full disk, as the file-size limit makes it: the com stage's table cannot be written."""
    out = tmp_path / "out"
    session = study.parent / "S1" / "vertical"
    done = subprocess.run(
        _jumplab("run", session, "--out", out, "--until", "com"),
        cwd=ROOT,
        capture_output=True,
        text=True,
        preexec_fn=_limit_file_size(256 * 1024),
    )
    assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr
    folder = out / "S1" / "vertical" / "03_com"
    assert done.stderr.strip().splitlines()[-1] == (
        f"jumplab: error: stage com: {folder}: cannot write (File too large)."
    ), done.stderr
    assert "internal error" not in done.stderr
    assert not list(out.rglob(".*.tmp-*")) and not folder.exists()
    assert not (out / ".jumplab.lock").exists()


def test_a_unit_folder_in_the_way_is_one_sentence(study, tmp_path):
    out = tmp_path / "out"
    (out / "S1").mkdir(parents=True)
    (out / "S1" / "vertical").write_text("in the way\n")
    res = invoke("run", study.parent / "S1" / "vertical", "--out", out, "--until", "ingest")
    assert res.exit_code == 2 and "internal error" not in res.output, res.output
    assert last_line(res).startswith(f"jumplab: error: stage ingest: {out / 'S1' / 'vertical'}")
    assert "cannot write (" in last_line(res)


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_a_read_only_unit_folder_is_one_sentence(study, tmp_path):
    out = tmp_path / "out"
    unit = out / "S1" / "vertical"
    unit.mkdir(parents=True)
    unit.chmod(0o555)
    try:
        res = invoke("run", study.parent / "S1" / "vertical", "--out", out, "--until", "ingest")
    finally:
        unit.chmod(0o755)
    assert res.exit_code == 2 and "internal error" not in res.output, res.output
    assert "cannot write (Permission denied)" in last_line(res)


def test_jumplab_run_logs_what_it_did(study, tmp_path):
    out = tmp_path / "out"
    res = invoke("run", study.parent / "S1" / "vertical", "--out", out, "--until", "sync")
    assert res.exit_code == 0, res.output
    (log_file,) = (out / "logs").glob("run-*.log")
    text = log_file.read_text(encoding="utf-8")
    assert "S1/vertical: ingest ran, align ran, com ran, sync ran" in text, text


# -- error sentences quote at most ~80 characters of a bad value (item 10) ---------------------
def test_a_huge_bad_cell_is_quoted_short(study):
    path, lines = _insole_lines(study.parent / "S1" / "vertical")
    k = _first_data_line(lines)
    fields = lines[k].split("\t")
    fields[3] = "x" * 5_000_000
    lines[k] = "\t".join(fields)
    path.write_text("\n".join(lines), encoding="utf-8")
    problem = _validate_problem(path)
    assert len(problem) - len(str(path)) < 160, problem
    assert problem.startswith(f"{path}, line {k + 1}: column 'left pressure 3[N/cm²]' holds 'xxx")
    assert "(5000002 characters), expected a number." in problem


# -- lesser: BOM, files that are not regular, another delimiter --------------------------------
def test_kinect_json_with_a_utf8_bom_is_read(study):
    path = _kinect(study.parent / "S1" / "vertical")
    before = _inspect(path)
    path.write_bytes(b"\xef\xbb\xbf" + path.read_bytes())
    assert _inspect(path)["streams"] == before["streams"]


@pytest.mark.parametrize("kind", ["fifo", "device"])
def test_a_named_file_that_is_not_regular_is_said_so(study, kind):
    session = study.parent / "S1" / "vertical"
    target = session / "insoles.txt"
    target.unlink()
    if kind == "fifo":
        os.mkfifo(target)
    else:
        target.symlink_to("/dev/zero")
    problem = _validate_problem(session)
    assert (
        problem == f"{session / 'session.json'}, field files.insoles: insoles.txt is not a "
        "regular file."
    )
    res = invoke("validate", target)
    assert res.exit_code == 2 and res.stdout.splitlines()[0] == f"{target}: not a regular file."


def test_moticon_export_with_semicolons_names_the_delimiter(study):
    path, lines = _insole_lines(study.parent / "S1" / "vertical")
    lines = [line.replace("\t", ";") for line in lines]
    path.write_text("\n".join(lines), encoding="utf-8")
    problem = _validate_problem(path)
    assert problem.endswith(
        "no 'time' column: the column line is separated by ';', expected tabs."
    ), problem


def test_mcap_channel_far_beyond_the_others_is_refused_by_the_reader(study, tmp_path):
    from dataclasses import replace

    from pipeline.io.mcap_io import write_mcap
    from pipeline.io.treadmill import read_treadmill_csv

    belt = read_treadmill_csv(study.parent / "S1" / "vertical" / "belt.csv")
    time = belt.time.copy()
    time[-1] = 1e8
    path = write_mcap(tmp_path / "session.mcap", treadmill=replace(belt, time=time))
    problem = _validate_problem(path)
    assert problem.startswith(f"{path}, /treadmill/belt message {len(time)}: time_s 1e+08 s is")
    assert "expected a recording shorter than 86400 s" in problem
