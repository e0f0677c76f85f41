"""Quality-control views of each landing: contact sheets (PNG) and short videos (MP4).

Each view is the sagittal plane of the lab frame (x forward, y up; docs/interfaces.md "Lab frame"):
the skeleton's bones, the whole-body CoM, the centre of pressure on the floor and the ground
reaction force as an arrow from the CoP (docs/model.md §8: insoles give the normal force; a
horizontal component is drawn when the forces carry ``grf_x_N``).

Inputs, all on the Kinect clock (s):

- ``joints_lab``: joint channels (n, 3), metres, lab frame (e.g. ``"KNEE_LEFT"``);
- ``com``: channel ``com_m`` (n, 3), metres, lab frame;
- ``forces`` (optional): ``left_force_N`` / ``right_force_N`` (n,) normal force of each
  insole, ``left_cop_m`` / ``right_cop_m`` (n, 3) the CoP of each foot in the lab frame, and
  optionally ``grf_x_N`` (n,) the horizontal GRF. Either side may be missing.

The contact sheet also draws, below the panels, the landing's CoM check (docs/model.md §17):
the Kinect CoM's height change since touchdown over the sheet's span next to the one from double
integration of the insole force, and their RMS difference (the landings table's
``com_grf_rmse_m``), when the landing window carries the insole landing (docs/interfaces.md
"Landing windows"). Figures are drawn with matplotlib's Agg canvas (no pyplot); videos are
written with OpenCV's ``mp4v`` codec.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from pipeline.com_check import com_height_change
from pipeline.io.atomic import FIGURE_DPI, save_figure
from pipeline.timeseries import TimeSeries

SHEET_OFFSETS_S = tuple(np.round(np.linspace(-0.2, 1.5, 8), 6))
"""Times of the contact-sheet panels, seconds since touchdown."""
GRF_ARROW_M_PER_N = 0.001
"""Drawn GRF arrow length per newton (1 kN -> 1 m)."""
SIDES = ("left", "right")


def grf_and_cop(forces: TimeSeries) -> tuple[np.ndarray, np.ndarray]:
    """Total normal GRF (N, (n,)) and the force-weighted CoP of both feet (m, (n, 3)).

    The total is the sum over the sides present (NaN where no side has a value); the CoP is
    the mean of the feet's CoPs weighted by their forces (NaN where no CoP or no force).
    """
    n = len(forces)
    total = np.zeros(n)
    moment = np.zeros((n, 3))
    weight = np.zeros(n)
    any_force = np.zeros(n, dtype=bool)
    for side in SIDES:
        if f"{side}_force_N" not in forces:
            continue
        f = np.asarray(forces[f"{side}_force_N"], dtype=float)
        has = np.isfinite(f)
        any_force |= has
        total += np.where(has, f, 0.0)
        if f"{side}_cop_m" in forces:
            cop = np.asarray(forces[f"{side}_cop_m"], dtype=float)
            ok = has & np.isfinite(cop).all(axis=1) & (f > 0)
            moment[ok] += f[ok, None] * cop[ok]
            weight[ok] += f[ok]
    total[~any_force] = np.nan
    cop = np.full((n, 3), np.nan)
    ok = weight > 0
    cop[ok] = moment[ok] / weight[ok, None]
    return total, cop


def lab_forces(
    insoles: TimeSeries, joints_lab: TimeSeries, *, insole_size: int | None
) -> TimeSeries:
    """The ``forces`` input of the QC views and the MCAP export from insoles on the Kinect clock.

    Keeps ``{side}_force_N`` (N) and adds ``{side}_cop_m`` (n, 3), the lab-frame CoP on the
    floor: x on the skeleton's heel-toe axis from the insole's along-foot CoP, exactly as the
    torque stage places it (:func:`pipeline.torque_session.cop_x_m`), y = 0, z = the ankle's.
    Without an insole size (no insole length) or without the ANKLE/FOOT joints of a side, that
    side has no CoP.
    """
    from pipeline.io.moticon import insole_outline_m
    from pipeline.torque_session import cop_x_m

    data: dict[str, np.ndarray] = {}
    units: dict[str, str] = {}
    for side in SIDES:
        if f"{side}_force_N" not in insoles:
            continue
        force = np.asarray(insoles[f"{side}_force_N"], dtype=float)
        data[f"{side}_force_N"], units[f"{side}_force_N"] = force, "N"
        ankle_name, foot_name = f"ANKLE_{side.upper()}", f"FOOT_{side.upper()}"
        if (
            insole_size is None
            or f"{side}_cop" not in insoles
            or ankle_name not in joints_lab
            or foot_name not in joints_lab
        ):
            continue
        feet = joints_lab.select([ankle_name, foot_name]).resampled(insoles.time)
        ankle = feet[ankle_name]
        x = cop_x_m(
            ankle,
            feet[foot_name],
            insoles[f"{side}_cop"][:, 0],
            force,
            insole_outline_m(insole_size)[1],
        )
        data[f"{side}_cop_m"] = np.column_stack([x, np.zeros_like(x), ankle[:, 2]])
        units[f"{side}_cop_m"] = "m"
    return TimeSeries(insoles.time, data, units, list(insoles.events), dict(insoles.info))


def bones_or_default(bones: Sequence[tuple[str, str]] | None) -> list[tuple[str, str]]:
    """``bones``, or the Kinect's :data:`pipeline.io.channels.BONE_LIST` when None."""
    if bones is not None:
        return list(bones)
    from pipeline.io.channels import BONE_LIST

    return list(BONE_LIST)


class _Frames:
    """Skeleton, CoM, CoP and GRF resampled at chosen times (lab-frame x, y only)."""

    def __init__(self, times_s, joints_lab, com, forces, bones):
        names = sorted({j for bone in bones for j in bone if j in joints_lab})
        self.bones = [b for b in bones if b[0] in joints_lab and b[1] in joints_lab]
        joints = joints_lab.select(names).resampled(times_s)
        self.joints = {name: joints[name][:, :2] for name in names}
        self.com = com.select(["com_m"]).resampled(times_s)["com_m"][:, :2]
        n = len(times_s)
        self.force = np.full(n, np.nan)
        self.force_x = np.zeros(n)
        self.cop = np.full((n, 2), np.nan)
        if forces is not None:
            total, cop = grf_and_cop(forces)
            grid = TimeSeries(forces.time, {"f": total, "cop": cop}).resampled(times_s)
            self.force, self.cop = grid["f"], grid["cop"][:, :2]
            if "grf_x_N" in forces:
                fx = forces.select(["grf_x_N"]).resampled(times_s)["grf_x_N"]
                self.force_x = np.nan_to_num(fx)

    def limits(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """Axis limits (m) holding every joint, CoM and CoP of all frames, plus a margin."""
        xy = np.concatenate([*self.joints.values(), self.com, self.cop])
        xy = xy[np.isfinite(xy).all(axis=1)]
        if len(xy) == 0:
            return (-1.0, 1.0), (-0.1, 2.0)
        (x0, y0), (x1, y1) = xy.min(axis=0), xy.max(axis=0)
        span = max(x1 - x0, 1.2)
        mid = 0.5 * (x0 + x1)
        return (mid - 0.5 * span - 0.15, mid + 0.5 * span + 0.15), (min(y0, 0.0) - 0.1, y1 + 0.15)


class _View:
    """Matplotlib artists of one sagittal view, created once and updated per frame."""

    def __init__(self, ax, frames: _Frames, *, floor=True):
        from matplotlib.collections import LineCollection

        self.frames = frames
        (xlo, xhi), (ylo, yhi) = frames.limits()
        ax.set_xlim(xlo, xhi)
        ax.set_ylim(ylo, yhi)
        ax.set_aspect("equal")
        ax.tick_params(labelsize=7)
        if floor:
            ax.axhline(0.0, color="0.55", lw=1.0, zorder=0)
        colors = [
            "tab:blue" if "LEFT" in a + b else "tab:red" if "RIGHT" in a + b else "0.3"
            for a, b in frames.bones
        ]
        self.bones = LineCollection([], colors=colors, linewidths=2.0)
        ax.add_collection(self.bones)
        (self.joints,) = ax.plot([], [], "o", color="0.15", ms=2.5)
        (self.com,) = ax.plot([], [], "o", color="gold", mec="black", ms=8, label="CoM")
        (self.cop,) = ax.plot([], [], "^", color="tab:green", mec="black", ms=7, label="CoP")
        (self.grf,) = ax.plot([], [], "-", color="tab:green", lw=2.5, label="GRF")

    def update(self, i: int) -> None:
        fr = self.frames
        segments = [np.array([fr.joints[a][i], fr.joints[b][i]]) for a, b in fr.bones]
        self.bones.set_segments(segments)
        pts = np.array([fr.joints[n][i] for n in fr.joints]).reshape(-1, 2)
        self.joints.set_data(pts[:, 0], pts[:, 1])
        self.com.set_data(fr.com[i : i + 1, 0], fr.com[i : i + 1, 1])
        cop = fr.cop[i]
        if np.isfinite(cop).all() and np.isfinite(fr.force[i]):
            tip = cop + GRF_ARROW_M_PER_N * np.array([fr.force_x[i], fr.force[i]])
            self.cop.set_data([cop[0]], [cop[1]])
            self.grf.set_data([cop[0], tip[0]], [cop[1], tip[1]])
        else:
            self.cop.set_data([], [])
            self.grf.set_data([], [])


@dataclass(frozen=True)
class ComTrace:
    """The CoM check of one landing as drawn (m; times in s since the sheet's touchdown):
    the Kinect CoM height change ``kinect_dy_m`` at ``kinect_t_s``, the force-integrated
    ``grf_dy_m`` at ``grf_t_s`` (empty without an insole landing), both relative to the
    landing's touchdown, and their RMS difference ``rmse_m`` (NaN when not computed)."""

    kinect_t_s: np.ndarray
    kinect_dy_m: np.ndarray
    grf_t_s: np.ndarray
    grf_dy_m: np.ndarray
    rmse_m: float


def com_trace(
    window: TimeSeries | None,
    com: TimeSeries,
    touchdown_s: float,
    span_s: tuple[float, float],
    rmse_m: float,
) -> ComTrace:
    """The :class:`ComTrace` of a landing whose sheet is centred on ``touchdown_s`` (s, Kinect
    clock) and spans ``span_s`` (s since it). ``window`` is the landings stage's window (its
    ``info["insole_landing"]`` holds the force-integrated ``com_drop_m``, time in s since the
    refined touchdown ``info["touchdown_s"]``, the reference of both traces); ``com`` the com
    stage's series (``com_m``); ``rmse_m`` the table's ``com_grf_rmse_m``."""
    landing = None if window is None else window.info.get("insole_landing")
    ref = touchdown_s if landing is None else float(landing.info["touchdown_s"])
    rel = np.arange(span_s[0], span_s[1] + 1e-9, 0.01)
    kinect_dy = com_height_change(com, ref, touchdown_s + rel)
    if landing is None:
        grf_t, grf_dy = np.zeros(0), np.zeros(0)
    else:
        grf_t = np.concatenate([[0.0], landing.time]) + ref - touchdown_s
        grf_dy = -np.concatenate([[0.0], landing["com_drop_m"]])
    return ComTrace(rel, kinect_dy, grf_t, grf_dy, float(rmse_m))


def _draw_trace(ax, trace: ComTrace, offsets_s: Sequence[float]) -> None:
    """The CoM check strip: both height changes (cm) against time, the panels' times marked."""
    # one artist (a LineCollection), the pixels of an axvline per time
    ax.vlines(offsets_s, 0, 1, transform=ax.get_xaxis_transform(), colors="0.85", lw=0.8, zorder=0)
    ax.axhline(0.0, color="0.6", lw=0.6, zorder=0)
    ax.plot(
        trace.kinect_t_s, 100 * trace.kinect_dy_m, color="goldenrod", lw=2.0, label="Kinect CoM"
    )
    if trace.grf_t_s.size:
        rmse = "—" if not np.isfinite(trace.rmse_m) else f"{1000 * trace.rmse_m:.1f} mm"
        label = f"from insole force (RMS difference 0–1 s: {rmse})"
        ax.plot(trace.grf_t_s, 100 * trace.grf_dy_m, "--", color="tab:green", lw=1.6, label=label)
    ax.set_xlim(offsets_s[0], offsets_s[-1])
    ax.set_xlabel("time since touchdown (s)", fontsize=8)
    ax.set_ylabel("CoM height change (cm)", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.legend(loc="upper right", fontsize=7, frameon=False)


def landing_title(jump: int, observed_stable: bool | None, evidence: str) -> str:
    """Title of a landing's views, e.g. ``Jump 3 — observed stable — no step``.

    ``observed_stable`` None (no label) reads "unlabelled"; an empty ``evidence`` is left out.
    """
    label = (
        "unlabelled" if observed_stable is None else ("stable" if observed_stable else "unstable")
    )
    return f"Jump {jump} — observed {label}" + (f" — {evidence}" if evidence else "")


def _draw_panels(ax, frames: _Frames, offsets_s: Sequence[float], cols: int) -> None:
    """Every panel of a contact sheet in the one axes ``ax``: panel i is frame i shifted onto a
    grid of ``cols`` columns (each the size of :meth:`_Frames.limits`), with its time and
    frame; ticks (real lab coordinates, m) only along the bottom-left panel."""
    from matplotlib.collections import LineCollection, PatchCollection
    from matplotlib.patches import Rectangle
    from matplotlib.ticker import MaxNLocator

    (xlo, xhi), (ylo, yhi) = frames.limits()
    w, h = xhi - xlo, yhi - ylo
    gap = 0.05 * w
    n = len(offsets_s)
    rows = -(-n // cols)
    bone_colors = [
        "tab:blue" if "LEFT" in a + b else "tab:red" if "RIGHT" in a + b else "0.3"
        for a, b in frames.bones
    ]
    segs, colors, joints, com, cop, grf, boxes = [], [], [], [], [], [], []
    for i in range(n):
        r, c = divmod(i, cols)
        x0, y0 = c * (w + gap), (rows - 1 - r) * (h + gap)
        shift = np.array([x0 - xlo, y0 - ylo])
        segs += [
            np.array([frames.joints[a][i], frames.joints[b][i]]) + shift for a, b in frames.bones
        ]
        colors += bone_colors
        segs.append(np.array([[x0, y0 - ylo], [x0 + w, y0 - ylo]]))  # the floor
        colors.append("0.55")
        joints += [frames.joints[name][i] + shift for name in frames.joints]
        com.append(frames.com[i] + shift)
        if np.isfinite(frames.cop[i]).all() and np.isfinite(frames.force[i]):
            base = frames.cop[i] + shift
            cop.append(base)
            tip = base + GRF_ARROW_M_PER_N * np.array([frames.force_x[i], frames.force[i]])
            grf.append(np.array([base, tip]))
        boxes.append(Rectangle((x0, y0), w, h))
        ax.text(x0 + 0.03 * w, y0 + 0.97 * h, f"{offsets_s[i]:+.2f} s", va="top", fontsize=9)
    outlines = PatchCollection(
        boxes, facecolors="none", edgecolors="0.75", linewidths=0.6, joinstyle="miter"
    )
    ax.add_collection(outlines, autolim=False)  # one artist, the pixels of a patch per frame
    ax.add_collection(LineCollection(segs, colors=colors, linewidths=2.0))
    pts = np.array(joints).reshape(-1, 2)
    ax.plot(pts[:, 0], pts[:, 1], "o", color="0.15", ms=2.5)
    com_xy = np.array(com).reshape(-1, 2)
    ax.plot(com_xy[:, 0], com_xy[:, 1], "o", color="gold", mec="black", ms=8, label="CoM")
    cop_xy = np.array(cop).reshape(-1, 2)
    ax.plot(cop_xy[:, 0], cop_xy[:, 1], "^", color="tab:green", mec="black", ms=7, label="CoP")
    ax.add_collection(LineCollection(grf, colors="tab:green", linewidths=2.5, label="GRF"))
    ax.set_xlim(-gap, cols * (w + gap))
    ax.set_ylim(-gap, rows * (h + gap))
    ax.set_aspect("equal")
    xt = [t for t in MaxNLocator(4).tick_values(xlo, xhi) if xlo <= t <= xhi]
    yt = [t for t in MaxNLocator(4).tick_values(ylo, yhi) if ylo <= t <= yhi]
    ax.set_xticks([t - xlo for t in xt], [f"{t:.1f}" for t in xt])
    ax.set_yticks([t - ylo for t in yt], [f"{t:.1f}" for t in yt])
    ax.tick_params(labelsize=7)
    for spine in ax.spines.values():
        spine.set_visible(False)
    ax.set_xlabel("x forward (m), bottom-left panel's scale", fontsize=8)
    ax.set_ylabel("y up (m)", fontsize=8)
    ax.legend(loc="upper right", fontsize=7, frameon=False, ncols=3, bbox_to_anchor=(1.0, 1.06))


class SheetFigure:
    """The figure contact sheets are drawn in, kept for the next sheet: its axes (and their
    ticks) are made once per size and layout and emptied between sheets, which gives the same
    pixels as a new figure per sheet at about two thirds of the cost (:func:`qc_landings`)."""

    def __init__(self) -> None:
        self._made: dict[tuple[tuple[int, int], int], tuple] = {}

    def empty(self, size_px: tuple[int, int], rows: int) -> tuple:
        """``(figure, axes)``: ``size_px`` (width, height) pixels, ``rows`` axes stacked (the
        panels, and the CoM check strip when 2), nothing drawn in them."""
        from matplotlib.figure import Figure

        if (size_px, rows) not in self._made:
            fig = Figure(figsize=(size_px[0] / FIGURE_DPI, size_px[1] / FIGURE_DPI))
            grid = fig.add_gridspec(  # fixed margins: no layout engine re-measuring every text
                rows, 1, height_ratios=[2.0, 0.6][:rows], left=0.05, right=0.99, bottom=0.07,
                top=0.9, hspace=0.25,
            )  # fmt: skip
            self._made[size_px, rows] = fig, [fig.add_subplot(grid[r, 0]) for r in range(rows)]
        fig, axes = self._made[size_px, rows]
        for ax in axes:  # what the previous sheet drew
            for artist in [*ax.lines, *ax.collections, *ax.patches, *ax.texts]:
                artist.remove()
            if ax.get_legend() is not None:
                ax.get_legend().remove()
            ax.relim()  # the data limits of what is drawn next only, as in a new axes
        return fig, axes


def contact_sheet(
    path: str | Path,
    *,
    joints_lab: TimeSeries,
    com: TimeSeries,
    forces: TimeSeries | None,
    touchdown_s: float,
    title: str,
    bones: Sequence[tuple[str, str]] | None = None,
    offsets_s: Sequence[float] = SHEET_OFFSETS_S,
    size_px: tuple[int, int] = (1200, 640),
    trace: ComTrace | None = None,
    figure: SheetFigure | None = None,
) -> Path:
    """Write a PNG of the landing at ``touchdown_s + offsets_s`` (s), one panel per time.

    The panels are laid out in two rows in one axes (one figure, few artists: the cost is that
    of the lines drawn, not of a subplot per panel), with the CoM check ``trace``
    (:func:`com_trace`) in a strip below them when given; ``size_px`` (width, height) is the
    exact pixel size. ``bones`` defaults to :data:`pipeline.io.channels.BONE_LIST`; ``figure``
    is the :class:`SheetFigure` to draw in (default a new one). Returns ``path``.
    """
    times = touchdown_s + np.asarray(offsets_s, dtype=float)
    frames = _Frames(times, joints_lab, com, forces, bones_or_default(bones))
    cols = int(np.ceil(len(times) / 2))
    fig, axes = (figure or SheetFigure()).empty(tuple(size_px), 1 if trace is None else 2)
    _draw_panels(axes[0], frames, offsets_s, cols)
    if trace is not None:
        _draw_trace(axes[1], trace, offsets_s)
    fig.suptitle(title, fontsize=11)
    return save_figure(path, fig)


def qc_video(
    path: str | Path,
    *,
    joints_lab: TimeSeries,
    com: TimeSeries,
    forces: TimeSeries | None,
    touchdown_s: float,
    title: str,
    bones: Sequence[tuple[str, str]] | None = None,
    start_s: float = -0.2,
    stop_s: float = 1.5,
    fps: float = 30.0,
    size_px: tuple[int, int] = (640, 480),
) -> Path:
    """Write an MP4 (``mp4v``) of the landing from ``touchdown_s + start_s`` to ``+ stop_s``.

    Frames at ``start_s + k / fps`` for k = 0, 1, ... while <= ``stop_s`` (s since touchdown),
    played at ``fps``. Written to a temporary name and renamed. Returns ``path``.
    """
    import cv2
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    n = int(np.floor((stop_s - start_s) * fps + 1e-9)) + 1
    offsets = start_s + np.arange(n) / fps
    frames = _Frames(touchdown_s + offsets, joints_lab, com, forces, bones_or_default(bones))
    width, height = size_px
    fig = Figure(figsize=(width / 100, height / 100), dpi=100)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0.1, 0.1, 0.85, 0.78))
    view = _View(ax, frames)
    heading = fig.text(0.5, 0.97, "", ha="center", va="top", fontsize=9)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    writer = cv2.VideoWriter(tmp, cv2.VideoWriter_fourcc(*"mp4v"), float(fps), (width, height))
    try:
        if not writer.isOpened():
            raise RuntimeError(f"OpenCV cannot write mp4v video to {tmp}")
        for i, offset in enumerate(offsets):
            view.update(i)
            heading.set_text(f"{title}\n{offset:+.2f} s after touchdown")
            canvas.draw()
            rgb = np.asarray(canvas.buffer_rgba())[:, :, :3]
            writer.write(cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2BGR))
        writer.release()
        os.replace(tmp, path)
    except BaseException:
        writer.release()
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    return path


def qc_landings(
    out_dir: str | Path,
    *,
    joints_lab: TimeSeries,
    com: TimeSeries,
    forces: TimeSeries | None,
    landings: pd.DataFrame,
    windows: Sequence[TimeSeries] | None = None,
    bones: Sequence[tuple[str, str]] | None = None,
    video: bool,
) -> list[Path]:
    """Contact sheet ``jump_NN.png`` (and ``jump_NN.mp4`` when ``video``) per landing row.

    ``landings`` needs the landings-table columns ``jump``, ``touchdown_s``,
    ``observed_stable`` and ``evidence``, and ``com_grf_rmse_m`` when ``windows`` (the
    landings stage's windows, one per row) are given: then each sheet shows the CoM check
    (docs/interfaces.md "Landings stage output"). Drawn in matplotlib's default style updated
    with :data:`pipeline.figures.STYLE`, as the other figures, in one :class:`SheetFigure`.
    """
    import matplotlib

    from pipeline.figures import STYLE

    out_dir = Path(out_dir)
    written: list[Path] = []
    span = (float(SHEET_OFFSETS_S[0]), float(SHEET_OFFSETS_S[-1]))
    figure = SheetFigure()
    with matplotlib.rc_context():  # not what an earlier stage (or a matplotlibrc) left set
        matplotlib.rcdefaults()
        matplotlib.rcParams.update(STYLE)
        for k, row in enumerate(landings.itertuples(index=False)):
            label = None if pd.isna(row.observed_stable) else bool(row.observed_stable)
            evidence = "" if pd.isna(row.evidence) else str(row.evidence)
            title = landing_title(int(row.jump), label, evidence)
            touchdown = float(row.touchdown_s)
            common = dict(joints_lab=joints_lab, com=com, forces=forces, touchdown_s=touchdown,
                          title=title, bones=bones)  # fmt: skip
            trace = None
            if windows is not None:
                trace = com_trace(windows[k], com, touchdown, span, row.com_grf_rmse_m)
            sheet = out_dir / f"jump_{int(row.jump):02d}.png"
            written.append(contact_sheet(sheet, **common, trace=trace, figure=figure))
            if video:
                written.append(qc_video(out_dir / f"jump_{int(row.jump):02d}.mp4", **common))
    return written
