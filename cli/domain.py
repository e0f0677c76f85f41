"""``jumplab domain``: the stable domain of landing states for one or more controllers."""

from __future__ import annotations

import click

from pipeline.model.controllers import NO_CONTROL, described


def parse_grid(spec: str, option: str) -> tuple[float, float, int]:
    """``START:STOP:N`` -> (start, stop, n) with n >= 2 and start < stop (JumplabError if not)."""
    from pipeline.errors import JumplabError

    parts = spec.split(":")
    try:
        if len(parts) != 3:
            raise ValueError
        start, stop, n = float(parts[0]), float(parts[1]), int(parts[2])
    except ValueError:
        raise JumplabError(
            f"expected START:STOP:N (two numbers and a whole count), got {spec!r}", where=option
        ) from None
    if not (start < stop) or n < 2:
        raise JumplabError(
            f"expected START < STOP and N >= 2 in START:STOP:N, got {spec!r}", where=option
        )
    return start, stop, n


@click.command("domain")
@click.option(
    "--params",
    "params_path",
    required=True,
    type=click.Path(dir_okay=False),
    help="Model parameters TOML (pipeline.model.params.ModelParams keys).",
)
@click.option(
    "--controller",
    "controllers",
    multiple=True,
    default=(NO_CONTROL,),
    show_default=True,
    help=f"Treadmill control law (repeatable): {described()}.",
)
@click.option("--x0", "x0_spec", required=True, help="CoM-ankle offset grid START:STOP:N (m).")
@click.option(
    "--vx0", "vx0_spec", required=True, help="Horizontal landing velocity grid START:STOP:N (m/s)."
)
@click.option(
    "--out", "out_dir", required=True, type=click.Path(file_okay=False), help="Output folder."
)
def domain(params_path, controllers, x0_spec, vx0_spec, out_dir):
    """Stable domain over (x0, vx0) per controller (docs/model.md §6).

    Writes OUT/domain.csv (x0_m, vx0_mps, stable [, controller]), OUT/boundaries.csv
    (controller, vx0_mps, lower_x0_m, upper_x0_m, lower_clipped, upper_clipped: the bound is
    the grid edge) and OUT/domain.png (x0 on the x-axis, as in the reports).
    """
    from pathlib import Path

    from pipeline.errors import JumplabError

    x0_grid = parse_grid(x0_spec, "option --x0")
    vx0_grid = parse_grid(vx0_spec, "option --vx0")

    import numpy as np
    import pandas as pd

    from pipeline.domain_figure import domain_figure
    from pipeline.io.atomic import save_figure, write_csv
    from pipeline.model.controllers import get_controller
    from pipeline.model.domain import stable_domain
    from pipeline.model.params import ModelParams

    params = ModelParams.from_toml(params_path)
    names = list(dict.fromkeys(controllers))
    for name in names:
        try:
            get_controller(name)
        except JumplabError as err:
            raise JumplabError(err.problem, where="option --controller") from None
    x0 = np.linspace(*x0_grid)
    vx0 = np.linspace(*vx0_grid)
    domains = [stable_domain(params, name, x0, vx0) for name in names]

    frames, bounds = [], []
    for dom in domains:
        gx, gv = np.meshgrid(dom.x0_m, dom.vx0_mps)
        frame = pd.DataFrame(
            {"x0_m": gx.ravel(), "vx0_mps": gv.ravel(), "stable": dom.stable.ravel().astype(int)}
        )
        if len(names) > 1:
            frame.insert(0, "controller", dom.controller)
        frames.append(frame)
        bound = dom.boundaries.copy()
        bound.insert(0, "controller", dom.controller)
        bounds.append(bound)
    out = Path(out_dir)
    write_csv(out / "domain.csv", pd.concat(frames, ignore_index=True))
    write_csv(out / "boundaries.csv", pd.concat(bounds, ignore_index=True))
    save_figure(out / "domain.png", domain_figure(domains, params))
    click.echo(f"wrote {out / 'domain.csv'}, {out / 'boundaries.csv'}, {out / 'domain.png'}")
