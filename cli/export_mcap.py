"""``jumplab export-mcap``: a processed session as an MCAP file to replay in Foxglove."""

from __future__ import annotations

from pathlib import Path

import click


@click.command("export-mcap")
@click.argument(
    "session_out",
    type=click.Path(exists=True, file_okay=False, path_type=Path),
)
@click.option(
    "--out",
    "out_path",
    required=True,
    type=click.Path(dir_okay=False, path_type=Path),
    help="The .mcap file to write (replaced atomically if it exists).",
)
def export_mcap(session_out: Path, out_path: Path) -> None:
    """Write a processed session as MCAP for Foxglove.

    SESSION_OUT is a session's output folder, OUT/<subject>/<session>, from `jumplab run` or
    `jumplab study`. Skeleton, CoM, insole forces and CoP, belt speed and jump events
    as Foxglove JSON channels (see pipeline/export_mcap.py for the topics).
    """
    from pipeline.errors import JumplabError
    from pipeline.export_mcap import export_session_mcap, load_session_outputs
    from pipeline.stages import BY_NAME

    first = BY_NAME["ingest"].folder  # every session's output folder has it
    found = [*session_out.glob(f"*/*/{first}"), *session_out.glob(f"*/{first}")]
    sessions = sorted(p.parent for p in found)
    if sessions:  # a study's (or a subject's) output folder
        raise JumplabError(
            f"is not a session's output folder; pass OUT/<subject>/<session>, e.g. {sessions[0]}",
            path=session_out,
        )
    inputs = load_session_outputs(session_out)
    counts = export_session_mcap(out_path, **inputs)
    summary = ", ".join(f"{topic} {n}" for topic, n in counts.items())
    click.echo(f"wrote {out_path} ({summary} messages)")
