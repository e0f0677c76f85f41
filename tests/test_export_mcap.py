"""MCAP export for Foxglove: channels, schemas, counts, decoded values, CLI."""

from __future__ import annotations

import json

import jsonschema
import numpy as np
import pytest
from click.testing import CliRunner
from mcap.reader import make_reader

from cli.main import cli
from pipeline.body import BodyModel
from pipeline.engine.store import write_result
from pipeline.events import Jump
from pipeline.export_mcap import TOPICS, export_session_mcap, load_session_outputs
from pipeline.session import load_session
from pipeline.stages import BY_NAME
from pipeline.stages.s01_ingest import IngestResult
from pipeline.stages.s03_com import ComResult
from pipeline.stages.s04_sync import SyncResult
from pipeline.stages.s05_events import EventsResult
from pipeline.sync import ClockSync
from pipeline.timeseries import Event, TimeSeries
from tests.common import SAMPLE

BONES = [
    ("PELVIS", "HIP_LEFT"),
    ("HIP_LEFT", "KNEE_LEFT"),
    ("KNEE_LEFT", "ANKLE_LEFT"),
    ("ANKLE_LEFT", "FOOT_LEFT"),
    ("PELVIS", "HIP_RIGHT"),
    ("HIP_RIGHT", "KNEE_RIGHT"),
    ("KNEE_RIGHT", "ANKLE_RIGHT"),
    ("ANKLE_RIGHT", "FOOT_RIGHT"),
    ("PELVIS", "HEAD"),
]
JOINTS = sorted({j for b in BONES for j in b})


def _session(t0: float = 100.0):
    """30 Hz joints (frame 5 without a body), 50 Hz insoles, 10 Hz belt; lab frame (m)."""
    t = t0 + np.arange(30) / 30.0
    rng = np.random.default_rng(11)
    joints = {}
    for k, name in enumerate(JOINTS):
        base = np.array([0.02 * k, 0.1 + 0.1 * k, 0.1 if "LEFT" in name else -0.1])
        joints[name] = base + 0.01 * rng.standard_normal((len(t), 3))
        joints[name][5] = np.nan
    com_m = np.column_stack([0.1 * (t - t0), 1.0 - 0.05 * (t - t0), 0.01 + 0 * t])
    kin = TimeSeries(t, {**joints, "com_m": com_m, "com_vel_mps": np.ones((len(t), 3))})
    tf = t0 + np.arange(50) / 50.0
    forces = TimeSeries(
        tf,
        {
            "left_force_N": np.full(len(tf), 300.0),
            "right_force_N": np.where(np.arange(len(tf)) < 10, np.nan, 100.0),
            "left_cop_m": np.column_stack([0.1 + 0 * tf, 0 * tf, 0.1 + 0 * tf]),
            "right_cop_m": np.column_stack([0.3 + 0 * tf, 0 * tf, -0.1 + 0 * tf]),
            "grf_x_N": np.full(len(tf), 40.0),
        },
    )
    tb = t0 + np.arange(10) / 10.0
    belt = TimeSeries(tb, {"belt_speed_mps": 0.5 * (tb - t0)})
    events = [Event(t0 + 0.5, "touchdown"), Event(t0 + 0.2, "takeoff")]
    return kin, forces, belt, events


def _read(path):
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        messages = [
            (channel.topic, schema, message.log_time, json.loads(message.data))
            for schema, channel, message in reader.iter_messages()
        ]
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    return summary, messages, metadata


def _rotate(q: dict, v: np.ndarray) -> np.ndarray:
    """Rotate ``v`` by the unit quaternion ``q`` (x, y, z, w)."""
    u = np.array([q["x"], q["y"], q["z"]])
    w = q["w"]
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    kin, forces, belt, events = _session()
    path = tmp_path_factory.mktemp("mcap") / "s.mcap"
    counts = export_session_mcap(
        path, joints_lab=kin, com=kin, forces=forces, events=events, belt=belt, bones=BONES
    )
    return (kin, forces, belt, events), counts, path, _read(path)


def test_channels_schemas_and_counts(exported):
    (kin, forces, belt, events), counts, _, (summary, messages, _) = exported
    topics = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
    assert topics == TOPICS
    assert all(c.message_encoding == "json" for c in summary.channels.values())
    assert all(s.encoding == "jsonschema" for s in summary.schemas.values())
    expected = {
        "/skeleton": len(kin),
        "/com": len(kin),
        "/com/marker": len(kin),
        "/grf": len(forces),
        "/grf/markers": len(forces),
        "/belt": len(belt),
        "/events": len(events),
    }
    by_topic = {
        summary.channels[cid].topic: n
        for cid, n in summary.statistics.channel_message_counts.items()
    }
    assert by_topic == expected
    assert counts == expected
    times = [m[2] for m in messages]
    assert times == sorted(times)


def test_every_message_matches_its_schema(exported):
    *_, (summary, messages, _) = exported
    validators = {
        s.name: jsonschema.Draft202012Validator(json.loads(s.data))
        for s in summary.schemas.values()
    }
    for _topic, schema, _t, message in messages:
        validators[schema.name].validate(message)


def test_decoded_values(exported):
    (kin, forces, belt, events), _, _, (_, messages, metadata) = exported
    by_topic: dict[str, list] = {}
    for topic, _schema, t, message in messages:
        by_topic.setdefault(topic, []).append((t, message))

    # CoM: lab-frame numbers at the sample's own time stamp
    t, com = by_topic["/com"][7]
    assert t == round(kin.time[7] * 1e9)
    assert com["timestamp"] == {"sec": t // 10**9, "nsec": t % 10**9}
    np.testing.assert_allclose([com["x_m"], com["y_m"], com["z_m"]], kin["com_m"][7], atol=1e-5)

    # skeleton: one sphere per joint, scene axes = (lab x, lab z, lab y); bones as a line list
    _, scene = by_topic["/skeleton"][3]
    (entity,) = scene["entities"]
    assert entity["frame_id"] == "lab" and len(entity["spheres"]) == len(JOINTS)
    head = kin["HEAD"][3]
    head_in_scene = entity["spheres"][JOINTS.index("HEAD")]["pose"]["position"]
    np.testing.assert_allclose(
        [head_in_scene["x"], head_in_scene["y"], head_in_scene["z"]],
        [head[0], head[2], head[1]],
        atol=1e-5,
    )
    (line,) = entity["lines"]
    assert line["type"] == 2 and len(line["points"]) == 2 * len(BONES)
    # the frame without a body clears the skeleton
    (empty,) = by_topic["/skeleton"][5][1]["entities"]
    assert empty["spheres"] == [] and empty["lines"] == []

    # forces: total and force-weighted CoP; null where the right insole has no value
    _, first = by_topic["/grf"][0]
    assert first["right_N"] is None and first["total_N"] == 300.0
    _, grf = by_topic["/grf"][20]
    assert grf["total_N"] == pytest.approx(400.0)
    assert grf["cop_x_m"] == pytest.approx((300 * 0.1 + 100 * 0.3) / 400)
    assert grf["cop_z_m"] == pytest.approx((300 * 0.1 - 100 * 0.1) / 400)

    assert grf["horizontal_N"] == 40.0

    # GRF arrows: per foot (horizontal force shared by normal force) and total, from each CoP,
    # along (F_x, F_y) with 1 mm per N; scene axes (forward, left, up)
    (markers,) = by_topic["/grf/markers"][20][1]["entities"]
    lengths = sorted(a["shaft_length"] + a["head_length"] for a in markers["arrows"])
    expected = sorted(np.hypot([300.0, 100.0, 400.0], [30.0, 10.0, 40.0]) / 1000.0)
    np.testing.assert_allclose(lengths, expected, atol=1e-5)
    for arrow in markers["arrows"]:
        direction = _rotate(arrow["pose"]["orientation"], np.array([1.0, 0.0, 0.0]))
        np.testing.assert_allclose(
            direction, np.array([0.1, 0.0, 1.0]) / np.hypot(0.1, 1.0), atol=1e-6
        )
        assert arrow["pose"]["position"]["z"] == 0.0
    tails = sorted(a["pose"]["position"]["x"] for a in markers["arrows"])
    np.testing.assert_allclose(tails, [0.1, 0.15, 0.3], atol=1e-5)

    # belt and events
    _, b = by_topic["/belt"][4]
    assert b["speed_mps"] == pytest.approx(belt["belt_speed_mps"][4]) and b["acc_mps2"] is None
    logged = [(t, m["message"]) for t, m in by_topic["/events"]]
    assert logged == [(round(e.time * 1e9), e.name) for e in sorted(events)]
    assert metadata["jumplab"]["time_shift_s"] == "0.0"


def test_export_is_byte_stable(exported, tmp_path):
    (kin, forces, belt, events), _, path, _ = exported
    again = tmp_path / "again.mcap"
    export_session_mcap(
        again, joints_lab=kin, com=kin, forces=forces, events=events, belt=belt, bones=BONES
    )
    assert again.read_bytes() == path.read_bytes()


def test_negative_times_are_shifted_and_recorded(tmp_path):
    kin, forces, belt, events = _session(t0=-0.25)
    path = tmp_path / "neg.mcap"
    export_session_mcap(
        path, joints_lab=kin, com=kin, forces=None, events=events, belt=None, bones=BONES
    )
    summary, messages, metadata = _read(path)
    assert {c.topic for c in summary.channels.values()} == {
        "/skeleton",
        "/com",
        "/com/marker",
        "/events",
    }
    assert float(metadata["jumplab"]["time_shift_s"]) == pytest.approx(0.25)
    assert messages[0][2] == 0
    com_times = [t for topic, _, t, _ in messages if topic == "/com"]
    assert com_times[-1] == round((kin.time[-1] + 0.25) * 1e9)


def _session_out(tmp_path):
    """A session output folder as the orchestrator writes it (stage results stored)."""
    kin, _, belt, _ = _session()
    t = np.arange(200) / 100.0 + 99.0  # insole clock: 1 s behind the Kinect clock
    insoles = TimeSeries(
        t,
        {
            "left_force_N": np.full(len(t), 350.0),
            "right_force_N": np.full(len(t), 250.0),
            "left_cop": np.zeros((len(t), 2)),
            "right_cop": np.zeros((len(t), 2)),
        },
    )
    # the ingest result is stored as its session folder (read again on loading): a real one
    session = load_session(SAMPLE / "S1" / "forward_none")
    jump = Jump(
        takeoff_s=100.2,
        touchdown_s=100.5,
        flight_s=0.3,
        peak_landing_force_N=1500.0,
        settled_s=None,
    )
    out = tmp_path / "out" / "S1" / "forward_none"
    clock = ClockSync(1.0, 0.0, 0.9, "ncc")
    results = {
        "ingest": IngestResult.of(session),
        "sync": SyncResult(clock, clock.apply(insoles)),
        "com": ComResult(kin, BodyModel.for_subject(1.75, 70.0)),
        "events": EventsResult([jump], []),
    }
    for name, result in results.items():
        folder = out / BY_NAME[name].folder
        folder.mkdir(parents=True)
        write_result(folder, result)
    return out


def test_load_session_outputs(tmp_path):
    inputs = load_session_outputs(_session_out(tmp_path))
    forces = inputs["forces"]
    assert forces.time[0] == pytest.approx(100.0)  # on the Kinect clock
    assert {"left_force_N", "right_force_N", "left_cop_m", "right_cop_m"} <= set(forces.channels)
    assert [(e.time, e.name) for e in inputs["events"]] == [
        (100.2, "takeoff"),
        (100.5, "touchdown"),
    ]
    assert inputs["belt"] is not None and inputs["metadata"]["subject"] == "S1"


def test_cli_export_mcap(tmp_path):
    out = _session_out(tmp_path)
    target = tmp_path / "replay.mcap"
    result = CliRunner().invoke(cli, ["export-mcap", str(out), "--out", str(target)])
    assert result.exit_code == 0, result.output
    assert str(target) in result.output
    summary, messages, _ = _read(target)
    assert {c.topic for c in summary.channels.values()} == set(TOPICS)
    assert sum(1 for m in messages if m[0] == "/events") == 2


def test_cli_unreadable_stage_result_is_a_clear_error(tmp_path):
    out = _session_out(tmp_path)
    (out / BY_NAME["com"].folder / "result.pkl").write_bytes(b"not a pickle")
    result = CliRunner().invoke(cli, ["export-mcap", str(out), "--out", str(tmp_path / "y.mcap")])
    assert result.exit_code == 2
    assert (
        f"{BY_NAME['com'].folder}/result.pkl" in result.output
        and "cannot read the stage result" in result.output
    )
