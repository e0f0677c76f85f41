"""Virtual subjects: the paper's Table-1 people as bodies to pose (docs/model.md §2, §9, §10).

A :class:`VirtualSubject` bundles what the generator needs about one person:

- anthropometry: stature H and mass from paper Table 1 (``pipeline/data/table1_subjects.toml``);
  thigh = shank = l = 0.245 H (docs/model.md §2 takes them equal), foot length 0.152 H, ankle
  height 0.039 H, ankle (and hip) spacing 0.095 H (the proportions of
  :mod:`pipeline.anthropometry`);
- the body: de Leva's (1996) segment parameters for the subject's sex on the Kinect joints
  (:class:`pipeline.synth.deleva.DeLevaBody`), not the Hanavan/Barter model of
  :mod:`pipeline.body` that the pipeline's CoM stage uses: the skeleton is posed so that the
  de Leva CoM is the simulated CoM, and the CoM stage's error against it is measured
  (docs/validation.md "CoM check");
- quiet standing: knees slightly flexed (``STANDING_KNEE_DEG`` = 176°), hips above the ankles,
  the trunk leaned forward so the CoM is ``STANDING_COM_AHEAD_M`` (3 cm) in front of them; from
  that pose the CoM–ankle distance r_stand and the CoM–hip offset
  ``c = r_stand - 2 l sin(alpha_stand / 2)`` (docs/model.md §2);
- the nominal :class:`~pipeline.model.params.ModelParams` of the pipeline's model (Table-1
  stiffnesses, this subject's l, c, foot and touchdown height).

Sex and insole size are not in the paper: sex is an assumption recorded in ``subject.json``
(``ASSUMED_SEX``; it also chooses de Leva's female or male table), the insole size is the
smallest Moticon size at least as long as the foot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pipeline.constants import GRAVITY_MPS2
from pipeline.errors import JumplabError

STANDING_KNEE_DEG = 176.0
"""Included knee angle in quiet standing (degrees): slightly flexed, as people stand."""

STANDING_COM_AHEAD_M = 0.03
"""Horizontal CoM offset in front of the ankle midpoint in quiet standing (m)."""

TOUCHDOWN_KNEE_DEG = 168.0
"""Nominal knee angle at first contact (degrees); sets the model's touchdown height."""

ASSUMED_SEX = {1: "M", 2: "F", 3: "M", 4: "F"}
"""Not reported in the paper; an assumption of the generator."""


@dataclass(frozen=True)
class VirtualSubject:
    """One virtual person (SI units). Build with :meth:`from_table1`."""

    number: int
    age_years: int
    sex: str
    height_m: float
    mass_kg: float
    foot_length_m: float
    insole_size: int
    segment_length_m: float
    ankle_height_m: float
    half_stance_width_m: float
    k1_ecc_N_per_m: float
    k1_con_N_per_m: float
    k2_ecc_Nm_per_rad: float
    k2_con_Nm_per_rad: float
    standing_knee_rad: float
    standing_lean_rad: float
    stand_x_m: float
    stand_y_m: float
    com_hip_offset_m: float
    params: Any  # pipeline.model.params.ModelParams (nominal, what the pipeline should find)
    body: Any = field(repr=False)  # pipeline.synth.deleva.DeLevaBody (the generator's, not Hanavan)
    template: dict[str, np.ndarray] = field(repr=False)  # upright joints (1, 3), lab frame

    @property
    def id(self) -> str:
        return f"S{self.number}"

    @property
    def standing_r_m(self) -> float:
        """Quiet-standing CoM–ankle distance r_stand (m)."""
        return math.hypot(self.stand_x_m, self.stand_y_m)

    @property
    def standing_com_height_m(self) -> float:
        """Quiet-standing CoM height above the floor (m)."""
        return self.ankle_height_m + self.stand_y_m

    @property
    def max_reach_m(self) -> float:
        """CoM–ankle distance with straight knees, c + 2 l (m)."""
        return self.com_hip_offset_m + 2 * self.segment_length_m

    @classmethod
    def from_table1(cls, number: int) -> VirtualSubject:
        """The virtual version of paper Table-1 subject ``number`` (1–4)."""
        from pipeline.anthropometry import (
            ANKLE_HEIGHT_FRACTION,
            FOOT_LENGTH_FRACTION,
            HIP_WIDTH_FRACTION,
            standing_pose,
        )
        from pipeline.io.moticon import INSOLE_SIZES, insole_outline_m
        from pipeline.model.params import SEGMENT_FRACTION, ModelParams, table1_subject
        from pipeline.synth.deleva import DeLevaBody
        from pipeline.synth.skeleton import solve_standing

        row = table1_subject(number)
        H, m = float(row["height_m"]), float(row["mass_kg"])
        l = SEGMENT_FRACTION * H
        foot = FOOT_LENGTH_FRACTION * H
        sizes = [s for s in INSOLE_SIZES if insole_outline_m(s)[1] >= foot]
        if not sizes:
            raise JumplabError(f"no insole size fits a {foot:.3f} m foot")
        template = standing_pose(H, foot_length_m=foot)
        sex = ASSUMED_SEX.get(number, "M")
        body = DeLevaBody.for_subject(H, m, sex, template, foot_length_m=foot, leg_segment_m=l)
        knee = math.radians(STANDING_KNEE_DEG)
        partial = dict(
            number=number,
            age_years=int(row["age_years"]),
            sex=sex,
            height_m=H,
            mass_kg=m,
            foot_length_m=foot,
            insole_size=int(sizes[0]),
            segment_length_m=l,
            ankle_height_m=ANKLE_HEIGHT_FRACTION * H,
            half_stance_width_m=HIP_WIDTH_FRACTION * H / 2,
            k1_ecc_N_per_m=float(row["k1_ecc_N_per_m"]),
            k1_con_N_per_m=float(row["k1_con_N_per_m"]),
            k2_ecc_Nm_per_rad=float(row["k2_ecc_Nm_per_rad"]),
            k2_con_Nm_per_rad=float(row["k2_con_Nm_per_rad"]),
            standing_knee_rad=knee,
        )
        lean, com = solve_standing(body, template, l, knee, STANDING_COM_AHEAD_M, partial)
        stand_x, stand_y = float(com[0]), float(com[1] - partial["ankle_height_m"])
        r_stand = math.hypot(stand_x, stand_y)
        c = r_stand - 2 * l * math.sin(knee / 2)
        touchdown_r = c + 2 * l * math.sin(math.radians(TOUCHDOWN_KNEE_DEG) / 2)
        params = ModelParams.from_subject(
            H,
            m,
            k1_ecc_N_per_m=partial["k1_ecc_N_per_m"],
            k1_con_N_per_m=partial["k1_con_N_per_m"],
            k2_ecc_Nm_per_rad=partial["k2_ecc_Nm_per_rad"],
            k2_con_Nm_per_rad=partial["k2_con_Nm_per_rad"],
            foot_length_m=foot,
            segment_length_m=l,
            com_hip_offset_m=c,
            touchdown_height_m=touchdown_r,
        )
        return cls(
            **partial,
            standing_lean_rad=lean,
            stand_x_m=stand_x,
            stand_y_m=stand_y,
            com_hip_offset_m=c,
            params=params,
            body=body,
            template=template,
        )

    def manifest(self) -> dict[str, Any]:
        """``subject.json`` content (docs/interfaces.md "Manifests")."""
        return {
            "id": self.id,
            "age_years": self.age_years,
            "sex": self.sex,
            "height_m": round(self.height_m, 4),
            "mass_kg": round(self.mass_kg, 3),
            "foot_length_m": round(self.foot_length_m, 4),
            "insole_size": self.insole_size,
            "segment_lengths_m": {
                "thigh": round(self.segment_length_m, 5),
                "shank": round(self.segment_length_m, 5),
            },
        }

    def truth(self) -> dict[str, Any]:
        """``S<i>/truth/subject.json``: what the pipeline should recover (SI units)."""
        return {
            "id": self.id,
            "table1_subject": self.number,
            "k1_ecc_N_per_m": self.k1_ecc_N_per_m,
            "k1_con_N_per_m": self.k1_con_N_per_m,
            "k2_ecc_Nm_per_rad": self.k2_ecc_Nm_per_rad,
            "k2_con_Nm_per_rad": self.k2_con_Nm_per_rad,
            "segment_length_m": self.segment_length_m,
            "com_hip_offset_m": self.com_hip_offset_m,
            "standing_knee_deg": math.degrees(self.standing_knee_rad),
            "standing_com_height_m": self.standing_com_height_m,
            "standing_com_ahead_of_ankle_m": self.stand_x_m,
            "standing_r_m": self.standing_r_m,
            "ankle_height_m": self.ankle_height_m,
            "body_weight_N": self.mass_kg * GRAVITY_MPS2,
            "model_params": {k: float(v) for k, v in vars(self.params).items()},
        }
