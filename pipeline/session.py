"""Manifests: subjects, sessions and studies (interfaces.md "Manifests").

``subject.json``, ``session.json`` and ``study.toml`` are checked against the JSON Schemas in
``pipeline/schemas/`` and then for what a schema cannot say: that named files exist, that ids agree,
and that body measures are plausible in the units the field names promise (a ``height_m`` of
178 is centimetres, not metres). Paths are relative to the file that names them.

:func:`validate_path` lists every problem of a study, a session folder or a single data file;
the loaders raise the first one as a :class:`~pipeline.errors.JumplabError`.
"""

from __future__ import annotations

import json
import tomllib
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

import pipeline
from pipeline.errors import JumplabError
from pipeline.timeseries import TimeSeries

SCHEMA_DIR = pipeline.SCHEMA_DIR
STREAMS = ("kinect", "insoles", "treadmill")

# plausible ranges (SI) and, for a value outside, the unit it was probably written in
PLAUSIBLE: dict[str, tuple[float, float, str, float]] = {
    # field: (low, high, unit, factor from the likely wrong unit: cm, g, cm, months)
    "height_m": (0.9, 2.5, "metres", 0.01),
    "mass_kg": (15.0, 250.0, "kilograms", 0.001),
    "foot_length_m": (0.12, 0.40, "metres", 0.01),
    "age_years": (3.0, 110.0, "years", 1 / 12),
}
SEGMENT_RANGE_M = (0.01, 1.2)
MIN_COVER_SHARE = 0.5
"""Least share of the Kinect record a stream on the Kinect clock must cover (else an error)."""
FULL_COVER_SHARE = 0.9
"""Below this share of the Kinect record covered, the stream gets a warning."""
NO_BELT_LOG_WARNING = (
    "a {protocol} session without a belt log (files.treadmill): the belt is taken as still "
    "(0 m/s) at every landing"
)
CIRCUMFERENCE_RANGE_M = (0.03, 2.0)
BMI_RANGE = (13.0, 45.0)
"""Plausible body-mass index (kg/m²): outside it :func:`mass_height_warning` warns (a mass in
pounds gives about 2.2 x the real index); each value alone passes ``PLAUSIBLE``."""


@dataclass(frozen=True)
class Subject:
    """A participant; SI units (interfaces.md ``subject.json``)."""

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


# --------------------------------------------------------------------------------------------
# problems
# --------------------------------------------------------------------------------------------
def _schema(name: str) -> dict:
    return json.loads((SCHEMA_DIR / name).read_text(encoding="utf-8"))


def _schema_problems(data: Any, schema_name: str, path: Path) -> list[JumplabError]:
    import jsonschema

    validator = jsonschema.Draft202012Validator(_schema(schema_name))
    out = []
    for err in sorted(validator.iter_errors(data), key=lambda e: list(map(str, e.path))):
        where = "field " + ".".join(str(p) for p in err.absolute_path) if err.path else None
        if err.validator == "additionalProperties" and where is None:
            where = "top level"
        out.append(JumplabError(err.message, path=path, where=where))
    return out


def _range_problem(name: str, value: Any, path: Path) -> JumplabError | None:
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        return None
    low, high, unit, factor = PLAUSIBLE[name]
    if low <= value <= high:
        return None
    if low <= value * factor <= high:
        problem = f"{name} is {value:g}: expected {unit} (e.g. {value * factor:.3g})"
    else:
        problem = f"{name} is {value:g}: expected {unit} in {low:g}..{high:g}"
    return JumplabError(problem, path=path, where=f"field {name}")


def subject_problems(data: Any, path: Path) -> list[JumplabError]:
    """Every problem of a parsed ``subject.json``."""
    out = _schema_problems(data, "subject.schema.json", path)
    if not isinstance(data, dict):
        return out
    for name in PLAUSIBLE:
        problem = _range_problem(name, data.get(name), path)
        if problem:
            out.append(problem)
    for key, (low, high) in (
        ("segment_lengths_m", SEGMENT_RANGE_M),
        ("circumferences_m", CIRCUMFERENCE_RANGE_M),
    ):
        values = data.get(key)
        for seg, value in values.items() if isinstance(values, dict) else []:
            if isinstance(value, (int, float)) and not low <= value <= high:
                out.append(
                    JumplabError(
                        f"{key}.{seg} is {value:g}: expected metres in {low:g}..{high:g}",
                        path=path,
                        where=f"field {key}.{seg}",
                    )
                )
    return out


def session_problems(
    data: Any, path: Path, *, subject_id: str | None = None, read_files: bool = False
) -> list[JumplabError]:
    """Every problem of a parsed ``session.json`` at ``path``: schema, files that do not
    exist, a subject id differing from ``subject_id``; with ``read_files`` also every data
    file that cannot be read."""
    out = _schema_problems(data, "session.schema.json", path)
    if not isinstance(data, dict):
        return out
    root = path.parent
    if subject_id is not None and data.get("subject") not in (None, subject_id):
        out.append(
            JumplabError(
                f"subject is {data.get('subject')!r} but the study lists this session under "
                f"{subject_id!r}",
                path=path,
                where="field subject",
            )
        )
    files = data.get("files") if isinstance(data.get("files"), dict) else {}
    named = [(f"files.{k}", v) for k, v in files.items() if isinstance(v, str)]
    if isinstance(data.get("labels"), str):
        named.append(("labels", data["labels"]))
    streams: dict[str, TimeSeries] = {}
    for key, rel in named:
        target = root / rel
        if not target.is_file():
            what = "is a folder" if target.is_dir() else "does not exist"
            out.append(JumplabError(f"{rel} {what}", path=path, where=f"field {key}"))
        elif read_files and key.startswith("files."):
            try:
                streams.update(_read_stream(key.split(".", 1)[1], target))
            except JumplabError as err:
                out.append(err)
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
    return out


def study_problems(data: Any, path: Path) -> list[JumplabError]:
    """Schema problems of a parsed ``study.toml`` and subject/session paths that do not exist
    (the referenced manifests are checked by :func:`validate_path`)."""
    out = _schema_problems(data, "study.schema.json", path)
    if not isinstance(data, dict) or not isinstance(data.get("subjects"), list):
        return out
    seen: set[str] = set()
    for k, entry in enumerate(data["subjects"]):
        if not isinstance(entry, dict):
            continue
        sid = entry.get("id")
        if sid in seen:
            out.append(JumplabError(f"subject id {sid!r} listed twice", path=path,
                                    where=f"field subjects.{k}.id"))  # fmt: skip
        seen.add(sid)
        if isinstance(entry.get("subject"), str) and not (path.parent / entry["subject"]).is_file():
            out.append(
                JumplabError(
                    f"{entry['subject']} does not exist",
                    path=path,
                    where=f"field subjects.{k}.subject",
                )
            )
        names: dict[str, str] = {}
        for j, rel in enumerate(entry.get("sessions") or []):
            name = Path(str(rel)).name
            if name in names:  # outputs go to OUT/<subject>/<session folder name>/
                out.append(
                    JumplabError(
                        f"{rel} and {names[name]} share the folder name {name!r}, so their "
                        f"outputs would share OUT/{sid}/{name}",
                        path=path,
                        where=f"field subjects.{k}.sessions.{j}",
                    )
                )
            names[name] = str(rel)
            if isinstance(rel, str) and not (path.parent / rel / "session.json").is_file():
                out.append(
                    JumplabError(
                        f"{rel}/session.json does not exist",
                        path=path,
                        where=f"field subjects.{k}.sessions.{j}",
                    )
                )
    return out


def _raise_first(problems: list[JumplabError]) -> None:
    if problems:
        first = problems[0]
        if len(problems) > 1:
            first = JumplabError(
                f"{first.problem} (and {len(problems) - 1} more: run jumplab validate)",
                path=first.path,
                where=first.where,
            )
        raise first


# --------------------------------------------------------------------------------------------
# loading
# --------------------------------------------------------------------------------------------
def _read_json(path: Path) -> Any:
    from pipeline.io.detect import read_input_bytes

    try:
        return json.loads(read_input_bytes(path).decode("utf-8-sig"))
    except json.JSONDecodeError as err:
        raise JumplabError(
            f"invalid JSON: {err.msg}", path=path, where=f"line {err.lineno}"
        ) from None
    except UnicodeDecodeError:
        raise JumplabError("not UTF-8 text", path=path) from None


def _read_toml(path: Path) -> dict:
    from pipeline.io.detect import read_input_bytes

    try:
        return tomllib.loads(read_input_bytes(path).decode("utf-8-sig"))
    except tomllib.TOMLDecodeError as err:
        raise JumplabError(f"invalid TOML: {err}", path=path) from None
    except UnicodeDecodeError:
        raise JumplabError("not UTF-8 text", path=path) from None


def load_subject(path: str | Path) -> Subject:
    """Read and check a ``subject.json``."""
    path = Path(path)
    data = _read_json(path)
    _raise_first(subject_problems(data, path))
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


def _read_stream(kind: str, path: Path) -> dict[str, TimeSeries]:
    """Read one named session file: ``{"kinect"|"insoles"|"treadmill": series}``."""
    if kind == "kinect":
        from pipeline.io.kinect import read_kinect_json

        return {"kinect": read_kinect_json(path)}
    if kind == "insoles":
        from pipeline.io.moticon import read_moticon

        return {"insoles": read_moticon(path)}
    if kind == "treadmill":
        from pipeline.io.treadmill import read_treadmill_csv

        return {"treadmill": read_treadmill_csv(path)}
    from pipeline.io.mcap_io import read_mcap

    return read_mcap(path)


def _find_subject_file(root: Path) -> Path | None:
    for candidate in (root / "subject.json", root.parent / "subject.json"):
        if candidate.is_file():
            return candidate
    return None


def load_session_manifest(folder: str | Path, *, subject: Subject | None = None) -> Session:
    """A session folder's checked ``session.json`` and subject, without reading its recordings.

    Without ``subject``, ``subject.json`` is looked for in the folder, then in its parent
    (the ``S1/subject.json`` + ``S1/<session>/`` layout).
    """
    root = Path(folder)
    if root.is_file() and root.name == "session.json":
        root = root.parent
    manifest_path = root / "session.json"
    if not root.is_dir():
        raise JumplabError("no such session folder", path=root)
    if not manifest_path.is_file():
        raise JumplabError("no session.json in the session folder", path=root)
    manifest = _read_json(manifest_path)
    _raise_first(
        session_problems(manifest, manifest_path, subject_id=subject.id if subject else None)
    )
    if subject is None:
        subject_file = _find_subject_file(root)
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
    if "mcap" in files:
        streams.update(_read_stream("mcap", session.root / files["mcap"]))
    for kind in STREAMS:
        if kind in files:
            streams.update(_read_stream(kind, session.root / files[kind]))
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
    data = _read_toml(path)
    _raise_first(study_problems(data, path))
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


# --------------------------------------------------------------------------------------------
# validation of anything
# --------------------------------------------------------------------------------------------
def validate_path(path: str | Path) -> list[str]:
    """Every problem of a ``study.toml``, a session folder (or its ``session.json``), a
    ``subject.json`` or a single data file, one sentence each ("FILE, PLACE: problem.").
    Data files are read to check them. An empty list means no problem found."""
    path = Path(path)
    problems: list[JumplabError] = []
    try:
        if path.is_dir() or path.name == "session.json":
            problems += _validate_session(path if path.is_dir() else path.parent, None)
        elif path.suffix == ".toml":
            problems += _validate_study(path)
        elif path.name == "subject.json":
            problems += subject_problems(_read_json(path), path)
        else:
            from pipeline.io.detect import read_any

            read_any(path)
    except JumplabError as err:
        problems.append(err)
    return [str(p) for p in problems]


def _validate_session(root: Path, subject_id: str | None) -> list[JumplabError]:
    manifest_path = root / "session.json"
    if not manifest_path.is_file():
        return [JumplabError("no session.json in the session folder", path=root)]
    try:
        data = _read_json(manifest_path)
    except JumplabError as err:
        return [err]
    out = session_problems(data, manifest_path, subject_id=subject_id, read_files=True)
    if subject_id is None and isinstance(data, dict):
        subject_file = _find_subject_file(root)
        if subject_file is None:
            out.append(
                JumplabError(
                    "no subject.json in the session folder or its parent",
                    path=manifest_path,
                    where="field subject",
                )
            )
        else:
            try:
                subject = _read_json(subject_file)
            except JumplabError as err:
                return out + [err]
            out += subject_problems(subject, subject_file)
            if isinstance(subject, dict) and subject.get("id") != data.get("subject"):
                out.append(
                    JumplabError(
                        f"subject is {data.get('subject')!r} but {subject_file} has id "
                        f"{subject.get('id')!r}",
                        path=manifest_path,
                        where="field subject",
                    )
                )
    return out


def _validate_study(path: Path) -> list[JumplabError]:
    data = _read_toml(path)
    out = study_problems(data, path)
    if not isinstance(data, dict):
        return out
    for entry in data.get("subjects") or []:
        if not isinstance(entry, dict):
            continue
        subject_file = path.parent / str(entry.get("subject", ""))
        if isinstance(entry.get("subject"), str) and subject_file.is_file():
            try:
                subject = _read_json(subject_file)
                out += subject_problems(subject, subject_file)
                if isinstance(subject, dict) and subject.get("id") != entry.get("id"):
                    out.append(
                        JumplabError(
                            f"id {entry.get('id')!r} but {entry['subject']} has id "
                            f"{subject.get('id')!r}",
                            path=path,
                            where="subjects",
                        )
                    )
            except JumplabError as err:
                out.append(err)
        for rel in entry.get("sessions") or []:
            folder = path.parent / str(rel)
            if (folder / "session.json").is_file():
                out += _validate_session(folder, str(entry.get("id")))
    return out
