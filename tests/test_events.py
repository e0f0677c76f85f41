"""Jump events from insole force: recovery of known take-off/touchdown on synthetic curves."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from cli.main import cli
from pipeline.events import (
    REASON_ENDS_UNLOADED,
    REASON_GAP_AFTER,
    REASON_LONG,
    REASON_SHORT,
    REASON_STARTS_UNLOADED,
    classify_jump_direction,
    detect_jumps,
    estimate_body_weight_N,
    with_jump_events,
)
from pipeline.stages import defaults
from pipeline.timeseries import TimeSeries
from tests.common import DATA

EVENTS = defaults("events")


def jumps_in(ts, **kwargs):
    """The jumps :func:`detect_jumps` finds with the events stage's defaults."""
    return detect_jumps(ts, **EVENTS, **kwargs).jumps


BW = 720.0  # N
RELEASE_S = 0.05  # s


def foot_force(t, takeoff, touchdown, bw_share):
    """Noise-free vertical force (N) under one foot for one countermovement jump.

    Standing at ``bw_share``; unweighting dip to 0.4x; push-off rising to 2x and released over
    its last ``RELEASE_S`` as the square of the time to ``takeoff`` (force and its rate reach 0
    together; 230 N total 20 ms and 920 N 40 ms before take-off, as on the force plates of
    docs/validation.md "Event timing against force plates"); 0 in flight; landing: smooth rise from 0 at ``touchdown`` to 4x in 40 ms, then a damped
    oscillation back to standing.
    """
    f = np.full_like(t, bw_share)
    dip = (t >= takeoff - 0.6) & (t < takeoff - 0.35)
    f[dip] = bw_share * (1 - 0.6 * np.sin(np.pi * (t[dip] - (takeoff - 0.6)) / 0.25) ** 2)
    push = (t >= takeoff - 0.35) & (t < takeoff - RELEASE_S)
    u = (t[push] - (takeoff - 0.35)) / (0.35 - RELEASE_S)
    f[push] = bw_share * (1 + np.sin(0.5 * np.pi * u))
    release = (t >= takeoff - RELEASE_S) & (t < takeoff)
    f[release] = 2 * bw_share * ((takeoff - t[release]) / RELEASE_S) ** 2
    flight = (t >= takeoff) & (t < touchdown)
    f[flight] = 0.0
    rise_s = 0.04
    rise = (t >= touchdown) & (t < touchdown + rise_s)
    f[rise] = 4 * bw_share * 0.5 * (1 - np.cos(np.pi * (t[rise] - touchdown) / rise_s))
    after = t >= touchdown + rise_s
    tau = t[after] - touchdown - rise_s
    f[after] = bw_share * (1 + 3 * np.exp(-tau / 0.08) * np.cos(2 * np.pi * 2 * tau))
    return f


def insole_series(
    rate_hz,
    jumps,
    *,
    duration_s=None,
    offsets_N=(6.0, 14.0),
    noise_N=3.0,
    seed=0,
    lag_s=(0.0, 0.0),
):
    """Left/right insole forces for jumps [(takeoff, touchdown), ...]; each foot's take-off is
    earlier by ``lag_s[i]`` and touchdown later by ``lag_s[i]``. Each sample is the mean force
    over its interval, centred on its time (how the events stage reads insole samples,
    docs/model.md §13), from a 0.25 ms grid; readings: offset + noise, then quantised to 1 N like
    a Moticon export. Returns the series and the per-foot truths."""
    if duration_s is None:
        duration_s = jumps[-1][1] + 3.0
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration_s, 1.0 / rate_hz) + 0.004  # off-grid phase
    fine = int(round(4000 / rate_hz))  # 0.25 ms sub-samples per interval
    sub = t[:, None] + ((np.arange(fine) + 0.5) / fine - 0.5)[None, :] / rate_hz
    sides = {}
    truth = {}
    for side, share, offset, lag in zip(
        ("left", "right"), (0.48, 0.52), offsets_N, lag_s, strict=True
    ):
        f = np.full_like(sub, share * BW)
        for to, td in jumps:
            window = (sub >= to - 1.0) & (sub < td + 1.5)
            f[window] = foot_force(sub[window], to - lag, td + lag, share * BW)
            truth.setdefault(side, []).append((to - lag, td + lag))
        reading = f.mean(axis=1) + offset + rng.normal(0.0, noise_N, len(t))
        sides[f"{side}_force_N"] = np.round(reading)
    return TimeSeries(t, sides, units={k: "N" for k in sides}), truth


@pytest.mark.parametrize("rate_hz", [50.0, 100.0])
def test_known_takeoff_and_touchdown_recovered(rate_hz):
    truth = [(3.0, 3.45), (7.2, 7.58), (11.5, 11.9)]
    ts, _ = insole_series(rate_hz, truth, seed=int(rate_hz))
    jumps = jumps_in(ts)
    assert len(jumps) == len(truth)
    tol = 0.5 / rate_hz + 0.003  # half a sample plus the rise to the threshold
    for jump, (to, td) in zip(jumps, truth, strict=True):
        assert jump.takeoff_s == pytest.approx(to, abs=tol)
        assert jump.touchdown_s == pytest.approx(td, abs=tol)
        assert jump.flight_s == pytest.approx(td - to, abs=2 * tol)
        # landing peak: 4 BW plus the insole offsets, sampled (may miss the top a little)
        assert 3.5 * BW < jump.peak_landing_force_N <= 4 * BW + 40
        assert jump.flags == ()
        # settled: envelope 3 BW exp(-tau/0.08) is inside ±10 % BW after about 0.27 s
        assert td + 0.04 < jump.settled_s < td + 0.04 + 0.45


def test_settled_time_meets_its_definition():
    ts, _ = insole_series(100.0, [(3.0, 3.45)], seed=3)
    (jump,) = jumps_in(ts, body_weight_N=BW + 20.0)  # offsets 6 + 14 N read as weight
    total = ts["left_force_N"] + ts["right_force_N"]
    after = (ts.time >= jump.settled_s) & (ts.time < jump.settled_s + 0.5)
    assert np.all(np.abs(total[after] - (BW + 20.0)) <= 0.1 * (BW + 20.0))
    # and it is the first such time: the window starting one sample earlier leaves the band
    earlier = (ts.time >= jump.settled_s - 0.01 - 1e-9) & (ts.time < jump.settled_s + 0.49)
    assert np.any(np.abs(total[earlier] - (BW + 20.0)) > 0.1 * (BW + 20.0))


def test_per_foot_times_recovered():
    lags = (0.03, 0.0)  # left foot leaves 30 ms earlier and lands 30 ms later than the right
    ts, truth = insole_series(100.0, [(3.0, 3.45), (7.0, 7.4)], lag_s=lags, seed=5)
    jumps = jumps_in(ts)
    assert len(jumps) == 2
    for k, jump in enumerate(jumps):
        (lto, ltd), (rto, rtd) = truth["left"][k], truth["right"][k]
        assert jump.left_takeoff_s == pytest.approx(lto, abs=0.01)
        assert jump.left_touchdown_s == pytest.approx(ltd, abs=0.01)
        assert jump.right_takeoff_s == pytest.approx(rto, abs=0.01)
        assert jump.right_touchdown_s == pytest.approx(rtd, abs=0.01)
        # the flight is when both feet are off: last take-off to first touchdown
        assert jump.takeoff_s == pytest.approx(max(lto, rto), abs=0.01)
        assert jump.touchdown_s == pytest.approx(min(ltd, rtd), abs=0.01)


def test_large_and_drifting_insole_offsets():
    """Unloaded readings far above a fixed 10 N threshold (one insole stuck at ~30 N, drift)."""
    rate = 50.0
    truth = [(3.0, 3.42), (8.0, 8.43)]
    ts, _ = insole_series(rate, truth, offsets_N=(30.0, 12.0), noise_N=4.0, seed=11)
    drift = 1.5 * ts.time  # +1.5 N/s on the right insole: +15 N by the second jump
    ts = ts.with_channels({"right_force_N": ts["right_force_N"] + np.round(drift)})
    jumps = jumps_in(ts)
    assert len(jumps) == 2
    for jump, (to, td) in zip(jumps, truth, strict=True):
        assert jump.takeoff_s == pytest.approx(to, abs=0.015)
        assert jump.touchdown_s == pytest.approx(td, abs=0.015)


def test_body_weight_estimate_from_quiet_standing():
    ts, _ = insole_series(50.0, [(3.0, 3.45)], seed=2)
    total = ts["left_force_N"] + ts["right_force_N"]
    assert estimate_body_weight_N(ts.time, total) == pytest.approx(BW + 20.0, rel=0.01)
    found = detect_jumps(ts, **EVENTS)
    bw = found.body_weight
    assert bw.source == "quiet standing" and bw.value_N == pytest.approx(BW + 20.0, rel=0.01)
    # the interval is standing, not the jump, and its SD is the insoles' noise (3 N each)
    assert bw.quiet.stop_s < 3.0 - 0.6 or bw.quiet.start_s > 3.45 + 1.0
    assert bw.quiet.sd_N == pytest.approx(3.0 * np.sqrt(2), rel=0.3)


def test_no_quiet_standing_means_no_body_weight_or_the_subject_mass():
    rng = np.random.default_rng(12)
    t = np.arange(0.0, 10.0, 0.01)
    sway = 1.0 + 0.08 * np.sin(2 * np.pi * 0.9 * t)  # shifting weight by ±8 %: never quiet
    force = {s: BW / 2 * sway + rng.normal(0, 2, len(t)) for s in ("left", "right")}
    ts = TimeSeries(t, {f"{s}_force_N": v for s, v in force.items()})
    assert estimate_body_weight_N(t, force["left"] + force["right"]) is None
    bw = detect_jumps(ts, **EVENTS).body_weight
    assert bw.value_N is None and bw.source == "none" and "no 1 s of quiet standing" in bw.note
    bw = detect_jumps(ts, mass_kg=73.4, **EVENTS).body_weight
    assert bw.source == "subject mass" and bw.value_N == pytest.approx(73.4 * 9.81)
    assert detect_jumps(ts, body_weight_N=700.0, **EVENTS).body_weight.source == "given"


def test_jump_cut_by_end_of_record_is_not_counted():
    truth = [(3.0, 3.45), (7.0, 7.45)]
    ts, _ = insole_series(50.0, truth, duration_s=7.2, seed=4)
    found = detect_jumps(ts, **EVENTS)
    (first,) = found.jumps
    assert first.flags == () and first.takeoff_s == pytest.approx(3.0, abs=0.015)
    (cut,) = found.not_counted
    assert cut.reason == REASON_ENDS_UNLOADED == "no touchdown before the end of the recording"
    assert cut.start_s == pytest.approx(7.0, abs=0.015)
    assert cut.start_s + cut.duration_s == pytest.approx(ts.time[-1] + 0.02, abs=1e-9)


def test_record_starting_unloaded_is_not_counted():
    ts, _ = insole_series(100.0, [(3.0, 3.45), (6.0, 6.4)], duration_s=9.0, seed=6)
    found = detect_jumps(ts.sliced(3.2, 9.0), body_weight_N=BW, **EVENTS)
    assert [round(j.takeoff_s, 2) for j in found.jumps] == [6.0]
    (cut,) = found.not_counted
    assert cut.reason == REASON_STARTS_UNLOADED
    assert cut.reason == "recording starts unloaded: no take-off observed"
    # from the first sample to the touchdown, which was seen
    assert cut.start_s == pytest.approx(3.2, abs=0.01)
    assert cut.start_s + cut.duration_s == pytest.approx(3.45, abs=0.01)


def test_not_settled_when_the_next_jump_comes_first():
    # after the landing the subject keeps swaying by ±30 % BW: never 0.5 s within ±10 % BW
    ts, _ = insole_series(100.0, [(3.0, 3.45)], seed=7)
    total = ts["left_force_N"] + ts["right_force_N"]
    wobble = np.where(ts.time > 3.5, 0.3 * BW * np.sin(2 * np.pi * 1.5 * ts.time), 0.0)
    ts = ts.with_channels({"left_force_N": ts["left_force_N"] + wobble})
    (jump,) = jumps_in(ts, body_weight_N=float(np.median(total)))
    assert jump.settled_s is None and "not_settled" in jump.flags


def test_no_jumps_while_standing_or_stepping_and_none_for_long_unloading():
    rng = np.random.default_rng(8)
    t = np.arange(0.0, 10.0, 0.02)
    left = np.where((t % 1.0) < 0.6, 0.5 * BW, 8.0) + rng.normal(0, 3, len(t))  # alternating
    right = np.where(((t + 0.5) % 1.0) < 0.6, 0.5 * BW, 8.0) + rng.normal(0, 3, len(t))
    walking = TimeSeries(t, {"left_force_N": left, "right_force_N": right})
    assert jumps_in(walking, body_weight_N=BW) == []
    off = np.where((t > 4) & (t < 7), 10.0, 0.5 * BW)  # insoles unloaded for 3 s: not a jump
    assert jumps_in(TimeSeries(t, {"total_force_N": 2 * off}), body_weight_N=BW) == []


def test_intervals_not_counted_are_reported_with_their_reason():
    # a real jump, a hop whose flight is 60 ms, and insoles unloaded for 3 s
    ts, _ = insole_series(100.0, [(3.0, 3.45), (7.0, 7.06)], duration_s=16.0, seed=4)
    off = (ts.time > 11.0) & (ts.time < 14.0)
    data = {k: np.where(off, 8.0, ts[k]) for k in ("left_force_N", "right_force_N")}
    ts = TimeSeries(ts.time, data, units={k: "N" for k in data})
    found = detect_jumps(ts, body_weight_N=BW, **EVENTS)
    assert [round(j.takeoff_s, 1) for j in found.jumps] == [3.0]
    rejected = found.not_counted
    assert [(round(r.start_s, 1), r.reason) for r in rejected] == [
        (7.0, REASON_SHORT),
        (11.0, REASON_LONG),
    ]
    assert rejected[0].duration_s == pytest.approx(0.06, abs=0.02)
    assert rejected[1].duration_s == pytest.approx(3.0, abs=0.02)


def test_missing_rows_are_a_gap_not_a_shorter_flight():
    """Rows missing from the export (not empty fields): the flight keeps its duration, and a
    flight running into a long gap has no touchdown."""
    ts, _ = insole_series(100.0, [(3.0, 3.45), (7.0, 7.4)], duration_s=10.0, seed=13)
    drop = (ts.time > 3.2) & (ts.time < 3.23) | (ts.time > 7.2) & (ts.time < 7.6)
    kept = TimeSeries(ts.time[~drop], {k: ts[k][~drop] for k in ts.channels})
    found = detect_jumps(kept, **EVENTS)
    (jump,) = found.jumps
    assert jump.flight_s == pytest.approx(0.45, abs=0.01)
    assert [r.reason for r in found.not_counted] == [REASON_GAP_AFTER]


def test_short_gaps_are_bridged_and_events_marked():
    ts, _ = insole_series(100.0, [(3.0, 3.45)], seed=9)
    left = ts["left_force_N"].copy()
    left[[120, 325, 326]] = np.nan  # sporadic empty fields, one inside the flight
    ts = ts.with_channels({"left_force_N": left})
    (jump,) = jumps_in(ts)
    assert jump.touchdown_s == pytest.approx(3.45, abs=0.01)
    marked = with_jump_events(ts, [jump])
    assert marked.event_times("takeoff") == pytest.approx([jump.takeoff_s])
    assert marked.event_times("touchdown") == pytest.approx([jump.touchdown_s])
    assert marked.event_times("settled") == pytest.approx([jump.settled_s])


def test_direction_from_com_displacement():
    ts, _ = insole_series(100.0, [(3.0, 3.45), (7.0, 7.45)], seed=10)
    jumps = jumps_in(ts)
    t = np.arange(0.0, 12.0, 1 / 30)
    # CoM: still around the first jump, 1.2 m/s forward during the second flight (0.54 m)
    x = np.where(t < 7.0, 0.0, np.minimum(t - 7.0, 0.45) * 1.2)
    com = TimeSeries(t, {"com_m": np.column_stack([x, np.full_like(t, 0.95), np.zeros_like(t)])})
    assert classify_jump_direction(jumps, com) == ["vertical", "forward"]
    assert classify_jump_direction(jumps, None) == ["unknown", "unknown"]


# -- jumplab events ---------------------------------------------------------------------------


def moticon_series(rate_hz, truth, seed):
    """A full Moticon-layout series whose forces are the synthetic jump curves."""
    ts, _ = insole_series(rate_hz, truth, seed=seed)
    t = np.round(np.arange(len(ts)) / rate_hz, 2)  # the export's 2-decimal time
    data, units = {}, {}
    for side in ("left", "right"):
        force = ts[f"{side}_force_N"]
        data[f"{side}_pressure_kPa"] = np.tile(force[:, None] / 16 / 2.0, (1, 16))
        data[f"{side}_acc_mps2"] = np.zeros((len(t), 3))
        data[f"{side}_gyro_radps"] = np.zeros((len(t), 3))
        data[f"{side}_force_N"] = force
        data[f"{side}_cop"] = np.zeros((len(t), 2))
    info = {"start_time": "2026-05-04T10:00:00.000", "insole_size": 7, "name": "jumps"}
    return TimeSeries(t, data, units, info=info)


@pytest.fixture
def jump_file(tmp_path):
    from pipeline.io.moticon import write_moticon

    truth = [(3.0, 3.44), (7.0, 7.38)]
    path = tmp_path / "jumps.txt"
    write_moticon(path, moticon_series(50.0, truth, seed=21))
    return path, truth


def test_cli_events_json_on_a_moticon_file(jump_file):
    path, truth = jump_file
    res = CliRunner().invoke(cli, ["events", str(path), "--json"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.output)
    assert doc["format"] == "moticon-txt" and doc["body_weight"]["source"] == "quiet standing"
    quiet = doc["body_weight"]["quiet"]
    assert quiet["stop_s"] - quiet["start_s"] == pytest.approx(1.0, abs=0.03)
    assert quiet["sd_share"] < 0.025 and doc["body_weight_N"] == pytest.approx(BW + 20, rel=0.01)
    assert len(doc["jumps"]) == 2 and doc["not_counted"] == []
    for jump, (to, td) in zip(doc["jumps"], truth, strict=True):
        assert jump["takeoff_s"] == pytest.approx(to, abs=0.015)
        assert jump["touchdown_s"] == pytest.approx(td, abs=0.015)
        assert jump["flight_s"] == pytest.approx(td - to, abs=0.03)
        assert jump["jump_height_flight_m"] == pytest.approx(9.81 * (td - to) ** 2 / 8, abs=0.01)
        assert jump["peak_landing_force_N"] > 3 * BW
        # standing before each jump: impulse measures, no rebound contact
        assert jump["takeoff_velocity_mps"] > 0 and jump["contact_time_s"] is None


def test_cli_events_table(jump_file):
    path, truth = jump_file
    res = CliRunner().invoke(cli, ["events", str(path), "--body-weight-N", "740"])
    assert res.exit_code == 0, res.output
    lines = res.output.strip().splitlines()
    assert "2 jumps (body weight 740 N, given)" in lines[0]
    table = [line for line in lines if not line.startswith("  ")]
    assert table[1].split() == [
        "#",
        "takeoff_s",
        "touchdown_s",
        "flight_s",
        "jump_height_flight_m",
        "jump_height_impulse_m",
        "contact_time_s",
        "rsi",
        "peak_landing_force_N",
        "settled_s",
        "flags",
    ]
    takeoffs = [float(line.split()[1]) for line in table[2:]]
    assert takeoffs == pytest.approx([to for to, _ in truth], abs=0.015)


@pytest.mark.parametrize("name", ["230927_102114.txt", "230927_102137.txt", "230927_102231.txt"])
def test_cli_events_walking_exports_have_no_jumps_and_no_guessed_weight(name):
    """Three walking exports of one subject and session (tests/data): no jump, and no quiet
    standing to weigh the subject on, which is said instead of a guess."""
    res = CliRunner().invoke(cli, ["events", str(DATA / name), "--json"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.output)
    assert doc["jumps"] == []
    assert doc["body_weight_N"] is None and doc["body_weight"]["source"] == "none"
    assert doc["body_weight"]["note"].startswith("no 1 s of quiet standing")
    res = CliRunner().invoke(cli, ["events", str(DATA / name)])
    assert res.output.splitlines()[0] == f"{DATA / name}: 0 jumps (body weight unknown)"


def test_cli_events_bad_input_exits_2(tmp_path):
    res = CliRunner().invoke(cli, ["events", str(tmp_path / "missing.txt")])
    assert res.exit_code == 2 and "missing.txt: no such file" in res.output
    belt = tmp_path / "belt.csv"
    belt.write_text("time_s,belt_speed_mps\n0.0,0.0\n0.1,0.1\n")
    res = CliRunner().invoke(cli, ["events", str(belt)])
    assert res.exit_code == 2 and "holds no insole data" in res.output
    assert "Traceback" not in res.output


def test_the_stage_tables_match_their_schemas():
    from pipeline.report.tables import validate_table
    from pipeline.stages.s05_events import events_frame, rejected_frame

    ts, _ = insole_series(100.0, [(3.0, 3.45), (7.0, 7.06)], duration_s=10.0, seed=14)
    found = detect_jumps(ts, **EVENTS)
    assert len(found.jumps) == 1 and len(found.not_counted) == 1
    for jumps, rejected in ((found.jumps, found.not_counted), ([], [])):
        assert validate_table("events", events_frame(jumps)) == []
        assert validate_table("rejected_flights", rejected_frame(rejected)) == []
    frame = events_frame(found.jumps)
    assert list(frame.columns[:4]) == ["jump", "takeoff_s", "touchdown_s", "flight_s"]
    assert frame["jump"].tolist() == [1] and frame["flags"].tolist() == [""]
