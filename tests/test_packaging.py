"""Packaging: an installed jumplab (not only an editable checkout) carries its data files."""

import tomllib
from fnmatch import fnmatchcase
from pathlib import Path, PurePosixPath

import pipeline

ROOT = Path(__file__).resolve().parents[1]


def glob_matches(rel: PurePosixPath, pattern: str) -> bool:
    """setuptools' package-data glob: each "*" stays within one path component."""
    parts = PurePosixPath(pattern).parts
    return len(parts) == len(rel.parts) and all(map(fnmatchcase, rel.parts, parts))


def test_every_schema_and_data_file_is_package_data():
    patterns = tomllib.loads((ROOT / "pyproject.toml").read_text("utf-8"))["tool"]["setuptools"][
        "package-data"
    ]["pipeline"]
    package = Path(pipeline.__file__).parent
    files = [p for p in package.rglob("*") if p.is_file() and p.suffix not in (".py", ".pyc")]
    files = [p for p in files if "__pycache__" not in p.parts]
    schemas = [p for p in files if pipeline.SCHEMA_DIR in p.parents]
    assert len(schemas) >= 20  # manifests, MCAP messages, tables, Foxglove channels
    for path in files:
        rel = PurePosixPath(path.relative_to(package).as_posix())
        assert any(glob_matches(rel, pattern) for pattern in patterns), rel
