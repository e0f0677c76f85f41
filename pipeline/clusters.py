"""Landing conditions: K-means clusters of forward jumps and model-vs-measurement curves.

docs/model.md §7 (paper §1.2 2), Fig. 4): per forward jump the touchdown state (x0, vx0) —
CoM–ankle horizontal offset (m) and horizontal CoM velocity relative to the belt (m/s) — is
clustered by K-means on standardised values. Per cluster the jumps within one SD of the cluster
mean on both axes ("core" jumps) give mean ± SD measured CoM trajectories, compared with the
model simulated from the cluster's mean touchdown state.

:func:`model_window` turns a simulated landing into a landing window of the landings stage
(same channels and grid), so model and measurement are compared sample by sample and tests can
build measurement-shaped inputs with known truth.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from pipeline.constants import GRAVITY_MPS2
from pipeline.errors import JumplabError
from pipeline.model import equations as eq
from pipeline.model.controllers import NO_CONTROL
from pipeline.model.params import ModelParams
from pipeline.timeseries import TimeSeries

CHANNELS = (
    ("x", "rmse_x_m", "x (m)"),
    ("y", "rmse_y_m", "y (m)"),
    ("vx", "rmse_vx_mps", "vx (m/s)"),
    ("vy", "rmse_vy_mps", "vy (m/s)"),
)
"""Compared CoM channels (relative to the ankle, lab frame), their RMSE column and axis label."""

CORE_TOLERANCE = 1e-9
"""Relative slack (of the SD) in the one-SD core test, so that jumps exactly on the edge (e.g.
identical jumps, SD 0) count as inside despite rounding."""


# -- model trajectories as landing windows ---------------------------------------------------
def model_window(params: ModelParams, trajectory, time_s: np.ndarray, **info) -> TimeSeries:
    """A simulated landing sampled like a landings-stage window (docs/model.md §2–4).

    Parameters
    ----------
    params
        The parameters the trajectory was simulated with (for the knee-angle mapping, §2).
    trajectory
        A :class:`~pipeline.model.simulate.LandingTrajectory`.
    time_s
        Window time axis, seconds since touchdown (may start before 0).
    **info
        Stored in ``info`` (``jump``, ``type``, ``condition``, ``subject``, ...).

    Returns
    -------
    TimeSeries
        Channels ``com_rel_m`` (n, 2), ``com_rel_vel_mps`` (n, 2), ``r_m``, ``knee_angle_rad``
        (alpha(r), docs/model.md §2), ``grf_N`` (and half of it as ``grf_left_N``/``grf_right_N``),
        ``belt_speed_mps``, ``com_abs_vx_mps``. Before touchdown the CoM is in ballistic flight
        (belt at rest, no force); after the end of the simulation values are NaN.
    """
    time_s = np.asarray(time_s, dtype=float)
    tr = trajectory
    t_end = float(tr.t_s[-1])
    inside = (time_s >= 0) & (time_s <= t_end)
    before = time_s < 0

    def sampled(values: np.ndarray) -> np.ndarray:
        out = np.full(time_s.shape, np.nan)
        out[inside] = np.interp(time_s[inside], tr.t_s, values)
        return out

    x, y = sampled(tr.x_m), sampled(tr.y_m)
    vx, vy = sampled(tr.vx_mps), sampled(tr.vy_mps)
    grf, belt = sampled(tr.grf_N), sampled(tr.belt_speed_mps)
    tb = time_s[before]
    x[before] = tr.x_m[0] + tr.vx_mps[0] * tb
    y[before] = tr.y_m[0] + tr.vy_mps[0] * tb - 0.5 * GRAVITY_MPS2 * tb**2
    vx[before] = tr.vx_mps[0]
    vy[before] = tr.vy_mps[0] - GRAVITY_MPS2 * tb
    grf[before] = 0.0
    belt[before] = 0.0
    r = np.hypot(x, y)
    alpha = eq.knee_angle(r, params.com_hip_offset_m, params.segment_length_m)
    alpha = np.where(np.isfinite(r), alpha, np.nan)
    data = {
        "com_rel_m": np.column_stack([x, y]),
        "com_rel_vel_mps": np.column_stack([vx, vy]),
        "r_m": r,
        "knee_angle_rad": alpha,
        "grf_N": grf,
        "grf_left_N": grf / 2,
        "grf_right_N": grf / 2,
        "belt_speed_mps": belt,
        "com_abs_vx_mps": belt + vx,
    }
    from pipeline.landings import WINDOW_UNITS

    return TimeSeries(time_s, data, dict(WINDOW_UNITS), info={"touchdown_s": 0.0, **info})


# -- clustering ------------------------------------------------------------------------------
@dataclass(frozen=True)
class ClusterResult:
    """K-means landing conditions of forward jumps (docs/model.md §7).

    Attributes
    ----------
    table
        The forward jumps with finite x0, vx0, with the input's columns plus ``row`` (position
        in the input table = index of the jump's window), ``clustered`` (bool: observed stable,
        so used to form the clusters), ``cluster`` (0..n_clusters-1, numbered by increasing
        centre vx0, then x0; jumps not clustered get the nearest centre) and ``core`` (bool:
        clustered and within one SD of its cluster's centre on both axes).
    summary
        One row per cluster: ``cluster, n_jumps`` (all assigned), ``n_stable`` (clustered),
        ``n_recovery`` (assigned but not observed stable: a recovery step or balancing
        movement, or no label; kept out of the model comparison), ``n_core``, the centre
        (mean over the clustered jumps) ``centre_x0_m, centre_vx0_mps, centre_vy0_mps,
        centre_y0_m`` — the model's start — and the SD (ddof 1) ``x0_sd_m, vx0_sd_mps``.
    n_clusters
        Number of clusters used.
    silhouette
        Mean silhouette score (standardised space) per number of clusters tried: the
        criterion that chose ``n_clusters`` (the highest; ties to the fewest clusters); only
        the chosen one when ``n_clusters`` was given.
    seed
        ``random_state`` given to K-means.
    """

    table: pd.DataFrame
    summary: pd.DataFrame
    n_clusters: int
    silhouette: dict[int, float]
    seed: int


def cluster_landings(
    table: pd.DataFrame,
    *,
    n_clusters: int | None,
    seed: int,
    k_range: tuple[int, int] = (2, 6),
) -> ClusterResult:
    """K-means on standardised (x0, vx0) of the stable forward jumps, docs/model.md §7.

    Parameters
    ----------
    table
        A landings table (``type``, ``x0_m``, ``vx0_mps``, ``vy0_mps``, ``y0_m``,
        ``observed_stable`` columns); rows whose ``type`` is not ``"forward"`` or whose
        x0/vx0 are not finite are left out. The clusters are formed from the landings
        observed stable (label 1): a landing with a recovery step is not a landing condition
        the stable-landing model describes. The others are given the nearest centre in the
        same standardised space and counted (``n_recovery``).
    n_clusters
        Number of clusters; ``None`` picks the one with the highest mean silhouette score among
        ``k_range`` (inclusive, capped at the number of stable jumps - 1).
    k_range
        (smallest, largest) number of clusters tried when ``n_clusters`` is None.
    seed
        K-means ``random_state`` (``n_init=10``).

    Returns
    -------
    ClusterResult
    """
    from sklearn.cluster import KMeans
    from sklearn.metrics import silhouette_score
    from threadpoolctl import threadpool_limits

    required = {"type", "x0_m", "vx0_mps", "vy0_mps", "y0_m", "observed_stable"}
    missing = required - set(table.columns)
    if missing:
        raise JumplabError(f"the landings table lacks columns {sorted(missing)}")
    rows = table.reset_index(drop=True).assign(row=np.arange(len(table)))
    ok = (rows["type"] == "forward") & np.isfinite(rows["x0_m"]) & np.isfinite(rows["vx0_mps"])
    jumps = rows[ok].reset_index(drop=True)
    jumps["clustered"] = (jumps["observed_stable"].astype(float) == 1).to_numpy()
    points = jumps[["x0_m", "vx0_mps"]].to_numpy(float)
    fit_points = points[jumps["clustered"].to_numpy()]
    n = len(fit_points)
    mean = fit_points.mean(axis=0) if n else np.zeros(2)
    sd = fit_points.std(axis=0) if n else np.ones(2)
    scale = np.where(sd > 0, sd, 1.0)
    z_fit = (fit_points - mean) / scale

    def fit(k: int):
        # one thread: for a few dozen points OpenMP threads cost ten times what they save (the
        # result does not depend on them), and none is started in a process that may fork
        with threadpool_limits(1):
            return KMeans(n_clusters=k, n_init=10, random_state=seed).fit(z_fit)

    if n_clusters is not None:
        if not 1 <= n_clusters <= n:
            raise JumplabError(f"cannot make {n_clusters} clusters from {n} stable forward jumps")
        model = fit(n_clusters)
        scores = {n_clusters: _silhouette(z_fit, model.labels_, silhouette_score)}
    else:
        k_lo, k_hi = k_range[0], min(k_range[1], n - 1)
        if k_lo < 2 or k_hi < k_lo:
            raise JumplabError(
                f"cannot choose between {k_range[0]}-{k_range[1]} clusters with {n} stable "
                "forward jumps"
            )
        fits = {k: fit(k) for k in range(k_lo, k_hi + 1)}
        scores = {k: _silhouette(z_fit, m.labels_, silhouette_score) for k, m in fits.items()}
        n_clusters = max(scores, key=lambda k: (scores[k], -k))
        model = fits[n_clusters]
    labels = model.predict((points - mean) / scale)
    jumps["cluster"] = _renumber(labels, model.cluster_centers_ * scale + mean)
    return _summarise(jumps, n_clusters, scores, seed)


def _silhouette(z: np.ndarray, labels: np.ndarray, score) -> float:
    if len(np.unique(labels)) < 2 or len(np.unique(labels)) >= len(z):
        return float("nan")
    return float(score(z, labels))


def _renumber(labels: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """Cluster numbers ordered by increasing centre vx0, then x0 (stable across seeds)."""
    order = np.lexsort((centres[:, 0], centres[:, 1]))
    new = np.empty(len(centres), dtype=int)
    new[order] = np.arange(len(centres))
    return new[labels]


def _summarise(jumps: pd.DataFrame, n_clusters: int, scores, seed: int) -> ClusterResult:
    core = np.zeros(len(jumps), dtype=bool)
    summary = []
    clustered = jumps["clustered"].to_numpy()
    for k in range(n_clusters):
        assigned = (jumps["cluster"] == k).to_numpy()
        member = assigned & clustered
        part = jumps[member]
        stats = {}
        inside = np.ones(member.sum(), dtype=bool)
        for col, name in (("x0_m", "x0"), ("vx0_mps", "vx0")):
            values = part[col].to_numpy(float)
            centre = values.mean()
            sd = values.std(ddof=1) if len(values) > 1 else 0.0
            unit = col.removeprefix(f"{name}_")
            stats[f"centre_{col}"] = centre
            stats[f"{name}_sd_{unit}"] = sd
            slack = CORE_TOLERANCE * (sd + abs(centre))
            inside &= np.abs(values - centre) <= sd + slack
        core[member] = inside
        summary.append(
            {
                "cluster": k,
                "n_jumps": int(assigned.sum()),
                "n_stable": int(member.sum()),
                "n_recovery": int((assigned & ~clustered).sum()),
                "n_core": int(inside.sum()),
                "centre_x0_m": stats["centre_x0_m"],
                "centre_vx0_mps": stats["centre_vx0_mps"],
                "centre_vy0_mps": part["vy0_mps"].mean(),
                "centre_y0_m": part["y0_m"].mean(),
                "x0_sd_m": stats["x0_sd_m"],
                "vx0_sd_mps": stats["vx0_sd_mps"],
            }
        )
    jumps["core"] = core
    return ClusterResult(jumps, pd.DataFrame(summary), n_clusters, dict(scores), seed)


# -- model vs measurement ---------------------------------------------------------------------
@dataclass(frozen=True)
class _ClusterCurves:
    cluster: int
    n_jumps: int
    time_s: np.ndarray
    measured: dict[str, tuple[np.ndarray, np.ndarray]]  # channel -> (mean, sd)
    model: dict[str, np.ndarray]


def _window_channels(window: TimeSeries) -> dict[str, np.ndarray]:
    pos, vel = window["com_rel_m"], window["com_rel_vel_mps"]
    return {"x": pos[:, 0], "y": pos[:, 1], "vx": vel[:, 0], "vy": vel[:, 1]}


def _cluster_curves(
    result: ClusterResult, windows: Sequence[TimeSeries], params: ModelParams, controller: str
) -> list[_ClusterCurves]:
    from pipeline.figures import mean_sd
    from pipeline.model.simulate import simulate_landing

    curves = []
    for _, cl in result.summary.iterrows():
        k = int(cl["cluster"])
        rows = result.table.loc[(result.table["cluster"] == k) & result.table["core"], "row"]
        members = [windows[int(i)] for i in rows]
        if not members:  # no jump within one SD on both axes: nothing to compare
            continue
        time_s = members[0].time
        for w in members[1:]:
            if len(w.time) != len(time_s) or not np.allclose(w.time, time_s, atol=1e-9):
                raise JumplabError(
                    f"landing windows of cluster {k} are not on one time grid "
                    f"(jump {w.info.get('jump', '?')})"
                )
        stacks = {c: np.array([_window_channels(w)[c] for w in members]) for c, _, _ in CHANNELS}
        measured = {c: mean_sd(s)[:2] for c, s in stacks.items()}
        trajectory = simulate_landing(
            params,
            float(cl["centre_x0_m"]),
            float(cl["centre_vx0_mps"]),
            controller,
            vy0_mps=float(cl["centre_vy0_mps"]),
            y0_m=float(cl["centre_y0_m"]),
        )
        model_w = model_window(params, trajectory, time_s)
        model = _window_channels(model_w)
        curves.append(_ClusterCurves(k, len(members), time_s, measured, model))
    return curves


def compare_with_model(
    cluster_result: ClusterResult,
    windows: Sequence[TimeSeries],
    params: ModelParams,
    controller: str = NO_CONTROL,
) -> pd.DataFrame:
    """RMSE between each cluster's mean measured CoM trajectory and the model (docs/model.md §7).

    Parameters
    ----------
    cluster_result
        From :func:`cluster_landings`; its ``row`` column indexes ``windows``.
    windows
        Landing windows in the order of the table given to :func:`cluster_landings` (channels
        ``com_rel_m``, ``com_rel_vel_mps``; time in s since touchdown, one grid per cluster).
    params
        Subject model parameters.
    controller
        Control law the jumps were made under (docs/model.md §5).

    Returns
    -------
    DataFrame
        ``cluster, n_jumps, rmse_x_m, rmse_y_m, rmse_vx_mps, rmse_vy_mps``: root mean square
        over the samples from touchdown to the horizon (where both curves exist) of the core
        jumps' mean curve minus the model simulated from the cluster centre (x0, vx0, vy0,
        y0), CoM relative to the ankle; ``n_jumps`` = core jumps compared. A cluster without
        core jumps has ``n_jumps`` 0 and NaN RMSE.
    """
    curves = {cc.cluster: cc for cc in _cluster_curves(cluster_result, windows, params, controller)}
    rows = []
    for k in cluster_result.summary["cluster"]:
        row = {"cluster": int(k), "n_jumps": 0, **{col: float("nan") for _, col, _ in CHANNELS}}
        if k in curves:
            cc = curves[k]
            after = (cc.time_s >= 0) & (cc.time_s <= params.horizon_s)
            row["n_jumps"] = cc.n_jumps
            for c, col, _ in CHANNELS:
                diff = cc.measured[c][0][after] - cc.model[c][after]
                diff = diff[np.isfinite(diff)]
                row[col] = float(np.sqrt(np.mean(diff**2))) if diff.size else float("nan")
        rows.append(row)
    return pd.DataFrame(rows, columns=["cluster", "n_jumps", *(col for _, col, _ in CHANNELS)])


def comparison_figure(
    cluster_result: ClusterResult,
    windows: Sequence[TimeSeries],
    params: ModelParams,
    controller: str = NO_CONTROL,
    *,
    title: str = "",
):
    """Paper Fig. 4: per cluster (rows) mean ± SD measured x, y, vx, vy and the dashed model."""
    from pipeline.figures import band, label, new_figure

    curves = _cluster_curves(cluster_result, windows, params, controller)
    if not curves:
        raise JumplabError("no cluster has jumps within one SD of its mean to draw")
    margins = {"top": 0.55, "bottom": 0.85, "left": 0.6, "wspace": 0.6, "hspace": 0.45}
    fig, axes = new_figure(
        len(curves), 4, height_in=1.9 * len(curves) + 0.4, margins_in=margins, sharex=True
    )
    for i, cc in enumerate(curves):
        after = cc.time_s >= 0
        t = cc.time_s[after]
        for j, (c, _, ylab) in enumerate(CHANNELS):
            ax = axes[i, j]
            mean, sd = cc.measured[c]
            band(ax, t, mean[after], sd[after], label="measured mean ± SD", color="tab:blue")
            ax.plot(t, cc.model[c][after], "k--", label=f"model ({controller})")
            label(ax, "time after touchdown (s)" if i == len(curves) - 1 else "", ylab)
            if j == 0:
                ax.set_title(f"cluster {cc.cluster} (n = {cc.n_jumps})", loc="left")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncols=2)
    fig.suptitle(title or "CoM relative to the ankle: measurement vs model")
    return fig
