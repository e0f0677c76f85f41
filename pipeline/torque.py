"""Sagittal-plane (2-D) inverse dynamics of one leg: net ankle, knee and hip moments.

Hof (1992) / Newton–Euler on the chain of segments distal to each joint (docs/model.md §8, paper
eq. 19–22). For joint J with distal segments i (ankle: foot; knee: foot + shank; hip: foot +
shank + thigh)::

    M_J = -(r_P - r_J) x F - sum_i (r_i - r_J) x m_i g + sum_i (r_i - r_J) x m_i a_i
          + sum_i I_i beta_i

with CoP ``r_P``, ground reaction force ``F``, segment CoMs ``r_i``, their accelerations
``a_i``, angular accelerations ``beta_i``, inertias ``I_i`` about the segment CoM and
``g = (0, -g)`` with g = :data:`pipeline.constants.GRAVITY_MPS2`.

Convention
----------
Lab frame x forward, y up; the moments' axis is x × y (out of the page when the subject is drawn
facing right, i.e. seen from the subject's RIGHT side; the lab's z, to the subject's left, is the
opposite, see docs/interfaces.md "Lab frame"); 2-D cross product ``a x b = a_x b_y - a_y b_x``. ``M_J`` is the net moment
that the PROXIMAL segment exerts on the DISTAL segment at J, counter-clockwise (+z) positive.

Derivation: the external loads on the distal chain are the GRF at ``r_P``, gravity at each
``r_i``, the joint force at J (no moment about J) and the couple ``M_J`` from the proximal
segment. The rate of change of the chain's angular momentum about J, written with absolute
accelerations, is ``sum_i (r_i - r_J) x m_i a_i + I_i beta_i`` (valid for any reference point,
moving or not). Equating::

    M_J + (r_P - r_J) x F + sum_i (r_i - r_J) x m_i g = sum_i (r_i - r_J) x m_i a_i + I_i beta_i

which rearranges to the sum above. For a subject facing +x this makes positive values an ankle
dorsiflexor, a knee extensor and a hip flexor moment (see ``docs/torque_convention.md``).

Signal conditioning: joint positions are low-passed (zero-lag Butterworth,
:func:`pipeline.filters.lowpass`) before double differentiation, and the ground reaction force
and its moment about the lab origin (``r_P x F``, what a force plate measures) are low-passed
with the SAME cutoff. Filtering kinematics and forces differently creates spurious peaks in
the joint moments at impact (Bisseling & Hof 2006; Kristianslund et al. 2012). Filtering the
GRF moment instead of the CoP itself keeps the estimate well-behaved where the force is small
and the CoP poorly defined.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from pipeline.constants import GRAVITY_MPS2
from pipeline.errors import JumplabError
from pipeline.filters import derivative, lowpass

# segment name -> (proximal joint, distal joint)
SEGMENT_JOINTS: dict[str, tuple[str, str]] = {
    "thigh": ("hip", "knee"),
    "shank": ("knee", "ankle"),
    "foot": ("ankle", "toe"),
}
# joint -> segments distal to it
DISTAL_SEGMENTS: dict[str, tuple[str, ...]] = {
    "ankle": ("foot",),
    "knee": ("foot", "shank"),
    "hip": ("foot", "shank", "thigh"),
}
JOINTS = ("hip", "knee", "ankle", "toe")
MOMENT_COLUMNS = ["time_s", "ankle_Nm", "knee_Nm", "hip_Nm"]
KINEMATICS_COLUMNS = ["time_s"] + [f"{j}_{a}_m" for j in JOINTS for a in ("x", "y")]
FORCES_COLUMNS = ["time_s", "fx_N", "fy_N", "cop_x_m"]


@dataclass(frozen=True)
class SegmentInertia:
    """Inertial parameters of one rigid segment in the sagittal plane.

    Parameters
    ----------
    mass_kg
        Segment mass (kg).
    inertia_kgm2
        Moment of inertia about the segment CoM, axis normal to the sagittal plane (kg·m²).
    com_fraction
        CoM position along the proximal→distal joint line, as a fraction of its length from the
        proximal joint (0 = proximal joint, 1 = distal joint).
    """

    mass_kg: float
    inertia_kgm2: float
    com_fraction: float


def cross2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """z-component of the cross product of (n, 2) vectors: ``a_x b_y - a_y b_x``."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def uniform_time_axis(time_s: np.ndarray) -> tuple[np.ndarray, int | None]:
    """The uniform axis ``t0 + i dt`` (s) that ``time_s`` samples, and the index of the first
    sample that breaks it: one not after its predecessor, or whose interval differs from the
    median interval by half a sample or more (None when every interval fits).

    Times printed at a coarser precision than the rate (150 Hz to the millisecond, as in
    OpenSim's TRC files: steps of 6 and 7 ms) are read as the uniform sampling they stand for:
    the axis is the least-squares line through the samples, so it is exact up to the printing;
    a dropped sample (an interval of 2 dt) is refused.
    """
    time_s = np.asarray(time_s, dtype=float)
    n = len(time_s)
    if n < 2:
        return time_s.copy(), None
    steps = np.diff(time_s)
    median = float(np.median(steps))
    bad = ~(steps > 0) | (np.abs(steps - median) >= 0.5 * median)
    first = np.flatnonzero(bad)
    index = np.arange(n, dtype=float)
    dt, t0 = np.polyfit(index, time_s, 1)
    axis = t0 + index * dt
    return axis, (int(first[0]) + 1 if len(first) else None)


def sampling_rate_hz(time_s: np.ndarray) -> float:
    """Rate (Hz) of a uniformly sampled, strictly increasing time axis (s) of >= 3 samples
    (:func:`uniform_time_axis`). Raises :class:`JumplabError` naming the first sample that
    does not fit otherwise."""
    time_s = np.asarray(time_s, dtype=float)
    if len(time_s) < 3:
        raise JumplabError(f"need at least 3 samples, got {len(time_s)}")
    axis, i = uniform_time_axis(time_s)
    if i is not None:
        previous = f"{time_s[i - 1]:.6g} s" if i > 0 else "the start"
        raise JumplabError(
            f"time must increase in uniform steps (within half a sample), but t = "
            f"{time_s[i]:.6g} s follows {previous}",
            where=f"sample {i}",
        )
    return float(1.0 / (axis[1] - axis[0]))


def joint_moments_2d(
    time_s: np.ndarray,
    joints: dict[str, np.ndarray],
    grf_N: np.ndarray,
    cop_m: np.ndarray,
    segments: dict[str, SegmentInertia],
    *,
    lowpass_hz: float = 6.0,
) -> pd.DataFrame:
    """Net ankle, knee and hip moments (N·m) of one leg, 2-D inverse dynamics (docs/model.md §8).

    Parameters
    ----------
    time_s
        (n,) uniformly sampled, strictly increasing time (s).
    joints
        ``hip``, ``knee``, ``ankle``, ``toe``: (n, 2) positions (m), x forward, y up.
    grf_N
        (n, 2) ground reaction force on the foot (N), (F_x, F_y).
    cop_m
        (n, 2) centre of pressure (m); its y is the floor height.
    segments
        ``thigh``, ``shank``, ``foot``: :class:`SegmentInertia`.
    lowpass_hz
        Cutoff (Hz) of the zero-lag Butterworth applied to joint positions AND to the GRF and
        its moment about the origin; 0 disables filtering.

    Returns
    -------
    DataFrame with ``time_s, ankle_Nm, knee_Nm, hip_Nm``: the moment of the proximal on the
    distal segment at each joint, counter-clockwise (+z, z = x × y) positive.
    """
    time_s = np.asarray(time_s, dtype=float)
    n = len(time_s)
    rate_hz = sampling_rate_hz(time_s)
    pos: dict[str, np.ndarray] = {}
    for name in JOINTS:
        p = np.asarray(joints[name], dtype=float)
        if p.shape != (n, 2):
            raise ValueError(f"joint {name!r} has shape {p.shape}, expected ({n}, 2)")
        pos[name] = lowpass(p, rate_hz, lowpass_hz)
    grf = np.asarray(grf_N, dtype=float)
    cop = np.asarray(cop_m, dtype=float)
    if grf.shape != (n, 2) or cop.shape != (n, 2):
        raise ValueError(f"grf_N and cop_m must have shape ({n}, 2), got {grf.shape}, {cop.shape}")
    force = lowpass(grf, rate_hz, lowpass_hz)
    grf_moment_origin = lowpass(cross2(cop, grf), rate_hz, lowpass_hz)  # r_P x F about (0, 0)

    gravity = np.array([0.0, -GRAVITY_MPS2])
    com: dict[str, np.ndarray] = {}
    acc: dict[str, np.ndarray] = {}
    spin: dict[str, np.ndarray] = {}  # I_i * beta_i (N·m)
    for seg, (prox, dist) in SEGMENT_JOINTS.items():
        params = segments[seg]
        axis = pos[dist] - pos[prox]
        com[seg] = pos[prox] + params.com_fraction * axis
        acc[seg] = derivative(com[seg], rate_hz, order=2)
        angle = np.unwrap(np.arctan2(axis[:, 1], axis[:, 0]))
        beta = derivative(angle, rate_hz, order=2)
        spin[seg] = params.inertia_kgm2 * beta

    out = {"time_s": time_s}
    for joint, distal in DISTAL_SEGMENTS.items():
        r_j = pos[joint]
        # -(r_P - r_J) x F = -(r_P x F) + r_J x F
        moment = -grf_moment_origin + cross2(r_j, force)
        for seg in distal:
            m = segments[seg].mass_kg
            lever = com[seg] - r_j
            moment = moment + m * cross2(lever, acc[seg] - gravity) + spin[seg]
        out[f"{joint}_Nm"] = moment
    return pd.DataFrame(out, columns=MOMENT_COLUMNS)


# -- file inputs of `jumplab torque2d` --------------------------------------------------------


def read_numeric_csv(
    path: str | Path, required: list[str]
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Read the ``required`` columns of a comma-separated file with a header line as float64.

    Returns ``(columns, line_numbers)``: the line number in the file of every data row (blank
    lines are skipped). Extra columns are ignored. Raises :class:`JumplabError` naming the line and column of a
    missing column, an empty, non-numeric or non-finite value, or a time that does not
    increase strictly (``time_s``).
    """
    import csv

    path = Path(path)
    try:
        with open(path, encoding="utf-8", newline="") as fh:
            rows = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError) as err:
        raise JumplabError(f"cannot read the file ({err})", path=path) from None
    if not rows:
        raise JumplabError("the file is empty, expected a header line", path=path)
    header = [h.strip() for h in rows[0]]
    missing = [c for c in required if c not in header]
    if missing:
        raise JumplabError(
            f"missing column(s) {', '.join(missing)}; expected {', '.join(required)}",
            path=path,
            where="line 1",
        )
    data = [(line, row) for line, row in enumerate(rows[1:], start=2) if row]
    if len(data) < 3:
        raise JumplabError(f"expected at least 3 data lines, found {len(data)}", path=path)
    index = {c: header.index(c) for c in required}
    values = {c: np.empty(len(data)) for c in required}
    lines = np.array([line for line, _ in data])
    for k, (line, row) in enumerate(data):
        if len(row) != len(header):
            raise JumplabError(
                f"expected {len(header)} fields, found {len(row)}", path=path, where=f"line {line}"
            )
        for c, j in index.items():
            text = row[j].strip()
            try:
                v = float(text)
            except ValueError:
                found = "an empty field" if not text else repr(text)
                raise JumplabError(
                    f"expected a number, found {found}", path=path, where=f"line {line}, column {c}"
                ) from None
            if not math.isfinite(v):
                raise JumplabError(
                    f"expected a finite number, found {text!r}",
                    path=path,
                    where=f"line {line}, column {c}",
                )
            values[c][k] = v
    if "time_s" in values:
        t = values["time_s"]
        bad = np.flatnonzero(~(np.diff(t) > 0))
        if len(bad):
            line = int(lines[bad[0] + 1])
            raise JumplabError(
                f"time_s must increase strictly, but {t[bad[0] + 1]:g} follows {t[bad[0]]:g}",
                path=path,
                where=f"line {line}, column time_s",
            )
    return values, lines


def read_segments_toml(path: str | Path) -> dict[str, SegmentInertia]:
    """Read ``[thigh]``, ``[shank]``, ``[foot]`` tables of ``mass_kg`` (kg), ``inertia_kgm2``
    (kg·m² about the segment CoM) and ``com_fraction`` (from the proximal joint, 0–1)."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            doc = tomllib.load(fh)
    except OSError as err:
        raise JumplabError(f"cannot read the file ({err})", path=path) from None
    except tomllib.TOMLDecodeError as err:
        raise JumplabError(f"not valid TOML: {err}", path=path) from None
    fields = ("mass_kg", "inertia_kgm2", "com_fraction")
    extra = sorted(set(doc) - set(SEGMENT_JOINTS))
    if extra:
        raise JumplabError(
            f"unknown table, expected only {', '.join(SEGMENT_JOINTS)}",
            path=path,
            where=f"[{extra[0]}]",
        )
    out: dict[str, SegmentInertia] = {}
    for seg in SEGMENT_JOINTS:
        table = doc.get(seg)
        if not isinstance(table, dict):
            raise JumplabError(
                f"missing table [{seg}] with keys {', '.join(fields)}", path=path, where=f"[{seg}]"
            )
        unknown = sorted(set(table) - set(fields))
        if unknown:
            raise JumplabError(
                f"unknown key, expected {', '.join(fields)}",
                path=path,
                where=f"key {seg}.{unknown[0]}",
            )
        vals: dict[str, float] = {}
        for key in fields:
            where = f"key {seg}.{key}"
            if key not in table:
                raise JumplabError("missing key", path=path, where=where)
            v = table[key]
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise JumplabError(f"expected a finite number, found {v!r}", path=path, where=where)
            if v < 0 or (key == "com_fraction" and v > 1):
                limits = "between 0 and 1" if key == "com_fraction" else "zero or positive"
                raise JumplabError(
                    f"expected a value {limits}, found {v!r}", path=path, where=where
                )
            vals[key] = float(v)
        out[seg] = SegmentInertia(**vals)
    return out
