"""Click arguments and options shared by several commands."""

from __future__ import annotations

from pathlib import Path

import click

session_out_argument = click.argument(
    "session_out",
    type=click.Path(exists=True, file_okay=False, path_type=Path),
)
"""SESSION_OUT: a session's output folder, OUT/<subject>/<session> (the exporters)."""


def out_file_option(suffix: str):
    """``--out FILE`` (parameter ``out_path``) of an exporter writing one ``suffix`` file."""
    return click.option(
        "--out",
        "out_path",
        required=True,
        type=click.Path(dir_okay=False, path_type=Path),
        help=f"The {suffix} file to write (replaced atomically if it exists).",
    )
