"""2-D inverse dynamics (docs/model.md §8): closed forms, statics, invariances, recursion."""

import numpy as np
import pytest

from pipeline.constants import GRAVITY_MPS2
from pipeline.errors import JumplabError
from pipeline.filters import derivative
from pipeline.torque import (
    SegmentInertia,
    cross2,
    joint_moments_2d,
    sampling_rate_hz,
)

G = GRAVITY_MPS2
MASSLESS = {s: SegmentInertia(0.0, 0.0, 0.5) for s in ("thigh", "shank", "foot")}
MASSIVE = {
    "thigh": SegmentInertia(7.5, 0.11, 0.43),
    "shank": SegmentInertia(3.5, 0.05, 0.43),
    "foot": SegmentInertia(1.1, 0.004, 0.45),
}
# a standing leg, x forward, y up (m): hip above the ankle, knee slightly forward
STANDING = {
    "hip": np.array([0.02, 0.93]),
    "knee": np.array([0.05, 0.50]),
    "ankle": np.array([0.0, 0.08]),
    "toe": np.array([0.17, 0.0]),
}


def constant_joints(n):
    return {j: np.tile(p, (n, 1)) for j, p in STANDING.items()}


def run(t, joints, grf, cop, segments, lowpass_hz=0.0):
    return joint_moments_2d(t, joints, grf, cop, segments, lowpass_hz=lowpass_hz)


def test_static_massless_moment_is_force_times_lever_arm():
    n = 50
    t = np.arange(n) / 100.0
    weight, fx, cop_x = 700.0, 35.0, 0.09
    grf = np.tile([fx, weight], (n, 1))
    cop = np.tile([cop_x, 0.0], (n, 1))
    res = run(t, constant_joints(n), grf, cop, MASSLESS)
    for joint in ("ankle", "knee", "hip"):
        x_j, y_j = STANDING[joint]
        # statics of the massless chain: the proximal moment balances the GRF moment about J.
        # Vertical force ahead of J turns the chain counter-clockwise by (cop_x - x_j) * weight;
        # a forward force on the floor, (y_j - 0) below J, pushes the bottom forward: also
        # counter-clockwise, by y_j * fx.
        grf_moment = (cop_x - x_j) * weight + (y_j - 0.0) * fx
        np.testing.assert_allclose(res[f"{joint}_Nm"], -grf_moment, rtol=1e-12, atol=1e-9)
    # CoP ahead of the ankle in quiet standing needs a plantarflexor (clockwise, < 0) moment
    assert (res["ankle_Nm"] < 0).all()


def test_static_massive_segments_add_their_weight_times_lever_arm():
    n = 40
    t = np.arange(n) / 50.0
    load = 650.0  # the rest of the body, carried through the hip
    leg_weight = sum(s.mass_kg for s in MASSIVE.values()) * G
    cop_x = 0.06
    grf = np.tile([0.0, load + leg_weight], (n, 1))
    cop = np.tile([cop_x, 0.0], (n, 1))
    res = run(t, constant_joints(n), grf, cop, MASSIVE)
    com = {}
    for seg, (prox, dist) in {
        "thigh": ("hip", "knee"),
        "shank": ("knee", "ankle"),
        "foot": ("ankle", "toe"),
    }.items():
        f = MASSIVE[seg].com_fraction
        com[seg] = STANDING[prox] + f * (STANDING[dist] - STANDING[prox])
    distal = {"ankle": ["foot"], "knee": ["foot", "shank"], "hip": ["foot", "shank", "thigh"]}
    for joint, segs in distal.items():
        x_j = STANDING[joint][0]
        # equilibrium of the distal chain about J: M_J + GRF moment - segment weights' moments = 0
        ccw_from_grf = (cop_x - x_j) * (load + leg_weight)
        cw_from_weights = sum(MASSIVE[s].mass_kg * G * (com[s][0] - x_j) for s in segs)
        expected = -ccw_from_grf + cw_from_weights
        np.testing.assert_allclose(res[f"{joint}_Nm"], expected, rtol=1e-12, atol=1e-9)


def test_foot_under_point_force_signs():
    """An upward push under the toes turns the foot toes-up (CCW): the shank must hold it with a
    clockwise (plantarflexor, M < 0) moment. A backward pull on the floor point below the ankle
    turns the foot clockwise (toes down): the shank must resist counter-clockwise (M > 0)."""
    n = 20
    t = np.arange(n) / 100.0
    toe = STANDING["toe"]
    ankle = STANDING["ankle"]
    up = run(
        t,
        constant_joints(n),
        np.tile([0.0, 100.0], (n, 1)),
        np.tile(toe, (n, 1)),
        MASSLESS,
    )
    np.testing.assert_allclose(up["ankle_Nm"], -100.0 * (toe[0] - ankle[0]), rtol=1e-12)
    assert (up["ankle_Nm"] < 0).all()
    back = run(
        t,
        constant_joints(n),
        np.tile([-50.0, 0.0], (n, 1)),
        np.tile([ankle[0], 0.0], (n, 1)),
        MASSLESS,
    )
    # force (-50, 0) applied 0.08 m below the ankle: r x F = (0, -0.08) x (-50, 0) = -4 N·m
    np.testing.assert_allclose(back["ankle_Nm"], 4.0, rtol=1e-12)


def swinging_foot(t, theta0=-0.3, amp=0.4, omega=2 * np.pi * 1.3):
    theta = theta0 + amp * np.sin(omega * t)
    theta_dd = -amp * omega**2 * np.sin(omega * t)
    return theta, theta_dd


@pytest.mark.parametrize("lowpass_hz", [0.0, 25.0])
def test_pendulum_foot_about_fixed_ankle(lowpass_hz):
    """Foot swinging about a fixed ankle, no ground contact: M = I_A θ'' + m g d cos θ."""
    rate = 1000.0
    t = np.arange(0.0, 3.0, 1.0 / rate)
    n = len(t)
    theta, theta_dd = swinging_foot(t)
    length = 0.2
    foot = SegmentInertia(1.2, 0.005, 0.4)
    d = foot.com_fraction * length
    ankle = np.tile([0.0, 0.3], (n, 1))
    toe = ankle + length * np.column_stack([np.cos(theta), np.sin(theta)])
    joints = {
        "hip": ankle + [0.0, 0.8],
        "knee": ankle + [0.0, 0.4],
        "ankle": ankle,
        "toe": toe,
    }
    segs = {**MASSLESS, "foot": foot}
    res = run(t, joints, np.zeros((n, 2)), np.zeros((n, 2)), segs, lowpass_hz)
    expected = (foot.inertia_kgm2 + foot.mass_kg * d**2) * theta_dd
    expected += foot.mass_kg * G * d * np.cos(theta)
    inner = slice(3, -3) if lowpass_hz == 0 else slice(300, -300)
    tol = 1e-3 if lowpass_hz == 0 else 2e-3
    np.testing.assert_allclose(res["ankle_Nm"][inner], expected[inner], atol=tol)
    # the knee also balances the moment of the joint force at the ankle: the foot's weight
    # hangs 0.4 m below the knee, so a knee moment differs from the ankle moment by
    # (r_A - r_K) x F_A with F_A = m (a_c - g); check that lever-arm term
    # the same differentiator as the code under test: this checks the lever arm, not it
    d2 = derivative(toe * foot.com_fraction, rate, order=2)
    f_ankle = foot.mass_kg * (d2 - [0.0, -G])
    lever = np.array([0.0, -0.4])
    if lowpass_hz == 0:
        np.testing.assert_allclose(
            (res["knee_Nm"] - res["ankle_Nm"])[inner],
            (lever[0] * f_ankle[:, 1] - lever[1] * f_ankle[:, 0])[inner],
            atol=1e-6,
        )


def test_rigid_leg_pendulum_about_fixed_hip():
    """Whole leg, knee bent and locked, swinging about a fixed hip: M_H = I_H φ'' + g Σ m_i x_i,
    with I_H = Σ (I_i + m_i |c_i - r_H|²) (parallel-axis theorem)."""
    rate = 1000.0
    t = np.arange(0.0, 2.0, 1.0 / rate)
    n = len(t)
    omega, amp = 2 * np.pi * 0.9, 0.5
    phi = amp * np.sin(omega * t)
    phi_dd = -amp * omega**2 * np.sin(omega * t)
    hip = np.array([0.3, 1.0])
    body = {j: STANDING[j] - STANDING["hip"] for j in STANDING}  # leg shape relative to hip
    c, s = np.cos(phi), np.sin(phi)

    def place(v):
        return hip + np.column_stack([c * v[0] - s * v[1], s * v[0] + c * v[1]])

    joints = {j: place(v) for j, v in body.items()}
    res = run(t, joints, np.zeros((n, 2)), np.zeros((n, 2)), MASSIVE)
    ends = {"thigh": ("hip", "knee"), "shank": ("knee", "ankle"), "foot": ("ankle", "toe")}
    i_hip = 0.0
    gravity_moment = np.zeros(n)
    for seg, (prox, dist) in ends.items():
        p = MASSIVE[seg]
        c_body = body[prox] + p.com_fraction * (body[dist] - body[prox])
        i_hip += p.inertia_kgm2 + p.mass_kg * float(c_body @ c_body)
        x_rel = place(c_body)[:, 0] - hip[0]
        gravity_moment += p.mass_kg * G * x_rel
    expected = i_hip * phi_dd + gravity_moment
    np.testing.assert_allclose(res["hip_Nm"][3:-3], expected[3:-3], atol=2e-3)


def random_motion(n, rate, seed):
    """Smooth random leg motion, GRF and CoP (sums of a few sinusoids)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / rate

    def smooth(scale):
        f = rng.uniform(0.3, 3.0, 3)
        a = rng.normal(0, scale, 3)
        ph = rng.uniform(0, 2 * np.pi, 3)
        return (a[:, None] * np.sin(2 * np.pi * f[:, None] * t + ph[:, None])).sum(0)

    joints = {
        j: np.column_stack([p[0] + smooth(0.03), p[1] + smooth(0.03)]) for j, p in STANDING.items()
    }
    grf = np.column_stack([smooth(40.0), 700.0 + smooth(150.0)])
    cop = np.column_stack([0.05 + smooth(0.03), np.zeros(n)])
    return t, joints, grf, cop


def test_invariant_under_rigid_shift_of_space_and_time():
    t, joints, grf, cop = random_motion(600, 200.0, seed=1)
    base = run(t, joints, grf, cop, MASSIVE, lowpass_hz=6.0)
    shift = np.array([12.5, -3.0])
    moved = run(
        t + 1234.5,
        {j: p + shift for j, p in joints.items()},
        grf,
        cop + shift,
        MASSIVE,
        lowpass_hz=6.0,
    )
    for col in ("ankle_Nm", "knee_Nm", "hip_Nm"):
        np.testing.assert_allclose(moved[col], base[col], atol=1e-6)
    np.testing.assert_allclose(moved["time_s"], t + 1234.5)


def test_invariant_under_uniform_translation_galilean():
    t, joints, grf, cop = random_motion(400, 200.0, seed=2)
    base = run(t, joints, grf, cop, MASSIVE)
    drift = np.column_stack([1.3 * t, np.zeros_like(t)])  # 1.3 m/s forward, e.g. a belt
    moving = run(t, {j: p + drift for j, p in joints.items()}, grf, cop + drift, MASSIVE)
    for col in ("ankle_Nm", "knee_Nm", "hip_Nm"):
        np.testing.assert_allclose(moving[col], base[col], atol=1e-8)


def test_recursive_newton_euler_agrees_with_hof_sum():
    """Segment-by-segment Newton–Euler (joint force passed up the chain) gives the same moments:
    M_K = M_A + (r_A - r_K) x F_A + shank terms, with F_A = m_f (a_f - g) - F the force of the
    shank on the foot; likewise for the hip from the knee."""
    rate = 500.0
    t, joints, grf, cop = random_motion(800, rate, seed=3)
    res = run(t, joints, grf, cop, MASSIVE)
    g = np.array([0.0, -G])

    def d2(x):  # the code's own differentiator: this checks the recursion, not it
        return derivative(x, rate, order=2)

    ends = {"foot": ("ankle", "toe"), "shank": ("knee", "ankle"), "thigh": ("hip", "knee")}
    force_from_distal = moment_distal = distal_joint = None
    for seg, (prox, dist) in ends.items():
        p = MASSIVE[seg]
        axis = joints[dist] - joints[prox]
        com = joints[prox] + p.com_fraction * axis
        acc = d2(com)
        beta = d2(np.unwrap(np.arctan2(axis[:, 1], axis[:, 0])))
        # loads on this segment: -force_from_distal at the distal end (reaction), weight,
        # proximal joint force F_prox and moment M_prox.
        if seg == "foot":
            applied_force, applied_at, applied_moment = grf, cop, 0.0
        else:
            applied_force, applied_at, applied_moment = (
                -force_from_distal,
                joints[distal_joint],
                -moment_distal,
            )
        f_prox = p.mass_kg * (acc - g) - applied_force
        m_prox = (
            p.inertia_kgm2 * beta
            + cross2(com - joints[prox], p.mass_kg * (acc - g))
            - cross2(applied_at - joints[prox], applied_force)
            - applied_moment
        )
        np.testing.assert_allclose(res[f"{prox}_Nm"], m_prox, rtol=1e-9, atol=1e-6)
        force_from_distal, moment_distal, distal_joint = f_prox, m_prox, prox


def test_rejects_irregular_sampling():
    t = np.array([0.0, 0.01, 0.02, 0.035, 0.045])
    with pytest.raises(JumplabError, match="sample 3"):
        sampling_rate_hz(t)
    assert sampling_rate_hz(np.arange(10) / 30.0) == pytest.approx(30.0)
