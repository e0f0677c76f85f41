"""PDF report: page plan, content of every page, rounding, byte-stable output."""

from __future__ import annotations

import re

import numpy as np
import pandas as pd
import pypdf
import pytest

from pipeline import __version__
from pipeline.io.atomic import save_figure
from pipeline.report.pdf import TEXT_CELL_CHARS, Section, build_report, format_value, header


def _figure(width_in: float, height_in: float, label: str):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, height_in))
    ax = fig.add_subplot()
    t = np.linspace(0.0, 2.0, 200)
    ax.plot(t, np.sin(2 * np.pi * t))
    ax.set_title(label)
    return fig


def _inputs(tmp_path):
    tall_png = save_figure(tmp_path / "tall.png", _figure(5.0, 7.0, "tall"))
    wide = _figure(8.0, 4.0, "wide")
    rng = np.random.default_rng(3)
    landings = pd.DataFrame(
        {
            "subject": ["S1"] * 90,
            "jump": np.arange(1, 91),
            "leg": ["left", "right", "both"] * 30,
            **{f"q{i}_m": rng.normal(0.0, 0.1, 90) for i in range(10)},
            "k2_ci_low_Nm_per_rad": rng.normal(4000.0, 10.0, 90),
        }
    )
    landings.loc[0, "q0_m"] = 0.12345
    small = pd.DataFrame({"phase": ["eccentric", "concentric"], "k1_N_per_m": [25432.6, 30010.2]})
    sections = [
        Section(
            "Landings",
            figures=[(wide, "Figure A: CoM trajectories of cluster 1.")],
            tables=[("Landing conditions", landings, "Table 1: landing conditions.")],
        ),
        Section(
            "Stiffness",
            figures=[(tall_png, "Figure C: stiffness fit.")],
            tables=[("Stiffness", small, "Table 2: stiffness per phase.")],
            new_page=True,
        ),
        Section(
            "QC", thumbnails=[(tall_png, "jump 1"), (tall_png, "jump 2")], thumbnail_caption="QC."
        ),
    ]
    quality = {
        "Kinect": {"frames without body": "12 (0.4 %)", "frame tilt (deg)": 1.23456},
        "Sync": {"offset (s)": 0.112, "confidence": 0.93},
        "Skipped stages": {"torque": "no insole file"},
    }
    cover = {"study": "demo study", "subject": "S1", "session": "forward_buffer", "date": "2026"}
    summary = Section("Summary", rows=[("jumps found", "12")], tables=[("Small", small, "cap S")])
    return dict(
        title="Session S1",
        cover=cover,
        quality=quality,
        summary=summary,
        sections=sections,
    )


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("report")
    inputs = _inputs(tmp)
    first = build_report(tmp / "a.pdf", **inputs)
    second = build_report(tmp / "b.pdf", **inputs)
    return tmp, first, second


def _pages(path):
    reader = pypdf.PdfReader(path)
    texts = [page.extract_text() for page in reader.pages]
    drawn = [len(re.findall(rb"/I\d+\s+Do", p.get_contents().get_data())) for p in reader.pages]
    return texts, drawn


def test_page_plan_summary_first_and_captions_with_their_figures(built):
    _, path, _ = built
    texts, drawn = _pages(path)
    n = len(texts)
    for i, text in enumerate(texts, start=1):
        assert f"Session S1 — page {i} of {n}" in text
    # page 1: the summary page, nothing else (no image, no data quality)
    assert "demo study" in texts[0] and "forward_buffer" in texts[0] and "Summary" in texts[0]
    assert f"jumplab {__version__}" in texts[0] and "jumps found" in texts[0]
    assert "cap S" in texts[0] and "Data quality" not in texts[0] and drawn[0] == 0
    assert "Data quality" in texts[1] and "no insole file" in texts[1] and "1.235" in texts[1]
    # every caption is on the page of its image, and the images are where their sections are
    for caption in ("Figure A", "Figure C", "QC. Tiles"):
        (page,) = [i for i, t in enumerate(texts) if caption in t]
        assert drawn[page] >= 1, caption
    assert sum(drawn) == 3  # two figures and one tiled picture of both thumbnails
    # the long table is split between rows only: every part has every column and its header
    parts = [t for t in texts if "Landing conditions" in t]
    assert len(parts) >= 2 and "(continued)" in parts[1] and "landing conditions." in parts[0]
    for part in parts:
        assert "q9 (m)" in part and "leg" in part and "k2 CI low" in part and "(N·m/rad)" in part
        assert "q0_m" not in part  # human headers, not snake_case names
    assert "0.123" in parts[0] and "0.12345" not in parts[0]
    table_rows = " ".join(parts).split()
    assert table_rows.count("both") == 30  # every row once, none lost at the page breaks
    (stiff,) = [t for t in texts if "stiffness per phase." in t]
    assert "25433" in stiff and "concentric" in stiff


def test_output_is_byte_stable_and_has_no_creation_date(built):
    tmp, first, second = built
    assert first.read_bytes() == second.read_bytes()
    meta = pypdf.PdfReader(first).metadata
    assert "/CreationDate" not in meta and "/ModDate" not in meta
    assert meta["/Producer"] == "jumplab"
    assert not list(tmp.glob(".*.tmp")), "temporary files left behind"


def test_long_quality_section_continues_on_more_pages(tmp_path):
    rows = {f"check {i}": i * 0.5 for i in range(100)}
    path = build_report(tmp_path / "q.pdf", title="Q", cover={}, quality={"Many": rows})
    texts = [page.extract_text() for page in pypdf.PdfReader(path).pages]
    assert len(texts) == 3  # summary page + 100 rows over 2 pages
    assert "check 99" in texts[2] and "check 0" in texts[1] and "check 99" not in texts[1]
    assert "Many (continued)" in texts[2]


def test_missing_figure_file_is_a_clear_error(tmp_path):
    from pipeline.errors import JumplabError

    with pytest.raises(JumplabError, match="figure file not found"):
        build_report(
            tmp_path / "x.pdf",
            title="X",
            cover={},
            quality={},
            sections=[Section("S", figures=[(tmp_path / "nope.png", "c")])],
        )
    assert not (tmp_path / "x.pdf").exists()


@pytest.mark.parametrize(
    ("column", "lines"),
    [
        ("k2_ci_low_Nm_per_rad", ["k2 CI low", "(N·m/rad)"]),
        ("touchdown_s", ["touchdown", "(s)"]),
        ("r2", ["R²"]),
        ("vx0_mps", ["vx0 (m/s)"]),
        ("observed_stable", ["observed", "stable"]),
        ("effect_pct", ["effect (%)"]),
        ("s", ["s"]),
    ],
)
def test_headers_are_words_with_units(column, lines):
    assert header(column) == lines


@pytest.mark.parametrize(
    ("column", "value", "text"),
    [
        ("x0_m", 0.12345, "0.123"),
        ("touchdown_s", 12.34567, "12.346"),
        ("vx0_mps", -0.456, "-0.46"),
        ("peak_landing_force_N", 1234.56, "1235"),
        ("peak_knee_Nm", 230.04, "230.0"),
        ("knee_impulse_Nms", 12.345, "12.35"),
        ("k1_N_per_m", 25432.6, "25433"),
        ("k2_Nm_per_rad", 4321.4, "4321"),
        ("knee_angle_td_deg", 151.26, "151.3"),
        ("r2", 0.98765, "0.988"),
        ("accuracy", 0.93, "0.930"),
        ("jump", np.int64(7), "7"),
        ("stable", True, "yes"),
        ("x0_m", float("nan"), "–"),
        ("belt_speed_td_mps", -0.001, "0.00"),
        ("something", 1234567.0, "1.235e+06"),
    ],
)
def test_format_value_rounds_by_unit(column, value, text):
    assert format_value(column, value) == text


def test_long_text_cells_are_shortened():
    text = format_value("evidence", "left foot stepped 0.21 m forward at 0.45 s after touchdown")
    assert len(text) == TEXT_CELL_CHARS and text.endswith("…")


def test_a_constant_long_text_column_goes_to_the_caption(tmp_path):
    method = "linear mixed model (statsmodels MixedLM, REML): peak ~ law + x0 + vx0 + vy0"
    frame = pd.DataFrame(
        {"joint": ["knee", "ankle"], "effect_pct": [-19.7, -11.4], "method": method}
    )
    path = build_report(
        tmp_path / "m.pdf",
        title="M",
        cover={},
        quality={},
        sections=[Section("S", tables=[("Effects", frame, "Effect of the law.")])],
    )
    text = " ".join(pypdf.PdfReader(path).pages[1].extract_text().split())
    assert f"Effect of the law. method: {method}." in text
    assert text.count("statsmodels") == 1 and "effect (%)" in text


def test_quality_sections_from_stage_summaries(tmp_path):
    from pipeline.events import RejectedFlight
    from pipeline.report.quality import quality_sections

    sections = quality_sections(
        kinect={
            "frames": 3000,
            "frames_without_body": 12,
            "frame_id_gaps": 3,
            "body_ids": [1, 4],
            "chosen_body_id": 1,
            "warnings": ["two bodies in frames 10-20"],
        },
        com={"missing_share": 0.004, "low_confidence_share": 0.25, "longest_gap_s": 0.1},
        lab_frame={"method": "imu", "tilt_residual_deg": 1.234, "foot_height_m": 0.052},
        sync={"offset_s": 0.1123, "drift": 0.0, "confidence": 0.93, "method": "ncc"},
        skipped={"torque": "no insole file"},
        jump_detection={
            "jumps": [None] * 19,
            "rejected": [RejectedFlight(12.3456 + k, 0.062, "too short") for k in range(12)],
        },
    )
    jumps = sections["Jump detection"]
    assert jumps["jumps found"] == "19" and jumps["low-force intervals not counted"] == "12"
    assert jumps["not counted at 12.35 s"] == "62 ms, too short"
    assert jumps["not counted at 21.35 s"] == "62 ms, too short"  # the 10th
    assert "not counted at 22.35 s" not in jumps
    assert jumps["not counted, further"].startswith("2 ")
    assert sections["Kinect body tracking"]["frames without a body"] == "12 (0.4 %)"
    assert sections["Kinect body tracking"]["body ids seen"] == "1, 4 (chosen: 1)"
    assert sections["Kinect body tracking"]["warning 1"] == "two bodies in frames 10-20"
    assert sections["Skeleton and CoM"]["low-confidence joints"] == "25.0 %"
    assert sections["Skeleton and CoM"]["longest gap"] == "0.100 s"
    assert sections["Lab frame"]["standing tilt"].startswith("1.23° between the lab's up")
    assert sections["Lab frame"]["foot height above the floor"] == "52 mm"
    clock = sections["Clock synchronisation"]
    assert clock["insole clock offset"] == "+0.1123 s"
    assert clock["insole clock drift"].startswith("not estimated")  # no windows_used given
    assert sections["Skipped stages"] == {"torque": "no insole file"}
    assert quality_sections() == {"Skipped stages": {"none": "every stage ran"}}
    path = build_report(tmp_path / "q.pdf", title="Q", cover={}, quality=sections)
    text = pypdf.PdfReader(path).pages[1].extract_text()
    assert "Clock synchronisation" in text and "not estimated" in text


def test_sync_rows_say_what_was_estimated():
    from pipeline.report.quality import sync_rows

    measured = sync_rows({"drift": 1.7e-5, "windows_used": 5, "method": "xcorr+drift"})
    assert measured["insole clock drift"] == "+17.0 ppm from 5 windows"
    ambiguous = sync_rows(
        {"confidence": 0.04, "peak_correlation": 0.91, "second_correlation": 0.87}
    )
    assert ambiguous["confidence"].startswith("0.04 (correlation 0.91 at the offset, 0.87")
    assert "not of the offset's error" in ambiguous["confidence"]


def test_empty_table_says_so(tmp_path):
    empty = pd.DataFrame({"subject": pd.Series([], dtype=str), "x0_m": pd.Series([], dtype=float)})
    path = build_report(
        tmp_path / "e.pdf",
        title="E",
        cover={},
        quality={},
        sections=[Section("S", tables=[("Nothing", empty, "cap")])],
    )
    reader = pypdf.PdfReader(path)
    assert len(reader.pages) == 2  # summary page; data quality, then the section, on page 2
    assert "(no rows)" in reader.pages[1].extract_text()
