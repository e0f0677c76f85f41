"""Stable domains per subject and control law over the range the data covers
(docs/model.md §6)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from pipeline.engine.declare import Param, StageSkipped
from pipeline.model.controllers import CONTROLLERS
from pipeline.stages.common import Figure, landings_of, save_figure, subject_params, subject_units

if TYPE_CHECKING:
    from pipeline.model.domain import StableDomain

TITLE = "Stable domains (Fig. 5, 8)"
NEEDS = ("stiffness",)
PARAMS = {
    "controllers": Param(list(CONTROLLERS), "control laws simulated", choices=tuple(CONTROLLERS)),
    "grid_n": Param(121, "grid points per axis of the stable domain", ge=2, le=2001),
    "margin": Param(
        0.2, "grid margin beyond the landings, as a fraction of their span", ge=0.0, le=10.0
    ),
}

CAPTION = (
    "Stable domains of the landing model per control law at the subject's reference vy0 and "
    "y0 (paper Fig. 5, 8); dotted: the grid edge where a bound lies beyond the grid."
)


@dataclass(frozen=True)
class DomainResult:
    """Per subject and control law, the stable domain over (x0, vx0)."""

    by_subject: dict[str, dict[str, StableDomain]]
    figures: tuple[Figure, ...]


RESULT = DomainResult


def run(inputs: dict, params: dict, out: Path) -> DomainResult:
    import numpy as np
    import pandas as pd

    from pipeline.classify import subject_domain
    from pipeline.domain_figure import domain_figure
    from pipeline.io.atomic import write_csv

    domains, grids, bounds, figures = {}, [], [], []
    for subject_id in inputs["study"].subjects:
        mp = subject_params(inputs, subject_id)
        table, _ = landings_of(subject_units(inputs, subject_id), "forward")
        if mp is None or not len(table):
            continue
        doms = subject_domain(
            mp, table, tuple(params["controllers"]), n=params["grid_n"], margin=params["margin"]
        )
        domains[subject_id] = doms
        fig = domain_figure(list(doms.values()), mp, title=f"Subject {subject_id}")
        figures.append(
            save_figure(fig, out, f"domain_{subject_id}.png", f"{CAPTION} [{subject_id}]")
        )
        for law, d in doms.items():
            xx, vv = (a.ravel() for a in np.meshgrid(d.x0_m, d.vx0_mps))
            grids.append(
                pd.DataFrame(
                    {
                        "subject": subject_id,
                        "controller": law,
                        "x0_m": xx,
                        "vx0_mps": vv,
                        "stable": d.stable.ravel().astype(int),
                    }
                )
            )
            bounds.append(d.boundaries.assign(subject=subject_id, controller=law))
    if not domains:
        raise StageSkipped("no subject has fitted parameters and forward jumps")
    write_csv(out / "domain.csv", pd.concat(grids, ignore_index=True))
    write_csv(out / "boundaries.csv", pd.concat(bounds, ignore_index=True))
    return DomainResult(domains, tuple(sorted(figures)))
