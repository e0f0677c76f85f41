"""Figure of the landing clusters: the K criterion and the (x0, vx0) scatter (docs/model.md §7)."""

from __future__ import annotations

import numpy as np

from pipeline.clusters import ClusterResult


def cluster_scatter_figure(result: ClusterResult, domain=None, *, title: str = ""):
    """Left: mean silhouette score against K, the chosen K marked. Right: the forward landings
    at (x0 m, vx0 m/s) coloured by cluster (filled: clustered, observed stable; crosses: a
    recovery step or no label, given the nearest centre), the centres as black-edged
    diamonds and, if given, the subject's stable domain without control
    (:class:`pipeline.model.domain.StableDomain`) shaded."""
    from pipeline.figures import label, new_figure

    fig, axes = new_figure(1, 2, height_in=3.6, margins_in={"top": 0.45}, width_ratios=(1, 2.2))
    ax = axes[0, 0]
    ks = sorted(result.silhouette)
    ax.plot(ks, [result.silhouette[k] for k in ks], "o-", color="k")
    ax.plot([result.n_clusters], [result.silhouette[result.n_clusters]], "o", ms=10, mfc="none",
            mec="tab:red", label=f"chosen K = {result.n_clusters}")  # fmt: skip
    ax.set_xticks(ks)
    label(ax, "number of clusters K", "mean silhouette score")
    ax.legend(loc="lower left", fontsize=7)
    ax = axes[0, 1]
    if domain is not None:
        ax.contourf(domain.x0_m, domain.vx0_mps, domain.stable.astype(float), levels=[0.5, 1.5],
                    colors=["tab:blue"], alpha=0.12)  # fmt: skip
        ax.fill([], [], color="tab:blue", alpha=0.12, label=f"stable domain ({domain.controller})")
    table = result.table
    for _, row in result.summary.iterrows():
        k = int(row["cluster"])
        colour = f"C{(k + 1) % 10}"
        part = table[table["cluster"] == k]
        stable = part[part["clustered"]]
        other = part[~part["clustered"]]
        ax.scatter(stable["x0_m"], stable["vx0_mps"], s=16, color=colour,
                   label=f"cluster {k}: {len(stable)} stable")  # fmt: skip
        if len(other):
            ax.scatter(other["x0_m"], other["vx0_mps"], s=22, marker="x", color=colour,
                       label=f"cluster {k}: {len(other)} recovery")  # fmt: skip
        ax.plot(row["centre_x0_m"], row["centre_vx0_mps"], "D", ms=8, color=colour, mec="k")
    ax.plot([], [], "D", ms=8, color="w", mec="k", label="cluster centre")
    if domain is not None:
        x, v = table["x0_m"].to_numpy(float), table["vx0_mps"].to_numpy(float)
        pad_x, pad_v = 0.1 * np.ptp(x) + 0.02, 0.1 * np.ptp(v) + 0.05
        ax.set_xlim(x.min() - pad_x, x.max() + pad_x)
        ax.set_ylim(v.min() - pad_v, v.max() + pad_v)
    label(ax, "x0: CoM − ankle at touchdown (m)", "vx0 at touchdown (m/s)")
    ax.legend(loc="best", fontsize=6)
    fig.suptitle(title or "Landing conditions: clusters of the forward landings")
    return fig
