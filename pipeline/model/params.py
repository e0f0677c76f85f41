"""Parameters of the VS-SLIP landing model (docs/model.md §1–6).

:class:`ModelParams` is a frozen dataclass whose fields are exactly the keys of a model TOML
file. The dataclass itself only checks what every simulation needs (positive mass, lengths and
stiffnesses, finite numbers, ``foot_heel_m <= foot_toe_m``); :meth:`ModelParams.from_toml` and
:meth:`ModelParams.from_subject` additionally require a physical foot (heel behind, toe in front
of the ankle) and a downward landing velocity, and raise :class:`~pipeline.errors.JumplabError`
naming the file and key. Tests may therefore build special cases (CoP pinned at the ankle,
``foot_heel_m = foot_toe_m = 0``) directly with the constructor.

Anthropometric defaults of :meth:`ModelParams.from_subject` (H = stature):

- thigh = shank = ``SEGMENT_FRACTION`` · H = 0.245 H (Winter 2009 / de Leva 1996: thigh 0.245 H,
  shank 0.246 H; docs/model.md §2 takes them equal);
- ankle (lateral malleolus) height above the floor ``ANKLE_HEIGHT_FRACTION`` · H = 0.039 H
  (Winter 2009);
- quiet-standing CoM height above the floor ``STANDING_COM_FRACTION`` · H = 0.56 H (de Leva
  1996, docs/model.md §10), with straight knees (alpha = pi) during quiet standing, so the
  CoM–hip offset is ``c = (0.56 - 0.039) H - 2 l``;
- CoM height above the ankle at touchdown = ``TOUCHDOWN_FRACTION`` · standing r = 0.98 r_stand
  (knees slightly flexed at first contact, about 155° for the default proportions);
- foot length ``FOOT_LENGTH_FRACTION`` · H = 0.152 H (Winter 2009); heel at -0.25 L_foot and toe
  at +0.75 L_foot relative to the ankle (docs/model.md §1).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import MISSING, asdict, dataclass, fields
from importlib import resources
from pathlib import Path
from typing import Any

from pipeline.errors import JumplabError

SEGMENT_FRACTION = 0.245
ANKLE_HEIGHT_FRACTION = 0.039
STANDING_COM_FRACTION = 0.56
TOUCHDOWN_FRACTION = 0.98
FOOT_LENGTH_FRACTION = 0.152
HEEL_FRACTION = -0.25
TOE_FRACTION = 0.75


@dataclass(frozen=True)
class ModelParams:
    """Everything one VS-SLIP landing simulation needs (SI units; docs/model.md §1–6).

    Attributes
    ----------
    mass_kg
        Body mass m (kg).
    segment_length_m
        Thigh = shank length l (m), docs/model.md §2.
    com_hip_offset_m
        Offset c of the CoM above the hip line (m): leg length L = r - c (docs/model.md §2).
    touchdown_height_m
        CoM height above the ankle at touchdown, y0 (m).
    vy0_mps
        Vertical CoM velocity at touchdown (m/s, negative = downward).
    foot_heel_m, foot_toe_m
        CoP bounds u_min, u_max relative to the ankle along x (m), docs/model.md §1.
    k1_ecc_N_per_m, k1_con_N_per_m
        Bone axial stiffness k1 in descent (eccentric) and ascent (concentric) (N/m).
    k2_ecc_Nm_per_rad, k2_con_Nm_per_rad
        Knee torsional stiffness k2 in descent and ascent (N·m/rad).
    k_j
        Force-compensation gain (dimensionless), docs/model.md §5; paper 0.25.
    f
        Buffer damping coefficient (1/m), docs/model.md §5; paper 10.
    k_f
        Buffer time coefficient (1/s), docs/model.md §5; paper 1.5.
    horizon_s
        Simulated time after touchdown T (s), docs/model.md §6.
    settle_speed_mps
        Settled when |x'| is below this at T (m/s), docs/model.md §6.
    min_knee_angle_deg
        The leg has collapsed when the knee angle falls below this (degrees), docs/model.md §6.
    damping_ratio
        Ascent damping D = 2 · damping_ratio · sqrt(k_bar m) (docs/model.md §3 uses 1, critical
        damping); 0 switches damping off (energy checks).
    descent_damping_ratio
        Descent damping D_d = 2 · descent_damping_ratio · sqrt(k_td m), k_td the eccentric
        stiffness at touchdown (docs/model.md §3: 0 in the paper's model; the virtual human
        uses it to respond to belt control, :func:`pipeline.synth.trial.landing_params`).
    fade_speed_mps
        In descent the eccentric stiffness fades into the concentric one as the leg's
        shortening speed -r' falls below this (m/s, smoothstep), so that the force does not jump
        at the lowest point (docs/model.md §3: 0, the paper's switch; the virtual human's
        force-velocity response, :func:`pipeline.synth.trial.landing_params`).
    """

    mass_kg: float
    segment_length_m: float
    com_hip_offset_m: float
    touchdown_height_m: float
    vy0_mps: float
    foot_heel_m: float
    foot_toe_m: float
    k1_ecc_N_per_m: float
    k1_con_N_per_m: float
    k2_ecc_Nm_per_rad: float
    k2_con_Nm_per_rad: float
    k_j: float = 0.25
    f: float = 10.0
    k_f: float = 1.5
    horizon_s: float = 2.0
    settle_speed_mps: float = 0.05
    min_knee_angle_deg: float = 60.0
    damping_ratio: float = 1.0
    descent_damping_ratio: float = 0.0
    fade_speed_mps: float = 0.0

    def __post_init__(self) -> None:
        for fld in fields(self):
            value = getattr(self, fld.name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise TypeError(f"ModelParams.{fld.name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"ModelParams.{fld.name} must be finite, got {value!r}")
            object.__setattr__(self, fld.name, float(value))
        for name in _POSITIVE:
            if getattr(self, name) <= 0:
                raise ValueError(f"ModelParams.{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("k_j", "f", "k_f", "damping_ratio", "com_hip_offset_m", "fade_speed_mps"):
            if getattr(self, name) < 0:
                raise ValueError(f"ModelParams.{name} must be >= 0, got {getattr(self, name)!r}")
        if self.foot_heel_m > self.foot_toe_m:
            raise ValueError("ModelParams.foot_heel_m must not be in front of foot_toe_m")
        if not 0 < self.min_knee_angle_deg < 180:
            raise ValueError("ModelParams.min_knee_angle_deg must be in (0, 180)")

    # -- derived quantities --------------------------------------------------------------------
    @property
    def collapse_radius_m(self) -> float:
        """CoM–ankle distance at the minimum knee angle (m): r = c + 2 l sin(alpha_min / 2)."""
        half = math.radians(self.min_knee_angle_deg) / 2
        return self.com_hip_offset_m + 2 * self.segment_length_m * math.sin(half)

    def replace(self, **changes: float) -> ModelParams:
        """A copy with some fields changed (same checks as the constructor)."""
        return ModelParams(**{**asdict(self), **changes})

    # -- TOML ----------------------------------------------------------------------------------
    @classmethod
    def from_toml(cls, path: str | Path) -> ModelParams:
        """Read a model TOML file (flat keys = field names, SI units) and validate it."""
        path = Path(path)
        try:
            with path.open("rb") as fh:
                raw = tomllib.load(fh)
        except FileNotFoundError:
            raise JumplabError("file not found", path=path) from None
        except tomllib.TOMLDecodeError as err:
            raise JumplabError(f"not valid TOML ({err})", path=path) from None
        return cls.from_mapping(raw, path=path)

    @classmethod
    def from_mapping(cls, raw: dict[str, Any], *, path: str | Path | None = None) -> ModelParams:
        """Build from a dict of field values, raising JumplabError naming the bad key."""
        known = {fld.name: fld for fld in fields(cls)}
        for key in raw:
            if key not in known:
                raise JumplabError(
                    f"unknown key (expected one of {', '.join(known)})",
                    path=path,
                    where=f"key {key}",
                )
        values: dict[str, float] = {}
        for name, fld in known.items():
            if name not in raw:
                if fld.default is MISSING:
                    raise JumplabError("required key is missing", path=path, where=f"key {name}")
                continue
            value = raw[name]
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise JumplabError(
                    f"expected a number, got {value!r}", path=path, where=f"key {name}"
                )
            if not math.isfinite(value):
                raise JumplabError("expected a finite number", path=path, where=f"key {name}")
            values[name] = float(value)
        _check_physical(values, path)
        try:
            return cls(**values)
        except ValueError as err:
            key = str(err).split()[0].removeprefix("ModelParams.")
            raise JumplabError(str(err), path=path, where=f"key {key}") from None

    def to_toml(self, path: str | Path) -> Path:
        """Write the parameters as a flat TOML file (atomic), readable by :meth:`from_toml`."""
        from pipeline.io.atomic import write_text

        lines = ["# VS-SLIP landing model parameters (SI units; model.md §1-6)"]
        lines += [f"{name} = {value!r}" for name, value in asdict(self).items()]
        return write_text(path, "\n".join(lines) + "\n")

    # -- from anthropometry --------------------------------------------------------------------
    @classmethod
    def from_subject(
        cls,
        height_m: float,
        mass_kg: float,
        *,
        k1_ecc_N_per_m: float,
        k1_con_N_per_m: float,
        k2_ecc_Nm_per_rad: float,
        k2_con_Nm_per_rad: float,
        foot_length_m: float | None = None,
        segment_length_m: float | None = None,
        com_hip_offset_m: float | None = None,
        touchdown_height_m: float | None = None,
        vy0_mps: float = -1.0,
        **other: float,
    ) -> ModelParams:
        """Parameters for a subject from stature and mass (module docstring for the defaults).

        Parameters
        ----------
        height_m, mass_kg
            Stature (m) and body mass (kg).
        k1_*, k2_*
            Stiffnesses (N/m, N·m/rad), e.g. from paper Table 1 or the stiffness stage.
        foot_length_m
            Foot length (m); default 0.152 H. Heel -0.25, toe +0.75 of it (docs/model.md §1).
        segment_length_m, com_hip_offset_m, touchdown_height_m
            Override the anthropometric defaults (m).
        vy0_mps
            Vertical landing velocity (m/s, negative).
        **other
            Any remaining field (``k_j``, ``f``, ``k_f``, ``horizon_s``, ...).
        """
        where = "subject"
        if not (0.5 < height_m < 2.6):
            raise JumplabError(f"height_m = {height_m!r} is not a human stature", where=where)
        if not (10 < mass_kg < 300):
            raise JumplabError(f"mass_kg = {mass_kg!r} is not a human body mass", where=where)
        l = SEGMENT_FRACTION * height_m if segment_length_m is None else segment_length_m
        r_stand = (STANDING_COM_FRACTION - ANKLE_HEIGHT_FRACTION) * height_m
        c = r_stand - 2 * l if com_hip_offset_m is None else com_hip_offset_m
        y0 = TOUCHDOWN_FRACTION * r_stand if touchdown_height_m is None else touchdown_height_m
        foot = FOOT_LENGTH_FRACTION * height_m if foot_length_m is None else foot_length_m
        values = dict(
            mass_kg=mass_kg,
            segment_length_m=l,
            com_hip_offset_m=c,
            touchdown_height_m=y0,
            vy0_mps=vy0_mps,
            foot_heel_m=HEEL_FRACTION * foot,
            foot_toe_m=TOE_FRACTION * foot,
            k1_ecc_N_per_m=k1_ecc_N_per_m,
            k1_con_N_per_m=k1_con_N_per_m,
            k2_ecc_Nm_per_rad=k2_ecc_Nm_per_rad,
            k2_con_Nm_per_rad=k2_con_Nm_per_rad,
            **other,
        )
        return cls.from_mapping(values)

    @classmethod
    def for_table1_subject(cls, subject_id: int, **overrides: float) -> ModelParams:
        """Parameters for one of the paper's Table-1 subjects (1–4), anthropometric defaults."""
        subject = table1_subject(subject_id)
        return cls.from_subject(
            subject["height_m"],
            subject["mass_kg"],
            k1_ecc_N_per_m=subject["k1_ecc_N_per_m"],
            k1_con_N_per_m=subject["k1_con_N_per_m"],
            k2_ecc_Nm_per_rad=subject["k2_ecc_Nm_per_rad"],
            k2_con_Nm_per_rad=subject["k2_con_Nm_per_rad"],
            **overrides,
        )


_POSITIVE = (
    "mass_kg",
    "segment_length_m",
    "touchdown_height_m",
    "k1_ecc_N_per_m",
    "k1_con_N_per_m",
    "k2_ecc_Nm_per_rad",
    "k2_con_Nm_per_rad",
    "horizon_s",
    "settle_speed_mps",
)


def _check_physical(values: dict[str, float], path: str | Path | None) -> None:
    """Checks beyond the constructor's for user-supplied parameters (JumplabError per key)."""
    checks = [
        ("foot_heel_m", lambda v: v < 0, "the heel must be behind the ankle (< 0 m)"),
        ("foot_toe_m", lambda v: v > 0, "the toe must be in front of the ankle (> 0 m)"),
        ("vy0_mps", lambda v: v < 0, "the landing velocity must point down (< 0 m/s)"),
    ]
    for key, ok, problem in checks:
        if key in values and not ok(values[key]):
            raise JumplabError(f"{problem}, got {values[key]!r}", path=path, where=f"key {key}")
    for key in _POSITIVE:
        if key in values and values[key] <= 0:
            raise JumplabError(
                f"expected a positive number, got {values[key]!r}", path=path, where=f"key {key}"
            )
    if "touchdown_height_m" in values and "segment_length_m" in values:
        c = values.get("com_hip_offset_m", 0.0)
        leg = values["touchdown_height_m"] - c
        if leg <= 0 or leg > 2 * values["segment_length_m"] * (1 + 1e-9):
            raise JumplabError(
                "touchdown_height_m - com_hip_offset_m must be a leg length in "
                f"(0, 2 segment_length_m], got {leg!r} m",
                path=path,
                where="key touchdown_height_m",
            )


# -- paper Table 1 ---------------------------------------------------------------------------
def table1_subjects() -> list[dict[str, float]]:
    """The paper's four Table-1 subjects (``pipeline/data/table1_subjects.toml``), SI units."""
    text = resources.files("pipeline").joinpath("data/table1_subjects.toml").read_text("utf-8")
    return tomllib.loads(text)["subjects"]


def table1_subject(subject_id: int) -> dict[str, float]:
    """One Table-1 subject by its number (1–4)."""
    for subject in table1_subjects():
        if subject["id"] == subject_id:
            return subject
    raise JumplabError(f"no Table-1 subject {subject_id!r} (expected 1-4)")
