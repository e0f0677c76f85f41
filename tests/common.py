"""Plain helpers shared by the tests (fixtures are in conftest.py): repository paths, the CLI,
file-tree hashes, and where a stage's outputs are."""

from __future__ import annotations

import hashlib
from pathlib import Path

from click.testing import CliRunner, Result

ROOT = Path(__file__).resolve().parents[1]
"""The repository."""
DATA = ROOT / "tests" / "data"
"""Real files written by other tools (each with its licence; see data/README.md)."""
SAMPLE = ROOT / "sample_data"
"""The committed sample study."""


def invoke(*args) -> Result:
    """Run the ``jumplab`` command in-process with ``args`` (paths allowed); click's result."""
    from cli.main import cli

    return CliRunner().invoke(cli, [str(a) for a in args])


def tree_hashes(folder: Path) -> dict[str, str]:
    """Relative path -> SHA-256 of every file under ``folder``."""
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(Path(folder).rglob("*"))
        if p.is_file()
    }


def stage_dir(unit_dir: Path, stage: str) -> Path:
    """The output folder of ``stage`` (by name) inside a unit's folder."""
    from pipeline.stages import BY_NAME

    return Path(unit_dir) / BY_NAME[stage].folder


def stage_result(unit_dir: Path, stage: str):
    """The stored result of ``stage`` in a unit's folder."""
    from pipeline.engine.store import read_result

    return read_result(stage_dir(unit_dir, stage))
