"""Stable domains per subject and stability classification of observed landings (docs/model.md §6).

- :func:`subject_domain`: the model's stable domain over the (x0, vx0) range the subject's
  forward jumps cover, per control law (paper Fig. 5, 8, 11).
- :func:`classify_landings`: the model verdict for each forward landing at its own (x0, vx0)
  and the subject's reference vertical state (vy0 = ``params.vy0_mps``, y0 =
  ``params.touchdown_height_m``, the subject's means), under the control law of its session's
  condition (``none``/``force``/``buffer``): exactly the verdict of the domain drawn under the
  landing in the classification figure (one domain per verdict).
- :func:`classification_metrics`: agreement of the prediction with the observed label
  ``observed_stable`` (landings stage: no step, no balancing movement; never the model's own
  verdict). The paper reports 93.0 % accuracy.

Confusion-matrix convention: **positive = unstable** (the event a lab wants to catch; the
``positive`` column of the table says so):
``tp`` observed unstable and predicted unstable, ``fp`` observed stable but predicted unstable,
``tn`` both stable, ``fn`` observed unstable but predicted stable. ``sensitivity`` = tp / (tp +
fn) (unstable landings caught), ``specificity`` = tn / (tn + fp); ``balanced_accuracy`` is
their mean over the classes present (one class only: that class's recall). The unit of analysis
is the landing; ``accuracy_low``/``accuracy_high`` are Wilson 95 % intervals over the landings
of the row (:func:`pipeline.stats.wilson_interval`), which treat a subject's landings as
independent trials of that subject; the overall row pools subjects (``n_subjects`` says how
many) and is no population estimate.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

from pipeline.errors import JumplabError
from pipeline.model.controllers import NO_CONTROL
from pipeline.model.params import ModelParams
from pipeline.stats import wilson_interval

METRIC_COLUMNS = [
    "scope",
    "group",
    "positive",
    "n_subjects",
    "n",
    "tp",
    "fp",
    "tn",
    "fn",
    "accuracy",
    "accuracy_low",
    "accuracy_high",
    "balanced_accuracy",
    "sensitivity",
    "specificity",
]

MAX_GROWTH = 4
REACH_SHARE = 0.6
"""The domain grid grows at most MAX_GROWTH times and to |x0| < REACH_SHARE * touchdown height."""
MIN_PAD_X0_M = 0.02
MIN_PAD_VX0_MPS = 0.1
"""Smallest padding of the domain range on each side (m, m/s), for data with no spread."""


def _forward(table: pd.DataFrame) -> pd.Series:
    """Rows that are forward jumps with finite x0, vx0 and vy0."""
    for col in ("type", "x0_m", "vx0_mps", "vy0_mps"):
        if col not in table.columns:
            raise JumplabError(f"the landings table lacks the column {col!r}")
    finite = (
        np.isfinite(table["x0_m"].to_numpy(float))
        & np.isfinite(table["vx0_mps"].to_numpy(float))
        & np.isfinite(table["vy0_mps"].to_numpy(float))
    )
    return (table["type"] == "forward") & finite


def domain_ranges(
    table: pd.DataFrame, *, margin: float
) -> tuple[tuple[float, float], tuple[float, float]]:
    """((x0_lo, x0_hi), (vx0_lo, vx0_hi)) covering the forward jumps plus ``margin`` of the span.

    Each side is padded by ``margin`` times the data's span (at least 0.02 m and 0.1 m/s).
    """
    rows = table[_forward(table)]
    if rows.empty:
        raise JumplabError("no forward jump with a finite touchdown state to span a domain")
    out = []
    for col, floor in (("x0_m", MIN_PAD_X0_M), ("vx0_mps", MIN_PAD_VX0_MPS)):
        lo, hi = float(rows[col].min()), float(rows[col].max())
        pad = max(margin * (hi - lo), floor)
        out.append((lo - pad, hi + pad))
    return out[0], out[1]


def subject_domain(
    params: ModelParams,
    table: pd.DataFrame,
    controllers: Sequence[str] = (NO_CONTROL,),
    *,
    n: int,
    margin: float,
) -> dict:
    """Stable domain per control law over the range of the subject's forward jumps (§6).

    The x0 range grows (by half its span on the clipped side, at most ``MAX_GROWTH`` times,
    never beyond the leg's reach ``|x0| < 0.6 r0``) until no bound of any row lies on the
    grid edge; bounds still clipped after that are flagged in ``boundaries``
    (:mod:`pipeline.model.domain`) and are not drawn as bounds.

    Parameters
    ----------
    params
        Subject model parameters (y0 and vy0 of the domain: ``touchdown_height_m``,
        ``vy0_mps``, the subject's means).
    table
        The subject's landings table.
    controllers
        Control laws (docs/model.md §5).
    n
        Grid points per axis (n × n landings per law, plus boundary refinement).
    margin
        Padding of the data range, as a fraction of its span (:func:`domain_ranges`).

    Returns
    -------
    dict
        ``{controller: pipeline.model.domain.StableDomain}``.
    """
    from pipeline.model.domain import stable_domain

    (x_lo, x_hi), (v_lo, v_hi) = domain_ranges(table, margin=margin)
    vx0 = np.linspace(v_lo, v_hi, n)
    reach = REACH_SHARE * params.touchdown_height_m
    out = {}
    for c in controllers:
        lo, hi = x_lo, x_hi
        for _ in range(MAX_GROWTH + 1):
            dom = stable_domain(params, c, np.linspace(lo, hi, n), vx0)
            b = dom.boundaries
            grow_lo = bool(b["lower_clipped"].any()) and lo > -reach
            grow_hi = bool(b["upper_clipped"].any()) and hi < reach
            if not (grow_lo or grow_hi):
                break
            span = hi - lo
            lo = max(lo - 0.5 * span, -reach) if grow_lo else lo
            hi = min(hi + 0.5 * span, reach) if grow_hi else hi
        out[c] = dom
    return out


def classify_landings(params: ModelParams, table: pd.DataFrame) -> pd.DataFrame:
    """The table with ``predicted_stable`` (Int64 1/0; <NA> for rows not classified).

    Each forward landing with a finite touchdown state is judged by
    :func:`pipeline.model.domain.verdicts` at its own (x0, vx0) with the subject's reference
    vy0 = ``params.vy0_mps`` and y0 = ``params.touchdown_height_m`` (the state of the drawn
    domain), under the control law named by its ``condition``.
    Vertical jumps and rows without a touchdown state are not classified.
    """
    from pipeline.model.controllers import CONTROLLERS
    from pipeline.model.domain import verdicts

    out = table.copy()
    predicted = pd.array([pd.NA] * len(table), dtype="Int64")
    rows = _forward(table).to_numpy()
    if "condition" not in table.columns:
        raise JumplabError("the landings table lacks the column 'condition'")
    for condition in pd.unique(table.loc[rows, "condition"]):
        if condition not in CONTROLLERS:
            raise JumplabError(
                f"condition {condition!r} is not a control law "
                f"(expected one of {', '.join(CONTROLLERS)})"
            )
        pick = rows & (table["condition"] == condition).to_numpy()
        part = table[pick]
        stable = verdicts(
            params,
            condition,
            part["x0_m"].to_numpy(float),
            part["vx0_mps"].to_numpy(float),
        )
        predicted[np.flatnonzero(pick)] = stable.astype(int)
    out["predicted_stable"] = predicted
    return out


def _metrics(observed: np.ndarray, predicted: np.ndarray) -> dict[str, float]:
    """Confusion counts and rates with positive = unstable (0) (module docstring)."""
    unstable_obs, unstable_pred = observed == 0, predicted == 0
    tp = int(np.sum(unstable_obs & unstable_pred))
    fn = int(np.sum(unstable_obs & ~unstable_pred))
    tn = int(np.sum(~unstable_obs & ~unstable_pred))
    fp = int(np.sum(~unstable_obs & unstable_pred))
    n = tp + fn + tn + fp
    sensitivity = tp / (tp + fn) if tp + fn else float("nan")
    specificity = tn / (tn + fp) if tn + fp else float("nan")
    recalls = [v for v in (sensitivity, specificity) if np.isfinite(v)]
    low, high = wilson_interval(tp + tn, n)
    return {
        "positive": "unstable",
        "n": n,
        "tp": tp,
        "fp": fp,
        "tn": tn,
        "fn": fn,
        "accuracy": (tp + tn) / n if n else float("nan"),
        "accuracy_low": low,
        "accuracy_high": high,
        "balanced_accuracy": float(np.mean(recalls)) if recalls else float("nan"),
        "sensitivity": sensitivity,
        "specificity": specificity,
    }


def classification_metrics(table: pd.DataFrame) -> pd.DataFrame:
    """Accuracy, balanced accuracy and confusion counts of ``predicted_stable`` vs
    ``observed_stable``: overall, per condition and per subject (module docstring).

    Rows lacking either label are left out. Columns: ``scope`` ("overall", "condition",
    "subject"), ``group`` (the condition or subject; "all" overall), ``n, tp, fp, tn, fn,
    accuracy, balanced_accuracy, sensitivity, specificity``.
    """
    for col in ("observed_stable", "predicted_stable"):
        if col not in table.columns:
            raise JumplabError(f"the landings table lacks the column {col!r}")
    both = table["observed_stable"].notna() & table["predicted_stable"].notna()
    data = table[both]
    observed = data["observed_stable"].astype(int).to_numpy()
    predicted = data["predicted_stable"].astype(int).to_numpy()
    subjects = data["subject"].astype(str).to_numpy() if "subject" in data.columns else None

    def n_subjects(pick) -> int:
        return len(set(subjects[pick])) if subjects is not None else 1

    everything = np.ones(len(data), dtype=bool)
    rows = [
        {
            "scope": "overall",
            "group": "all",
            "n_subjects": n_subjects(everything),
            **_metrics(observed, predicted),
        }
    ]
    for scope in ("condition", "subject"):
        if scope not in data.columns:
            continue
        keys = data[scope].astype(str).to_numpy()
        for group in sorted(set(keys)):
            pick = keys == group
            rows.append(
                {
                    "scope": scope,
                    "group": group,
                    "n_subjects": n_subjects(pick),
                    **_metrics(observed[pick], predicted[pick]),
                }
            )
    return pd.DataFrame(rows, columns=METRIC_COLUMNS)


def classification_figure(domains: Mapping[str, object], table: pd.DataFrame, *, title: str = ""):
    """Paper Fig. 5 / 11: per condition (panel) the stable domain of its control law — the very
    domain its landings are classified against (:func:`classify_landings`) — with the
    landings at (x0, vx0): marker = observed (star stable, cross unstable), colour = predicted
    (green stable, red unstable)."""
    from pipeline.domain_figure import VX0_LABEL, X0_LABEL, draw_domain
    from pipeline.figures import label, new_figure
    from pipeline.model.controllers import law_colour

    rows = table[_forward(table) & table["condition"].isin(list(domains))]
    conditions = [c for c in domains if (rows["condition"] == c).any()] or [next(iter(domains))]
    fig, axes = new_figure(1, len(conditions), height_in=4.2, margins_in={"top": 0.55})
    for ax, condition in zip(axes[0], conditions, strict=True):
        dom = domains[condition]
        draw_domain(ax, dom, colour=law_colour(condition, "tab:blue"), shade=True)
        part = rows[rows["condition"] == condition]
        obs = part["observed_stable"].astype(float)
        pred = part["predicted_stable"].astype(float)
        for o_value, marker, o_text in ((1, "*", "stable"), (0, "x", "unstable")):
            for p_value, colour, p_text in ((1, "tab:green", "stable"), (0, "tab:red", "unstable")):
                pick = part[(obs == o_value) & (pred == p_value)]
                if len(pick):
                    ax.scatter(pick["x0_m"], pick["vx0_mps"], marker=marker, color=colour,
                               s=36 if marker == "*" else 24,
                               label=f"observed {o_text}, predicted {p_text}")  # fmt: skip
        ax.set_xlim(dom.x0_m[0], dom.x0_m[-1])
        ax.set_ylim(dom.vx0_mps[0], dom.vx0_mps[-1])
        label(ax, X0_LABEL, VX0_LABEL)
        ax.legend(loc="best", fontsize=6)
        ax.set_title(f"{condition}: at the subject's vy0 and y0", loc="left", fontsize=8)
    fig.suptitle(title or "Observed landings over the stable domain they are classified with")
    return fig
