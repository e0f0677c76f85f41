"""Issue-16 acceptance on a generated study (several minutes).

``jumplab simulate --subjects 1,2 --forward 60 --seed 31`` then ``jumplab study``: three clusters
per subject, and at least 90 % of each subject's stable uncontrolled forward jumps in the
cluster of their target (truth/jumps.csv ``target_m``); the touchdown vy0 unbiased within
0.01 m/s over the forward and over the vertical landings (unit: the landing; measured +0.003
and -0.009 m/s, docs/validation.md "CoM check"). Skipped unless JUMPLAB_ACCEPTANCE=1
(it costs minutes on two cores): ``JUMPLAB_ACCEPTANCE=1 python -m pytest -n 0
tests/system/test_clusters_acceptance.py``.
"""

import os

import pandas as pd
import pytest

from tests.common import invoke, stage_dir

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(
        os.environ.get("JUMPLAB_ACCEPTANCE") != "1", reason="set JUMPLAB_ACCEPTANCE=1 (minutes)"
    ),
]


def test_clusters_recover_the_targets(tmp_path):
    from pipeline.engine.chain import stored_results
    from pipeline.stages import STUDY_STAGES

    data, out = tmp_path / "data", tmp_path / "out"
    args = ["--subjects", "1,2", "--forward", "60", "--seed", "31", "--no-mcap"]
    res = invoke("simulate", "--out", str(data), *args)
    assert res.exit_code == 0, res.output
    res = invoke("study", str(data / "study.toml"), "--out", str(out), "--until", "clusters")
    assert res.exit_code == 0, res.output
    centres = pd.read_csv(stage_dir(out / "study", "clusters") / "clusters.csv")
    assert centres.groupby("subject")["cluster"].nunique().to_dict() == {"S1": 3, "S2": 3}
    result = stored_results(out / "study", STUDY_STAGES)["clusters"]
    for subject, clustered in result.by_subject.items():
        truth = pd.read_csv(data / subject / "forward_none" / "truth" / "jumps.csv")
        table = clustered.table.merge(truth[["jump", "target_m"]], on="jump", validate="1:1")
        stable = table[table["clustered"]]
        # each target's cluster: the one most of its stable jumps fall in
        home = stable.groupby("target_m")["cluster"].agg(lambda c: c.mode().iloc[0])
        assert home.nunique() == 3, (subject, home.to_dict())
        share = (stable["cluster"].to_numpy() == home.loc[stable["target_m"]].to_numpy()).mean()
        assert share >= 0.9, (subject, share)
    # touchdown vy0 against the truth, each detected landing matched to its true touchdown
    errors = {"forward": [], "vertical": []}
    for session in sorted(data.glob("S*/*/truth/jumps.csv")):
        folder = session.parent.parent
        truth = pd.read_csv(session)
        unit = out / folder.parent.name / folder.name
        found = pd.read_csv(stage_dir(unit, "landings") / "landings.csv")
        for _, true in truth.iterrows():
            gap = (found["touchdown_s"] - true["touchdown_kinect_s"]).abs()
            if gap.min() <= 0.1:
                errors[true["type"]].append(found.loc[gap.idxmin(), "vy0_mps"] - true["vy0_mps"])
    for kind, e in errors.items():
        assert len(e) >= (110 if kind == "forward" else 38), (kind, len(e))
        assert abs(sum(e) / len(e)) <= 0.01, (kind, sum(e) / len(e))
