"""``jumplab export-mcap``: a processed session as an MCAP file to replay in Foxglove."""

from __future__ import annotations

from pathlib import Path

import click

from cli.options import out_file_option, session_out_argument


@click.command("export-mcap")
@session_out_argument
@out_file_option(".mcap")
def export_mcap(session_out: Path, out_path: Path) -> None:
    """Write a processed session as MCAP for Foxglove.

    SESSION_OUT is a session's output folder, OUT/<subject>/<session>, from `jumplab run` or
    `jumplab study`. Skeleton, CoM, insole forces and CoP, belt speed and jump events
    as Foxglove JSON channels (see pipeline/export_mcap.py for the topics).
    """
    from pipeline.export_mcap import export_session_mcap, load_session_outputs

    inputs = load_session_outputs(session_out)
    counts = export_session_mcap(out_path, **inputs)
    summary = ", ".join(f"{topic} {n}" for topic, n in counts.items())
    click.echo(f"wrote {out_path} ({summary} messages)")
