"""Leg stiffness identification from vertical jumps (docs/model.md §2–3, paper Fig. 3, Table 1).

Per vertical jump the equivalent-leg stiffness is measured sample by sample after touchdown,
``k(t) = F(t) / (r_td - r(t))`` (total insole normal force over leg compression), split at the
lowest CoM point into the eccentric (descent) and concentric (ascent) phase. Per phase,
``1/k = a sin^2(alpha/2) + b cos^2(alpha/2)`` with ``a = 2/k1`` and ``b = l^2/k2``
(docs/model.md §2) is fitted by least squares, giving k1 (N/m) and k2 (N·m/rad), with a
bootstrap over jumps for 95 % confidence intervals and the R² of the 1/k fit. How well this
recovers known stiffnesses, and why the choices below were made:
docs/validation.md "Leg stiffness".

Measurements (the landings stage's ``info["insole_landing"]``, :mod:`pipeline.leg_kinematics`)
---------------------------------------------------------------------------------------------
All at the insoles' own sample times, so that no force sample is interpolated:

- F: the insole total force, offset removed, converted to newtons with the subject's mass
  (``grf_N m g / standing_force_N``: the quiet standing before the jump weighs m g);
- compression r_td - r: the force-platform CoM drop (Newton on the same force, double
  integration from touchdown with the flight-time touchdown velocity), and r' its velocity;
- knee angle alpha: the Kinect's (mean of both legs, com-stage joints) resampled onto the force
  sample times by the landings stage, not the model's mapping ``alpha = 2 arcsin((r - c) / (2 l))``.

Damping in the concentric phase
-------------------------------
The model's ascent force is ``F = k (r0 - r) - D r'`` with ``D = 2 ζ sqrt(k_bar m)`` and
``k_bar`` the mean eccentric stiffness at touchdown and at the lowest point (docs/model.md §3).
The plain ratio F / (r0 - r) therefore reads ``k - D r' / (r0 - r)`` during the ascent (the dip
of the paper's Fig. 3a). The concentric fit uses the model-consistent stiffness
``(F + D r') / (r0 - r)`` (:func:`model_stiffness`), with D computed per jump from the eccentric
fit (knee angles at touchdown and at the lowest point) and the subject's mass, so that the
fitted k1/k2 are the ones the model needs to reproduce the measured force. The series keep the
raw ratio (``stiffness_N_per_m``).

Sample selection
----------------
A sample is used from ``skip_s`` (20 ms) after touchdown on (the impact: 1/k is most sensitive
to the compression there), when the compression is at least ``min_compression_m`` (10 mm), the
force is positive, it lies more than ``guard_s`` (4 ms) from the lowest point (the force
changes law there, docs/model.md §3; a sample that close may be on either side), in descent
while the leg shortens faster than ``eccentric_speed_mps`` (0.3 m/s: as the lengthening of
the muscles stops, their eccentric force fades into the concentric one, as the virtual
human's does, docs/model.md §3), and it precedes "settled": the first sample after the peak ascent speed at which r' falls below
``settle_speed_mps`` (0.05 m/s, the paper's settling threshold). Later samples sit near the
equilibrium, where the double integration's drift matters most.

Weighting
---------
The concentric fit is weighted least squares, each sample by the inverse variance of its 1/k,
``(k Δ / sd_Δ)²``, with sd_Δ the compression's propagated error (``com_drop_sd_m``,
:mod:`pipeline.leg_kinematics` step 5): the late ascent, where the integrated drift is largest
and the force smallest, counts least. The eccentric fit is unweighted.

The subject's model parameters built from the fit: :mod:`pipeline.subject_params`; Fig. 3:
:mod:`pipeline.stiffness_figure`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from pipeline.constants import GRAVITY_MPS2
from pipeline.errors import JumplabError
from pipeline.timeseries import TimeSeries

PHASES = ("eccentric", "concentric")
"""Descent (touchdown → lowest CoM) and ascent (lowest CoM → settled), docs/model.md §2."""

MIN_COMPRESSION_M = 0.010
SKIP_S = 0.020
GUARD_S = 0.004
ECCENTRIC_SPEED_MPS = 0.3
SETTLE_SPEED_MPS = 0.05

FIT_COLUMNS = [
    "subject",
    "phase",
    "k1_N_per_m",
    "k2_Nm_per_rad",
    "r2",
    "n_samples",
    "n_jumps",
    "k1_ci_low_N_per_m",
    "k1_ci_high_N_per_m",
    "k2_ci_low_Nm_per_rad",
    "k2_ci_high_Nm_per_rad",
    "damping_Ns_per_m",
]

_MEASURED_COLUMNS = [
    "jump",
    "t_s",
    "phase",
    "compression_m",
    "compression_sd_m",
    "r_dot_mps",
    "knee_angle_rad",
    "knee_angle_td_rad",
    "knee_angle_lowest_rad",
    "grf_insole_N",
    "standing_force_N",
]
_DERIVED_COLUMNS = ["grf_N", "stiffness_N_per_m"]


# -- per-jump series -------------------------------------------------------------------------
def leg_stiffness_series(
    window: TimeSeries,
    *,
    mass_kg: float | None = None,
    min_compression_m: float = MIN_COMPRESSION_M,
    skip_s: float = SKIP_S,
    guard_s: float = GUARD_S,
    eccentric_speed_mps: float = ECCENTRIC_SPEED_MPS,
    settle_speed_mps: float = SETTLE_SPEED_MPS,
) -> pd.DataFrame:
    """Measured leg stiffness after touchdown of one vertical jump (docs/model.md §2, Fig. 3a).

    Parameters
    ----------
    window
        A landing window whose ``info["insole_landing"]`` is the insole-rate landing of the
        landings stage (module docstring); other windows give no samples.
    mass_kg
        Body mass (kg) converting the insole force to newtons (m g / standing force); None
        keeps the insoles' own scale (their gain error, a few %, stays in F).
    min_compression_m, skip_s, guard_s, eccentric_speed_mps, settle_speed_mps
        Sample selection (module docstring): compression (m), time after touchdown (s),
        distance from the lowest point (s), least descent speed (m/s), settling speed (m/s).

    Returns
    -------
    DataFrame
        One row per used sample: ``jump, t_s, phase`` ("eccentric"/"concentric"),
        ``compression_m`` (r_td - r), ``r_dot_mps``, ``knee_angle_rad``,
        ``knee_angle_td_rad``, ``knee_angle_lowest_rad`` (at touchdown and at the lowest CoM),
        ``grf_insole_N``, ``standing_force_N`` (insole scale), ``grf_N`` and
        ``stiffness_N_per_m`` (F / compression). Empty without a usable landing.
    """
    empty = pd.DataFrame(columns=[*_MEASURED_COLUMNS, *_DERIVED_COLUMNS])
    landing = window.info.get("insole_landing")
    if landing is None or not np.isfinite(landing.info.get("r_td_m", np.nan)):
        return empty  # no landing, or its drop disagrees with the Kinect (landings stage)
    t = landing.time
    drop, vy, force = landing["com_drop_m"], landing["com_vy_mps"], landing["grf_N"]
    t_low = float(landing.info["lowest_s"])
    ascent = np.where(t > t_low, vy, -np.inf)
    peak = int(np.argmax(ascent))
    below = np.flatnonzero((t > t[peak]) & (vy < settle_speed_mps))
    t_end = t[below[0]] if below.size else np.inf
    keep = (
        (t >= skip_s)
        & (t < t_end)
        & (np.abs(t - t_low) > guard_s)
        & ((t > t_low) | (vy < -eccentric_speed_mps))
        & (drop >= min_compression_m)
        & (force > 0)
        & np.isfinite(drop)
        & np.isfinite(vy)
        & np.isfinite(landing["knee_angle_rad"])
    )
    if not keep.any():
        return empty
    info = landing.info
    measured = pd.DataFrame(
        {
            "jump": window.info.get("jump", -1),
            "t_s": t[keep],
            "phase": np.where(t[keep] < t_low, PHASES[0], PHASES[1]),
            "compression_m": drop[keep],
            "compression_sd_m": landing["com_drop_sd_m"][keep],
            "r_dot_mps": vy[keep],
            "knee_angle_rad": landing["knee_angle_rad"][keep],
            "knee_angle_td_rad": float(info["knee_angle_td_rad"]),
            "knee_angle_lowest_rad": float(info["knee_angle_lowest_rad"]),
            "grf_insole_N": force[keep],
            "standing_force_N": float(info["standing_force_N"]),
        }
    )
    return calibrated(measured, mass_kg=mass_kg)


def calibrated(series: pd.DataFrame, *, mass_kg: float | None) -> pd.DataFrame:
    """``series`` with the force ``grf_N`` (N) and F / compression (N/m) derived again.

    F = ``grf_insole_N`` m g / ``standing_force_N`` (the insoles' scale when ``mass_kg`` is
    None). :func:`fit_stiffness` and :func:`stiffness_figure` call it, so both use the same
    numbers.
    """
    out = series.copy()
    if out.empty:
        return out.assign(**{c: pd.Series(dtype=float) for c in _DERIVED_COLUMNS})
    gain = 1.0 if mass_kg is None else mass_kg * GRAVITY_MPS2 / out["standing_force_N"]
    out["grf_N"] = out["grf_insole_N"] * gain
    out["stiffness_N_per_m"] = out["grf_N"] / out["compression_m"]
    return out


# -- fitting ---------------------------------------------------------------------------------
def regressors(alpha_rad: np.ndarray) -> np.ndarray:
    """Design matrix [sin²(alpha/2), cos²(alpha/2)] of the 1/k fit (docs/model.md §2)."""
    half = np.asarray(alpha_rad, dtype=float) / 2
    return np.column_stack([np.sin(half) ** 2, np.cos(half) ** 2])


def stiffness_curve(alpha_rad, k1_N_per_m: float, k2_Nm_per_rad: float, segment_length_m: float):
    """k(alpha) = 1 / (2 sin²(alpha/2) / k1 + l² cos²(alpha/2) / k2) (N/m), docs/model.md §2."""
    x = regressors(alpha_rad)
    return 1.0 / (x[:, 0] * 2 / k1_N_per_m + x[:, 1] * segment_length_m**2 / k2_Nm_per_rad)


def _wls(alpha: np.ndarray, k: np.ndarray, weights: np.ndarray | None = None):
    """(a, b, R²) of 1/k ≈ a sin² + b cos² (no intercept), least squares, weighted by
    ``weights`` when given (module docstring); R² is about the (weighted) mean of 1/k."""
    x = regressors(alpha)
    inv_k = 1.0 / k
    w = np.ones_like(inv_k) if weights is None else np.asarray(weights, dtype=float)
    sw = np.sqrt(w / np.mean(w))
    (a, b), *_ = np.linalg.lstsq(x * sw[:, None], inv_k * sw, rcond=None)
    resid = inv_k - x @ np.array([a, b])
    mean = np.sum(w * inv_k) / np.sum(w)
    total = np.sum(w * (inv_k - mean) ** 2)
    r2 = 1.0 - np.sum(w * resid**2) / total if total > 0 else float("nan")
    return float(a), float(b), float(r2)


def _to_k(a: float, b: float, l: float) -> tuple[float, float]:
    """(k1, k2) from (a, b) = (2/k1, l²/k2); NaN where a coefficient is not positive."""
    k1 = 2.0 / a if a > 0 else float("nan")
    k2 = l**2 / b if b > 0 else float("nan")
    return k1, k2


def _jump_damping(
    per_jump: pd.DataFrame, a: float, b: float, mass_kg: float, damping_ratio: float
) -> pd.Series:
    """D per jump = 2 ζ sqrt(k_bar m), k_bar = mean eccentric k at touchdown and lowest (§3)."""
    x_td = regressors(per_jump["knee_angle_td_rad"].to_numpy())
    x_low = regressors(per_jump["knee_angle_lowest_rad"].to_numpy())
    coef = np.array([a, b])
    k_bar = 0.5 * (1.0 / (x_td @ coef) + 1.0 / (x_low @ coef))
    k_bar = np.where(k_bar > 0, k_bar, np.nan)
    return pd.Series(2 * damping_ratio * np.sqrt(k_bar * mass_kg), index=per_jump.index)


def _fit_once(
    series: pd.DataFrame, l: float, mass_kg: float, damping_ratio: float
) -> dict[str, tuple[float, ...]]:
    """Per phase (k1, k2, R², n_samples, mean D) for one set of samples (jumps keyed ``key``)."""
    nan = float("nan")
    ecc_rows = (series["phase"] == PHASES[0]).to_numpy()
    con_rows = ~ecc_rows
    out = {PHASES[0]: (nan, nan, nan, int(ecc_rows.sum()), nan), PHASES[1]: (nan, nan, nan, 0, nan)}
    if ecc_rows.sum() < 2:
        return out
    ecc = series[ecc_rows]
    a, b, r2 = _wls(ecc["knee_angle_rad"].to_numpy(), ecc["stiffness_N_per_m"].to_numpy())
    out[PHASES[0]] = (*_to_k(a, b, l), r2, len(ecc), nan)
    if not (a > 0 and b > 0):  # no physical eccentric stiffness: no ascent damping either
        return out
    k_model, damping = _model_stiffness(series, a, b, mass_kg, damping_ratio)
    k_con = k_model[con_rows]
    ok = np.isfinite(k_con) & (k_con > 0)
    if ok.sum() >= 2:
        con = series[con_rows][ok]
        # inverse variances of the measured 1/k = Δ / (k Δ): (k Δ / sd_Δ)²
        weights = (k_con[ok] * con["compression_m"] / con["compression_sd_m"]).to_numpy() ** 2
        a2, b2, r2 = _wls(con["knee_angle_rad"].to_numpy(), k_con[ok], weights)
        d = damping.to_numpy()
        mean_d = float(d[np.isfinite(d)].mean()) if np.isfinite(d).any() else nan
        out[PHASES[1]] = (*_to_k(a2, b2, l), r2, int(ok.sum()), mean_d)
    return out


def fit_stiffness(
    windows: Sequence[TimeSeries],
    segment_length_m: float,
    *,
    mass_kg: float,
    damping_ratio: float = 1.0,
    n_boot: int,
    seed: int,
    **selection: float,
) -> pd.DataFrame:
    """Fit k1 (N/m) and k2 (N·m/rad) per phase from vertical-jump windows (docs/model.md §2).

    Parameters
    ----------
    windows
        Landing windows of the subject's vertical jumps (see :func:`leg_stiffness_series`).
    segment_length_m
        Thigh = shank length l (m), e.g. :func:`segment_length`.
    mass_kg
        Body mass (kg): the force scale (m g / standing force) and the ascent damping D
        (module docstring).
    damping_ratio
        ζ of D = 2 ζ sqrt(k_bar m) (docs/model.md §3: 1).
    n_boot
        Bootstrap resamples of the jumps (with replacement) for the 95 % percentile CIs.
    seed
        Seed of the bootstrap generator.
    **selection
        ``min_compression_m``, ``skip_s``, ``guard_s``, ``eccentric_speed_mps``,
        ``settle_speed_mps`` of
        :func:`leg_stiffness_series`.

    Returns
    -------
    DataFrame
        One row per phase: ``subject, phase, k1_N_per_m, k2_Nm_per_rad, r2`` (of the 1/k fit),
        ``n_samples, n_jumps``, ``k1_ci_low_N_per_m``, ``k1_ci_high_N_per_m``,
        ``k2_ci_low_Nm_per_rad``, ``k2_ci_high_Nm_per_rad`` and
        ``damping_Ns_per_m`` (mean ascent D used, concentric row only). Non-positive fitted
        coefficients give NaN stiffness; without a physical eccentric fit (both coefficients
        positive) the ascent damping is unknown and the concentric row is NaN too.
    """
    series = all_series(windows, mass_kg=mass_kg, **selection)
    if series.empty:
        raise JumplabError("no vertical jump has a usable landing (force and compression)")
    l = float(segment_length_m)
    point = _fit_once(series, l, mass_kg, damping_ratio)
    keys = series["key"].unique()
    rows_of = {k: np.flatnonzero(series["key"].to_numpy() == k) for k in keys}
    rng = np.random.default_rng(seed)
    boot = {p: [] for p in PHASES}
    for _ in range(n_boot):
        pick = rng.choice(keys, size=len(keys), replace=True)
        # the picked jumps' rows one after the other, each jump renumbered by its draw
        rows = np.concatenate([rows_of[k] for k in pick])
        draw = np.repeat(np.arange(len(pick)), [len(rows_of[k]) for k in pick])
        sample = series.iloc[rows].reset_index(drop=True).assign(key=draw)
        for phase, values in _fit_once(sample, l, mass_kg, damping_ratio).items():
            boot[phase].append(values[:2])
    subjects = {str(w.info.get("subject", "")) for w in windows}
    subject = subjects.pop() if len(subjects) == 1 else ",".join(sorted(subjects))
    rows = []
    for phase in PHASES:
        k1, k2, r2, n_samples, damping = point[phase]
        n_jumps = series.loc[series["phase"] == phase, "key"].nunique()
        draws = np.array(boot[phase], dtype=float).reshape(-1, 2)
        ci = [_percentiles(draws[:, j]) for j in range(2)]
        rows.append(
            {
                "subject": subject,
                "phase": phase,
                "k1_N_per_m": k1,
                "k2_Nm_per_rad": k2,
                "r2": r2,
                "n_samples": int(n_samples),
                "n_jumps": int(n_jumps),
                "k1_ci_low_N_per_m": ci[0][0],
                "k1_ci_high_N_per_m": ci[0][1],
                "k2_ci_low_Nm_per_rad": ci[1][0],
                "k2_ci_high_Nm_per_rad": ci[1][1],
                "damping_Ns_per_m": damping,
            }
        )
    return pd.DataFrame(rows, columns=FIT_COLUMNS)


def _percentiles(values: np.ndarray) -> tuple[float, float]:
    values = values[np.isfinite(values)]
    if values.size == 0:
        return float("nan"), float("nan")
    lo, hi = np.percentile(values, [2.5, 97.5])
    return float(lo), float(hi)


def all_series(windows: Sequence[TimeSeries], **options) -> pd.DataFrame:
    """:func:`leg_stiffness_series` of every window, concatenated, with ``key`` = window index.

    ``options`` go to :func:`leg_stiffness_series`; without ``mass_kg`` the force stays on the
    insoles' scale (:func:`calibrated` converts it).
    """
    parts = []
    for i, w in enumerate(windows):
        s = leg_stiffness_series(w, **options)
        if not s.empty:
            parts.append(s.assign(key=i))
    if not parts:
        return pd.DataFrame(columns=[*_MEASURED_COLUMNS, *_DERIVED_COLUMNS, "key"])
    return pd.concat(parts, ignore_index=True)


def model_stiffness(
    series: pd.DataFrame,
    k1_ecc_N_per_m: float,
    k2_ecc_Nm_per_rad: float,
    segment_length_m: float,
    *,
    mass_kg: float,
    damping_ratio: float = 1.0,
) -> np.ndarray:
    """Model-consistent stiffness (N/m) per sample: F/Δ (eccentric), (F + D r')/Δ (concentric).

    D per jump from the eccentric k1 (N/m), k2 (N·m/rad) and the knee angles at touchdown and at
    the lowest point (module docstring, docs/model.md §3).
    """
    a, b = 2.0 / k1_ecc_N_per_m, segment_length_m**2 / k2_ecc_Nm_per_rad
    return _model_stiffness(series, a, b, mass_kg, damping_ratio)[0]


def _model_stiffness(
    series: pd.DataFrame, a: float, b: float, mass_kg: float, damping_ratio: float
) -> tuple[np.ndarray, pd.Series]:
    """(model-consistent k per sample (N/m), D per jump key (N·s/m)) from eccentric (a, b)."""
    per_jump = series.groupby("key")[["knee_angle_td_rad", "knee_angle_lowest_rad"]].first()
    damping = _jump_damping(per_jump, a, b, mass_kg, damping_ratio)
    out = series["stiffness_N_per_m"].to_numpy(float).copy()
    con = (series["phase"] == PHASES[1]).to_numpy()
    part = series[con]
    d = damping.reindex(part["key"]).to_numpy()
    out[con] = (part["grf_N"].to_numpy() + d * part["r_dot_mps"].to_numpy()) / part[
        "compression_m"
    ].to_numpy()
    return out, damping
