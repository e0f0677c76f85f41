"""K-means landing conditions and model-vs-measured CoM trajectories (docs/model.md §7)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from pipeline.engine.declare import Param, StageSkipped
from pipeline.stages.common import Figure, landings_of, save_figure, subject_params, subject_units

if TYPE_CHECKING:
    import pandas as pd

    from pipeline.clusters import ClusterResult

TITLE = "Landing clusters and model vs experiment (Fig. 4)"
NEEDS = ("stiffness",)
PARAMS = {
    "n_clusters": Param(
        0, "number of K-means clusters; 0 = the highest mean silhouette (2-6)", ge=0, le=50
    ),
    "seed": Param(0, "K-means random_state", ge=0, lt=2**32),
    "min_jumps": Param(6, "fewest uncontrolled forward jumps to cluster", ge=2, le=100_000),
}
CAPTION = (
    "Landing clusters: mean ± SD measured CoM trajectories of the core stable landings relative "
    "to the ankle against the model simulated from the cluster centre (paper Fig. 4)."
)
SCATTER_CAPTION = (
    "Landing conditions: the silhouette criterion that chose K, and the forward landings "
    "without control at (x0, vx0) by cluster with the centres over the subject's stable domain "
    "without control; landings with a recovery step get the nearest centre and are not compared."
)


@dataclass(frozen=True)
class ClustersResult:
    """Per subject, the clustering of the uncontrolled forward landings; the figures."""

    by_subject: dict[str, ClusterResult]
    centres: pd.DataFrame  # clusters.csv: one row per subject and cluster
    figures: tuple[Figure, ...]


RESULT = ClustersResult


def run(inputs: dict, params: dict, out: Path) -> ClustersResult:
    import pandas as pd

    from pipeline.classify import subject_domain
    from pipeline.clusters import cluster_landings, compare_with_model, comparison_figure
    from pipeline.clusters_figure import cluster_scatter_figure
    from pipeline.io.atomic import write_csv
    from pipeline.model.controllers import NO_CONTROL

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
        rmse = compare_with_model(result, windows, mp, NO_CONTROL)
        rmses.append(rmse.assign(subject=subject_id))
        centres = result.summary.merge(
            rmse.drop(columns="n_jumps"), on="cluster", how="left", validate="one_to_one"
        )
        summaries.append(centres.assign(subject=subject_id))
        fig = comparison_figure(result, windows, mp, NO_CONTROL, title=f"Subject {subject_id}")
        figures.append(
            save_figure(fig, out, f"clusters_{subject_id}.png", f"{CAPTION} [{subject_id}]")
        )
        domain = subject_domain(mp, table, (NO_CONTROL,), n=61, margin=0.2)[NO_CONTROL]
        fig = cluster_scatter_figure(result, domain, title=f"Subject {subject_id}")
        figures.append(
            save_figure(
                fig, out, f"cluster_scatter_{subject_id}.png", f"{SCATTER_CAPTION} [{subject_id}]"
            )
        )
        results[subject_id] = result
    if not summaries:
        raise StageSkipped("no subject has fitted parameters and enough forward jumps")
    centres = pd.concat(summaries, ignore_index=True)
    centres = centres[["subject", *(c for c in centres.columns if c != "subject")]]
    write_csv(out / "clusters.csv", centres)
    write_csv(out / "cluster_rmse.csv", pd.concat(rmses, ignore_index=True))
    return ClustersResult(results, centres, tuple(sorted(figures)))
