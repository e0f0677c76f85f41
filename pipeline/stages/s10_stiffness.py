"""Leg stiffness k1, k2 per subject and phase from the vertical jumps (docs/model.md §2)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from pipeline.engine.declare import Param, StageSkipped
from pipeline.stages.common import Figure, landings_of, save_figure, subject_units, write_json

if TYPE_CHECKING:
    import pandas as pd

    from pipeline.model.params import ModelParams

TITLE = "Leg stiffness (Table 1, Fig. 3)"
PARAMS = {
    "n_boot": Param(
        200, "bootstrap resamples over jumps for the confidence intervals", ge=0, le=100_000
    ),
    "seed": Param(0, "seed of the bootstrap", ge=0, lt=2**32),
}
CAPTION = (
    "Leg stiffness after touchdown, mean ± SD over the vertical jumps, and stiffness against "
    "knee angle with the fitted model per phase (paper Fig. 3)."
)


@dataclass(frozen=True)
class StiffnessResult:
    """Per subject: the landing-model parameters (fitted stiffness and body measures), why a
    subject has none, the fit table (Table 1) and the figures."""

    params: dict[str, ModelParams]
    problems: dict[str, str]
    table: pd.DataFrame
    figures: tuple[Figure, ...]


RESULT = StiffnessResult


def run(inputs: dict, params: dict, out: Path) -> StiffnessResult:
    import pandas as pd

    from pipeline.errors import JumplabError
    from pipeline.io.atomic import write_csv
    from pipeline.stiffness import all_series, fit_stiffness
    from pipeline.stiffness_figure import stiffness_figure
    from pipeline.subject_params import segment_length, subject_model_params

    fits, model_params, problems, figures = [], {}, {}, []
    for subject_id, subject in inputs["study"].subjects.items():
        units = subject_units(inputs, subject_id)
        _, windows = landings_of(units, "vertical")
        if not windows:
            problems[subject_id] = "no vertical jumps"
            continue
        length = segment_length(subject)
        fit = fit_stiffness(
            windows, length, mass_kg=subject.mass_kg, n_boot=params["n_boot"], seed=params["seed"]
        )
        fit["subject"] = subject_id
        fits.append(fit)
        fig = stiffness_figure(
            all_series(windows), fit, length, mass_kg=subject.mass_kg, title=f"Subject {subject_id}"
        )
        figures.append(
            save_figure(fig, out, f"stiffness_{subject_id}.png", f"{CAPTION} [{subject_id}]")
        )
        standing = _standing(units)
        table, _ = landings_of(units)
        try:
            mp = subject_model_params(subject, fit, standing, table)
        except JumplabError as err:
            problems[subject_id] = str(err)
            continue
        mp.to_toml(out / f"params_{subject_id}.toml")
        model_params[subject_id] = mp
    if not fits:
        raise StageSkipped("no subject has vertical jumps")
    table = pd.concat(fits, ignore_index=True)
    write_csv(out / "stiffness.csv", table)
    write_json(out / "problems.json", problems)
    return StiffnessResult(model_params, problems, table, tuple(sorted(figures)))


def _standing(units):
    """The com-stage series over the first quiet standing of the subject's first session."""
    for u in units:
        frame, com = u.result("align").frame, u.result("com").series
        t0, t1 = frame.standing_s
        if t1 > t0:
            return com.sliced(t0, t1)
    raise StageSkipped("no quiet standing found in any session")
