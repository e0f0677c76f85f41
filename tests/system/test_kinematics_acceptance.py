"""Acceptance on a generated study: the orchestrator's session chain (ingest → align →
com → sync → events → landings) against the generator's truth (``truth/jumps.csv``).

The generator's body is de Leva's (``pipeline.synth.deleva``), not the com stage's Hanavan/Barter
model, so the CoM limits below hold the model difference as well as the measurement's errors:
the measured numbers (seeds 0-1, four subjects) and why each limit is where it is are in
docs/validation.md "CoM check"."""

import numpy as np
import pandas as pd
import pytest

from pipeline.runner import run_session
from pipeline.session import load_study
from pipeline.synth.study import write_study

KINECT_FRAME_S = 1 / 30
MATCH_S = 0.1  # a detected touchdown this close to a true one is that jump
SESSIONS: list = []  # (session folder, run_session result), filled by the fixture


@pytest.fixture(scope="module")
def matched(tmp_path_factory):
    """(pairs of detected/true jumps, counts of missed and invented jumps) over the study."""
    root = tmp_path_factory.mktemp("study")
    study = load_study(write_study(root, subjects=[1], vertical=3, forward=6, mcap=False, seed=7))
    rows, missed, invented = [], 0, 0
    for subject_id, folders in study.session_dirs.items():
        for folder in folders:
            result = run_session(
                folder,
                root / "out" / folder.name,
                subject=study.subjects[subject_id],
                until="landings",
            )
            assert not result.error, result.error
            SESSIONS.append((folder, result))
            table = result.result("landings").landings.table
            truth = pd.read_csv(folder / "truth" / "jumps.csv")
            used = set()
            for _, true in truth.iterrows():
                gap = np.abs(table["touchdown_s"].to_numpy() - true["touchdown_kinect_s"])
                i = int(np.argmin(gap)) if len(gap) else -1
                if i < 0 or gap[i] > MATCH_S:
                    missed += 1
                    continue
                used.add(i)
                rows.append((table.iloc[i], true))
            invented += len(table) - len(used)
    return rows, missed, invented


@pytest.mark.slow
def test_no_missed_or_invented_jumps(matched):
    rows, missed, invented = matched
    assert len(rows) == 9 and missed == 0 and invented == 0


@pytest.mark.slow
def test_touchdown_time_within_one_kinect_frame(matched):
    rows, _, _ = matched
    err = [r["touchdown_s"] - t["touchdown_kinect_s"] for r, t in rows]
    assert np.median(np.abs(err)) < KINECT_FRAME_S


@pytest.mark.slow
def test_touchdown_state_recovered(matched):
    rows, _, _ = matched
    x0 = [r["x0_m"] - t["x0_m"] for r, t in rows]
    vx0 = [r["vx0_mps"] - t["vx0_mps"] for r, t in rows]
    y0 = [r["y0_m"] - t["y0_m"] for r, t in rows]
    vy0 = [r["vy0_mps"] - t["vy0_mps"] for r, t in rows]
    assert np.median(np.abs(x0)) < 0.015
    assert np.median(np.abs(vx0)) < 0.05
    # the Hanavan CoM stands about 9 mm (men) to 13 mm (women) below the de Leva truth
    assert -0.020 < np.median(y0) < 0.0
    # vy0 is the velocity at the detected touchdown, ~4 ms before the generator's: +g 4 ms
    assert np.median(np.abs(vy0)) < 0.08
    assert all(r["type"] == t["type"] for r, t in rows)


@pytest.mark.slow
def test_com_check_against_the_insole_force(matched):
    rows, _, _ = matched
    rmse = {int(t["observed_stable"]): [] for _, t in rows}
    for r, t in rows:
        assert r["com_grf_note"] == "" and np.isfinite(r["com_grf_rmse_m"])
        rmse[int(t["observed_stable"])].append(r["com_grf_rmse_m"])
    # stable landings: the Kinect's 6 Hz low-pass and joint noise, a few mm (median 4.0 mm,
    # largest 11.8 mm on seeds 0-1); after a step or a fall the force integration drifts too
    assert np.median(rmse[1]) < 0.007 and max(rmse[1]) < 0.015
    assert max(rmse[0]) < 0.050


@pytest.mark.slow
def test_observed_labels_agree_with_truth(matched):
    rows, _, _ = matched
    agree = np.mean([r["observed_stable"] == t["observed_stable"] for r, t in rows])
    assert agree >= 0.97
    # the study must hold both kinds of landing for the check to mean anything
    assert {int(t["observed_stable"]) for _, t in rows} == {0, 1}


@pytest.mark.slow
def test_clock_offset_and_standing_com_height(matched):
    import json

    assert SESSIONS
    for folder, result in SESSIONS:
        truth = json.loads((folder / "truth" / "session.json").read_text())
        clock = result.result("sync").clock
        assert abs(clock.offset_s - truth["clock"]["insole_to_kinect_offset_s"]) < 0.010
        t0, t1 = result.result("align").frame.standing_s
        standing = result.result("com").series.sliced(t0, t1)["com_m"][:, 1]
        height = float(np.nanmedian(standing))
        assert height == pytest.approx(truth["standing_com_height_m"], rel=0.02)
        # not the generator's body: the Hanavan CoM of the same skeleton stands lower
        # (docs/validation.md "CoM check": 8-13 mm; with the measurement's own error 7-16 mm)
        assert -0.020 < height - truth["standing_com_height_m"] < -0.003
