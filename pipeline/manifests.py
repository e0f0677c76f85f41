"""Manifest files: reading them and listing their problems (docs/interfaces.md "Manifests").

``subject.json``, ``session.json`` and ``study.toml`` are checked against the JSON Schemas in
``schemas/`` and then for what a schema cannot say: that named files exist, that ids
agree, and that body measures are plausible in the units the field names promise (a
``height_m`` of 178 is centimetres, not metres). Paths are relative to the file that names them.

Each ``*_problems`` function lists every problem as a :class:`~pipeline.errors.JumplabError`;
the loaders of :mod:`pipeline.session` raise the first (:func:`raise_first`) and
:func:`pipeline.validate.validate_path` prints them all.
"""

from __future__ import annotations

import json
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pipeline
from pipeline.errors import JumplabError, quote
from pipeline.io.files import read_input_bytes

SCHEMA_DIR = pipeline.SCHEMA_DIR

# plausible ranges (SI) and, for a value outside, the unit it was probably written in
PLAUSIBLE: dict[str, tuple[float, float, str, float]] = {
    # field: (low, high, unit, factor from the likely wrong unit: cm, g, cm, months)
    "height_m": (0.9, 2.5, "metres", 0.01),
    "mass_kg": (15.0, 250.0, "kilograms", 0.001),
    "foot_length_m": (0.12, 0.40, "metres", 0.01),
    "age_years": (3.0, 110.0, "years", 1 / 12),
}
SEGMENT_RANGE_M = (0.01, 1.2)
CIRCUMFERENCE_RANGE_M = (0.03, 2.0)


def _schema(name: str) -> dict:
    return json.loads((SCHEMA_DIR / name).read_text(encoding="utf-8"))


def _schema_problems(data: Any, schema_name: str, path: Path) -> list[JumplabError]:
    import jsonschema

    validator = jsonschema.Draft202012Validator(_schema(schema_name))
    out = []
    for err in sorted(validator.iter_errors(data), key=lambda e: list(map(str, e.path))):
        where = "field " + ".".join(str(p) for p in err.absolute_path) if err.path else None
        message = err.message
        if err.validator == "pattern" and list(err.path)[-1:] == ["id"]:
            message = (
                f"id {quote(err.instance)} is not a name: expected letters, digits, '_', '.' "
                "and '-', not '.' or '..' (it names output folders)"
            )
        elif len(message) > 200:  # jsonschema quotes the whole value
            message = message[:120] + " ... " + message[-60:]
        if err.validator == "additionalProperties" and where is None:
            where = "top level"
        out.append(JumplabError(message, path=path, where=where))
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
    data: Any,
    path: Path,
    *,
    subject_id: str | None = None,
    read: Callable[[str, Path], object] | None = None,
) -> list[JumplabError]:
    """Every problem of a parsed ``session.json`` at ``path``: schema, files that do not
    exist, a subject id differing from ``subject_id``. With ``read``, every data file that
    exists is passed to ``read(key, file)`` (``key`` as in ``files.<key>``) and the
    :class:`JumplabError` it raises is listed in the file's place."""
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
    for key, rel in named:
        target = root / rel
        if not target.is_file():
            what = target_problem(target)
            out.append(JumplabError(f"{rel} {what}", path=path, where=f"field {key}"))
        elif read is not None and key.startswith("files."):
            try:
                read(key.split(".", 1)[1], target)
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
                    f"{entry['subject']} {target_problem(path.parent / entry['subject'])}",
                    path=path,
                    where=f"field subjects.{k}.subject",
                )
            )
        names: dict[str, str] = {}
        for j, rel in enumerate(entry.get("sessions") or []):
            name = (path.parent / str(rel)).resolve().name  # OUT/<subject>/<name>/
            if name in ("", ".", ".."):
                out.append(
                    JumplabError(
                        f"{quote(rel)} is not a session folder with a name",
                        path=path,
                        where=f"field subjects.{k}.sessions.{j}",
                    )
                )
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


def raise_first(problems: list[JumplabError]) -> None:
    """Raise the first of ``problems`` (saying how many more there are), if any."""
    if problems:
        first = problems[0]
        if len(problems) > 1:
            first = JumplabError(
                f"{first.problem} (and {len(problems) - 1} more: run jumplab validate)",
                path=first.path,
                where=first.where,
            )
        raise first


def read_json(path: Path) -> Any:
    """A JSON manifest (UTF-8, optionally gzip), or a located :class:`JumplabError`. JSON has
    no ``NaN`` or ``Infinity`` (Python's reader accepts them): they are refused."""
    try:
        text = read_input_bytes(path).decode("utf-8-sig")
        return json.loads(text, parse_constant=lambda name: _not_a_number(name, text, path))
    except json.JSONDecodeError as err:
        raise JumplabError(
            f"invalid JSON: {err.msg}", path=path, where=f"line {err.lineno}"
        ) from None
    except UnicodeDecodeError:
        raise JumplabError("not UTF-8 text", path=path) from None


def _not_a_number(name: str, text: str, path: Path):
    line = text.count("\n", 0, max(text.find(name), 0)) + 1
    raise JumplabError(
        f"{name} is not a JSON number: expected a finite number", path=path, where=f"line {line}"
    )


def read_toml(path: Path) -> dict:
    """A TOML manifest (UTF-8, optionally gzip), or a located :class:`JumplabError`."""
    try:
        return tomllib.loads(read_input_bytes(path).decode("utf-8-sig"))
    except tomllib.TOMLDecodeError as err:
        raise JumplabError(f"invalid TOML: {err}", path=path) from None
    except UnicodeDecodeError:
        raise JumplabError("not UTF-8 text", path=path) from None


def target_problem(target: Path) -> str:
    """Why a named path that is not a regular file cannot be read, in words."""
    if target.is_dir():
        return "is a folder"
    return "is not a regular file" if target.exists() else "does not exist"


def find_subject_file(root: Path) -> Path | None:
    """``subject.json`` of a session folder: in the folder, else in its parent; None."""
    for candidate in (root / "subject.json", root.parent / "subject.json"):
        if candidate.is_file():
            return candidate
    return None
