"""The generator's body: de Leva's (1996) segment parameters on the Kinect joints (docs/model.md §16).

The pipeline's CoM stage uses Hanavan's solids with Barter's masses (:mod:`pipeline.body`,
docs/model.md §10). So that the CoM stage is checked against a body it does not share, the
generator poses its skeleton and writes its truth with a different anthropometric source:

    de Leva P. (1996) Adjustments to Zatsiorsky-Seluyanov's segment inertia parameters.
    J Biomech 29(9):1223-1230, Table 4.

Per segment and sex, Table 4 gives the mean length between two endpoints (mm, for de Leva's
samples of mean stature 1735 mm (F) and 1741 mm (M)), the mass (% of body mass), the position of
the CoM along the line from the first endpoint (the "origin") to the second (% of the length)
and the radii of gyration (% of the length) about the sagittal (front-back), transverse
(left-right) and longitudinal axes. The values below are typed from Table 4 (the rows named in
``SEGMENTS``; where the table offers alternative endpoints, the row whose endpoints the Kinect
skeleton has); the pipeline's Hanavan code is not used to make them.

Mapping onto the K4ABT joints (``s`` = LEFT or RIGHT; "template" is the generator's upright
skeleton, :func:`pipeline.anthropometry.standing_pose`):

==========  ==============================  ==================================================
segment     de Leva endpoints (Table 4 row) Kinect
==========  ==============================  ==================================================
head        VERT -> CERV (head and neck,    both on the NECK -> HEAD line: VERT where that
            alternative row)                line reaches the stature in the template, CERV
                                            (C7) de Leva's VERT-CERV length (as a share of
                                            stature) below it
trunk       MIDS -> MIDH (alternative row)  mid-point of SHOULDER_LEFT/RIGHT -> mid-point of
                                            HIP_LEFT/RIGHT (K4ABT shoulders and hips are
                                            joint centres)
upper_arm   SJC -> EJC                      SHOULDER_s -> ELBOW_s
forearm     EJC -> WJC                      ELBOW_s -> WRIST_s
hand        WJC -> DAC3 (alternative row)   WRIST_s -> HANDTIP_s (K4ABT HANDTIP: the tip of
                                            the middle finger)
thigh       HJC -> KJC                      HIP_s -> KNEE_s
shank       KJC -> AJC (alternative row)    KNEE_s -> ANKLE_s (K4ABT ANKLE: ankle joint
                                            centre)
foot        HEEL -> TTIP                    fixed in the foot's sagittal frame from ANKLE_s
                                            and FOOT_s: HEEL 0.25 foot lengths behind the
                                            ankle, TTIP 0.75 in front (the model's heel and
                                            toe, docs/model.md §1), both at the template
                                            FOOT joint's height above the sole (de Leva's
                                            HEEL, the heel's most posterior point, and TTIP
                                            lie above the floor)
==========  ==============================  ==================================================

Female masses sum to 99.99 % in Table 4; all masses are scaled to sum to the body mass. The
trunk is one rigid segment here (the generator's spine does not bend), so Table 4's whole-trunk
row is used rather than its three sub-segments.

Whole-body CoM: ``sum(m_i r_i) / M`` over the 14 segments (docs/model.md §10's formula, other
segments). How far it lies from the Hanavan CoM of the same skeleton: docs/validation.md
"CoM check".
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np

from pipeline.errors import JumplabError


@dataclass(frozen=True)
class TableRow:
    """One row of de Leva's Table 4: its endpoints, then (female, male) pairs of the length (mm),
    mass (% of body mass), CoM from the first endpoint (% of the length) and radii of gyration
    about the sagittal, transverse and longitudinal axes (% of the length)."""

    endpoints: tuple[str, str]
    length_mm: tuple[float, float]
    mass_pct: tuple[float, float]
    com_pct: tuple[float, float]
    r_sag_pct: tuple[float, float]
    r_trans_pct: tuple[float, float]
    r_long_pct: tuple[float, float]


#: de Leva (1996) Table 4, the rows used (module docstring), keyed by segment kind.
SEGMENTS: dict[str, TableRow] = {
    "head": TableRow(
        ("VERT", "CERV"),
        (243.7, 242.9),
        (6.68, 6.94),
        (48.41, 50.02),
        (27.1, 30.3),
        (29.5, 31.5),
        (26.1, 26.1),
    ),
    "trunk": TableRow(
        ("MIDS", "MIDH"),
        (497.9, 515.5),
        (42.57, 43.46),
        (37.82, 43.10),
        (37.9, 38.4),
        (36.1, 35.8),
        (18.2, 19.7),
    ),
    "upper_arm": TableRow(
        ("SJC", "EJC"),
        (275.1, 281.7),
        (2.55, 2.71),
        (57.54, 57.72),
        (27.8, 28.5),
        (26.0, 26.9),
        (14.8, 15.8),
    ),
    "forearm": TableRow(
        ("EJC", "WJC"),
        (264.3, 268.9),
        (1.38, 1.62),
        (45.59, 45.74),
        (26.1, 27.6),
        (25.7, 26.5),
        (9.4, 12.1),
    ),
    "hand": TableRow(
        ("WJC", "DAC3"),
        (170.1, 187.9),
        (0.56, 0.61),
        (34.27, 36.24),
        (24.4, 28.8),
        (20.8, 23.5),
        (15.4, 18.4),
    ),
    "thigh": TableRow(
        ("HJC", "KJC"),
        (368.5, 422.2),
        (14.78, 14.16),
        (36.12, 40.95),
        (36.9, 32.9),
        (36.4, 32.9),
        (16.2, 14.9),
    ),
    "shank": TableRow(
        ("KJC", "AJC"),
        (438.6, 440.3),
        (4.81, 4.33),
        (43.52, 43.95),
        (26.7, 25.1),
        (26.3, 24.6),
        (9.2, 10.2),
    ),
    "foot": TableRow(
        ("HEEL", "TTIP"),
        (228.3, 258.1),
        (1.29, 1.37),
        (40.14, 44.15),
        (29.9, 25.7),
        (27.9, 24.5),
        (13.9, 12.4),
    ),
}
#: Mean stature (mm) of de Leva's samples, (female, male): the head's VERT-CERV share of it.
STATURE_MM = (1735.0, 1741.0)
SEX_INDEX = {"F": 0, "M": 1}

#: Kinect endpoints of each segment: landmark names of :meth:`DeLevaBody.landmarks`.
_KINECT = {
    "head": ("VERT", "CERV"),
    "trunk": ("MIDS", "MIDH"),
    "upper_arm": ("SHOULDER_{S}", "ELBOW_{S}"),
    "forearm": ("ELBOW_{S}", "WRIST_{S}"),
    "hand": ("WRIST_{S}", "HANDTIP_{S}"),
    "thigh": ("HIP_{S}", "KNEE_{S}"),
    "shank": ("KNEE_{S}", "ANKLE_{S}"),
    "foot": ("HEEL_{S}", "TTIP_{S}"),
}
_SIDES = ("LEFT", "RIGHT")


@dataclass(frozen=True)
class DeLevaSegment:
    """One segment: Kinect endpoints, mass (kg), CoM share from the origin, radii (shares)."""

    name: str
    kind: str
    origin: str
    other: str
    mass_kg: float
    com_fraction: float
    radii: tuple[float, float, float]  # r_sag, r_trans, r_long as shares of the length


def _sagittal_frame(ankle: np.ndarray, foot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors (n, 3) along ANKLE -> FOOT in x-y and that vector turned 90° towards +y."""
    d = np.atleast_2d(np.asarray(foot, float) - np.asarray(ankle, float))
    d = d.copy()
    d[:, 2] = 0.0
    e = d / np.linalg.norm(d, axis=-1, keepdims=True)
    n = np.stack([-e[:, 1], e[:, 0], np.zeros(len(e))], axis=-1)
    return e, n


@dataclass(frozen=True)
class DeLevaBody:
    """A subject's de Leva body on the Kinect joints (module docstring). Build with
    :meth:`for_subject`.

    ``head_axis_share``: VERT and CERV as ``NECK + share (HEAD - NECK)``; ``foot_points``: HEEL
    and TTIP as ``ANKLE + a e + b n`` (m) in the foot's sagittal frame (``e`` along ANKLE -> FOOT,
    ``n`` that turned 90° up); ``lengths_m``: per segment kind, the distance between its Kinect
    endpoints in the template (thigh and shank: the posed skeleton's), and ``ankle_foot``.
    """

    sex: str
    height_m: float
    mass_kg: float
    segments: tuple[DeLevaSegment, ...]
    head_axis_share: tuple[float, float]
    foot_points: tuple[tuple[float, float], tuple[float, float]]
    lengths_m: dict[str, float]

    @classmethod
    def for_subject(
        cls,
        height_m: float,
        mass_kg: float,
        sex: str,
        template: Mapping[str, np.ndarray],
        *,
        foot_length_m: float,
        leg_segment_m: float | None = None,
    ) -> DeLevaBody:
        """The body of a subject of stature ``height_m`` (m), mass ``mass_kg`` (kg) and ``sex``
        (``"F"`` or ``"M"``) on the upright ``template`` skeleton (name -> (1, 3), m, lab frame,
        floor at y = 0) with feet ``foot_length_m`` (m) long. ``leg_segment_m`` (m): thigh and
        shank length of the posed skeleton, for :meth:`summary` (default: the template's)."""
        from pipeline.model.params import HEEL_FRACTION, TOE_FRACTION

        if sex not in SEX_INDEX:
            raise JumplabError(f"sex must be 'F' or 'M' for de Leva's tables, got {sex!r}")
        k = SEX_INDEX[sex]
        paired = {kind: 1 if kind in ("head", "trunk") else 2 for kind in SEGMENTS}
        total_pct = sum(row.mass_pct[k] * paired[kind] for kind, row in SEGMENTS.items())
        segs = []
        for kind, row in SEGMENTS.items():
            a, b = _KINECT[kind]
            for S in ("",) if paired[kind] == 1 else _SIDES:
                segs.append(
                    DeLevaSegment(
                        name=f"{kind}_{S.lower()}" if S else kind,
                        kind=kind,
                        origin=a.format(S=S),
                        other=b.format(S=S),
                        mass_kg=mass_kg * row.mass_pct[k] / total_pct,
                        com_fraction=row.com_pct[k] / 100.0,
                        radii=(
                            row.r_sag_pct[k] / 100,
                            row.r_trans_pct[k] / 100,
                            row.r_long_pct[k] / 100,
                        ),
                    )
                )
        neck = np.asarray(template["NECK"], float)[0]
        head = np.asarray(template["HEAD"], float)[0]
        s_vert = (height_m - neck[1]) / (head[1] - neck[1])
        head_len = SEGMENTS["head"].length_mm[k] / STATURE_MM[k] * height_m
        s_cerv = s_vert - head_len / float(np.linalg.norm(head - neck))
        ankle = np.asarray(template["ANKLE_LEFT"], float)[:1]
        foot = np.asarray(template["FOOT_LEFT"], float)[:1]
        e, n = _sagittal_frame(ankle, foot)
        rise = float(foot[0, 1] - ankle[0, 1])  # the FOOT joint's height relative to the ankle
        points = tuple(
            (float(p @ e[0]), float(p @ n[0]))
            for p in (
                np.array([share * foot_length_m, rise, 0.0])
                for share in (HEEL_FRACTION, TOE_FRACTION)
            )
        )
        body = cls(sex, float(height_m), float(mass_kg), tuple(segs), (s_vert, s_cerv), points, {})
        marks = body.landmarks(template)
        lengths = {
            s.kind: float(np.linalg.norm(marks[s.other][0] - marks[s.origin][0]))
            for s in body.segments
        }
        if leg_segment_m is not None:
            lengths["thigh"] = lengths["shank"] = float(leg_segment_m)
        lengths["ankle_foot"] = float(np.linalg.norm(foot - ankle))
        return replace(body, lengths_m=lengths)

    def landmarks(self, joints: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The joints (name -> (n, 3), m) plus de Leva's endpoints that are not Kinect joints:
        ``VERT``, ``CERV``, ``MIDS``, ``MIDH``, ``HEEL_s``, ``TTIP_s`` (module docstring)."""
        out = {name: np.atleast_2d(np.asarray(v, float)) for name, v in joints.items()}
        neck, head = out["NECK"], out["HEAD"]
        out["VERT"] = neck + self.head_axis_share[0] * (head - neck)
        out["CERV"] = neck + self.head_axis_share[1] * (head - neck)
        out["MIDS"] = 0.5 * (out["SHOULDER_LEFT"] + out["SHOULDER_RIGHT"])
        out["MIDH"] = 0.5 * (out["HIP_LEFT"] + out["HIP_RIGHT"])
        for S in _SIDES:
            ankle = out[f"ANKLE_{S}"]
            e, n = _sagittal_frame(ankle, out[f"FOOT_{S}"])
            for mark, (a, b) in zip(("HEEL", "TTIP"), self.foot_points, strict=True):
                out[f"{mark}_{S}"] = ankle + a * e + b * n
        return out

    def segment_coms(self, joints: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """CoM (n, 3), m, of every segment, by name."""
        marks = self.landmarks(joints)
        return {
            s.name: marks[s.origin] + s.com_fraction * (marks[s.other] - marks[s.origin])
            for s in self.segments
        }

    def com(self, joints: Mapping[str, np.ndarray]) -> np.ndarray:
        """Whole-body CoM (n, 3), m, in the joints' frame: sum(m_i r_i) / M."""
        coms = self.segment_coms(joints)
        total = sum(s.mass_kg * coms[s.name] for s in self.segments)
        return total / sum(s.mass_kg for s in self.segments)

    def summary(self) -> dict[str, dict[str, object]]:
        """Mass (kg), length (m), CoM share and principal inertias (kg m²) per segment, in the
        layout of :meth:`pipeline.body.BodyModel.summary`: inertias about the long axis (de
        Leva's longitudinal radius), the lateral axis (transverse radius) and the front-back
        axis (sagittal radius), each ``m (r L)²`` with L = ``lengths_m`` of the kind.

        ``com_fraction`` is the share along the segment's Kinect endpoints; for the foot, whose
        CoM is off the ANKLE -> FOOT line, the share of its projection on that line.
        """
        out = {}
        for s in self.segments:
            length = self.lengths_m[s.kind]
            frac = s.com_fraction
            if s.kind == "foot":
                (heel, _), (toe, _) = self.foot_points
                frac = (heel + frac * (toe - heel)) / self.lengths_m["ankle_foot"]
            r_sag, r_trans, r_long = (r * length for r in s.radii)
            out[s.name] = {
                "mass_kg": s.mass_kg,
                "length_m": length,
                "solid_length_m": length,
                "solid": "de Leva",
                "com_fraction": frac,
                "inertia_kgm2": [s.mass_kg * r**2 for r in (r_long, r_trans, r_sag)],
            }
        return out
