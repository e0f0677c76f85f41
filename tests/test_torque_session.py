"""Session inverse dynamics (docs/model.md §8): force sharing, CoP placement, the horizontal
force, statics through the session path, landing-phase peaks and the noise-free generator."""

import numpy as np
import pytest

from pipeline.anthropometry import standing_pose
from pipeline.body import BodyModel
from pipeline.com import model_joints
from pipeline.constants import GRAVITY_MPS2
from pipeline.events import Jump
from pipeline.io.moticon import insole_outline_m
from pipeline.landings import extract_landings
from pipeline.report.tables import validate_table
from pipeline.stages import defaults
from pipeline.timeseries import TimeSeries
from pipeline.torque_figure import landing_moments_figure
from pipeline.torque_peaks import absorption_end_s, peak_in_phase, torques_table
from pipeline.torque_session import (
    HEEL_SHARE,
    cop_x_m,
    landing_curve,
    landing_inputs,
    split_horizontal_force,
)

H, MASS, SIZE = 1.75, 70.0, 7


def test_horizontal_force_shares_sum_to_the_total_in_proportion_to_the_normal_force():
    rng = np.random.default_rng(3)
    n = 500
    fx = rng.normal(0.0, 150.0, n)
    left = rng.uniform(0.0, 900.0, n)
    right = rng.uniform(0.0, 900.0, n)
    left[:20] = right[:20] = 5.0  # both feet nearly unloaded: 10 N < 20 N
    fl, fr = split_horizontal_force(fx, left, right, min_force_N=20.0)
    np.testing.assert_allclose(fl[20:] + fr[20:], fx[20:], rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(fl[20:] * right[20:], fr[20:] * left[20:], rtol=1e-9, atol=1e-6)
    assert (fl[:20] == 0).all() and (fr[:20] == 0).all()
    # one foot in the air carries nothing
    fl1, fr1 = split_horizontal_force(fx, np.zeros(n), right + 30.0)
    assert (fl1 == 0).all()
    np.testing.assert_allclose(fr1, fx)


def test_cop_lies_on_the_heel_toe_axis():
    length = 0.28
    ankle = np.array([[0.1, 0.07, 0.08], [0.1, 0.07, 0.08]])
    toe_out = np.radians(30.0)
    foot = ankle + 0.17 * np.array([np.cos(toe_out), -0.1, np.sin(toe_out)])
    s = np.array([-0.5, 0.5])  # heel and toe ends of the insole
    x = cop_x_m(ankle, foot, s, np.array([500.0, 500.0]), length)
    expected_heel = 0.1 - HEEL_SHARE * length * np.cos(toe_out)
    np.testing.assert_allclose(x, [expected_heel, expected_heel + length * np.cos(toe_out)])
    # unloaded: under the ankle
    assert cop_x_m(ankle, foot, s, np.array([3.0, 3.0]), length) == pytest.approx([0.1, 0.1])


def static_session(knee_deg=160.0, cop=(0.10, -0.05), duration_s=6.0, gain=1.0, offset_N=0.0):
    """Quiet standing in the lab frame: constant pose, weight shared equally by the insoles,
    which read ``gain`` x their force + ``offset_N``."""
    body = BodyModel.for_subject(H, MASS)
    t = np.arange(int(duration_s * 30)) / 30.0
    n = len(t)
    joints = standing_pose(H, knee_angle_rad=np.full(n, np.radians(knee_deg)))
    com = body.com(joints)
    zeros = np.zeros((n, 3))
    com_ts = TimeSeries(
        t,
        {**joints, "com_m": com, "com_vel_mps": zeros, "com_acc_mps2": zeros},
        info={"com_parameters": {"cutoff_hz": 6.0}},
    )
    ti = np.arange(int(duration_s * 100)) / 100.0
    weight = MASS * GRAVITY_MPS2
    insoles = TimeSeries(
        ti,
        {
            "left_force_N": np.full(len(ti), gain * weight / 2 + offset_N),
            "right_force_N": np.full(len(ti), gain * weight / 2 + offset_N),
            "left_cop": np.tile([cop[0], 0.02], (len(ti), 1)),
            "right_cop": np.tile([cop[1], -0.02], (len(ti), 1)),
        },
    )
    jumps = [
        Jump(
            takeoff_s=2.7, touchdown_s=3.0, flight_s=0.3, peak_landing_force_N=weight, settled_s=3.0
        )
    ]
    landings = extract_landings(
        com_ts,
        insoles,
        jumps,
        None,
        subject="S1",
        session="quiet",
        condition="none",
        **defaults("landings"),
    )
    return body, joints, insoles, com_ts, landings


def static_curve(cop, horizontal_force="com_acceleration", **insole_error):
    body, joints, insoles, com_ts, landings = static_session(cop=cop, **insole_error)
    kinematics = TimeSeries(com_ts.time, {n: joints[n] for n in model_joints(body)})
    (inputs,) = landing_inputs(kinematics, insoles, landings, insole_size=SIZE, mass_kg=MASS)
    curve = landing_curve(
        inputs, body, mass_kg=MASS, cutoff_hz=20.0, horizontal_force=horizontal_force
    )
    return body, joints, landings, curve


def test_static_standing_moments_are_weight_times_lever_arm():
    cop = (0.10, -0.05)
    body, joints, landings, curve = static_curve(cop)
    assert len(curve) == 221 and curve.time[0] == pytest.approx(-0.2)
    assert curve.info["cutoff_hz"] == 20.0
    length = insole_outline_m(SIZE)[1]
    weight = MASS * GRAVITY_MPS2
    g = GRAVITY_MPS2
    for k, side in enumerate(("left", "right")):
        S = side.upper()
        x = {j: joints[f"{j}_{S}"][0, 0] for j in ("HIP", "KNEE", "ANKLE", "FOOT")}
        cop_x = x["ANKLE"] + (cop[k] + 0.5 - HEEL_SHARE) * length  # feet point along +x
        seg_com = {}
        for seg, (prox, dist) in {
            "thigh": ("HIP", "KNEE"),
            "shank": ("KNEE", "ANKLE"),
            "foot": ("ANKLE", "FOOT"),
        }.items():
            f = body.segment(f"{seg}_{side}").com_fraction
            seg_com[seg] = x[prox] + f * (x[dist] - x[prox])
        mass = {seg: body.segment(f"{seg}_{side}").mass_kg for seg in seg_com}
        distal = {"ANKLE": ["foot"], "KNEE": ["foot", "shank"], "HIP": ["foot", "shank", "thigh"]}
        for joint, segs in distal.items():
            # statics of the distal chain about the joint: the proximal moment balances the
            # moment of the insole force (weight/2 at the CoP) and of the segments' weights
            expected = -(cop_x - x[joint]) * weight / 2 + sum(
                mass[s] * g * (seg_com[s] - x[joint]) for s in segs
            )
            np.testing.assert_allclose(curve[f"{side}_{joint.lower()}_Nm"], expected, atol=1e-6)
        np.testing.assert_allclose(curve[f"{side}_fx_N"], 0.0, atol=1e-9)
        np.testing.assert_allclose(curve[f"{side}_cop_x_m"], cop_x, atol=1e-12)

    table = torques_table(landings, [curve], phase="window", window_s=1.0)
    assert list(table["leg"]) == ["left", "right", "both"]
    assert validate_table("torques", table) == []
    both = table.iloc[2]
    knee_sum = curve["left_knee_Nm"][0] + curve["right_knee_Nm"][0]
    ankle_sum = -(curve["left_ankle_Nm"][0] + curve["right_ankle_Nm"][0])
    assert both["peak_knee_extensor_Nm"] == pytest.approx(knee_sum, abs=1e-6)
    assert both["peak_ankle_plantarflexor_Nm"] == pytest.approx(ankle_sum, abs=1e-6)
    assert both["knee_impulse_Nms"] == pytest.approx(knee_sum * 1.0, abs=1e-5)
    assert both["ankle_impulse_Nms"] == pytest.approx(ankle_sum * 1.0, abs=1e-5)
    assert not both["peak_knee_at_edge"]  # a constant moment is not cut by the window
    # the CoP ahead of the ankles needs a plantarflexor moment
    assert (table["peak_ankle_plantarflexor_Nm"] > 0).all()


def test_insole_gain_and_offset_errors_are_scaled_out_by_the_standing_weight():
    """Insoles reading 6 % high plus 4 N each give the moments of the true weight: a jump
    without quiet standing before it is scaled by the session's quiet standing (m g / W)."""
    cop = (0.10, -0.05)
    *_, exact = static_curve(cop)
    *_, landings, curve = static_curve(cop, gain=1.06, offset_N=4.0)
    for channel in ("left_knee_Nm", "right_ankle_Nm", "left_fy_N"):
        np.testing.assert_allclose(curve[channel], exact[channel], rtol=1e-9, atol=1e-9)
    table = torques_table(landings, [curve], phase="window", window_s=1.0)
    weight = MASS * GRAVITY_MPS2
    assert table["force_scale"].iloc[0] == pytest.approx(weight / (1.06 * weight + 8.0))


def test_horizontal_force_from_the_com_direction_points_from_the_cop_at_the_com():
    cop = (0.10, -0.05)
    body, joints, _, curve = static_curve(cop, horizontal_force="com_direction")
    com = body.com(joints)[0]
    for side in ("left", "right"):
        slope = (com[0] - curve[f"{side}_cop_x_m"]) / com[1]
        np.testing.assert_allclose(curve[f"{side}_fx_N"], curve[f"{side}_fy_N"] * slope, rtol=1e-9)
    # a CoP behind the CoM pushes forward, one ahead of it brakes
    assert (curve["right_fx_N"] > 0).all() == (curve["right_cop_x_m"][0] < com[0])


def test_a_peak_cut_by_the_phase_is_flagged():
    t = np.arange(0, 1.0, 0.01)
    rising = t.copy()  # still rising at any end of the phase
    assert peak_in_phase(t, rising, 0.5)[2]
    bump = np.exp(-(((t - 0.3) / 0.05) ** 2))
    peak, when, cut = peak_in_phase(t, bump, 0.5)
    assert (peak, when, cut) == (pytest.approx(1.0), pytest.approx(0.3), False)
    assert peak_in_phase(t, bump, 0.3)[2] is False  # the peak itself at the phase end
    falling = 1.0 - t  # highest at touchdown, but higher still before it
    assert peak_in_phase(t - 0.1, falling, 0.5)[2]


def test_absorption_ends_at_the_lowest_com_point():
    t = np.arange(-0.2, 2.0, 0.01)
    y = 1.0 - 0.1 * np.sin(np.pi * np.clip(t, 0.0, 0.25) / 0.5)  # lowest at 0.25 s, then stays
    y = np.where(t > 0.25, 0.9 + 0.05 * (t - 0.25), y)
    window = TimeSeries(t, {"com_rel_m": np.column_stack([np.zeros_like(t), y])})
    assert absorption_end_s(window) == pytest.approx(0.25, abs=0.006)
    landing = TimeSeries(np.zeros(1), info={"lowest_s": 0.137})
    with_force = TimeSeries(t, window.data, info={"insole_landing": landing})
    assert absorption_end_s(with_force) == 0.137  # the insoles know it better


def test_torque_figure_has_one_curve_per_condition():
    _, _, _, curve = static_curve((0.1, -0.05))
    other = TimeSeries(
        curve.time, curve.data, curve.units, [], {**curve.info, "condition": "buffer"}
    )
    fig = landing_moments_figure([curve, curve, other])
    labels = sorted(t.get_text() for t in fig.axes[0].get_legend().get_texts())
    assert labels == ["buffer (n = 1)", "none (n = 2)"]


# -- against the generator's noise-free landings (docs/model.md §8) --------------------------
@pytest.fixture(scope="module")
def generated():
    from pipeline.synth.study import SessionSpec, generate_session

    return generate_session(SessionSpec(1, 1, "forward_none", "forward", "none", 8, True), seed=3)


@pytest.mark.slow
def test_the_default_cutoff_keeps_noise_free_peaks_within_5_percent():
    """Filtering is judged against the same noise-free landings unfiltered: the generator's
    posed skeleton and true forces on the torque grid, through the pipeline's own moments;
    20 landings of two subjects, with and without belt control."""
    import pandas as pd

    from pipeline.synth.landing_truth import noise_free_peaks
    from pipeline.synth.study import SessionSpec, generate_session

    default = defaults("torque")["cutoff_hz"]
    gens = [
        generate_session(SessionSpec(1, 1, "forward_none", "forward", "none", 10, True), seed=11),
        generate_session(
            SessionSpec(3, 2, "forward_buffer", "forward", "buffer", 10, True), seed=11
        ),
    ]
    truth, filtered, old = (
        pd.concat([noise_free_peaks(g, cutoff_hz=c) for g in gens], ignore_index=True)
        for c in (0.0, default, 6.0)
    )
    for column in ("peak_knee_extensor_Nm", "peak_ankle_plantarflexor_Nm"):
        big = truth[column] > 0.25 * truth[column].max()  # ratios of near-zero peaks mean nothing
        error = (filtered[column] / truth[column] - 1)[big]
        assert error.abs().max() < 0.05, (column, error.round(3).tolist())  # every landing
        # the old 6 Hz low-pass cut them by about a fifth
        assert (old[column] / truth[column] - 1)[big].mean() < -0.10


def test_com_direction_matches_the_true_horizontal_force(generated):
    """The generator's GRF meets the floor where the insoles see it, so the line from the CoP
    to the CoM gives the true horizontal force (m a_x of the simulated CoM) while the feet stay
    planted: up to a recovery step's onset (the generator's forward jumps include misjudged
    ones that fall)."""
    from dataclasses import replace

    from pipeline.synth.landing_truth import noise_free_landings

    onsets = [j.onset_s for j in generated.timeline.jumps]
    for (inputs, _), onset in zip(noise_free_landings(generated), onsets, strict=True):
        kw = {"mass_kg": generated.subject.mass_kg, "cutoff_hz": 0.0}
        true = landing_curve(
            inputs, generated.subject.body, horizontal_force="com_acceleration", **kw
        )
        estimated = landing_curve(
            replace(inputs, horizontal_N=None),
            generated.subject.body,
            horizontal_force="com_direction",
            **kw,
        )
        end = 0.4 if not np.isfinite(onset) else min(0.4, onset)
        contact = (true.time > 0.01) & (true.time < end)
        fx = sum(true[f"{s}_fx_N"] for s in ("left", "right"))[contact]
        fx_est = sum(estimated[f"{s}_fx_N"] for s in ("left", "right"))[contact]
        assert np.sqrt(np.mean((fx_est - fx) ** 2)) < 0.05 * np.abs(fx).max() + 5.0


@pytest.mark.slow
def test_session_torques_match_the_noise_free_generator(tmp_path, generated):
    import json

    from pipeline.runner import run_session
    from pipeline.synth.study import write_session

    folder = write_session(tmp_path / "S1" / "forward_none", generated, mcap=False)
    (tmp_path / "S1" / "subject.json").write_text(json.dumps(generated.subject.manifest()))
    result = run_session(folder, tmp_path / "out", until="torque")
    assert not result.error, result.error
    table = result.result("torque").table
    # the generator's insoles read gain x force + offset, gain ~ N(1, 0.03) per foot: the factor
    # from each jump's standing before it undoes their mean gain (docs/model.md §8)
    gains = generated.insole_truth
    mean_gain = 0.5 * (gains["gain_left"] + gains["gain_right"])
    assert table["force_scale"].notna().all()
    np.testing.assert_allclose(table["force_scale"] * mean_gain, 1.0, atol=0.005)
    both = table[table["leg"] == "both"].set_index("jump")
    truth = generated.jumps_table.set_index("jump")  # the noise-free peaks (truth/jumps.csv)
    assert set(both.index) == set(truth.index)
    for column, bias, spread in (
        ("peak_knee_extensor_Nm", 40.0, 60.0),
        ("peak_ankle_plantarflexor_Nm", 20.0, 30.0),
    ):
        error = both[column] - truth.loc[both.index, column]
        # Kinect joint noise (5-11 mm) on the knee's and the CoP's lever arms at ~2 kN is
        # ±25 N·m on the summed knee peak, ±10 N·m at the ankle (docs/validation.md)
        assert abs(error.median()) < bias, (column, error.round(1).tolist())
        assert error.abs().max() < spread + bias, (column, error.round(1).tolist())
