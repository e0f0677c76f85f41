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
