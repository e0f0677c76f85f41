"""C3D export (ezc3d): points, analogs, force platforms and events read back from the file."""

from __future__ import annotations

import ezc3d
import numpy as np
import pytest
from click.testing import CliRunner

from cli.main import cli
from pipeline.events import Jump
from pipeline.export_c3d import analog_ratio, export_session_c3d, lab_to_c3d, load_c3d_inputs
from pipeline.torque import sampling_rate_hz
from tests.test_export_mcap import JOINTS, _session_out


def _jump(takeoff, touchdown, left_touchdown=None):
    return Jump(
        takeoff_s=takeoff,
        touchdown_s=touchdown,
        flight_s=touchdown - takeoff,
        peak_landing_force_N=1500.0,
        settled_s=None,
        left_touchdown_s=left_touchdown,
    )


def test_analog_ratio_is_the_smallest_multiple_not_below_the_insole_rate():
    assert analog_ratio(30.0, 50.0) == 2
    assert analog_ratio(30.0, 100.0) == 4
    assert analog_ratio(30.0, 30.0) == 1
    assert analog_ratio(30.0, 10.0) == 1


def test_lab_to_c3d_is_a_proper_rotation_to_z_up():
    # lab (x fwd, y up, z left) is left-handed; C3D (fwd, left, up) is right-handed
    lab_axes = np.eye(3)
    c3d_axes = lab_to_c3d(lab_axes) / 1000.0
    assert c3d_axes.tolist() == [[1, 0, 0], [0, 0, 1], [0, 1, 0]]
    # the lab's up is the file's z, the lab's left the file's y
    assert np.allclose(np.cross(c3d_axes[0], c3d_axes[2]), c3d_axes[1])


def test_c3d_round_trip(tmp_path):
    inputs = load_c3d_inputs(_session_out(tmp_path))
    inputs["jumps"] = [_jump(100.2, 100.5, left_touchdown=100.52)]
    path = tmp_path / "s.c3d"
    counts = export_session_c3d(path, **inputs)
    c3d = ezc3d.c3d(str(path), extract_forceplat_data=True)
    params = c3d["parameters"]
    joints = inputs["joints_lab"]
    # points: names, rate, units, values to float32 (the file's REAL), NaN where missing
    labels = params["POINT"]["LABELS"]["value"]
    assert counts["points"] == len(labels) == len(JOINTS)
    assert params["POINT"]["RATE"]["value"][0] == pytest.approx(30.0)
    assert params["POINT"]["UNITS"]["value"] == ["mm"]
    points = c3d["data"]["points"]
    for k, name in enumerate(labels):
        expected = np.float32(lab_to_c3d(joints[name])).T
        np.testing.assert_array_equal(points[:3, k, :], expected)
    assert np.isnan(points[:3, :, 5]).all()
    # analogs: the smallest multiple of 30 Hz not below the insoles' rate on the Kinect clock
    analog = params["ANALOG"]
    insole_rate = 1.0 / np.median(np.diff(inputs["forces"].time))
    rate = 30.0 * analog_ratio(30.0, insole_rate)
    assert rate >= insole_rate and analog["RATE"]["value"][0] == pytest.approx(rate)
    names = analog["LABELS"]["value"]
    units = dict(zip(names, analog["UNITS"]["value"], strict=True))
    assert units["L_FORCE"] == "N" and units["L_COP_X"] == "mm" and units["MZ2"] == "Nmm"
    data = c3d["data"]["analogs"][0]
    assert data.shape[1] == rate / 30.0 * len(joints)
    # the analog grid starts at the first frame; the export's own rate estimate, so that the
    # samples next to a gap fall on the same side of it
    fine_rate = sampling_rate_hz(joints.time) * rate / 30.0
    grid = joints.time[0] + np.arange(data.shape[1]) / fine_rate
    forces = inputs["forces"].resampled(grid)
    for side, p in (("left", "L"), ("right", "R")):
        f = np.nan_to_num(forces[f"{side}_force_N"])
        np.testing.assert_array_equal(data[names.index(f"{p}_FORCE")], np.float32(f))
        cop = np.nan_to_num(lab_to_c3d(forces[f"{side}_cop_m"]))
        np.testing.assert_array_equal(data[names.index(f"{p}_COP_X")], np.float32(cop[:, 0]))
        np.testing.assert_array_equal(data[names.index(f"{p}_COP_Y")], np.float32(cop[:, 1]))
    # force platforms: ezc3d computes the GRF (0, 0, F) and the CoP of each foot from them
    assert params["FORCE_PLATFORM"]["USED"]["value"][0] == 2
    assert params["FORCE_PLATFORM"]["TYPE"]["value"].tolist() == [2, 2]
    for plate, side in zip(c3d["data"]["platform"], ("left", "right"), strict=True):
        f = np.nan_to_num(forces[f"{side}_force_N"])
        np.testing.assert_allclose(plate["force"][2], f, rtol=1e-6)
        assert (plate["force"][:2] == 0).all()
        cop = lab_to_c3d(forces[f"{side}_cop_m"])
        loaded = (f > 0) & np.isfinite(cop).all(axis=1)
        cop = cop[loaded]
        np.testing.assert_allclose(plate["center_of_pressure"][:, loaded].T, cop, atol=1e-3)
    # events: per foot, times since the first frame; the left touchdown keeps its own time
    event = params["EVENT"]
    got = sorted(
        zip(
            event["CONTEXTS"]["value"],
            event["LABELS"]["value"],
            np.round(event["TIMES"]["value"][1], 5),
            strict=True,
        )
    )
    assert got == [
        ("Left", "Foot Off", 0.2),
        ("Left", "Foot Strike", 0.52),
        ("Right", "Foot Off", 0.2),
        ("Right", "Foot Strike", 0.5),
    ]
    assert params["JUMPLAB"]["TIME_ZERO_S"]["value"][0] == pytest.approx(100.0)
    assert params["JUMPLAB"]["SUBJECT"]["value"] == ["S1"]


def test_cli_export_c3d(tmp_path):
    out = _session_out(tmp_path)
    target = tmp_path / "session.c3d"
    result = CliRunner().invoke(cli, ["export-c3d", str(out), "--out", str(target)])
    assert result.exit_code == 0, result.output
    assert str(target) in result.output and "2 platforms" in result.output
    c3d = ezc3d.c3d(str(target))
    # the one jump of the session: takeoff and touchdown of both feet
    assert c3d["parameters"]["EVENT"]["USED"]["value"][0] == 4
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []
