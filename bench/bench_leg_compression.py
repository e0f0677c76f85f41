"""The insole landing's events, velocity and drop against the generator's truth.

The error table of docs/validation.md "Leg compression": for seeds ``SEEDS`` and the four
Table-1 subjects, a vertical session of ``N_JUMPS`` jumps is generated, written and run through
the session chain up to the landings stage. Each window's insole landing
(:func:`pipeline.leg_kinematics.landing_from_force`, on the synced clock) has its times taken
back to the insole clock with the sync stage's estimated map, so that the clock sync's own error
is not counted, and is compared with the generator's timeline (truth clock, 1 ms grid):
take-off and touchdown time (ms), touchdown velocity (mm/s), lowest point (ms), vertical
velocity (mm/s) and drop (mm) 50 ms and 0.2 s after the lowest point. Printed: mean ± SD over
all landings (the unit is the landing; the table describes per-landing errors, not subjects).

``JUMPLAB_BENCH_SMALL=1`` runs one seed. About 15 s per session on one core (10 min in all).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from bench._generated import through_landings

SEEDS = tuple(range(10))
SUBJECTS = (1, 2, 3, 4)
N_JUMPS = 20
AFTER_LOWEST_S = {"50 ms": 0.05, "0.2 s": 0.2}


def _session_errors(number: int, seed: int, tmp: Path) -> list[dict]:
    from pipeline.synth.study import session_specs

    gen, result = through_landings(session_specs(number, N_JUMPS, 0, ["none"])[0], seed, tmp)
    clock = result.result("sync").clock
    timeline, table = gen.timeline, gen.jumps_table
    t, y = timeline.t_s, timeline.data["com_m"][:, 1]
    vy = np.gradient(y, t)
    rows = []
    for window in result.result("landings").landings.windows:
        land = window.info.get("insole_landing")
        if land is None:
            continue
        touchdown, takeoff = (
            (land.info[key] - clock.offset_s) / (1.0 + clock.drift)
            for key in ("touchdown_s", "takeoff_s")
        )
        k = int(np.argmin(np.abs(table["touchdown_insole_s"].to_numpy() - touchdown)))
        td = timeline.jumps[k].touchdown_s  # truth clock
        contact = (t > td) & (t < td + 0.4)
        lowest = t[contact][np.argmin(y[contact])] - td
        row = {
            "take-off time (ms)": 1e3 * (takeoff - table["takeoff_insole_s"].iloc[k]),
            "touchdown time (ms)": 1e3 * (touchdown - table["touchdown_insole_s"].iloc[k]),
            "touchdown velocity (mm/s)": 1e3
            * (land.info["touchdown_vy_mps"] - np.interp(td, t, vy)),
            "lowest point (ms)": 1e3 * (land.info["lowest_s"] - lowest),
        }
        y_td = np.interp(td, t, y)
        for label, after in AFTER_LOWEST_S.items():
            since = land.info["lowest_s"] + after  # s since the landing's (and the true) touchdown
            true_drop = y_td - np.interp(td + since, t, y)
            row[f"velocity {label} after the lowest point (mm/s)"] = 1e3 * (
                np.interp(since, land.time, land["com_vy_mps"]) - np.interp(td + since, t, vy)
            )
            row[f"drop {label} after the lowest point (mm)"] = 1e3 * (
                np.interp(since, land.time, land["com_drop_m"]) - true_drop
            )
        rows.append(row)
    return rows


def main() -> None:
    seeds = SEEDS[:1] if os.environ.get("JUMPLAB_BENCH_SMALL") == "1" else SEEDS
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for seed in seeds:
            for number in SUBJECTS:
                rows += _session_errors(number, seed, Path(tmp) / f"seed{seed}")
    table = pd.DataFrame(rows)
    print(
        f"   {len(table)} landings ({len(SUBJECTS)} subjects x {len(seeds)} seeds x {N_JUMPS} "
        "vertical jumps), pipeline minus truth, mean ± SD:"
    )
    for column in table.columns:
        values = table[column]
        print(f"   {column:<44} {values.mean():+7.3f} ± {values.std():.3f}")
