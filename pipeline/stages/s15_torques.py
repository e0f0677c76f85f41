"""The effect of each control law on landing-phase peak knee and ankle moments, adjusted for
the touchdown state with subject as a random effect (docs/model.md §8; paper Fig. 13)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from pipeline.engine.declare import Param, StageSkipped
from pipeline.stages.common import Figure, save_figure

if TYPE_CHECKING:
    import pandas as pd

TITLE = "Joint torques by control law (Fig. 13)"
PARAMS = {
    "include": Param(
        "stable",
        "landings compared: 'stable' (no recovery step; observed label 1) or 'all'",
        choices=("stable", "all"),
    ),
}


@dataclass(frozen=True)
class TorquesResult:
    """Every landing's peaks, which forward landings were compared (and why not), the adjusted
    effect of each law, the exclusion counts, the cut-off sensitivity and the figures."""

    torques: pd.DataFrame
    landings: pd.DataFrame
    comparison: pd.DataFrame
    exclusions: pd.DataFrame
    sensitivity: pd.DataFrame
    figures: tuple[Figure, ...]


RESULT = TorquesResult


def run(inputs: dict, params: dict, out: Path) -> TorquesResult:
    import pandas as pd

    from pipeline.io.atomic import write_csv
    from pipeline.torque_compare import (
        compare_laws,
        compared_curves,
        compared_landings,
        effects_figure,
        exclusion_counts,
        sensitivity_summary,
    )
    from pipeline.torque_figure import landing_moments_figure

    results = [r for u in inputs["sessions"] if (r := u.result("torque")) is not None]
    if not results:
        raise StageSkipped("no session produced torques")
    torques = pd.concat([r.table for r in results], ignore_index=True)
    sensitivity = pd.concat([r.sensitivity for r in results], ignore_index=True)
    cutoffs = sorted({r.cutoff_hz for r in results})
    landings = compared_landings(torques, include=params["include"])
    comparison = compare_laws(landings)
    exclusions = exclusion_counts(landings)
    summary = sensitivity_summary(sensitivity, landings)
    for name, table in (
        ("torques.csv", torques),
        ("torque_landings.csv", landings),
        ("torque_comparison.csv", comparison),
        ("torque_exclusions.csv", exclusions),
        ("torque_sensitivity.csv", summary),
    ):
        write_csv(out / name, table)
    curves = compared_curves([c for r in results for c in r.curves], landings)
    cutoff = ", ".join(f"{c:g}" for c in cutoffs)
    which = "stable forward" if params["include"] == "stable" else "forward"
    figures = [
        save_figure(
            effects_figure(comparison),
            out,
            "torque_effects.png",
            "Effect of each control law on the peak knee extensor and ankle plantarflexor "
            "moments over the absorption phase, adjusted for the touchdown state (x0, vx0, vy0) "
            "with subject as a random effect, 95 % intervals; n = landings compared "
            f"(paper Fig. 13). Kinematics and forces low-passed at {cutoff} Hz.",
        )
    ]
    if curves:
        figures.append(
            save_figure(
                landing_moments_figure(curves),
                out,
                "torque_curves.png",
                f"Knee extensor and ankle plantarflexor moments of the {which} landings that "
                "were compared, both legs summed, mean ± SD by condition; n = landings "
                f"(paper Fig. 13). Low-pass {cutoff} Hz.",
            )
        )
    return TorquesResult(
        torques,
        landings,
        comparison,
        exclusions,
        summary,
        tuple(sorted(figures)),
    )
