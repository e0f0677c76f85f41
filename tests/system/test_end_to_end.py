"""End to end: ``jumplab study`` on the committed sample study.

One module-scoped run (about a minute) checked several ways: the study PDF has content on every
page, the inputs are untouched, a second run does no work, and changing one parameter of the
domain stage reruns only the stages downstream of it.
"""

import re
import shutil

import pytest
from click.testing import CliRunner

from cli.main import cli
from tests.common import SAMPLE, invoke, stage_dir, tree_hashes

pytestmark = pytest.mark.slow


def _statuses(output: str) -> dict[str, str]:
    """``unit/stage -> status`` from the progress lines of ``jumplab study``."""
    found = {}
    for line in output.splitlines():
        unit, sep, rest = line.partition(": ")
        if not sep or "/" not in unit and unit != "study":
            continue
        for part in rest.split(", "):
            m = re.fullmatch(r"(\w+) (ran|cached|skipped|failed)", part.strip())
            if m:
                found[f"{unit}/{m.group(1)}"] = m.group(2)
    return found


@pytest.fixture(scope="module")
def study_run(tmp_path_factory):
    base = tmp_path_factory.mktemp("e2e")
    data = base / "data"
    shutil.copytree(SAMPLE, data)
    before = tree_hashes(data)
    out = base / "out"
    res = invoke("study", str(data / "study.toml"), "--out", str(out))
    return data, out, before, res


def test_study_runs_and_report_has_content(study_run):
    from pypdf import PdfReader

    data, out, _, res = study_run
    assert res.exit_code == 0, res.output
    pdf = stage_dir(out / "study", "report") / "study_report.pdf"
    assert f"study report: {pdf}" in res.output
    pages = PdfReader(pdf).pages
    assert len(pages) >= 4
    for page in pages:
        assert len(page.extract_text().strip()) > 20
    session_pdf = stage_dir(out / "S1" / "vertical", "report_session") / "report.pdf"
    assert len(PdfReader(session_pdf).pages) >= 3
    assert (stage_dir(out / "S1" / "forward_none", "landings") / "landings.csv").is_file()
    assert (stage_dir(out / "study", "stiffness") / "stiffness.csv").is_file()


def test_inputs_untouched(study_run):
    data, _, before, _ = study_run
    assert tree_hashes(data) == before


def test_second_run_is_all_cached(study_run):
    data, out, _, _ = study_run
    res = invoke("study", str(data / "study.toml"), "--out", str(out))
    assert res.exit_code == 0, res.output
    statuses = _statuses(res.output)
    assert statuses and "ran" not in statuses.values(), statuses


def test_domain_parameter_reruns_only_downstream(study_run):
    data, out, _, _ = study_run
    toml = data / "study.toml"
    original = toml.read_text()
    toml.write_text(original + "\n[parameters.domain]\ngrid_n = 41\n")
    try:
        res = invoke("study", str(toml), "--out", str(out))
    finally:
        toml.write_text(original)
    assert res.exit_code == 0, res.output
    ran = {k for k, v in _statuses(res.output).items() if v == "ran"}
    assert ran == {"study/domain", "study/classify", "study/report"}, ran


def test_only_one_stage_with_the_rest_cached(study_run):
    data, out, _, _ = study_run
    toml = str(data / "study.toml")
    res = invoke("study", toml, "--out", str(out))  # every stage up to date
    assert res.exit_code == 0, res.output
    res = CliRunner().invoke(
        cli, ["study", toml, "--out", str(out), "--only", "classify", "--force"]
    )
    assert res.exit_code == 0, res.output
    ran = {k for k, v in _statuses(res.output).items() if v == "ran"}
    assert ran == {"study/classify"}, res.output
    fresh = out.parent / "fresh_out"
    res = invoke("study", toml, "--out", str(fresh), "--only", "classify")
    assert res.exit_code == 2 and "run without --only first" in res.output


def test_every_stored_result_is_its_stages_dataclass(study_run):
    from pipeline.engine.chain import stored_results
    from pipeline.stages import SESSION_STAGES, STUDY_STAGES

    _, out, _, res = study_run
    assert res.exit_code == 0, res.output
    units = [(out / "S1" / "vertical", SESSION_STAGES), (out / "study", STUDY_STAGES)]
    for unit_dir, stages in units:
        results = stored_results(unit_dir, stages)
        assert set(results) == {s.name for s in stages}, unit_dir
        for s in stages:
            assert type(results[s.name]) is s.result, s.name


def test_torque_figure_and_tables_agree_on_every_n(study_run):
    """The study PDF's torque figures are drawn from the landings the tables count."""
    from pipeline.engine.chain import stored_results
    from pipeline.stages import SESSION_STAGES, STUDY_STAGES
    from pipeline.torque_compare import compared_curves

    data, out, _, res = study_run
    assert res.exit_code == 0, res.output
    torques = stored_results(out / "study", STUDY_STAGES)["torques"]
    curves = [
        c
        for folder in sorted(out.glob("S*/*"))
        if (r := stored_results(folder, SESSION_STAGES).get("torque")) is not None
        for c in r.curves
    ]
    shown = compared_curves(curves, torques.landings)
    counts = torques.exclusions[torques.exclusions["reason"] == "compared"]
    per_condition = {c: sum(x.info["condition"] == c for x in shown) for c in counts["condition"]}
    assert per_condition == dict(zip(counts["condition"], counts["n_landings"], strict=True))
    assert set(torques.comparison["n_landings"]) == {len(shown)}
    assert all(x.info["type"] == "forward" for x in shown)  # no vertical landing in "none"
