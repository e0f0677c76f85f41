"""Shared plotting helpers for the study figures: one style, labelled axes, mean ± SD bands.

Every study figure (stiffness, clusters, domains, control) is built with :func:`new_figure`
(A4-text-width sizes, fixed margins, 9-pt fonts), draws averages with :func:`band` and is
written with :func:`save` (atomic, via :func:`pipeline.io.atomic.save_figure`, then closed).
matplotlib is imported lazily with the Agg backend, so importing this module stays cheap and
nothing needs a display.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

A4_TEXT_WIDTH_IN = 7.0
"""Usable width of an A4 page with 2.5 cm margins (inches)."""

STYLE = {
    "font.size": 9,
    "axes.titlesize": 9,
    "axes.labelsize": 9,
    "legend.fontsize": 8,
    "xtick.labelsize": 8,
    "ytick.labelsize": 8,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "lines.linewidth": 1.4,
}
"""matplotlib rcParams of every figure (over matplotlib's defaults)."""


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend (imported on first use)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


MARGINS_IN = {"left": 0.75, "right": 0.15, "bottom": 0.5, "top": 0.3, "wspace": 0.8, "hspace": 0.55}
"""Default margins of :func:`new_figure` (inches): room for 8-pt tick labels of up to six
characters and a 9-pt axis label on the left and below, an axes title on top; ``wspace`` and
``hspace`` are the gaps between the axes."""


def new_figure(
    nrows: int = 1,
    ncols: int = 1,
    *,
    height_in: float | None = None,
    margins_in: dict[str, float] | None = None,
    **kwargs,
):
    """A figure at A4 text width (7 in) with the shared style and fixed margins.

    Margins are fixed, not measured: a layout engine measuring every text costs more than
    drawing the figure.

    Parameters
    ----------
    nrows, ncols
        Subplot grid.
    height_in
        Figure height (inches); default 2.4 in per row.
    margins_in
        Margins and gaps (inches) that differ from :data:`MARGINS_IN` (e.g. ``{"top": 0.55}``
        for a suptitle above axes titles).
    **kwargs
        Passed to ``plt.subplots`` (e.g. ``sharex=True``).

    Returns
    -------
    (fig, axes)
        ``axes`` is always a 2-D array of shape (nrows, ncols).
    """
    plt = pyplot()
    plt.rcParams.update(STYLE)
    width, height = A4_TEXT_WIDTH_IN, 2.4 * nrows if height_in is None else height_in
    m = {**MARGINS_IN, **(margins_in or {})}
    axes_w = (width - m["left"] - m["right"] - (ncols - 1) * m["wspace"]) / ncols
    axes_h = (height - m["top"] - m["bottom"] - (nrows - 1) * m["hspace"]) / nrows
    grid = {
        "left": m["left"] / width,
        "right": 1 - m["right"] / width,
        "bottom": m["bottom"] / height,
        "top": 1 - m["top"] / height,
        "wspace": m["wspace"] / axes_w,
        "hspace": m["hspace"] / axes_h,
    }
    fig, axes = plt.subplots(
        nrows, ncols, figsize=(width, height), gridspec_kw=grid, squeeze=False, **kwargs
    )
    return fig, axes


def mean_sd(curves: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean, SD (ddof 1) and count over the first axis, ignoring NaN, without warnings.

    Parameters
    ----------
    curves
        (n_curves, n_samples) array; NaN where a curve has no sample.

    Returns
    -------
    (mean, sd, count)
        Each (n_samples,); mean is NaN where no curve has a sample, sd where fewer than 2 do.
    """
    curves = np.asarray(curves, dtype=float)
    if curves.ndim == 1:
        curves = curves[None, :]
    finite = np.isfinite(curves)
    count = finite.sum(axis=0)
    total = np.where(finite, curves, 0.0).sum(axis=0)
    mean = np.full(curves.shape[1], np.nan)
    np.divide(total, count, out=mean, where=count > 0)
    dev2 = np.where(finite, (curves - np.where(count > 0, mean, 0.0)) ** 2, 0.0).sum(axis=0)
    sd = np.full(curves.shape[1], np.nan)
    np.divide(dev2, count - 1, out=sd, where=count > 1)
    return mean, np.sqrt(sd), count


def band(ax, t, mean, sd, *, label: str, color: str, linestyle: str = "-", alpha: float = 0.2):
    """Draw a mean line with a shaded ± SD band on ``ax`` (no band where SD is NaN)."""
    ax.plot(t, mean, color=color, linestyle=linestyle, label=label)
    lower, upper = mean - sd, mean + sd
    ok = np.isfinite(lower) & np.isfinite(upper)
    ax.fill_between(t, lower, upper, where=ok, color=color, alpha=alpha, linewidth=0)


def label(ax, xlabel: str, ylabel: str, title: str | None = None) -> None:
    """Set axis labels (with units, e.g. ``"time after touchdown (s)"``) and an optional title."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)


def save(fig, path: str | Path) -> Path:
    """Write ``fig`` atomically (format from the suffix) and close it."""
    from pipeline.io.atomic import save_figure

    try:
        return save_figure(path, fig)
    finally:
        pyplot().close(fig)


def session_traces(insoles, com, jumps, *, title: str = ""):
    """The session at a glance (docs/model.md §13): total insole force (N) with the detected
    take-offs and touchdowns, and the CoM's height and forward position (m, lab frame), on
    the Kinect clock (s). ``insoles``: the synced insole series (``left_force_N``,
    ``right_force_N``) or None; ``com``: the com stage's series (``com_m``) or None;
    ``jumps``: the events stage's jumps (``takeoff_s``, ``touchdown_s``). Returns the figure."""
    rows = int(insoles is not None) + int(com is not None)
    fig, axes = new_figure(max(rows, 1), 1, height_in=2.3 * max(rows, 1), sharex=True)
    axes = list(axes[:, 0])
    if insoles is not None:
        ax = axes.pop(0)
        force = sum(  # NaN where a side has no sample: gaps show as gaps, not as flights
            np.asarray(insoles[f"{s}_force_N"], dtype=float)
            for s in ("left", "right")
            if f"{s}_force_N" in insoles
        )
        ax.plot(insoles.time, force, color="0.25", lw=0.8, label="total insole force")
        for name, attr, marker, color in (
            ("take-off", "takeoff_s", "v", "tab:blue"),
            ("touchdown", "touchdown_s", "^", "tab:red"),
        ):
            t = np.array([getattr(j, attr) for j in jumps], dtype=float)
            ax.plot(t, np.zeros_like(t), marker, color=color, ms=5, ls="none", label=name)
        label(ax, "time, Kinect clock (s)", "force (N)", title or None)
        ax.legend(loc="upper right", ncols=3, frameon=False)
    if com is not None:
        ax = axes.pop(0)
        xyz = np.asarray(com["com_m"], dtype=float)
        ax.plot(com.time, xyz[:, 1], color="goldenrod", label="CoM height y")
        ax.plot(com.time, xyz[:, 0], color="tab:purple", label="CoM forward x")
        for j in jumps:
            ax.axvline(j.touchdown_s, color="tab:red", lw=0.5, alpha=0.5)
        label(ax, "time, Kinect clock (s)", "CoM position (m)")
        ax.legend(loc="center right", ncols=2, frameon=False)
    return fig
