"""Force-platform landing kinematics (pipeline.leg_kinematics, docs/model.md §2-3) against known truth.

Synthetic vertical jumps: 3 s of quiet standing at m g, a push-off whose force falls to zero as
a parabola at a known take-off (its last four samples lie on it, so the cubic is exact), a ballistic flight of known time, and the reference model's
landing force with the virtual human's eccentric fade (smooth through the lowest point, as a
person's force is; :func:`pipeline.model.simulate.simulate_landing`, whose CoM motion is the truth),
sampled like the generator's insoles (100 Hz, random sample phase, 3 % gain error, 3 N offset, white noise).
"""

import math
from dataclasses import replace

import numpy as np
import pytest

from pipeline.com_check import force_vs_kinect, kinect_dy_on
from pipeline.constants import GRAVITY_MPS2 as G
from pipeline.leg_kinematics import _Errors, landing_from_force
from pipeline.model.params import ModelParams
from pipeline.model.simulate import simulate_landing
from pipeline.synth.protocol import INSOLE_RATE_HZ as RATE_HZ
from pipeline.synth.trial import FADE_SPEED_MPS
from pipeline.timeseries import TimeSeries

PARAMS = replace(ModelParams.for_table1_subject(1), fade_speed_mps=FADE_SPEED_MPS)
GAIN, OFFSET_N = 1.03, 3.0
TAKEOFF_S = 3.3
PUSH_S = 0.12
"""The push-off's force falls from m g to zero over this long (s): 12 kN/s at take-off for
subject 1, a human counter-movement jump's order of magnitude."""


def synthetic_jump(rate_hz: float, rng: np.random.Generator, noise_N: float, vy0: float):
    """(sample times, measured force, truth) of one vertical jump (module docstring)."""
    m = PARAMS.mass_kg
    flight = 2 * abs(vy0) / G
    traj = simulate_landing(
        PARAMS, 0.0, 0.0, vy0_mps=vy0, y0_m=PARAMS.touchdown_height_m, output_dt_s=0.0002
    )
    touchdown = TAKEOFF_S + flight
    t = np.arange(0.0, touchdown + 1.95, 1 / rate_hz) + rng.uniform(0, 1 / rate_hz)
    force = np.full(t.size, m * G)
    push = (t >= TAKEOFF_S - PUSH_S) & (t < TAKEOFF_S)
    force[push] = m * G * (1 - ((t[push] - TAKEOFF_S + PUSH_S) / PUSH_S) ** 2)
    force[(t >= TAKEOFF_S) & (t < touchdown)] = 0.0
    land = t >= touchdown
    force[land] = np.interp(t[land] - touchdown, traj.t_s, traj.grf_N)
    measured = GAIN * force + OFFSET_N + rng.normal(0.0, noise_N, t.size)
    return t, measured, {"touchdown_s": touchdown, "traj": traj}


def run_jumps(n: int, rate_hz: float, noise_N: float, seed: int):
    """Estimated landings with their errors against the truth, at the estimate's samples."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        vy0 = rng.uniform(-1.3, -0.9)  # the generator's vertical jumps: 4-9 cm
        t, force, truth = synthetic_jump(rate_hz, rng, noise_N, vy0)
        land = landing_from_force(
            t, force, TAKEOFF_S + 0.01, truth["touchdown_s"] + 0.005, GAIN * PARAMS.mass_kg * G
        )
        assert land is not None
        traj = truth["traj"]
        tau = land.time + (land.info["touchdown_s"] - truth["touchdown_s"])  # since true td
        out.append(
            {
                "land": land,
                "takeoff_err_s": land.info["takeoff_s"] - TAKEOFF_S,
                "touchdown_err_s": land.info["touchdown_s"] - truth["touchdown_s"],
                "lowest_err_s": land.info["lowest_s"] - traj.t_lowest_s,
                "drop_err_m": land["com_drop_m"]
                - (traj.r_m[0] - np.interp(tau, traj.t_s, traj.r_m)),
                "vy_err_mps": land["com_vy_mps"] - np.interp(tau, traj.t_s, traj.r_dot_mps),
            }
        )
    return out


def _at(jump, values, after_lowest_s):
    """``values`` (one per sample of the jump's landing) ``after_lowest_s`` s after its lowest
    point, linearly interpolated."""
    land = jump["land"]
    return float(np.interp(land.info["lowest_s"] + after_lowest_s, land.time, values))


@pytest.fixture(scope="module")
def noise_free():
    return run_jumps(10, RATE_HZ, 0.0, seed=1)


@pytest.fixture(scope="module")
def noisy():
    return run_jumps(30, RATE_HZ, 2.1, seed=2)


def test_noise_free_events_are_exact(noise_free):
    for jump in noise_free:
        assert abs(jump["takeoff_err_s"]) < 5e-5  # the cubic is exact on the parabola
        assert abs(jump["touchdown_err_s"]) < 5e-5
        assert abs(jump["lowest_err_s"]) < 4e-4


def test_noise_free_drop_and_velocity_follow_the_model(noise_free):
    for jump in noise_free:
        land = jump["land"]
        descent = land.time < land.info["lowest_s"]
        ascent = ~descent & (land.time < land.info["lowest_s"] + 0.3)
        assert np.max(np.abs(jump["drop_err_m"][descent])) < 1e-4
        assert np.max(np.abs(jump["drop_err_m"][ascent])) < 5e-4
        # measured 5.2 mm/s, within 10 ms of the lowest point, where the ascent damping's onset
        # kinks the force (docs/model.md §3) and one spline through the contact rounds it
        assert np.max(np.abs(jump["vy_err_mps"][descent | ascent])) < 6e-3
        # the force is kept on the insoles' scale, offset removed
        assert land.info["force_offset_N"] == pytest.approx(OFFSET_N, abs=1e-9)
        assert land.info["standing_force_N"] == pytest.approx(GAIN * PARAMS.mass_kg * G, rel=1e-9)


def test_noisy_motion_is_unbiased_and_its_error_model_calibrated(noisy):
    n = len(noisy)
    for key, sd_limit in (("takeoff_err_s", 1.2e-3), ("touchdown_err_s", 0.5e-3)):
        errors = np.array([j[key] for j in noisy])
        assert abs(errors.mean()) < 3 * errors.std() / math.sqrt(n) + 5e-5, key
        assert errors.std() < sd_limit, key
    noise = np.array([j["land"].info["force_noise_N"] for j in noisy])
    # from 1 s of quiet standing (50 first differences: about 10 % sampling error each)
    assert abs(np.median(noise) / 2.1 - 1) < 0.1 and np.all(np.abs(noise / 2.1 - 1) < 0.4)
    for after in (0.05, 0.1, 0.2):
        vy = np.array([_at(j, j["vy_err_mps"], after) for j in noisy])
        assert abs(vy.mean()) < 3 * vy.std() / math.sqrt(n), after
        assert vy.std() < 5e-3, after  # measured 3.1-3.2 mm/s
        drop = np.array([_at(j, j["drop_err_m"], after) for j in noisy])
        sd = np.array([_at(j, j["land"]["com_drop_sd_m"], after) for j in noisy])
        z_rms = math.sqrt(np.mean((drop / sd) ** 2))
        # the stiffness fit weights by it; measured 2.0-2.1 at 100 Hz (1.4 at 50 Hz: the force
        # noise's share of the error halves with twice the samples, the timing's does not; the
        # take-off here is shallower than the generator's, 0.8 ms SD against the modelled 0.43)
        assert 0.5 < z_rms < 2.5, (after, z_rms)


def test_still_anchor_is_the_best_linear_correction():
    """The anchor's estimate of the velocity error beats no correction and the whole-z one.

    Error processes drawn from the model the anchor assumes (an error at the lowest point plus a
    random walk) on a true ascent that comes to rest: the corrected velocity must be unbiased
    and have a smaller mean squared error than both alternatives early in the ascent.
    """
    rng = np.random.default_rng(3)
    rate = 50.0
    tau = np.arange(1, 95) / rate  # s after the lowest point; still from 0.9 s
    vy_true = np.where(tau < 0.3, 0.35 * np.sin(np.pi * tau / 0.3), 0.0)
    errors = _Errors(2.1, 700.0, rate, 0.45, 0.11)
    raw, anchored, whole = [], [], []
    for _ in range(400):
        e0 = rng.normal(0.0, math.sqrt(errors.var_vy_low))
        walk = np.cumsum(rng.normal(0.0, math.sqrt(errors.q / rate), tau.size))
        vy = vy_true + e0 + walk
        y = np.cumsum(vy) / rate
        still = tau >= 0.9
        vy_a, _ = errors.anchored(tau, vy, y, tau[still], float(np.mean(vy[still])))
        raw.append(vy - vy_true)
        anchored.append(vy_a - vy_true)
        whole.append(vy - np.mean(vy[still]) - vy_true)
    raw, anchored, whole = (np.array(a) for a in (raw, anchored, whole))
    early = tau <= 0.3
    mse = {
        name: np.mean(a[:, early] ** 2)
        for name, a in (("raw", raw), ("anchored", anchored), ("whole", whole))
    }
    assert mse["anchored"] < 0.8 * mse["raw"]
    assert mse["anchored"] < 0.8 * mse["whole"]
    assert abs(anchored[:, early].mean()) < 3 * anchored[:, early].std() / math.sqrt(400)


def _landing_args(truth):
    return TAKEOFF_S + 0.01, truth["touchdown_s"] + 0.005, GAIN * PARAMS.mass_kg * G


def test_no_still_anchor_when_the_force_shows_a_step():
    """A step after the landing (force ±20 % of body weight) is not standing still: no anchor,
    and the drop before it is the plain integration, that of the model."""
    t, force, truth = synthetic_jump(RATE_HZ, np.random.default_rng(5), 0.0, -1.1)
    td = truth["touchdown_s"]
    bump = (t > td + 0.75) & (t < td + 1.05)
    stepped = force.copy()
    stepped[bump] += 0.2 * PARAMS.mass_kg * G * np.sin(2 * np.pi * (t[bump] - td - 0.75) / 0.3)
    still = landing_from_force(t, force, *_landing_args(truth))
    moving = landing_from_force(t, stepped, *_landing_args(truth))
    assert np.isfinite(still.info["still_velocity_mps"])
    assert np.isnan(moving.info["still_velocity_mps"])
    traj = truth["traj"]
    tau = moving.time + moving.info["touchdown_s"] - td
    true_drop = traj.r_m[0] - np.interp(tau, traj.t_s, traj.r_m)
    before = moving.time < 0.7
    # measured 2.0 mm at 0.7 s: unanchored, the velocity error left at the lowest point's kink
    # (see the noise-free test) integrates
    assert np.max(np.abs(moving["com_drop_m"] - true_drop)[before]) < 2.5e-3


def _kinect_com(truth, rate_hz: float, error=None) -> TimeSeries:
    """A com-stage series of the synthetic jump's true vertical CoM (flight parabola, then the
    model's landing) from 0.3 s before touchdown, plus ``error(t since touchdown)`` (m)."""
    td, traj = truth["touchdown_s"], truth["traj"]
    tau = np.arange(-0.3, 1.6, 1 / rate_hz)
    vy0 = traj.r_dot_mps[0]
    y = np.where(
        tau < 0,
        vy0 * tau - 0.5 * G * tau**2,
        np.interp(tau, traj.t_s, traj.r_m) - traj.r_m[0],
    ) + (0.0 if error is None else error(tau))
    com = np.column_stack([np.zeros_like(y), 1.0 + y, np.zeros_like(y)])
    return TimeSeries(td + tau, {"com_m": com})


def _checked(landing, com):
    return force_vs_kinect(landing.with_channels({"kinect_dy_m": kinect_dy_on(landing, com)}))


def test_com_check_is_zero_for_the_true_motion_and_recovers_a_known_error():
    t, force, truth = synthetic_jump(RATE_HZ, np.random.default_rng(6), 2.1, -1.0)
    landing = landing_from_force(t, force, *_landing_args(truth))
    rmse, note = _checked(landing, _kinect_com(truth, 300.0))
    assert note == "" and rmse < 1e-3  # the force integration's own error, under a millimetre

    def error(tau):  # a Kinect CoM 2 cm off at its largest, slowly varying
        return 0.01 * np.sin(2 * np.pi * 1.5 * tau) + 0.01

    rmse, note = _checked(landing, _kinect_com(truth, 300.0, error))
    td = landing.info["touchdown_s"] - truth["touchdown_s"]  # the check's reference
    tau = landing.time[landing.time <= 1.0]
    expected = math.sqrt(np.mean((error(tau + td) - error(td)) ** 2))
    assert note == "" and rmse == pytest.approx(expected, abs=1e-3)


def test_com_check_names_why_it_is_missing():
    t, force, truth = synthetic_jump(RATE_HZ, np.random.default_rng(7), 2.1, -1.0)
    landing = landing_from_force(t, force, *_landing_args(truth))
    com = _kinect_com(truth, 30.0)
    y = com["com_m"].copy()
    gap = (com.time > truth["touchdown_s"] + 0.2) & (com.time < truth["touchdown_s"] + 0.5)
    y[gap] = np.nan
    rmse, note = _checked(landing, com.with_channels({"com_m": y}))
    assert math.isnan(rmse) and "Kinect CoM missing on 3" in note  # 0.3 s of the 1 s interval
    y[com.time < truth["touchdown_s"] + 0.1] = np.nan
    rmse, note = _checked(landing, com.with_channels({"com_m": y}))
    assert math.isnan(rmse) and "at touchdown" in note


# -- against real force plates (tests/data/forceplate; docs/validation.md "Leg stiffness") ----
@pytest.mark.parametrize("kind", ["CMJ", "SJ"])
def test_force_plate_flight_and_touchdown_velocity_at_1000_hz(kind):
    """On the real 1000 Hz plates the leg compression's own take-off and touchdown give the
    authors' flight time within 1 ms, so its touchdown velocity -g T / 2 within 5 mm/s of the
    rule's (at 50-100 Hz they do not: the caveat in docs/validation.md)."""
    from pipeline.events import detect_jumps
    from pipeline.stages import defaults
    from tests.test_events_forceplate import PLATE_HZ, authors_rule, read_plates

    lr = read_plates(kind, "dual")
    rule = authors_rule(lr.sum(axis=1))
    flight_rule = rule["landing_s"] - rule["takeoff_s"]
    t = np.arange(len(lr)) / PLATE_HZ
    left, right = np.round(lr[:, 0]), np.round(lr[:, 1])
    found = detect_jumps(
        TimeSeries(t, {"left_force_N": left, "right_force_N": right}), **defaults("events")
    )
    (jump,) = found.jumps
    landing = landing_from_force(
        t, left + right, jump.takeoff_s, jump.touchdown_s, found.body_weight.value_N
    )
    flight = landing.info["touchdown_s"] - landing.info["takeoff_s"]
    assert flight == pytest.approx(flight_rule, abs=0.001)
    assert landing.info["touchdown_vy_mps"] == pytest.approx(-G * flight_rule / 2, abs=0.005)
