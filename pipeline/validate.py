"""Checking anything the lab hands in: ``jumplab validate`` (docs/interfaces.md "Manifests").

:func:`validate_path` lists every problem of a study, a session folder, a subject file or a
single data file, reading the data files a session names (each through the format table of
:mod:`pipeline.io.registry`) and checking that the belt log overlaps the Kinect record; it also
hands back the readers' warnings (missing samples with their place, empty fields).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pipeline.errors import JumplabError
from pipeline.io.registry import MANIFEST_FORMATS, read_any
from pipeline.manifests import (
    find_subject_file,
    read_json,
    read_toml,
    session_problems,
    study_problems,
    subject_problems,
)
from pipeline.session import coverage_warning
from pipeline.timeseries import TimeSeries


def validate_path(path: str | Path, *, warnings: list[str] | None = None) -> list[str]:
    """Every problem of a ``study.toml``, a session folder (or its ``session.json``), a
    ``subject.json`` or a single data file, one sentence each ("FILE, PLACE: problem.").
    Data files are read to check them. An empty list means no problem found.

    ``warnings``, when given, receives what the readers tolerated but reported (missing
    samples with their place, empty fields, ...), one ``"FILE: stream: warning"`` each: not
    problems, the data can be processed."""
    path = Path(path)
    problems: list[JumplabError] = []
    seen: list[tuple[str, TimeSeries]] = []
    try:
        if (
            path.is_dir()
            and not (path / "session.json").is_file()
            and (path / "study.toml").is_file()
        ):
            problems += _validate_study(path / "study.toml", seen)  # a study folder
        elif path.is_dir() or path.name == "session.json":
            problems += _validate_session(path if path.is_dir() else path.parent, None, seen)
        elif path.suffix == ".toml":
            problems += _validate_study(path, seen)
        elif path.name == "subject.json":
            problems += subject_problems(read_json(path), path)
        else:
            seen += read_any(path)[1].items()
    except JumplabError as err:
        problems.append(err)
    if warnings is not None:
        warnings += [
            f"{ts.info.get('source', path)}: {name}: {w}"
            for name, ts in seen
            for w in ts.info.get("warnings", [])
        ]
    return [str(p) for p in problems]


def _validate_session(
    root: Path, subject_id: str | None, seen: list[tuple[str, TimeSeries]]
) -> list[JumplabError]:
    manifest_path = root / "session.json"
    if not manifest_path.is_file():
        return [JumplabError("no session.json in the session folder", path=root)]
    try:
        data = read_json(manifest_path)
    except JumplabError as err:
        return [err]
    streams: dict[str, TimeSeries] = {}

    def read(key: str, file: Path) -> None:
        if key in MANIFEST_FORMATS:
            streams.update(MANIFEST_FORMATS[key].read(file))

    out = session_problems(data, manifest_path, subject_id=subject_id, read=read)
    seen += streams.items()
    if "kinect" in streams and "treadmill" in streams:  # same clock: they must overlap
        try:
            coverage_warning(
                streams["kinect"],
                streams["treadmill"],
                what="the belt log",
                path=streams["treadmill"].info.get("source"),
            )
        except JumplabError as err:
            out.append(err)
    if subject_id is None and isinstance(data, dict):
        subject_file = find_subject_file(root)
        if subject_file is None:
            out.append(
                JumplabError(
                    "no subject.json in the session folder or its parent",
                    path=manifest_path,
                    where="field subject",
                )
            )
        else:
            out += _subject_file_problems(
                subject_file,
                data.get("subject"),
                said=f"subject is {data.get('subject')!r} but {subject_file}",
                path=manifest_path,
                where="field subject",
            )
    return out


def _validate_study(path: Path, seen: list[tuple[str, TimeSeries]]) -> list[JumplabError]:
    from pipeline.engine.declare import parameter_problems
    from pipeline.stages import STAGES

    data = read_toml(path)
    out = study_problems(data, path)
    if not isinstance(data, dict):
        return out
    out += parameter_problems(STAGES, data.get("parameters") or {}, path)
    for entry in data.get("subjects") or []:
        if not isinstance(entry, dict):
            continue
        subject_file = path.parent / str(entry.get("subject", ""))
        if isinstance(entry.get("subject"), str) and subject_file.is_file():
            out += _subject_file_problems(
                subject_file,
                entry.get("id"),
                said=f"id {entry.get('id')!r} but {entry['subject']}",
                path=path,
                where="subjects",
            )
        for rel in entry.get("sessions") or []:
            folder = path.parent / str(rel)
            if (folder / "session.json").is_file():
                out += _validate_session(folder, str(entry.get("id")), seen)
    return out


def _subject_file_problems(
    subject_file: Path, expected_id: Any, *, said: str, path: Path, where: str
) -> list[JumplabError]:
    """The problems of a ``subject.json`` another manifest names, and an id differing from
    ``expected_id`` (reported at ``path``, ``where`` as "<said> has id <id>")."""
    try:
        subject = read_json(subject_file)
    except JumplabError as err:
        return [err]
    out = subject_problems(subject, subject_file)
    if isinstance(subject, dict) and subject.get("id") != expected_id:
        out.append(JumplabError(f"{said} has id {subject.get('id')!r}", path=path, where=where))
    return out
