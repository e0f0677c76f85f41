"""Paper Fig. 3: measured leg stiffness of vertical jumps and its fit (docs/model.md §2–3)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from pipeline.stiffness import PHASES, calibrated, model_stiffness, stiffness_curve

FIGURE_STEP_S = 0.002
"""Common time grid (s) onto which Fig. 3a puts every jump before the mean and SD."""


def _on_grid(data: pd.DataFrame, column: str, grid_t: np.ndarray) -> np.ndarray:
    """(n_jumps, grid) array of ``column`` linearly interpolated per jump and phase onto
    ``grid_t`` (s after touchdown); NaN outside a phase's samples, so the fall of the force at
    the lowest point is not bridged."""
    rows = []
    for _, jump in data.groupby("key"):
        row = np.full(grid_t.size, np.nan)
        for _, part in jump.groupby("phase"):
            t = part["t_s"].to_numpy(float)
            inside = (grid_t >= t.min()) & (grid_t <= t.max())
            row[inside] = np.interp(grid_t[inside], t, part[column].to_numpy(float))
        rows.append(row)
    return np.array(rows)


def stiffness_figure(
    series: pd.DataFrame,
    fit: pd.DataFrame,
    segment_length_m: float,
    *,
    mass_kg: float,
    damping_ratio: float = 1.0,
    title: str = "",
):
    """Paper Fig. 3: (a) mean ± SD stiffness vs time after touchdown — the measured force over
    compression in descent and ascent, its damping-corrected ascent and the model's k(α) with
    each phase's fit at the measured knee angle (docs/model.md §2, "Fig. 3a") — and (b)/(c) k
    vs knee angle.

    Parameters
    ----------
    series
        :func:`pipeline.stiffness.all_series` of the windows given to
        :func:`~pipeline.stiffness.fit_stiffness` (same selection
        options; the force is converted with ``mass_kg``, :func:`~pipeline.stiffness.calibrated`).
    fit
        :func:`~pipeline.stiffness.fit_stiffness` output.
    segment_length_m, mass_kg, damping_ratio
        As given to :func:`~pipeline.stiffness.fit_stiffness`.
    """
    from pipeline.figures import band, label, mean_sd, new_figure

    series = calibrated(series, mass_kg=mass_kg)
    fig, grid_axes = new_figure(2, 2, height_in=5.6, margins_in={"top": 0.55, "hspace": 0.8})
    spec = grid_axes[0, 0].get_gridspec()
    for ax in grid_axes[0]:
        ax.remove()
    top = fig.add_subplot(spec[0, :])
    by_phase = fit.set_index("phase")
    ecc = by_phase.loc[PHASES[0]]
    k_model = model_stiffness(
        series,
        float(ecc["k1_N_per_m"]),
        float(ecc["k2_Nm_per_rad"]),
        segment_length_m,
        mass_kg=mass_kg,
        damping_ratio=damping_ratio,
    )
    k_fit = np.full(len(series), np.nan)
    for phase in PHASES:  # the model's k(alpha) with the phase's fitted k1, k2 (§2)
        rows = (series["phase"] == phase).to_numpy()
        k1, k2 = (float(by_phase.loc[phase, c]) for c in ("k1_N_per_m", "k2_Nm_per_rad"))
        alpha = series.loc[rows, "knee_angle_rad"].to_numpy(float)
        k_fit[rows] = stiffness_curve(alpha, k1, k2, segment_length_m)
    data = series.assign(k_model=k_model, k_fit=k_fit)
    ax = top
    grid_t = np.arange(data["t_s"].min(), data["t_s"].max() + FIGURE_STEP_S / 2, FIGURE_STEP_S)
    for column, name, style, colour in (
        ("stiffness_N_per_m", "measured F / compression", "-", "tab:blue"),
        ("k_model", "damping-corrected (concentric)", "--", "tab:blue"),
        ("k_fit", "model k(α) at the measured knee angle", "-", "k"),
    ):
        curves = _on_grid(data, column, grid_t) / 1000.0
        mean, sd, count = mean_sd(curves)
        few = count < max(2, curves.shape[0] // 2)  # the ends, where few jumps have samples
        mean[few] = np.nan
        band(ax, grid_t, mean, sd, label=name, color=colour, linestyle=style)
    lowest = data[data["phase"] == PHASES[1]].groupby("key")["t_s"].min()
    if len(lowest):
        ax.axvline(float(lowest.mean()), color="grey", linestyle=":", label="mean lowest CoM")
    label(ax, "time after touchdown (s)", "leg stiffness (kN/m)", "(a) stiffness, mean ± SD")
    ax.legend(loc="lower right")
    for ax, phase, letter in ((grid_axes[1, 0], PHASES[0], "b"), (grid_axes[1, 1], PHASES[1], "c")):
        part = data[data["phase"] == phase]
        angle_deg = np.degrees(part["knee_angle_rad"].to_numpy(float))
        if phase == PHASES[1]:
            ax.scatter(
                angle_deg,
                part["stiffness_N_per_m"] / 1000,
                s=4,
                color="0.75",
                label="F / compression",
            )
        ax.scatter(angle_deg, part["k_model"] / 1000, s=4, color="tab:blue", label="measured")
        row = by_phase.loc[phase]
        k1, k2 = float(row["k1_N_per_m"]), float(row["k2_Nm_per_rad"])
        if angle_deg.size and np.isfinite(k1) and np.isfinite(k2):
            grid = np.linspace(angle_deg.min(), angle_deg.max(), 100)
            curve = stiffness_curve(np.radians(grid), k1, k2, segment_length_m) / 1000
            ax.plot(grid, curve, color="k", label="fit (model.md §2)")
        heading = (
            f"({letter}) {phase} phase, R² = {row['r2']:.2f}\n"
            f"k1 = {k1 / 1000:.1f} kN/m, k2 = {k2:.0f} N·m/rad"
        )
        label(ax, "knee angle (deg)", "leg stiffness (kN/m)", heading)
        ax.legend(loc="lower left", fontsize=7)
    fig.suptitle(title or "Equivalent leg stiffness of vertical jumps")
    return fig
