"""The generator's de Leva body (pipeline.synth.deleva): Table 4 as typed, on the Kinect joints,
and how far it is from the pipeline's Hanavan body on the same skeleton."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.anthropometry import FOOT_LENGTH_FRACTION, standing_pose
from pipeline.body import BodyModel
from pipeline.synth.deleva import SEGMENTS, DeLevaBody

# Other rows of de Leva (1996) Table 4 for the same segments (other endpoints), (female, male):
# length (mm), CoM from the first endpoint (%), transverse radius of gyration (%). The same
# segment's CoM and radius in millimetres must come out of both rows.
OTHER_ROWS = {
    # kind: (the typed row's reference, other row: length, CoM %, r_trans %, reference)
    "head": ("origin", (200.2, 203.3), (58.94, 59.76), (35.9, 37.6), "origin"),  # VERT-MIDG
    "trunk": ("other", (614.8, 603.3), (49.64, 51.38), (29.2, 30.6), "other"),  # CERV-MIDH
    "hand": ("origin", (78.0, 86.2), (74.74, 79.00), (45.4, 51.3), "origin"),  # WJC-MET3
    "shank": ("origin", (432.3, 434.0), (44.16, 44.59), (26.7, 24.9), "origin"),  # KJC-LMAL
}


def _body(sex: str, height_m: float = 1.75, mass_kg: float = 70.0):
    foot = FOOT_LENGTH_FRACTION * height_m
    template = standing_pose(height_m, foot_length_m=foot)
    return DeLevaBody.for_subject(height_m, mass_kg, sex, template, foot_length_m=foot), template


@pytest.mark.parametrize(("kind", "k"), [(kind, k) for kind in OTHER_ROWS for k in (0, 1)])
def test_typed_rows_agree_with_de_levas_rows_for_other_endpoints(kind, k):
    ref, length, com, r_trans, other_ref = OTHER_ROWS[kind]
    row = SEGMENTS[kind]

    def com_mm(length_mm, pct, reference):  # CoM distance from the shared endpoint
        share = pct / 100.0
        return length_mm * (share if reference == "origin" else 1.0 - share)

    typed = com_mm(row.length_mm[k], row.com_pct[k], ref)
    assert typed == pytest.approx(com_mm(length[k], com[k], other_ref), abs=0.3)
    radius = row.length_mm[k] * row.r_trans_pct[k] / 100
    assert radius == pytest.approx(length[k] * r_trans[k] / 100, abs=0.6)


@pytest.mark.parametrize("sex", ["F", "M"])
def test_masses_are_table_4_shares_of_the_body_mass(sex):
    body, _ = _body(sex, mass_kg=80.0)
    masses = {s.name: s.mass_kg for s in body.segments}
    assert sum(masses.values()) == pytest.approx(80.0, rel=1e-12)
    # Table 4: thigh 14.78 % (F) / 14.16 % (M), head 6.68 % / 6.94 %; female shares sum to 99.99
    thigh, head, total = (14.78, 6.68, 99.99) if sex == "F" else (14.16, 6.94, 100.0)
    assert masses["thigh_left"] == pytest.approx(80.0 * thigh / total, rel=1e-9)
    assert masses["head"] == pytest.approx(80.0 * head / total, rel=1e-9)
    assert masses["thigh_left"] == masses["thigh_right"]


def test_segment_coms_sit_where_table_4_puts_them():
    body, tpl = _body("M")
    marks = body.landmarks(tpl)
    coms = body.segment_coms(tpl)
    hip, knee = tpl["HIP_LEFT"][0], tpl["KNEE_LEFT"][0]
    np.testing.assert_allclose(coms["thigh_left"][0], hip + 0.4095 * (knee - hip), atol=1e-12)
    # head: VERT at the stature on the NECK -> HEAD line; CERV 242.9 / 1741 of it below
    assert marks["VERT"][0, 1] == pytest.approx(1.75, abs=1e-9)
    assert marks["VERT"][0, 1] - marks["CERV"][0, 1] == pytest.approx(242.9 / 1741 * 1.75)
    # foot: between heel and toe, above the sole and below the ankle
    foot, ankle = coms["foot_left"][0], tpl["ANKLE_LEFT"][0]
    length = FOOT_LENGTH_FRACTION * 1.75
    assert -0.25 * length < foot[0] - ankle[0] < 0.75 * length
    assert 0.0 < foot[1] < ankle[1]
    # every segment's CoM lies on the segment, between its endpoints
    for s in body.segments:
        a, b, c = marks[s.origin][0], marks[s.other][0], coms[s.name][0]
        assert np.linalg.norm(c - a) + np.linalg.norm(b - c) == pytest.approx(np.linalg.norm(b - a))


@pytest.mark.parametrize("sex", ["F", "M"])
@pytest.mark.parametrize(("height", "mass"), [(1.55, 48.0), (1.75, 70.0), (1.90, 95.0)])
def test_standing_com_height_within_the_adult_range(sex, height, mass):
    # whole-body CoM of upright adults: 0.55-0.57 of stature (de Leva 1996, Winter 2009)
    body, tpl = _body(sex, height, mass)
    assert 0.55 <= body.com(tpl)[0, 1] / height <= 0.575


@pytest.mark.parametrize("sex", ["F", "M"])
def test_hanavan_and_de_leva_differ_by_millimetres_to_centimetres(sex):
    """The com stage's body is not the generator's: a check between them is not circular."""
    height, mass = 1.75, 70.0
    body, tpl = _body(sex, height, mass)
    foot = FOOT_LENGTH_FRACTION * height
    hanavan = BodyModel.for_subject(height, mass, foot_length_m=foot)
    dy = hanavan.com(tpl)[0, 1] - body.com(tpl)[0, 1]
    assert -0.02 < dy < -0.003  # Barter's lighter thighs: the Hanavan CoM stands lower
    # a deep landing: knees at 120°, trunk leaning 30° forward
    squat = standing_pose(
        height,
        knee_angle_rad=math.radians(120),
        trunk_lean_rad=math.radians(30),
        foot_length_m=foot,
    )
    dx = hanavan.com(squat)[0, 0] - body.com(squat)[0, 0]
    assert -0.02 < dx < -0.003  # de Leva's heavier thighs and trunk lean further forward


def test_summary_feeds_the_inverse_dynamics_layout():
    from pipeline.torque_session import leg_segments

    body, _ = _body("M", mass_kg=70.0)
    legs = leg_segments(body.summary(), "left")
    thigh = body.lengths_m["thigh"]
    assert legs["thigh"].mass_kg == pytest.approx(0.1416 * 70.0)
    # about the lateral axis: de Leva's transverse radius, 32.9 % of the thigh (M)
    assert legs["thigh"].inertia_kgm2 == pytest.approx(0.1416 * 70.0 * (0.329 * thigh) ** 2)
    assert legs["shank"].com_fraction == pytest.approx(0.4395)
    assert 0.0 < legs["foot"].com_fraction < 1.0


def test_unknown_sex_is_refused():
    from pipeline.errors import JumplabError

    tpl = standing_pose(1.7)
    with pytest.raises(JumplabError, match="sex"):
        DeLevaBody.for_subject(1.7, 60.0, "X", tpl, foot_length_m=0.26)
