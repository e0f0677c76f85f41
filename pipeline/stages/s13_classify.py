"""Predicted vs observed stability of every forward landing (docs/model.md §6; Fig. 5, 11)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from pipeline.engine.declare import StageSkipped
from pipeline.stages.common import Figure, landings_of, save_figure, subject_params, subject_units

if TYPE_CHECKING:
    import pandas as pd

TITLE = "Stability classification (Fig. 5, 11)"
NEEDS = ("stiffness", "domain")
CAPTION = (
    "Observed landings over the stable domain of their condition's control law, computed at the "
    "subject's reference vy0 and y0 — the domain each landing is classified against (marker: "
    "observed; colour: predicted; paper Fig. 5, 11)."
)


@dataclass(frozen=True)
class ClassifyResult:
    """Every landing with its predicted label, the agreement metrics, the domain figures."""

    landings: pd.DataFrame
    metrics: pd.DataFrame
    figures: tuple[Figure, ...]


RESULT = ClassifyResult


def run(inputs: dict, params: dict, out: Path) -> ClassifyResult:
    import pandas as pd

    from pipeline.classify import (
        classification_figure,
        classification_metrics,
        classify_landings,
    )
    from pipeline.io.atomic import write_csv

    tables, figures = [], []
    for subject_id, doms in inputs["domain"].by_subject.items():
        mp = subject_params(inputs, subject_id)
        table, _ = landings_of(subject_units(inputs, subject_id))
        table = classify_landings(mp, table)
        tables.append(table)
        fig = classification_figure(doms, table, title=f"Subject {subject_id}")
        figures.append(
            save_figure(fig, out, f"classify_{subject_id}.png", f"{CAPTION} [{subject_id}]")
        )
    if not tables:
        raise StageSkipped("no stable domain was computed")
    landings = pd.concat(tables, ignore_index=True)
    metrics = classification_metrics(landings)
    write_csv(out / "landings.csv", landings)
    write_csv(out / "classification.csv", metrics)
    return ClassifyResult(landings, metrics, tuple(sorted(figures)))
