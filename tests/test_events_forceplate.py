"""Jump events against force plates: the countermovement, drop and squat jumps of
``tests/data/forceplate`` (gidiel-machado, vertical force at 1000 Hz) written as Moticon insole
exports at 1000, 100 and 50 Hz and read back through ``jumplab events``, timed against the
authors' documented event rule, which is computed here from their description
(``tests/data/README.md``)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pipeline.constants import GRAVITY_MPS2
from tests.common import DATA, invoke

PLATES = DATA / "forceplate"
KINDS = ("CMJ", "DJ", "SJ")
RATES = (1000, 100, 50)
PLATE_HZ = 1000
TOLERANCE_S = 0.005


def read_plates(kind: str, layout: str) -> np.ndarray:
    """(n, 2) vertical force (N) under the left and right foot: the two plates of the dual file
    (FP1 left, FP2 right), or the single plate's force split in halves."""
    if layout == "dual":
        lines = (PLATES / f"Dual-{kind}-Fz.txt").read_text(encoding="utf-8").splitlines()
        assert lines[0].split() == ["FP1", "FP2"]
        return np.array([[float(x) for x in ln.split()] for ln in lines[1:] if ln.strip()])
    text = (PLATES / f"Single-{kind}-Fz.txt").read_text(encoding="utf-8")
    fz = np.array([float(x) for x in text.split()])
    return np.column_stack([fz / 2, fz / 2])


def _rise_above(fz: np.ndarray, i: int, level: float) -> int:
    """The last sample at or below ``level`` before the run above it that holds sample ``i``."""
    k = i
    while k > 0 and fz[k - 1] > level:
        k -= 1
    return k - 1


def authors_rule(fz: np.ndarray) -> dict[str, float]:
    """The event rule of the authors' description (tests/data/README.md), in s (sample i at
    i / 1000 s): take-off is the first sample below 20 N (after the first contact, for a drop
    jump that starts unloaded), landing the first sample after it above 20 N; the noise level is
    the largest force in the flight less 30 ms at each end; take-off moves to the first sample
    below it, landing to the last sample before the force rises above it; a drop jump's first
    contact the same way as a landing. A dip shorter than the 2 x 30 ms the rule leaves out
    holds no flight to measure noise in (the drop jump's first contact bounces for 2 ms)."""
    margin = int(0.030 * PLATE_HZ)
    start = int(np.flatnonzero(fz > 20.0)[0])
    search = start
    while True:
        to20 = search + int(np.flatnonzero(fz[search:] < 20.0)[0])
        ld20 = to20 + int(np.flatnonzero(fz[to20:] > 20.0)[0])
        if ld20 - to20 > 2 * margin:
            break
        search = ld20
    noise = float(np.max(fz[to20 + margin : ld20 - margin]))
    out = {
        "takeoff_s": (to20 + int(np.flatnonzero(fz[to20:] < noise)[0])) / PLATE_HZ,
        "landing_s": _rise_above(fz, ld20, noise) / PLATE_HZ,
    }
    if start > 0:  # starts unloaded: the drop jump's first contact
        out["contact_s"] = _rise_above(fz, start, noise) / PLATE_HZ
    return out


def interval_means(f: np.ndarray, rate: int) -> tuple[np.ndarray, np.ndarray]:
    """What an insole sampling at ``rate`` reports: at t = k / rate the mean force over
    [t - dt/2, t + dt/2] of the plate's samples joined by straight lines (whole intervals)."""
    step = PLATE_HZ // rate
    t_plate = np.arange(len(f)) / PLATE_HZ
    impulse = np.concatenate([[0.0], np.cumsum((f[1:] + f[:-1]) / 2)]) / PLATE_HZ
    k = np.arange(1, (len(f) - 1) // step)
    t = k / rate
    lo = np.interp(t - 0.5 / rate, t_plate, impulse)
    hi = np.interp(t + 0.5 / rate, t_plate, impulse)
    return t, (hi - lo) * rate


def _side_columns(side: str) -> list[str]:
    return (
        [f"{side} pressure {k}[N/cm²]" for k in range(1, 17)]
        + [f"{side} acceleration {a}[g]" for a in "XYZ"]
        + [f"{side} angular {a}[dps]" for a in "XYZ"]
        + [f"{side} total force[N]"]
        + [f"{side} center of pressure {a}[-0.5...+0.5]" for a in "XY"]
    )


def point_samples(f: np.ndarray, rate: int, phase: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """What an insole that samples the force at instants reports: every ``PLATE_HZ // rate``-th
    plate sample from ``phase`` on."""
    idx = np.arange(phase, len(f), PLATE_HZ // rate)
    return idx / PLATE_HZ, f[idx]


def write_export(
    path: Path, lr: np.ndarray, rate: int, *, stop_s: float | None = None, point_phase=None
) -> Path:
    """``lr`` (left, right force at 1000 Hz) as a Moticon OpenGo text export sampled at
    ``rate`` (forces to 1 N as the exports hold them; times to 0.01 s, or 0.001 s at 1000 Hz),
    up to ``stop_s`` when given; interval means, or point samples from plate sample
    ``point_phase`` on when it is given (times then to 0.001 s)."""
    if rate == PLATE_HZ:
        t, left, right = np.arange(len(lr)) / PLATE_HZ, lr[:, 0], lr[:, 1]
    elif point_phase is not None:
        t, left = point_samples(lr[:, 0], rate, point_phase)
        _, right = point_samples(lr[:, 1], rate, point_phase)
    else:
        t, left = interval_means(lr[:, 0], rate)
        _, right = interval_means(lr[:, 1], rate)
    keep = t < stop_s if stop_s is not None else np.ones(len(t), dtype=bool)
    decimals = 3 if rate == PLATE_HZ or point_phase is not None else 2
    columns = ["time", *_side_columns("left"), *_side_columns("right")]
    head = [
        "# Start time: 01.01.2025 10:00:00.000",
        f"# Duration: 00:{t[keep][-1]:06.3f}",
        "# Sensor insoles: Left FP1, Right FP2",
        "# Size: 6",
        "# Recording type: normal",
        "# Name: force plates",
        "# Notes: gidiel-machado Fz as an insole export",
        "# Tag: ",
        "# " + "\t".join(columns),
    ]
    idle = "\t".join(["0.00"] * 22)
    cop = "0.000000\t0.000000"
    rows = [
        f"{ti:.{decimals}f}\t{idle}\t{round(fl):.2f}\t{cop}\t{idle}\t{round(fr):.2f}\t{cop}"
        for ti, fl, fr in zip(t[keep], left[keep], right[keep], strict=True)
    ]
    path.write_text("\n".join([*head, *rows]) + "\n", encoding="utf-8")
    return path


def events_json(path: Path, *options: str) -> dict:
    """``jumplab events --json`` of an export; read as the interval means :func:`write_export`
    writes unless ``options`` say how."""
    if "--insole-samples" not in options:
        options = (*options, "--insole-samples", "interval_mean")
    res = invoke("events", path, "--json", *options)
    assert res.exit_code == 0, res.output
    return json.loads(res.output)


def test_the_dual_files_are_the_single_files_split():
    for kind in KINDS:
        dual, single = read_plates(kind, "dual"), read_plates(kind, "single")
        assert dual.shape == (5000, 2) and len(single) == 5000
        assert np.abs(dual.sum(axis=1) - single.sum(axis=1)).max() < 2e-3  # 3 decimals each


@pytest.mark.parametrize("layout", ["dual", "single"])
@pytest.mark.parametrize("rate", RATES)
@pytest.mark.parametrize("kind", KINDS)
def test_events_within_5_ms_of_the_authors_rule(tmp_path, kind, rate, layout):
    lr = read_plates(kind, layout)
    rule = authors_rule(lr.sum(axis=1))
    doc = events_json(write_export(tmp_path / f"{kind}.txt", lr, rate))
    (jump,) = doc["jumps"]
    assert jump["takeoff_s"] == pytest.approx(rule["takeoff_s"], abs=TOLERANCE_S)
    assert jump["touchdown_s"] == pytest.approx(rule["landing_s"], abs=TOLERANCE_S)
    flight = rule["landing_s"] - rule["takeoff_s"]
    assert jump["flight_s"] == pytest.approx(flight, abs=TOLERANCE_S)
    assert jump["jump_height_flight_m"] == pytest.approx(GRAVITY_MPS2 * flight**2 / 8, abs=0.01)
    if kind == "DJ":  # the subject stood on the box, off the plates: no take-off seen
        first = doc["not_counted"][0]
        assert first["reason"] == "recording starts unloaded: no take-off observed"
        assert first["start_s"] + first["duration_s"] == pytest.approx(
            rule["contact_s"], abs=TOLERANCE_S
        )


@pytest.mark.parametrize("rate", [100, 50])
@pytest.mark.parametrize("kind", KINDS)
def test_point_sampled_events_within_6_ms_of_the_authors_rule(tmp_path, kind, rate):
    """Out of sample: the point-sample reading (``--insole-samples point``) was not tuned on
    these jumps. Every 10th/20th plate sample at five phases of the sampling grid."""
    lr = read_plates(kind, "dual")
    rule = authors_rule(lr.sum(axis=1))
    step = PLATE_HZ // rate
    for phase in range(0, step, step // 5):
        path = write_export(tmp_path / f"{kind}{phase}.txt", lr, rate, point_phase=phase)
        (jump,) = events_json(path, "--insole-samples", "point")["jumps"]
        assert jump["takeoff_s"] == pytest.approx(rule["takeoff_s"], abs=0.006), phase
        assert jump["touchdown_s"] == pytest.approx(rule["landing_s"], abs=0.006), phase


@pytest.mark.parametrize("rate", RATES)
@pytest.mark.parametrize("kind", ["CMJ", "SJ"])
def test_heights_by_flight_time_and_by_impulse_agree_within_2_cm(tmp_path, kind, rate):
    doc = events_json(write_export(tmp_path / f"{kind}.txt", read_plates(kind, "dual"), rate))
    (jump,) = doc["jumps"]
    assert jump["jump_height_impulse_m"] == pytest.approx(jump["jump_height_flight_m"], abs=0.02)
    v = jump["takeoff_velocity_mps"]
    assert jump["jump_height_impulse_m"] == pytest.approx(v**2 / (2 * GRAVITY_MPS2), rel=1e-9)
    # integrated from the quiet standing before the movement, not from within it
    assert jump["impulse_start_s"] < jump["takeoff_s"] - 1.0
    assert jump["contact_time_s"] is None and jump["rsi"] is None


@pytest.mark.parametrize("rate", RATES)
def test_drop_jump_contact_time_and_rsi(tmp_path, rate):
    lr = read_plates("DJ", "dual")
    rule = authors_rule(lr.sum(axis=1))
    (jump,) = events_json(write_export(tmp_path / "DJ.txt", lr, rate))["jumps"]
    contact = rule["takeoff_s"] - rule["contact_s"]
    assert jump["contact_time_s"] == pytest.approx(contact, abs=2 * TOLERANCE_S)
    assert jump["rsi"] == pytest.approx(jump["jump_height_flight_m"] / jump["contact_time_s"])
    # on the box before the drop: no quiet standing before the jump, so no impulse height
    assert jump["jump_height_impulse_m"] is None and jump["takeoff_velocity_mps"] is None


@pytest.mark.parametrize("kind", KINDS)
def test_body_weight_from_the_weighing_second(tmp_path, kind):
    """The authors weigh on the first second (CMJ) or the last (DJ, SJ): the quiet standing
    found agrees with that within 0.5 %, and says where it is and how still."""
    lr = read_plates(kind, "dual")
    fz = lr.sum(axis=1)
    weighing = fz[:PLATE_HZ] if kind == "CMJ" else fz[-PLATE_HZ:]
    doc = events_json(write_export(tmp_path / f"{kind}.txt", lr, 100))
    bw = doc["body_weight"]
    assert bw["source"] == "quiet standing"
    assert doc["body_weight_N"] == pytest.approx(float(np.mean(weighing)), rel=0.005)
    assert bw["quiet"]["stop_s"] - bw["quiet"]["start_s"] == pytest.approx(1.0, abs=0.011)
    assert bw["quiet"]["sd_share"] < 0.01


def test_a_recording_ending_in_flight_has_no_jump(tmp_path):
    lr = read_plates("CMJ", "dual")
    rule = authors_rule(lr.sum(axis=1))
    path = write_export(tmp_path / "cut.txt", lr, 100, stop_s=rule["takeoff_s"] + 0.2)
    doc = events_json(path)
    assert doc["jumps"] == []
    (cut,) = [r for r in doc["not_counted"] if r["duration_s"] > 0.1]
    assert cut["reason"] == "no touchdown before the end of the recording"
    assert cut["start_s"] == pytest.approx(rule["takeoff_s"], abs=TOLERANCE_S)
