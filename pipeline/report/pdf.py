"""One PDF report per session or study: cover, data quality, figures, tables.

Built with matplotlib's ``PdfPages`` on A4 portrait pages (no pyplot, so no global state). The
file is byte-stable: the same inputs give the same bytes (no creation date, fixed producer,
matplotlib's defaults rather than the user's ``matplotlibrc``, fonts embedded as TrueType so
the text can be searched and copied). Written atomically (:mod:`pipeline.io.atomic`).

Page plan, in order:

1. cover: the title and the ``cover`` items (study, subject, session, date...) and the
   software version;
2. data quality: each section of ``quality`` with its rows (label, value); continued on more
   pages when longer than :data:`QUALITY_LINES_PER_PAGE` lines;
3. figures with their captions: a figure whose height/width is at most
   :data:`HALF_PAGE_ASPECT` is "wide" and shares its page with a following wide figure; every
   other figure gets a page of its own;
4. tables: cut into blocks of at most :data:`TABLE_ROWS_PER_PAGE` rows and
   :data:`TABLE_COLUMNS_PER_PAGE` columns; when columns must be split, the leading
   text/integer columns (the row identifiers, up to :data:`TABLE_KEY_COLUMNS`) are repeated
   in every block. Blocks go top-down onto pages of :data:`TABLE_PAGE_LINES` lines (a block
   takes its rows + 3 lines), in order: all column groups of the first rows, then the next
   rows. Numbers are rounded by the unit suffix of their column name (:func:`format_value`).

Every page carries "title — page i of n".
"""

from __future__ import annotations

import io
import textwrap
from collections.abc import Mapping, Sequence
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from pipeline import __version__
from pipeline.errors import JumplabError
from pipeline.io.atomic import atomic_open

A4_PORTRAIT_IN = (8.27, 11.69)
QUALITY_LINES_PER_PAGE = 46
MAX_REJECTED_ROWS = 10
HALF_PAGE_ASPECT = 0.62
TABLE_ROWS_PER_PAGE = 32
TABLE_PAGE_LINES = TABLE_ROWS_PER_PAGE + 3
"""Table page grid: a block takes a two-line header, its rows and one blank line."""
TABLE_COLUMNS_PER_PAGE = 9
TABLE_KEY_COLUMNS = 4
FIGURE_DPI = 150
TEXT_CELL_CHARS = 28

# decimals by unit suffix of a column name (the longest matching suffix wins)
DECIMALS_BY_SUFFIX = {
    "_N_per_m": 0,
    "_Nm_per_rad": 0,
    "_Ns_per_m": 0,
    "_Nms": 2,
    "_Nm": 1,
    "_N": 0,
    "_kPa": 1,
    "_mps2": 2,
    "_mps": 2,
    "_radps": 2,
    "_rad": 3,
    "_deg": 1,
    "_m": 3,
    "_s": 3,
    "_Hz": 1,
    "_kg": 1,
    "_pct": 1,
}
DIMENSIONLESS_DECIMALS = {"r2": 3, "accuracy": 3, "balanced_accuracy": 3}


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
        matches = [s for s in DECIMALS_BY_SUFFIX if column.endswith(s)]
        if column in DIMENSIONLESS_DECIMALS:
            text = f"{value:.{DIMENSIONLESS_DECIMALS[column]}f}"
        elif matches:
            text = f"{value:.{DECIMALS_BY_SUFFIX[max(matches, key=len)]}f}"
        else:
            text = f"{value:.4g}"
        return text[1:] if text.startswith("-") and float(text) == 0 else text
    text = str(value)
    return text if len(text) <= TEXT_CELL_CHARS else text[: TEXT_CELL_CHARS - 1] + "…"


def _quality_text(value: Any) -> str:
    if isinstance(value, float | np.floating):
        return "–" if np.isnan(value) else f"{value:.4g}"
    return str(value)


def _pct(share: float) -> str:
    return f"{100.0 * share:.1f} %"


def quality_sections(
    *,
    jump_detection: Mapping[str, Any] | None = None,
    kinect: Mapping[str, Any] | None = None,
    com: Mapping[str, Any] | None = None,
    lab_frame: Mapping[str, Any] | None = None,
    sync: Mapping[str, Any] | None = None,
    skipped: Mapping[str, str] | None = None,
    recordings: Mapping[str, Sequence[str]] | None = None,
) -> dict[str, dict[str, str]]:
    """The ``quality`` argument of :func:`build_report` from the stages' plain summaries.

    Parameters (each optional; a missing one gives no section, except ``skipped``)
    ----------
    jump_detection
        The events stage's result: ``jumps`` (the jumps found), ``rejected``
        (:class:`pipeline.events.RejectedFlight`, the low-force intervals not counted as jumps;
        the first ``MAX_REJECTED_ROWS`` are listed) and optionally ``body_weight``
        (:class:`pipeline.jump_measures.BodyWeight`: value, source and the quiet standing it
        was taken from, or why there is none).
    kinect
        The Kinect series' ``info`` (:func:`pipeline.io.kinect.read_kinect_json`): ``frames``,
        ``frames_without_body``, ``frame_id_gaps``, ``body_ids``, ``chosen_body_id``,
        ``warnings``.
    com
        The com stage's ``info["quality"]``: shares (0-1) ``missing_share``,
        ``low_confidence_share``, ``filled_share``, ``gap_share``; ``longest_gap_s``;
        ``duplicate_frames``.
    lab_frame
        ``LabFrame.as_dict()`` of the align stage: ``method``, ``tilt_residual_deg``,
        ``foot_height_m``.
    sync
        ``ClockSync.as_dict()`` of the sync stage: ``offset_s``, ``drift`` (dimensionless),
        ``confidence``, ``method``, ``peak_correlation``, ``windows_used``.
    skipped
        Stage name -> the reason it was skipped; "none" when empty.
    recordings
        Stream name (``"insoles"``, ``"treadmill"``) -> its ``info["warnings"]``, including
        those the stages added (e.g. the sync stage's coverage and body-weight checks).
    """
    out: dict[str, dict[str, str]] = {}
    if jump_detection is not None:
        rejected = list(jump_detection["rejected"])
        rows = {
            "jumps found": str(len(jump_detection["jumps"])),
            "low-force intervals not counted": str(len(rejected)),
        }
        bw = jump_detection.get("body_weight")
        if bw is not None:
            value = "unknown" if bw.value_N is None else f"{bw.value_N:.0f} N"
            rows["body weight"] = f"{value} ({bw.source}): {bw.note}"
        for r in rejected[:MAX_REJECTED_ROWS]:
            rows[f"not counted at {r.start_s:.2f} s"] = f"{1000 * r.duration_s:.0f} ms, {r.reason}"
        if len(rejected) > MAX_REJECTED_ROWS:
            rows["not counted, further"] = f"{len(rejected) - MAX_REJECTED_ROWS} (events stage CSV)"
        out["Jump detection"] = rows
    if kinect is not None:
        rows = {}
        if "frames" in kinect:
            frames = int(kinect["frames"])
            missing = int(kinect.get("frames_without_body", 0))
            share = missing / frames if frames else 0.0
            rows["body frames"] = str(frames)
            rows["frames without a body"] = f"{missing} ({_pct(share)})"
        if "frame_id_gaps" in kinect:
            rows["dropped captures (frame id gaps)"] = str(kinect["frame_id_gaps"])
        if kinect.get("body_ids"):
            ids = ", ".join(str(i) for i in kinect["body_ids"])
            rows["body ids seen"] = f"{ids} (chosen: {kinect.get('chosen_body_id')})"
        for k, warning in enumerate(kinect.get("warnings", []), start=1):
            rows[f"warning {k}"] = str(warning)
        out["Kinect body tracking"] = rows
    if com is not None:
        labels = {
            "missing_share": "tracked joints missing",
            "low_confidence_share": "low-confidence joints",
            "filled_share": "samples filled (short gaps)",
            "gap_share": "samples in long gaps (NaN)",
        }
        rows = {label: _pct(com[key]) for key, label in labels.items() if key in com}
        if "longest_gap_s" in com:
            rows["longest gap"] = f"{com['longest_gap_s']:.3f} s"
        if "duplicate_frames" in com:
            rows["duplicate frames dropped"] = str(com["duplicate_frames"])
        out["Skeleton and CoM"] = rows
    if lab_frame is not None:
        rows = {"method": str(lab_frame.get("method", ""))}
        if "tilt_residual_deg" in lab_frame:
            rows["frame tilt residual"] = f"{lab_frame['tilt_residual_deg']:.2f}°"
        if "foot_height_m" in lab_frame:
            rows["foot height above the floor"] = f"{1000 * lab_frame['foot_height_m']:.0f} mm"
        out["Lab frame"] = rows
    if sync is not None:
        rows = {"method": str(sync.get("method", ""))}
        if "offset_s" in sync:
            rows["insole clock offset"] = f"{sync['offset_s']:+.3f} s"
        if "drift" in sync:
            rows["insole clock drift"] = f"{1e6 * sync['drift']:+.1f} ppm"
        if "confidence" in sync:
            rows["confidence"] = f"{sync['confidence']:.2f}"
        if "peak_correlation" in sync:
            rows["peak correlation"] = _quality_text(sync["peak_correlation"])
        if "windows_used" in sync:
            rows["windows used"] = str(sync["windows_used"])
        out["Clock synchronisation"] = rows
    rows = {
        f"{name} warning {k}": str(warning)
        for name, warnings in (recordings or {}).items()
        for k, warning in enumerate(warnings, start=1)
    }
    if rows:
        out["Recording warnings"] = rows
    out["Skipped stages"] = {str(k): str(v) for k, v in (skipped or {}).items()} or {
        "none": "every stage ran"
    }
    return out


def _image(source: Any) -> np.ndarray:
    """RGB array (floats 0-1) of a PNG path or a matplotlib Figure (rendered at FIGURE_DPI).

    Transparency is composited onto white, so the PDF holds one plain image per figure.
    """
    import matplotlib.image as mpimg

    if isinstance(source, str | Path):
        path = Path(source)
        if not path.is_file():
            raise JumplabError("figure file not found", path=path)
        image = mpimg.imread(path, format="png")
    else:
        buf = io.BytesIO()
        source.savefig(buf, format="png", dpi=FIGURE_DPI, metadata={"Software": None})
        buf.seek(0)
        image = mpimg.imread(buf, format="png")
    image = np.asarray(image, dtype=float)  # PNGs read as floats in [0, 1]
    if image.ndim == 2:
        image = np.repeat(image[:, :, None], 3, axis=2)
    if image.shape[2] == 4:
        alpha = image[:, :, 3:]
        image = image[:, :, :3] * alpha + (1.0 - alpha)
    return image


def _footer(fig, title: str, page: int, pages: int) -> None:
    fig.text(0.5, 0.025, f"{title} — page {page} of {pages}", ha="center", va="bottom", size=8)


def _draw_cover(fig, title: str, cover: Mapping[str, Any]) -> None:
    items = {str(k): v for k, v in cover.items()}
    items.setdefault("software", f"jumplab {__version__}")
    fig.text(0.5, 0.72, title, ha="center", va="center", size=22, weight="bold", wrap=True)
    y = 0.6
    for label, value in items.items():
        fig.text(0.3, y, f"{label}:", ha="right", va="top", size=12)
        fig.text(0.32, y, _quality_text(value), ha="left", va="top", size=12)
        y -= 0.035


def _quality_pages(quality: Mapping[str, Any]) -> list:
    lines: list[tuple[str, str, str]] = []  # (kind, left, right)
    for section, rows in quality.items():
        lines.append(("section", str(section), ""))
        if not rows:
            lines.append(("row", "nothing to report", ""))
        for label, value in dict(rows).items():
            wrapped = textwrap.wrap(_quality_text(value), 50) or [""]
            lines.append(("row", str(label), wrapped[0]))
            lines.extend(("row", "", more) for more in wrapped[1:])
        lines.append(("gap", "", ""))
    if not lines:
        lines = [("row", "no data-quality information was recorded", "")]
    chunks = [
        lines[i : i + QUALITY_LINES_PER_PAGE] for i in range(0, len(lines), QUALITY_LINES_PER_PAGE)
    ]
    return [
        partial(_draw_quality, lines=chunk, head="Data quality" + (" (continued)" if k else ""))
        for k, chunk in enumerate(chunks)
    ]


def _draw_quality(fig, lines: list[tuple[str, str, str]], head: str) -> None:
    fig.text(0.08, 0.94, head, ha="left", va="top", size=16, weight="bold")
    y = 0.89
    for kind, left, right in lines:
        if kind == "section":
            fig.text(0.08, y, left, ha="left", va="top", size=11, weight="bold")
        elif kind == "row":
            fig.text(0.11, y, left, ha="left", va="top", size=9)
            fig.text(0.5, y, right, ha="left", va="top", size=9)
        y -= 0.0175


def _place_image(fig, image: np.ndarray, caption: str, box: tuple[float, float, float, float]):
    """Draw ``image`` scaled into ``box`` (left, bottom, width, height in figure fractions)."""
    left, bottom, width, height = box
    caption_lines = textwrap.wrap(caption, 100) or [""]
    caption_h = 0.014 * len(caption_lines) + 0.01
    img_h_frac = height - caption_h
    fig_w, fig_h = A4_PORTRAIT_IN
    aspect = image.shape[0] / image.shape[1]  # height / width
    w_in = min(width * fig_w, img_h_frac * fig_h / aspect)
    h_in = w_in * aspect
    w, h = w_in / fig_w, h_in / fig_h
    top = bottom + height
    ax = fig.add_axes((left + (width - w) / 2, top - h, w, h))
    ax.imshow(image, interpolation="none")
    ax.set_axis_off()
    fig.text(0.5, top - h - 0.008, "\n".join(caption_lines), ha="center", va="top", size=8.5)


def _figure_pages(figures: Sequence[tuple[Any, str]]) -> list:
    loaded = [(_image(src), caption) for src, caption in figures]
    groups: list[list[tuple[np.ndarray, str]]] = []
    i = 0
    while i < len(loaded):
        wide = loaded[i][0].shape[0] / loaded[i][0].shape[1] <= HALF_PAGE_ASPECT
        nxt_wide = (
            i + 1 < len(loaded)
            and loaded[i + 1][0].shape[0] / loaded[i + 1][0].shape[1] <= HALF_PAGE_ASPECT
        )
        if wide and nxt_wide:
            groups.append([loaded[i], loaded[i + 1]])
            i += 2
        else:
            groups.append([loaded[i]])
            i += 1
    return [partial(_draw_figures, group=group) for group in groups]


def _draw_figures(fig, group: list[tuple[np.ndarray, str]]) -> None:
    if len(group) == 1:
        _place_image(fig, *group[0], box=(0.06, 0.07, 0.88, 0.88))
    else:
        _place_image(fig, *group[0], box=(0.06, 0.52, 0.88, 0.43))
        _place_image(fig, *group[1], box=(0.06, 0.07, 0.88, 0.43))


def _key_columns(frame: pd.DataFrame) -> list[str]:
    keys = []
    for col in frame.columns[:TABLE_KEY_COLUMNS]:
        dtype = frame[col].dtype
        if pd.api.types.is_float_dtype(dtype) or pd.api.types.is_bool_dtype(dtype):
            break
        keys.append(col)
    return keys


def _column_groups(frame: pd.DataFrame) -> list[list[str]]:
    cols = list(frame.columns)
    if len(cols) <= TABLE_COLUMNS_PER_PAGE:
        return [cols]
    keys = _key_columns(frame)
    rest = [c for c in cols if c not in keys]
    per = TABLE_COLUMNS_PER_PAGE - len(keys)
    return [keys + rest[i : i + per] for i in range(0, len(rest), per)]


def _header(name: str) -> str:
    """Column header wrapped at underscores into lines of at most 12 characters."""
    lines: list[str] = []
    for part in str(name).split("_"):
        if lines and len(lines[-1]) + 1 + len(part) <= 12:
            lines[-1] += "_" + part
        else:
            lines.append(part)
    return "\n".join(lines)


def _draw_table_blocks(fig, blocks: list[pd.DataFrame], head: str, caption: str) -> None:
    """Draw column blocks top-down; each takes header + rows + gap lines of the page grid."""
    fig.text(0.06, 0.95, head, ha="left", va="top", size=14, weight="bold")
    ax = fig.add_axes((0.06, 0.16, 0.88, 0.76))
    ax.set_axis_off()
    line = 1.0 / TABLE_PAGE_LINES
    top = 1.0
    for block in blocks:
        if len(block) == 0:
            ax.text(0.5, top - line, "(no rows)", ha="center", va="top", size=10)
            top -= 3 * line
            continue
        cells = [
            [format_value(c, v) for c, v in zip(block.columns, row, strict=True)]
            for row in block.itertuples(index=False, name=None)
        ]
        height = (len(block) + 2) * line
        table = ax.table(
            cellText=cells,
            colLabels=[_header(c) for c in block.columns],
            cellLoc="center",
            bbox=(0.0, top - height, len(block.columns) / TABLE_COLUMNS_PER_PAGE, height),
        )
        table.auto_set_font_size(False)
        table.set_fontsize(7)
        for (row, _col), cell in table.get_celld().items():
            cell.set_height(2 * line if row == 0 else line)
        top -= height + line
    fig.text(0.06, 0.13, "\n".join(textwrap.wrap(caption, 105)), ha="left", va="top", size=8.5)


def _table_pages(tables: Sequence[tuple[str, pd.DataFrame, str]]) -> list:
    pages = []
    for title, frame, caption in tables:
        groups = _column_groups(frame)
        row_starts = range(0, max(len(frame), 1), TABLE_ROWS_PER_PAGE)
        # pack the blocks (row range x column group) onto pages in reading order
        packed: list[list[pd.DataFrame]] = []
        used = TABLE_PAGE_LINES
        for r0 in row_starts:
            for cols in groups:
                block = frame.iloc[r0 : r0 + TABLE_ROWS_PER_PAGE][cols]
                lines = max(len(block), 1) + 3
                if used + lines > TABLE_PAGE_LINES:
                    packed.append([])
                    used = 0
                packed[-1].append(block)
                used += lines
        for k, blocks in enumerate(packed):
            head = title if len(packed) == 1 else f"{title} (part {k + 1} of {len(packed)})"
            pages.append(partial(_draw_table_blocks, blocks=blocks, head=head, caption=caption))
    return pages


def build_report(
    path: str | Path,
    *,
    title: str,
    cover: Mapping[str, Any],
    quality: Mapping[str, Mapping[str, Any]],
    figures: Sequence[tuple[Any, str]] = (),
    tables: Sequence[tuple[str, pd.DataFrame, str]] = (),
) -> Path:
    """Write the PDF report to ``path`` (atomically) and return it.

    Parameters
    ----------
    path
        Output ``.pdf`` file.
    title
        Report title, on the cover and in every page footer.
    cover
        Cover items in display order, e.g. ``{"study": ..., "subject": "S1", "session": ...,
        "date": "2026-05-04"}``; ``software`` (``jumplab <version>``) is added unless given.
    quality
        Data-quality sections, each a mapping of row label to value, e.g.
        ``{"Kinect": {"frames without body": "12 (0.4 %)"}, "Sync": {"offset (s)": 0.112,
        "confidence": 0.93}, "Skipped stages": {"torque": "no insole file"}}``.
    figures
        ``(png_path_or_matplotlib_Figure, caption)`` pairs, shown in order.
    tables
        ``(title, DataFrame, caption)`` triples; numbers rounded by unit (:func:`format_value`).
    """
    import matplotlib
    from matplotlib.backends.backend_pdf import PdfPages
    from matplotlib.figure import Figure

    pages = [
        partial(_draw_cover, title=title, cover=cover),
        *_quality_pages(quality),
        *_figure_pages(figures),
        *_table_pages(tables),
    ]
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
        matplotlib.rcParams.update({"pdf.fonttype": 42, "font.family": "DejaVu Sans"})
        with atomic_open(path, "wb") as fh, PdfPages(fh, metadata=metadata) as pdf:
            for number, draw in enumerate(pages, start=1):
                fig = Figure(figsize=A4_PORTRAIT_IN)
                draw(fig)
                _footer(fig, title, number, len(pages))
                pdf.savefig(fig)
    return path
