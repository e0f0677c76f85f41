"""The lab's devices as the virtual subject's session is recorded: clocks, camera, Kinect frames.

Clocks (docs/interfaces.md "Clock convention"):

- session clock ``s`` (the timeline's, from 0); Kinect device clock ``t_k = s + K`` with the first
  frame at ``t_k`` = 0.4–3 s (device timestamps do not start at zero);
- insole clock: its file starts at ``t_ins = 0``; ``t_k = t_ins (1 + drift) + offset_s`` with
  drift ±(10–60) ppm and the insole recording starting 0–2.4 s after the Kinect's first frame;
- the treadmill log is on the Kinect clock.

Camera (Azure Kinect depth camera; docs/formats.md "Azure Kinect body tracking"): at the
subject's LEFT side, 2.0–3.0 m from the
treadmill centre line, 1.0–1.4 m high, looking across the treadmill (lab -z) with a yaw error
of ±6°, tilted 5–12° down, rolled ±1°; built with :func:`pipeline.align.lab_frame_from_camera_pose`,
so in the image the subject jumps to the camera's right (+X). The lab forward axis is what the
align stage recovers from the body's facing direction and the flights.

Kinect noise, per joint and axis: AR(1) with coefficient 0.5 at 30 Hz and stationary SD 5 mm
(face), 6 mm (trunk, hips, knees), 9 mm (ankles, feet, elbows), 11 mm (wrists, hands, tips,
thumbs); 1.5x along the camera's depth axis. Confidence MEDIUM (2), LOW (1) for 2 % of joints
(8 % for the right limbs, on the far side of the camera), whose error gets an extra 15 mm.
0.5 % of captures dropped (``frame_id`` gaps), 0.5 % of frames without a body, and 2–4
episodes of 1–4 s per session where a bystander (a second, standing body with another
``body_id``, 1.5–2.5 m behind the subject and 1–2 m further from the camera) is also tracked.

IMU (per frame, one accelerometer/gyro sample in the ``imu`` list): in every session except the
last forward condition of a subject (so that both of the align stage's methods are exercised);
at rest the accelerometer reads +g along up (IMU axes via the device's IMU→depth rotation,
which differs from the nominal :data:`pipeline.align.IMU_TO_DEPTH_ROTATION` by up to 0.4°), plus
a bias of 0.03 m/s² and noise of 0.02 m/s²; gyro noise 0.002 rad/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from pipeline.constants import GRAVITY_MPS2
from pipeline.synth.skeleton import pose

KINECT_RATE_HZ = 30.0

NOISE_MM = {
    "face": 5.0,
    "trunk": 6.0,
    "distal": 9.0,
    "hand": 11.0,
}
LOW_CONFIDENCE_SHARE = 0.02
LOW_CONFIDENCE_FAR_SIDE_SHARE = 0.08
LOW_CONFIDENCE_EXTRA_MM = 15.0
DROPPED_SHARE = 0.005
NO_BODY_SHARE = 0.005


def _noise_class(name: str) -> str:
    if name in ("HEAD", "NOSE") or name.startswith(("EYE", "EAR")):
        return "face"
    if name.startswith(("WRIST", "HAND", "THUMB")):
        return "hand"
    if name.startswith(("ANKLE", "FOOT", "ELBOW")):
        return "distal"
    return "trunk"


@dataclass(frozen=True)
class Clocks:
    """Device clocks of one session (s); see module docstring."""

    kinect_minus_session_s: float  # K: t_kinect = session + K
    kinect_start_session_s: float
    kinect_stop_session_s: float
    insole_offset_s: float  # t_kinect = t_insole (1 + drift) + offset
    insole_drift: float
    insole_stop_session_s: float

    def kinect_from_session(self, s):
        return np.asarray(s) + self.kinect_minus_session_s

    def insole_from_kinect(self, t_k):
        return (np.asarray(t_k) - self.insole_offset_s) / (1.0 + self.insole_drift)

    def session_from_insole(self, t_ins):
        return (
            np.asarray(t_ins) * (1.0 + self.insole_drift)
            + self.insole_offset_s
            - (self.kinect_minus_session_s)
        )


def draw_clocks(duration_s: float, rng: np.random.Generator) -> Clocks:
    """Random device clocks for a session timeline of ``duration_s`` (module docstring)."""
    k_start = float(rng.uniform(0.1, 0.5))
    first_stamp = float(rng.uniform(0.4, 3.0))
    K = first_stamp - k_start
    i_start = k_start + float(rng.uniform(0.0, 2.0))
    drift = float(rng.choice([-1.0, 1.0]) * rng.uniform(10e-6, 60e-6))
    return Clocks(
        kinect_minus_session_s=K,
        kinect_start_session_s=k_start,
        kinect_stop_session_s=duration_s - float(rng.uniform(0.2, 0.8)),
        insole_offset_s=i_start + K,
        insole_drift=drift,
        insole_stop_session_s=duration_s - float(rng.uniform(0.1, 1.0)),
    )


def draw_camera(rng: np.random.Generator):
    """Camera pose (a :class:`pipeline.align.LabFrame`) and its parameters (module docstring)."""
    from pipeline.align import lab_frame_from_camera_pose

    position = np.array(
        [rng.uniform(0.0, 0.6), rng.uniform(1.0, 1.4), rng.uniform(2.0, 3.0)], dtype=float
    )
    yaw = -math.pi / 2 + math.radians(rng.uniform(-6.0, 6.0))
    tilt = math.radians(rng.uniform(5.0, 12.0))
    roll = math.radians(rng.uniform(-1.0, 1.0))
    frame = lab_frame_from_camera_pose(position, yaw, tilt, roll)
    return frame, {
        "position_lab_m": position.tolist(),
        "look_yaw_deg": math.degrees(yaw),
        "tilt_down_deg": math.degrees(tilt),
        "roll_deg": math.degrees(roll),
    }


def _small_rotation(rng: np.random.Generator, max_deg: float) -> np.ndarray:
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    angle = math.radians(rng.uniform(0.0, max_deg))
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


def _ar1(rng: np.random.Generator, shape: tuple[int, ...], phi: float = 0.5) -> np.ndarray:
    """Unit-variance AR(1) noise along axis 0."""
    e = rng.normal(size=shape) * math.sqrt(1 - phi**2)
    out = np.empty(shape)
    out[0] = rng.normal(size=shape[1:])
    for i in range(1, shape[0]):
        out[i] = phi * out[i - 1] + e[i]
    return out


def _orientations(joints_cam: np.ndarray, names: list[str]) -> np.ndarray:
    """Joint quaternions (n, 32, 4) w, x, y, z: shortest arc from +X to the joint's bone."""
    from pipeline.io.channels import BONE_LIST

    index = {n: i for i, n in enumerate(names)}
    child: dict[str, str] = {}
    parent: dict[str, str] = {}
    for a, b in BONE_LIST:
        child.setdefault(a, b)
        parent[b] = a
    n = joints_cam.shape[0]
    d = np.empty((n, len(names), 3))
    for name, i in index.items():
        if name in child:
            d[:, i] = joints_cam[:, index[child[name]]] - joints_cam[:, i]
        else:
            d[:, i] = joints_cam[:, i] - joints_cam[:, index[parent[name]]]
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    # q = (1 + x.d, x cross d) normalised, x = (1, 0, 0)
    w = 1.0 + d[..., 0]
    q = np.stack([w, np.zeros_like(w), -d[..., 2], d[..., 1]], axis=-1)
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    return q


def kinect_frames(
    subject,
    timeline,
    clocks: Clocks,
    camera,
    rng: np.random.Generator,
    *,
    imu: bool,
) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Frame dicts for :func:`pipeline.io.kinect_write.write_kinect_json` and their truth.

    Returns (frames, truth) where truth has ``time_kinect_s``, ``com_lab_m`` (n, 3) and
    ``knee_angle_rad`` (n,) of the noise-free pose at every captured frame, and the IMU
    extrinsics used. ``com_lab_m`` is the CoM of the subject's own body (de Leva's,
    :mod:`pipeline.synth.deleva`), which the pose puts on the simulated CoM in x and y: the
    truth the com stage's Hanavan CoM is measured against.
    """
    from pipeline.align import IMU_TO_DEPTH_ROTATION
    from pipeline.io.channels import JOINT_NAMES

    names = list(JOINT_NAMES)
    n_all = int((clocks.kinect_stop_session_s - clocks.kinect_start_session_s) * KINECT_RATE_HZ)
    s_all = clocks.kinect_start_session_s + np.arange(n_all) / KINECT_RATE_HZ
    stamps_all = np.round(clocks.kinect_from_session(s_all) * 1e6).astype(np.int64)
    kept = rng.random(n_all) >= DROPPED_SHARE
    kept[0] = True
    frame_ids = np.nonzero(kept)[0]
    s = s_all[kept]
    stamps = stamps_all[kept]
    n = len(s)
    state = timeline.at(s)
    hw = subject.half_stance_width_m
    ank_l = np.column_stack([state["ankle_left_m"], np.full(n, hw)])
    ank_r = np.column_stack([state["ankle_right_m"], np.full(n, -hw)])
    joints, alpha = pose(
        subject,
        state["com_m"],
        ank_l,
        ank_r,
        state["arm_abduction_rad"],
        state["arm_flexion_rad"],
    )
    lab = np.stack([joints[name] for name in names], axis=1)  # (n, 32, 3)
    com_lab = subject.body.com(joints)
    cam = camera.to_camera(lab)  # m
    # noise
    sd = np.array([NOISE_MM[_noise_class(nm)] for nm in names]) * 1e-3
    depth_axis = np.array([1.0, 1.0, 1.5])
    noise = _ar1(rng, (n, 32, 3)) * sd[None, :, None] * depth_axis
    far = np.array([nm.endswith("_RIGHT") for nm in names])
    p_low = np.where(far, LOW_CONFIDENCE_FAR_SIDE_SHARE, LOW_CONFIDENCE_SHARE)
    low = rng.random((n, 32)) < p_low[None, :]
    noise += low[..., None] * rng.normal(size=(n, 32, 3)) * LOW_CONFIDENCE_EXTRA_MM * 1e-3
    measured = cam + noise
    quats = _orientations(cam, names)
    confidence = np.where(low, 1, 2).astype(int)
    no_body = rng.random(n) < NO_BODY_SHARE
    no_body[0] = False
    # bystander episodes
    bystander = np.zeros(n, dtype=np.int64)
    n_ep = int(rng.integers(2, 5))
    for e in range(n_ep):
        start = int(rng.integers(0, max(1, n - 120)))
        length = int(rng.uniform(1.0, 4.0) * KINECT_RATE_HZ)
        bystander[start : start + length] = e + 2
    stand = np.stack([np.asarray(subject.template[nm], float)[0] for nm in names])
    # IMU
    imu_rot = IMU_TO_DEPTH_ROTATION @ _small_rotation(rng, 0.4)
    acc_rest = imu_rot.T @ (GRAVITY_MPS2 * camera.up_cam)
    acc_bias = rng.normal(0.0, 0.03, 3)
    gyro_bias = rng.normal(0.0, 0.001, 3)
    frames: list[dict[str, Any]] = []
    for i in range(n):
        bodies = []
        if not no_body[i]:
            bodies.append(
                {
                    "body_id": 1,
                    "confidence_level": confidence[i].tolist(),
                    "joint_orientations": np.round(quats[i], 6).tolist(),
                    "joint_positions": np.round(measured[i] * 1000.0, 3).tolist(),
                }
            )
        if bystander[i]:
            place = np.array([-2.0 + 0.1 * (bystander[i] % 3), 0.0, -1.5 - 0.2 * bystander[i]])
            pts = camera.to_camera(stand + place) + rng.normal(0.0, 0.008, (32, 3))
            other = {
                "body_id": int(bystander[i]),
                "confidence_level": [2] * 32,
                "joint_orientations": np.round(_orientations(pts[None], names)[0], 6).tolist(),
                "joint_positions": np.round(pts * 1000.0, 3).tolist(),
            }
            if rng.random() < 0.5:
                bodies.insert(0, other)
            else:
                bodies.append(other)
        frame: dict[str, Any] = {
            "bodies": bodies,
            "frame_id": int(frame_ids[i]),
            "num_bodies": len(bodies),
            "timestamp_usec": int(stamps[i]),
        }
        if imu:
            acc = acc_rest + acc_bias + rng.normal(0.0, 0.02, 3)
            gyro = gyro_bias + rng.normal(0.0, 0.002, 3)
            frame["imu"] = [
                {
                    "acc_sample": np.round(acc, 6).tolist(),
                    "acc_timestamp_usec": int(stamps[i]) - 350,
                    "gyro_sample": np.round(gyro, 6).tolist(),
                    "gyro_timestamp_usec": int(stamps[i]) - 350,
                    "temperature": 31.5,
                }
            ]
        frames.append(frame)
    truth = {
        "time_kinect_s": stamps * 1e-6,
        "session_s": s,
        "com_lab_m": com_lab,
        "knee_angle_rad": alpha,
        "joints_lab_m": lab,
        "imu_to_depth_rotation": imu_rot.tolist(),
    }
    return frames, truth


def treadmill_series(timeline, clocks: Clocks, rng: np.random.Generator, rate_hz: float = 50.0):
    """The belt log on the Kinect clock (TimeSeries ``belt_speed_mps``, ``belt_acc_mps2``).

    Speed encoder noise 2 mm/s while the belt moves; exactly 0 at rest.
    """
    from pipeline.timeseries import TimeSeries

    n = int((clocks.kinect_stop_session_s - clocks.kinect_start_session_s) * rate_hz)
    s = clocks.kinect_start_session_s + np.arange(n) / rate_hz
    st = timeline.at(s)
    speed = st["belt_speed_mps"]
    moving = np.abs(speed) > 1e-4
    speed = np.where(moving, speed + rng.normal(0.0, 0.002, n), 0.0)
    return TimeSeries(
        time=np.round(clocks.kinect_from_session(s), 6),
        data={"belt_speed_mps": speed, "belt_acc_mps2": np.where(moving, st["belt_acc_mps2"], 0.0)},
        units={"belt_speed_mps": "m/s", "belt_acc_mps2": "m/s^2"},
        info={"source": "synthetic treadmill controller"},
    )
