"""The orchestrator: caching by key, parameter-scoped reruns, atomic swaps, locking."""

import json
from pathlib import Path

import pytest

from pipeline.engine.chain import run_stage
from pipeline.engine.declare import Param, Stage, StageSkipped, order_stages, resolve_params
from pipeline.engine.lock import output_lock
from pipeline.errors import JumplabError

CALLS: list[str] = []


def _double(inputs, params, out: Path):
    CALLS.append("double")
    (out / "value.txt").write_text(str(inputs["x"] * params["factor"]))
    return inputs["x"] * params["factor"]


def _skip(inputs, params, out):
    raise StageSkipped("no insole file")


def _boom(inputs, params, out):
    (out / "partial.txt").write_text("half")
    raise RuntimeError("killed mid-stage")


DOUBLE = Stage(1, "double", "session", _double, params={"factor": Param(2, "multiplier")})


def test_cached_second_run_and_rerun_on_param_change(tmp_path):
    CALLS.clear()
    a = run_stage(DOUBLE, tmp_path, "s", {"x": 3}, {"factor": 2}, {"raw": "h1"})
    b = run_stage(DOUBLE, tmp_path, "s", {"x": 3}, {"factor": 2}, {"raw": "h1"})
    assert (a.status, b.status) == ("ran", "cached")
    assert a.result == b.result == 6 and CALLS == ["double"]
    c = run_stage(DOUBLE, tmp_path, "s", {"x": 3}, {"factor": 5}, {"raw": "h1"})
    d = run_stage(DOUBLE, tmp_path, "s", {"x": 3}, {"factor": 5}, {"raw": "h2"})
    assert (c.status, c.result, d.status) == ("ran", 15, "ran")
    prov = json.loads((tmp_path / "01_double" / "provenance.json").read_text())
    assert prov["params"] == {"factor": 5} and prov["upstream"] == {"raw": "h2"}
    assert "numpy" in prov["versions"]


def test_force_reruns(tmp_path):
    run_stage(DOUBLE, tmp_path, "s", {"x": 1}, {"factor": 2}, {})
    assert run_stage(DOUBLE, tmp_path, "s", {"x": 1}, {"factor": 2}, {}, force=True).status == "ran"


def test_failed_stage_keeps_previous_outputs(tmp_path):
    run_stage(DOUBLE, tmp_path, "s", {"x": 4}, {"factor": 2}, {})
    broken = Stage(1, "double", "session", _boom, params=DOUBLE.params)
    with pytest.raises(RuntimeError):
        run_stage(broken, tmp_path, "s", {"x": 4}, {"factor": 3}, {})
    folder = tmp_path / "01_double"
    assert (folder / "value.txt").read_text() == "8"
    assert not (folder / "partial.txt").exists()
    assert [p.name for p in tmp_path.iterdir()] == ["01_double"]


def test_interrupted_swap_is_recovered(tmp_path):
    run_stage(DOUBLE, tmp_path, "s", {"x": 4}, {"factor": 2}, {})
    folder = tmp_path / "01_double"
    folder.rename(tmp_path / "01_double.old")  # killed between the two renames
    out = run_stage(DOUBLE, tmp_path, "s", {"x": 4}, {"factor": 2}, {})
    assert out.status == "cached" and (folder / "value.txt").read_text() == "8"


def test_skipped_stage_reports_reason(tmp_path):
    out = run_stage(Stage(2, "skip", "session", _skip), tmp_path, "s", {}, {}, {})
    assert out.status == "skipped" and out.reason == "no insole file"
    assert not (tmp_path / "02_skip").exists()


def test_resolve_params_rejects_unknown_names():
    assert resolve_params([DOUBLE], {"double": {"factor": 7}}) == {"double": {"factor": 7}}
    with pytest.raises(JumplabError, match="no parameter 'fator'"):
        resolve_params([DOUBLE], {"double": {"fator": 7}})
    with pytest.raises(JumplabError, match="unknown stage"):
        resolve_params([DOUBLE], {"nope": {}})


def test_order_checks_needs():
    late = Stage(0, "late", "session", _double, needs=("double",))
    with pytest.raises(ValueError, match="needs"):
        order_stages([DOUBLE, late])


def test_second_concurrent_run_is_refused(tmp_path):
    with output_lock(tmp_path):
        with pytest.raises(JumplabError, match="another jumplab run"):
            with output_lock(tmp_path):
                pass
    with output_lock(tmp_path):  # released afterwards
        pass


def test_cached_only_loads_or_refuses(tmp_path):
    CALLS.clear()
    with pytest.raises(JumplabError, match="no up-to-date output for s: it has not run here"):
        run_stage(DOUBLE, tmp_path, "s", {"x": 2}, {"factor": 2}, {}, cached_only=True)
    assert CALLS == [] and not (tmp_path / "01_double").exists()
    run_stage(DOUBLE, tmp_path, "s", {"x": 2}, {"factor": 2}, {})
    out = run_stage(DOUBLE, tmp_path, "s", {}, {"factor": 2}, {}, cached_only=True, force=True)
    assert (out.status, out.result, CALLS) == ("cached", 4, ["double"])
    # a changed parameter makes the cached result stale, and the message says so
    with pytest.raises(JumplabError, match="made with other inputs, parameters or code"):
        run_stage(DOUBLE, tmp_path, "s", {}, {"factor": 3}, {}, cached_only=True)


def test_code_version_covers_the_schemas(tmp_path, monkeypatch):
    import shutil

    import pipeline
    from pipeline.engine import cache

    schemas = tmp_path / "schemas"
    shutil.copytree(pipeline.SCHEMA_DIR, schemas)
    monkeypatch.setattr(pipeline, "SCHEMA_DIR", schemas)
    cache.code_version.cache_clear()
    try:
        before = cache.code_version()
        doc = schemas / "session.schema.json"
        doc.write_text(doc.read_text().replace('"description"', '"description" ', 1))
        cache.code_version.cache_clear()
        assert cache.code_version() != before
    finally:
        cache.code_version.cache_clear()


# -- a chain of stages that do not all need each other -----------------------------------------
MEET_S = 120.0  # how long a stage of a pair waits for the other to start (only without workers)


def _root(inputs, params, out):
    return 1


def _meet(inputs, params, out, me, other):
    """Start, then wait until ``other`` has started too: only concurrent stages both finish."""
    import time

    folder = Path(params["meet"])
    (folder / me).touch()
    deadline = time.monotonic() + MEET_S
    while not (folder / other).exists():
        if time.monotonic() > deadline:
            raise JumplabError(f"{other} never started while {me} ran")
        time.sleep(0.01)
    return f"{me} {inputs['root']}"


def _left(inputs, params, out):
    return _meet(inputs, params, out, "left", "right")


def _right(inputs, params, out):
    return _meet(inputs, params, out, "right", "left")


def _broken(inputs, params, out):
    raise JumplabError("bad input")


def _sink(inputs, params, out):
    return (sorted(k for k in inputs if k in ("left", "right", "broken")), inputs["skipped"])


MEET = {"meet": Param("", "folder where the pair meets")}
DAG = [
    Stage(1, "root", "study", _root),
    Stage(2, "left", "study", _left, needs=("root",), params=MEET),
    Stage(3, "right", "study", _right, needs=("root",), params=MEET),
    Stage(4, "broken", "study", _broken, needs=("root",)),
    Stage(5, "orphan", "study", _root, needs=("broken",)),
    Stage(6, "sink", "study", _sink, wants=("left", "right", "broken", "orphan")),
]


def test_stages_that_do_not_need_each_other_run_at_once_in_workers(tmp_path):
    from pipeline.engine.backends import workers
    from pipeline.engine.chain import run_chain

    params = {s.name: {"meet": str(tmp_path)} if s.params else {} for s in DAG}
    seen = []
    with workers(jobs=2) as executor:
        done = run_chain(
            DAG, tmp_path / "out", "study", {}, {}, params, progress=seen.append, executor=executor
        )
    by_name = {o.stage: o for o in done.outcomes}
    assert [o.stage for o in done.outcomes] == [s.name for s in DAG]  # in stage order
    assert [o.status for o in done.outcomes] == ["ran", "ran", "ran", "failed", "skipped", "ran"]
    assert (by_name["left"].result, by_name["right"].result) == ("left 1", "right 1")  # they met
    assert by_name["orphan"].reason == "needs broken: it failed"
    skipped = {"broken": "it failed", "orphan": "needs broken: it failed"}
    assert by_name["sink"].result == (["left", "right"], skipped)
    assert done.error == "stage broken: bad input."
    assert sorted(o.stage for o in seen) == sorted(by_name) and seen[-1].stage == "sink"
    assert seen[0].stage == "root"
    # run again in this process: everything that ran is cached, the failed stage fails again
    again = run_chain(DAG, tmp_path / "out", "study", {}, {}, params)
    assert [o.status for o in again.outcomes] == [
        "cached", "cached", "cached", "failed", "skipped", "cached",
    ]  # fmt: skip
