"""Landing-condition clusters and model comparison (docs/model.md §7, paper Fig. 4)."""

import numpy as np
import pandas as pd
import pytest

from pipeline.clusters import (
    cluster_landings,
    compare_with_model,
    comparison_figure,
    model_window,
)
from pipeline.constants import GRAVITY_MPS2
from pipeline.errors import JumplabError
from pipeline.model.params import ModelParams
from pipeline.model.simulate import simulate_landing

PARAMS = ModelParams.for_table1_subject(1)
WINDOW_TIME = np.round(np.arange(-0.2, 2.0 + 1e-9, 0.01) * 100) / 100


def landing_table(x0, vx0, *, vy0=-1.0, y0=None, types=None, stable=1):
    n = len(x0)
    return pd.DataFrame(
        {
            "subject": "S1",
            "jump": np.arange(1, n + 1),
            "type": types if types is not None else ["forward"] * n,
            "x0_m": x0,
            "vx0_mps": vx0,
            "vy0_mps": np.broadcast_to(vy0, n).astype(float),
            "y0_m": np.broadcast_to(PARAMS.touchdown_height_m if y0 is None else y0, n).astype(
                float
            ),
            "observed_stable": np.broadcast_to(stable, n),
        }
    )


def blobs(centres, n_per, spread, seed):
    rng = np.random.default_rng(seed)
    points, truth = [], []
    for k, (cx, cv) in enumerate(centres):
        points.append(
            np.column_stack(
                [
                    cx + spread[0] * rng.standard_normal(n_per),
                    cv + spread[1] * rng.standard_normal(n_per),
                ]
            )
        )
        truth += [k] * n_per
    points = np.vstack(points)
    order = rng.permutation(len(points))
    return points[order], np.asarray(truth)[order]


def test_same_seed_same_labels():
    points, _ = blobs([(0.0, 0.8), (0.05, 1.0), (0.1, 1.2)], 15, (0.04, 0.15), seed=1)
    table = landing_table(points[:, 0], points[:, 1])
    a = cluster_landings(table, n_clusters=None, seed=7)
    b = cluster_landings(table, n_clusters=None, seed=7)
    assert a.n_clusters == b.n_clusters
    np.testing.assert_array_equal(a.table["cluster"], b.table["cluster"])
    assert a.silhouette == b.silhouette


def test_separated_blobs_recovered_exactly_with_silhouette_choice():
    centres = [(-0.05, 0.6), (0.08, 0.9), (0.0, 1.4)]  # distinct vx0: numbering follows vx0
    points, truth = blobs(centres, 12, (0.004, 0.02), seed=2)
    table = landing_table(points[:, 0], points[:, 1])
    result = cluster_landings(table, n_clusters=None, k_range=(2, 6), seed=0)
    assert result.n_clusters == 3
    assert set(result.silhouette) == {2, 3, 4, 5, 6}
    assert max(result.silhouette, key=result.silhouette.get) == 3
    np.testing.assert_array_equal(result.table["cluster"].to_numpy(), truth)
    summary = result.summary.set_index("cluster")
    for k in range(len(centres)):
        member = points[truth == k]
        assert summary.loc[k, "centre_x0_m"] == pytest.approx(member[:, 0].mean())
        assert summary.loc[k, "vx0_sd_mps"] == pytest.approx(member[:, 1].std(ddof=1))
        assert summary.loc[k, "n_jumps"] == 12


def test_core_jumps_are_within_one_sd_on_both_axes():
    points, truth = blobs([(0.0, 0.7), (0.1, 1.3)], 20, (0.01, 0.05), seed=3)
    table = landing_table(points[:, 0], points[:, 1])
    result = cluster_landings(table, n_clusters=2, seed=0)
    assert result.silhouette.keys() == {2}
    for k in range(2):
        member = points[truth == k]
        mean, sd = member.mean(axis=0), member.std(axis=0, ddof=1)
        expected = np.all(np.abs(member - mean) <= sd, axis=1)
        got = result.table.loc[result.table["cluster"] == k, "core"].to_numpy()
        np.testing.assert_array_equal(got, expected)
        assert 0 < expected.sum() < len(member)
        row = result.summary.set_index("cluster").loc[k]
        assert row["n_core"] == expected.sum()
        assert row["centre_x0_m"] == pytest.approx(member[:, 0].mean())


def test_landings_with_a_recovery_step_are_assigned_not_clustered_and_counted():
    centres = [(-0.05, 0.4), (-0.1, 0.8), (-0.15, 1.2)]
    points, truth = blobs(centres, 10, (0.01, 0.03), seed=4)
    # three landings 3 cm ahead of their cluster centre, observed unstable (a recovery step)
    extra = np.array([[-0.02, 0.4], [-0.07, 0.8], [-0.12, 1.2]])
    x0 = np.r_[points[:, 0], extra[:, 0]]
    vx0 = np.r_[points[:, 1], extra[:, 1]]
    stable = np.r_[np.ones(len(points), int), np.zeros(3, int)]
    result = cluster_landings(landing_table(x0, vx0, stable=stable), n_clusters=None, seed=0)
    assert result.n_clusters == 3
    table = result.table
    np.testing.assert_array_equal(table.loc[table["clustered"], "cluster"], truth)
    assert list(table.loc[~table["clustered"], "cluster"]) == [0, 1, 2]
    assert not table.loc[~table["clustered"], "core"].any()
    summary = result.summary.set_index("cluster")
    assert list(summary["n_recovery"]) == [1, 1, 1]
    assert list(summary["n_stable"]) == [10, 10, 10]
    assert list(summary["n_jumps"]) == [11, 11, 11]
    for k in range(3):  # the centre is the mean of the stable members only
        assert summary.loc[k, "centre_x0_m"] == pytest.approx(points[truth == k, 0].mean())


def test_cluster_scatter_figure(tmp_path):
    from pipeline.clusters_figure import cluster_scatter_figure
    from pipeline.figures import save
    from pipeline.model.domain import stable_domain

    points, _ = blobs([(-0.05, 0.4), (-0.1, 0.8), (-0.15, 1.2)], 8, (0.01, 0.03), seed=5)
    result = cluster_landings(landing_table(points[:, 0], points[:, 1]), n_clusters=None, seed=0)
    dom = stable_domain(PARAMS, "none", np.linspace(-0.4, 0.3, 15), np.linspace(0, 1.4, 8))
    fig = cluster_scatter_figure(result, dom)
    left, right = fig.axes[:2]
    assert left.get_xlabel() == "number of clusters K"
    assert right.get_xlabel().endswith("(m)") and right.get_ylabel().endswith("(m/s)")
    texts = [t.get_text() for t in right.get_legend().get_texts()]
    assert "cluster centre" in texts and sum(t.startswith("cluster ") for t in texts) >= 3
    assert save(fig, tmp_path / "scatter.png").stat().st_size > 10_000


def test_only_finite_forward_jumps_are_clustered_and_rows_point_back():
    x0 = [0.0, 0.01, 0.1, np.nan, 0.11, 0.0, 0.12]
    vx0 = [0.8, 0.82, 1.3, 1.0, 1.32, 0.0, 1.28]
    types = ["forward", "forward", "forward", "forward", "forward", "vertical", "forward"]
    result = cluster_landings(landing_table(x0, vx0, types=types), n_clusters=2, seed=0)
    assert list(result.table["row"]) == [0, 1, 2, 4, 6]
    assert list(result.table["cluster"]) == [0, 0, 1, 1, 1]
    with pytest.raises(JumplabError):
        cluster_landings(landing_table(x0, vx0, types=types), n_clusters=9, seed=0)
    with pytest.raises(JumplabError):
        cluster_landings(
            landing_table(x0, vx0, types=types).drop(columns="y0_m"), n_clusters=None, seed=0
        )


def _model_windows(table, params, controller="none"):
    windows = []
    for _, row in table.iterrows():
        tr = simulate_landing(
            params,
            row["x0_m"],
            row["vx0_mps"],
            controller,
            vy0_mps=row["vy0_mps"],
            y0_m=row["y0_m"],
        )
        windows.append(model_window(params, tr, WINDOW_TIME, jump=int(row["jump"])))
    return windows


def test_rmse_zero_when_measurements_are_the_model_and_equal_to_an_offset():
    # two clusters of identical landings: the cluster mean state is each landing's state
    x0 = [-0.02] * 3 + [0.03] * 3
    vx0 = [0.5] * 3 + [0.9] * 3
    table = landing_table(x0, vx0, vy0=[-1.0] * 3 + [-1.3] * 3)
    windows = _model_windows(table, PARAMS)
    result = cluster_landings(table, n_clusters=2, seed=0)
    assert result.table["core"].all()
    rmse = compare_with_model(result, windows, PARAMS, "none")
    assert list(rmse.columns) == [
        "cluster",
        "n_jumps",
        "rmse_x_m",
        "rmse_y_m",
        "rmse_vx_mps",
        "rmse_vy_mps",
    ]
    assert list(rmse["n_jumps"]) == [3, 3]
    values = rmse[["rmse_x_m", "rmse_y_m", "rmse_vx_mps", "rmse_vy_mps"]].to_numpy()
    assert np.all(values < 1e-12)
    # a constant 1 cm offset of the measured x is an RMSE of exactly 1 cm on x only
    shifted = [
        w.with_channels({"com_rel_m": w["com_rel_m"] + np.array([0.01, 0.0])}) for w in windows
    ]
    rmse = compare_with_model(result, shifted, PARAMS, "none")
    np.testing.assert_allclose(rmse["rmse_x_m"], 0.01, rtol=1e-9)
    assert np.all(rmse[["rmse_y_m", "rmse_vx_mps", "rmse_vy_mps"]].to_numpy() < 1e-12)
    # the wrong control law is visible in the horizontal velocity
    rmse = compare_with_model(result, windows, PARAMS, "buffer")
    assert np.all(rmse["rmse_vx_mps"] > 1e-3)


def test_model_window_is_ballistic_before_touchdown():
    tr = simulate_landing(PARAMS, 0.02, 0.8, vy0_mps=-1.2)
    w = model_window(PARAMS, tr, WINDOW_TIME)
    before = WINDOW_TIME < 0
    t = WINDOW_TIME[before]
    np.testing.assert_allclose(w["com_rel_m"][before, 0], 0.02 + 0.8 * t)
    np.testing.assert_allclose(w["com_rel_vel_mps"][before, 1], -1.2 - GRAVITY_MPS2 * t)
    assert np.all(w["grf_N"][before] == 0)
    at = np.flatnonzero(WINDOW_TIME == 0)[0]
    assert w["r_m"][at] == pytest.approx(np.hypot(0.02, PARAMS.touchdown_height_m))
    np.testing.assert_allclose(
        w["com_abs_vx_mps"], w["belt_speed_mps"] + w["com_rel_vel_mps"][:, 0]
    )


def test_figures_have_labelled_axes(tmp_path):
    from pipeline.figures import save

    table = landing_table([-0.02, -0.01, 0.03, 0.04], [0.5, 0.55, 0.9, 0.95])
    windows = _model_windows(table, PARAMS)
    result = cluster_landings(table, n_clusters=2, seed=0)
    fig = comparison_figure(result, windows, PARAMS)
    assert {ax.get_ylabel() for ax in fig.axes} == {"x (m)", "y (m)", "vx (m/s)", "vy (m/s)"}
    assert save(fig, tmp_path / "clusters.png").stat().st_size > 10_000


def test_cluster_without_core_jumps_gives_nan_rmse():
    # x0 and vx0 each beyond one SD for every jump (a "plus" shape): no core jump
    table = landing_table([-0.05, 0.05, 0.0, 0.0], [0.5, 0.5, 0.3, 0.7])
    result = cluster_landings(table, n_clusters=1, seed=0)
    assert not result.table["core"].any()
    rmse = compare_with_model(result, [None] * 4, PARAMS)
    assert rmse.loc[0, "n_jumps"] == 0 and np.isnan(rmse.loc[0, "rmse_x_m"])
