"""Treadmill control during landing: model comparison of the laws and measured effect.

Paper §2 (Fig. 7–10), docs/model.md §5:

- :func:`simulate_control_comparison` (Fig. 7): one typical landing simulated without control,
  with force compensation and with the buffer law — CoM relative to the ankle, absolute CoM
  velocity, belt speed and belt acceleration.
- :func:`domain_boundaries_overlay` (Fig. 8): stable-domain bounds of the laws on one figure.
- :func:`belt_response_figure` (Fig. 9): measured belt speed, belt acceleration and absolute
  CoM velocity after touchdown (mean ± SD over the buffer-condition jumps).
- :func:`control_effect_figure` (Fig. 10): measured CoM motion with and without control,
  mean ± SD, with the settling times marked.
- :func:`settling_time`: when the horizontal CoM motion has settled, per condition.

Settling time
-------------
The velocity judged is the horizontal CoM velocity **relative to the belt** (``x'``, channel
``com_rel_vel_mps[:, 0]`` of a landing window; the model's ``vx_mps``): under buffer control the
absolute CoM velocity converges to the belt speed, not to 0, and the model's stability criterion
(docs/model.md §6) is on x'. As in the paper (Fig. 10, "mean CoM velocity below 0.05 m/s"), the
curve judged is the **mean over jumps** (NaN-aware) of x'(t); its settling time is the first
sample time t >= 0 from which |mean x'| stays below the threshold up to the last finite sample.
NaN when it is still above at the last sample; 0 when it never exceeds the threshold.
The caller chooses the jumps: with a few jumps, one landing that steps (observed unstable) can
move the mean curve back above the threshold late and dominate the result, so passing only the
observed-stable jumps may be the fairer comparison between conditions.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from pipeline.errors import JumplabError
from pipeline.model.controllers import CONTROLLERS, law_colour, law_linestyle
from pipeline.model.params import ModelParams
from pipeline.timeseries import TimeSeries

SETTLE_THRESHOLD_MPS = 0.05

COMPARISON_COLUMNS = [
    "controller",
    "t_s",
    "x_m",
    "y_m",
    "vx_mps",
    "com_abs_vx_mps",
    "com_abs_ax_mps2",
    "belt_speed_mps",
    "belt_acc_mps2",
]


def settling_time_of(
    time_s: np.ndarray, velocity_mps: np.ndarray, threshold_mps: float = SETTLE_THRESHOLD_MPS
) -> float:
    """First time t >= 0 (s) from which |velocity| < threshold to the last finite sample.

    NaN if the last finite sample is still at or above the threshold (or there is none).
    """
    t = np.asarray(time_s, dtype=float)
    v = np.asarray(velocity_mps, dtype=float)
    keep = (t >= 0) & np.isfinite(v)
    t, v = t[keep], v[keep]
    if t.size == 0:
        return float("nan")
    above = np.flatnonzero(np.abs(v) >= threshold_mps)
    if above.size == 0:
        return float(t[0])
    if above[-1] == t.size - 1:
        return float("nan")
    return float(t[above[-1] + 1])


def _by_condition(windows: Sequence[TimeSeries]) -> dict[str, list[TimeSeries]]:
    groups: dict[str, list[TimeSeries]] = {}
    for w in windows:
        groups.setdefault(str(w.info.get("condition", "")), []).append(w)
    return groups


def _stack(windows: Sequence[TimeSeries], values) -> tuple[np.ndarray, np.ndarray]:
    """(time, (n_windows, n_samples) array of ``values(window)``); windows share one grid."""
    time = windows[0].time
    for w in windows[1:]:
        if len(w.time) != len(time) or not np.allclose(w.time, time, atol=1e-9):
            raise JumplabError(
                f"landing windows are not on one time grid (jump {w.info.get('jump', '?')})"
            )
    return time, np.array([values(w) for w in windows])


def _relative_vx(w: TimeSeries) -> np.ndarray:
    return w["com_rel_vel_mps"][:, 0]


def settling_time(
    windows: Sequence[TimeSeries], threshold_mps: float = SETTLE_THRESHOLD_MPS
) -> pd.DataFrame:
    """Settling time of the mean horizontal CoM velocity relative to the belt, per condition.

    Parameters
    ----------
    windows
        Landing windows (time in s since touchdown; ``com_rel_vel_mps``; ``info["condition"]``).
    threshold_mps
        Settled below this speed (m/s); the paper uses 0.05 m/s.

    Returns
    -------
    DataFrame
        ``condition, n_jumps, settling_time_s, threshold_mps`` (module docstring).
    """
    from pipeline.figures import mean_sd

    rows = []
    for condition, group in sorted(_by_condition(windows).items()):
        time, vx = _stack(group, _relative_vx)
        mean = mean_sd(vx)[0]
        rows.append(
            {
                "condition": condition,
                "n_jumps": len(group),
                "settling_time_s": settling_time_of(time, mean, threshold_mps),
                "threshold_mps": threshold_mps,
            }
        )
    return pd.DataFrame(rows, columns=["condition", "n_jumps", "settling_time_s", "threshold_mps"])


# -- model: the three laws on one landing ------------------------------------------------------
def simulate_control_comparison(
    params: ModelParams,
    x0_m: float,
    vx0_mps: float,
    *,
    controllers: Sequence[str] = tuple(CONTROLLERS),
    vy0_mps: float | None = None,
    threshold_mps: float = SETTLE_THRESHOLD_MPS,
):
    """Paper Fig. 7: one landing under each control law (docs/model.md §5).

    Parameters
    ----------
    params
        Model parameters.
    x0_m, vx0_mps
        Touchdown CoM–ankle offset (m) and horizontal velocity relative to the belt (m/s).
    controllers
        Laws to compare.
    vy0_mps
        Vertical touchdown velocity (m/s); default ``params.vy0_mps``.
    threshold_mps
        Settling threshold for the marked settling times (m/s).

    Returns
    -------
    (figure, DataFrame)
        The DataFrame is long: one row per law and sample, columns ``controller, t_s, x_m, y_m``
        (CoM relative to the ankle), ``vx_mps`` (relative to the belt), ``com_abs_vx_mps``,
        ``com_abs_ax_mps2`` (its time derivative), ``belt_speed_mps``, ``belt_acc_mps2``.
        ``frame.attrs["settling_time_s"]`` maps each law to its settling time (s).
    """
    from pipeline.figures import label, new_figure
    from pipeline.model.simulate import simulate_landing

    parts, settle = [], {}
    for controller in controllers:
        tr = simulate_landing(params, x0_m, vx0_mps, controller, vy0_mps=vy0_mps)
        frame = pd.DataFrame(
            {
                "controller": controller,
                "t_s": tr.t_s,
                "x_m": tr.x_m,
                "y_m": tr.y_m,
                "vx_mps": tr.vx_mps,
                "com_abs_vx_mps": tr.com_abs_vx_mps,
                "com_abs_ax_mps2": np.gradient(tr.com_abs_vx_mps, tr.t_s)
                if tr.t_s.size > 1
                else np.zeros(tr.t_s.size),
                "belt_speed_mps": tr.belt_speed_mps,
                "belt_acc_mps2": tr.belt_acc_mps2,
            }
        )
        parts.append(frame)
        settle[controller] = settling_time_of(tr.t_s, tr.vx_mps, threshold_mps)
    data = pd.concat(parts, ignore_index=True)[COMPARISON_COLUMNS]
    data.attrs["settling_time_s"] = settle

    fig, axes = new_figure(
        2, 2, height_in=5.0, margins_in={"top": 0.55, "hspace": 0.4}, sharex=True
    )
    for controller, part in data.groupby("controller", sort=False):
        colour = law_colour(controller, "k")
        style = law_linestyle(controller, "-")
        t = part["t_s"]
        axes[0, 0].plot(t, part["x_m"], style, color=colour, label=controller)
        axes[0, 1].plot(t, part["y_m"], style, color=colour, label=controller)
        axes[1, 0].plot(t, part["com_abs_vx_mps"], style, color=colour, label=f"CoM ({controller})")
        axes[1, 0].plot(
            t,
            part["belt_speed_mps"],
            style,
            color=colour,
            alpha=0.5,
            linewidth=2.5,
            label=f"belt ({controller})",
        )
        axes[1, 1].plot(t, part["belt_acc_mps2"], style, color=colour, label=f"belt ({controller})")
        axes[1, 1].plot(
            t, part["com_abs_ax_mps2"], style, color=colour, alpha=0.5, label=f"CoM ({controller})"
        )
        if np.isfinite(settle[controller]):
            axes[0, 0].axvline(settle[controller], color=colour, linestyle=":", linewidth=1)
    label(axes[0, 0], "", "x: CoM − ankle (m)", "(a) horizontal CoM position (dotted: settled)")
    label(axes[0, 1], "", "y: CoM height above ankle (m)", "(b) vertical CoM position")
    label(
        axes[1, 0],
        "time after touchdown (s)",
        "absolute velocity (m/s)",
        "(c) CoM (thin) and belt (thick) velocity",
    )
    label(
        axes[1, 1],
        "time after touchdown (s)",
        "acceleration (m/s²)",
        "(d) belt (dark) and CoM (light) acceleration",
    )
    for ax in axes.flat:
        ax.legend(loc="best", fontsize=6)
    fig.suptitle(f"Control laws on one landing: x0 = {x0_m:.3f} m, vx0 = {vx0_mps:.2f} m/s")
    return fig, data


def domain_boundaries_overlay(
    params: ModelParams,
    ranges: tuple[tuple[float, float], tuple[float, float]],
    *,
    controllers: Sequence[str] = tuple(CONTROLLERS),
    n: int,
):
    """Paper Fig. 8: stable-domain bounds of several laws on one figure (docs/model.md §6).

    Parameters
    ----------
    params
        Model parameters.
    ranges
        ((x0_lo, x0_hi) m, (vx0_lo, vx0_hi) m/s), e.g. :func:`pipeline.classify.domain_ranges`.
    controllers
        Laws; each one's domain is shaded, bounds on the grid edge drawn as clipped.
    n
        Grid points per axis.

    Returns
    -------
    (figure, DataFrame)
        The DataFrame holds every law's bounds: ``controller, vx0_mps, lower_x0_m, upper_x0_m``.
    """
    from pipeline.domain_figure import domain_figure
    from pipeline.model.domain import stable_domain

    (x_lo, x_hi), (v_lo, v_hi) = ranges
    x0 = np.linspace(x_lo, x_hi, n)
    vx0 = np.linspace(v_lo, v_hi, n)
    domains = {c: stable_domain(params, c, x0, vx0) for c in controllers}
    bounds = pd.concat(
        [d.boundaries.assign(controller=c) for c, d in domains.items()], ignore_index=True
    )[["controller", "vx0_mps", "lower_x0_m", "upper_x0_m"]]
    fig = domain_figure(
        list(domains.values()), params, title="Stable-domain bounds of the control laws (model)"
    )
    return fig, bounds


# -- measured effect ---------------------------------------------------------------------------
def belt_response_figure(windows: Sequence[TimeSeries], *, title: str = ""):
    """Paper Fig. 9: belt speed, belt acceleration and absolute CoM velocity after touchdown.

    Mean ± SD over the given windows (normally the buffer-condition forward jumps); the belt
    acceleration is the time derivative of each window's belt speed.
    """
    from pipeline.figures import band, label, mean_sd, new_figure

    if not windows:
        raise JumplabError("no landing window to draw the belt response of")
    time, speed = _stack(windows, lambda w: w["belt_speed_mps"])
    _, com = _stack(windows, lambda w: w["com_abs_vx_mps"])
    acc = np.array([_time_derivative(time, s) for s in speed])
    after = time >= 0
    t = time[after]
    fig, axes = new_figure(
        2, 1, height_in=4.6, margins_in={"top": 0.55, "hspace": 0.4}, sharex=True
    )
    for values, name, colour in (
        (com, "CoM vx (absolute)", "tab:blue"),
        (speed, "belt speed", "tab:orange"),
    ):
        mean, sd, _ = mean_sd(values[:, after])
        band(axes[0, 0], t, mean, sd, label=name, color=colour)
    mean, sd, _ = mean_sd(acc[:, after])
    band(axes[1, 0], t, mean, sd, label="belt acceleration", color="tab:orange")
    label(axes[0, 0], "", "velocity (m/s)", "(a) absolute CoM velocity and belt speed")
    label(axes[1, 0], "time after touchdown (s)", "acceleration (m/s²)", "(b) belt acceleration")
    for ax in axes.flat:
        ax.legend(loc="best")
    fig.suptitle(title or f"Treadmill response after touchdown (mean ± SD, n = {len(windows)})")
    return fig


def _time_derivative(time: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Central differences (s⁻¹); NaN where a neighbour is NaN."""
    if time.size < 2:
        return np.full(time.size, np.nan)
    return np.gradient(values, time)


def control_effect_figure(
    windows: Sequence[TimeSeries],
    *,
    threshold_mps: float = SETTLE_THRESHOLD_MPS,
    title: str = "",
):
    """Paper Fig. 10: CoM motion with and without control, mean ± SD per condition.

    Panels: x (CoM − ankle), y, and vx relative to the belt; the vertical dashed lines mark
    each condition's :func:`settling_time`.
    """
    from pipeline.figures import band, label, mean_sd, new_figure

    groups = _by_condition(windows)
    if not groups:
        raise JumplabError("no landing window to compare conditions with")
    settle = settling_time(windows, threshold_mps).set_index("condition")["settling_time_s"]
    fig, axes = new_figure(
        3, 1, height_in=6.6, margins_in={"top": 0.55, "hspace": 0.4}, sharex=True
    )
    channels = (
        (lambda w: w["com_rel_m"][:, 0], "x: CoM − ankle (m)", "(a) horizontal position"),
        (lambda w: w["com_rel_m"][:, 1], "y: CoM above ankle (m)", "(b) vertical position"),
        (_relative_vx, "vx relative to belt (m/s)", "(c) horizontal velocity (dashed: settled)"),
    )
    for condition, group in sorted(groups.items()):
        colour = law_colour(condition, "k")
        style = law_linestyle(condition, "-")
        for ax, (values, ylab, heading) in zip(axes[:, 0], channels, strict=True):
            time, stack = _stack(group, values)
            after = time >= 0
            mean, sd, _ = mean_sd(stack[:, after])
            band(
                ax,
                time[after],
                mean,
                sd,
                label=f"{condition} (n = {len(group)})",
                color=colour,
                linestyle=style,
            )
            label(ax, "", ylab, heading)
        if np.isfinite(settle[condition]):
            axes[2, 0].axvline(settle[condition], color=colour, linestyle="--", linewidth=1)
    axes[2, 0].axhline(threshold_mps, color="grey", linewidth=0.8)
    axes[2, 0].axhline(-threshold_mps, color="grey", linewidth=0.8)
    axes[2, 0].set_xlabel("time after touchdown (s)")
    for ax in axes.flat:
        ax.legend(loc="best")
    fig.suptitle(title or "CoM motion after touchdown with and without treadmill control")
    return fig
