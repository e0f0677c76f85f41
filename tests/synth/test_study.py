"""The virtual subject (pipeline.synth): files in the real formats, self-consistent truth.

One tiny session per condition kind is generated once per module (subject 1: 2 vertical jumps;
3 forward jumps without control and 3 with the buffer law) and written to a temporary folder.
"""

from __future__ import annotations

import hashlib
import math

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from cli.main import cli
from pipeline.constants import GRAVITY_MPS2 as G
from pipeline.synth.skeleton import knee_angle
from pipeline.synth.study import (
    generate_session,
    session_specs,
    write_session,
    write_study,
)

GRID = 0.001  # timeline step (s)
SEED = 7


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    root = tmp_path_factory.mktemp("virtual")
    path = write_study(root, subjects=[1], vertical=2, forward=6, seed=SEED, mcap=True)
    return path


@pytest.fixture(scope="module")
def forward_session():
    spec = session_specs(1, 2, 6, ["none", "buffer"])[2]
    return generate_session(spec, seed=SEED)


def _truth(study, session):
    return pd.read_csv(study.parent / "S1" / session / "truth" / "jumps.csv")


def test_every_file_parses_and_validates(study):
    from pipeline.io.registry import read_any

    sessions = ["vertical", "forward_none", "forward_buffer"]
    for name in sessions:
        folder = study.parent / "S1" / name
        for file in ("kinect.json.gz", "insoles.txt", "belt.csv"):
            fmt, streams = read_any(folder / file)
            assert streams and all(len(ts) > 100 for ts in streams.values()), (name, file)
        fmt, streams = read_any(study.parent / "S1" / f"{name}_mcap" / "session.mcap")
        assert fmt == "mcap" and {"kinect", "insoles", "treadmill"} <= set(streams)
    result = CliRunner().invoke(cli, ["validate", str(study)])
    assert result.exit_code == 0, result.output
    for name in sessions:
        result = CliRunner().invoke(cli, ["validate", str(study.parent / "S1" / f"{name}_mcap")])
        assert result.exit_code == 0, result.output


def test_kinect_file_has_the_lab_artefacts(study):
    from pipeline.io.kinect import read_kinect_json

    ts = read_kinect_json(study.parent / "S1" / "vertical" / "kinect.json.gz")
    assert ts.info["chosen_body_id"] == 1
    assert len(ts.info["body_ids"]) >= 2  # bystanders
    assert ts.info["frame_id_gaps"] >= 1
    assert ts.info["frames_without_body"] >= 1
    assert "imu_acc_mps2" in ts
    conf = ts["joint_confidence"]
    assert set(np.unique(conf[conf >= 0])) == {1, 2}
    assert abs(ts.rate_hz - 30.0) < 0.01


def test_flight_time_matches_jump_height(study):
    for name in ("vertical", "forward_none", "forward_buffer"):
        table = _truth(study, name)
        flight = table["touchdown_kinect_s"] - table["takeoff_kinect_s"]
        np.testing.assert_allclose(flight, table["flight_s"], atol=1e-9)
        np.testing.assert_allclose(table["jump_height_m"], G * flight**2 / 8, rtol=1e-6)
        # the insole clock sees the same flight, stretched by the drift only
        flight_ins = table["touchdown_insole_s"] - table["takeoff_insole_s"]
        np.testing.assert_allclose(flight_ins, flight, rtol=1e-4)


def test_timeline_flight_is_a_parabola_of_that_height(forward_session):
    tl = forward_session.timeline
    for j in tl.jumps:
        inside = (tl.t_s > j.takeoff_s) & (tl.t_s < j.touchdown_s)
        y = tl.data["com_m"][inside, 1]
        y_to = np.interp(j.takeoff_s, tl.t_s, tl.data["com_m"][:, 1])
        assert abs(y.max() - y_to - j.jump_height_m) < 1e-4
        assert np.all(tl.data["grf_N"][inside] == 0.0)


def test_touchdown_state_is_the_skeletons_body_com(forward_session):
    from pipeline.synth.skeleton import pose

    gen = forward_session
    subj, tl = gen.subject, gen.timeline
    hw = subj.half_stance_width_m
    for j in tl.jumps:
        k = int(np.searchsorted(tl.t_s, j.touchdown_s))  # first grid sample of the landing
        tau = tl.t_s[k] - j.touchdown_s
        st = tl.at(tl.t_s[[k, k + 2]])
        ank_l = np.column_stack([st["ankle_left_m"], np.full(2, hw)])
        ank_r = np.column_stack([st["ankle_right_m"], np.full(2, -hw)])
        joints, _ = pose(
            subj, st["com_m"], ank_l, ank_r, st["arm_abduction_rad"], st["arm_flexion_rad"]
        )
        com = subj.body.com(joints)
        mid = 0.5 * (joints["ANKLE_LEFT"] + joints["ANKLE_RIGHT"])
        rel = com - mid
        # (x0, y0) carried on by (vx0, vy0) for tau < 1 ms; error O(a tau^2) < 1e-5 m
        assert abs(rel[0, 0] - (j.plan.x0_m + j.plan.vx0_mps * tau)) < 2e-5
        assert abs(rel[0, 1] - (j.y0_m + j.plan.vy0_mps * tau)) < 2e-5
        assert abs(math.hypot(j.plan.x0_m, j.y0_m) - j.plan.r0_m) < 1e-12
        vel = (rel[1] - rel[0]) / 0.002
        assert abs(vel[0] - j.plan.vx0_mps) < 0.05
        assert abs(vel[1] - j.plan.vy0_mps) < 0.05


def test_written_skeleton_gives_the_simulated_com_within_noise(study):
    from pipeline.io.kinect import read_kinect_json
    from pipeline.synth.subject import VirtualSubject

    subj = VirtualSubject.from_table1(1)
    folder = study.parent / "S1" / "forward_buffer"
    truth = pd.read_json(folder / "truth" / "session.json", typ="series")
    rot = np.asarray(truth["camera"]["lab_from_camera_rotation"])
    trans = np.asarray(truth["camera"]["lab_from_camera_translation_m"])
    ts = read_kinect_json(folder / "kinect.json.gz")
    lab = {n: ts[n] @ rot.T + trans for n in ts.info["joint_names"]}
    com = subj.body.com(lab)  # the generator's own (de Leva) body on the written joints
    gen = generate_session(session_specs(1, 2, 6, ["none", "buffer"])[2], seed=SEED, subject=subj)
    exact = gen.kinect_truth["com_lab_m"]
    # truth/com.csv is that CoM, frame by frame, to the micrometre it is written with
    written = pd.read_csv(folder / "truth" / "com.csv")
    np.testing.assert_allclose(
        written["time_kinect_s"], gen.kinect_truth["time_kinect_s"], atol=1e-6
    )
    xyz = written[["com_x_m", "com_y_m", "com_z_m"]].to_numpy()
    np.testing.assert_allclose(xyz, exact, atol=6e-7)
    stamps = np.round(gen.kinect_truth["time_kinect_s"] * 1e6)
    ok = np.isin(np.round(ts.time * 1e6), stamps) & np.isfinite(com[:, 0])
    err = com[ok] - exact[np.isin(stamps, np.round(ts.time * 1e6)[ok])]
    rms = np.sqrt(np.mean(err**2, axis=0))
    assert np.all(rms < 0.01), rms  # joint noise 5-11 mm averages down over 15 segments
    assert np.all(np.abs(np.mean(err, axis=0)) < 0.003)
    # the knee angle read from the file is alpha(r) of the truth's c and l, within noise
    alpha = gen.kinect_truth["knee_angle_rad"][np.isin(stamps, np.round(ts.time * 1e6)[ok])]
    a, b = lab["HIP_LEFT"][ok] - lab["KNEE_LEFT"][ok], lab["ANKLE_LEFT"][ok] - lab["KNEE_LEFT"][ok]
    cos = np.sum(a * b, axis=1) / np.linalg.norm(a, axis=1) / np.linalg.norm(b, axis=1)
    knee = np.arccos(np.clip(cos, -1.0, 1.0))
    bent = alpha < np.radians(170)
    assert bent.sum() > 50
    # the noise-free skeleton's knee angle is alpha within 0.5°; the devices' joint noise
    # (NOISE_MM, depth x 1.5) alone gives a median error of 3.3° (Monte Carlo, 20 draws: up to 3.5°)
    assert np.degrees(np.median(np.abs(knee[bent] - alpha[bent]))) < 4.0


def test_knee_angle_follows_alpha_of_r(forward_session, study):
    gen = forward_session
    subj = gen.subject
    kt = gen.kinect_truth
    from pipeline.io.channels import JOINT_NAMES

    idx = {n: i for i, n in enumerate(JOINT_NAMES)}
    j = kt["joints_lab_m"]
    st = gen.timeline.at(kt["session_s"])
    together = np.abs(st["ankle_left_m"][:, 0] - st["ankle_right_m"][:, 0]) < 1e-9
    for side in ("LEFT", "RIGHT"):
        hip, knee, ankle = (j[:, idx[f"{n}_{side}"]] for n in ("HIP", "KNEE", "ANKLE"))
        a, b = hip - knee, ankle - knee
        cos = np.sum(a * b, axis=1) / np.linalg.norm(a, axis=1) / np.linalg.norm(b, axis=1)
        angle = np.arccos(np.clip(cos, -1, 1))
        mid = 0.5 * (j[:, idx["ANKLE_LEFT"]] + j[:, idx["ANKLE_RIGHT"]])
        com = kt["com_lab_m"]
        r = np.hypot(com[:, 0] - mid[:, 0], com[:, 1] - mid[:, 1])
        expected = knee_angle(r, subj.com_hip_offset_m, subj.segment_length_m)
        bent = together & (expected < np.radians(175))
        assert bent.sum() > 100
        assert np.max(np.abs(angle[bent] - expected[bent])) < 1e-6
        np.testing.assert_allclose(
            np.linalg.norm(a, axis=1)[together], subj.segment_length_m, rtol=1e-9
        )
        np.testing.assert_allclose(
            np.linalg.norm(b, axis=1)[together], subj.segment_length_m, rtol=1e-9
        )


def test_quiet_standing_com_height_and_insole_weight(study):
    from pipeline.io.moticon import read_moticon
    from pipeline.synth.subject import VirtualSubject

    subj = VirtualSubject.from_table1(1)
    assert 0.55 <= subj.standing_com_height_m / subj.height_m <= 0.57
    folder = study.parent / "S1" / "vertical"
    truth = pd.read_json(folder / "truth" / "session.json", typ="series")
    ins = read_moticon(folder / "insoles.txt")
    first_takeoff = _truth(study, "vertical")["takeoff_insole_s"].iloc[0]
    quiet = (ins.time > 0.2) & (ins.time < first_takeoff - 1.2)
    total = ins["left_force_N"][quiet] + ins["right_force_N"][quiet]
    gains = truth["insoles"]
    expected = subj.mass_kg * G * 0.5 * (gains["gain_left"] + gains["gain_right"])
    offsets = gains["offset_left_N"] + gains["offset_right_N"]
    assert abs(np.nanmean(total) - expected - offsets) < 0.025 * expected
    # the cells carry the force: sum(pressure x area) = force within the 0.25 N/cm² steps
    from pipeline.synth.insoles import cell_area_cm2

    area = cell_area_cm2(subj.insole_size)
    cells = np.nansum(ins["left_pressure_kPa"][quiet] / 10.0, axis=1) * area
    assert np.nanmedian(np.abs(cells - ins["left_force_N"][quiet])) < 16 * 0.125 * area


def test_unstable_share_of_the_default_forward_protocol():
    from pipeline.synth.protocol import forward_plan
    from pipeline.synth.subject import VirtualSubject
    from pipeline.synth.trial import build_timeline

    outcomes, steps = {"none": [], "buffer": []}, []
    for number in (1, 2):
        subj = VirtualSubject.from_table1(number)
        for k, cond in enumerate(("none", "buffer")):
            rng = np.random.default_rng([0, number, k + 1])
            plans = forward_plan(subj, cond, 25, seed=0)
            tl = build_timeline(subj, plans, rng, belt_response=1.0)
            outcomes[cond] += [j.observed_stable for j in tl.jumps]
            steps += [(j.observed_stable, j.step_foot, j.arms_moved) for j in tl.jumps]
    # one jump in five is misjudged, landing ahead of the uncontrolled stable band: about a
    # fifth of the uncontrolled landings fail; the buffer law widens the band, so fewer of the
    # same jumps fail with it
    share = {cond: 1 - np.mean(v) for cond, v in outcomes.items()}
    assert 0.10 <= share["none"] <= 0.40, share
    assert share["buffer"] <= share["none"] + 0.05, share
    # stable landings show no step and no arm movement; unstable ones show one of them
    assert all(foot == "none" and not arms for ok, foot, arms in steps if ok)
    assert all(foot != "none" or arms for ok, foot, arms in steps if not ok)


def test_forward_jumps_aim_at_their_targets():
    """The plan's truth: each target's jumps fly its distance, and K-means with the silhouette
    choice on the stable jumps' (x0, vx0) finds one cluster per target."""
    from pipeline.clusters import cluster_landings
    from pipeline.synth.protocol import DEFAULT_TARGETS_M, forward_plan
    from pipeline.synth.subject import VirtualSubject
    from pipeline.synth.trial import build_timeline

    for number in (1, 2):
        subj = VirtualSubject.from_table1(number)
        plans = forward_plan(subj, "none", 30, seed=31)
        tl = build_timeline(subj, plans, np.random.default_rng([31, number, 1]), belt_response=1.0)
        target = np.array([p.target_m for p in plans])
        assert [p.target_m for p in plans[:3]] == list(DEFAULT_TARGETS_M)
        distance = np.array(
            [
                p.takeoff_x_m + p.vx0_mps * j.flight_s - p.x0_m
                for p, j in zip(plans, tl.jumps, strict=True)
            ]
        )
        medians = [np.median(distance[target == t]) for t in DEFAULT_TARGETS_M]
        assert np.all(np.diff(medians) > 0.1), medians  # farther marks, farther jumps
        # the human scatters by several cm, and the misjudged jumps land short: within 8 cm
        assert np.all(np.abs(np.array(medians) - DEFAULT_TARGETS_M) < 0.08), medians
        table = pd.DataFrame(
            {
                "type": "forward",
                "x0_m": [p.x0_m for p in plans],
                "vx0_mps": [p.vx0_mps for p in plans],
                "vy0_mps": [p.vy0_mps for p in plans],
                "y0_m": [j.y0_m for j in tl.jumps],
                "observed_stable": [int(j.observed_stable) for j in tl.jumps],
            }
        )
        result = cluster_landings(table, n_clusters=None, seed=0)
        assert result.n_clusters == 3, result.silhouette
        stable = result.table[result.table["clustered"]]
        by_target = pd.crosstab(target[stable.index], stable["cluster"])
        assert (by_target.to_numpy() > 0).sum() == 3  # each target in exactly one cluster


def test_same_seed_same_bytes(tmp_path):
    spec = session_specs(2, 1, 0, ["none"])[0]
    paths = []
    for k in range(2):
        gen = generate_session(spec, seed=11)
        paths.append(write_session(tmp_path / f"run{k}", gen, mcap=False))
    for name in ("kinect.json.gz", "insoles.txt", "belt.csv", "truth/jumps.csv"):
        a, b = ((p / name).read_bytes() for p in paths)
        assert hashlib.sha256(a).digest() == hashlib.sha256(b).digest(), name


def test_cli_bad_input_exits_2(tmp_path):
    runner = CliRunner()
    for args in (
        ["--subjects", "5"],
        ["--conditions", "sandpit"],
        ["--subjects", "1,x"],
        ["--insole-rate", "60"],
        ["--targets", "0.2,x"],
        ["--targets", "0.2,0.2"],
        ["--targets", "3"],  # beyond the stable band's reach
    ):
        result = runner.invoke(cli, ["simulate", "--out", str(tmp_path / "s"), *args])
        assert result.exit_code == 2, result.output
        assert result.output.strip().count("\n") == 0


def test_insoles_see_the_landing_force_and_cop(forward_session):
    gen = forward_session
    subj, tl, ins, clocks = gen.subject, gen.timeline, gen.insoles, gen.clocks
    from pipeline.io.moticon import insole_outline_m

    length = insole_outline_m(subj.insole_size)[1]
    s = clocks.session_from_insole(ins.time)
    st = tl.at(s)
    landing = (st["phase"] == 3) & (st["grf_N"] > 300)
    assert landing.sum() > 30
    total = ins["left_force_N"] + ins["right_force_N"]
    gains = gen.insole_truth
    ok = landing & np.isfinite(total)
    ratio = total[ok] / st["grf_N"][ok]
    lo, hi = sorted((gains["gain_left"], gains["gain_right"]))
    assert np.all(ratio > lo - 0.02) and np.all(ratio < hi + 0.02)
    # CoP X back to metres along the foot: u = (X + 0.5) L_insole + u_heel
    u = (ins["left_cop"][ok, 0] + 0.5) * length - 0.25 * subj.foot_length_m
    assert np.median(np.abs(u - st["cop_left_m"][ok])) < 0.003
    # vertical GRF of the model: F_R sin(theta) (1 + u cos(theta) / r) = m (g + y'')
    for j in tl.jumps:
        k = np.nonzero((tl.data["phase"] == 3) & (tl.t_s > j.touchdown_s))[0]
        k = k[: np.argmax(np.diff(k) > 1) + 1] if np.any(np.diff(k) > 1) else k
        y = tl.data["com_m"][k, 1]
        ydd = np.gradient(np.gradient(y, GRID), GRID)[5:-5]
        residual = tl.data["grf_N"][k][5:-5] - subj.mass_kg * (G + ydd)
        assert np.percentile(np.abs(residual), 95) < 0.01 * subj.mass_kg * G


def test_every_condition_lands_the_same_planned_jumps(study):
    """One plan per subject: the conditions differ only by the control (and the response)."""
    state = ["jump", "x0_m", "vx0_mps", "vy0_mps", "r0_m", "y0_m"]
    none = _truth(study, "forward_none")[state]
    buffer = _truth(study, "forward_buffer")[state]
    pd.testing.assert_frame_equal(none, buffer)
    effect = pd.read_csv(study.parent / "S1" / "truth" / "torque_effect.csv")
    assert list(effect["joint"]) == ["knee", "ankle"] and (effect["controller"] == "buffer").all()


@pytest.mark.slow
def test_the_belt_response_lowers_both_peaks_by_about_8_percent():
    """R = 0 and R = 1 on the same planned jumps and seed (noise-free peaks, paired jumps)."""
    from pipeline.synth.landing_truth import planted_effect
    from pipeline.synth.subject import VirtualSubject

    subj = VirtualSubject.from_table1(2)
    effects = {}
    for response in (0.0, 1.0):
        jumps = pd.concat(
            [
                generate_session(spec, seed=4, subject=subj).jumps_table
                for spec in session_specs(2, 0, 24, ["none", "buffer"], response)
            ],
            ignore_index=True,
        )
        effects[response] = planted_effect(jumps).set_index("joint")
    for joint in ("knee", "ankle"):
        # physics alone (R = 0) moves the peaks by a few per cent either way; R = 1 lowers
        # both by about 8 % in all (docs/validation.md "Landing torques")
        assert abs(effects[0.0].loc[joint, "effect_pct"]) < 6.0, joint
        assert -11.0 < effects[1.0].loc[joint, "effect_pct"] < -5.0, joint
