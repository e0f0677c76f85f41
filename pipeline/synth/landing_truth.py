"""The generator's noise-free landings as the torque stage sees them, and the effect of belt
control planted in them (docs/model.md §8, §16).

For every jump of a generated session the body is posed on the torque stage's padded 100 Hz
grid from the timeline itself — no Kinect sampling, no camera, no noise — with each foot's
vertical GRF and CoP from the timeline (the GRF shared equally between the loaded feet: both
ankles sit at the same x, so the sum of the legs' moments does not depend on the split). These
:class:`~pipeline.torque_session.LandingInputs` go through the pipeline's own
:func:`~pipeline.torque_session.landing_curve`, so the unfiltered (``cutoff_hz = 0``) peaks are
the truth that a filter is judged against, and the paired none/controlled peaks of one subject
give the planted effect recorded in ``truth/``. The horizontal GRF is the true one (``m a_x`` of
the simulated CoM), not an estimate.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from pipeline.model.controllers import NO_CONTROL
from pipeline.timeseries import TimeSeries
from pipeline.torque_peaks import absorption_end_s, extensor_moments, peak_in_phase
from pipeline.torque_session import (
    GRID_RATE_HZ,
    PAD_S,
    SIDES,
    WINDOW_START_S,
    WINDOW_STOP_S,
    LandingInputs,
    landing_curve,
)

EFFECT_COLUMNS = ("joint", "controller", "baseline_Nm", "effect_Nm", "effect_pct", "n_landings")
"""The planted effect, in the terms of the study's torque comparison (no interval: no noise)."""
JOINTS = {"knee": 0, "ankle": 1}  # index into extensor_moments()


def noise_free_landings(gen) -> list[tuple[LandingInputs, TimeSeries]]:
    """Per jump of a :class:`~pipeline.synth.study.GeneratedSession`: its noise-free torque
    inputs (time since touchdown on the torque grid) and a window with the CoM height above
    the ankles (``com_rel_m``), for :func:`~pipeline.torque_peaks.absorption_end_s`."""
    from pipeline.synth.skeleton import pose

    subject, timeline = gen.subject, gen.timeline
    n_pad = int(round(PAD_S * GRID_RATE_HZ))
    rel = (
        np.arange(
            int(round(WINDOW_START_S * GRID_RATE_HZ)) - n_pad,
            int(round(WINDOW_STOP_S * GRID_RATE_HZ)) + n_pad + 1,
        )
        / GRID_RATE_HZ
    )
    com_x = timeline.data["com_m"][:, 0]
    com_acc_x = np.gradient(np.gradient(com_x, timeline.t_s), timeline.t_s)
    out = []
    for jump in timeline.jumps:
        state = timeline.at(jump.touchdown_s + rel)
        n = len(rel)
        hw = subject.half_stance_width_m
        ankles = {
            "left": np.column_stack([state["ankle_left_m"], np.full(n, hw)]),
            "right": np.column_stack([state["ankle_right_m"], np.full(n, -hw)]),
        }
        joints, _ = pose(
            subject,
            state["com_m"],
            ankles["left"],
            ankles["right"],
            state["arm_abduction_rad"],
            state["arm_flexion_rad"],
        )
        loaded = {s: 1.0 - state[f"unload_{s}"] for s in SIDES}
        both = loaded["left"] + loaded["right"]
        force = {
            s: state["grf_N"] * np.divide(loaded[s], both, out=np.zeros(n), where=both > 0)
            for s in SIDES
        }
        cop = {s: joints[f"ANKLE_{s.upper()}"][:, 0] + state[f"cop_{s}_m"] for s in SIDES}
        # the true horizontal GRF, m a_x of the simulated CoM, shared like the normal force
        acc = np.interp(jump.touchdown_s + rel, timeline.t_s, com_acc_x)
        total = state["grf_N"]
        fx = {
            s: subject.mass_kg * acc * np.divide(force[s], total, out=np.zeros(n), where=total > 0)
            for s in SIDES
        }
        info = {"jump": jump.plan.index, "condition": jump.plan.condition}
        above = state["com_m"][:, 1] - 0.5 * (ankles["left"][:, 1] + ankles["right"][:, 1])
        window = TimeSeries(rel, {"com_rel_m": np.column_stack([np.zeros(n), above])})
        out.append((LandingInputs(rel, joints, force, cop, info, fx), window))
    return out


def noise_free_peaks(gen, *, cutoff_hz: float = 0.0) -> pd.DataFrame:
    """Per jump: the both-legs peak knee extensor and ankle plantarflexor moments (N·m) over
    the absorption phase of the noise-free landing, its inputs low-passed at ``cutoff_hz``."""
    rows = []
    for (inputs, window), jump in zip(noise_free_landings(gen), gen.timeline.jumps, strict=True):
        curve = landing_curve(
            inputs,
            gen.subject.body,
            mass_kg=gen.subject.mass_kg,
            cutoff_hz=cutoff_hz,
            horizontal_force="com_acceleration",  # unused: the inputs carry the true force
        )
        end = absorption_end_s(window)
        knee, ankle = extensor_moments(curve, "both")
        rows.append(
            {
                "jump": jump.plan.index,
                "condition": jump.plan.condition,
                "stable": bool(jump.observed_stable),
                "peak_knee_extensor_Nm": peak_in_phase(curve.time, knee, end)[0],
                "peak_ankle_plantarflexor_Nm": peak_in_phase(curve.time, ankle, end)[0],
            }
        )
    return pd.DataFrame(rows)


def planted_effect(jumps: pd.DataFrame) -> pd.DataFrame:
    """The effect of each control law on the noise-free peaks of one subject's forward
    landings (truth ``jumps.csv`` rows of all its forward sessions): landings of the same
    planned jump (same touchdown state) under ``none`` and under the law, both stable,
    compared pairwise (columns :data:`EFFECT_COLUMNS`)."""
    peaks = jumps.assign(stable=jumps["observed_stable"] == 1)
    base = peaks[(peaks["condition"] == NO_CONTROL) & peaks["stable"]].set_index("jump")
    rows = []
    for law in sorted(set(peaks["condition"]) - {NO_CONTROL}):
        mine = peaks[(peaks["condition"] == law) & peaks["stable"]].set_index("jump")
        pairs = base.index.intersection(mine.index)
        for joint in JOINTS:
            column = "peak_knee_extensor_Nm" if joint == "knee" else "peak_ankle_plantarflexor_Nm"
            ref = float(base.loc[pairs, column].mean()) if len(pairs) else float("nan")
            diff = float((mine.loc[pairs, column] - base.loc[pairs, column]).mean())
            rows.append(
                {
                    "joint": joint,
                    "controller": law,
                    "baseline_Nm": ref,
                    "effect_Nm": diff,
                    "effect_pct": 100.0 * diff / ref if len(pairs) else float("nan"),
                    "n_landings": 2 * len(pairs),
                }
            )
    return pd.DataFrame(rows, columns=list(EFFECT_COLUMNS))
