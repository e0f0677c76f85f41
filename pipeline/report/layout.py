"""Flow layout of the PDF reports: blocks placed top-down on A4 portrait pages.

A report is a list of blocks; :func:`paginate` puts them on pages in order, each below the
previous, and starts a new page when a block does not fit in what is left. Tables and
key-value lists are split between rows (their header, and a table's caption, repeated with
"continued"); a figure that does not fit is drawn down to :data:`MIN_SHRINK` of its height
before it moves to the next page; a figure and its caption are one block, so a caption is
always on its figure's page, directly under it; a heading stays with the block after it. Columns of a table are never
split: the font shrinks (down to :data:`MIN_TABLE_PT`) until every column fits the text width,
and long text cells are shortened. Text widths are estimated from character counts
(:data:`CHAR_EM`), so no text is measured and each table column is one text artist: drawing
costs a few artists per table, not one per cell.
"""

from __future__ import annotations

import textwrap
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from matplotlib.artist import Artist
from matplotlib.lines import Line2D
from matplotlib.transforms import Affine2D, Bbox

A4_PORTRAIT_IN = (8.27, 11.69)
LEFT_IN, RIGHT_IN = 0.7, 0.7
TOP_IN, BOTTOM_IN = 0.6, 0.6
TEXT_WIDTH_IN = A4_PORTRAIT_IN[0] - LEFT_IN - RIGHT_IN
BODY_HEIGHT_IN = A4_PORTRAIT_IN[1] - TOP_IN - BOTTOM_IN
CHAR_EM = 0.62
"""Estimated width of a character in ems (DejaVu Sans digits are 0.636 em, most letters less)."""
LINE_EM = 1.35
"""Line pitch of body text and table rows, in ems."""
TABLE_PT, MIN_TABLE_PT = 8.0, 5.5
CAPTION_PT = 8.5
MAX_FIGURE_HEIGHT_IN = 0.62 * BODY_HEIGHT_IN
MIN_SHRINK = 0.75
"""A figure that does not fit what is left of a page is drawn down to 75 % of its height there
rather than leaving the rest of the page empty."""
GAP_IN = 0.12


def _line_in(pt: float) -> float:
    return LINE_EM * pt / 72.0


def _wrap(text: str, pt: float, width_in: float) -> list[str]:
    chars = max(int(width_in / (CHAR_EM * 0.92 * pt / 72.0)), 10)
    return [line for para in str(text).split("\n") for line in (textwrap.wrap(para, chars) or [""])]


@dataclass
class Block:
    """Something drawn on a page: its height (in) and how to draw it with its top at ``top_in``
    (inches from the page top). ``split(avail_in)`` returns (first part, rest) or None."""

    height_in: float
    draw: Callable
    split: Callable | None = None
    keep_with_next: bool = False
    page_break: bool = False
    shrink: Callable | None = None
    """``shrink(avail_in)``: the block drawn smaller to fit ``avail_in``, or None."""


def heading(text: str, pt: float = 13.0) -> Block:
    def draw(fig, top_in):
        _text(fig, LEFT_IN, top_in + 0.08, text, pt, weight="bold")

    return Block(_line_in(pt) + 0.14, draw, keep_with_next=True)


def paragraph(text: str, pt: float = 9.0) -> Block:
    lines = _wrap(text, pt, TEXT_WIDTH_IN)

    def draw(fig, top_in):
        _text(fig, LEFT_IN, top_in, "\n".join(lines), pt)

    return Block(len(lines) * _line_in(pt) + GAP_IN, draw)


def page_break() -> Block:
    return Block(0.0, lambda fig, top_in: None, page_break=True)


def key_values(rows: Sequence[tuple[str, str]], pt: float = 9.0, head: str = "") -> Block:
    """Label/value lines (values wrapped in the right 55 % of the text width)."""
    lines: list[tuple[str, str]] = []
    for label, value in rows:
        wrapped = _wrap(str(value), pt, 0.55 * TEXT_WIDTH_IN)
        lines += [(str(label), wrapped[0])] + [("", more) for more in wrapped[1:]]
    return _key_value_block(lines, pt, head)


def _key_value_block(lines, pt, head) -> Block:
    step = _line_in(pt)
    head_h = _line_in(pt + 1) if head else 0.0

    def draw(fig, top_in):
        if head:
            _text(fig, LEFT_IN, top_in, head, pt + 1, weight="bold")
        y = top_in + head_h
        _text(fig, LEFT_IN + 0.2, y, "\n".join(a for a, _ in lines), pt)
        _text(fig, LEFT_IN + 0.43 * TEXT_WIDTH_IN, y, "\n".join(b for _, b in lines), pt)

    def split(avail_in):
        n = int((avail_in - head_h - GAP_IN) // step)
        if n < 3 or n >= len(lines):
            return None
        more = f"{head} (continued)" if head else ""
        return _key_value_block(lines[:n], pt, head), _key_value_block(lines[n:], pt, more)

    return Block(head_h + len(lines) * step + GAP_IN, draw, split)


def figure(image: np.ndarray, caption: str, *, max_height_in: float = MAX_FIGURE_HEIGHT_IN):
    """An image (RGB array) at the text width (or less, to keep it under ``max_height_in``)
    with its caption directly below."""
    aspect = image.shape[0] / image.shape[1]
    w_in = min(TEXT_WIDTH_IN, max_height_in / aspect)
    h_in = w_in * aspect
    lines = _wrap(caption, CAPTION_PT, TEXT_WIDTH_IN)

    def draw(fig, top_in):
        W, H = A4_PORTRAIT_IN
        left = LEFT_IN + (TEXT_WIDTH_IN - w_in) / 2
        fig.add_artist(Picture(image, (left / W, 1 - (top_in + h_in) / H, w_in / W, h_in / H)))
        _text(fig, LEFT_IN, top_in + h_in + 0.06, "\n".join(lines), CAPTION_PT)

    extra_in = 0.06 + len(lines) * _line_in(CAPTION_PT) + 2 * GAP_IN

    def shrink(avail_in):
        fit_in = avail_in - extra_in - 1e-3
        if fit_in < MIN_SHRINK * h_in:
            return None
        smaller = figure(image, caption, max_height_in=fit_in)
        smaller.shrink = None  # once: a shrunk figure fits where it was shrunk for
        return smaller

    return Block(h_in + extra_in, draw, shrink=shrink)


class Picture(Artist):
    """An RGB image (uint8, rows top to bottom) filling ``rect`` (left, bottom, width, height;
    figure fraction), its pixels embedded as they are: what an Axes' ``imshow(image,
    interpolation="none")`` draws in a PDF (the same bytes), without making the Axes, which
    cost more than drawing the image. For renderers that take an image transform (PDF)."""

    def __init__(self, image: np.ndarray, rect: tuple[float, float, float, float]) -> None:
        super().__init__()
        self.image, self.rect = image, rect

    def draw(self, renderer) -> None:
        left, bottom, width, height = self.rect
        corners = [(left, bottom), (left + width, bottom + height)]
        (x0, y0), (x1, y1) = self.get_transform().transform(corners)
        gc = renderer.new_gc()
        gc.set_clip_rectangle(Bbox.from_extents(x0, y0, x1, y1))  # as an Axes clips its image
        gc.set_alpha(1.0)
        # draw_image takes row 0 as the bottom one: the transform turns the image upright
        flip = Affine2D.from_values(x1 - x0, 0, 0, y0 - y1, 0, y1 - y0)
        renderer.draw_image(gc, x0, y0, self.image, flip)
        gc.restore()


@dataclass
class TableSpec:
    """A table as laid out: headers (lines), cell texts by column, right-aligned columns."""

    headers: list[list[str]]
    columns: list[list[str]]
    numeric: list[bool]
    title: str
    caption: str
    widths_chars: list[int] = field(init=False)

    def __post_init__(self):
        self.widths_chars = [
            max([len(h) for h in head] + [len(c) for c in col] + [1])
            for head, col in zip(self.headers, self.columns, strict=True)
        ]

    @property
    def n_rows(self) -> int:
        return len(self.columns[0]) if self.columns else 0

    def font_pt(self) -> float:
        """The table's font size: :data:`TABLE_PT`, smaller when the columns need it."""
        ems = CHAR_EM * sum(self.widths_chars) + 1.2 * len(self.widths_chars)
        return float(
            np.clip(
                TABLE_PT * min(1.0, TEXT_WIDTH_IN * 72 / (ems * TABLE_PT)), MIN_TABLE_PT, TABLE_PT
            )
        )


def table(spec: TableSpec, *, continued: bool = False) -> Block:
    """A table block: title and caption above, header, rows; split between rows."""
    pt = spec.font_pt()
    row_h = _line_in(pt)
    title = spec.title + (" (continued)" if continued else "")
    cap_lines = [] if continued else _wrap(spec.caption, CAPTION_PT, TEXT_WIDTH_IN)
    head_lines = max((len(h) for h in spec.headers), default=1)
    top_h = _line_in(10.5) + len(cap_lines) * _line_in(CAPTION_PT) + 0.05
    head_h = head_lines * row_h + 0.06
    body_rows = max(spec.n_rows, 1)

    def draw(fig, top_in):
        W, H = A4_PORTRAIT_IN
        _text(fig, LEFT_IN, top_in, title, 10.5, weight="bold")
        if cap_lines:
            _text(fig, LEFT_IN, top_in + _line_in(10.5), "\n".join(cap_lines), CAPTION_PT)
        y0 = top_in + top_h
        ems = [CHAR_EM * w + 1.2 for w in spec.widths_chars]
        scale = min(1.0, TEXT_WIDTH_IN / (sum(ems) * pt / 72.0))
        widths = [e * pt / 72.0 * scale for e in ems]
        total = sum(widths)
        x = LEFT_IN
        for head, col, numeric, w in zip(
            spec.headers, spec.columns, spec.numeric, widths, strict=True
        ):
            anchor = x + w - 0.6 * pt / 72.0 if numeric else x + 0.3 * pt / 72.0
            ha = "right" if numeric else "left"
            pad = [""] * (head_lines - len(head))
            _text(fig, anchor, y0, "\n".join(pad + head), pt, ha=ha, weight="bold")
            body = "\n".join(col) if col else ("(no rows)" if x == LEFT_IN else "")
            _text(fig, anchor, y0 + head_h, body, pt, ha=ha)
            x += w
        for y in (y0 - 0.03, y0 + head_h - 0.04, y0 + head_h + body_rows * row_h + 0.01):
            fig.add_artist(
                Line2D([LEFT_IN / W, (LEFT_IN + total) / W], [1 - y / H] * 2, lw=0.6, color="0.2")
            )

    def split(avail_in):
        n = int((avail_in - top_h - head_h - 2 * GAP_IN) // row_h)
        if n < 4 or n >= spec.n_rows:
            return None
        first = TableSpec(
            spec.headers, [c[:n] for c in spec.columns], spec.numeric, spec.title, spec.caption
        )
        rest = TableSpec(
            spec.headers, [c[n:] for c in spec.columns], spec.numeric, spec.title, spec.caption
        )
        return table(first, continued=continued), table(rest, continued=True)

    return Block(top_h + head_h + body_rows * row_h + 2 * GAP_IN, draw, split)


def thumbnails(images: Sequence[np.ndarray], labels: Sequence[str], caption: str, cols: int = 3):
    """Small images tiled into one array (one image on the page), labels under each tile."""
    if not images:
        return []
    th, tw = images[0].shape[:2]
    blocks = []
    rows_per_block = 5
    for start in range(0, len(images), cols * rows_per_block):
        chunk = images[start : start + cols * rows_per_block]
        names = labels[start : start + cols * rows_per_block]
        rows = -(-len(chunk) // cols)
        pad = 6
        tile = np.full((rows * (th + pad), cols * (tw + pad), 3), 255, dtype=np.uint8)
        for k, img in enumerate(chunk):
            r, c = divmod(k, cols)
            tile[r * (th + pad) : r * (th + pad) + th, c * (tw + pad) : c * (tw + pad) + tw] = img[
                :th, :tw, :3
            ]
        text = f"{caption} Tiles left to right, top to bottom: {', '.join(names)}."
        blocks.append(figure(tile, text, max_height_in=0.8 * BODY_HEIGHT_IN))
    return blocks


def paginate(blocks: Sequence[Block]) -> list[list[tuple[Block, float]]]:
    """Blocks placed on pages: per page, (block, top in inches from the page top)."""
    pages: list[list[tuple[Block, float]]] = [[]]
    y = TOP_IN
    queue = list(blocks)
    while queue:
        block = queue.pop(0)
        if block.page_break:
            if pages[-1]:
                pages.append([])
                y = TOP_IN
            continue
        avail = A4_PORTRAIT_IN[1] - BOTTOM_IN - y
        need = block.height_in
        if block.keep_with_next and queue:
            nxt = queue[0]
            need += nxt.height_in if nxt.split is None else min(nxt.height_in, 1.5)
        if need > avail and pages[-1]:
            parts = block.split(avail) if block.split else None
            if parts is not None:
                queue[:0] = list(parts)
                continue
            smaller = block.shrink(avail) if block.shrink and not block.keep_with_next else None
            if smaller is not None:
                queue.insert(0, smaller)
                continue
            pages.append([])
            y = TOP_IN
            avail = BODY_HEIGHT_IN
        if block.height_in > avail and block.split:
            parts = block.split(avail)
            if parts is not None:
                queue[:0] = list(parts)
                continue
        pages[-1].append((block, y))
        y += block.height_in
    return [p for p in pages if p] or [[]]


def _text(fig, x_in, top_in, text, pt, **kw):
    W, H = A4_PORTRAIT_IN
    kw.setdefault("ha", "left")
    fig.text(x_in / W, 1 - top_in / H, text, va="top", size=pt, linespacing=LINE_EM, **kw)
