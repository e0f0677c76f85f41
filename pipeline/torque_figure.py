"""The landing moments figure of the torque stages (paper Fig. 13): mean ± SD curves per
condition (docs/model.md §8)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from pipeline.timeseries import TimeSeries
from pipeline.torque_peaks import extensor_moments


def landing_moments_figure(curves: Sequence[TimeSeries], *, stop_s: float = 1.0):
    """Mean ± SD knee extensor and ankle plantarflexor moments (both legs summed, N·m) against
    time since touchdown, one curve per condition with its number of landings (paper Fig. 13)."""
    from pipeline import figures
    from pipeline.model.controllers import law_colour

    fig, axes = figures.new_figure(1, 2, sharex=True)
    conditions = {c.info.get("condition", "") for c in curves}
    for cond in sorted(conditions, key=lambda c: (c != "none", c)):
        mine = [c for c in curves if c.info.get("condition", "") == cond]
        t = mine[0].time
        show = t <= stop_s
        for k, ax in enumerate(axes[0]):
            mean, sd, _ = figures.mean_sd(np.array([extensor_moments(c, "both")[k] for c in mine]))
            figures.band(
                ax,
                t[show],
                mean[show],
                sd[show],
                label=f"{cond} (n = {len(mine)})",
                color=law_colour(cond, "tab:gray"),
            )
    for ax, name in zip(axes[0], ("Knee extensor", "Ankle plantarflexor"), strict=True):
        figures.label(ax, "time since touchdown (s)", "moment (N·m)", f"{name}, both legs")
    axes[0, 0].legend(loc="upper right")
    return fig
