"""Comparing control laws without confounding (docs/model.md §8): known effects planted in
synthetic landing tables are recovered, the confounder is adjusted for, legs are never counted
twice, and landings left out say why."""

import numpy as np
import pandas as pd
import pytest

from pipeline.report.tables import validate_table
from pipeline.torque_compare import (
    EXCLUDED_UNLABELLED,
    EXCLUDED_UNSTABLE,
    compare_laws,
    compared_landings,
    exclusion_counts,
)

EFFECT_KNEE, EFFECT_ANKLE = -18.0, -12.0  # N·m, planted


def landings_table(seed=0, n=40, subjects=("S1", "S2", "S3"), confounded=False, noise=8.0):
    """Forward landings of several subjects under none and buffer, both legs summed (and the
    left/right rows, which must not count), peaks linear in the touchdown state."""
    rng = np.random.default_rng(seed)
    rows = []
    for subject in subjects:
        level = rng.normal(0.0, 25.0)  # the subject's own level
        for condition in ("none", "buffer"):
            shift = 0.03 if (confounded and condition == "buffer") else 0.0
            for jump in range(1, n + 1):
                x0 = rng.normal(-0.05 + shift, 0.03)
                vx0 = rng.normal(0.7, 0.2)
                vy0 = rng.normal(-1.0, 0.1)
                law = condition == "buffer"
                knee = 200 + level - 900 * x0 + 40 * vx0 - 60 * vy0 + EFFECT_KNEE * law
                ankle = 150 + 0.5 * level + 700 * x0 - 20 * vx0 - 40 * vy0 + EFFECT_ANKLE * law
                base = {
                    "subject": subject,
                    "session": f"forward_{condition}",
                    "condition": condition,
                    "jump": jump,
                    "type": "forward",
                    "observed_stable": 1,
                    "x0_m": x0,
                    "vx0_mps": vx0,
                    "vy0_mps": vy0,
                    "peak_knee_at_edge": False,
                    "peak_ankle_at_edge": False,
                }
                knee += rng.normal(0, noise)
                ankle += rng.normal(0, noise)
                rows.append(
                    {**base, "leg": "both", "peak_knee_extensor_Nm": knee,
                     "peak_ankle_plantarflexor_Nm": ankle}
                )  # fmt: skip
                for leg, share in (("left", 0.52), ("right", 0.48)):
                    rows.append(
                        {**base, "leg": leg, "peak_knee_extensor_Nm": share * knee,
                         "peak_ankle_plantarflexor_Nm": share * ankle}
                    )  # fmt: skip
    return pd.DataFrame(rows)


def test_planted_effects_are_recovered_with_intervals_that_cover_them():
    table = landings_table()
    out = compare_laws(compared_landings(table, include="stable")).set_index("joint")
    assert validate_table("torque_comparison", out.reset_index()) == []
    for joint, planted in (("knee", EFFECT_KNEE), ("ankle", EFFECT_ANKLE)):
        row = out.loc[joint]
        assert row["controller"] == "buffer"
        assert row["n_landings"] == 240 and row["n_subjects"] == 3  # landings, not legs
        assert row["effect_Nm"] == pytest.approx(planted, abs=3.0)
        assert row["ci_low_pct"] < 100 * planted / row["baseline_Nm"] < row["ci_high_pct"]
        assert row["effect_pct"] == pytest.approx(100 * row["effect_Nm"] / row["baseline_Nm"])
        assert row["p_value"] < 1e-6
        assert row["method"].startswith("linear mixed model")


def test_a_confounded_touchdown_state_is_adjusted_for():
    """Buffer landings 3 cm further forward: the raw difference in means is mostly the x0
    effect (-900 N·m/m x 0.03 m = -27 N·m at the knee); the adjusted effect is the planted one."""
    table = landings_table(confounded=True, seed=1)
    both = table[table["leg"] == "both"]
    raw = both.groupby("condition")["peak_knee_extensor_Nm"].mean()
    assert raw["buffer"] - raw["none"] < EFFECT_KNEE - 15.0  # badly confounded
    out = compare_laws(compared_landings(table, include="stable")).set_index("joint")
    assert out.loc["knee", "effect_Nm"] == pytest.approx(EFFECT_KNEE, abs=3.0)
    assert out.loc["ankle", "effect_Nm"] == pytest.approx(EFFECT_ANKLE, abs=3.0)


def test_no_effect_gives_an_interval_around_zero():
    table = landings_table(seed=2)
    table.loc[table["condition"] == "buffer", "peak_knee_extensor_Nm"] -= EFFECT_KNEE * np.where(
        table.loc[table["condition"] == "buffer", "leg"] == "both", 1.0, 0.5
    )
    row = compare_laws(compared_landings(table, include="stable")).set_index("joint").loc["knee"]
    assert row["ci_low_pct"] < 0 < row["ci_high_pct"] and row["p_value"] > 0.05


def test_one_subject_is_plain_ols():
    table = landings_table(subjects=("S1",), seed=3)
    out = compare_laws(compared_landings(table, include="stable"))
    assert (out["method"].str.startswith("OLS (one subject)")).all()
    assert out.set_index("joint").loc["knee", "effect_Nm"] == pytest.approx(EFFECT_KNEE, abs=5.0)


def test_unstable_and_unlabelled_landings_are_left_out_and_counted():
    table = landings_table(n=10, seed=4)
    table.loc[table["jump"] == 1, "observed_stable"] = 0  # a recovery step, every condition
    table.loc[(table["jump"] == 2) & (table["condition"] == "buffer"), "observed_stable"] = pd.NA
    table.loc[table["jump"] == 3, "x0_m"] = np.nan  # no touchdown state measured
    stable = compared_landings(table, include="stable")
    assert len(stable) == 2 * 3 * 10  # the 'both' rows only
    reasons = stable.set_index(["subject", "condition", "jump"])["reason"]
    assert reasons[("S1", "none", 1)] == EXCLUDED_UNSTABLE
    assert reasons[("S1", "buffer", 2)] == EXCLUDED_UNLABELLED
    assert reasons[("S1", "none", 2)] == ""
    counts = exclusion_counts(stable).set_index(["condition", "reason"])["n_landings"]
    assert counts[("none", "compared")] == 3 * 8 and counts[("buffer", "compared")] == 3 * 7
    assert counts[("none", EXCLUDED_UNSTABLE)] == 3
    everything = compared_landings(table, include="all")
    assert everything["included"].sum() == 2 * 3 * 9  # only the unmeasured ones are left out
    assert compare_laws(stable)["n_landings"].tolist() == [45, 45]


def test_vertical_landings_never_enter_the_comparison():
    table = landings_table(n=10, seed=5)
    vertical = table[table["condition"] == "none"].assign(type="vertical", session="vertical")
    vertical["peak_knee_extensor_Nm"] += 500.0
    mixed = pd.concat([table, vertical], ignore_index=True)
    with_vertical = compare_laws(compared_landings(mixed, include="stable"))
    without = compare_laws(compared_landings(table, include="stable"))
    pd.testing.assert_frame_equal(with_vertical, without)
