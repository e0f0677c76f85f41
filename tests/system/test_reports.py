"""The reports and the output tree of a small generated study, through the real CLI (issue 17:
progress per study stage, the output index, units in headers, the session and study PDFs, the
sync wording, ``inspect`` of an exported MCAP, ``--only`` printing no report it did not build).

One module-scoped run: one subject, 2 vertical and 4 forward jumps (none and buffer), coarse
domain grids (about a minute).
"""

from __future__ import annotations

import re

import pandas as pd
import pypdf
import pytest

from pipeline.synth.study import write_study
from tests.common import invoke, stage_dir, stage_result

pytestmark = pytest.mark.slow
STUDY_STAGES = ("stiffness", "clusters", "domain", "classify", "control", "torques", "report")


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    root = tmp_path_factory.mktemp("reports")
    data = root / "data"
    write_study(
        data,
        subjects=[1],
        vertical=2,
        forward=4,
        conditions=["none", "buffer"],
        kinect_gzip=False,
        mcap=False,
    )
    with open(data / "study.toml", "a", encoding="utf-8") as fh:
        fh.write("\n[parameters.domain]\ngrid_n = 11\n\n[parameters.control]\ngrid_n = 11\n")
    out = root / "out"
    res = invoke("study", data / "study.toml", "--out", out)
    assert res.exit_code == 0, res.output
    return data, out, res.output


def _pages(pdf):
    reader = pypdf.PdfReader(pdf)
    texts = [p.extract_text() for p in reader.pages]
    images = [len(re.findall(rb"/I\d+\s+Do", p.get_contents().get_data())) for p in reader.pages]
    return texts, images


def _squash(text: str) -> str:
    return re.sub(r"\s+", "", text)


def _page_of(texts, caption: str) -> int:
    """The one page holding the start of ``caption`` (whitespace ignored)."""
    key = _squash(caption)[:40]
    pages = [i for i, t in enumerate(texts) if key in _squash(t)]
    assert len(pages) == 1, (caption, pages)
    return pages[0]


def test_every_study_stage_reports_progress(run):
    _, _, output = run
    for k, stage in enumerate(STUDY_STAGES, start=1):
        assert re.search(rf"^study: {stage} (ran|cached|skipped)\b.*\[{k}/7\]$", output, re.M), (
            stage
        )


def test_output_index_lists_every_table_figure_and_report(run):
    _, out, _ = run
    index = (out / "README.md").read_text(encoding="utf-8")
    files = [p for p in out.rglob("*") if p.suffix in (".csv", ".png", ".pdf")]
    assert len(files) > 20
    for path in files:
        line = next((x for x in index.splitlines() if f"`{path.relative_to(path.parents[1])}`" in x
                     or f"`{path.name}`" in x), None)  # fmt: skip
        assert line is not None, path
        assert re.search(r"` — \w", line), line  # a description follows every file
    reports = index.split("## Reports")[1].split("##")[0]
    assert "study/16_report/study_report.pdf" in reports and reports.count("report.pdf") == 4
    assert "table: Leg stiffness fit per subject and phase" in index


def test_units_in_the_column_names(run):
    _, out, _ = run
    stiffness = pd.read_csv(stage_dir(out / "study", "stiffness") / "stiffness.csv")
    for name in (
        "k1_ci_low_N_per_m",
        "k1_ci_high_N_per_m",
        "k2_ci_low_Nm_per_rad",
        "k2_ci_high_Nm_per_rad",
    ):
        assert name in stiffness.columns
    com = pd.read_csv(stage_dir(out / "S1" / "vertical", "com") / "com.csv")
    assert list(com.columns) == ["time_s", "com_x_m", "com_y_m", "com_z_m", "in_gap"]
    assert set(com["in_gap"].unique()) <= {0, 1}


def test_session_report(run):
    _, out, _ = run
    unit = out / "S1" / "forward_none"
    texts, images = _pages(stage_dir(unit, "report_session") / "report.pdf")
    assert "Summary" in texts[0] and "jumps found" in texts[0] and images[0] == 0
    assert "report date" not in texts[0]
    # the force trace with the detected events and the CoM trace, caption on the figure's page
    (traces,) = stage_result(unit, "report_session").figures
    assert (stage_dir(unit, "report_session") / traces.file).is_file()
    assert images[_page_of(texts, traces.caption)] >= 1
    assert images[_page_of(texts, "Sagittal skeleton, CoM, CoP")] >= 1  # QC thumbnails
    torque_pages = [t for t in texts if "Torque peaks" in t]
    assert torque_pages and not any("part 2" in t for t in texts)
    for text in torque_pages:
        assert "leg" in text.split() and "(N·m)" in text and "peak_knee" not in text
    all_text = " ".join(texts)
    assert "_mps" not in all_text and "touchdown (s)" in " ".join(all_text.split())
    # the sync rows say what was estimated; short sessions have no drift estimate
    clock = stage_result(unit, "sync").clock
    if clock.windows_used < 3:
        assert "not estimated" in all_text and "+0.0 ppm" not in all_text
    assert "event times may be off" not in all_text


def test_study_report_summary_first_and_captions_with_figures(run):
    _, out, _ = run
    texts, images = _pages(stage_dir(out / "study", "report") / "study_report.pdf")
    first = " ".join(texts[0].split())
    for words in ("Summary", "jumps found", "classification accuracy", "Wilson interval",
                  "Table 1, this study", "Table 1 of the paper", "CI low (%)"):  # fmt: skip
        assert words in first, words
    assert images[0] == 0 and "Data quality" in texts[1]
    for stage in ("stiffness", "domain", "classify", "control", "torques"):
        result = stage_result(out / "study", stage)
        for figure in getattr(result, "figures", ()):
            assert images[_page_of(texts, figure.caption)] >= 1, figure.file


def test_inspect_reads_what_export_mcap_writes(run, tmp_path):
    _, out, _ = run
    mcap = tmp_path / "s.mcap"
    assert invoke("export-mcap", out / "S1" / "vertical", "--out", mcap).exit_code == 0
    res = invoke("inspect", mcap)
    assert res.exit_code == 0, res.output
    assert "a processed session (jumplab export-mcap)" in res.output
    for topic in ("/skeleton", "/com", "/grf", "/belt", "/events"):
        assert re.search(rf"channel {topic}: [1-9]\d* messages", res.output), topic


def test_only_a_stage_prints_no_report_it_did_not_build(run):
    data, out, _ = run
    res = invoke("study", data / "study.toml", "--out", out, "--only", "stiffness")
    assert res.exit_code == 0, res.output
    assert "study report:" not in res.output and "session reports" not in res.output
    assert f"outputs: {out}" in res.output
