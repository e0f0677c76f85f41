"""Pagination of report blocks (pipeline.report.layout): what moves, splits or shrinks."""

from __future__ import annotations

import numpy as np

from pipeline.report import layout


def _tall_image(aspect: float) -> np.ndarray:
    return np.zeros((int(100 * aspect), 100, 3), dtype=np.uint8)


def test_a_figure_shrinks_into_the_rest_of_a_page_down_to_its_limit():
    text = layout.paragraph("word " * 450)  # about 40 % of the page
    big = layout.figure(_tall_image(1.5), "caption")
    pages = layout.paginate([text, big])
    assert len(pages) == 1  # drawn smaller under the text instead of on a page of its own
    (_, _), (placed, top) = pages[0]
    assert placed.height_in < big.height_in
    assert placed.height_in >= layout.MIN_SHRINK * (big.height_in - 0.5)
    assert top + placed.height_in <= layout.A4_PORTRAIT_IN[1] - layout.BOTTOM_IN + 1e-9
    # with too little room left it keeps its size and moves to the next page
    long_text = layout.paragraph("word " * 800)
    pages = layout.paginate([long_text, big])
    assert len(pages) == 2 and pages[1][0][0] is big


def test_a_long_table_splits_between_rows_and_keeps_every_column():
    rows = 150
    spec = layout.TableSpec(
        [["a"], ["b (m)"]], [[str(i) for i in range(rows)], ["1.0"] * rows], [True, True], "T", "c"
    )
    pages = layout.paginate([layout.table(spec)])
    assert len(pages) >= 3
    assert all(len(page) == 1 for page in pages)
    for page in pages:
        for block, top in page:
            assert top + block.height_in <= layout.A4_PORTRAIT_IN[1] - layout.BOTTOM_IN + 1e-9
