"""``jumplab export-c3d``: a processed session as a C3D file (Visual3D, Mokka, Nexus, OpenSim)."""

from __future__ import annotations

from pathlib import Path

import click

from cli.options import out_file_option, session_out_argument


@click.command("export-c3d")
@session_out_argument
@out_file_option(".c3d")
def export_c3d(session_out: Path, out_path: Path) -> None:
    """Write SESSION_OUT (a session's output folder, OUT/<subject>/<session>, from
    `jumplab run`) as C3D: the Kinect joints as points (mm), the insoles as analogs, one force
    platform per foot and the takeoffs and touchdowns as events (pipeline/export_c3d.py).
    """
    from pipeline.export_c3d import export_session_c3d, load_c3d_inputs

    counts = export_session_c3d(out_path, **load_c3d_inputs(session_out))
    summary = ", ".join(f"{n} {what}" for what, n in counts.items())
    click.echo(f"wrote {out_path} ({summary})")
