"""Per-leg ankle, knee and hip moments over each landing and their landing-phase peaks
(Hof 1992, docs/model.md §8)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from pipeline.engine.declare import Param, StageSkipped
from pipeline.stages.common import Figure, save_figure

if TYPE_CHECKING:
    import pandas as pd

    from pipeline.timeseries import TimeSeries

TITLE = "Knee and ankle torques"
NEEDS = ("ingest", "align", "com", "sync", "landings")
PARAMS = {
    "cutoff_hz": Param(
        20.0,
        "low-pass of kinematics and forces alike (-3 dB, Hz; docs/validation.md); 0 = off",
        ge=0.0,
    ),
    "horizontal_force": Param(
        "com_direction",
        "horizontal GRF: 'com_direction' (from the CoP through the CoM) or 'com_acceleration' (m a_x)",
        choices=("com_direction", "com_acceleration"),
    ),
    "phase": Param(
        "absorption",
        "peaks over 'absorption' (touchdown to lowest CoM) or 'window'",
        choices=("absorption", "window"),
    ),
    "window_s": Param(
        1.0, "with phase = 'window': peaks from touchdown to this time (s)", gt=0.0, le=10.0
    ),
    "sensitivity_hz": Param(
        [6.0, 10.0, 15.0, 20.0, 0.0],
        "cut-offs of the sensitivity table (Hz; 0 = unfiltered)",
        ge=0.0,
    ),
}


@dataclass(frozen=True)
class TorqueResult:
    """Moment curves per landing (N·m, time since touchdown) at ``cutoff_hz``, the peaks table,
    the peaks at every cut-off of the sensitivity table, and the figure."""

    curves: list[TimeSeries]
    table: pd.DataFrame
    sensitivity: pd.DataFrame
    cutoff_hz: float
    figures: tuple[Figure, ...]


RESULT = TorqueResult


def run(inputs: dict, params: dict, out: Path) -> TorqueResult:
    from pipeline.io.atomic import write_csv
    from pipeline.torque_figure import landing_moments_figure
    from pipeline.torque_peaks import sensitivity_table, torques_table
    from pipeline.torque_session import landing_curve, landing_inputs, session_inputs

    landings = inputs["landings"].landings
    if not len(landings.table):
        raise StageSkipped("no landings in this session")
    body = inputs["com"].body
    joints, insoles, size, mass = session_inputs(inputs)
    prepared = landing_inputs(joints, insoles, landings, insole_size=size, mass_kg=mass)
    cutoff = params["cutoff_hz"]
    how = params["horizontal_force"]
    curves = [
        landing_curve(p, body, mass_kg=mass, cutoff_hz=cutoff, horizontal_force=how)
        for p in prepared
    ]
    phase = {"phase": params["phase"], "window_s": params["window_s"]}
    table = torques_table(landings, curves, **phase)
    sensitivity = sensitivity_table(
        landings,
        prepared,
        body,
        mass_kg=mass,
        cutoffs_hz=params["sensitivity_hz"],
        horizontal_force=how,
        computed={float(cutoff): curves},
        **phase,
    )
    write_csv(out / "torques.csv", table)
    write_csv(out / "torque_sensitivity.csv", sensitivity)
    figure = save_figure(
        landing_moments_figure(curves),
        out,
        "torques.png",
        f"Knee extensor and ankle plantarflexor moments after touchdown, both legs summed, "
        f"mean ± SD by condition; kinematics and forces low-passed at {cutoff:g} Hz "
        "(paper Fig. 13).",
    )
    return TorqueResult(curves, table, sensitivity, cutoff, (figure,))
