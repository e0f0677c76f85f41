"""``jumplab validate PATH``: list every problem of a study, session folder or data file."""

from __future__ import annotations

import click


@click.command("validate")
@click.argument("path", type=click.Path(dir_okay=True))
def validate_command(path: str) -> None:
    """Check PATH (a study.toml, a session folder, a subject.json or one data file).

    Prints every problem found, one line each, and exits with status 0 if there is none,
    2 otherwise. What the readers tolerate (missing samples, empty fields) is printed after
    the problems as "warning: ..." lines and does not change the status.
    """
    from pipeline.validate import validate_path

    warnings: list[str] = []
    problems = validate_path(path, warnings=warnings)
    for problem in problems:
        click.echo(problem)
    for warning in warnings:
        click.echo(f"warning: {warning}")
    if problems:
        click.echo(f"{len(problems)} problem(s) found in {path}.", err=True)
        raise SystemExit(2)
    click.echo(f"{path}: no problems found.")
