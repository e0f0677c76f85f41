"""The VS-SLIP landing physics of docs/model.md §1–5 as plain functions (SI units).

These scalar/array functions are the reference statement of the model: the DOP853 reference
integrator (:mod:`pipeline.model.simulate`) calls them directly; the batch engine
(:mod:`pipeline.model.batch`) re-implements the same equations in Cartesian, trig-free form and
is tested against them.

State in polar form about the ankle (belt frame): ``r`` CoM–ankle distance (m), ``theta`` angle
of the ankle→CoM line from +x (rad; upright ≈ pi/2), so ``x = r cos(theta)``, ``y = r sin(theta)``.
"""

from __future__ import annotations

import numpy as np

from pipeline.constants import GRAVITY_MPS2

DESCENT = 0  # touchdown → lowest CoM point (eccentric stiffness, no damping), docs/model.md §3
ASCENT = 1  # after the lowest point (concentric stiffness, damping D), docs/model.md §3


def _clip(value, low, high):
    """``np.clip`` (the same numbers, NaN kept) at a fraction of its cost on scalars, where
    the reference integrator calls it (every right-hand-side evaluation)."""
    return np.minimum(np.maximum(value, low), high)


def natural_frequency(r_m):
    """LIP natural frequency w0 = sqrt(g / r) (rad/s), docs/model.md §1."""
    return np.sqrt(GRAVITY_MPS2 / r_m)


def extrapolated_com(x_m, vx_mps, r_m):
    """Extrapolated centre of mass u* = x + vx / w0 (m), docs/model.md §1 (Hof 2005)."""
    return x_m + vx_mps / natural_frequency(r_m)


def centre_of_pressure(u_star_m, foot_heel_m, foot_toe_m):
    """CoP law u = clip(u*, u_min, u_max) (m), docs/model.md §1 (paper eq. 6)."""
    return _clip(u_star_m, foot_heel_m, foot_toe_m)


def lip_closed_form(t_s, x0_m, v0_mps, u_m, w0_radps):
    """LIP solution x(t) = u + (x0 - u) cosh(w0 t) + (v0 / w0) sinh(w0 t) (m), docs/model.md §1."""
    t_s = np.asarray(t_s, dtype=float)
    return (
        u_m + (x0_m - u_m) * np.cosh(w0_radps * t_s) + v0_mps / w0_radps * np.sinh(w0_radps * t_s)
    )


def knee_angle(r_m, com_hip_offset_m, segment_length_m):
    """Knee angle alpha(r) = 2 arcsin(clip((r - c) / (2 l), 0, 1)) (rad), docs/model.md §2."""
    ratio = _clip((np.asarray(r_m) - com_hip_offset_m) / (2 * segment_length_m), 0.0, 1.0)
    return 2 * np.arcsin(ratio)


def leg_stiffness(alpha_rad, k1_N_per_m, k2_Nm_per_rad, segment_length_m):
    """Equivalent leg stiffness k(alpha) (N/m), docs/model.md §2 (corrected paper eq. 11).

    ``k = k1 k2 / (2 k2 sin^2(alpha/2) + k1 l^2 cos^2(alpha/2))``: k1/2 at alpha = pi,
    k2 / l^2 at alpha = 0.
    """
    half = np.asarray(alpha_rad) / 2
    s2 = np.sin(half) ** 2
    c2 = np.cos(half) ** 2
    return (
        k1_N_per_m
        * k2_Nm_per_rad
        / (2 * k2_Nm_per_rad * s2 + k1_N_per_m * segment_length_m**2 * c2)
    )


def stiffness_at_radius(r_m, params, phase):
    """k(alpha(r)) with the eccentric (DESCENT) or concentric (ASCENT) k1, k2 (N/m).

    docs/model.md §2–3.
    """
    if phase == DESCENT:
        k1, k2 = params.k1_ecc_N_per_m, params.k2_ecc_Nm_per_rad
    else:
        k1, k2 = params.k1_con_N_per_m, params.k2_con_Nm_per_rad
    alpha = knee_angle(r_m, params.com_hip_offset_m, params.segment_length_m)
    return leg_stiffness(alpha, k1, k2, params.segment_length_m)


def leg_damping(stiffness_N_per_m, mass_kg, damping_ratio):
    """Leg damping D = 2 ζ sqrt(k m) (N·s/m), docs/model.md §3: in ascent with k = k_bar and
    ζ = ``damping_ratio`` (1 in the paper), in descent with k at touchdown and ζ =
    ``descent_damping_ratio`` (0 in the paper)."""
    return 2 * damping_ratio * np.sqrt(stiffness_N_per_m * mass_kg)


DESCENT_DAMPING_ONSET_M = 0.03
"""Descent damping builds up linearly over this much compression (m), so that the force does
not jump at touchdown (docs/model.md §3)."""


def descent_damping_share(r_m, rest_length_m):
    """The share (0-1) of the descent damping acting at compression r0 - r (docs/model.md §3)."""
    return _clip((rest_length_m - r_m) / DESCENT_DAMPING_ONSET_M, 0.0, 1.0)


def eccentric_share(r_dot_mps, fade_speed_mps):
    """Share (0-1) of the eccentric stiffness in descent at leg speed r' (m/s), docs/model.md §3:
    the smoothstep ``3 q² - 2 q³`` of ``q = clip(-r' / fade_speed_mps, 0, 1)``; 1 throughout
    with ``fade_speed_mps = 0`` (the paper's switch at the lowest point)."""
    if fade_speed_mps <= 0:
        return np.ones_like(np.asarray(r_dot_mps, dtype=float))
    q = _clip(-np.asarray(r_dot_mps, dtype=float) / fade_speed_mps, 0.0, 1.0)
    return q * q * (3.0 - 2.0 * q)


def ground_reaction_force(r_m, r_dot_mps, rest_length_m, stiffness_N_per_m, damping_Ns_per_m):
    """Radial GRF F_R = max(0, k (r0 - r) - D r') (N), docs/model.md §3 (D: the phase's)."""
    force = stiffness_N_per_m * (rest_length_m - r_m) - damping_Ns_per_m * r_dot_mps
    return np.maximum(force, 0.0)


def polar_accelerations(
    r_m, theta_rad, r_dot_mps, theta_dot_radps, grf_N, cop_m, belt_acc_mps2, mass_kg
):
    """Equations of motion in the belt (ankle) frame, docs/model.md §4 (paper eq. 18, corrected).

    ``m r'' - m r theta'^2 + m g sin(theta) = F_R - m a_t cos(theta)``
    ``m r^2 theta'' + 2 m r r' theta' + m g r cos(theta) = F_R u sin(theta) + m a_t r sin(theta)``

    Returns
    -------
    (r_ddot_mps2, theta_ddot_radps2)
    """
    sin_t = np.sin(theta_rad)
    cos_t = np.cos(theta_rad)
    r_ddot = (
        r_m * theta_dot_radps**2 - GRAVITY_MPS2 * sin_t + grf_N / mass_kg - belt_acc_mps2 * cos_t
    )
    theta_ddot = (
        -2 * r_m * r_dot_mps * theta_dot_radps
        - GRAVITY_MPS2 * r_m * cos_t
        + grf_N * cop_m * sin_t / mass_kg
        + belt_acc_mps2 * r_m * sin_t
    ) / r_m**2
    return r_ddot, theta_ddot


def polar_to_cartesian(r_m, theta_rad, r_dot_mps, theta_dot_radps):
    """(x, y, vx, vy) in the belt frame (m, m/s) from the polar state."""
    cos_t, sin_t = np.cos(theta_rad), np.sin(theta_rad)
    x, y = r_m * cos_t, r_m * sin_t
    vx = r_dot_mps * cos_t - r_m * theta_dot_radps * sin_t
    vy = r_dot_mps * sin_t + r_m * theta_dot_radps * cos_t
    return x, y, vx, vy


def cartesian_to_polar(x_m, y_m, vx_mps, vy_mps):
    """(r, theta, r', theta') (m, rad, m/s, rad/s) from the Cartesian belt-frame state."""
    r = np.hypot(x_m, y_m)
    theta = np.arctan2(y_m, x_m)
    r_dot = (x_m * vx_mps + y_m * vy_mps) / r
    theta_dot = (x_m * vy_mps - y_m * vx_mps) / r**2
    return r, theta, r_dot, theta_dot


def mechanical_energy(
    r_m, theta_rad, r_dot_mps, theta_dot_radps, rest_length_m, stiffness_N_per_m, mass_kg
):
    """Kinetic + gravitational + spring energy (J) for a constant-k leg (test oracle, §3–4).

    The spring stores ``k (r0 - r)^2 / 2`` only while compressed (F_R >= 0).
    """
    kinetic = 0.5 * mass_kg * (r_dot_mps**2 + (r_m * theta_dot_radps) ** 2)
    gravity = mass_kg * GRAVITY_MPS2 * r_m * np.sin(theta_rad)
    compression = np.maximum(rest_length_m - r_m, 0.0)
    return kinetic + gravity + 0.5 * stiffness_N_per_m * compression**2


# -- docs/model.md §6: stability verdict ----------------------------------------------------------
FALL_LEAN_DEG = 30.0
"""A landing has fallen (simulation stops, unstable) once the ankle→CoM line leans more than
this from vertical, |x| > r sin(30°): far outside any foot, no recovery within the horizon."""

OUTCOMES = ("stable", "off_foot", "not_settled", "collapsed", "fell")
"""Verdict reasons: ``stable``; at the horizon the CoM is not over the foot (``off_foot``) or
still moves (``not_settled``); the knee angle fell below the minimum (``collapsed``); the leg
leaned past :data:`FALL_LEAN_DEG` (``fell``). The last two stop the simulation early."""


def landing_outcome(x_end_m, vx_end_mps, collapsed, fell, params):
    """Stability verdict of one simulated landing, docs/model.md §6: one of :data:`OUTCOMES`.

    Stable iff the leg never collapsed or fell and, at the horizon, ``u_min <= x <= u_max`` and
    ``|x'| < settle_speed_mps``.
    """
    if fell:
        return "fell"
    if collapsed:
        return "collapsed"
    if not params.foot_heel_m <= x_end_m <= params.foot_toe_m:
        return "off_foot"
    if not abs(vx_end_mps) < params.settle_speed_mps:
        return "not_settled"
    return "stable"
