"""``jumplab export-opensim``: a processed session as OpenSim files (markers, GRF, model, IK and
ID setups), and with ``--run`` OpenSim's inverse kinematics and dynamics on them."""

from __future__ import annotations

from pathlib import Path

import click

from cli.options import session_out_argument


@click.command("export-opensim")
@session_out_argument
@click.option(
    "--out",
    "out_dir",
    required=True,
    type=click.Path(file_okay=False, path_type=Path),
    help="Folder for the OpenSim files (created; files of the same name are replaced).",
)
@click.option(
    "--cutoff-hz",
    type=click.FloatRange(min=0.0, max=50.0, max_open=True),
    default=None,
    help="Low-pass of kinematics and forces alike (-3 dB, Hz, under 50 Hz, the 100 Hz grid's "
    "Nyquist; 0 = none). "
    "[default: the torque stage's]",
)
@click.option(
    "--run",
    "run_tools",
    is_flag=True,
    help="Run OpenSim's inverse kinematics and inverse dynamics (needs jumplab[opensim]).",
)
def export_opensim(session_out: Path, out_dir: Path, cutoff_hz: float | None, run_tools: bool):
    """Write SESSION_OUT (a session's output folder, OUT/<subject>/<session>, from
    `jumplab run`) for OpenSim: a TRC of the joint centres, a GRF .mot per foot with its
    ExternalLoads, a sagittal leg model from the Hanavan segments and the IK and ID setups
    (pipeline/opensim_export.py).
    """
    from pipeline.export_mcap import session_results
    from pipeline.opensim_export import export_opensim as write_files
    from pipeline.opensim_export import run_opensim, session_trial, torque_parameters

    results = session_results(session_out, ("ingest", "align", "com", "sync"))
    params = torque_parameters(session_out)
    trial = session_trial(results, params=params, cutoff_hz=cutoff_hz)
    files = write_files(trial, out_dir)
    if run_tools:
        files |= run_opensim(files)
    names = ", ".join(p.name for p in files.values())
    click.echo(f"wrote {out_dir}: {names} (low-pass {trial.cutoff_hz:g} Hz)")
