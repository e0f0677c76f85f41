"""Landings stage (docs/model.md §6-7): touchdown state, windows, observed labels, manual override."""

import numpy as np
import pandas as pd
import pytest

from pipeline.anthropometry import standing_pose
from pipeline.constants import GRAVITY_MPS2 as G
from pipeline.errors import JumplabError
from pipeline.events import Jump
from pipeline.landing_labels import read_manual_labels
from pipeline.landings import TABLE_COLUMNS, bridge_insole_gaps, extract_landings, knee_angle_rad
from pipeline.report.tables import validate_table
from pipeline.stages import defaults
from pipeline.timeseries import TimeSeries

RATE_HZ = 30.0
H = 1.75
TD = 2.013  # touchdown, deliberately between two Kinect frames
TAKEOFF = 1.613


def smooth_step(t, t0, duration):
    """0 before t0, 1 after t0 + duration, C1 cosine ramp in between."""
    s = np.clip((t - t0) / duration, 0.0, 1.0)
    return 0.5 - 0.5 * np.cos(np.pi * s)


def make_session(
    *,
    com_x0=0.05,
    vx=0.8,
    vy=-1.1,
    belt_mps=0.0,
    ankle_plant_x=(0.01, -0.03),
    step=None,
    hand_move=None,
    trunk_bump_deg=0.0,
    knee_rad=np.pi,
    duration_s=5.0,
    td=TD,
    takeoff=TAKEOFF,
):
    """A synthetic lab-frame session: one jump, touchdown at ``td``.

    The CoM moves on one parabola, horizontal velocity vx, vertical velocity vy at ``td`` and
    acceleration -g (linear in x, so interpolation of x is exact anywhere); the ankles rest
    at ``ankle_plant_x`` (left, right) on a belt whose surface moves at ``belt_mps`` along +x.
    ``step``: (side, dx_m, start_s after TD) - that ankle moves dx relative to the belt.
    ``hand_move``: (side, dx_m, start_s) - that hand moves dx relative to the trunk.
    """
    t = np.arange(int(duration_s * RATE_HZ)) / RATE_HZ + 0.4
    n = len(t)
    lean = np.radians(trunk_bump_deg) * (
        smooth_step(t, td + 0.5, 0.2) - smooth_step(t, td + 0.8, 0.2)
    )
    pose = standing_pose(H, knee_angle_rad=np.full(n, knee_rad), trunk_lean_rad=lean)
    tau = t - td
    com = np.column_stack([com_x0 + vx * tau, 1.0 + vy * tau - 0.5 * G * tau**2, np.zeros(n)])
    body_shift = com - np.array([0.0, 1.0, 0.0])
    joints = {name: p + body_shift for name, p in pose.items()}
    belt_disp = belt_mps * tau
    for k, side in enumerate(("LEFT", "RIGHT")):
        ankle = pose[f"ANKLE_{side}"].copy()
        ankle[:, 0] = ankle_plant_x[k] + belt_disp
        if step is not None and step[0] == side.lower():
            ankle[:, 0] += step[1] * smooth_step(t, td + step[2], 0.3)
        foot_offset = pose[f"FOOT_{side}"] - pose[f"ANKLE_{side}"]
        joints[f"ANKLE_{side}"] = ankle
        joints[f"FOOT_{side}"] = ankle + foot_offset
    if hand_move is not None:
        side, dx, start = hand_move
        joints[f"HAND_{side.upper()}"][:, 0] += dx * smooth_step(t, td + start, 0.25)
    vel = np.column_stack([np.full(n, vx), vy - G * tau, np.zeros(n)])
    com_ts = TimeSeries(t, {**joints, "com_m": com, "com_vel_mps": vel})
    ti = np.arange(int(duration_s * 100)) / 100.0 + 0.4
    contact = (ti >= td).astype(float)
    insoles = TimeSeries(ti, {"left_force_N": 380.0 * contact, "right_force_N": 360.0 * contact})
    treadmill = TimeSeries(t, {"belt_speed_mps": np.full(n, belt_mps)})
    jumps = [
        Jump(
            takeoff_s=takeoff,
            touchdown_s=td,
            flight_s=td - takeoff,
            peak_landing_force_N=1800.0,
            settled_s=td + 1.0,
        )
    ]
    return com_ts, insoles, jumps, treadmill


def run(com_ts, insoles, jumps, treadmill, **kwargs):
    return extract_landings(
        com_ts,
        insoles,
        jumps,
        treadmill,
        subject="S1",
        session="forward_none",
        condition="none",
        **{**defaults("landings"), **kwargs},
    )


def test_touchdown_state_of_a_synthetic_path_is_exact_on_a_moving_belt():
    com_x0, vx, vy, belt = 0.05, 0.8, -1.1, 0.3
    plant = (0.01, -0.03)
    # take-off and touchdown on Kinect frames (t = 0.4 + k / 30 s): every value is exact
    session = make_session(
        com_x0=com_x0, vx=vx, vy=vy, belt_mps=belt, ankle_plant_x=plant, td=2.0, takeoff=1.6
    )
    res = run(*session)
    row = res.table.iloc[0]
    mid_x = 0.5 * (plant[0] + plant[1])
    ankle_y = 0.039 * H  # standing_pose's ankle height
    assert row["x0_m"] == pytest.approx(com_x0 - mid_x, abs=1e-9)
    assert row["y0_m"] == pytest.approx(1.0 - ankle_y, abs=1e-9)
    assert row["vx0_mps"] == pytest.approx(vx - belt, abs=1e-9)  # relative to the belt
    assert row["vy0_mps"] == pytest.approx(vy, abs=1e-9)
    assert row["r0_m"] == pytest.approx(np.hypot(com_x0 - mid_x, 1.0 - ankle_y), abs=1e-9)
    assert row["left_ankle_x_m"] == pytest.approx(plant[0], abs=1e-9)
    assert row["right_ankle_x_m"] == pytest.approx(plant[1], abs=1e-9)
    assert row["belt_speed_td_mps"] == pytest.approx(belt)
    assert row["type"] == "forward"  # 0.8 m/s for 0.4 s of flight: 0.32 m forward
    assert list(res.table.columns) == TABLE_COLUMNS
    assert validate_table("landings", res.table) == []

    w = res.windows[0]
    assert len(w) == 221 and w.time[0] == pytest.approx(-0.2) and w.time[-1] == pytest.approx(2.0)
    assert w.info["touchdown_s"] == 2.0 and w.info["type"] == "forward"
    i_td = 20
    np.testing.assert_allclose(w["com_rel_m"][i_td], [row["x0_m"], row["y0_m"]], atol=1e-12)
    # relative to the belt-carried ankle: x(t) = x0 + (vx - belt) t exactly
    np.testing.assert_allclose(w["com_rel_m"][:, 0], row["x0_m"] + (vx - belt) * w.time, atol=1e-9)
    np.testing.assert_allclose(w["com_rel_vel_mps"][:, 0], vx - belt, atol=1e-9)
    np.testing.assert_allclose(w["com_rel_vel_mps"][i_td, 1], vy, atol=1e-9)
    np.testing.assert_allclose(w["com_abs_vx_mps"], vx, atol=1e-9)  # lab frame CoM vx
    np.testing.assert_allclose(w["r_m"], np.hypot(*w["com_rel_m"].T), atol=1e-12)
    after = w.time > 0.02
    np.testing.assert_allclose(w["grf_N"][after], 740.0)
    np.testing.assert_allclose(w["grf_left_N"][after] + w["grf_right_N"][after], w["grf_N"][after])


def test_touchdown_state_between_frames():
    com_x0, vx, vy, belt = 0.05, 0.8, -1.1, 0.3
    row = run(*make_session(com_x0=com_x0, vx=vx, vy=vy, belt_mps=belt)).table.iloc[0]
    assert row["x0_m"] == pytest.approx(com_x0 + 0.01, abs=1e-9)  # x is linear in t: exact
    assert row["vx0_mps"] == pytest.approx(vx - belt, abs=1e-9)
    # y between frames: linear interpolation of the parabola, error <= g dt^2 / 8 = 1.4 mm
    assert row["y0_m"] == pytest.approx(1.0 - 0.039 * H, abs=g_dt2_8())
    assert row["vy0_mps"] == pytest.approx(vy, abs=2 * g_dt2_8() / (TD - TAKEOFF))


def g_dt2_8():
    return G / RATE_HZ**2 / 8


def test_knee_angle_and_vertical_type():
    knee = np.radians(150.0)
    # ankles where the rigid pose puts them at touchdown (on a frame): the joints are the pose's
    session = make_session(
        com_x0=0.05, vx=0.1, ankle_plant_x=(0.05, 0.05), knee_rad=knee, td=2.0, takeoff=1.6
    )
    res = run(*session)
    row = res.table.iloc[0]
    assert row["knee_angle_td_deg"] == pytest.approx(150.0, abs=1e-6)
    assert res.windows[0]["knee_angle_rad"][20] == pytest.approx(knee, abs=1e-8)
    assert row["type"] == "vertical"  # 0.04 m forward in flight


def test_session_protocol_sets_the_type():
    session = make_session(vx=0.1)
    assert run(*session, protocol="forward").table.iloc[0]["type"] == "forward"
    assert run(*session, protocol="mixed").table.iloc[0]["type"] == "vertical"


def test_knee_angle_closed_form():
    hip = np.array([[0.0, 1.0, 0.0]])
    k = np.array([[0.0, 0.5, 0.0]])
    ankle = np.array([[0.5 * np.sin(np.radians(40)), 0.5 - 0.5 * np.cos(np.radians(40)), 0.0]])
    assert knee_angle_rad(hip, k, ankle)[0] == pytest.approx(np.radians(140.0))


def test_quiet_landing_on_a_moving_belt_is_stable():
    res = run(*make_session(belt_mps=0.4))
    row = res.table.iloc[0]
    assert row["observed_stable"] == 1 and row["label_source"] == "auto"
    assert row["step_left_m"] < 1e-9 and row["step_right_m"] < 1e-9
    assert row["trunk_excursion_deg"] < 1e-6 and row["arm_excursion_m"] < 1e-9
    assert row["evidence"].startswith("no step")


@pytest.mark.parametrize("belt", [0.0, 0.4])
def test_a_step_makes_the_landing_unstable_with_evidence(belt):
    res = run(*make_session(belt_mps=belt, step=("right", 0.15, 0.5)))
    row = res.table.iloc[0]
    assert row["observed_stable"] == 0
    assert row["step_right_m"] == pytest.approx(0.15, abs=1e-6)
    assert row["step_left_m"] < 1e-9
    assert row["evidence"] == "right foot moved 0.150 m"


def test_a_small_foot_shift_stays_stable():
    res = run(*make_session(step=("left", 0.05, 0.5)))
    row = res.table.iloc[0]
    assert row["observed_stable"] == 1
    assert row["step_left_m"] == pytest.approx(0.05, abs=1e-6)


def test_a_step_after_the_label_window_is_ignored():
    res = run(*make_session(step=("left", 0.2, 1.6)))
    assert res.table.iloc[0]["observed_stable"] == 1


def test_arm_swing_makes_the_landing_unstable():
    res = run(*make_session(hand_move=("left", 0.35, 0.6)))
    row = res.table.iloc[0]
    assert row["observed_stable"] == 0
    assert row["arm_excursion_m"] == pytest.approx(0.35, abs=1e-6)
    assert row["evidence"] == "left hand moved 0.350 m"


def test_trunk_adjustment_makes_the_landing_unstable():
    res = run(*make_session(trunk_bump_deg=25.0))
    row = res.table.iloc[0]
    assert row["observed_stable"] == 0
    assert row["trunk_excursion_deg"] == pytest.approx(25.0, abs=0.5)
    assert row["evidence"].startswith("trunk excursion")
    assert row["arm_excursion_m"] < 2e-3  # the arms lean with the trunk (interpolation error only)
    small = run(*make_session(trunk_bump_deg=8.0)).table.iloc[0]
    assert small["observed_stable"] == 1


def test_thresholds_are_configurable():
    session = make_session(step=("left", 0.05, 0.5))
    assert run(*session, step_threshold_m=0.04).table.iloc[0]["observed_stable"] == 0


def test_manual_labels_override(tmp_path):
    path = tmp_path / "labels.csv"
    path.write_text("jump,observed_stable\n1,1\n", encoding="utf-8")
    labels = read_manual_labels(path)
    assert labels == {1: 1}
    res = run(*make_session(step=("right", 0.15, 0.5)), manual_labels=labels)
    row = res.table.iloc[0]
    assert row["observed_stable"] == 1 and row["label_source"] == "manual"
    assert "right foot moved 0.150 m" in row["evidence"]


@pytest.mark.parametrize(
    ("text", "where"),
    [
        ("jump,stable\n1,1\n", "line 1"),
        ("jump,observed_stable\n1,yes\n", "line 2"),
        ("jump,observed_stable\n1,1\nx,0\n", "line 3"),
        ("jump,observed_stable\n1,1\n1,0\n", "line 3"),
    ],
)
def test_bad_manual_label_files_name_the_line(tmp_path, text, where):
    path = tmp_path / "labels.csv"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(JumplabError) as err:
        read_manual_labels(path)
    assert str(err.value).startswith(f"{path}, {where}: ")


def test_manual_label_for_an_unknown_jump_is_refused():
    with pytest.raises(JumplabError, match="jump 7"):
        run(*make_session(), manual_labels={7: 0})


def test_window_is_nan_where_the_recording_ends():
    res = run(*make_session(duration_s=2.9))  # ends 1.29 s after touchdown
    w = res.windows[0]
    late = w.time > 2.9 + 0.4 - 1 / RATE_HZ - TD
    assert late.any() and np.isnan(w["com_rel_m"][late]).all()
    assert np.isfinite(w["com_rel_m"][~late]).all()
    # no cue within the 1.29 s recorded, but a step could come before 1.5 s: not labelled
    assert pd.isna(res.table.iloc[0]["observed_stable"])
    assert "not labelled" in res.table.iloc[0]["evidence"]


def test_short_insole_gaps_are_bridged_long_ones_kept():
    t = np.arange(100) / 50.0
    force = 2.0 * t + 100.0
    force[10] = np.nan  # one empty row (20 ms)
    force[40:60] = np.nan  # 0.4 s without the insole
    out = bridge_insole_gaps(TimeSeries(t, {"left_force_N": force.copy()}))["left_force_N"]
    assert out[10] == pytest.approx(2.0 * t[10] + 100.0)
    assert np.isnan(out[40:60]).all() and np.isfinite(np.delete(out, range(40, 60))).all()


def test_com_check_is_empty_with_its_reason_when_the_force_allows_none():
    # the synthetic insoles read zero before touchdown: no quiet standing, no force landing
    com_ts, insoles, jumps, treadmill = make_session()
    res = run(com_ts, insoles, jumps, treadmill)
    row = res.table.iloc[0]
    assert np.isnan(row["com_grf_rmse_m"]) and "no force landing" in row["com_grf_note"]
    assert res.windows[0].info["insole_landing"] is None
    cut = [Jump(None, TD, None, 1800.0, TD + 1.0)]  # take-off not observed
    row = run(com_ts, insoles, cut, treadmill).table.iloc[0]
    assert np.isnan(row["com_grf_rmse_m"]) and "no take-off" in row["com_grf_note"]
    assert validate_table("landings", res.table) == []
