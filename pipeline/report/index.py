"""The output index ``OUT/README.md``: every report, table and figure of a run, one line each.

Written at the end of ``jumplab run`` and ``jumplab study`` (atomically) from what is on disk
under ``OUT/``, so it also lists the sessions of earlier runs into the same folder. Each stage
folder (``OUT/<subject>/<session>/NN_<stage>/``, ``OUT/study/NN_<stage>/``) gets a heading with
the stage's title and a line per output file: a table's line is the first sentence of its schema
(``schemas/tables``, columns and units there), a figure's the first sentence of its caption (from
the results of this run; "caption in the report" for one a run before wrote), a QC contact sheet's its jump.
Bookkeeping files (``provenance.json``, ``result.pkl``) are named once at the top, not per folder.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

from pipeline.report.tables import table_names, table_schema

INDEX_FILE = "README.md"
BOOKKEEPING = {"provenance.json", "result.pkl"}
OTHER_FILES = {
    "ingest.json": "what was read: recordings, their spans and warnings",
    "lab_frame.json": "camera-to-lab rotation and translation, floor fit and its residual tilt",
    "body.json": "the Hanavan segment masses, lengths and inertias used for the CoM",
    "sync.json": "insole-to-Kinect clock offset (s), drift, confidence and method",
    "body_weight.json": "the body weight (N) used for the jump measures and where it came from",
    "problems.json": "why a subject's or phase's fit is missing or doubtful, if any",
    "com.csv": "whole-body CoM (m, lab frame) per Kinect frame; `in_gap` 1 where a joint the "
    "body model needs is missing",
    "torque_sensitivity.csv": "mean landing-phase peak moments (N·m) against the low-pass cut-off (Hz)",
    "torque_landings.csv": "the landings the control-law comparison used, with their peaks (N·m)",
    "torque_exclusions.csv": "forward landings per condition: compared, or left out and why",
    "report.pdf": "the session report (PDF)",
    "study_report.pdf": "the study report (PDF): summary page first, then one section per analysis",
}
_JUMP_SHEET = re.compile(r"jump_(\d+)\.(png|mp4)$")


def _first_sentence(text: str) -> str:
    text = " ".join(str(text).split())
    match = re.search(r"(?<=[.!?])\s+(?=[A-Z(])", text)
    return (text[: match.start()] if match else text).rstrip(".")


def _table_lines() -> dict[str, str]:
    """File name -> the first sentence of its table schema (the first schema of that name)."""
    out: dict[str, str] = {}
    for name in table_names():
        doc = table_schema(name)
        out.setdefault(doc["file"], _first_sentence(doc.get("description", "")))
    return out


def _captions(stage_folder: Path) -> dict[Path, str]:
    """Figure path -> first sentence of its caption, from the stage folder's provenance (the
    stage's result is not loaded for it)."""
    from pipeline.engine.cache import PROVENANCE_FILE

    try:
        figures = json.loads((stage_folder / PROVENANCE_FILE).read_text()).get("figures", [])
    except (OSError, ValueError, AttributeError):
        return {}
    return {(stage_folder / file).resolve(): _first_sentence(caption) for file, caption in figures}


def _describe(path: Path, tables: dict[str, str], captions: dict[Path, str]) -> str:
    name = path.name
    if name in OTHER_FILES:
        return OTHER_FILES[name]
    if name in tables:
        return f"table: {tables[name]}"
    sheet = _JUMP_SHEET.search(name)
    if sheet:
        kind = "QC contact sheet" if sheet.group(2) == "png" else "QC video"
        return f"{kind} of jump {int(sheet.group(1))}"
    if path.suffix == ".png":
        return f"figure: {captions.get(path.resolve(), 'caption in the report')}"
    if name.startswith("params_") and path.suffix == ".toml":
        return "the subject's fitted model parameters (usable with `jumplab domain --params`)"
    return path.suffix.lstrip(".") + " file"


def _stage_title(folder_name: str) -> str:
    from pipeline.stages import STAGES

    titles = {s.folder: s.title for s in STAGES}
    return titles.get(folder_name, folder_name)


def _unit_dirs(out_dir: Path) -> list[Path]:
    """``OUT/study`` and every ``OUT/<subject>/<session>`` that holds a stage folder."""
    stage_folder = re.compile(r"^\d\d_")
    units = {p.parent for p in out_dir.glob("*/*/*") if p.is_dir() and stage_folder.match(p.name)}
    units |= {p.parent for p in out_dir.glob("*/*") if p.is_dir() and stage_folder.match(p.name)}
    study = out_dir / "study"
    sessions = sorted(u for u in units if u != study)
    return sessions + ([study] if study in units else [])


def index_text(out_dir: Path) -> str:
    """The Markdown of ``OUT/README.md`` for the output folder ``out_dir``."""
    out_dir = Path(out_dir)
    tables = _table_lines()
    units = _unit_dirs(out_dir)
    captions: dict[Path, str] = {}
    for unit in units:
        for folder in unit.iterdir():
            if folder.is_dir() and folder.name[:2].isdigit():
                captions |= _captions(folder)
    lines = [
        "# jumplab outputs",
        "",
        "Written by jumplab at the end of each run. Reports first, then every stage folder with",
        "its files. Table columns and units are in `schemas/tables/` and in the jumplab",
        "documentation (interfaces, output tables). Every stage folder also holds",
        "`provenance.json` (parameters, input hashes, versions, timing) and `result.pkl` (the",
        "result handed to later stages); `resolved_config.json` holds the parameters of the",
        "last run, `logs/` its log.",
        "",
        "## Reports",
        "",
    ]
    pdfs = sorted(p for u in units for p in u.glob("*/*.pdf"))
    pdfs.sort(key=lambda p: p.name != "study_report.pdf")
    lines += [f"- `{p.relative_to(out_dir)}` — {_describe(p, tables, captions)}" for p in pdfs]
    if not pdfs:
        lines.append("- none built in this folder yet")
    for unit in units:
        lines += ["", f"## {unit.relative_to(out_dir)}", ""]
        for folder in sorted(p for p in unit.iterdir() if p.is_dir() and p.name[:2].isdigit()):
            lines.append(f"- `{folder.name}/` — {_stage_title(folder.name)}")
            files = sorted(
                p
                for p in folder.rglob("*")
                if p.is_file() and p.name not in BOOKKEEPING and not p.name.startswith(".")
            )
            for f in files:
                lines.append(f"  - `{f.relative_to(folder)}` — {_describe(f, tables, captions)}")
    return "\n".join(lines) + "\n"


def write_index(out_dir: Path) -> Path:
    """Write ``OUT/README.md`` (atomically) and return its path."""
    from pipeline.io.atomic import write_text

    path = Path(out_dir) / INDEX_FILE
    write_text(path, index_text(out_dir))
    return path
