"""The com stage's CoM and the landings' CoM check against a generator with another body model.

The generator poses its skeleton with de Leva's (1996) body (``pipeline.synth.deleva``), the
com stage uses Hanavan/Barter (``pipeline.body``), so the com stage's error is measured here,
not assumed away (docs/validation.md "CoM check"). For seeds ``SEEDS`` and the four Table-1
subjects, a vertical session (6 jumps) and a forward session without control (8 jumps) are
generated, written and run through the session chain up to the landings stage; printed:

- quiet-standing CoM height: com stage minus truth, and the body-model part of it (the Hanavan
  CoM of the noise-free skeleton minus the truth);
- touchdown time, x0, y0, vx0, vy0: landings table minus ``truth/jumps.csv``;
- ``com_grf_rmse_m`` of stable and unstable landings, and what it is made of: the
  force-integrated and the Kinect height change since touchdown each against the true one, and
  the body model alone (the noise-free skeleton's Hanavan CoM minus its de Leva CoM, frame by
  frame, its change since touchdown), RMS over 0-1 s.

About 70 s per seed on one core.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from bench._generated import through_landings

SEEDS = (0, 1)
SUBJECTS = (1, 2, 3, 4)
SESSIONS = (("vertical", "vertical", 6), ("forward_none", "forward", 8))
MATCH_S = 0.1  # a detected touchdown this close to a true one is that jump


def _rms(values: np.ndarray) -> float:
    values = values[np.isfinite(values)]
    return float(np.sqrt(np.mean(values**2))) if values.size else float("nan")


def _hanavan_of_truth(gen):
    """The com stage's body model on the generator's noise-free joints: (times, CoM (n, 3))."""
    from pipeline.body import BodyModel
    from pipeline.io.channels import JOINT_NAMES

    joints = {n: gen.kinect_truth["joints_lab_m"][:, k] for k, n in enumerate(JOINT_NAMES)}
    s = gen.subject
    body = BodyModel.for_subject(
        s.height_m,
        s.mass_kg,
        segment_lengths_m={"thigh": s.segment_length_m, "shank": s.segment_length_m},
        foot_length_m=s.foot_length_m,
    ).fitted_to(joints)
    return gen.kinect_truth["time_kinect_s"], body.com(joints)


def _one_session(spec, seed: int, tmp: Path) -> tuple[dict, list[dict]]:
    gen, result = through_landings(spec, seed, tmp)
    landings = result.result("landings").landings
    k_minus_s = gen.clocks.kinect_minus_session_s
    tl = gen.timeline
    true_y = tl.data["com_m"][:, 1]
    h_t, h_com = _hanavan_of_truth(gen)
    t0, t1 = result.result("align").frame.standing_s
    quiet = (h_t >= t0) & (h_t <= t1)
    standing = result.result("com").series.sliced(t0, t1)["com_m"][:, 1]
    truth_height = gen.truth["standing_com_height_m"]
    session = {
        "sex": gen.subject.sex,
        "standing_err_m": float(np.nanmedian(standing)) - truth_height,
        "standing_model_m": float(np.median(h_com[quiet, 1])) - truth_height,
    }
    folder = result.result("ingest").session.root
    truth = pd.read_csv(folder / "truth" / "jumps.csv").sort_values("touchdown_kinect_s")
    table = landings.table.assign(window=range(len(landings.table))).sort_values("touchdown_s")
    pairs = pd.merge_asof(
        table,
        truth,
        left_on="touchdown_s",
        right_on="touchdown_kinect_s",
        direction="nearest",
        tolerance=MATCH_S,
        suffixes=("", "_true"),
    ).dropna(subset=["touchdown_kinect_s"])
    rows = []
    for _, p in pairs.iterrows():
        row = {
            "sex": gen.subject.sex,
            "stable": int(p["observed_stable_true"]),
            "td_err_s": p["touchdown_s"] - p["touchdown_kinect_s"],
            **{f"{c}_err": p[c] - p[f"{c}_true"] for c in ("x0_m", "y0_m", "vx0_mps", "vy0_mps")},
            "rmse_m": p["com_grf_rmse_m"],
        }
        landing = landings.windows[int(p["window"])].info["insole_landing"]
        if landing is not None:
            td = float(landing.info["touchdown_s"])
            inside = landing.time <= 1.0
            t = np.concatenate([[0.0], landing.time[inside]]) + td
            dy_true = np.interp(t - k_minus_s, tl.t_s, true_y)
            dy_true = dy_true[1:] - dy_true[0]
            # the body model alone: both CoMs of the noise-free frames, interpolated alike
            dy_model = np.interp(t, h_t, h_com[:, 1] - gen.kinect_truth["com_lab_m"][:, 1])
            dy_model = dy_model[1:] - dy_model[0]
            row["force_vs_truth_m"] = _rms(-landing["com_drop_m"][inside] - dy_true)
            row["kinect_vs_truth_m"] = _rms(landing["kinect_dy_m"][inside] - dy_true)
            row["model_vs_truth_m"] = _rms(dy_model)
        rows.append(row)
    return session, rows


def _describe(values, scale: float, unit: str) -> str:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)] * scale
    if not v.size:
        return "none"
    return (
        f"mean {v.mean():+.1f} SD {v.std(ddof=1) if v.size > 1 else 0:.1f}, "
        f"median |.| {np.median(np.abs(v)):.1f}, max |.| {np.abs(v).max():.1f} {unit} (n {v.size})"
    )


def _quantiles(values, scale: float, unit: str) -> str:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)] * scale
    if not v.size:
        return "none"
    q = np.percentile(v, [50, 90])
    return f"median {q[0]:.1f}, p90 {q[1]:.1f}, max {v.max():.1f} {unit} (n {v.size})"


def main() -> None:
    from pipeline.synth.study import SessionSpec

    sessions, landings = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for seed in SEEDS:
            for number in SUBJECTS:
                for index, (name, kind, n) in enumerate(SESSIONS):
                    spec = SessionSpec(number, index, name, kind, "none", n, True)
                    session, rows = _one_session(spec, seed, Path(tmp) / f"{seed}")
                    sessions.append(session)
                    landings += rows
    s, j = pd.DataFrame(sessions), pd.DataFrame(landings)
    print(f"   seeds {', '.join(map(str, SEEDS))}; subjects {SUBJECTS}; {len(j)} landings")
    for sex in ("M", "F"):
        one = s[s["sex"] == sex]
        print(
            f"   standing CoM height ({sex}): com stage - truth {_describe(one.standing_err_m, 1e3, 'mm')}"
        )
        print(
            f"      of it the body model (noise-free Hanavan - truth): {_describe(one.standing_model_m, 1e3, 'mm')}"
        )
    print(f"   touchdown time: {_describe(j.td_err_s, 1e3, 'ms')}")
    for col, scale, unit in (
        ("x0_m", 1e3, "mm"),
        ("y0_m", 1e3, "mm"),
        ("vx0_mps", 1e3, "mm/s"),
        ("vy0_mps", 1e3, "mm/s"),
    ):
        print(
            f"   {col[:-2] if col.endswith('_m') else col[:-4]}: {_describe(j[f'{col}_err'], scale, unit)}"
        )
    for stable, label in ((1, "stable"), (0, "unstable")):
        one = j[j["stable"] == stable]
        print(f"   com_grf_rmse_m, {label} landings: {_quantiles(one.rmse_m, 1e3, 'mm')}")
        for part in ("force", "kinect", "model"):
            print(f"      {part} vs truth: {_quantiles(one[f'{part}_vs_truth_m'], 1e3, 'mm')}")
    missing = j["rmse_m"].isna().sum()
    print(f"   landings without a CoM check: {missing}")
