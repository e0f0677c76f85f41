"""OpenSim's inverse dynamics against jumplab's, landing by landing (docs/validation.md
"OpenSim as the reference").

For every landing and leg, over the torque stage's landing phase (touchdown to the lowest CoM,
``phase_end_s`` of ``torques.csv``): the RMS difference (N·m) between OpenSim's knee and
ankle moments (``knee_{l,r}_moment``, ``ankle_{l,r}_moment`` of ``NAME_id.sto``) and
jumplab's, and jumplab's peak, the largest ``|moment|`` over the phase (N·m). Two jumplab
references: the torque stage's curves (``{side}_knee_Nm``, ``{side}_ankle_Nm``, 100 Hz since
touchdown), or :func:`moments_on_ik_joints`, jumplab's equations on the joint centres where
OpenSim's inverse kinematics put them. The sign conventions agree
(:mod:`pipeline.opensim_export`): nothing is flipped or fitted.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from pipeline.opensim_export import LEG_MARKERS, SHORT, Trial

COMPARISON_COLUMNS = ["jump", "leg", "joint", "phase_end_s", "samples", "rmse_Nm", "peak_Nm"]


def moments_on_ik_joints(trial: Trial, markers: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """jumplab's 2-D moments (:func:`pipeline.torque.joint_moments_2d`, no further filtering)
    with the trial's GRF and CoP, on the model's joint centres from OpenSim's IK (``markers``:
    the columns of ``NAME_ik_ik_model_marker_locations.sto``, ground frame, m); ``time`` (s)
    and ``{side}_{joint}_Nm``. The rigid segments' lengths are then constant, as in OpenSim."""
    from pipeline.torque import joint_moments_2d
    from pipeline.torque_session import leg_segments

    t = markers["time"]
    out = {"time": t}
    for side in SHORT:
        S = side.upper()
        pos = {
            j: np.column_stack([markers[f"{m}_{S}_tx"], markers[f"{m}_{S}_ty"]])
            for j, m in zip(("hip", "knee", "ankle", "toe"), LEG_MARKERS, strict=True)
        }
        g = trial.grf[side]
        grf = np.column_stack(
            [np.interp(t, trial.time_s, np.nan_to_num(g[k])) for k in ("fx_N", "fy_N")]
        )
        cop = np.interp(t, trial.time_s, np.where(np.isfinite(g["cop_x_m"]), g["cop_x_m"], 0.0))
        moments = joint_moments_2d(
            t,
            pos,
            grf,
            np.column_stack([cop, np.zeros_like(cop)]),
            leg_segments(trial.segments, side),
            lowpass_hz=0.0,
        )
        for j in ("ankle", "knee", "hip"):
            out[f"{side}_{j}_Nm"] = moments[f"{j}_Nm"].to_numpy()
    return out


def landing_comparison(
    results: dict, opensim_id: dict[str, np.ndarray], reference: dict | None = None
) -> pd.DataFrame:
    """Per landing, leg and joint (knee, ankle): the RMS difference and jumplab's peak (module
    docstring). ``results``: the session's stored stage results (``landings``, ``torque``);
    ``opensim_id``: the columns of OpenSim's ID result (Kinect clock, s); ``reference``: None
    for the torque stage's curves, else ``time`` and ``{side}_{joint}_Nm`` on the clock."""
    landings, torque = results["landings"].landings, results["torque"]
    table = torque.table
    rows = []
    for (_, land), curve in zip(landings.table.iterrows(), torque.curves, strict=True):
        jump = int(land["jump"])
        for side, s in SHORT.items():
            entry = table[(table["jump"] == jump) & (table["leg"] == side)].iloc[0]
            end = float(entry["phase_end_s"])
            inside = (curve.time >= 0.0) & (curve.time <= end)
            clock = float(land["touchdown_s"]) + curve.time[inside]
            for joint in ("knee", "ankle"):
                if reference is None:
                    ours = np.asarray(curve[f"{side}_{joint}_Nm"], float)[inside]
                else:
                    ours = np.interp(clock, reference["time"], reference[f"{side}_{joint}_Nm"])
                theirs = np.interp(clock, opensim_id["time"], opensim_id[f"{joint}_{s}_moment"])
                rows.append(
                    {
                        "jump": jump,
                        "leg": side,
                        "joint": joint,
                        "phase_end_s": end,
                        "samples": int(inside.sum()),
                        "rmse_Nm": float(np.sqrt(np.mean((theirs - ours) ** 2))),
                        "peak_Nm": float(np.max(np.abs(ours))),
                    }
                )
    return pd.DataFrame(rows, columns=COMPARISON_COLUMNS)
