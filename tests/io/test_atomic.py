"""Atomic outputs: all-or-nothing replacement, ordinary file permissions, figures as PNG."""

import io
import os

import numpy as np
import pytest
from PIL import Image

from pipeline.io.atomic import FIGURE_DPI, atomic_open, png, save_figure, write_text


def test_failed_write_leaves_previous_file(tmp_path):
    target = tmp_path / "a.csv"
    write_text(target, "old\n")
    with pytest.raises(RuntimeError):
        with atomic_open(target) as fh:
            fh.write("new, half")
            raise RuntimeError("killed")
    assert target.read_text() == "old\n"
    assert os.listdir(tmp_path) == ["a.csv"]


def test_permissions_follow_umask(tmp_path):
    old = os.umask(0o022)
    try:
        path = write_text(tmp_path / "b.txt", "x")
    finally:
        os.umask(old)
    assert (path.stat().st_mode & 0o777) == 0o644


def test_png_holds_the_pixels_and_their_density():
    rgb = np.random.default_rng(0).integers(0, 256, (7, 5, 3), dtype=np.uint8)
    image = Image.open(io.BytesIO(png(rgb, 120)))
    assert image.mode == "RGB" and np.array_equal(np.asarray(image), rgb)
    assert image.info["dpi"] == pytest.approx((120, 120), abs=0.02)


def test_a_figure_is_saved_as_its_canvas_draws_it(tmp_path):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(2.0, 1.5))
    fig.add_subplot().plot([0, 1], [1, 0])
    path = save_figure(tmp_path / "f.png", fig)
    drawn = np.asarray(fig.canvas.buffer_rgba())
    image = Image.open(path)
    assert image.size == (2 * FIGURE_DPI, int(1.5 * FIGURE_DPI)) and image.mode == "RGB"
    assert np.array_equal(np.asarray(image), drawn[:, :, :3]) and (drawn[:, :, 3] == 255).all()
