"""Cache keys, stored results and provenance.

A stage's key is the SHA-256 of its name, the code version, the values of *its own*
parameters, and the keys of its upstream results (for a unit's first stage: the hashes of the
unit's input files). Re-running with nothing changed does no work; changing one parameter
reruns only the stages that read it and those downstream of them.

A finished stage folder holds the stage's own files, the stored result handed downstream
(:mod:`pipeline.engine.store`) and ``provenance.json`` (key, parameters, input keys, code
version, package versions, timing); the folder counts as a cached result only when its
provenance key matches.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import platform
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pipeline

PROVENANCE_FILE = "provenance.json"
_CODE_SUFFIXES = (".py", ".toml", ".json")


def file_sha256(path: str | Path) -> str:
    """SHA-256 (hex) of a file's bytes, read in 1 MiB chunks."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


@functools.cache
def code_version() -> str:
    """Package version + SHA-256 of every source and data file of ``pipeline`` and of the
    JSON Schemas.

    Whole-package, not per-module: a stage's result depends on every helper it calls, and a
    stale cache is worse than a rerun.
    """
    package = Path(pipeline.__file__).resolve().parent
    h = hashlib.sha256(pipeline.__version__.encode())
    for label, root in (("pipeline", package), ("schemas", pipeline.SCHEMA_DIR)):
        for path in sorted(root.rglob("*")):
            if path.suffix in _CODE_SUFFIXES and "__pycache__" not in path.parts:
                h.update(f"{label}/{path.relative_to(root)}".encode())
                h.update(path.read_bytes())
    return h.hexdigest()[:16]


def stage_key(stage_name: str, params: Mapping[str, Any], upstream: Mapping[str, str]) -> str:
    """The cache key of one stage run (24 hex digits)."""
    blob = json.dumps(
        {"stage": stage_name, "code": code_version(), "params": params, "up": upstream},
        sort_keys=True,
        default=str,
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:24]


@functools.cache
def package_versions() -> dict[str, str]:
    """Versions of Python, jumplab and the numerical libraries, for provenance."""
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version(), "jumplab": pipeline.__version__}
    for pkg in ("numpy", "scipy", "pandas", "scikit-learn", "numba", "matplotlib"):
        with contextlib.suppress(PackageNotFoundError):
            out[pkg] = version(pkg)
    return out


def stored_key(folder: Path) -> str | None:
    """The key in a finished stage folder's provenance, or None when there is none."""
    try:
        return json.loads((folder / PROVENANCE_FILE).read_text())["key"]
    except (OSError, ValueError, KeyError, TypeError):
        return None


def write_provenance(folder: Path, provenance: Mapping[str, Any]) -> None:
    """Write a (temporary) stage folder's provenance."""
    (folder / PROVENANCE_FILE).write_text(
        json.dumps(dict(provenance), indent=2, sort_keys=True, default=str)
    )
