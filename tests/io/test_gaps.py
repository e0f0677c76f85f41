"""Missing samples: found where they are in real exports and in every reader, and put back on
the uniform grid for the stages that need it."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.io.gaps import find_gaps, gap_warnings, on_uniform_grid
from pipeline.io.mcap_io import read_mcap, write_mcap
from pipeline.io.moticon import read_moticon
from pipeline.io.treadmill import read_treadmill_csv
from pipeline.timeseries import TimeSeries
from tests.common import DATA


def data_times(path) -> list[str]:
    """The time column of a Moticon export as written (text)."""
    rows = path.read_text(encoding="utf-8").splitlines()
    return [r.split("\t")[0] for r in rows if r and not r.startswith("#")]


def test_the_missing_row_of_a_real_export_is_reported_with_its_place():
    path = DATA / "230927_102114.txt"
    times = data_times(path)
    i = times.index("16.43")
    assert times[i + 1] == "16.45"  # the export skips 16.44
    warnings = read_moticon(path).info["warnings"]
    assert "1 missing sample between 16.43 and 16.45 s" in warnings
    # the other exports of the session skip no row, and get no such warning
    for name in ("230927_102137.txt", "230927_102231.txt", "walk_with_events_text_export.txt"):
        times = np.array([float(t) for t in data_times(DATA / name)])
        assert np.diff(times).max() < 0.015
        assert not any("missing" in w for w in read_moticon(DATA / name).info["warnings"])


def test_empty_fields_are_reported_with_their_longest_run():
    path = DATA / "230927_102114.txt"
    rows = [r.split("\t") for r in path.read_text(encoding="utf-8").splitlines() if r[0] != "#"]
    left_empty = [r[23] == "" for r in rows]  # column 23: left total force[N]
    assert sum(left_empty) == 63 and all(left_empty[:50]) and not left_empty[50]
    assert rows[49][0] == "0.49"
    warnings = read_moticon(path).info["warnings"]
    assert "left insole empty on 63 of 1750 rows (longest: 50 rows, 0.00–0.49 s)" in warnings


def test_gap_count_and_times():
    t = np.round(np.concatenate([np.arange(0, 41.08, 0.01), np.arange(41.10, 42.0, 0.01)]), 2)
    (gap,) = find_gaps(t)
    assert (gap.before_s, gap.after_s, gap.missing) == (41.07, 41.10, 2)
    assert gap_warnings(t) == ["2 missing samples between 41.07 and 41.10 s"]
    jitter = np.arange(2000) * 0.01 + np.random.default_rng(0).uniform(-0.002, 0.002, 2000)
    assert find_gaps(jitter) == []  # jitter of a few ms is not a gap


def test_many_gaps_are_listed_then_summed_up():
    t = np.arange(0.0, 10.0, 0.1)
    keep = np.ones(len(t), dtype=bool)
    keep[[10, 20, 30, 40, 50, 60, 61, 70]] = False
    warnings = gap_warnings(t[keep], what="frame")
    assert len(warnings) == 6
    assert warnings[0] == "1 missing frame between 0.90 and 1.10 s"
    assert warnings[5] == "2 more gaps (3 missing frames) between 5.90 and 7.10 s"


def test_uniform_grid_inserts_nan_rows_and_keeps_the_present_ones():
    t = np.array([0.0, 0.01, 0.02, 0.05, 0.06])
    ts = TimeSeries(t, {"f": np.array([1.0, 2.0, 3.0, 6.0, 7.0]), "n": np.arange(5)})
    grid = on_uniform_grid(ts)
    assert grid.time == pytest.approx([0.0, 0.01, 0.02, 0.03, 0.04, 0.05, 0.06])
    assert np.isnan(grid["f"][3:5]).all() and grid["f"][[0, 1, 2, 5, 6]].tolist() == [1, 2, 3, 6, 7]
    assert np.isnan(grid["n"][3]) and grid.info["inserted_samples"] == 2
    same = TimeSeries(np.arange(5) * 0.01, {"f": np.ones(5)})
    assert on_uniform_grid(same) is same


def test_belt_log_and_mcap_report_gaps(tmp_path):
    belt = tmp_path / "belt.csv"
    rows = [f"{0.1 * k:.1f},{0.5}" for k in range(50) if k not in (20, 21, 22)]
    belt.write_text("time_s,belt_speed_mps\n" + "\n".join(rows) + "\n", encoding="utf-8")
    assert read_treadmill_csv(belt).info["warnings"] == [
        "3 missing samples between 1.90 and 2.30 s"
    ]
    ins = read_moticon(DATA / "230927_102114.txt")
    streams = read_mcap(write_mcap(tmp_path / "x.mcap", insoles=ins))
    warnings = streams["insoles"].info["warnings"]
    assert "1 missing sample between 16.43 and 16.45 s" in warnings
    assert any(w.startswith("left insole empty on") for w in warnings)
