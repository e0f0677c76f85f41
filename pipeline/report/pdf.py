"""One PDF report per session or study: a summary page, data quality, then one section per
analysis (its figures with their captions, its tables), laid out by :mod:`pipeline.report.layout`.

Built with matplotlib's ``PdfPages`` on A4 portrait pages (no pyplot, so no global state). The
file is byte-stable: the same inputs give the same bytes (no creation date, fixed producer,
matplotlib's defaults rather than the user's ``matplotlibrc``, fonts embedded as Type 3 subsets:
the text can be searched and copied, and writing them is several times cheaper than TrueType
subsetting, which cost half the report's time). Written atomically (:mod:`pipeline.io.atomic`).

Page plan, in order:

1. summary page: the title, the ``cover`` items (study, subject, session, date...), the software
   version and the ``summary`` section (key numbers and small tables), nothing else;
2. data quality: each section of ``quality`` with its rows (label, value), split between rows
   over as many pages as it needs;
3. the ``sections``, each starting on a new page: heading, text, figures (each with its caption
   directly below, on the same page), tables (title and caption above, one header of human
   names with units, :func:`header`; never split by columns, split between rows with
   "(continued)"), then thumbnails of the QC images tiled into one picture per page.

Numbers are rounded by the unit suffix of their column name (:func:`format_value`). Every page
carries "title — page i of n".
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from pipeline import __version__
from pipeline.errors import JumplabError
from pipeline.io.atomic import atomic_open
from pipeline.report import layout
from pipeline.report.quality import quality_text

FIGURE_DPI = 150
TEXT_CELL_CHARS = 44
THUMBNAIL_STEP = 2
"""QC thumbnails keep every 2nd pixel of the sheet in each direction (1200 x 640 -> 600 x 320)."""

# unit suffix of a column name -> (unit shown in its header, decimals of its cells; None: 4
# significant digits); the longest matching suffix wins
UNITS_BY_SUFFIX: dict[str, tuple[str, int | None]] = {
    "_N_per_m": ("N/m", 0),
    "_Nm_per_rad": ("N·m/rad", 0),
    "_Ns_per_m": ("N·s/m", 0),
    "_Nms": ("N·m·s", 2),
    "_Nm": ("N·m", 1),
    "_N": ("N", 0),
    "_kPa": ("kPa", 1),
    "_mps2": ("m/s²", 2),
    "_mps": ("m/s", 2),
    "_radps": ("rad/s", 2),
    "_rad": ("rad", 3),
    "_deg": ("°", 1),
    "_m": ("m", 3),
    "_s": ("s", 3),
    "_Hz": ("Hz", 1),
    "_hz": ("Hz", None),  # filter cut-offs (6, 10, 20 Hz) as they are set
    "_kg": ("kg", 1),
    "_pct": ("%", 1),
}
DIMENSIONLESS_DECIMALS = {
    "r2": 3,
    "accuracy": 3,
    "balanced_accuracy": 3,
    "sensitivity": 3,
    "specificity": 3,
}


def format_value(column: str, value: Any) -> str:
    """Text for one table cell, rounded by the unit in the column name.

    Metres to the millimetre (3 decimals), seconds to the millisecond, N to 1 N, N·m to
    0.1 N·m, m/s to 1 cm/s, degrees to 0.1°, stiffness (N/m, N·m/rad) to units; ``r2`` and
    accuracies to 3 decimals; other numbers to 4 significant digits; missing values as "–";
    a value that rounds to zero shows no minus sign.
    """
    if value is None or (isinstance(value, float | np.floating) and np.isnan(value)):
        return "–"
    if isinstance(value, bool | np.bool_):
        return "yes" if value else "no"
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        matches = [s for s in UNITS_BY_SUFFIX if column.endswith(s)]
        decimals = UNITS_BY_SUFFIX[max(matches, key=len)][1] if matches else None
        if column in DIMENSIONLESS_DECIMALS:
            text = f"{value:.{DIMENSIONLESS_DECIMALS[column]}f}"
        elif decimals is not None:
            text = f"{value:.{decimals}f}"
        else:
            text = f"{value:.4g}"
        return text[1:] if text.startswith("-") and float(text) == 0 else text
    text = str(value)
    return text if len(text) <= TEXT_CELL_CHARS else text[: TEXT_CELL_CHARS - 1] + "…"


HEADER_WORDS = {"r2": "R²", "n": "n", "ci": "CI", "vx0": "vx0", "vy0": "vy0", "x0": "x0"}
HEADER_CHARS = 12


def header(column: str) -> list[str]:
    """The human header of a table column, wrapped in lines of about 12 characters: words of
    the name without its unit suffix, then the unit in brackets (``k2_ci_low_Nm_per_rad`` ->
    ``k2 CI low``, ``(N·m/rad)``; ``touchdown_s`` -> ``touchdown (s)``; ``r2`` -> ``R²``)."""
    matches = [s for s in UNITS_BY_SUFFIX if column.endswith(s) and len(column) > len(s)]
    suffix = max(matches, key=len) if matches else ""
    stem = column[: len(column) - len(suffix)] if suffix else column
    words = [HEADER_WORDS.get(w, w) for w in stem.split("_") if w]
    if suffix:
        words.append(f"({UNITS_BY_SUFFIX[suffix][0]})")
    lines: list[str] = []
    for word in words:
        if lines and len(lines[-1]) + 1 + len(word) <= HEADER_CHARS:
            lines[-1] += " " + word
        else:
            lines.append(word)
    return lines or [column]


@dataclass(frozen=True)
class Section:
    """One analysis of a report: its heading, a short text, label/value ``rows``, figures ``(png path or matplotlib
    Figure, caption)``, tables ``(title, DataFrame, caption)`` and QC thumbnails ``(png path,
    label)`` with one caption for all of them."""

    title: str
    text: str = ""
    rows: Sequence[tuple[str, str]] = ()
    figures: Sequence[tuple[Any, str]] = ()
    tables: Sequence[tuple[str, pd.DataFrame, str]] = ()
    thumbnails: Sequence[tuple[Any, str]] = ()
    thumbnail_caption: str = ""
    new_page: bool = False


def _image(source: Any) -> np.ndarray:
    """RGB array (uint8) of a PNG path or a matplotlib Figure (rendered at FIGURE_DPI).

    Transparency is composited onto white, so the PDF holds one plain image per figure. Bytes,
    not floats: a page of figures costs their pixels once, not a float copy of each.
    """
    from PIL import Image

    if isinstance(source, str | Path):
        path = Path(source)
        if not path.is_file():
            raise JumplabError("figure file not found", path=path)
        image = Image.open(path)
    else:
        buf = io.BytesIO()
        source.savefig(buf, format="png", dpi=FIGURE_DPI, metadata={"Software": None})
        buf.seek(0)
        image = Image.open(buf)
    image.load()
    if image.mode in ("RGBA", "LA", "P"):
        image = image.convert("RGBA")
        white = Image.new("RGB", image.size, (255, 255, 255))
        white.paste(image, mask=image.getchannel("A"))
        image = white
    return np.asarray(image.convert("RGB"))


def _table_spec(title: str, frame: pd.DataFrame, caption: str) -> layout.TableSpec:
    """The laid-out table; a text column holding one long value in every row (a model's
    description) is stated once after the caption instead of being shortened in each cell."""
    for c in list(frame.columns):
        text = pd.api.types.is_string_dtype(frame[c]) or frame[c].dtype == object
        values = frame[c].dropna().unique() if text else ()
        if len(frame) and len(values) == 1 and len(str(values[0])) > TEXT_CELL_CHARS:
            caption = f"{caption} {' '.join(header(str(c)))}: {values[0]}."
            frame = frame.drop(columns=c)
    numeric = [
        pd.api.types.is_numeric_dtype(frame[c].dtype) and not pd.api.types.is_bool_dtype(frame[c])
        for c in frame.columns
    ]
    columns = [[format_value(str(c), v) for v in frame[c].tolist()] for c in frame.columns]
    return layout.TableSpec(
        [header(str(c)) for c in frame.columns], columns, numeric, title, caption
    )


def _thumbnail(source: Any) -> np.ndarray:
    return _image(source)[::THUMBNAIL_STEP, ::THUMBNAIL_STEP]


def _section_blocks(section: Section) -> list[layout.Block]:
    blocks = [layout.page_break()] if section.new_page else []
    blocks.append(layout.heading(section.title))
    if section.text:
        blocks.append(layout.paragraph(section.text))
    if section.rows:
        blocks.append(layout.key_values([(k, quality_text(v)) for k, v in section.rows]))
    blocks += [layout.figure(_image(src), caption) for src, caption in section.figures]
    blocks += [layout.table(_table_spec(*t)) for t in section.tables]
    if section.thumbnails:
        images = [_thumbnail(src) for src, _ in section.thumbnails]
        labels = [label for _, label in section.thumbnails]
        blocks += layout.thumbnails(images, labels, section.thumbnail_caption)
    return blocks


def _cover_blocks(title: str, cover: Mapping[str, Any]) -> list[layout.Block]:
    items = {str(k): v for k, v in cover.items()}
    items.setdefault("software", f"jumplab {__version__}")
    return [
        layout.heading(title, pt=18.0),
        layout.key_values([(k, quality_text(v)) for k, v in items.items()], pt=10.0),
    ]


def _quality_blocks(quality: Mapping[str, Any]) -> list[layout.Block]:
    blocks = [layout.page_break(), layout.heading("Data quality")]
    for name, rows in quality.items():
        pairs = [(str(k), quality_text(v)) for k, v in dict(rows).items()]
        blocks.append(layout.key_values(pairs or [("nothing to report", "")], head=str(name)))
    if not quality:
        blocks.append(layout.paragraph("No data-quality information was recorded."))
    return blocks


def build_report(
    path: str | Path,
    *,
    title: str,
    cover: Mapping[str, Any],
    quality: Mapping[str, Mapping[str, Any]],
    summary: Section | None = None,
    sections: Sequence[Section] = (),
) -> Path:
    """Write the PDF report to ``path`` (atomically) and return it.

    Parameters
    ----------
    path
        Output ``.pdf`` file.
    title
        Report title, on the summary page and in every page footer.
    cover
        Items at the top of the summary page in display order, e.g. ``{"study": ...,
        "subject": "S1", "session": ..., "recorded": "2026-05-04"}``; ``software``
        (``jumplab <version>``) is added unless given.
    quality
        Data-quality sections, each a mapping of row label to value, e.g.
        ``{"Kinect": {"frames without body": "12 (0.4 %)"}, "Skipped stages": {...}}``.
    summary
        The rest of the summary page (its ``title`` is the heading under the cover items).
    sections
        The analyses, in order (:class:`Section`).
    """
    import matplotlib
    from matplotlib.backends.backend_pdf import PdfPages
    from matplotlib.figure import Figure

    blocks = _cover_blocks(title, cover)
    if summary is not None:
        blocks += _section_blocks(Section(**{**summary.__dict__, "new_page": False}))
    blocks += _quality_blocks(quality)
    for section in sections:
        blocks += _section_blocks(section)
    metadata = {
        "Title": title,
        "Creator": f"jumplab {__version__}",
        "Producer": "jumplab",
        "CreationDate": None,
        "ModDate": None,
    }
    path = Path(path)
    with matplotlib.rc_context():
        matplotlib.rcdefaults()
        matplotlib.rcParams.update({"pdf.fonttype": 3, "font.family": "DejaVu Sans"})
        pages = layout.paginate(blocks)
        with atomic_open(path, "wb") as fh, PdfPages(fh, metadata=metadata) as pdf:
            for number, placed in enumerate(pages, start=1):
                fig = Figure(figsize=layout.A4_PORTRAIT_IN)
                for block, top_in in placed:
                    block.draw(fig, top_in)
                fig.text(
                    0.5, 0.025, f"{title} — page {number} of {len(pages)}", ha="center", size=8
                )
                pdf.savefig(fig)
    return path
