"""Coverage of the stiffness intervals: how often the 95 % bootstrap intervals hold the truth.

For the four Table-1 subjects and seeds ``SEEDS`` (60 subject × seed fits; the knee angle's fit
was chosen on seeds 0–4; seeds 5–9 were held out then, and seeds 12–16 were generated after
everything here was fixed; seeds 10–11 served a diagnosis, docs/validation.md
"Leg stiffness"), a vertical session of ``N_JUMPS`` jumps is generated, written and run through
the session chain up to the landings stage; :func:`pipeline.stiffness.fit_stiffness`
(bootstrap over jumps, each resample redoing the whole fit, ``N_BOOT`` resamples) gives k1, k2
per phase with their intervals, compared with the generator's truth
(``VirtualSubject.k1_ecc_N_per_m`` etc.). Printed: per subject × seed × phase whether each
interval covers, and the coverage per phase and parameter, per group of seeds and overall
(issue 16 asks at least 90 % for the nominal 95 %). The unit is the subject × seed fit.

``JUMPLAB_BENCH_SMALL=1`` runs one subject and seed (a smoke run). About 20 s per fit on one
free core (the session's generation and chain; the 200 resamples take about 8 s).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pandas as pd

from bench._generated import through_landings

SEED_GROUPS = {
    "seeds 0-4 (development)": range(0, 5),
    "seeds 5-9 (held out)": range(5, 10),
    "seeds 12-16 (fresh)": range(12, 17),
}
SEEDS = tuple(seed for group in SEED_GROUPS.values() for seed in group)
SUBJECTS = (1, 2, 3, 4)
N_JUMPS = 20
N_BOOT = 200


def _fit(number: int, seed: int, tmp: Path) -> list[dict]:
    from pipeline.stiffness import fit_stiffness
    from pipeline.subject_params import segment_length
    from pipeline.synth.study import session_specs

    gen, result = through_landings(session_specs(number, N_JUMPS, 0, ["none"])[0], seed, tmp)
    subj, subject = gen.subject, result.result("ingest").session.subject
    windows = result.result("landings").landings.windows
    fit = fit_stiffness(
        windows, segment_length(subject), mass_kg=subject.mass_kg, n_boot=N_BOOT, seed=0
    )
    rows = []
    for _, row in fit.iterrows():
        phase = "ecc" if row["phase"] == "eccentric" else "con"
        for name, unit in (("k1", "N_per_m"), ("k2", "Nm_per_rad")):
            truth = float(getattr(subj, f"{name}_{phase}_{unit}"))
            low = float(row[f"{name}_ci_low_{unit}"])
            high = float(row[f"{name}_ci_high_{unit}"])
            rows.append(
                {
                    "subject": number,
                    "seed": seed,
                    "phase": row["phase"],
                    "parameter": name,
                    "truth": truth,
                    "estimate": float(row[f"{name}_{unit}"]),
                    "low": low,
                    "high": high,
                    "covers": bool(low <= truth <= high),
                }
            )
    return rows


def main() -> None:
    small = os.environ.get("JUMPLAB_BENCH_SMALL") == "1"
    subjects, seeds = (SUBJECTS[:1], SEEDS[:1]) if small else (SUBJECTS, SEEDS)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for seed in seeds:
            for number in subjects:
                part = _fit(number, seed, Path(tmp) / f"seed{seed}")
                rows += part
                for r in part:
                    print(
                        f"   S{number} seed {seed} {r['phase']:<10} {r['parameter']}: truth "
                        f"{r['truth']:.0f}, estimate {r['estimate']:.0f} "
                        f"[{r['low']:.0f}, {r['high']:.0f}] {'covers' if r['covers'] else 'MISSES'}",
                        flush=True,
                    )
    table = pd.DataFrame(rows)
    by = table.groupby(["phase", "parameter"])["covers"].agg(["mean", "size"])
    for (phase, parameter), r in by.iterrows():
        print(f"   coverage {phase} {parameter}: {100 * r['mean']:.0f} % of {int(r['size'])} fits")
    for label, group in SEED_GROUPS.items():
        part = table[table["seed"].isin(group)]
        if len(part):
            print(
                f"   coverage, {label}: {100 * part['covers'].mean():.1f} % of {len(part)} intervals"
            )
    print(
        f"   coverage overall: {100 * table['covers'].mean():.1f} % of {len(table)} intervals "
        f"({len(subjects)} subjects x {len(seeds)} seeds; nominal 95 %, required >= 90 %)"
    )
