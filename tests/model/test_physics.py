"""Physics oracles for the VS-SLIP equations and the DOP853 reference (docs/model.md §1–6)."""

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from pipeline.constants import GRAVITY_MPS2
from pipeline.model import equations as eq
from pipeline.model.controllers import NO_CONTROL
from pipeline.model.params import ModelParams
from pipeline.model.simulate import simulate_landing

BASE = ModelParams.for_table1_subject(1)


def test_leg_stiffness_limits():
    k1, k2, l = 4.7e4, 7.4e3, 0.44
    assert eq.leg_stiffness(math.pi, k1, k2, l) == pytest.approx(k1 / 2)  # two bones in series
    assert eq.leg_stiffness(0.0, k1, k2, l) == pytest.approx(k2 / l**2)  # knee spring only
    # 1/k is linear in sin^2, cos^2 (docs/model.md §2, the fitting form)
    alpha = np.linspace(0.3, 3.0, 7)
    inv = 1 / eq.leg_stiffness(alpha, k1, k2, l)
    s2 = np.sin(alpha / 2) ** 2
    np.testing.assert_allclose(inv, 2 / k1 * s2 + l**2 / k2 * (1 - s2), rtol=1e-12)


def test_knee_angle_inverts_leg_length():
    c, l = 0.05, 0.44
    alpha = np.linspace(0.2, math.pi, 9)
    r = c + 2 * l * np.sin(alpha / 2)
    np.testing.assert_allclose(eq.knee_angle(r, c, l), alpha, rtol=1e-9)
    assert eq.knee_angle(c + 3 * l, c, l) == pytest.approx(math.pi)  # clipped: straight
    assert eq.knee_angle(c - 0.1, c, l) == 0.0


def test_stiff_leg_follows_lip_closed_form():
    """Very stiff radial spring, F_R ≈ m g, CoP held fixed: x(t) is the LIP of docs/model.md §1.

    The LIP linearises sin/cos of the lean angle, so the relative error must be small and grow
    as the square of the amplitude.
    """
    stiff = 1e8
    params = BASE.replace(
        k1_ecc_N_per_m=stiff,
        k1_con_N_per_m=stiff,
        k2_ecc_Nm_per_rad=stiff,
        k2_con_Nm_per_rad=stiff,
    )
    y0 = params.touchdown_height_m
    rel_errors = []
    for amplitude in (1.0, 2.0):
        x0, v0, u = 0.005 * amplitude, 0.01 * amplitude, 0.002 * amplitude
        r = math.hypot(x0, y0)
        k = eq.stiffness_at_radius(r, params, eq.ASCENT)
        traj = simulate_landing(
            params,
            x0,
            v0,
            vy0_mps=0.0,
            rest_length_m=r + params.mass_kg * GRAVITY_MPS2 / k,  # static compression
            start_phase=eq.ASCENT,
            cop_law=lambda t, u_star, u=u: u,
            horizon_s=0.6,
        )
        assert np.all(traj.cop_m == u)
        np.testing.assert_allclose(traj.grf_N[10:], params.mass_kg * GRAVITY_MPS2, rtol=5e-3)
        lip = eq.lip_closed_form(traj.t_s, x0, v0, u, math.sqrt(GRAVITY_MPS2 / r))
        rel_errors.append(np.abs(traj.x_m - lip).max() / np.abs(lip - u).max())
    assert rel_errors[0] < 5e-4
    assert 3.0 < rel_errors[1] / rel_errors[0] < 5.0


def _constant_k_params(**changes):
    """k(alpha) constant = k1/2 when k2 = k1 l^2 / 2; CoP pinned at the ankle."""
    k1 = 4e4
    k2 = k1 * BASE.segment_length_m**2 / 2
    return BASE.replace(
        k1_ecc_N_per_m=k1,
        k1_con_N_per_m=k1,
        k2_ecc_Nm_per_rad=k2,
        k2_con_Nm_per_rad=k2,
        foot_heel_m=0.0,
        foot_toe_m=0.0,
        **changes,
    )


def _energy(traj, params):
    return eq.mechanical_energy(
        traj.r_m,
        traj.theta_rad,
        traj.r_dot_mps,
        traj.theta_dot_radps,
        traj.rest_length_m,
        params.k1_ecc_N_per_m / 2,
        params.mass_kg,
    )


def test_energy_conserved_without_damping_or_control():
    params = _constant_k_params(damping_ratio=0.0)
    alpha = np.linspace(1.2, 3.0, 5)
    k = eq.leg_stiffness(
        alpha, params.k1_ecc_N_per_m, params.k2_ecc_Nm_per_rad, params.segment_length_m
    )
    np.testing.assert_allclose(k, params.k1_ecc_N_per_m / 2, rtol=1e-12)
    traj = simulate_landing(params, 0.02, 0.05)  # topples (CoP pinned) after several bounces
    assert traj.t_lowest_s > 0 and traj.t_s[-1] > 0.5
    energy = _energy(traj, params)
    assert np.ptp(energy) / energy[0] < 1e-8
    assert np.ptp(traj.grf_N) > 1000  # the spring really works


def test_energy_decreases_after_lowest_point_with_damping():
    params = _constant_k_params()
    traj = simulate_landing(params, 0.02, 0.05)
    energy = _energy(traj, params)
    descent = traj.phase == eq.DESCENT
    assert np.ptp(energy[descent]) / energy[0] < 1e-8
    after = energy[~descent]
    assert np.all(np.diff(after) <= 1e-9 * energy[0])
    assert after[0] - after[-1] > 10.0  # J dissipated


@pytest.mark.parametrize("controller", ["none", "force", "buffer"])
def test_static_equilibrium_stays(controller):
    r0 = BASE.touchdown_height_m
    r_eq = brentq(
        lambda r: (
            eq.stiffness_at_radius(r, BASE, eq.ASCENT) * (r0 - r) - BASE.mass_kg * GRAVITY_MPS2
        ),
        r0 - 0.3,
        r0,
    )
    traj = simulate_landing(
        BASE,
        0.0,
        0.0,
        controller,
        vy0_mps=0.0,
        y0_m=r_eq,
        rest_length_m=r0,
        start_phase=eq.ASCENT,
    )
    assert traj.stable
    assert np.abs(traj.r_m - r_eq).max() < 1e-9
    assert np.abs(traj.x_m).max() < 1e-12
    assert np.abs(traj.belt_speed_mps).max() < 1e-12


def test_buffer_belt_speeds_up_com_slows_and_both_converge():
    traj = simulate_landing(BASE, 0.05, 0.5, "buffer")
    assert traj.stable
    assert traj.belt_acc_mps2[0] == 0.0  # exp(k_f·0) - 1 = 0 at touchdown
    assert np.all(np.diff(traj.belt_speed_mps) >= -1e-12)  # x' > 0 throughout: belt accelerates
    assert traj.belt_speed_mps[-1] > 0.02
    assert traj.com_abs_vx_mps[-1] < 0.5 - 0.02  # absolute CoM velocity decreased
    gap = np.abs(traj.com_abs_vx_mps - traj.belt_speed_mps)
    assert gap[-1] < BASE.settle_speed_mps and gap[-1] < 0.05 * gap[0]


@pytest.mark.parametrize(("x0", "vx0"), [(-0.1, 1.0), (-0.15, 1.2), (-0.2, 1.5)])
def test_buffer_belt_moves_the_cop_back_not_the_leg_force(x0, vx0):
    """Why the belt changes the ankle moment with no human response (docs/model.md §16): over
    the absorption phase of a forward landing the buffer belt changes F_R by under 0.5 %, but
    it takes the velocity relative to the foot down by v_t, so the CoP law u* = x + x'/w0 puts
    the CoP v_t/w0 further back (within 20 % while the CoP is inside the foot)."""
    free = simulate_landing(BASE, x0, vx0, NO_CONTROL, horizon_s=0.3)
    belt = simulate_landing(BASE, x0, vx0, "buffer", horizon_s=0.3)
    phase = (free.t_s >= 0.02) & (free.t_s <= free.t_lowest_s)
    assert np.abs(belt.grf_N - free.grf_N)[phase].max() < 0.005 * free.grf_N[phase].max()
    inside = phase & (np.maximum(free.cop_m, belt.cop_m) < BASE.foot_toe_m - 1e-9)
    inside &= np.minimum(free.cop_m, belt.cop_m) > BASE.foot_heel_m + 1e-9
    assert inside.sum() >= 20
    xcom_shift_m = -belt.belt_speed_mps / np.sqrt(GRAVITY_MPS2 / free.r_m)
    ratio = (belt.cop_m - free.cop_m)[inside] / xcom_shift_m[inside]
    assert np.all((ratio > 0.8) & (ratio < 1.2))


def test_early_stops_are_unstable():
    fell = simulate_landing(BASE, 0.15, 1.5)
    assert fell.outcome == "fell" and not fell.stable and fell.t_s[-1] < BASE.horizon_s
    assert abs(fell.x_m[-1]) == pytest.approx(fell.r_m[-1] * math.sin(math.radians(30)), rel=1e-6)
    soft = BASE.replace(k1_ecc_N_per_m=2000.0, k2_ecc_Nm_per_rad=300.0)
    collapsed = simulate_landing(soft, 0.0, 0.0, vy0_mps=-2.0)
    assert collapsed.outcome == "collapsed"
    assert collapsed.r_m[-1] == pytest.approx(soft.collapse_radius_m, rel=1e-9)
