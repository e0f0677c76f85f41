"""Azure Kinect JSON reader/writer: layout, units, variants, subject choice, errors."""

from __future__ import annotations

import gzip
import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from pipeline.errors import JumplabError
from pipeline.io import kinect
from pipeline.io.channels import BONE_LIST, JOINT_NAMES
from pipeline.io.kinect import read_kinect_json
from pipeline.io.kinect_write import SDK_VERSION, dumps_nlohmann, write_kinect_json
from tests.common import DATA

T0_US = 1_255_677
DT_US = 33_333


def skeleton_mm(pelvis_mm, rng=None) -> list[list[float]]:
    """32 joints around a pelvis position (mm), a rough standing shape."""
    offsets = np.array([[0.0, -30.0 * j, 5.0 * (j % 3)] for j in range(32)])
    pos = np.asarray(pelvis_mm, dtype=float) + offsets
    if rng is not None:
        pos = pos + rng.normal(0, 2.0, pos.shape)
    return pos.tolist()


def body(body_id: int, pelvis_mm, rng=None) -> dict:
    return {
        "body_id": body_id,
        "joint_orientations": [[1.0, 0.0, 0.0, 0.0]] * 32,
        "joint_positions": skeleton_mm(pelvis_mm, rng),
    }


def frame(i: int, bodies: list[dict]) -> dict:
    return {
        "bodies": bodies,
        "frame_id": i,
        "num_bodies": len(bodies),
        "timestamp_usec": T0_US + DT_US * i,
    }


def sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


# -- constants ---------------------------------------------------------------------------------
def test_joint_and_bone_tables():
    assert len(JOINT_NAMES) == 32 and len(set(JOINT_NAMES)) == 32
    assert JOINT_NAMES[0] == "PELVIS" and JOINT_NAMES[19] == "KNEE_LEFT"
    assert JOINT_NAMES[31] == "EAR_RIGHT"
    assert len(BONE_LIST) == 31
    # the SDK pairs form a tree over the 32 joints rooted at SPINE_CHEST (each child once)
    children = [c for _, c in BONE_LIST]
    parents = {p for p, _ in BONE_LIST}
    assert len(set(children)) == 31 and set(children) | {"SPINE_CHEST"} == set(JOINT_NAMES)
    assert parents <= set(JOINT_NAMES)
    # left/right symmetric: mirroring the left bones gives the right bones
    left = {(p, c) for p, c in BONE_LIST if "LEFT" in p + c}
    right = {(p, c) for p, c in BONE_LIST if "RIGHT" in p + c}
    assert {(p.replace("LEFT", "RIGHT"), c.replace("LEFT", "RIGHT")) for p, c in left} == right
    assert len(left) == len(right) == 13


# -- writer ------------------------------------------------------------------------------------
def test_writer_layout_is_nlohmann_dump4(tmp_path):
    rng = np.random.default_rng(1)
    frames = [frame(0, [body(1, [0, 0, 2500], rng)]), frame(1, [])]
    path = write_kinect_json(tmp_path / "k.json", frames, extra={"floor": {"valid": False}})
    text = path.read_text()
    doc = json.loads(text)
    # Python's json with sorted keys, 4-space indent and ": " prints the same layout
    assert text == json.dumps(doc, indent=4, sort_keys=True, ensure_ascii=False) + "\n"
    assert text.startswith('{\n    "bone_list": [\n        [\n            "SPINE_CHEST",\n')
    assert doc["joint_names"] == list(JOINT_NAMES)
    assert [tuple(b) for b in doc["bone_list"]] == list(BONE_LIST)
    assert doc["frames"][1]["bodies"] == [] and '"bodies": [],' in text


def test_nlohmann_number_printing():
    # nlohmann prints integral doubles with ".0", exponents with sign and two digits,
    # switches to exponent form below 1e-4 and from 1e15 on; ints stay ints; NaN is null.
    text = dumps_nlohmann([1.0, 1e15, 123456789012345.0, 1e-05, 0.0001, -0.0, 2, float("nan")])
    assert [s.strip().rstrip(",") for s in text.splitlines()[1:-1]] == [
        "1.0",
        "1e+15",
        "123456789012345.0",
        "1e-05",
        "0.0001",
        "-0.0",
        "2",
        "null",
    ]


def test_gzip_is_deterministic_and_reads_back(tmp_path):
    frames = [frame(i, [body(1, [0, -200, 2500 + i])]) for i in range(5)]
    (tmp_path / "again").mkdir()
    a = write_kinect_json(tmp_path / "k.json.gz", frames)
    b = write_kinect_json(tmp_path / "again" / "k.json.gz", frames)
    plain = write_kinect_json(tmp_path / "k.json", frames)
    assert a.read_bytes()[:2] == b"\x1f\x8b"
    assert a.read_bytes() == b.read_bytes()
    assert gzip.decompress(a.read_bytes()) == plain.read_bytes()
    assert a.read_bytes()[4:8] == b"\x00\x00\x00\x00"  # gzip mtime 0
    ts_gz, ts = read_kinect_json(a), read_kinect_json(plain)
    np.testing.assert_array_equal(ts_gz["PELVIS"], ts["PELVIS"])
    # detection by magic bytes, not by extension
    renamed = tmp_path / "renamed.json"
    renamed.write_bytes(a.read_bytes())
    np.testing.assert_array_equal(read_kinect_json(renamed)["KNEE_LEFT"], ts["KNEE_LEFT"])


def test_round_trip_units_time_and_empty_frames(tmp_path):
    """Frames without a body or IMU sample are counted, not kept as rows; the first and last
    frames are kept whatever they hold (they bound the record); an IMU sample keeps its frame."""
    rng = np.random.default_rng(2)
    empty = (0, 3, 4, 6, 9)
    frames = [
        frame(i, [] if i in empty else [body(7, [10.0, -150.0, 2400.0], rng)]) for i in range(10)
    ]
    frames[6]["imu"] = {"acc_sample": [-9.8, 0.0, 0.5], "gyro_sample": [0.0, 0.1, 0.0]}
    path = write_kinect_json(tmp_path / "k.json", frames)
    ts = read_kinect_json(path)
    rows = [0, 1, 2, 5, 6, 7, 8, 9]
    assert len(ts) == 8 and ts["frame_id"].tolist() == rows
    np.testing.assert_allclose(ts.time, (T0_US + DT_US * np.array(rows)) * 1e-6)
    for j, name in enumerate(JOINT_NAMES):
        expect = np.array(
            [
                frames[i]["bodies"][0]["joint_positions"][j]
                if frames[i]["bodies"]
                else [np.nan] * 3
                for i in rows
            ]
        )
        np.testing.assert_allclose(ts[name], expect / 1000.0)
        assert ts.unit(name) == "m"
    assert np.isnan(ts["PELVIS"][0]).all() and np.isnan(ts["joint_orientation"][4]).all()
    assert ts["body_id"].tolist() == [-1, 7, 7, 7, -1, 7, 7, -1]
    assert (ts["joint_confidence"][7] == -1).all()
    assert ts["joint_orientation"].shape == (8, 32, 4)
    np.testing.assert_allclose(ts["imu_acc_mps2"][4], [-9.8, 0.0, 0.5])
    assert np.isnan(ts["imu_acc_mps2"][[0, 1, 2, 3, 5, 6, 7]]).all()
    assert ts.info["frames"] == 10 and ts.info["frames_without_body"] == 5
    assert ts.info["body_ids"] == [7] and ts.info["chosen_body_id"] == 7
    assert ts.info["frame_id_gaps"] == 0 and ts.info["warnings"] == []


def test_compact_and_pretty_give_the_same_series(tmp_path):
    """The fast path (regular pretty layout) and the general parser agree."""
    rng = np.random.default_rng(3)
    frames = [frame(i, [body(1, [0, -100, 2500], rng)] if i % 4 else []) for i in range(12)]
    pretty = write_kinect_json(tmp_path / "p.json", frames)
    compact = tmp_path / "c.json"
    compact.write_text(json.dumps(json.loads(pretty.read_text())))
    a, b = read_kinect_json(pretty), read_kinect_json(compact)
    for name in a.channels:
        np.testing.assert_array_equal(a[name], b[name])
    assert a.info == {**b.info, "source": a.info["source"]}


# -- variants ----------------------------------------------------------------------------------
def test_official_variants_fixture():
    path = DATA / "kinect_variants.json"
    raw = json.loads(path.read_text())
    ts = read_kinect_json(path)
    assert ts.info["joint_names"][1] == "SPINE_NAVEL"  # the file says SPINE_NAVAL
    assert "SPINE_NAVEL" in ts
    j = raw["joint_names"].index("KNEE_LEFT")
    np.testing.assert_allclose(
        ts["KNEE_LEFT"][2], np.array(raw["frames"][2]["bodies"][0]["joint_positions"][j]) / 1000
    )
    assert ts["joint_confidence"][0].tolist() == raw["frames"][0]["bodies"][0]["confidence_level"]
    np.testing.assert_allclose(ts["imu_acc_mps2"][1], raw["frames"][1]["imu"][0]["acc_sample"])
    assert np.isnan(ts["imu_gyro_radps"][2]).all()  # that frame has no imu
    assert ts.info["camera_calibration"]["translation"] == [0, 0, 0]
    assert ts.info["frame_id_gaps"] == 1 and any("missing" in w for w in ts.info["warnings"])
    assert ts.info["recording"]["depth_mode"] == "NFOV_UNBINNED"


def test_mocap_studio_fixture():
    path = DATA / "kinect_mocap_studio.json"
    raw = json.loads(path.read_text())
    ts = read_kinect_json(path)
    assert len(ts) == 4 and ts.info["frames_without_body"] == 1  # bodies: [null]
    assert (ts["joint_confidence"][0] == 2).all()  # one int per body
    np.testing.assert_allclose(ts["imu_acc_mps2"][0], [-9.8, 0.0, 0.4])  # nested [[x, y, z]]
    np.testing.assert_allclose(ts.info["floor"]["point_m"], [0.0, 1.2, 2.5])
    # frame 2 holds 64 positions (two bodies, ids lost): the one near the subject is kept
    pos2 = np.array(raw["frames"][2]["bodies"][0]["joint_positions"][:32]) / 1000
    np.testing.assert_allclose(ts["PELVIS"][2], pos2[0])
    assert any("ids lost" in w for w in ts.info["warnings"])


# -- several bodies ----------------------------------------------------------------------------
def test_subject_choice_longest_nearest_and_stitching(tmp_path):
    frames = []
    for i in range(60):
        bodies = []
        # the subject: id 1 for frames 0-29, re-identified as id 5 from frame 31 on (one
        # frame without body in between), moving slowly forward
        z = 2500.0 - 5.0 * i
        if i < 30:
            bodies.append(body(1, [0, -100, z]))
        elif i > 30:
            bodies.append(body(5, [0, -100, z]))
        # a bystander 2 m to the side, present in frames 10-49 (40 frames, more than
        # either of the subject's ids, fewer than the two together)
        if 10 <= i < 50:
            bodies.append(body(2, [2000, -100, 3000]))
        frames.append(frame(i, bodies))
    path = write_kinect_json(tmp_path / "multi.json", frames)
    expected_ids = [1] * 30 + [5] * 29  # frame 30, without the subject, is not a row
    longest = read_kinect_json(path)
    assert longest["body_id"].tolist() == expected_ids  # the stitched track, not the bystander
    assert longest.info["followed_body_ids"] == [1, 5]
    nearest = read_kinect_json(path, subject="nearest", expected_position_m=[0.0, -0.1, 2.4])
    assert nearest.info["chosen_body_id"] == 1
    assert nearest["body_id"].tolist() == expected_ids
    assert nearest["frame_id"][44] == 45
    np.testing.assert_allclose(nearest["PELVIS"][44], [0, -0.1, (2500 - 225) / 1000])
    assert nearest.info["body_ids"] == [1, 2, 5]
    assert any("ignored" in w and "2" in w for w in nearest.info["warnings"])
    with pytest.raises(JumplabError, match="expected_position_m"):
        read_kinect_json(path, subject="nearest")


def test_longest_prefers_the_single_id_seen_longest_when_nothing_is_stitched(tmp_path):
    frames = []
    for i in range(40):
        bodies = [body(7, [2000, -100, 3000])] if i < 25 else []  # 25 frames
        if i >= 20:
            bodies.append(body(4, [0, -100, 2500]))  # 20 frames, overlapping: not stitched
        frames.append(frame(i, bodies))
    ts = read_kinect_json(write_kinect_json(tmp_path / "k.json", frames))
    assert ts.info["chosen_body_id"] == 7
    assert ts.info["followed_body_ids"] == [7]
    assert any("ignored" in w and "4" in w for w in ts.info["warnings"])


def test_far_new_id_is_not_stitched(tmp_path):
    frames = [frame(i, [body(1, [0, -100, 2500])]) for i in range(20)]
    frames += [frame(i, [body(3, [2500, -100, 4000])]) for i in range(20, 25)]
    ts = read_kinect_json(write_kinect_json(tmp_path / "k.json", frames))
    assert ts["body_id"].tolist() == [1] * 20 + [-1]  # the last frame bounds the record
    assert ts.info["frames"] == 25 and ts.info["frames_without_body"] == 5


# -- errors ------------------------------------------------------------------------------------
def good_file(tmp_path: Path, n: int = 4) -> Path:
    return write_kinect_json(
        tmp_path / "good.json", [frame(i, [body(1, [0, -100, 2500])]) for i in range(n)]
    )


def test_truncated_file_names_the_line(tmp_path):
    text = good_file(tmp_path).read_text()
    bad = tmp_path / "trunc.json"
    bad.write_text(text[: len(text) // 2])
    with pytest.raises(JumplabError, match=r"trunc\.json, line \d+: invalid JSON"):
        read_kinect_json(bad)


def test_wrong_joint_count(tmp_path):
    frames = [frame(i, [body(1, [0, -100, 2500])]) for i in range(3)]
    frames[2]["bodies"][0]["joint_positions"] = frames[2]["bodies"][0]["joint_positions"][:25]
    path = write_kinect_json(tmp_path / "k.json", frames)
    with pytest.raises(JumplabError, match=r"frame 2 \(frame_id 2\): expected 32 joint"):
        read_kinect_json(path)


@pytest.mark.parametrize("delta_us, word", [(0, "repeats"), (-5000, "goes back")])
def test_non_monotonic_timestamps(tmp_path, delta_us, word):
    frames = [frame(i, [body(1, [0, -100, 2500])]) for i in range(4)]
    frames[2]["timestamp_usec"] = frames[1]["timestamp_usec"] + delta_us
    path = write_kinect_json(tmp_path / "k.json", frames)
    with pytest.raises(JumplabError, match=rf"frame 2 \(t = [0-9.]+ s\): timestamp_usec {word}"):
        read_kinect_json(path)


def test_positions_in_metres_are_refused(tmp_path):
    frames = [frame(i, [body(1, [0, -100, 2500])]) for i in range(3)]
    for f in frames:
        f["bodies"][0]["joint_positions"] = (
            np.array(f["bodies"][0]["joint_positions"]) / 1000
        ).tolist()
    path = write_kinect_json(tmp_path / "k.json", frames)
    with pytest.raises(JumplabError, match="look like metres"):
        read_kinect_json(path)


def test_bad_paths(tmp_path, monkeypatch):
    with pytest.raises(JumplabError, match="no such file"):
        read_kinect_json(tmp_path / "missing.json")
    with pytest.raises(JumplabError, match="is a folder"):
        read_kinect_json(tmp_path)
    empty = tmp_path / "empty.json"
    empty.write_bytes(b"")
    with pytest.raises(JumplabError, match="empty"):
        read_kinect_json(empty)
    other = tmp_path / "other.json"
    other.write_text('{"hello": 1}')
    with pytest.raises(JumplabError, match='expected a JSON object with "frames"'):
        read_kinect_json(other)
    path = good_file(tmp_path)
    real_open = open

    def deny(file, mode="r", *args, **kwargs):
        if Path(file) == path:
            raise PermissionError(13, "Permission denied")
        return real_open(file, mode, *args, **kwargs)

    monkeypatch.setattr("builtins.open", deny)
    with pytest.raises(JumplabError, match="permission denied"):
        read_kinect_json(path)


def test_input_is_not_modified(tmp_path):
    path = good_file(tmp_path)
    before = sha(path)
    read_kinect_json(path)
    assert sha(path) == before
    assert SDK_VERSION in path.read_text()


def test_joints_are_read_by_the_files_own_names(tmp_path):
    order = list(reversed(JOINT_NAMES))
    pos = [[float(i), 10.0 * i, 2000.0 + i] for i in range(32)]  # row i is joint order[i]
    frames = [{"bodies": [{"body_id": 1, "joint_orientations": [[1.0, 0.0, 0.0, 0.0]] * 32,
                           "joint_positions": pos}],
               "frame_id": 0, "num_bodies": 1, "timestamp_usec": 5}]  # fmt: skip
    ts = read_kinect_json(write_kinect_json(tmp_path / "k.json", frames, joint_names=order))
    assert ts.info["joint_names"] == order
    np.testing.assert_allclose(ts["EAR_RIGHT"][0], np.array(pos[0]) / 1000)
    np.testing.assert_allclose(ts["PELVIS"][0], np.array(pos[31]) / 1000)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"frames": [], "joint_names": order[:25]}))
    with pytest.raises(JumplabError, match="field joint_names: expected 32 joint_names, found 25"):
        read_kinect_json(bad)


def test_bad_value_type_names_the_frame(tmp_path):
    frames = [frame(i, [body(1, [0, -100, 2500])]) for i in range(3)]
    frames[1]["bodies"][0]["body_id"] = "first"
    path = write_kinect_json(tmp_path / "k.json", frames)
    with pytest.raises(JumplabError, match=r"k\.json, frame 1 \(frame_id 1\): unexpected value"):
        read_kinect_json(path)


def test_bad_imu_names_its_own_frame(tmp_path):
    """An error after the frame's bodies were kept names that frame, not the next."""
    frames = [frame(i, [body(1, [0, -100, 2500])]) for i in range(3)]
    frames[1]["imu"] = {"acc_sample": [1.0, 2.0], "gyro_sample": [0.0, 0.0, 0.0]}
    path = write_kinect_json(tmp_path / "k.json", frames)
    with pytest.raises(JumplabError, match=r"k\.json, frame 1 \(frame_id 1\): unexpected value"):
        read_kinect_json(path)


LAYOUTS = {
    "sdk": lambda text: text,
    "sdk-crlf": lambda text: text.replace(b"\n", b"\r\n"),
    "compact": lambda text: json.dumps(json.loads(text)).encode(),
    "tight-frames-first": lambda text: json.dumps(
        dict(sorted(json.loads(text).items(), key=lambda kv: kv[0] != "frames")),
        separators=(",", ":"),
    ).encode(),
    "indent2-bom": lambda text: b"\xef\xbb\xbf" + json.dumps(json.loads(text), indent=2).encode(),
}


@pytest.mark.parametrize("layout", LAYOUTS)
def test_valid_files_are_read_frame_by_frame(tmp_path, monkeypatch, layout):
    """The SDK layout (LF or Windows CRLF) and any other layout of valid JSON never need the
    whole-document parser, and read as the SDK layout does."""
    rng = np.random.default_rng(4)
    frames = [frame(i, [body(1, [0, -100, 2500], rng)] if i % 3 else []) for i in range(9)]
    lf = write_kinect_json(tmp_path / "lf.json", frames)
    path = tmp_path / "file.json"
    path.write_bytes(LAYOUTS[layout](lf.read_bytes()))
    reference = read_kinect_json(lf)

    def whole_document(*args, **kwargs):
        raise AssertionError("fell back to the whole-document parser")

    monkeypatch.setattr(kinect, "_load_document", whole_document)
    ts = read_kinect_json(path)
    for name in reference.channels:
        np.testing.assert_array_equal(ts[name], reference[name])


@pytest.mark.parametrize("layout", ["sdk", "compact"])
def test_a_bad_frame_is_reported_after_the_json_error_of_the_file(tmp_path, layout):
    """Read frame by frame, a file still says first that it is not JSON (here: cut short)."""
    frames = [frame(i, [body(1, [0, -100, 2500])]) for i in range(6)]
    frames[1]["bodies"][0]["joint_positions"].pop()
    text = LAYOUTS[layout](write_kinect_json(tmp_path / "k.json", frames).read_bytes())
    whole, cut = tmp_path / "whole.json", tmp_path / "cut.json"
    whole.write_bytes(text)
    cut.write_bytes(text[:-100])
    with pytest.raises(JumplabError, match=r"frame 1 \(frame_id 1\): expected 32 joint positions"):
        read_kinect_json(whole)
    with pytest.raises(
        JumplabError, match=r"invalid JSON: .* \(the file ends early: truncated\?\)"
    ):
        read_kinect_json(cut)


@pytest.mark.parametrize("layout", ["sdk", "compact"])
def test_deep_nesting_is_a_located_json_error(tmp_path, layout):
    frames = [frame(i, [body(1, [0, -100, 2500])]) for i in range(3)]
    frames[1]["note"] = "DEEP"
    text = LAYOUTS[layout](write_kinect_json(tmp_path / "k.json", frames).read_bytes())
    path = tmp_path / "deep.json"
    path.write_bytes(text.replace(b'"DEEP"', b"[" * 100_000 + b"]" * 100_000))
    with pytest.raises(JumplabError, match=r"deep\.json, line \d+: invalid JSON: depth limit"):
        read_kinect_json(path)


def test_truncated_gzip(tmp_path):
    frames = [frame(i, [body(1, [0, -100, 2500])]) for i in range(20)]
    path = write_kinect_json(tmp_path / "k.json.gz", frames)
    cut = tmp_path / "cut.json.gz"
    cut.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    with pytest.raises(JumplabError, match=r"cut\.json\.gz: the gzip data ends early"):
        read_kinect_json(cut)
