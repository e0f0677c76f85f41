"""The effect of each treadmill control law on landing-phase peak moments, without
confounding (docs/model.md §8, "Comparing control laws").

Unit of analysis: the landing. Both legs are summed per landing (``leg = "both"`` rows of the
torque table), never counted as two samples. Only forward landings are compared (vertical
landings have no belt condition), by default only those observed stable (a landing with a
recovery step is a different movement). For each law against ``none`` and each joint, a linear
mixed model (statsmodels ``MixedLM``, REML)::

    peak = b0 + b_law [law] + b1 x0 + b2 vx0 + b3 vy0 + u_subject + e

with the touchdown state centred on the compared landings' mean (so ``b0`` is the uncontrolled
peak at the mean touchdown state), a random intercept per subject and the law's effect
``b_law`` (N·m) with its Wald 95 % interval and p-value. ``effect_pct`` and its interval are
``b_law`` over ``b0`` (``b0`` taken as known). When the mixed model cannot be fitted (it did not
converge) the subjects enter as fixed effects (OLS); with one subject, plain OLS. ``method``
says which.
"""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd

from pipeline.model.controllers import CONTROLLERS, NO_CONTROL

COMPARISON_COLUMNS = [
    "joint",
    "controller",
    "baseline_Nm",
    "effect_Nm",
    "effect_pct",
    "ci_low_pct",
    "ci_high_pct",
    "p_value",
    "n_landings",
    "n_subjects",
    "method",
]
PEAKS = {"knee": "peak_knee_extensor_Nm", "ankle": "peak_ankle_plantarflexor_Nm"}
COVARIATES = ("x0_m", "vx0_mps", "vy0_mps")
INCLUDE = ("stable", "all")
MODEL = "peak ~ law + x0 + vx0 + vy0"
EXCLUDED_UNSTABLE = "observed unstable (recovery step or balance loss)"
EXCLUDED_UNLABELLED = "no observed stability label"
EXCLUDED_UNMEASURED = "peak moment or touchdown state not measured"
LANDING_COLUMNS = [
    "subject",
    "session",
    "condition",
    "jump",
    "observed_stable",
    *COVARIATES,
    *PEAKS.values(),
    "peak_knee_at_edge",
    "peak_ankle_at_edge",
    "included",
    "reason",
]


def compared_landings(torques: pd.DataFrame, *, include: str) -> pd.DataFrame:
    """Every forward landing of the torque table (both legs summed) with ``included`` and the
    ``reason`` it is left out ("" when included); columns :data:`LANDING_COLUMNS`."""
    if include not in INCLUDE:
        raise ValueError(f"include must be one of {INCLUDE}, not {include!r}")
    rows = torques[(torques["type"] == "forward") & (torques["leg"] == "both")].copy()
    measured = rows[[*COVARIATES, *PEAKS.values()]].notna().all(axis=1)
    stable = rows["observed_stable"]
    reason = np.where(~measured, EXCLUDED_UNMEASURED, "")
    if include == "stable":
        reason = np.where((reason == "") & stable.isna(), EXCLUDED_UNLABELLED, reason)
        reason = np.where((reason == "") & (stable.fillna(1) != 1), EXCLUDED_UNSTABLE, reason)
    rows["reason"] = reason
    rows["included"] = reason == ""
    return rows[LANDING_COLUMNS].reset_index(drop=True)


def exclusion_counts(landings: pd.DataFrame) -> pd.DataFrame:
    """Landings per condition: compared, and left out by reason (``condition, reason, n``)."""
    reason = landings["reason"].where(~landings["included"], "compared")
    counts = landings.assign(reason=reason).groupby(["condition", "reason"]).size()
    return counts.rename("n_landings").reset_index()


def compare_laws(landings: pd.DataFrame) -> pd.DataFrame:
    """The effect of each law on each joint's peak (module docstring), from the ``included``
    rows of :func:`compared_landings`; columns :data:`COMPARISON_COLUMNS`."""
    kept = landings[landings["included"]]
    laws = [c for c in CONTROLLERS if c != NO_CONTROL and c in set(kept["condition"])]
    rows = []
    for law in laws:
        data = kept[kept["condition"].isin([NO_CONTROL, law])]
        for joint, column in PEAKS.items():
            rows.append({"joint": joint, "controller": law, **_effect(data, column, law)})
    return pd.DataFrame(rows, columns=COMPARISON_COLUMNS)


def _effect(data: pd.DataFrame, column: str, law: str) -> dict:
    n_subjects = int(data["subject"].nunique())
    counts = data["condition"].value_counts()
    out = {"n_landings": len(data), "n_subjects": n_subjects}
    nan = dict.fromkeys(
        ("baseline_Nm", "effect_Nm", "effect_pct", "ci_low_pct", "ci_high_pct", "p_value"), np.nan
    )
    if counts.get(NO_CONTROL, 0) < 3 or counts.get(law, 0) < 3:
        return {**out, **nan, "method": "not compared: fewer than 3 landings in a condition"}
    frame = pd.DataFrame(
        {
            "peak": data[column].to_numpy(float),
            "law": (data["condition"] == law).to_numpy(float),
            "subject": data["subject"].astype(str).to_numpy(),
            **{c.split("_")[0]: _centred(data[c]) for c in COVARIATES},
        }
    )
    fit, method = _fit(frame, n_subjects)
    effect = float(fit.params["law"])
    low, high = (float(v) for v in fit.conf_int().loc["law"])
    at_mean = frame.assign(law=0.0, x0=0.0, vx0=0.0, vy0=0.0)
    baseline = float(np.mean(fit.predict(at_mean)))
    return {
        **out,
        "baseline_Nm": baseline,
        "effect_Nm": effect,
        "effect_pct": 100.0 * effect / baseline,
        "ci_low_pct": 100.0 * low / baseline,
        "ci_high_pct": 100.0 * high / baseline,
        "p_value": float(fit.pvalues["law"]),
        "method": method,
    }


def _centred(values: pd.Series) -> np.ndarray:
    v = values.to_numpy(float)
    return v - v.mean()


def _fit(frame: pd.DataFrame, n_subjects: int):
    """The fitted model and its description (module docstring)."""
    import statsmodels.formula.api as smf

    if n_subjects >= 2:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                fit = smf.mixedlm(MODEL, frame, groups=frame["subject"]).fit(reml=True)
            except (np.linalg.LinAlgError, ValueError):
                fit = None
        trouble = [w for w in caught if "converge" in str(w.message).lower()]
        if fit is not None and fit.converged and not trouble:
            return fit, (
                f"linear mixed model (statsmodels MixedLM, REML): {MODEL}, random intercept "
                "per subject; touchdown state centred; both legs per landing"
            )
        ols = smf.ols(f"{MODEL} + C(subject)", frame).fit()
        return ols, (
            f"OLS with a fixed effect per subject (the mixed model did not converge): {MODEL}; "
            "touchdown state centred; both legs per landing"
        )
    return smf.ols(MODEL, frame).fit(), (
        f"OLS (one subject): {MODEL}; touchdown state centred; both legs per landing"
    )


def sensitivity_summary(sensitivity: pd.DataFrame, landings: pd.DataFrame) -> pd.DataFrame:
    """Mean peak knee and ankle moments (N·m) of the compared landings per condition at every
    cut-off of the torque stage's sensitivity table (``cutoff_hz`` 0 = unfiltered)."""
    key = ["subject", "session", "jump"]
    kept = landings.loc[landings["included"], key]
    rows = sensitivity.merge(kept, on=key)
    table = (
        rows.groupby(["condition", "cutoff_hz"])[list(PEAKS.values())]
        .mean()
        .reset_index()
        .rename(columns={c: f"mean_{c}" for c in PEAKS.values()})
    )
    counts = rows.groupby(["condition", "cutoff_hz"]).size().rename("n_landings").reset_index()
    return table.merge(counts, on=["condition", "cutoff_hz"])


def effects_figure(comparison: pd.DataFrame, *, title: str = ""):
    """Adjusted effect (% of the uncontrolled peak) of each law on each joint with its 95 %
    interval (paper Fig. 13 style)."""
    from pipeline import figures
    from pipeline.model.controllers import law_colour

    fig, axes = figures.new_figure(1, 1, height_in=2.6, margins_in={"left": 1.5, "top": 0.15})
    ax = axes[0, 0]
    shown = comparison.dropna(subset=["effect_pct"]).reset_index(drop=True)
    for i, row in shown.iterrows():
        colour = law_colour(row["controller"], "k")
        ax.errorbar(
            row["effect_pct"],
            i,
            xerr=[
                [row["effect_pct"] - row["ci_low_pct"]],
                [row["ci_high_pct"] - row["effect_pct"]],
            ],
            fmt="o",
            color=colour,
            capsize=3,
        )
    ax.axvline(0.0, color="k", lw=0.8)
    ax.set_yticks(range(len(shown)))
    ax.set_yticklabels(
        [f"{r.joint}, {r.controller} (n = {r.n_landings})" for r in shown.itertuples()]
    )
    ax.invert_yaxis()
    figures.label(ax, "effect on the peak moment vs no control (%, 95 % CI)", "", title or None)
    return fig


def compared_curves(curves, landings: pd.DataFrame) -> list:
    """The moment curves (:class:`~pipeline.timeseries.TimeSeries` with the landing window's
    ``info``) of the landings that :func:`compared_landings` included, in order."""
    kept = set(
        landings.loc[landings["included"], ["subject", "session", "jump"]].itertuples(
            index=False, name=None
        )
    )
    return [c for c in curves if (c.info["subject"], c.info["session"], c.info["jump"]) in kept]
