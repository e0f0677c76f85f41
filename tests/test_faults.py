"""Robustness, second round (docs/faults.md "Robustness"): hostile cases through the real CLI.

One small generated study (1 subject, 2 vertical + 2 forward jumps) is written once for the
module; each case mutates a copy and runs ``validate`` / ``run`` / ``study`` through click's
CliRunner, or the ``jumplab`` process itself where signals are involved.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pipeline.synth.study import write_study
from tests.common import ROOT, invoke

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
        ("[parameters.com]\ncutoff_hz = -6", "key cutoff_hz: cutoff_hz = -6: expected >= 0"),
        ("[parameters.com]\nmax_gap_s = nan", "max_gap_s = nan: a finite number is expected"),
        ("[parameters.sync]\nmax_offset_s = inf", "max_offset_s = inf: a finite number is"),
        ("[parameters.domain]\ngrid_n = 1", "key grid_n: grid_n = 1: expected >= 2 and <= 2001"),
        ("[parameters.torque]\nwindow_s = -1", "window_s = -1: expected > 0 and <= 10"),
        ("[parameters.torque]\nphase = 'peak'", "phase = 'peak': expected one of 'absorption',"),
        ("[parameters.domain]\ncontrollers = ['none', 'pid']", "expected one of 'none', "),
        ('[parameters.com]\ncutoff_hz = "six"', "cutoff_hz = 'six': must be a number like its"),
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
    res = invoke("run", study.parent / "S1" / "vertical", "--out", out, "--until", "bogus")
    assert res.exit_code == 2 and not (out / ".jumplab.lock").exists()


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
