"""Jump measures recovered from force curves whose take-off velocity, flight and contact are
known by construction (docs/model.md §18), read as an insole reports them."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.constants import GRAVITY_MPS2 as G
from pipeline.events import detect_jumps
from pipeline.jump_timing import SAMPLE_KINDS
from pipeline.report.quality import quality_sections
from pipeline.stages import defaults
from pipeline.timeseries import TimeSeries

EVENTS = defaults("events")
MASS = 75.0  # kg
FINE_HZ = 4000


RELEASE_S = 0.05  # the push's end: force ∝ (time to take-off)², as on force plates


def push_force(tau: np.ndarray, T: float, peak: float) -> np.ndarray:
    """Force (in body weights) ``tau`` s into a push of ``T`` s from quiet standing: up to
    ``peak`` on a half sine, then released over the last ``RELEASE_S`` as the square of the
    time to take-off (force and its rate reach 0 together)."""
    rise = T - RELEASE_S
    up = 1 + (peak - 1) * np.sin(0.5 * np.pi * np.clip(tau / rise, 0, 1))
    down = peak * ((T - tau) / RELEASE_S) ** 2
    return np.where(tau < rise, up, down)


def takeoff_velocity(T: float, peak: float) -> float:
    """The push's take-off velocity (m/s): (1/m) ∫ (F - m g) dt, by the midpoint rule on
    1 µs steps (the truth the detection must recover)."""
    tau = (np.arange(int(T * 1e6)) + 0.5) * 1e-6
    return float(np.sum(push_force(tau, T, peak) - 1.0) * 1e-6 * G)


def landing(tau: np.ndarray) -> np.ndarray:
    """Force (in body weights) ``tau`` s after touchdown: a 30 ms ramp to 3 BW, then back."""
    return np.where(tau < 0.03, 100.0 * tau, 1 + 2 * np.exp(-(tau - 0.03) / 0.08))


def fly_and_land(t: np.ndarray, f: np.ndarray, takeoff: float, touchdown: float) -> np.ndarray:
    """``f`` (N) with 0 in the flight from ``takeoff`` to ``touchdown`` (s) and the landing
    after it."""
    f[(t >= takeoff) & (t < touchdown)] = 0.0
    after = t >= touchdown
    f[after] = MASS * G * landing(t[after] - touchdown)
    return f


def insoles(
    force_fn, duration_s: float, rate_hz: float, *, offset_N=(0.0, 0.0), seed=0, samples="point"
):
    """Both insoles reading half of ``force_fn(t)`` (N) each — at each sample's time
    (``samples = "point"``) or as the mean over its interval (``"interval_mean"``) — plus an
    unloaded offset and 1 N of noise, rounded to 1 N."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration_s, 1.0 / rate_hz)
    if samples == "point":
        total = force_fn(t.copy())
    else:
        per = max(int(FINE_HZ / rate_hz), 1)
        sub = t[:, None] + ((np.arange(per) + 0.5) / per - 0.5)[None, :] / rate_hz
        total = force_fn(sub).mean(axis=1)
    data = {
        f"{side}_force_N": np.round(total / 2 + off + rng.normal(0, 1.0, len(t)))
        for side, off in zip(("left", "right"), offset_N, strict=True)
    }
    return TimeSeries(t, data)


def squat_jump(peak: float, t_push: float = 2.0, T: float = 0.45):
    """Force (N) of quiet standing, a push of ``T`` s from ``t_push`` up to ``peak`` body
    weights, the ballistic flight of ``2 v / g`` and a landing; returns (force_fn, v, take-off,
    touchdown)."""
    v_to = takeoff_velocity(T, peak)
    takeoff = t_push + T
    touchdown = takeoff + 2 * v_to / G

    def force(t):
        f = np.full_like(t, MASS * G)
        push = (t >= t_push) & (t < takeoff)
        f[push] = MASS * G * push_force(t[push] - t_push, T, peak)
        return fly_and_land(t, f, takeoff, touchdown)

    return force, v_to, takeoff, touchdown


@pytest.mark.parametrize("samples", SAMPLE_KINDS)
@pytest.mark.parametrize("rate_hz", [1000.0, 100.0, 50.0])
def test_takeoff_velocity_and_both_heights_recovered(rate_hz, samples):
    force, v_to, takeoff, touchdown = squat_jump(2.0)
    assert 2.0 < v_to < 2.8  # a 0.2-0.4 m jump
    # the insoles read 9 and 14 N unloaded: the flight's floor, not the weight
    ts = insoles(
        force, touchdown + 3.0, rate_hz, offset_N=(9.0, 14.0), seed=int(rate_hz), samples=samples
    )
    found = detect_jumps(ts, **{**EVENTS, "insole_samples": samples})
    (jump,) = found.jumps
    truth_h = v_to**2 / (2 * G)
    # point samples say less about an edge between two of them than interval means do
    events_s = 0.004 if samples == "interval_mean" else 0.006
    assert jump.takeoff_s == pytest.approx(takeoff, abs=events_s)
    assert jump.touchdown_s == pytest.approx(touchdown, abs=events_s)
    assert jump.takeoff_velocity_mps == pytest.approx(v_to, abs=0.04)
    assert jump.jump_height_impulse_m == pytest.approx(truth_h, abs=0.01)
    assert jump.jump_height_flight_m == pytest.approx(truth_h, abs=0.01)
    # integrated from the quiet standing before the push, which the body weight also is
    assert jump.impulse_start_s <= 2.0 - 1.0 + 0.05
    assert found.body_weight.value_N == pytest.approx(MASS * G + 23.0, abs=2.0)
    assert jump.contact_time_s is None and jump.rsi is None


@pytest.mark.parametrize("samples", SAMPLE_KINDS)
@pytest.mark.parametrize("rate_hz", [10.0, 20.0, 25.0])
def test_low_rates_keep_the_events_within_a_third_of_a_sample(rate_hz, samples):
    """At 10–25 Hz a landing's rise and a push's release fit in one or two samples: interval
    means still place the events within a third of a sample and hold the push's impulse;
    point samples only bound an edge by the samples either side of it (half a sample)."""
    force, v_to, takeoff, touchdown = squat_jump(2.0)
    ts = insoles(force, touchdown + 3.0, rate_hz, offset_N=(9.0, 14.0), seed=1, samples=samples)
    (jump,) = detect_jumps(ts, **{**EVENTS, "insole_samples": samples}).jumps
    share = 0.3 if samples == "interval_mean" else 0.5
    assert jump.takeoff_s == pytest.approx(takeoff, abs=share / rate_hz)
    assert jump.touchdown_s == pytest.approx(touchdown, abs=share / rate_hz)
    if samples == "interval_mean":
        assert jump.jump_height_impulse_m == pytest.approx(v_to**2 / (2 * G), abs=0.015)


def test_rebound_contact_time_and_rsi():
    """Standing on a box, stepping off (a 0.3 s drop), 0.25 s of contact, a rebound jump."""
    t_off, drop, contact = 2.0, 0.3, 0.25
    land1 = t_off + drop
    takeoff = land1 + contact
    peak = 4.7
    v_push = takeoff_velocity(contact, peak)  # from rest; landing from the drop: -g * drop
    v_to = v_push - G * drop
    touchdown = takeoff + 2 * v_to / G

    def force(t):
        f = np.full_like(t, MASS * G)
        release = (t >= t_off - RELEASE_S) & (t < t_off)  # steps off the box
        f[release] = MASS * G * ((t_off - t[release]) / RELEASE_S) ** 2
        f[(t >= t_off) & (t < land1)] = 0.0
        hit = (t >= land1) & (t < takeoff)
        f[hit] = MASS * G * push_force(t[hit] - land1, contact, peak)
        return fly_and_land(t, f, takeoff, touchdown)

    assert v_to > 1.0
    # the rebound's contact starts with a step to 1 BW, which only interval means can time
    means = {**EVENTS, "insole_samples": "interval_mean"}
    found = detect_jumps(insoles(force, touchdown + 3.0, 100.0, samples="interval_mean"), **means)
    drop_jump, rebound = found.jumps
    assert drop_jump.flight_s == pytest.approx(drop, abs=0.01)
    assert rebound.contact_time_s == pytest.approx(contact, abs=0.01)
    assert rebound.rsi == pytest.approx(rebound.jump_height_flight_m / rebound.contact_time_s)
    assert rebound.jump_height_flight_m == pytest.approx(v_to**2 / (2 * G), abs=0.01)
    assert rebound.jump_height_impulse_m is None  # no quiet standing in a rebound's contact


def test_the_data_quality_page_names_the_body_weight_and_the_gaps():
    force, _, _, touchdown = squat_jump(2.0)
    ts = insoles(force, touchdown + 3.0, 100.0)
    found = detect_jumps(ts, **EVENTS)
    sections = quality_sections(
        jump_detection={
            "jumps": found.jumps,
            "rejected": found.not_counted,
            "body_weight": found.body_weight,
        },
        recordings={"insoles": ["2 missing samples between 41.07 and 41.10 s"]},
    )
    row = sections["Jump detection"]["body weight"]
    assert row.startswith(f"{found.body_weight.value_N:.0f} N (quiet standing): mean total force")
    assert "SD" in row and "%" in row
    assert sections["Recording warnings"]["insoles warning 1"] == (
        "2 missing samples between 41.07 and 41.10 s"
    )
