"""Stable domains of landing states and verdicts for point lists (docs/model.md §6).

The stable domain is the docs/model.md §6 verdict over a grid of touchdown states (x0, vx0) —
CoM–ankle horizontal offset and horizontal velocity — with the other touchdown states fixed
(``y0 = params.touchdown_height_m``, ``vy0 = params.vy0_mps`` unless given).

Boundaries: for each vx0 the lower and upper stable x0 are the outermost stable grid points,
refined by bisection against their unstable outer neighbours (``refine_steps`` halvings of the
grid spacing, all rows in one batch call per halving). A bound that lies on the grid edge (the
stable set reaches the edge) is reported as the edge value and is not refined; a row with no
stable point has NaN bounds. ``lower_clipped`` / ``upper_clipped`` say which bounds lie on the
grid edge: there the true bound is beyond the grid, and a figure must not draw it as a bound. Stable points between the bounds need not all be stable (the
verdict of every grid point is in ``StableDomain.stable``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from pipeline.model.controllers import get_controller
from pipeline.model.params import ModelParams

ENGINES = ("batch", "reference")


@dataclass(frozen=True)
class StableDomain:
    """Verdicts on a grid: ``stable[i, j]`` for ``vx0_mps[i]``, ``x0_m[j]`` (m/s, m), and the
    per-vx0 ``boundaries`` (DataFrame ``vx0_mps, lower_x0_m, upper_x0_m, lower_clipped,
    upper_clipped``; a clipped bound is the grid edge, the true bound lies beyond it)."""

    controller: str
    x0_m: np.ndarray
    vx0_mps: np.ndarray
    stable: np.ndarray
    boundaries: pd.DataFrame


def verdicts(
    params: ModelParams,
    controller: str,
    x0_m,
    vx0_mps,
    *,
    vy0_mps=None,
    y0_m=None,
    engine: str = "batch",
) -> np.ndarray:
    """Stable (True) or not for each touchdown state (docs/model.md §6); arrays broadcast together.

    Parameters
    ----------
    x0_m, vx0_mps
        CoM–ankle offset (m) and horizontal velocity relative to the belt (m/s) at touchdown.
    vy0_mps, y0_m
        Vertical velocity (m/s) and CoM height above the ankle (m); scalars or arrays, default
        from ``params``.
    engine
        ``"batch"`` (numba RK4, :mod:`pipeline.model.batch`) or ``"reference"`` (DOP853 per
        landing, slow).
    """
    get_controller(controller)
    if engine == "batch":
        from pipeline.model.batch import simulate_batch

        return simulate_batch(params, controller, x0_m, vx0_mps, y0_m=y0_m, vy0_mps=vy0_mps).stable
    if engine != "reference":
        raise ValueError(f"engine must be one of {ENGINES}, got {engine!r}")
    from pipeline.model.simulate import simulate_landing

    y0 = params.touchdown_height_m if y0_m is None else y0_m
    vy0 = params.vy0_mps if vy0_mps is None else vy0_mps
    x, vx, yy, vy = np.broadcast_arrays(
        *(np.asarray(a, dtype=float) for a in (x0_m, vx0_mps, y0, vy0))
    )
    out = np.empty(x.shape, dtype=bool)
    for idx in np.ndindex(x.shape):
        out[idx] = simulate_landing(
            params, x[idx], vx[idx], controller, y0_m=yy[idx], vy0_mps=vy[idx]
        ).stable
    return out


def stable_domain(
    params: ModelParams,
    controller: str,
    x0_m,
    vx0_mps,
    *,
    engine: str = "batch",
    refine_steps: int = 10,
) -> StableDomain:
    """The verdict over the grid ``x0_m`` × ``vx0_mps`` and its boundaries (docs/model.md §6).

    Parameters
    ----------
    x0_m, vx0_mps
        Increasing 1-D grids (m, m/s).
    engine
        As in :func:`verdicts`.
    refine_steps
        Bisection halvings of the grid spacing for each bound (0 = grid points only).
    """
    x0 = np.asarray(x0_m, dtype=float)
    vx0 = np.asarray(vx0_mps, dtype=float)
    if x0.ndim != 1 or vx0.ndim != 1 or x0.size < 2 or vx0.size < 1:
        raise ValueError("x0_m needs >= 2 and vx0_mps >= 1 values, both 1-D")
    if np.any(np.diff(x0) <= 0):
        raise ValueError("x0_m must be increasing")
    grid_x, grid_v = np.meshgrid(x0, vx0)
    stable = verdicts(params, controller, grid_x, grid_v, engine=engine)

    lower = np.full(vx0.size, np.nan)
    upper = np.full(vx0.size, np.nan)
    lower_clipped = np.zeros(vx0.size, dtype=bool)
    upper_clipped = np.zeros(vx0.size, dtype=bool)
    # brackets (stable x, unstable x) for bounds strictly inside the grid
    rows, inside, outside, which = [], [], [], []
    for i in range(vx0.size):
        idx = np.flatnonzero(stable[i])
        if idx.size == 0:
            continue
        first, last = idx[0], idx[-1]
        lower[i], upper[i] = x0[first], x0[last]
        lower_clipped[i], upper_clipped[i] = first == 0, last == x0.size - 1
        if first > 0:
            rows.append(i), inside.append(x0[first]), outside.append(x0[first - 1])
            which.append(0)
        if last < x0.size - 1:
            rows.append(i), inside.append(x0[last]), outside.append(x0[last + 1])
            which.append(1)
    if rows and refine_steps > 0:
        rows_a = np.asarray(rows)
        good = np.asarray(inside)
        bad = np.asarray(outside)
        for _ in range(refine_steps):
            mid = 0.5 * (good + bad)
            ok = verdicts(params, controller, mid, vx0[rows_a], engine=engine)
            good = np.where(ok, mid, good)
            bad = np.where(ok, bad, mid)
        for row, side, value in zip(rows_a, which, good, strict=True):
            if side == 0:
                lower[row] = value
            else:
                upper[row] = value
    boundaries = pd.DataFrame(
        {
            "vx0_mps": vx0,
            "lower_x0_m": lower,
            "upper_x0_m": upper,
            "lower_clipped": lower_clipped,
            "upper_clipped": upper_clipped,
        }
    )
    return StableDomain(controller, x0, vx0, stable, boundaries)
