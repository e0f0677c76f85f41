"""Opening input files safely: the helpers every reader uses (and nothing format-specific).

Every reader opens its input through :func:`open_input` or :func:`read_input_bytes`:
read-only, gzip told by its magic bytes (not by the extension) and inflated, and every way a
path can be unusable (missing, a folder, unreadable, empty, corrupt gzip) turned into a
:class:`~pipeline.errors.JumplabError` naming the file. :func:`read_head` gives the first bytes
for telling the format (:mod:`pipeline.io.registry`). The text readers check their numbers
with :func:`first_implausible` and their time column (s) with :func:`check_text_time`.
"""

from __future__ import annotations

import gzip
import zlib
from pathlib import Path
from typing import IO

import numpy as np

from pipeline.errors import JumplabError

MAX_ABS_VALUE = 1e9
"""Largest magnitude a number in a text recording may have (any unit); beyond it, or infinite,
it is damage, not a measurement (:func:`first_implausible`)."""
MAX_SPAN_S = 86_400.0
"""Longest time span a recording may cover (s, one day); a longer one is a damaged time
column, refused before any stage allocates a grid for it (:func:`first_beyond_span`)."""
MAX_COORDINATE_M = 100.0
"""Largest distance of a tracked joint from the camera (m); the Kinect sees up to ~6 m."""
GZIP_MAGIC = b"\x1f\x8b"
MCAP_MAGIC = b"\x89MCAP"
"""The first bytes of an MCAP file (docs/formats.md "MCAP recordings")."""


def first_implausible(values: np.ndarray) -> tuple[int, int] | None:
    """(row, column) of the first entry of a 2-D array that is infinite or larger in magnitude
    than ``MAX_ABS_VALUE``; None if there is none (NaN, a missing value, is fine)."""
    bad = np.abs(np.where(np.isnan(values), 0.0, values)) > MAX_ABS_VALUE
    if not bad.any():
        return None
    r, c = np.argwhere(bad)[0]
    return int(r), int(c)


def strict_float(text: str) -> float:
    """``float(text)`` for ASCII decimal text only: Python's ``float`` also reads ``3_7_5`` as
    375 and non-ASCII digits, which no recording writes. Raises ValueError."""
    if "_" in text or not text.isascii():
        raise ValueError(text)
    return float(text)


def first_beyond_span(time: np.ndarray) -> int | None:
    """Index of the first time (s) more than ``MAX_SPAN_S`` after the first; None if none."""
    bad = np.flatnonzero(np.abs(time - time[0]) > MAX_SPAN_S) if len(time) else []
    return int(bad[0]) if len(bad) else None


def first_not_increasing(values: np.ndarray) -> int | None:
    """Index of the first entry of a 1-D array not greater than the one before it; None when
    every entry is (a NaN compares as neither)."""
    bad = np.flatnonzero(np.diff(values) <= 0)
    return int(bad[0]) + 1 if len(bad) else None


def check_text_time(time: np.ndarray, path: Path, first_line: int) -> None:
    """Raise a located :class:`JumplabError` unless ``time`` (s) is filled, increasing and
    spans at most ``MAX_SPAN_S``.

    ``first_line`` is the file line number of ``time[0]``; rows follow one per line.
    """
    if np.isnan(time).any():
        r = int(np.flatnonzero(np.isnan(time))[0])
        raise JumplabError("empty time", path=path, where=f"line {first_line + r}")
    r = first_not_increasing(time)
    if r is not None:
        what = "repeats" if time[r] == time[r - 1] else "goes back"
        raise JumplabError(
            f"time {what} ({time[r - 1]:g} -> {time[r]:g} s): expected increasing times",
            path=path,
            where=f"line {first_line + r}",
        )
    r = first_beyond_span(time)
    if r is not None:
        raise JumplabError(
            f"time {time[r]:g} s is {time[r] - time[0]:.3g} s after the first row: expected a "
            f"recording shorter than {MAX_SPAN_S:g} s (a damaged time column?)",
            path=path,
            where=f"line {first_line + r}",
        )


def check_input_file(path: str | Path) -> Path:
    """Return ``path`` as a Path after checking it is an existing, non-empty regular file."""
    path = Path(path)
    if not path.exists():
        raise JumplabError("no such file", path=path)
    if path.is_dir():
        raise JumplabError("is a folder, expected a file", path=path)
    if not path.is_file():  # a FIFO, a device (/dev/zero), a socket
        raise JumplabError("not a regular file", path=path)
    if path.stat().st_size == 0:
        raise JumplabError("the file is empty", path=path)
    return path


def open_input(path: str | Path, *, decompress: bool = True) -> IO[bytes]:
    """Open an input file read-only in binary mode; transparently gunzip when it starts with
    the gzip magic bytes (and ``decompress``)."""
    path = check_input_file(path)
    try:
        fh = open(path, "rb")  # noqa: SIM115 - returned to the caller, who closes it
    except PermissionError:
        raise JumplabError("permission denied: cannot read the file", path=path) from None
    except OSError as err:
        raise JumplabError(f"cannot open the file ({err.strerror})", path=path) from None
    if decompress and fh.read(2) == GZIP_MAGIC:
        fh.seek(0)
        return gzip.GzipFile(fileobj=fh, mode="rb")
    fh.seek(0)
    return fh


def read_input_bytes(path: str | Path) -> bytes | bytearray:
    """The whole (decompressed) content of an input file.

    Gzip is inflated chunk by chunk into one growing buffer, so the peak memory stays near
    the uncompressed size (``GzipFile.read()`` would briefly hold it twice)."""
    with open_input(path, decompress=False) as fh:
        gz = fh.read(2) == GZIP_MAGIC
        fh.seek(0)
        data = _gunzip(fh, Path(path)) if gz else fh.read()
    if not data:
        raise JumplabError("the file is empty", path=path)
    return data


def _gunzip(fh: IO[bytes], path: Path) -> bytearray:
    out = bytearray()
    inflater = None
    try:
        while chunk := fh.read(1 << 20):
            while chunk:  # a gzip file may hold several members
                if inflater is None or inflater.eof:
                    inflater = zlib.decompressobj(wbits=31)
                out += inflater.decompress(chunk)
                chunk = inflater.unused_data if inflater.eof else b""
    except zlib.error as err:
        raise JumplabError(f"corrupt gzip data ({err})", path=path) from None
    if inflater is None or not inflater.eof:
        raise JumplabError("the gzip data ends early (truncated file?)", path=path)
    return out


def read_head(path: str | Path, size: int, *, inflate: bool) -> bytes:
    """The first ``size`` bytes of an input file (fewer if it is shorter); with ``inflate``,
    of its gunzipped content when it is gzip."""
    with open_input(path, decompress=inflate) as fh:
        try:
            return fh.read(size)
        except (OSError, EOFError) as err:
            if not inflate:
                raise
            raise JumplabError(f"corrupt gzip data ({err})", path=path) from None
