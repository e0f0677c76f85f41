"""Atomic outputs: write to a temporary name in the same folder, then rename.

A reader of the destination sees either the previous complete file or the new complete file,
never a partial one, even if the process is killed mid-write. A failure to write (a full
disk, a read-only folder) is a :class:`~pipeline.errors.JumplabError` naming the file and the
OS's reason, and leaves no temporary file.
"""

from __future__ import annotations

import contextlib
import os
import struct
import tempfile
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import IO


@contextlib.contextmanager
def atomic_open(path: str | Path, mode: str = "w", **kwargs) -> Iterator[IO]:
    """Open a temporary file beside ``path``; on clean exit fsync it and rename onto ``path``."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as err:
        raise _cannot_write(err, path) from None
    os.close(fd)
    os.chmod(tmp, 0o666 & ~current_umask())  # mkstemp makes 0600; outputs get ordinary permissions
    try:
        with open(tmp, mode, **kwargs) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as err:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        if err.filename not in (None, tmp, str(path)):
            raise  # not this file's write: the caller's problem
        raise _cannot_write(err, path) from None
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def _cannot_write(err: OSError, path: Path):
    from pipeline.errors import JumplabError

    return JumplabError(f"cannot write the file ({err.strerror or err})", path=path)


def current_umask() -> int:
    """The process umask (read by setting and restoring it)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8, ``\\n`` line ends) to ``path`` atomically."""
    with atomic_open(path, "w", encoding="utf-8", newline="\n") as fh:
        fh.write(text)
    return Path(path)


def write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically."""
    with atomic_open(path, "wb") as fh:
        fh.write(data)
    return Path(path)


def write_csv(path: str | Path, frame) -> Path:
    """Write a pandas DataFrame as CSV atomically, byte-reproducibly (no index, ``%.10g``)."""
    with atomic_open(path, "w", encoding="utf-8", newline="") as fh:
        frame.to_csv(fh, index=False, float_format="%.10g", lineterminator="\n")
    return Path(path)


FIGURE_DPI = 120
"""Pixel density of :func:`save_figure`: figure inches x 120 = pixels."""


def save_figure(path: str | Path, fig) -> Path:
    """Save a matplotlib figure atomically at :data:`FIGURE_DPI` (format from the suffix,
    metadata stripped). A PNG is drawn on the figure's Agg canvas and stored by :func:`png`
    (RGB: every figure is opaque). The figure keeps that dpi."""
    path = Path(path)
    fmt = path.suffix.lstrip(".") or "png"
    if fmt != "png":
        meta = {"CreationDate": None} if fmt == "pdf" else {}
        with atomic_open(path, "wb") as fh:
            fig.savefig(fh, format=fmt, metadata=meta, dpi=FIGURE_DPI)
        return path
    import cv2
    import numpy as np
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig.set_dpi(FIGURE_DPI)
    canvas = fig.canvas if isinstance(fig.canvas, FigureCanvasAgg) else FigureCanvasAgg(fig)
    canvas.draw()
    # alpha dropped by OpenCV: numpy's copy of three bytes in four costs more than the PNG
    rgb = cv2.cvtColor(np.asarray(canvas.buffer_rgba()), cv2.COLOR_RGBA2RGB)
    return write_bytes(path, png(rgb, FIGURE_DPI))


def png(rgb, dpi: float) -> bytes:
    """The PNG file of an RGB image (uint8 array, rows top to bottom) at ``dpi`` pixels per
    inch: its rows unfiltered, deflated at zlib level 3, and no other chunk.

    Figures are mostly flat colour: unfiltered rows at level 3 come out a little smaller than
    PIL's per-row filter choice at level 1, about three times quicker to write and twice as
    quick to read back (the sample study's 68 figures: 5.5 MB, 0.44 s vs 5.6 MB, 1.24 s).
    """
    import numpy as np

    height, width, _ = rgb.shape
    rows = np.zeros((height, 1 + 3 * width), dtype=np.uint8)  # each row: filter 0 (none), pixels
    rows[:, 1:] = rgb.reshape(height, 3 * width)
    per_metre = round(dpi / 0.0254)

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (
            struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
        )

    return b"".join(
        [
            b"\x89PNG\r\n\x1a\n",
            chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)),  # 8-bit RGB
            chunk(b"pHYs", struct.pack(">IIB", per_metre, per_metre, 1)),
            chunk(b"IDAT", zlib.compress(rows.tobytes(), 3)),
            chunk(b"IEND", b""),
        ]
    )
