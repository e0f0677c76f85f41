"""Running the stage chain on one session (``jumplab run``) or a whole study (``jumplab study``).

Keys chain through the stages: the first session stage is keyed by the SHA-256 of the session's
manifest, subject file and recordings; every later stage by the keys of the stages it needs
(:func:`pipeline.engine.chain.run_stage`). ``until`` stops after a stage; ``only`` runs one
stage and requires the stages before it to be up to date in the output folder already.
Sessions, and then the study stages that do not need each other's results, run in parallel
processes with ``jobs > 1``, or on a Dask cluster with ``scheduler``; the outputs are identical
either way.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from pipeline.engine.backends import run_units, workers
from pipeline.engine.cache import file_sha256
from pipeline.engine.chain import StageOutcome, UnitResult, run_chain
from pipeline.engine.declare import resolve_params, select_stages
from pipeline.engine.lock import output_lock, run_log
from pipeline.errors import JumplabError
from pipeline.manifests import find_subject_file, read_json
from pipeline.report.index import write_index

log = logging.getLogger("jumplab")


def unit_input_files(session_dir: Path, subject_file: Path | None = None) -> dict[str, Path]:
    """Every file a session unit reads, by role, resolved: ``session.json``, the subject file
    (``subject_file``, else the session's or its parent's ``subject.json``) and every recording
    and labels file the manifest names, wherever they lie. What cannot be read is left out
    (the manifest checks report it)."""
    try:
        manifest = read_json(Path(session_dir) / "session.json")
    except JumplabError:
        manifest = None
    return _files_read(Path(session_dir), manifest, subject_file)


def _files_read(session_dir: Path, manifest: Any, subject_file: Path | None) -> dict[str, Path]:
    """:func:`unit_input_files` given the parsed manifest (None: unreadable)."""
    found: dict[str, Path] = {"session.json": (session_dir / "session.json").resolve()}
    subject_file = subject_file or find_subject_file(session_dir)
    if subject_file is not None:
        found["subject.json"] = Path(subject_file).resolve()
    named = dict(manifest.get("files") or {}) if isinstance(manifest, dict) else {}
    if isinstance(manifest, dict) and isinstance(manifest.get("labels"), str):
        named["labels"] = manifest["labels"]
    for kind, name in named.items():
        if isinstance(name, str):
            found[kind] = (session_dir / name).resolve()
    return found


def session_input_hashes(session_dir: Path, subject_file: Path | None = None) -> dict[str, str]:
    """SHA-256 of every file of :func:`unit_input_files` that exists: the first stage's key,
    so that a change to any file the unit reads reruns it."""
    manifest_path = Path(session_dir) / "session.json"
    try:
        manifest = read_json(manifest_path)
    except JumplabError as err:
        raise JumplabError(f"cannot read the session manifest ({err.problem})",
                           path=manifest_path) from None  # fmt: skip
    files = _files_read(Path(session_dir), manifest, subject_file)
    return {kind: file_sha256(path) for kind, path in sorted(files.items()) if path.is_file()}


def session_subject(session_dir: Path):
    """The :class:`~pipeline.session.Subject` of a session folder (its or its parent's file)."""
    from pipeline.session import load_session_manifest

    return load_session_manifest(session_dir).subject


def input_folders(session_dirs: Sequence[Path], subject_files: Sequence[Path] = ()) -> list[Path]:
    """The folders a run reads from (resolved): each session folder, and the folder of every
    file its units read (:func:`unit_input_files`) and of ``subject_files``."""
    folders = {Path(f).resolve().parent for f in subject_files}
    for session_dir in session_dirs:
        folders.add(Path(session_dir).resolve())
        folders.update(p.parent for p in unit_input_files(session_dir).values())
    return sorted(folders)


def check_out_dir(out_dir: Path, input_dirs: Sequence[Path]) -> None:
    """Refuse an output folder that is, lies inside or contains an input folder (compared
    resolved, symlinks followed): outputs go to ``OUT/<subject>/<session>/`` and
    ``OUT/study/``, which could be the input folders themselves (``jumplab run S1/vertical
    --out .`` from the study folder), and inputs stay clean. ``input_dirs`` is the study's
    folder and :func:`input_folders`."""
    out = Path(out_dir).resolve()
    for folder in input_dirs:
        src = Path(folder).resolve()
        if out == src or src in out.parents:
            raise JumplabError(
                f"the output folder must not be inside an input folder ({src}); choose "
                "another --out",
                path=out_dir,
            )
        if out in src.parents:
            raise JumplabError(
                f"the output folder must not contain an input folder ({src}); choose another --out",
                path=out_dir,
            )


def check_stage_names(until: str | None, only: str | None, *, study: bool = False) -> None:
    """Refuse an ``--until``/``--only`` that names no stage (no session stage for ``run``),
    before anything is written."""
    from pipeline.stages import SESSION_STAGES, STAGES

    select_stages(STAGES if study else SESSION_STAGES, until, only)


def run_session(
    session_dir: Path,
    out_dir: Path,
    *,
    subject=None,
    overrides: dict[str, dict[str, Any]] | None = None,
    until: str | None = None,
    only: str | None = None,
    force: bool = False,
    progress: Callable[[StageOutcome], None] | None = None,
) -> UnitResult:
    """The session chain for one session folder, outputs under ``out_dir`` (no lock taken)."""
    from pipeline.stages import SESSION_STAGES

    params = resolve_params(SESSION_STAGES, overrides or {})
    if only is not None and only not in {s.name for s in SESSION_STAGES}:
        stages = list(SESSION_STAGES)  # a study stage alone: every session stage must be cached
    else:
        stages, only = select_stages(SESSION_STAGES, until, only)
    session_dir = Path(session_dir)
    name = session_dir.resolve().name
    unit = name if subject is None else f"{subject.id}/{name}"
    try:
        hashes = session_input_hashes(session_dir, subject.source if subject else None)
        return run_chain(
            stages,
            out_dir,
            unit,
            {"session_dir": session_dir, "subject": subject},
            hashes,
            params,
            only=only,
            force=force,
            progress=progress,
        )
    except JumplabError as err:
        return UnitResult(unit, error=str(err), unit_dir=out_dir)


def _session_job(args: tuple) -> UnitResult:
    session_dir, out_dir, subject, overrides, until, only, force = args
    logging.getLogger("jumplab").setLevel(logging.WARNING)
    return run_session(
        session_dir,
        out_dir,
        subject=subject,
        overrides=overrides,
        until=until,
        only=only,
        force=force,
    )


def write_resolved_config(path: Path, params: dict[str, dict[str, Any]], extra: dict) -> None:
    """The parameters every stage ran with, and what the run was, as JSON."""
    from pipeline.io.atomic import write_text

    write_text(path, json.dumps({**extra, "parameters": params}, indent=2, sort_keys=True) + "\n")


def run_study(
    study_path: Path,
    out_dir: Path,
    *,
    jobs: int = 1,
    until: str | None = None,
    only: str | None = None,
    force: bool = False,
    scheduler: str | None = None,
    progress: Callable[[UnitResult, int, int], None] | None = None,
    stage_progress: Callable[[StageOutcome, int, int], None] | None = None,
) -> list[UnitResult]:
    """Every session of the study, then the study stages (both in parallel with ``jobs``).

    ``progress(result, done, total)`` is called as each session finishes (and once with the
    study's result); ``stage_progress(outcome, done, total)`` as each study stage does.
    The run ends by writing the output index ``OUT/README.md`` (:mod:`pipeline.report.index`).
    """
    from pipeline.session import load_study
    from pipeline.stages import SESSION_STAGES, STAGES, STUDY_STAGES

    study = load_study(study_path)
    params = resolve_params(STAGES, study.parameters, study.path)
    select_stages(STAGES, until, only)  # validates the names
    session_names = {s.name for s in SESSION_STAGES}
    s_until = until if until in session_names else None
    overrides = {k: v for k, v in study.parameters.items() if k in session_names}
    jobs_args = [
        (
            folder,
            out_dir / subject_id / folder.resolve().name,
            study.subjects[subject_id],
            overrides,
            s_until,
            only,
            force,
        )
        for subject_id, folders in study.session_dirs.items()
        for folder in folders
    ]
    sources = [s.source for s in study.subjects.values() if s.source is not None]
    folders = [d for dirs in study.session_dirs.values() for d in dirs]
    check_out_dir(out_dir, [Path(study_path).parent, *input_folders(folders, sources)])
    t0 = time.perf_counter()
    with output_lock(out_dir), run_log(out_dir), workers(jobs, scheduler) as executor:
        write_resolved_config(
            out_dir / "resolved_config.json",
            params,
            {"study": str(study_path), "stages": [s.name for s in STAGES]},
        )
        results = []
        for result in run_units(_session_job, jobs_args, executor):
            results.append(result)
            log_unit(result)
            if progress:
                progress(result, len(results), len(jobs_args))
        order = {a[1]: i for i, a in enumerate(jobs_args)}
        results.sort(key=lambda r: order.get(r.unit_dir, 0))
        log.debug("study sessions took %.1f s", time.perf_counter() - t0)
        study_stages, study_only = _study_selection(STUDY_STAGES, session_names, until, only)
        stale = only is not None and any(r.error for r in results)  # --only needs them current
        if study_stages and not stale:
            base_keys = {f"{r.unit}/{o.stage}": o.key for r in results for o in r.outcomes if o.key}
            finished: list[StageOutcome] = []

            def stage_done(outcome: StageOutcome) -> None:
                finished.append(outcome)
                if stage_progress:
                    stage_progress(outcome, len(finished), len(study_stages))

            study_result = run_chain(
                study_stages,
                out_dir / "study",
                "study",
                {"study": study, "sessions": [r for r in results if not r.error]},
                base_keys,
                params,
                only=study_only,
                force=force,
                progress=stage_done,
                executor=executor,
            )
            log_unit(study_result)
            if progress:
                progress(study_result, len(results), len(jobs_args))
            results.append(study_result)
        write_index(out_dir)
    return results


def _study_selection(study_stages, session_names, until, only):
    """The study stages to run given ``--until``/``--only`` (none if they name a session stage)."""
    if (until in session_names) or (only in session_names):
        return [], None
    stages, only = select_stages(study_stages, until, only)
    return stages, only


def log_unit(result: UnitResult) -> None:
    """The unit's outcomes, and the traceback of every internal error, to the run's log."""
    log.debug("%s", describe(result))
    for o in result.outcomes:
        if o.detail:
            log.debug("%s/%s failed:\n%s", result.unit, o.stage, o.detail)


def describe(result: UnitResult) -> str:
    if result.error:
        return f"{result.unit}: FAILED: {result.error}"
    parts = [f"{o.stage} {o.status}" for o in result.outcomes]
    return f"{result.unit}: " + ", ".join(parts)
