"""Figures of stable domains: x0 on the x-axis, vx0 on the y-axis (docs/model.md §6, Fig. 5, 8).

Used by the domain stage (``domain_<subject>.png``), the control stage (Fig. 8), ``jumplab
domain`` and, for the panels under the landings, the classification figure.
"""

from __future__ import annotations

import numpy as np

X0_LABEL = "x0: CoM − ankle at touchdown (m)"
VX0_LABEL = "vx0: horizontal CoM velocity at touchdown (m/s)"


def draw_domain(ax, dom, *, colour: str, shade: bool, linestyle: str = "-", name: str = ""):
    """Shade ``dom`` (a :class:`pipeline.model.domain.StableDomain`) on ``ax`` if ``shade`` and
    draw its lower and upper x0 bounds; bounds clipped by the grid edge are not bounds and are
    drawn as thin dotted lines labelled so."""
    name = name or dom.controller
    if shade and dom.stable.any() and dom.vx0_mps.size > 1:
        ax.contourf(dom.x0_m, dom.vx0_mps, dom.stable.astype(float), levels=[0.5, 1.5],
                    colors=[colour], alpha=0.18)  # fmt: skip
        ax.fill([], [], color=colour, alpha=0.18, label=f"stable domain ({name})")
    b = dom.boundaries
    first = True
    for side in ("lower", "upper"):
        x = b[f"{side}_x0_m"].to_numpy(float)
        clipped = b[f"{side}_clipped"].to_numpy(bool)
        ax.plot(np.where(clipped, np.nan, x), b["vx0_mps"], linestyle, color=colour,
                label=f"bounds ({name})" if first else None)  # fmt: skip
        first = False
        if clipped.any():
            ax.plot(np.where(clipped, x, np.nan), b["vx0_mps"], ":", lw=0.8, color=colour,
                    label=f"grid edge, bound beyond ({name})")  # fmt: skip


def domain_figure(domains, params=None, *, title: str = ""):
    """Every law's stable domain shaded and bounded; heel and toe as vertical lines if
    ``params`` (:class:`pipeline.model.params.ModelParams`) is given."""
    from pipeline.figures import label, new_figure
    from pipeline.model.controllers import law_colour, law_linestyle

    fig, axes = new_figure(1, 1, height_in=4.2)
    ax = axes[0, 0]
    for k, dom in enumerate(domains):
        colour = law_colour(dom.controller, f"C{k + 3}")
        draw_domain(ax, dom, colour=colour, shade=True,
                    linestyle=law_linestyle(dom.controller, "-"))  # fmt: skip
    if params is not None:
        for value, name in ((params.foot_heel_m, "heel"), (params.foot_toe_m, "toe")):
            ax.axvline(value, color="0.5", lw=0.8, ls=":")
            ax.annotate(name, (value, ax.get_ylim()[1]), ha="left", va="top", color="0.4",
                        rotation=90)  # fmt: skip
    label(ax, X0_LABEL, VX0_LABEL)
    ax.legend(loc="best", fontsize=7)
    ax.set_title(title or "Stable landing domain (shaded: stable)")
    return fig
