"""Control laws compared: simulated (Fig. 7, 8) and measured (Fig. 9, 10, settling)
(docs/model.md §5-6)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from pipeline.engine.declare import Param, StageSkipped
from pipeline.stages.common import Figure, landings_of, save_figure, subject_params, subject_units

if TYPE_CHECKING:
    import pandas as pd

TITLE = "Treadmill control compared (Fig. 7-10)"
NEEDS = ("stiffness",)
PARAMS = {
    "grid_n": Param(61, "grid points per axis of the boundary overlay", ge=2, le=2001),
    "margin": Param(
        0.2,
        "overlay grid margin beyond the landings, as a fraction of their span",
        ge=0.0,
        le=10.0,
    ),
}
CAPTIONS = {
    "control_simulated": "A typical landing simulated with no control, force compensation and "
    "buffer control (paper Fig. 7).",
    "control_domains": "Stable-domain boundaries of the three control laws (paper Fig. 8).",
    "control_belt": "Belt speed, belt acceleration and absolute CoM velocity after touchdown "
    "under buffer control, mean ± SD (paper Fig. 9).",
    "control_effect": "CoM motion of stable landings with and without control, mean ± SD; "
    "dashed lines mark the settling time (paper Fig. 10).",
}


@dataclass(frozen=True)
class ControlResult:
    """Settling time of stable landings per subject and condition; the figures."""

    settling: pd.DataFrame
    figures: tuple[Figure, ...]


RESULT = ControlResult


def run(inputs: dict, params: dict, out: Path) -> ControlResult:
    import pandas as pd

    from pipeline.classify import domain_ranges
    from pipeline.control import (
        belt_response_figure,
        control_effect_figure,
        domain_boundaries_overlay,
        settling_time,
        simulate_control_comparison,
    )
    from pipeline.io.atomic import write_csv

    settling, figures = [], []

    def save(fig, kind: str, subject_id: str) -> None:
        file, caption = f"{kind}_{subject_id}.png", f"{CAPTIONS[kind]} [{subject_id}]"
        figures.append(save_figure(fig, out, file, caption))

    for subject_id in inputs["study"].subjects:
        mp = subject_params(inputs, subject_id)
        table, windows = landings_of(subject_units(inputs, subject_id), "forward")
        if mp is None or not len(table):
            continue
        typical = table[table["observed_stable"] == 1]
        typical = typical if len(typical) else table
        x0, vx0 = float(typical["x0_m"].median()), float(typical["vx0_mps"].median())
        save(simulate_control_comparison(mp, x0, vx0)[0], "control_simulated", subject_id)
        overlay, _ = domain_boundaries_overlay(
            mp, domain_ranges(table, margin=params["margin"]), n=params["grid_n"]
        )
        save(overlay, "control_domains", subject_id)
        stable_windows = [
            w for w, ok in zip(windows, table["observed_stable"], strict=True) if ok == 1
        ]
        buffer = [w for w in windows if w.info.get("condition") == "buffer"]
        if buffer:
            save(belt_response_figure(buffer), "control_belt", subject_id)
        save(control_effect_figure(stable_windows), "control_effect", subject_id)
        settling.append(settling_time(stable_windows).assign(subject=subject_id))
    if not settling:
        raise StageSkipped("no subject has fitted parameters and forward jumps")
    table = pd.concat(settling, ignore_index=True)
    write_csv(out / "settling.csv", table)
    return ControlResult(table, tuple(sorted(figures)))
