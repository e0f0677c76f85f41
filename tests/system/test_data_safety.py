"""Data safety and reproducibility: inputs are never written, a run killed mid-stage
leaves the previous complete outputs readable and the next run recovers, concurrent runs on one
output folder are refused, outputs never go into an input folder, and the same inputs give
byte-identical CSVs, figures and reports across runs and across ``--jobs`` (with ``--jobs 2``
the study stages that do not need each other run at the same time).

One tiny study (1 subject, 2 vertical + 2 forward jumps) is generated and run once per module.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from pipeline.synth.study import write_study
from tests.common import ROOT, invoke, stage_dir, tree_hashes

LOCKED = "another jumplab run is writing to this output folder; wait for it to finish"


def csv_bytes(folder: Path, suffixes: tuple[str, ...] = (".csv",)) -> dict[str, bytes]:
    return {
        str(p.relative_to(folder)): p.read_bytes()
        for p in sorted(folder.rglob("*"))
        if p.suffix in suffixes
    }


MEET_S = 300.0
"""How long the first two study stages wait for each other (only when they do not run at once)."""


def _meet(me: str, other: str) -> None:
    """Mark stage ``me`` as started in ``$JUMPLAB_TEST_MEET``, then wait for ``other``."""
    import os
    import time

    folder = Path(os.environ["JUMPLAB_TEST_MEET"])
    (folder / me).touch()
    deadline = time.monotonic() + MEET_S
    while not (folder / other).exists():
        assert time.monotonic() < deadline, f"{other} never started while {me} ran"
        time.sleep(0.01)


def _stiffness_meeting_torques(inputs, params, out):
    from pipeline.stages import s10_stiffness

    _meet("stiffness", "torques")
    return s10_stiffness.run(inputs, params, out)


def _torques_meeting_stiffness(inputs, params, out):
    from pipeline.stages import s15_torques

    _meet("torques", "stiffness")
    return s15_torques.run(inputs, params, out)


def _meeting_stages():
    """The study stages, with stiffness and torques (which need no other study stage) each
    waiting at its start until the other has started: they finish only when run at once."""
    from dataclasses import replace

    from pipeline.stages import STUDY_STAGES

    runs = {"stiffness": _stiffness_meeting_torques, "torques": _torques_meeting_stiffness}
    return tuple(replace(s, run=runs[s.name]) if s.name in runs else s for s in STUDY_STAGES)


@pytest.fixture(scope="module")
def study(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("safety") / "study"
    return write_study(root, subjects=[1], vertical=2, forward=2, conditions=["none"], mcap=False)


def test_inputs_unchanged_and_csv_outputs_byte_identical(study, tmp_path, monkeypatch):
    """One test (not three on a shared fixture): xdist would run the study on every worker."""
    import pipeline.stages

    before = tree_hashes(study.parent)
    outs, lines = {}, {}
    for jobs in (1, 2):
        outs[jobs] = tmp_path / f"jobs{jobs}"
        if jobs == 2:  # the workers are forked from this process: they run the patched stages
            monkeypatch.setenv("JUMPLAB_TEST_MEET", str(tmp_path))
            monkeypatch.setattr(pipeline.stages, "STUDY_STAGES", _meeting_stages())
        res = invoke("study", study, "--out", outs[jobs], "--jobs", jobs)
        assert res.exit_code == 0, res.output
        lines[jobs] = [ln for ln in res.stderr.splitlines() if ln.startswith("study: ")]
    monkeypatch.undo()
    assert tree_hashes(study.parent) == before  # same files, same bytes: nothing added or changed
    assert (tmp_path / "stiffness").exists() and (tmp_path / "torques").exists()  # they met
    assert len(lines[2]) == 8 and lines[2][-1] == lines[1][-1]  # 7 stages, the same outcomes
    assert lines[2][-1].startswith("study: stiffness ran, ") and "torques ran" in lines[2][-1]

    one, two = (csv_bytes(outs[j]) for j in (1, 2))
    assert len(one) >= 8 and f"study/{stage_dir('', 'stiffness').name}/stiffness.csv" in one
    assert one.keys() == two.keys()
    assert [k for k in one if one[k] != two[k]] == []  # --jobs 1 and --jobs 2 agree
    figures = [csv_bytes(outs[j], (".png", ".pdf")) for j in (1, 2)]
    assert len(figures[0]) >= 10 and figures[0] == figures[1]

    res = invoke("study", study, "--out", outs[1], "--force")  # everything recomputed
    assert res.exit_code == 0, res.output
    assert csv_bytes(outs[1]) == one
    res = invoke("study", study, "--out", outs[1])  # nothing changed: nothing recomputed
    assert res.exit_code == 0 and " ran" not in res.stderr, res.stderr
    assert csv_bytes(outs[1]) == one
    assert tree_hashes(study.parent) == before


# -- interrupted runs ------------------------------------------------------------------------
@pytest.fixture
def session_run(study, tmp_path):
    """A complete ``run --until events`` of the vertical session in a fresh output folder."""
    session = study.parent / "S1" / "vertical"
    out = tmp_path / "out"
    res = invoke("run", session, "--out", out, "--until", "events")
    assert res.exit_code == 0, res.output
    unit = out / "S1" / "vertical"
    return session, out, unit, tree_hashes(stage_dir(unit, "events"))


def _leftovers(unit: Path) -> list[str]:
    return sorted(p.name for p in unit.iterdir() if p.name.startswith(".") or ".old" in p.name)


@pytest.mark.parametrize("stop", [KeyboardInterrupt(), SystemExit(1)], ids=["ctrl-c", "exit"])
def test_interrupted_stage_keeps_the_previous_outputs(stop, session_run, monkeypatch):
    import pipeline.io.atomic as atomic

    session, out, unit, events_before = session_run
    real = atomic.write_csv

    def write_half_then_stop(path, frame):
        if Path(path).name == "events.csv":
            Path(path).write_text("jump,takeoff_s,touch")  # half a file, written directly
            raise stop
        return real(path, frame)

    monkeypatch.setattr(atomic, "write_csv", write_half_then_stop)
    res = invoke("run", session, "--out", out, "--until", "events", "--force")
    assert res.exit_code != 0
    assert tree_hashes(stage_dir(unit, "events")) == events_before  # the complete previous outputs
    assert _leftovers(unit) == []  # the half-built folder was removed
    monkeypatch.setattr(atomic, "write_csv", real)
    res = invoke("run", session, "--out", out, "--until", "events", "--force")
    assert res.exit_code == 0, res.output
    assert tree_hashes(stage_dir(unit, "events"))["events.csv"] == events_before["events.csv"]


KILLER = textwrap.dedent(
    """
    import os, signal, sys
    from pathlib import Path

    mode, args = sys.argv[1], sys.argv[2:]
    if mode == "mid-stage":  # SIGKILL after writing half of events.csv
        import pipeline.io.atomic as atomic

        real = atomic.write_csv

        def write_csv(path, frame):
            if Path(path).name == "events.csv":
                Path(path).write_text("jump,takeoff_s,touch")
                os.kill(os.getpid(), signal.SIGKILL)
            return real(path, frame)

        atomic.write_csv = write_csv
    else:  # SIGKILL inside the swap: the old folder moved aside, the new one not yet in place
        from pipeline.stages import BY_NAME

        real_rename = Path.rename

        def rename(self, target):
            done = real_rename(self, target)
            if str(target).endswith(f"{BY_NAME['events'].folder}.old"):
                os.kill(os.getpid(), signal.SIGKILL)
            return done

        Path.rename = rename
    from cli.main import cli

    cli(args, prog_name="jumplab")
    """
)


@pytest.mark.parametrize("moment", ["mid-stage", "mid-swap"])
def test_killed_run_leaves_readable_outputs_and_the_next_run_recovers(moment, session_run):
    session, out, unit, events_before = session_run
    args = ["run", str(session), "--out", str(out), "--until", "events", "--force"]
    proc = subprocess.run(
        [sys.executable, "-c", KILLER, moment, *args], cwd=ROOT, capture_output=True, timeout=120
    )
    assert proc.returncode == -9, proc.stderr.decode()
    if moment == "mid-stage":
        assert tree_hashes(stage_dir(unit, "events")) == events_before  # untouched, still complete
        events = stage_dir(unit, "events")
        assert any(name.startswith(f".{events.name}.tmp-") for name in _leftovers(unit))
    else:
        assert not stage_dir(unit, "events").exists()  # the previous outputs are set aside whole
        assert tree_hashes(unit / f"{stage_dir(unit, 'events').name}.old") == events_before
    res = invoke("run", session, "--out", out, "--until", "events")
    assert res.exit_code == 0, res.output
    assert "events     cached" in res.stderr  # recovered: the previous complete result is reused
    assert _leftovers(unit) == []
    assert tree_hashes(stage_dir(unit, "events")) == events_before


# -- concurrent runs and output folders --------------------------------------------------------
def test_second_run_on_the_same_output_folder_is_refused(study, tmp_path):
    out = tmp_path / "out"
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time\nfrom pathlib import Path\n"
         "from pipeline.engine.lock import output_lock\n"
         "with output_lock(Path(sys.argv[1])):\n"
         "    print('locked', flush=True)\n    time.sleep(120)\n", str(out)],
        cwd=ROOT, stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert holder.stdout.readline().strip() == "locked"
        session = study.parent / "S1" / "vertical"
        for args in (("run", session), ("study", study)):
            res = invoke(*args, "--out", out, "--until", "ingest")
            assert res.exit_code == 2, res.output
            assert res.stderr.strip().splitlines()[-1] == f"jumplab: error: {out}: {LOCKED}."
        assert not (out / "S1").exists()
    finally:
        holder.kill()
        holder.wait(timeout=30)
    res = invoke("run", study.parent / "S1" / "vertical", "--out", out, "--until", "ingest")
    assert res.exit_code == 0, res.output  # the lock dies with its holder


def test_output_folder_inside_or_around_an_input_folder_is_refused(study, tmp_path):
    folder = tmp_path / "copy"
    shutil.copytree(study.parent, folder)
    session = folder / "S1" / "vertical"
    before = tree_hashes(folder)
    cases = [
        (("run", session), session / "out", "must not be inside an input folder"),
        (("run", session), session, "must not be inside an input folder"),
        (("run", session), folder, "must not contain an input folder"),  # OUT/S1/vertical
        (("study", folder / "study.toml"), folder / "out", "must not be inside an input folder"),
        (("study", folder / "study.toml"), folder / "S1", "must not be inside an input folder"),
        (("study", folder / "study.toml"), tmp_path, "must not contain an input folder"),
    ]
    for args, out, problem in cases:
        res = invoke(*args, "--out", out)
        assert res.exit_code == 2, res.output
        line = res.stderr.strip().splitlines()[-1]
        assert line.startswith(f"jumplab: error: {out}: the output folder {problem}"), line
    assert tree_hashes(folder) == before and not (tmp_path / ".jumplab.lock").exists()


def test_output_folder_that_cannot_be_written_is_a_sentence(study, tmp_path):
    taken = tmp_path / "taken"
    taken.write_text("not a folder\n")
    cases = [
        (taken, "is a file, expected an output folder"),
        (taken / "sub", "cannot write to the output folder (Not a directory)"),
    ]
    for out, problem in cases:
        for args in (("run", study.parent / "S1" / "vertical"), ("study", study)):
            res = invoke(*args, "--out", out, "--until", "ingest")
            assert res.exit_code == 2 and "Traceback" not in res.output, res.output
            line = res.stderr.strip().splitlines()[-1]
            assert line == f"jumplab: error: {out}: {problem}.", line
    assert taken.read_text() == "not a folder\n"
