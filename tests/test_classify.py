"""Stable domains and stability classification (docs/model.md §6, paper Fig. 5 and 11)."""

import numpy as np
import pandas as pd
import pytest

from pipeline.classify import (
    METRIC_COLUMNS,
    classification_figure,
    classification_metrics,
    classify_landings,
    domain_ranges,
    subject_domain,
)
from pipeline.errors import JumplabError
from pipeline.model.domain import verdicts
from pipeline.model.params import ModelParams
from pipeline.model.simulate import simulate_landing
from pipeline.stats import wilson_interval

PARAMS = ModelParams.for_table1_subject(1)


def forward_table(n_per_condition=12, conditions=("none", "buffer"), seed=0):
    """Forward landings spread across the stable-domain boundary, two subjects."""
    rng = np.random.default_rng(seed)
    parts = []
    for condition in conditions:
        n = n_per_condition
        parts.append(
            pd.DataFrame(
                {
                    "subject": rng.choice(["S1", "S2"], n),
                    "condition": condition,
                    "type": "forward",
                    "x0_m": rng.uniform(-0.15, 0.15, n),
                    "vx0_mps": rng.uniform(0.0, 1.4, n),
                    "vy0_mps": rng.uniform(-1.4, -0.7, n),
                }
            )
        )
    table = pd.concat(parts, ignore_index=True)
    table["jump"] = np.arange(1, len(table) + 1)
    return table


def with_reference_labels(table):
    """observed_stable = the reference (DOP853) model's verdict of each landing at the
    subject's reference vy0 (the state the classification uses)."""
    labels = [
        int(simulate_landing(PARAMS, row.x0_m, row.vx0_mps, row.condition).stable)
        for row in table.itertuples()
    ]
    return table.assign(observed_stable=labels)


@pytest.fixture(scope="module")
def labelled():
    return with_reference_labels(forward_table())


def test_model_own_verdicts_give_accuracy_one(labelled):
    result = classify_landings(PARAMS, labelled)
    assert result["predicted_stable"].dtype == "Int64"
    metrics = classification_metrics(result)
    assert list(metrics.columns) == METRIC_COLUMNS
    assert (metrics["accuracy"] == 1.0).all()
    assert set(metrics["scope"]) == {"overall", "condition", "subject"}
    overall = metrics[metrics["scope"] == "overall"].iloc[0]
    assert overall["n"] == len(labelled)
    assert 0 < overall["tp"] < len(labelled)  # both classes present: a real test
    assert overall["fp"] == overall["fn"] == 0


@pytest.mark.parametrize("k", [1, 3, 7])
def test_flipping_k_labels_lowers_accuracy_by_k_over_n(labelled, k):
    result = classify_landings(PARAMS, labelled)
    flip = np.random.default_rng(k).choice(len(result), size=k, replace=False)
    result.loc[flip, "observed_stable"] = 1 - result.loc[flip, "observed_stable"]
    overall = classification_metrics(result).iloc[0]
    n = len(result)
    assert overall["accuracy"] == pytest.approx(1 - k / n, abs=1e-12)
    assert overall["fp"] + overall["fn"] == k


def test_metrics_match_a_hand_counted_confusion_matrix():
    observed = [1, 1, 0, 0, 0, 1, 1, 0, 1, 1]
    predicted = [1, 0, 0, 1, 0, 1, 0, 0, 1, 1]
    condition = ["none"] * 5 + ["buffer"] * 5
    subject = ["S1", "S2"] * 5
    table = pd.DataFrame(
        {
            "observed_stable": observed,
            "predicted_stable": pd.array(predicted, dtype="Int64"),
            "condition": condition,
            "subject": subject,
        }
    )
    metrics = classification_metrics(table).set_index(["scope", "group"])

    def counts(pick):
        o = [v for v, p in zip(observed, pick, strict=True) if p]
        q = [v for v, p in zip(predicted, pick, strict=True) if p]
        tp = sum(a == 0 and b == 0 for a, b in zip(o, q, strict=True))
        fn = sum(a == 0 and b == 1 for a, b in zip(o, q, strict=True))
        tn = sum(a == 1 and b == 1 for a, b in zip(o, q, strict=True))
        fp = sum(a == 1 and b == 0 for a, b in zip(o, q, strict=True))
        return tp, fp, tn, fn

    groups = {
        ("overall", "all"): [True] * 10,
        ("condition", "none"): [c == "none" for c in condition],
        ("condition", "buffer"): [c == "buffer" for c in condition],
        ("subject", "S1"): [s == "S1" for s in subject],
        ("subject", "S2"): [s == "S2" for s in subject],
    }
    for key, pick in groups.items():
        tp, fp, tn, fn = counts(pick)
        row = metrics.loc[key]
        assert (row["tp"], row["fp"], row["tn"], row["fn"]) == (tp, fp, tn, fn), key
        n = tp + fp + tn + fn
        assert row["n"] == n
        assert row["accuracy"] == pytest.approx((tp + tn) / n)
        assert row["positive"] == "unstable"
        assert (row["accuracy_low"], row["accuracy_high"]) == wilson_interval(tp + tn, n)
        assert row["n_subjects"] == len({s for s, p in zip(subject, pick, strict=True) if p})
        recalls = [
            r
            for r in (tp / (tp + fn) if tp + fn else None, tn / (tn + fp) if tn + fp else None)
            if r is not None
        ]
        assert row["balanced_accuracy"] == pytest.approx(sum(recalls) / len(recalls))


def test_vertical_and_incomplete_rows_are_not_classified():
    table = forward_table(3, conditions=("none",)).assign(observed_stable=1)
    table.loc[0, "type"] = "vertical"
    table.loc[1, "x0_m"] = np.nan
    result = classify_landings(PARAMS, table)
    assert result["predicted_stable"].isna().tolist()[:2] == [True, True]
    assert result["predicted_stable"].notna().sum() == len(table) - 2
    assert classification_metrics(result).iloc[0]["n"] == len(table) - 2
    with pytest.raises(JumplabError, match="condition"):
        classify_landings(PARAMS, table.assign(condition="sand"))


def test_subject_domain_spans_the_data_and_matches_point_verdicts():
    table = forward_table(10, conditions=("none",))
    (x_lo, x_hi), (v_lo, v_hi) = domain_ranges(table, margin=0.2)
    span_x = table["x0_m"].max() - table["x0_m"].min()
    assert x_lo == pytest.approx(table["x0_m"].min() - 0.2 * span_x)
    assert v_hi == pytest.approx(table["vx0_mps"].max() + 0.2 * np.ptp(table["vx0_mps"]))
    domains = subject_domain(PARAMS, table, ("none", "buffer"), n=15, margin=0.2)
    assert set(domains) == {"none", "buffer"}
    for controller, dom in domains.items():
        assert dom.stable.shape == (15, 15)
        # the x0 grid starts at the data range and grows until no bound is on its edge
        assert dom.x0_m[0] <= x_lo + 1e-12 and dom.x0_m[-1] >= x_hi - 1e-12
        assert dom.vx0_mps[-1] == pytest.approx(v_hi)
        b = dom.boundaries
        reach = 0.6 * PARAMS.touchdown_height_m
        assert not (b["lower_clipped"] & (dom.x0_m[0] > -reach + 1e-9)).any()
        assert not (b["upper_clipped"] & (dom.x0_m[-1] < reach - 1e-9)).any()
        gx, gv = np.meshgrid(dom.x0_m, dom.vx0_mps)
        np.testing.assert_array_equal(dom.stable, verdicts(PARAMS, controller, gx, gv))
        assert dom.stable.any() and not dom.stable.all()


def test_landings_inside_the_shaded_domain_are_predicted_stable(tmp_path, labelled):
    """On the figure's own data: each plotted landing that lies inside the shaded stable area
    of its panel (with a grid cell of margin, as the shading interpolates between grid points)
    is drawn as predicted stable (green), and each one outside as predicted unstable."""
    from matplotlib.colors import to_rgba

    from pipeline.figures import save

    table = classify_landings(PARAMS, labelled)
    domains = subject_domain(PARAMS, table, ("none", "buffer"), n=41, margin=0.2)
    fig = classification_figure(domains, table)
    green, red = to_rgba("tab:green"), to_rgba("tab:red")
    checked = {"inside": 0, "outside": 0}
    for ax, condition in zip(fig.axes, ("none", "buffer"), strict=True):
        assert ax.get_xlabel() == "x0: CoM − ankle at touchdown (m)"
        assert ax.get_ylabel().endswith("(m/s)")
        dom = domains[condition]
        dx, dv = np.diff(dom.x0_m[:2])[0], np.diff(dom.vx0_mps[:2])[0]
        shaded = [p for c in ax.collections if hasattr(c, "levels") for p in c.get_paths()]
        assert shaded

        for coll in ax.collections:
            if hasattr(coll, "levels"):
                continue
            colour = tuple(coll.get_facecolor()[0]) if len(coll.get_facecolor()) else None
            colour = colour or tuple(coll.get_edgecolor()[0])
            for x, v in coll.get_offsets():
                ring = [(x + a * dx, v + b * dv) for a in (-1, 0, 1) for b in (-1, 0, 1)]
                flags = [any(p.contains_point(q) for p in shaded) for q in ring]
                if all(flags):
                    assert colour == green, (condition, x, v)
                    checked["inside"] += 1
                elif not any(flags):
                    assert colour == red, (condition, x, v)
                    checked["outside"] += 1
    assert checked["inside"] >= 5 and checked["outside"] >= 5, checked
    assert save(fig, tmp_path / "classify.png").stat().st_size > 10_000
