"""Posing the 32 Kinect joints so that the body's CoM is the simulated CoM (docs/model.md §2, §16).

Kinematic body (lab frame: x forward, y up, z left; metres):

- ankles where the timeline puts them (on the belt during contact), feet flat (FOOT joint at the
  template's offset from the ankle);
- the hip centre (PELVIS) at distance ``L = 2 l sin(alpha / 2)`` from the ankle midpoint, with
  ``alpha = alpha(r)`` of docs/model.md §2 (``r`` = |CoM - ankle midpoint|, the subject's ``c`` and
  ``l``), hips ``HIP_WIDTH`` apart like the ankles, so with both feet side by side each leg's
  hip–ankle distance is L and its knee angle (thigh = shank = l, knee in front) is alpha(r);
- everything above the pelvis (the upright template of :func:`pipeline.anthropometry.standing_pose`)
  rotated forward by a trunk lean ``psi`` about PELVIS; the arms first raised about the shoulders
  by the timeline's balancing excursion (abduction, then forward flexion).

Two unknowns per frame — the direction ``phi`` of the ankle→hip line and the lean ``psi`` — are
solved by Newton's method (finite-difference Jacobian, vectorised over frames) so that the
whole-body CoM of the subject's body (``subject.body.com``: the generator's de Leva body,
:class:`pipeline.synth.deleva.DeLevaBody`, not the pipeline's Hanavan model) equals the target
CoM in x and y to 1e-9 m. The lateral (z) CoM is whatever the symmetric body gives.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

UPPER_BODY = (
    "PELVIS", "SPINE_NAVEL", "SPINE_CHEST", "NECK", "HEAD", "NOSE", "EYE_LEFT", "EYE_RIGHT",
    "EAR_LEFT", "EAR_RIGHT", "CLAVICLE_LEFT", "SHOULDER_LEFT", "ELBOW_LEFT", "WRIST_LEFT",
    "HAND_LEFT", "HANDTIP_LEFT", "THUMB_LEFT", "CLAVICLE_RIGHT", "SHOULDER_RIGHT", "ELBOW_RIGHT",
    "WRIST_RIGHT", "HAND_RIGHT", "HANDTIP_RIGHT", "THUMB_RIGHT",
)  # fmt: skip
ARM = ("ELBOW", "WRIST", "HAND", "HANDTIP", "THUMB")
NEWTON_ITERATIONS = 20
NEWTON_TOL_M = 1e-9
MAX_STEP_RAD = 0.2


class PoseError(RuntimeError):
    """Newton's method failed for some frames (``frames``: their indices)."""

    def __init__(self, frames: np.ndarray, message: str):
        super().__init__(message)
        self.frames = frames


def knee_angle(r_m: np.ndarray, c_m: float, l_m: float) -> np.ndarray:
    """alpha(r) = 2 arcsin(clip((r - c) / (2 l), 0, 1)) (rad), docs/model.md §2."""
    return 2 * np.arcsin(np.clip((np.asarray(r_m) - c_m) / (2 * l_m), 0.0, 1.0))


def _template_offsets(template: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    pelvis = np.asarray(template["PELVIS"], float)[0]
    out = {n: np.asarray(template[n], float)[0] - pelvis for n in UPPER_BODY}
    for side in ("LEFT", "RIGHT"):
        out[f"HIP_{side}"] = np.asarray(template[f"HIP_{side}"], float)[0] - pelvis
        out[f"FOOT_{side}"] = (
            np.asarray(template[f"FOOT_{side}"], float)[0]
            - np.asarray(template[f"ANKLE_{side}"], float)[0]
        )
    return out


def _rot_z(v: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotate (n, 3) vectors about +z by ``angle`` (n,) (rad): +angle turns -y towards +x."""
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1], v[:, 2]], axis=-1)


def _rot_x(v: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotate (n, 3) vectors about +x by ``angle`` (n,) (rad)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([v[:, 0], c * v[:, 1] - s * v[:, 2], s * v[:, 1] + c * v[:, 2]], axis=-1)


def _knee(hip: np.ndarray, ankle: np.ndarray, l_m: float) -> np.ndarray:
    """Knee (n, 3) with thigh = shank = l in front of the hip–ankle line (straight if too far)."""
    d_vec = hip - ankle
    d = np.linalg.norm(d_vec, axis=-1, keepdims=True)
    e = d_vec / d
    fwd = np.array([1.0, 0.0, 0.0]) - e[:, :1] * e
    fwd /= np.linalg.norm(fwd, axis=-1, keepdims=True)
    h = np.sqrt(np.clip(l_m**2 - (d / 2) ** 2, 0.0, None))
    return ankle + d_vec / 2 + h * fwd


def build_joints(
    offsets: Mapping[str, np.ndarray],
    l_m: float,
    ankle_left: np.ndarray,
    ankle_right: np.ndarray,
    pelvis_xy: np.ndarray,
    lean_rad: np.ndarray,
    arm_abduction_rad: np.ndarray,
    arm_flexion_rad: np.ndarray,
) -> dict[str, np.ndarray]:
    """All 32 joints (name -> (n, 3), m, lab frame) of the kinematic body.

    ``arm_*_rad`` are (n, 2): columns left, right.
    """
    n = len(lean_rad)
    mid_z = 0.5 * (ankle_left[:, 2] + ankle_right[:, 2])
    pelvis = np.stack([pelvis_xy[:, 0], pelvis_xy[:, 1], mid_z], axis=-1)
    joints: dict[str, np.ndarray] = {}
    rel = {name: np.broadcast_to(offsets[name], (n, 3)).copy() for name in UPPER_BODY}
    for k, side in enumerate(("LEFT", "RIGHT")):
        sign = 1.0 if side == "LEFT" else -1.0
        shoulder = rel[f"SHOULDER_{side}"]
        for part in ARM:
            v = rel[f"{part}_{side}"] - shoulder
            v = _rot_x(v, sign * arm_abduction_rad[:, k])
            v = _rot_z(v, arm_flexion_rad[:, k])
            rel[f"{part}_{side}"] = shoulder + v
    for name in UPPER_BODY:
        joints[name] = pelvis + _rot_z(rel[name], -lean_rad)
    for side, ankle in (("LEFT", ankle_left), ("RIGHT", ankle_right)):
        hip = pelvis + offsets[f"HIP_{side}"]
        joints[f"HIP_{side}"] = hip
        joints[f"ANKLE_{side}"] = ankle
        joints[f"KNEE_{side}"] = _knee(hip, ankle, l_m)
        joints[f"FOOT_{side}"] = ankle + offsets[f"FOOT_{side}"]
    return joints


def solve_standing(
    body: Any,
    template: Mapping[str, np.ndarray],
    l_m: float,
    knee_rad: float,
    com_ahead_m: float,
    subject: Mapping[str, Any],
) -> tuple[float, np.ndarray]:
    """Quiet-standing trunk lean (rad) and CoM (3,) (lab frame, ankle midpoint at the origin).

    Knees at ``knee_rad`` with the hips straight above the ankles, arms down; the trunk leans
    forward until the CoM is ``com_ahead_m`` in front of the ankles (1-D Newton). The lean tilts
    the CoM's offset from the hips away from the leg line, which gives the posing solver of
    :func:`pose` room to reach CoM–ankle distances a little above and below standing.
    """
    offsets = _template_offsets(template)
    hw, h_a = subject["half_stance_width_m"], subject["ankle_height_m"]
    ankle_l = np.array([[0.0, h_a, hw]])
    ankle_r = np.array([[0.0, h_a, -hw]])
    pelvis = np.array([[0.0, h_a + 2 * l_m * math.sin(knee_rad / 2)]])
    zeros = np.zeros((1, 2))

    def com_at(lean: float) -> np.ndarray:
        j = build_joints(offsets, l_m, ankle_l, ankle_r, pelvis, np.array([lean]), zeros, zeros)
        return body.com(j)[0]

    lean = 0.0
    for _ in range(30):
        com = com_at(lean)
        if abs(com[0] - com_ahead_m) < NEWTON_TOL_M:
            return lean, com
        slope = (com_at(lean + 1e-6)[0] - com[0]) / 1e-6
        lean -= (com[0] - com_ahead_m) / slope
    raise RuntimeError("standing pose did not converge")


def pose(
    subject: Any,
    com_xy: np.ndarray,
    ankle_left: np.ndarray,
    ankle_right: np.ndarray,
    arm_abduction_rad: np.ndarray,
    arm_flexion_rad: np.ndarray,
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Joints (name -> (n, 3), m, lab frame) whose body CoM is ``com_xy`` (n, 2) in x, y.

    Returns (joints, knee angle alpha(r) per frame (rad)). Raises RuntimeError if Newton's method
    does not reach 1e-9 m (it converges in 3–5 iterations for human poses).
    """
    offsets = _template_offsets(subject.template)
    l, c = subject.segment_length_m, subject.com_hip_offset_m
    mid = 0.5 * (ankle_left[:, :2] + ankle_right[:, :2])
    rel = com_xy - mid
    r = np.hypot(rel[:, 0], rel[:, 1])
    alpha = knee_angle(r, c, l)
    leg = 2 * l * np.sin(alpha / 2)
    # start from the standing pose rotated rigidly about the ankles onto the target direction
    turn = np.arctan2(rel[:, 1], rel[:, 0]) - math.atan2(subject.stand_y_m, subject.stand_x_m)
    phi = math.pi / 2 + turn
    psi = subject.standing_lean_rad - turn

    def com_of(phi_: np.ndarray, psi_: np.ndarray) -> tuple[np.ndarray, dict]:
        pelvis = mid + leg[:, None] * np.stack([np.cos(phi_), np.sin(phi_)], axis=-1)
        j = build_joints(
            offsets, l, ankle_left, ankle_right, pelvis, psi_, arm_abduction_rad, arm_flexion_rad
        )
        return subject.body.com(j)[:, :2], j

    eps = 1e-6
    for _ in range(NEWTON_ITERATIONS + 1):
        com, joints = com_of(phi, psi)
        res = com - com_xy
        if np.max(np.abs(res)) < NEWTON_TOL_M:
            return joints, alpha
        d_phi = (com_of(phi + eps, psi)[0] - com) / eps
        d_psi = (com_of(phi, psi + eps)[0] - com) / eps
        det = d_phi[:, 0] * d_psi[:, 1] - d_psi[:, 0] * d_phi[:, 1]
        step_phi = (d_psi[:, 1] * res[:, 0] - d_psi[:, 0] * res[:, 1]) / det
        step_psi = (-d_phi[:, 1] * res[:, 0] + d_phi[:, 0] * res[:, 1]) / det
        phi = phi - np.clip(step_phi, -MAX_STEP_RAD, MAX_STEP_RAD)
        psi = psi - np.clip(step_psi, -MAX_STEP_RAD, MAX_STEP_RAD)
    bad = np.nonzero(np.max(np.abs(res), axis=1) >= NEWTON_TOL_M)[0]
    raise PoseError(bad, f"posing did not converge (max CoM error {np.max(np.abs(res)):.2e} m)")
