"""``jumplab run`` and ``jumplab study``: the whole pipeline on a session or a study."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from pipeline.stages import SESSION_STAGES, STAGES

_SESSION_NAMES = ", ".join(s.name for s in SESSION_STAGES)
_ALL_NAMES = ", ".join(s.name for s in STAGES)


def _echo_outcome(outcome) -> None:
    extra = f" ({outcome.seconds:.1f} s)" if outcome.status == "ran" else ""
    reason = f": {outcome.reason}" if outcome.reason else ""
    click.echo(f"  {outcome.stage:<10} {outcome.status}{extra}{reason}", err=True)


@click.command("run")
@click.argument("session_dir", type=click.Path(path_type=Path))
@click.option(
    "--out", "out_dir", required=True, type=click.Path(path_type=Path), help="Output folder."
)
@click.option("--until", default=None, help=f"Stop after this stage: {_SESSION_NAMES}.")
@click.option(
    "--only", default=None, help="Run only this stage (the earlier ones must be up to date)."
)
@click.option("--force", is_flag=True, help="Recompute even when the cached outputs are current.")
def run(session_dir: Path, out_dir: Path, until: str | None, only: str | None, force: bool) -> None:
    """Run the session pipeline on SESSION_DIR; outputs under OUT/<subject>/<session>/."""
    from pipeline.engine.lock import output_lock, run_log
    from pipeline.errors import JumplabError
    from pipeline.report.index import write_index
    from pipeline.runner import (
        check_out_dir,
        check_stage_names,
        input_folders,
        log_unit,
        run_session,
        session_subject,
    )

    if session_dir.name == "session.json" and session_dir.is_file():
        session_dir = session_dir.parent
    subject = session_subject(session_dir)
    check_out_dir(out_dir, input_folders([session_dir], [subject.source]))
    check_stage_names(until, only)
    unit_dir = out_dir / subject.id / Path(session_dir).resolve().name
    with output_lock(out_dir), run_log(out_dir):
        click.echo(f"jumplab: session {session_dir} -> {unit_dir}", err=True)
        result = run_session(
            session_dir,
            unit_dir,
            subject=subject,
            until=until,
            only=only,
            force=force,
            progress=_echo_outcome,
        )
        log_unit(result)
        write_index(out_dir)
    if result.error:
        raise JumplabError(result.error.rstrip("."))
    pdf = _report_pdf(result, "report_session", only)
    click.echo(f"session report: {pdf}" if pdf else str(unit_dir))


@click.command("study")
@click.argument("study_toml", type=click.Path(path_type=Path))
@click.option(
    "--out", "out_dir", required=True, type=click.Path(path_type=Path), help="Output folder."
)
@click.option(
    "--jobs",
    default=1,
    show_default=True,
    type=click.IntRange(1, 64),
    help="Sessions, then independent study stages, in parallel.",
)
@click.option("--until", default=None, help=f"Stop after this stage: {_ALL_NAMES}.")
@click.option(
    "--only", default=None, help="Run only this stage (the earlier ones must be up to date)."
)
@click.option("--force", is_flag=True, help="Recompute even when the cached outputs are current.")
@click.option(
    "--scheduler",
    default=None,
    help="Address of a Dask scheduler to run sessions and study stages on.",
)
def study(study_toml: Path, out_dir: Path, jobs: int, until, only, force: bool, scheduler) -> None:
    """Run every session of STUDY_TOML, then the study-level stages; outputs under OUT/."""
    from pipeline.errors import JumplabError
    from pipeline.runner import check_stage_names, run_study

    if not Path(study_toml).is_file():
        found = "a folder" if Path(study_toml).is_dir() else "nothing"
        inside = Path(study_toml) / "study.toml"
        hint = f"; pass {inside}" if inside.is_file() else ""
        raise JumplabError(f"expected a study.toml file, found {found}{hint}", path=study_toml)
    check_stage_names(until, only, study=True)
    quiet = (click.get_current_context().find_root().obj or {}).get("quiet", False)
    with _Progress(quiet) as progress:
        results = run_study(
            study_toml,
            out_dir,
            jobs=jobs,
            until=until,
            only=only,
            force=force,
            scheduler=scheduler,
            progress=progress.session,
            stage_progress=progress.stage,
        )
    failed = [r for r in results if r.error]
    if failed:
        sessions = [r for r in results if r.unit != "study"]
        counts = [f"{sum(bool(r.error) for r in sessions)} of {len(sessions)} sessions"]
        if any(r.unit == "study" and r.error for r in results):
            counts.append("the study stages")
        raise JumplabError(
            f"{' and '.join(counts)} failed; first, {failed[0].unit}: {failed[0].error.rstrip('.')}"
        )
    study_result = next((r for r in results if r.unit == "study"), None)
    classified = study_result.result("classify") if study_result else None
    if classified is not None:
        click.echo(_accuracy_line(classified.metrics))
    sessions = [
        p for r in results if r.unit != "study" and (p := _report_pdf(r, "report_session", only))
    ]
    if sessions:
        click.echo(f"session reports ({len(sessions)}): {_pattern(sessions)}")
    pdf = _report_pdf(study_result, "report", only) if study_result else None
    click.echo(
        f"study report: {pdf}" if pdf else f"outputs: {out_dir} (index: {out_dir / 'README.md'})"
    )


def _report_pdf(result, stage: str, only: str | None) -> Path | None:
    """The PDF a report stage of this unit made (now or cached) in a run that built it (not
    one of ``--only`` another stage), or None."""
    outcome = result.outcome(stage)
    if outcome is None or outcome.result is None or only not in (None, stage):
        return None
    return outcome.folder / outcome.result.pdf


def _pattern(paths: list[Path]) -> Path:
    """One path for several of the same depth, ``*`` where they differ
    (``out/*/*/NN_report_session/report.pdf``)."""
    parts = [p.parts for p in paths]
    if len({len(p) for p in parts}) > 1:
        return paths[0]
    return Path(*(a[0] if len(set(a)) == 1 else "*" for a in zip(*parts, strict=True)))


def _accuracy_line(metrics) -> str:
    """``classification accuracy: S1 91.7 % (n 24), ..., all 90.2 % (n 48)``."""
    rows = metrics[metrics["scope"].isin(["subject", "overall"])]
    parts = [
        f"{g} {100 * a:.1f} % (n {n})"
        for g, a, n in zip(rows["group"], rows["accuracy"], rows["n"], strict=True)
    ]
    return "classification accuracy vs observed labels: " + ", ".join(parts[1:] + parts[:1])


class _Progress:
    """Progress of ``jumplab study`` on stderr: on a terminal a bar over the sessions, then one
    over the study stages; otherwise one line per session and one per study stage."""

    def __init__(self, quiet: bool):
        self.quiet, self.bar, self.lines = quiet, None, []
        self.tty = sys.stderr.isatty()

    def __enter__(self):
        return self

    def _bar(self, total: int, label: str):
        if self.bar is not None and self.bar.label != label:
            self.bar.__exit__(None, None, None)
            self.bar = None
        if self.bar is None:
            self.bar = click.progressbar(
                length=total,
                label=label,
                file=sys.stderr,
                item_show_func=lambda item: item,  # the unit or stage that just finished
            )
            self.bar.__enter__()
        return self.bar

    def session(self, result, done: int, total: int) -> None:
        """One session finished, or the study unit (its summary line, after its stages)."""
        from pipeline.runner import describe

        if self.quiet:
            return
        if not self.tty:
            click.echo(describe(result), err=True)
            return
        self.lines.append(describe(result))
        if result.unit != "study":
            self._bar(total, "sessions").update(1, result.unit)

    def stage(self, outcome, done: int, total: int) -> None:
        """One study stage finished (ran, cached, skipped or failed)."""
        if self.quiet:
            return
        extra = f" ({outcome.seconds:.1f} s)" if outcome.status == "ran" else ""
        reason = f": {outcome.reason}" if outcome.reason else ""
        line = f"study: {outcome.stage} {outcome.status}{extra}{reason} [{done}/{total}]"
        if not self.tty:
            click.echo(line, err=True)
            return
        self.lines.append(line)
        self._bar(total, "study stages").update(1, f"{outcome.stage} {outcome.status}")

    def __exit__(self, *exc) -> None:
        if self.bar is not None:
            self.bar.__exit__(*exc)
        for line in self.lines:
            click.echo(line, err=True)
