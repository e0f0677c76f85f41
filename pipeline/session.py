"""Subjects, sessions and studies: the manifests loaded (docs/interfaces.md "Manifests").

:func:`load_subject`, :func:`load_session` and :func:`load_study` read a manifest, check it
(:mod:`pipeline.manifests`; the first problem is raised as a
:class:`~pipeline.errors.JumplabError`) and return it as SI-unit types. A session's data files
are read through the format table of :mod:`pipeline.io.registry`, keyed by ``files.<key>``;
streams on the same clock are checked to overlap (:func:`coverage_warning`).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.errors import JumplabError
from pipeline.io.registry import FORMATS
from pipeline.manifests import (
    find_subject_file,
    raise_first,
    read_json,
    read_toml,
    session_problems,
    study_problems,
    subject_problems,
)
from pipeline.timeseries import TimeSeries

MIN_COVER_SHARE = 0.5
"""Least share of the Kinect record a stream on the Kinect clock must cover (else an error)."""
FULL_COVER_SHARE = 0.9
"""Below this share of the Kinect record covered, the stream gets a warning."""
NO_BELT_LOG_WARNING = (
    "a {protocol} session without a belt log (files.treadmill): the belt is taken as still "
    "(0 m/s) at every landing"
)
BMI_RANGE = (13.0, 45.0)
"""Plausible body-mass index (kg/m²): outside it :func:`mass_height_warning` warns (a mass in
pounds gives about 2.2 x the real index); each value alone passes
:data:`pipeline.manifests.PLAUSIBLE`."""


@dataclass(frozen=True)
class Subject:
    """A participant (``subject.json``); SI units (docs/interfaces.md "Manifests")."""

    id: str
    height_m: float
    mass_kg: float
    age_years: float | None = None
    sex: str | None = None
    foot_length_m: float | None = None
    insole_size: int | None = None
    segment_lengths_m: dict[str, float] = field(default_factory=dict)
    circumferences_m: dict[str, float] = field(default_factory=dict)
    source: Path | None = None


@dataclass(frozen=True)
class Session:
    """One session folder: its manifest, its subject and the streams read from its files."""

    root: Path
    manifest: dict[str, Any]
    subject: Subject
    kinect: TimeSeries | None = None
    insoles: TimeSeries | None = None
    treadmill: TimeSeries | None = None

    @property
    def id(self) -> str:
        return self.manifest["id"]

    @property
    def clock_offset_s(self) -> float | None:
        """Manual insole -> Kinect clock offset (s) that overrides sync, or None."""
        return self.manifest.get("clock_offset_s")

    @property
    def labels_path(self) -> Path | None:
        labels = self.manifest.get("labels")
        return None if not labels else self.root / labels


@dataclass(frozen=True)
class Study:
    """A study manifest: subjects, their session folders and parameter overrides."""

    path: Path
    name: str
    subjects: dict[str, Subject]
    session_dirs: dict[str, list[Path]]
    parameters: dict[str, dict[str, Any]]
    manifest: dict[str, Any]

    def sessions(self) -> Iterator[Session]:
        """Load every session (in manifest order), one at a time."""
        for subject_id, dirs in self.session_dirs.items():
            for folder in dirs:
                yield load_session(folder, subject=self.subjects[subject_id])


def load_subject(path: str | Path) -> Subject:
    """Read and check a ``subject.json``."""
    path = Path(path)
    data = read_json(path)
    raise_first(subject_problems(data, path))
    return Subject(
        id=data["id"],
        height_m=float(data["height_m"]),
        mass_kg=float(data["mass_kg"]),
        age_years=data.get("age_years"),
        sex=data.get("sex"),
        foot_length_m=data.get("foot_length_m"),
        insole_size=data.get("insole_size"),
        segment_lengths_m=dict(data.get("segment_lengths_m") or {}),
        circumferences_m=dict(data.get("circumferences_m") or {}),
        source=path,
    )


def load_session_manifest(folder: str | Path, *, subject: Subject | None = None) -> Session:
    """A session folder's checked ``session.json`` and subject, without reading its recordings.

    Without ``subject``, ``subject.json`` is looked for in the folder, then in its parent
    (the ``S1/subject.json`` + ``S1/<session>/`` layout).
    """
    root = Path(folder)
    if root.is_file() and root.name == "session.json":
        root = root.parent
    manifest_path = root / "session.json"
    if root.is_file():
        raise JumplabError(
            "expected a session folder (holding session.json), found a file", path=root
        )
    if not root.is_dir():
        raise JumplabError("no such session folder", path=root)
    if not manifest_path.is_file():
        hint = (
            f"; it holds a study: jumplab study {root / 'study.toml'}"
            if (root / "study.toml").is_file()
            else ""
        )
        raise JumplabError(f"no session.json in the session folder{hint}", path=root)
    manifest = read_json(manifest_path)
    raise_first(
        session_problems(manifest, manifest_path, subject_id=subject.id if subject else None)
    )
    if subject is None:
        subject_file = find_subject_file(root)
        if subject_file is None:
            raise JumplabError(
                "no subject.json in the session folder or its parent",
                path=manifest_path,
                where="field subject",
            )
        subject = load_subject(subject_file)
        if subject.id != manifest["subject"]:
            raise JumplabError(
                f"subject is {manifest['subject']!r} but {subject_file} has id {subject.id!r}",
                path=manifest_path,
                where="field subject",
            )
    return Session(root=root, manifest=manifest, subject=subject)


def load_session(folder: str | Path, *, subject: Subject | None = None) -> Session:
    """Read a session folder: ``session.json``, its subject and its data files.

    Streams named as separate files take precedence over the same streams in ``files.mcap``.
    """
    session = load_session_manifest(folder, subject=subject)
    streams: dict[str, TimeSeries] = {}
    files = session.manifest["files"]
    for fmt in sorted(FORMATS, key=lambda f: f.stream is not None):  # containers first
        if fmt.manifest_key in files:
            streams.update(fmt.read(session.root / files[fmt.manifest_key]))
    if "kinect" in streams and "treadmill" in streams:
        treadmill = streams["treadmill"]
        warning = coverage_warning(
            streams["kinect"], treadmill, what="the belt log", path=treadmill.info.get("source")
        )
        streams["treadmill"] = add_warnings(treadmill, [warning] if warning else [])
    elif "kinect" in streams and session.manifest.get("protocol") != "vertical":
        streams["kinect"] = add_warnings(
            streams["kinect"], [NO_BELT_LOG_WARNING.format(protocol=session.manifest["protocol"])]
        )
    warning = mass_height_warning(session.subject)
    if warning and "kinect" in streams:
        streams["kinect"] = add_warnings(streams["kinect"], [warning])
    insoles = streams.get("insoles")
    size = insoles.info.get("insole_size") if insoles is not None else None
    if size and session.subject.insole_size and size != session.subject.insole_size:
        streams["insoles"] = add_warnings(
            insoles,
            [
                f"the export says insole size {size}, subject.json says "
                f"{session.subject.insole_size}: subject.json's is used for the insole geometry"
            ],
        )
    return replace(session, **streams)


def coverage_warning(
    kinect: TimeSeries,
    other: TimeSeries,
    *,
    what: str,
    path: str | Path | None,
    where: str | None = None,
) -> str | None:
    """Check that ``other`` (already on the Kinect clock, s) covers the Kinect record.

    Raises :class:`JumplabError` when it covers less than ``MIN_COVER_SHARE`` of it (the
    streams do not belong together, or a clock offset is wrong); returns a warning when it
    covers less than ``FULL_COVER_SHARE``, else None.
    """
    if len(kinect) < 2 or len(other) < 1:
        return None
    k0, k1 = float(kinect.time[0]), float(kinect.time[-1])
    o0, o1 = float(np.nanmin(other.time)), float(np.nanmax(other.time))
    share = max(0.0, min(k1, o1) - max(k0, o0)) / (k1 - k0)
    span = f"{what} spans t = {o0:.2f} to {o1:.2f} s, the Kinect record {k0:.2f} to {k1:.2f} s"
    if share < MIN_COVER_SHARE:
        raise JumplabError(
            f"{span} on the Kinect clock: they overlap by {100 * share:.0f} %, expected at "
            f"least {100 * MIN_COVER_SHARE:.0f} % (different sessions, or a wrong clock?)",
            path=path,
            where=where,
        )
    if share < FULL_COVER_SHARE:
        return f"{span}: only {100 * share:.0f} % of the Kinect record is covered"
    return None


def mass_height_warning(subject: Subject) -> str | None:
    """A warning when mass_kg / height_m² lies outside ``BMI_RANGE`` (the Hanavan segment
    masses and every force scaled by the mass would be off), else None."""
    bmi = subject.mass_kg / subject.height_m**2
    low, high = BMI_RANGE
    if low <= bmi <= high:
        return None
    hint = "is mass_kg in pounds?" if bmi > high else "are mass_kg and height_m right?"
    return (
        f"{subject.source or 'subject.json'}: mass_kg {subject.mass_kg:g} and height_m {subject.height_m:g} give a "
        f"body-mass index of {bmi:.0f} kg/m², expected {low:g} to {high:g}: {hint}"
    )


def add_warnings(ts: TimeSeries, warnings: list[str]) -> TimeSeries:
    """A copy of ``ts`` with ``warnings`` appended to ``info["warnings"]`` (info not shared)."""
    if not warnings:
        return ts
    info = {**ts.info, "warnings": [*ts.info.get("warnings", []), *warnings]}
    return replace(ts, info=info)


def load_study(path: str | Path) -> Study:
    """Read and check a ``study.toml`` and its subjects (sessions load via
    :meth:`Study.sessions`)."""
    path = Path(path)
    data = read_toml(path)
    raise_first(study_problems(data, path))
    subjects: dict[str, Subject] = {}
    session_dirs: dict[str, list[Path]] = {}
    for k, entry in enumerate(data["subjects"]):
        subject = load_subject(path.parent / entry["subject"])
        if subject.id != entry["id"]:
            raise JumplabError(
                f"id {entry['id']!r} but {entry['subject']} has id {subject.id!r}",
                path=path,
                where=f"field subjects.{k}.id",
            )
        subjects[subject.id] = subject
        session_dirs[subject.id] = [path.parent / s for s in entry["sessions"]]
    return Study(
        path=path,
        name=data["study"]["name"],
        subjects=subjects,
        session_dirs=session_dirs,
        parameters=dict(data.get("parameters") or {}),
        manifest=data,
    )
