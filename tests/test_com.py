"""com stage: CoM kinematics of synthetic skeletons with known motion, gaps and confidence."""

import numpy as np
import pytest

from pipeline.anthropometry import standing_pose
from pipeline.body import BodyModel
from pipeline.com import compute_com, nominal_rate_hz
from pipeline.constants import GRAVITY_MPS2 as G
from pipeline.io.channels import JOINT_NAMES
from pipeline.stages import defaults
from pipeline.timeseries import TimeSeries

COM = defaults("com")

RATE = 30.0
HEIGHT, MASS = 1.75, 70.0


def _stream(t, joints, conf=None):
    n = len(t)
    data = dict(joints)
    data["joint_confidence"] = (
        np.full((n, 32), 2, dtype=np.int8) if conf is None else conf.astype(np.int8)
    )
    return TimeSeries(t, data, {k: "m" for k in joints}, info={"joint_names": list(JOINT_NAMES)})


def _ballistic(duration_s=2.0, noise_m=0.0, seed=0):
    """A rigid standing skeleton thrown: x at 1.2 m/s, y a parabola under gravity."""
    t = np.arange(0, duration_s, 1 / RATE)
    pose = standing_pose(HEIGHT)
    shift = np.column_stack([1.2 * t, 2.5 * t - 0.5 * G * t**2, 0.0 * t])
    rng = np.random.default_rng(seed)
    joints = {k: v + shift + rng.normal(0, noise_m, (len(t), 3)) for k, v in pose.items()}
    return 5000.0 + t, joints, shift


def test_rigid_flight_follows_the_parabola_and_accelerates_at_minus_g():
    body = BodyModel.for_subject(HEIGHT, MASS)
    t, joints, shift = _ballistic(noise_m=0.002)
    out, _ = compute_com(_stream(t, joints), body, **COM)
    np.testing.assert_allclose(out.time, t, atol=1e-9)
    truth = body.com(standing_pose(HEIGHT)) + shift
    inner = slice(6, -6)  # 0.2 s from the record's ends
    assert np.max(np.abs(out["com_m"][inner] - truth[inner])) < 0.003  # m
    acc = out["com_acc_mps2"][inner]
    # stated tolerance: mean within 0.1 m/s^2 of -g, every sample within 1.5 m/s^2 (2 mm noise)
    assert np.mean(acc[:, 1]) == pytest.approx(-G, abs=0.1)
    assert np.max(np.abs(acc[:, 1] + G)) < 1.5
    assert np.max(np.abs(out["com_vel_mps"][inner, 0] - 1.2)) < 0.05
    assert not out["gap"].any()
    assert out.info["quality"]["missing_share"] == 0.0
    masses = [s["mass_kg"] for s in out.info["segments"].values()]
    assert sum(masses) == pytest.approx(MASS)
    assert out["seg_thigh_left_com_m"].shape == (len(t), 3)


def test_short_gaps_are_filled_and_long_gaps_flagged():
    body = BodyModel.for_subject(HEIGHT, MASS)
    t, joints, shift = _ballistic(duration_s=3.0)
    keep = np.ones(len(t), bool)
    keep[20:23] = False  # 3 frames (0.1 s) never captured: frame_id gap, filled
    keep[50:65] = False  # 15 frames (0.5 s): too long
    body_lost = np.zeros(len(t), bool)
    body_lost[70:72] = True  # frames present, no body: filled
    joints = {k: np.where(body_lost[:, None], np.nan, v) for k, v in joints.items()}
    conf = np.where(body_lost[:, None], -1, 2) * np.ones((1, 32))
    stream = _stream(t[keep], {k: v[keep] for k, v in joints.items()}, conf[keep])
    out, _ = compute_com(stream, body, **{**COM, "cutoff_hz": 0.0})
    assert len(out) == len(t)  # the grid spans the record, missing frames included
    truth = body.com(standing_pose(HEIGHT)) + shift
    for a, b in ((20, 23), (70, 72)):
        assert not out["gap"][a:b].any()
        # the chord under a parabola of curvature -g lies (g/2) s (1 - s) T^2 below it
        span = (b - a + 1) / RATE
        s = (np.arange(a, b) - (a - 1)) / (b - a + 1)
        expected = -0.5 * G * s * (1 - s) * span**2
        np.testing.assert_allclose(out["com_m"][a:b, 1] - truth[a:b, 1], expected, atol=1e-9)
        np.testing.assert_allclose(out["com_m"][a:b, 0], truth[a:b, 0], atol=1e-9)
    assert out["gap"][50:65].all() and not out["gap"][45:50].any()
    assert np.isnan(out["com_m"][50:65]).all()
    q = out.info["quality"]
    assert q["longest_gap_s"] == pytest.approx(15 / RATE)
    assert q["missing_share"] == pytest.approx(20 / len(t))
    assert q["gap_share"] == pytest.approx(15 / len(t))


def test_confidence_none_is_missing_and_low_is_kept_by_default():
    body = BodyModel.for_subject(HEIGHT, MASS)
    t = 100.0 + np.arange(90) / RATE
    pose = standing_pose(HEIGHT, knee_angle_rad=np.full(len(t), np.pi))
    conf = np.full((len(t), 32), 2)
    knee = JOINT_NAMES.index("KNEE_LEFT")
    wrist = JOINT_NAMES.index("WRIST_RIGHT")
    # NONE: the position is garbage and must not be used
    pose["KNEE_LEFT"][40:42] += [0.5, 0.0, 0.5]
    conf[40:42, knee] = 0
    # LOW: the (correct) predicted position is kept
    conf[10:30, wrist] = 1
    out, _ = compute_com(_stream(t, pose, conf), body, **COM)
    still = body.com(standing_pose(HEIGHT))[0]
    assert np.max(np.abs(out["com_m"] - still)) < 1e-9
    used = {"PELVIS", "NECK"}
    for seg in body.segments:
        used.update((seg.proximal, seg.distal, *seg.lateral))
    assert out.info["quality"]["low_confidence_share"] == pytest.approx(20 / (90 * len(used)))
    # treating LOW as missing: a 20-frame (0.67 s) run becomes a flagged gap
    strict, _ = compute_com(_stream(t, pose, conf), body, **{**COM, "min_confidence": 2})
    assert strict["gap"][10:30].all() and not strict["gap"][:10].any()


def test_nominal_rate_snaps_to_kinect_rates():
    jitter = np.random.default_rng(2).normal(0, 2e-4, 100)
    assert nominal_rate_hz(np.arange(100) / 30.0 + jitter) == 30.0
    assert nominal_rate_hz(np.arange(100) / 15.2) == 15.0
    assert nominal_rate_hz(np.arange(100) / 50.0) == pytest.approx(50.0)


def test_camera_stream_through_align_and_com_stands_at_56_percent_of_stature():
    from pipeline.align import find_lab_frame, lab_frame_from_camera_pose, to_lab

    rng = np.random.default_rng(4)
    t = 20.0 + np.arange(120) / RATE
    pose = standing_pose(HEIGHT, knee_angle_rad=np.full(len(t), np.pi))
    camera = lab_frame_from_camera_pose([0.3, 1.2, 2.5], -np.pi / 2 + 0.05, np.radians(9))
    cam = {k: camera.to_camera(v) + rng.normal(0, 0.004, v.shape) for k, v in pose.items()}
    stream = _stream(t, cam)
    lab = to_lab(stream, find_lab_frame(stream, **defaults("align")))
    out, _ = compute_com(lab, BodyModel.for_subject(HEIGHT, MASS), **COM)
    height = np.median(out["com_m"][:, 1]) / HEIGHT
    assert 0.55 <= height <= 0.57
    assert np.max(np.abs(np.median(out["com_m"][:, [0, 2]], axis=0))) < 0.01  # over the ankles
