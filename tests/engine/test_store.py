"""Stored stage results: arrays in .npz once, the rest in a pickle read with a class allowlist;
results read only when a stage needs them; the ingest and align results stored as recipes."""

import os
import pickle
import zipfile

import numpy as np
import pandas as pd
import pytest

from pipeline.engine.chain import run_chain, run_stage
from pipeline.engine.declare import Stage
from pipeline.engine.store import ARRAYS_FILE, RESULT_FILE, read_result, write_result
from pipeline.stages.common import Figure
from pipeline.stages.s07_torque import TorqueResult
from pipeline.timeseries import Event, TimeSeries
from tests.common import SAMPLE


def _holder() -> TorqueResult:
    """A stage result (results are the project's classes): two curves sharing one array."""
    rng = np.random.default_rng(3)
    t = np.arange(500) / 100.0
    shared = rng.standard_normal((500, 3))
    a = TimeSeries(t, {"x_m": shared, "ok": t > 1}, {"x_m": "m"}, [Event(1.5, "touchdown")])
    b = TimeSeries(t, {"x_m": shared})
    table = pd.DataFrame({"jump": [1, 2], "type": ["vertical", "forward"], "h_m": [0.3, np.nan]})
    return TorqueResult([a, b], table, table.iloc[:1], 20.0, (Figure("t.png", "caption"),))


def test_round_trip_is_exact_and_stores_a_shared_array_once(tmp_path):
    before = _holder()
    write_result(tmp_path, before)
    after = read_result(tmp_path)
    a, b = after.curves
    np.testing.assert_array_equal(a["x_m"], before.curves[0]["x_m"])
    assert a.time.tobytes() == before.curves[0].time.tobytes()
    assert a.events == before.curves[0].events and a.units == {"x_m": "m"}
    pd.testing.assert_frame_equal(after.table, before.table)
    pd.testing.assert_frame_equal(after.sensitivity, before.sensitivity)
    assert after.figures == before.figures and after.cutoff_hz == 20.0
    assert a["x_m"] is b["x_m"] and a.time is b.time  # one array, stored and read once
    with zipfile.ZipFile(tmp_path / ARRAYS_FILE) as zf:
        names = zf.namelist()
    assert len(names) <= 8  # time, x_m, ok and the tables' numeric blocks
    assert (tmp_path / RESULT_FILE).stat().st_size < 4000  # no array bytes in the pickle


class _Evil:
    def __reduce__(self):
        return (os.system, ("touch pwned",))


def test_a_result_naming_a_function_is_refused_without_running_it(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    write_result(tmp_path, {"x": _Evil()})
    with pytest.raises(KeyError) as err:
        read_result(tmp_path)
    assert isinstance(err.value.__cause__, pickle.UnpicklingError)
    assert "posix.system" in str(err.value.__cause__) or "os.system" in str(err.value.__cause__)
    assert not (tmp_path / "pwned").exists()


def test_a_truncated_arrays_file_is_a_missing_result(tmp_path):
    write_result(tmp_path, _holder())
    data = (tmp_path / ARRAYS_FILE).read_bytes()
    (tmp_path / ARRAYS_FILE).write_bytes(data[: len(data) // 2])
    with pytest.raises(KeyError):
        read_result(tmp_path)


LOADS: list[str] = []


def _source(inputs, params, out):
    return _holder()


def _sink(inputs, params, out):
    LOADS.append("sink ran")
    return float(inputs["source"].curves[0]["x_m"].sum())


def test_a_cached_chain_reads_no_result_and_a_rerun_reads_only_what_it_needs(tmp_path):
    LOADS.clear()
    source = Stage(1, "source", "session", _source)
    sink = Stage(2, "sink", "session", _sink, needs=("source",))
    first = run_chain([source, sink], tmp_path, "u", {}, {"in": "h"}, {"source": {}, "sink": {}})
    assert [o.status for o in first.outcomes] == ["ran", "ran"]
    second = run_chain([source, sink], tmp_path, "u", {}, {"in": "h"}, {"source": {}, "sink": {}})
    assert [o.status for o in second.outcomes] == ["cached", "cached"]
    assert all(o.loaded is None for o in second.outcomes)  # nothing read
    assert second.result("sink") == first.result("sink")  # read on demand, the same value
    assert LOADS == ["sink ran"]  # the cached chain ran nothing
    # a changed parameter of the sink reruns the sink alone, on the stored source result
    third = run_chain(
        [source, sink], tmp_path, "u", {}, {"in": "h"}, {"source": {}, "sink": {"k": 1}}
    )
    assert [o.status for o in third.outcomes] == ["cached", "ran"]
    assert LOADS == ["sink ran", "sink ran"] and third.result("sink") == first.result("sink")
    # an outcome sent to another process leaves its stored result behind
    sent = pickle.loads(pickle.dumps(first.outcome("source")))
    assert sent.loaded is None and sent.result.curves[0].time.shape == (500,)


def test_ingest_and_align_results_are_stored_as_recipes_and_read_back_equal(tmp_path):
    from pipeline.session import load_session
    from pipeline.stages import defaults
    from pipeline.stages.s01_ingest import IngestResult
    from pipeline.stages.s02_align import run as align_run

    session = load_session(SAMPLE / "S1" / "vertical")
    ingest = IngestResult.of(session)
    (tmp_path / "a").mkdir()
    align = align_run({"ingest": ingest}, defaults("align"), tmp_path / "a")
    lab = align.kinect_lab
    write_result(tmp_path, align)
    stored = sum(p.stat().st_size for p in tmp_path.glob("result.*"))
    assert stored < 20_000  # the parsed recordings are ~4.6 MB: only the folder is stored
    back = read_result(tmp_path)
    assert "session" not in back.ingest.__dict__  # not read until needed
    np.testing.assert_array_equal(back.frame.rotation, align.frame.rotation)
    assert set(back.kinect_lab.channels) == set(lab.channels)
    for name in lab.channels:
        np.testing.assert_array_equal(back.kinect_lab[name], lab[name])
    np.testing.assert_array_equal(back.ingest.session.insoles.time, session.insoles.time)


def test_a_truncated_cached_result_makes_its_stage_run_again(tmp_path):
    source = Stage(1, "source", "session", _source)
    first = run_stage(source, tmp_path, "u", {}, {}, {"in": "h"})
    arrays = first.folder / ARRAYS_FILE
    data = arrays.read_bytes()
    assert run_stage(source, tmp_path, "u", {}, {}, {"in": "h"}).status == "cached"
    arrays.write_bytes(data[:-100])
    again = run_stage(source, tmp_path, "u", {}, {}, {"in": "h"})
    assert again.status == "ran" and again.result.curves[0].time.shape == (500,)
    assert read_result(again.folder).curves[0].time.shape == (500,)
