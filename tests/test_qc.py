"""QC views: contact sheets and videos of landings, and the combined GRF/CoP."""

from __future__ import annotations

import cv2
import matplotlib.image as mpimg
import numpy as np
import pandas as pd
import pytest

from pipeline.qc import (
    com_trace,
    contact_sheet,
    grf_and_cop,
    landing_title,
    qc_landings,
    qc_video,
)
from pipeline.timeseries import TimeSeries

BONES = [
    ("HEAD", "NECK"),
    ("NECK", "PELVIS"),
    ("PELVIS", "HIP_LEFT"),
    ("HIP_LEFT", "KNEE_LEFT"),
    ("KNEE_LEFT", "ANKLE_LEFT"),
    ("PELVIS", "HIP_RIGHT"),
    ("HIP_RIGHT", "KNEE_RIGHT"),
    ("KNEE_RIGHT", "ANKLE_RIGHT"),
]
TOUCHDOWN_S = 2.0


def _session(rate_hz: float = 30.0, duration_s: float = 4.0):
    """A stick figure that lands at 2 s and squats (knees forward), lab frame (m)."""
    t = np.arange(0.0, duration_s, 1.0 / rate_hz) + 100.0
    since = np.clip(t - (100.0 + TOUCHDOWN_S), 0.0, None)
    squat = 0.15 * np.sin(np.minimum(since, 0.5) * np.pi)  # knee travel (m)
    lift = np.where(t < 100.0 + TOUCHDOWN_S, 0.2, 0.0)  # in flight before touchdown
    joints = {}
    for side, z in (("LEFT", 0.1), ("RIGHT", -0.1)):
        joints[f"ANKLE_{side}"] = np.column_stack([0 * t, 0.08 + lift, z + 0 * t])
        joints[f"KNEE_{side}"] = np.column_stack([squat, 0.5 + lift - squat / 2, z + 0 * t])
        joints[f"HIP_{side}"] = np.column_stack([0 * t, 0.95 + lift - squat, z + 0 * t])
    joints["PELVIS"] = np.column_stack([0 * t, 0.95 + lift - squat, 0 * t])
    joints["NECK"] = np.column_stack([0.05 + 0 * t, 1.5 + lift - squat, 0 * t])
    joints["HEAD"] = np.column_stack([0.07 + 0 * t, 1.7 + lift - squat, 0 * t])
    joints_lab = TimeSeries(t, joints, units={k: "m" for k in joints})
    com = TimeSeries(t, {"com_m": np.column_stack([0.02 + 0 * t, 1.0 + lift - squat, 0 * t])})
    tf = np.arange(0.0, duration_s, 0.01) + 100.0
    on = tf >= 100.0 + TOUCHDOWN_S
    forces = TimeSeries(
        tf,
        {
            "left_force_N": np.where(on, 400.0, 0.0),
            "right_force_N": np.where(on, 350.0, 0.0),
            "left_cop_m": np.column_stack([0.05 + 0 * tf, 0 * tf, 0.1 + 0 * tf]),
            "right_cop_m": np.column_stack([0.03 + 0 * tf, 0 * tf, -0.1 + 0 * tf]),
        },
    )
    return joints_lab, com, forces


def _pixels_near(image: np.ndarray, rgb: tuple[float, float, float], tol: float = 0.06) -> int:
    return int((np.abs(image[:, :, :3] - np.asarray(rgb)) < tol).all(axis=2).sum())


def test_grf_and_cop_weighted_by_force():
    t = np.arange(4.0)
    forces = TimeSeries(
        t,
        {
            "left_force_N": np.array([300.0, np.nan, np.nan, 0.0]),
            "right_force_N": np.array([100.0, 200.0, np.nan, 0.0]),
            "left_cop_m": np.tile([0.1, 0.0, 0.1], (4, 1)),
            "right_cop_m": np.tile([0.3, 0.0, -0.1], (4, 1)),
        },
    )
    total, cop = grf_and_cop(forces)
    np.testing.assert_allclose(total[:2], [400.0, 200.0])
    assert np.isnan(total[2]) and total[3] == 0.0
    np.testing.assert_allclose(cop[0], [0.15, 0.0, 0.05])  # (300*0.1 + 100*0.3) / 400
    np.testing.assert_allclose(cop[1], [0.3, 0.0, -0.1])
    assert np.isnan(cop[2:]).all()  # no force, or zero force: no CoP


def test_grf_with_one_insole_only():
    forces = TimeSeries(np.arange(3.0), {"right_force_N": np.array([1.0, 2.0, 3.0])})
    total, cop = grf_and_cop(forces)
    np.testing.assert_allclose(total, [1.0, 2.0, 3.0])
    assert np.isnan(cop).all()


def test_landing_title():
    assert landing_title(3, True, "no step") == "Jump 3 — observed stable — no step"
    assert landing_title(4, False, "") == "Jump 4 — observed unstable"
    assert landing_title(5, None, "") == "Jump 5 — observed unlabelled"


def test_contact_sheet_size_and_content(tmp_path):
    joints_lab, com, forces = _session()
    path = contact_sheet(
        tmp_path / "sheet.png",
        joints_lab=joints_lab,
        com=com,
        forces=forces,
        touchdown_s=100.0 + TOUCHDOWN_S,
        title=landing_title(1, True, "no step"),
        bones=BONES,
        size_px=(900, 480),
    )
    image = mpimg.imread(path)
    assert image.shape[:2] == (480, 900)
    assert len(np.unique(image.reshape(-1, image.shape[2]), axis=0)) > 20
    gold, green = (1.0, 0.843, 0.0), (0.173, 0.627, 0.173)  # CoM marker, GRF arrow
    assert _pixels_near(image, gold) > 100
    assert _pixels_near(image, green) > 100

    # without forces: no CoP/GRF drawn beyond the legend's sample markers
    bare = contact_sheet(
        tmp_path / "bare.png",
        joints_lab=joints_lab,
        com=com,
        forces=None,
        touchdown_s=100.0 + TOUCHDOWN_S,
        title="x",
        bones=BONES,
        size_px=(900, 480),
    )
    assert _pixels_near(mpimg.imread(bare), green) < _pixels_near(image, green) / 2


def test_video_frame_count_and_size(tmp_path):
    joints_lab, com, forces = _session()
    path = qc_video(
        tmp_path / "jump.mp4",
        joints_lab=joints_lab,
        com=com,
        forces=forces,
        touchdown_s=100.0 + TOUCHDOWN_S,
        title="Jump 1",
        bones=BONES,
        start_s=-0.2,
        stop_s=0.5,
        fps=20.0,
        size_px=(320, 240),
    )
    # frames at -0.2, -0.15, ..., +0.5 s: 0.7 s * 20 fps + 1 = 15
    cap = cv2.VideoCapture(str(path))
    assert cap.isOpened()
    frames = []
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        frames.append(frame)
    cap.release()
    assert len(frames) == 15
    assert frames[0].shape == (240, 320, 3)
    assert frames[0].std() > 5  # not one colour
    assert not list(tmp_path.glob(".*")), "temporary file left behind"


def test_qc_landings_writes_one_sheet_per_jump(tmp_path):
    joints_lab, com, forces = _session()
    landings = pd.DataFrame(
        {
            "jump": [1, 2],
            "touchdown_s": [101.0, 100.0 + TOUCHDOWN_S],
            "observed_stable": [1, np.nan],
            "evidence": ["no step", None],
        }
    )
    written = qc_landings(
        tmp_path,
        joints_lab=joints_lab,
        com=com,
        forces=forces,
        landings=landings,
        bones=BONES,
        video=False,
    )
    assert [p.name for p in written] == ["jump_01.png", "jump_02.png"]
    assert all(p.stat().st_size > 1000 for p in written)


def test_a_sheet_does_not_depend_on_the_sheets_before_or_on_the_process_style(tmp_path):
    """The sheets share one figure, emptied between them, and their own style: a sheet drawn
    after another is the sheet drawn alone, under whatever rcParams the process has."""
    import matplotlib

    joints_lab, com, forces = _session()
    landings = pd.DataFrame(
        {
            "jump": [1, 2],
            "touchdown_s": [101.0, 100.0 + TOUCHDOWN_S],
            "observed_stable": [1, 0],
            "evidence": ["no step", "step"],
        }
    )
    common = dict(joints_lab=joints_lab, com=com, forces=forces, bones=BONES, video=False)
    both = qc_landings(tmp_path / "both", landings=landings, **common)
    with matplotlib.rc_context({"axes.grid": False, "font.size": 14, "lines.linewidth": 3.0}):
        (alone,) = qc_landings(tmp_path / "alone", landings=landings.iloc[1:], **common)
    assert alone.read_bytes() == both[1].read_bytes() != both[0].read_bytes()


def test_bones_with_missing_joints_are_skipped(tmp_path):
    joints_lab, com, forces = _session()
    reduced = joints_lab.select([c for c in joints_lab.channels if c != "KNEE_LEFT"])
    path = contact_sheet(
        tmp_path / "s.png",
        joints_lab=reduced,
        com=com,
        forces=forces,
        touchdown_s=100.0 + TOUCHDOWN_S,
        title="reduced",
        bones=BONES,
        size_px=(600, 360),
    )
    assert mpimg.imread(path).shape[:2] == (360, 600)


def test_lab_forces_places_the_cop_on_the_heel_toe_axis():
    from pipeline.io.moticon import insole_outline_m
    from pipeline.qc import lab_forces

    length = insole_outline_m(6)[1]
    t = np.arange(3.0)
    # left foot points forward (+x) from the ankle at x = 0.2; right foot points backward
    joints = TimeSeries(
        t,
        {
            "ANKLE_LEFT": np.tile([0.2, 0.08, 0.1], (3, 1)),
            "FOOT_LEFT": np.tile([0.35, 0.03, 0.1], (3, 1)),
            "ANKLE_RIGHT": np.tile([0.0, 0.08, -0.1], (3, 1)),
            "FOOT_RIGHT": np.tile([-0.15, 0.03, -0.1], (3, 1)),
        },
    )
    along = np.array([-0.5, 0.5, 0.0])  # heel edge, toe edge, middle of the insole
    insoles = TimeSeries(
        t,
        {
            "left_force_N": np.full(3, 300.0),
            "left_cop": np.column_stack([along, np.zeros(3)]),
            "right_force_N": np.full(3, 300.0),
            "right_cop": np.column_stack([along, np.zeros(3)]),
        },
    )
    forces = lab_forces(insoles, joints, insole_size=6)
    # heel 1/4 of the insole behind the ankle, toe 3/4 ahead (docs/model.md §1)
    expected = np.array([-0.25, 0.75, 0.25]) * length
    np.testing.assert_allclose(forces["left_cop_m"][:, 0], 0.2 + expected)
    np.testing.assert_allclose(forces["right_cop_m"][:, 0], 0.0 - expected)
    np.testing.assert_allclose(forces["left_cop_m"][:, 1:], [[0.0, 0.1]] * 3)
    np.testing.assert_allclose(forces["left_force_N"], 300.0)
    assert "left_cop_m" not in lab_forces(insoles, joints, insole_size=None)


def test_default_bones_are_the_kinect_bone_list(tmp_path):
    from pipeline.io.channels import BONE_LIST

    joints_lab, com, forces = _session()
    joints = {n: joints_lab["PELVIS"] for pair in BONE_LIST for n in pair}
    joints.update({n: joints_lab[n] for n in joints_lab.channels})
    full = TimeSeries(joints_lab.time, joints)
    path = contact_sheet(
        tmp_path / "k.png",
        joints_lab=full,
        com=com,
        forces=forces,
        touchdown_s=100.0 + TOUCHDOWN_S,
        title="Kinect bones",
        size_px=(600, 360),
    )
    assert mpimg.imread(path).shape[:2] == (360, 600)


def _window_with_landing(refined_td_s: float) -> TimeSeries:
    """A landings-stage window whose insole landing drops the CoM by 0.1 m (1 - cos) in 0.5 s."""
    t = np.arange(1, 61) / 50.0  # s since the refined touchdown
    drop = 0.05 * (1 - np.cos(np.pi * np.minimum(t, 0.5) / 0.5))
    landing = TimeSeries(t, {"com_drop_m": drop}, info={"touchdown_s": refined_td_s})
    return TimeSeries(np.zeros(1), {}, info={"insole_landing": landing})


def test_com_trace_is_relative_to_the_refined_touchdown():
    _, com, _ = _session()
    td = 100.0 + TOUCHDOWN_S
    trace = com_trace(_window_with_landing(td + 0.004), com, td, (-0.2, 1.5), 0.003)
    # the stick figure's CoM: 1.2 m in flight, then 1.0 - squat; its change since td + 4 ms
    y = com.select(["com_m"]).resampled(np.array([td + 0.004, td + 0.3]))["com_m"][:, 1]
    k = int(np.argmin(np.abs(trace.kinect_t_s - 0.3)))
    assert trace.kinect_dy_m[k] == pytest.approx(y[1] - y[0], abs=1e-9)
    assert trace.grf_t_s[0] == pytest.approx(0.004) and trace.grf_dy_m[0] == 0.0
    assert trace.grf_dy_m.min() == pytest.approx(-0.1) and trace.rmse_m == 0.003
    bare = com_trace(None, com, td, (-0.2, 1.5), float("nan"))
    assert bare.grf_t_s.size == 0 and bare.kinect_dy_m[20] == pytest.approx(0.0, abs=1e-9)


def test_contact_sheet_draws_the_com_check_strip(tmp_path):
    joints_lab, com, forces = _session()
    td = 100.0 + TOUCHDOWN_S
    common = dict(joints_lab=joints_lab, com=com, forces=forces, touchdown_s=td, bones=BONES)
    goldenrod = (0.855, 0.647, 0.125)  # the Kinect trace; the CoM marker is gold
    plain = mpimg.imread(contact_sheet(tmp_path / "a.png", title="a", **common))
    trace = com_trace(_window_with_landing(td), com, td, (-0.2, 1.5), 0.003)
    with_trace = mpimg.imread(contact_sheet(tmp_path / "b.png", title="b", trace=trace, **common))
    assert with_trace.shape == plain.shape
    assert _pixels_near(plain, goldenrod) < 20 < 200 < _pixels_near(with_trace, goldenrod)
    # qc_landings draws it from the windows and the table's RMSE
    landings = pd.DataFrame(
        {
            "jump": [1],
            "touchdown_s": [td],
            "observed_stable": [1],
            "evidence": ["no step"],
            "com_grf_rmse_m": [0.003],
        }
    )
    (sheet,) = qc_landings(
        tmp_path / "qc",
        joints_lab=joints_lab,
        com=com,
        forces=forces,
        landings=landings,
        windows=[_window_with_landing(td)],
        bones=BONES,
        video=False,
    )
    assert _pixels_near(mpimg.imread(sheet), goldenrod) > 200
