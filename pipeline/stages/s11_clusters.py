"""K-means landing conditions and model-vs-measured CoM trajectories (docs/model.md §7)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from pipeline.engine.declare import Param, StageSkipped
from pipeline.stages.common import Figure, landings_of, save_figure, subject_params, subject_units

if TYPE_CHECKING:
    from pipeline.clusters import ClusterResult

TITLE = "Landing clusters and model vs experiment (Fig. 4)"
NEEDS = ("stiffness",)
PARAMS = {
    "n_clusters": Param(
        0, "number of K-means clusters; 0 = chosen by silhouette (2-6)", ge=0, le=50
    ),
    "seed": Param(0, "K-means random_state", ge=0, lt=2**32),
    "min_jumps": Param(6, "fewest uncontrolled forward jumps to cluster", ge=2, le=100_000),
}
CAPTION = (
    "Landing clusters: mean ± SD measured CoM trajectories relative to the ankle against the "
    "model simulated from each cluster's mean touchdown state (paper Fig. 4)."
)


@dataclass(frozen=True)
class ClustersResult:
    """Per subject, the clustering of the uncontrolled forward landings; the figures."""

    by_subject: dict[str, ClusterResult]
    figures: tuple[Figure, ...]


RESULT = ClustersResult


def run(inputs: dict, params: dict, out: Path) -> ClustersResult:
    import pandas as pd

    from pipeline.clusters import cluster_landings, compare_with_model, comparison_figure
    from pipeline.io.atomic import write_csv

    summaries, rmses, results, figures = [], [], {}, []
    for subject_id in inputs["study"].subjects:
        mp = subject_params(inputs, subject_id)
        table, windows = landings_of(subject_units(inputs, subject_id), "forward")
        table = table[table["condition"] == "none"].reset_index(drop=True)
        windows = [w for w in windows if w.info.get("condition") == "none"]
        if mp is None or len(table) < params["min_jumps"]:
            continue
        result = cluster_landings(
            table, n_clusters=params["n_clusters"] or None, seed=params["seed"]
        )
        summaries.append(result.summary.assign(subject=subject_id))
        rmse = compare_with_model(result, windows, mp, "none")
        rmses.append(rmse.assign(subject=subject_id))
        fig = comparison_figure(result, windows, mp, "none", title=f"Subject {subject_id}")
        figures.append(
            save_figure(fig, out, f"clusters_{subject_id}.png", f"{CAPTION} [{subject_id}]")
        )
        results[subject_id] = result
    if not summaries:
        raise StageSkipped("no subject has fitted parameters and enough forward jumps")
    write_csv(out / "clusters.csv", pd.concat(summaries, ignore_index=True))
    write_csv(out / "cluster_rmse.csv", pd.concat(rmses, ignore_index=True))
    return ClustersResult(results, tuple(sorted(figures)))
