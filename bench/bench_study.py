"""Whole-pipeline wall time, per-stage time, output size and peak memory (issue 18).

On the committed sample study, each ``jumplab study`` in a fresh subprocess with 2 jobs:
the first run into an empty output folder (the kernel cache warmed by ``make install``), a
second run into another empty folder, and a cached run (nothing changed) in the first one;
then ``jumplab run`` on one cached session. The baseline, measured in the same run, is the
time to read and parse every input of the study once (:func:`pipeline.session.load_session`
on each session, best of 3, after the imports); every time is printed with its ratio to it.
Per-stage times are the ``seconds`` of every stage folder's ``provenance.json`` (first run),
summed over units. Peak memory is the largest resident set of any one process of a run
(``ru_maxrss`` of a wrapper's waited-for descendants). Then the same first/cached runs on one
default-protocol subject (Table-1 subject 1, 70 jumps, generated once into ``bench/_data/``).
Targets (issue 18, 2 cores): first run <= 45 s, second <= 25 s, cached <= 2 s, a cached
``jumplab run`` <= 1.5 s, output folder <= 2x the input; default-protocol subject < 60 s.
The machine may be shared: compare the ratios, not the seconds.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).parent / "_data"
SAMPLE = ROOT / "sample_data" / "study.toml"
SUBJECT_STUDY = DATA / "default_subject"
JOBS = 2

# runs a command and prints the largest ru_maxrss (KiB) of the processes it waited for
_WRAPPER = (
    "import resource, subprocess, sys\n"
    "rc = subprocess.run(sys.argv[1:], capture_output=True).returncode\n"
    "print(rc, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)\n"
)


def _jumplab(*args: str) -> tuple[float, float]:
    """Wall time (s) and peak resident set of any one process (MiB) of ``jumplab ARGS``."""
    t0 = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-c", _WRAPPER, sys.executable, "-m", "cli", *args],
        cwd=ROOT,
        check=True,
        capture_output=True,
        text=True,
    )
    seconds = time.perf_counter() - t0
    rc, peak_kib = (int(x) for x in done.stdout.split())
    if rc != 0:
        raise RuntimeError(f"jumplab {' '.join(args)} exited with status {rc}")
    return seconds, peak_kib / 1024


def _study(toml: Path, out: Path) -> tuple[float, float]:
    return _jumplab("-q", "study", str(toml), "--out", str(out), "--jobs", str(JOBS))


def _read_inputs_s(toml: Path) -> float:
    """Best of 3: read and parse every recording of the study once (after the imports)."""
    from pipeline.session import load_session, load_study

    study = load_study(toml)
    folders = [f for fs in study.session_dirs.values() for f in fs]
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        for subject_id, fs in study.session_dirs.items():
            for folder in fs:
                load_session(folder, subject=study.subjects[subject_id])
        best = min(best, time.perf_counter() - t0)
    assert folders
    return best


def _size(folder: Path, pattern: str = "*") -> int:
    return sum(p.stat().st_size for p in folder.rglob(pattern) if p.is_file())


def _input_size(toml: Path) -> int:
    from pipeline.session import load_study

    study = load_study(toml)
    subject_files = {s.source for s in study.subjects.values() if s.source is not None}
    total = toml.stat().st_size + sum(Path(p).stat().st_size for p in subject_files)
    for fs in study.session_dirs.values():
        for folder in fs:
            total += sum(p.stat().st_size for p in folder.iterdir() if p.is_file())  # not truth/
    return total


def _stage_seconds(out: Path) -> dict[str, list[float]]:
    by_stage: dict[str, list[float]] = defaultdict(list)
    for prov in sorted(out.rglob("provenance.json")):
        record = json.loads(prov.read_text())
        by_stage[prov.parent.name].append(record["seconds"])
    return by_stage


def _ratio(seconds: float, base: float) -> str:
    return f"{seconds:7.2f} s  ({seconds / base:6.1f} x reading the inputs)"


def sample_study() -> None:
    base = _read_inputs_s(SAMPLE)
    in_bytes = _input_size(SAMPLE)
    first_out, second_out = DATA / "out_first", DATA / "out_second"
    for folder in (first_out, second_out):
        shutil.rmtree(folder, ignore_errors=True)
    first, first_peak = _study(SAMPLE, first_out)
    second, second_peak = _study(SAMPLE, second_out)
    cached, cached_peak = _study(SAMPLE, first_out)
    session = ROOT / "sample_data" / "S1" / "vertical"
    run_cached, run_peak = _jumplab("-q", "run", str(session), "--out", str(first_out))
    out_bytes = _size(first_out)
    result_bytes = _size(first_out, "result.*")
    print("   sample study (2 subjects, 6 sessions, 48 jumps), --jobs 2")
    print(f"   read + parse all inputs once (baseline): {base:.2f} s")
    print(f"   first run (empty output folder):  {_ratio(first, base)}  target <= 45 s")
    print(f"   second run (another new folder):  {_ratio(second, base)}  target <= 25 s")
    print(f"   cached run (nothing changed):     {_ratio(cached, base)}  target <= 2 s")
    print(f"   jumplab run, one cached session:  {_ratio(run_cached, base)}  target <= 1.5 s")
    print(
        f"   peak memory of any one process: first {first_peak:.0f} MiB, second "
        f"{second_peak:.0f} MiB, cached {cached_peak:.0f} MiB, cached run {run_peak:.0f} MiB"
    )
    print(
        f"   output {out_bytes / 1e6:.1f} MB for {in_bytes / 1e6:.1f} MB of input = "
        f"{out_bytes / in_bytes:.2f} x (target <= 2); stored results {result_bytes / 1e6:.1f} MB"
    )
    print("   per stage, first run (sum over units; units; mean per unit):")
    for stage, secs in sorted(_stage_seconds(first_out).items()):
        total = sum(secs)
        print(f"     {stage:<20} {_ratio(total, base)}  {len(secs)} x {total / len(secs):.2f} s")


def default_subject() -> None:
    if not (SUBJECT_STUDY / "study.toml").is_file():
        shutil.rmtree(SUBJECT_STUDY, ignore_errors=True)
        t, _ = _jumplab("simulate", "--out", str(SUBJECT_STUDY), "--subjects", "1", "--no-mcap")
        print(f"   generated the default-protocol subject in {t:.1f} s")
    out = DATA / "out_subject"
    shutil.rmtree(out, ignore_errors=True)
    base = _read_inputs_s(SUBJECT_STUDY / "study.toml")
    cold, peak = _study(SUBJECT_STUDY / "study.toml", out)
    warm, _ = _study(SUBJECT_STUDY / "study.toml", out)
    print(f"   default-protocol subject (70 jumps), reading its inputs: {base:.2f} s")
    print(f"   first run {_ratio(cold, base)}; cold / 60 s target = {cold / 60:.2f}")
    print(f"   cached run {_ratio(warm, base)}; peak {peak:.0f} MiB/process, x{JOBS} / 2 GiB = "
          f"{JOBS * peak / 2048:.2f}")  # fmt: skip


def main() -> None:
    sample_study()
    default_subject()


if __name__ == "__main__":
    main()
