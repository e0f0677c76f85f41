"""OpenSim export (TRC, GRF .mot, ExternalLoads, model, IK/ID setups) and OpenSim's inverse
dynamics as the reference for the torque stage (docs/validation.md "OpenSim as the reference")."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from click.testing import CliRunner

from cli.main import cli
from pipeline.opensim_export import lab_to_opensim, read_storage


def test_lab_to_opensim_flips_the_left_handed_z():
    p = np.array([[1.0, 2.0, 3.0]])
    assert lab_to_opensim(p).tolist() == [[1.0, 2.0, -3.0]]
    # lab x (forward) × lab y (up) is the moment axis of docs/torque_convention.md; in OpenSim's
    # right-handed ground it is +z, the axis of the pin joints
    x, y = lab_to_opensim(np.eye(3)[:2])
    assert np.cross(x, y).tolist() == [0.0, 0.0, 1.0]


def test_torque_parameters_come_from_the_stage_provenance(tmp_path):
    from pipeline.errors import JumplabError
    from pipeline.opensim_export import torque_parameters
    from pipeline.stages import BY_NAME, defaults

    assert torque_parameters(tmp_path) == defaults("torque")  # the stage did not run
    folder = tmp_path / BY_NAME["torque"].folder
    folder.mkdir()
    (folder / "provenance.json").write_text(json.dumps({"params": {"cutoff_hz": 12.0}}))
    params = torque_parameters(tmp_path)
    assert params["cutoff_hz"] == 12.0
    assert params["horizontal_force"] == defaults("torque")["horizontal_force"]
    (folder / "provenance.json").write_text("{not json")
    with pytest.raises(JumplabError, match="provenance.json"):
        torque_parameters(tmp_path)


def _processed(root, noise_free_kinect: bool):
    """One generated forward session (4 landings, seed 5) run up to the torque stage."""
    import pipeline.synth.devices as devices
    from pipeline.runner import run_session
    from pipeline.synth.study import SessionSpec, generate_session, write_session

    with pytest.MonkeyPatch.context() as mp:
        if noise_free_kinect:  # the camera sees the generator's rigid skeleton exactly
            mp.setattr(devices, "NOISE_MM", dict.fromkeys(devices.NOISE_MM, 0.0))
            for name in (
                "LOW_CONFIDENCE_EXTRA_MM",
                "LOW_CONFIDENCE_SHARE",
                "LOW_CONFIDENCE_FAR_SIDE_SHARE",
                "DROPPED_SHARE",
                "NO_BODY_SHARE",
            ):
                mp.setattr(devices, name, 0.0)
        generated = generate_session(
            SessionSpec(1, 1, "forward_none", "forward", "none", 4, True), seed=5
        )
    folder = write_session(root / "S1" / "forward_none", generated, mcap=False)
    (root / "S1" / "subject.json").write_text(json.dumps(generated.subject.manifest()))
    result = run_session(folder, root / "out", until="torque")
    assert not result.error, result.error
    return root / "out"


@pytest.fixture(scope="module")
def processed(tmp_path_factory):
    """The session as the Kinect sees it (5 mm AR(1) joint noise, dropped frames)."""
    return _processed(tmp_path_factory.mktemp("opensim"), noise_free_kinect=False)


@pytest.fixture(scope="module")
def processed_noise_free(tmp_path_factory):
    """The same session with a noise-free Kinect: rigid segments, as OpenSim's model has."""
    return _processed(tmp_path_factory.mktemp("opensim_nf"), noise_free_kinect=True)


@pytest.mark.slow
def test_exported_files_are_consistent(processed, tmp_path):
    from pipeline.export_mcap import session_results
    from pipeline.opensim_export import export_opensim, session_trial

    trial = session_trial(session_results(processed))
    files = export_opensim(trial, tmp_path)
    model = ET.parse(files["model"]).getroot()
    bodies = {b.get("name"): b for b in model.iter("Body")}
    assert set(bodies) == {f"{s}_{x}" for s in ("thigh", "shank", "foot") for x in "lr"}
    # masses and transverse inertias are the Hanavan segments'
    for side, x in (("left", "l"), ("right", "r")):
        for seg in ("thigh", "shank", "foot"):
            hanavan = trial.segments[f"{seg}_{side}"]
            body = bodies[f"{seg}_{x}"]
            assert float(body.find("mass").text) == pytest.approx(hanavan["mass_kg"])
            izz = float(body.find("inertia").text.split()[2])
            assert izz == pytest.approx(hanavan["inertia_kgm2"][1])
    # the TRC's markers are the joints in mm with z flipped; the GRF is the trial's
    lines = files["trc"].read_text().splitlines()
    names = lines[3].split("\t")[2::3]
    row = lines[6].split("\t")
    k = names.index("KNEE_LEFT")
    knee = [float(v) for v in row[2 + 3 * k : 5 + 3 * k]]
    assert knee == pytest.approx(1000.0 * lab_to_opensim(trial.joints["KNEE_LEFT"][0]), abs=1e-5)
    grf = read_storage(files["grf"])
    assert grf["ground_force_l_vy"] == pytest.approx(np.nan_to_num(trial.grf["left"]["fy_N"]))
    loads = ET.parse(files["external_loads"]).getroot()
    assert [e.find("applied_to_body").text for e in loads.iter("ExternalForce")] == [
        "foot_l",
        "foot_r",
    ]


def _opensim_id(processed, out):
    """Run `jumplab export-opensim --run`; OpenSim's ID moments and IK marker locations."""
    result = CliRunner().invoke(cli, ["export-opensim", str(processed), "--out", str(out), "--run"])
    assert result.exit_code == 0, result.output
    assert not (out / "opensim.log").exists()
    stem = next(out.glob("*_id.sto")).name.removesuffix("_id.sto")
    markers = read_storage(out / f"{stem}_ik_ik_model_marker_locations.sto")
    return read_storage(out / f"{stem}_id.sto"), markers


@pytest.mark.slow
def test_opensim_inverse_dynamics_matches_the_torque_stage(processed_noise_free, tmp_path):
    """The acceptance check: on a session whose joint centres move as rigid segments (what an
    OpenSim model is), OpenSim's ID and the torque stage differ by at most 5 % of the peak
    (RMS over each landing's absorption phase), knee and ankle, every landing and leg."""
    from pipeline.export_mcap import session_results
    from pipeline.opensim_compare import landing_comparison

    opensim_id, _ = _opensim_id(processed_noise_free, tmp_path / "osim")
    stage = landing_comparison(session_results(processed_noise_free), opensim_id)
    assert len(stage) == 4 * 2 * 2 and (stage["samples"] >= 8).all()
    share = stage["rmse_Nm"] / stage["peak_Nm"]
    assert share.max() <= 0.05, share.round(4).tolist()


@pytest.mark.slow
def test_opensim_on_kinect_noise_differs_only_by_its_rigid_links(processed, tmp_path):
    """With the Kinect's noise the joint centres' segment lengths vary by ±1.5 cm; OpenSim's
    IK must move them to fit its rigid links (marker RMS ~14 mm), which shifts the GRF's lever
    arms by ~1 cm at ~1 kN: the two then differ by up to ~13 N·m whatever the peak. Given
    OpenSim's own joint centres, the torque stage's equations give OpenSim's moments to 1 %
    (docs/validation.md "OpenSim as the reference")."""
    from pipeline.export_mcap import session_results
    from pipeline.opensim_compare import landing_comparison, moments_on_ik_joints
    from pipeline.opensim_export import session_trial, torque_parameters

    opensim_id, markers = _opensim_id(processed, tmp_path / "osim")
    results = session_results(processed)
    stage = landing_comparison(results, opensim_id)
    assert len(stage) == 4 * 2 * 2 and (stage["samples"] >= 8).all()
    assert stage["rmse_Nm"].max() < 15.0, stage["rmse_Nm"].round(1).tolist()
    # ~10 N·m of lever-arm difference is up to a tenth of a peak just over 100 N·m (measured:
    # 8.0 % at most, 9.9 of 123 N·m)
    share = stage["rmse_Nm"] / stage["peak_Nm"]
    big = stage["peak_Nm"] > 100.0
    assert share[big].max() < 0.10, share[big].round(3).tolist()
    trial = session_trial(results, params=torque_parameters(processed))
    on_ik = landing_comparison(results, opensim_id, moments_on_ik_joints(trial, markers))
    on_ik_share = on_ik["rmse_Nm"] / on_ik["peak_Nm"]
    assert on_ik_share.max() < 0.01, on_ik_share.round(4).tolist()


@pytest.mark.slow
def test_a_failed_opensim_run_leaves_the_previous_results(processed, tmp_path):
    """OpenSim runs on a copy in a temporary folder: when a tool fails, the results of the
    last good run stay as they were and nothing is left behind."""
    from pipeline.errors import JumplabError
    from pipeline.opensim_export import exported_files, run_opensim

    out = tmp_path / "osim"
    _opensim_id(processed, out)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    stem = next(out.glob("*_id.sto")).name.removesuffix("_id.sto")
    files = exported_files(out, stem)
    assert all(path.name in before for path in files.values())
    files["id_setup"].write_text("<OpenSimDocument><broken", "utf-8")  # IK runs, ID fails
    before[files["id_setup"].name] = files["id_setup"].read_bytes()
    with pytest.raises(JumplabError, match="inverse dynamics failed") as caught:
        run_opensim(files)
    assert caught.value.path == files["id_setup"]
    after = {p.name: p.read_bytes() for p in out.iterdir()}
    assert set(after) == set(before)  # no temporary folder left
    assert after[f"{stem}_id.sto"] == before[f"{stem}_id.sto"]
    assert after[f"{stem}_ik.mot"] == before[f"{stem}_ik.mot"]


@pytest.mark.slow
def test_run_without_opensim_is_a_clear_error(processed, tmp_path, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "opensim", None)  # import opensim raises ImportError
    out = tmp_path / "osim"
    result = CliRunner().invoke(cli, ["export-opensim", str(processed), "--out", str(out), "--run"])
    assert result.exit_code == 2
    assert "jumplab[opensim]" in result.output and "Traceback" not in result.output
    # the files are written before the run, and are usable in the OpenSim GUI
    assert sorted(p.suffix for p in out.iterdir()) == [
        ".mot",
        ".osim",
        ".trc",
        ".xml",
        ".xml",
        ".xml",
    ]
