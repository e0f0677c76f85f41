"""Session-level inverse dynamics: per-leg ankle, knee and hip moments over every landing and
their landing-phase peaks (docs/model.md §8).

Inputs per leg (``s`` = left / right), sagittal plane (lab x forward, y up; z dropped):

- kinematics: the UNFILTERED lab-frame joints on the Kinect grid with short gaps bridged
  (:func:`pipeline.com.grid_joints`), HIP_s, KNEE_s, ANKLE_s and FOOT_s (the Kinect FOOT joint,
  near the toes, is the torque core's ``toe``), put on a 100 Hz grid by cubic splines;
- segments: thigh_s, shank_s, foot_s of the fitted Hanavan model (mass, CoM fraction along the
  proximal→distal joint line, transverse inertia about the lateral axis);
- vertical GRF: that foot's insole normal force, linearly resampled onto the grid and put on
  the subject's weight scale (:func:`force_scale`): ``(F - offset/2) m g / S`` with the standing
  force ``S`` (offset removed) and the unloaded reading ``offset`` of the jump's own force
  landing (docs/model.md §14 step 1), or ``F m g / W`` with the session's quiet-standing weight
  ``W`` when the jump has no quiet standing before it. Insole gains are off by a few per cent
  per session (docs/validation.md "Landing torques"); the moments scale with them;
- horizontal GRF: the insoles measure no shear, so the total is the whole-body ``F_x = m a_x``
  (docs/model.md §8) with ``a_x`` the second derivative of the Hanavan CoM of the filtered
  joints, shared between the feet in proportion to their normal force (none while the total
  normal force is under ``min_force_N``);
- CoP: the insole's along-foot coordinate ``s`` (``{s}_cop`` column 0, normalised [-0.5, 0.5],
  heel negative) placed on the heel→toe axis of the skeleton: ``cop_x = ankle_x + (s + 0.5 -
  HEEL_SHARE) L e_x`` with ``e`` the horizontal FOOT_s − ANKLE_s direction and ``L`` the insole
  length (:func:`pipeline.io.moticon.insole_outline_m`); under the ankle when the force is low.

Filtering (docs/model.md §8): every input is low-passed ONCE, all with the same cut-off
``cutoff_hz`` (the -3 dB point of the zero-lag Butterworth, :func:`pipeline.filters.lowpass`):
the joints on the 100 Hz grid (hence the CoM and ``F_x``), each foot's normal force and its
moment about the origin (``cop_x F_y``; the CoP is their ratio). Kinematics and forces filtered
differently give spurious moment peaks at impact (Bisseling & Hof 2006, Kristianslund et al.
2012). ``cutoff_hz = 0`` filters nothing.

Moments come from :func:`pipeline.torque.joint_moments_2d` (the same code as ``jumplab
torque2d``): the moment of the proximal on the distal segment, counter-clockwise positive in the
x-y plane (seen from the subject's right, docs/torque_convention.md), i.e. ankle dorsiflexor,
knee extensor and hip flexor > 0. Their landing-phase peaks: :mod:`pipeline.torque_peaks`.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from pipeline.filters import lowpass
from pipeline.landings import LandingSet, bridge_insole_gaps, quiet_standing_weight_N
from pipeline.timeseries import TimeSeries
from pipeline.torque import SegmentInertia, joint_moments_2d

SIDES = ("left", "right")
HEEL_SHARE = 0.25
GRID_RATE_HZ = 100.0
WINDOW_START_S = -0.2
WINDOW_STOP_S = 2.0
PAD_S = 0.5
"""Extra seconds on either side of each window, so the filter has room."""
MIN_FORCE_N = 20.0
"""Normal force (N) under which a foot carries no horizontal force and no CoP."""
HORIZONTAL_FORCES = ("com_direction", "com_acceleration")
"""How the horizontal GRF is estimated (docs/model.md §8): along the line from each foot's CoP
on the floor to the whole-body CoM, ``F_x = F_y (x_com - x_cop) / y_com`` (no moment about the
CoM; needs positions only), or ``F_x = m a_x`` from the CoM's second derivative (paper eq. 19)."""


def leg_segments(segments: Mapping[str, Mapping], side: str) -> dict[str, SegmentInertia]:
    """Thigh, shank and foot of one leg as :class:`SegmentInertia` (kg, kg·m², fraction) from
    Hanavan segment parameters in the :meth:`pipeline.body.BodyModel.summary` layout."""
    out = {}
    for seg in ("thigh", "shank", "foot"):
        p = segments[f"{seg}_{side}"]
        out[seg] = SegmentInertia(
            mass_kg=float(p["mass_kg"]),
            inertia_kgm2=float(p["inertia_kgm2"][1]),  # transverse: about the lateral axis
            com_fraction=float(p["com_fraction"]),
        )
    return out


def split_horizontal_force(
    fx_total_N: np.ndarray,
    fy_left_N: np.ndarray,
    fy_right_N: np.ndarray,
    *,
    min_force_N: float = MIN_FORCE_N,
) -> tuple[np.ndarray, np.ndarray]:
    """Share the whole-body horizontal GRF (N) between the feet in proportion to their normal
    force (N); both shares are 0 where the total normal force is under ``min_force_N``."""
    fy_left = np.clip(np.nan_to_num(fy_left_N), 0.0, None)
    fy_right = np.clip(np.nan_to_num(fy_right_N), 0.0, None)
    total = fy_left + fy_right
    loaded = total >= min_force_N
    share = np.divide(fy_left, total, out=np.zeros_like(total), where=loaded)
    fx_left = np.where(loaded, fx_total_N * share, 0.0)
    fx_right = np.where(loaded, fx_total_N * (1.0 - share), 0.0)
    return fx_left, fx_right


def cop_x_m(
    ankle: np.ndarray,
    foot: np.ndarray,
    cop_along: np.ndarray,
    force_N: np.ndarray,
    insole_length_m: float,
    *,
    min_force_N: float = MIN_FORCE_N,
) -> np.ndarray:
    """Lab-frame CoP x (m) of one foot from its normalised along-foot insole CoP (module
    docstring); ankle/foot (n, 3) lab positions (m); under the ankle when the force is low."""
    axis = np.asarray(foot, float) - np.asarray(ankle, float)
    with np.errstate(invalid="ignore", divide="ignore"):
        e_x = axis[:, 0] / np.hypot(axis[:, 0], axis[:, 2])
    s = np.asarray(cop_along, float)
    x = ankle[:, 0] + (s + 0.5 - HEEL_SHARE) * insole_length_m * e_x
    loaded = np.nan_to_num(force_N) >= min_force_N
    return np.where(loaded, x, ankle[:, 0])


@dataclass(frozen=True)
class LandingInputs:
    """One landing's unfiltered inputs on the padded 100 Hz grid (s since touchdown)."""

    time_s: np.ndarray
    joints: dict[str, np.ndarray]  # all body-model joints, (n, 3) m, lab frame
    force_N: dict[str, np.ndarray]  # per side, normal force >= 0 (NaN = missing)
    cop_x_m: dict[str, np.ndarray]  # per side, lab-frame CoP x from the unfiltered inputs
    info: dict
    horizontal_N: dict[str, np.ndarray] | None = None  # per side, when measured (not estimated)


def session_inputs(results: Mapping) -> tuple[TimeSeries, TimeSeries, int, float]:
    """The torque inputs of a session from its stage results (``ingest``, ``align``, ``com``,
    ``sync``): the body model's joints on the Kinect grid, gaps bridged, not filtered (m); the
    synced insoles; the insole size (subject.json, else the export's header); the mass (kg)."""
    from pipeline.com import model_joints, unfiltered_model_joints

    session, com = results["ingest"].session, results["com"]
    raw = unfiltered_model_joints(
        results["align"].kinect_lab, com.body, com.series.info["com_parameters"]
    )
    joints = TimeSeries(raw.time, {name: raw.joints[name] for name in model_joints(com.body)})
    size = session.subject.insole_size or session.insoles.info.get("insole_size")
    return joints, results["sync"].insoles, size, session.subject.mass_kg


def landing_inputs(
    joints: TimeSeries,
    insoles: TimeSeries,
    landings: LandingSet,
    *,
    insole_size: int,
    mass_kg: float,
) -> list[LandingInputs]:
    """Per landing, the unfiltered inputs of :func:`landing_curve` (module docstring), the
    forces on the weight scale of :func:`force_scale` (``info["force_scale"]``).

    ``joints``: the lab-frame joints on the Kinect grid, gaps bridged, not filtered (s, m);
    ``insoles``: ``{s}_force_N`` (N) and ``{s}_cop`` (normalised) on the Kinect clock.
    """
    from pipeline.io.moticon import insole_outline_m

    _, insole_length = insole_outline_m(insole_size)
    bridged = bridge_insole_gaps(
        insoles.select([f"{s}_{c}" for s in SIDES for c in ("force_N", "cop")])
    )
    n_pad = int(round(PAD_S * GRID_RATE_HZ))
    n0 = int(round(-WINDOW_START_S * GRID_RATE_HZ))
    n1 = int(round(WINDOW_STOP_S * GRID_RATE_HZ))
    rel = np.arange(-n0 - n_pad, n1 + n_pad + 1) / GRID_RATE_HZ

    @functools.cache
    def session_weight_N() -> float | None:
        return quiet_standing_weight_N(bridged)

    out = []
    for td, window in zip(landings.table["touchdown_s"], landings.windows, strict=True):
        landing = window.info.get("insole_landing")
        jump = landing.info if landing is not None else {}
        if jump.get("standing_force_N", 0) > 0:  # the jump's own standing before it
            gain, offset = force_scale(mass_kg, jump["standing_force_N"], jump["force_offset_N"])
        else:
            gain, offset = force_scale(mass_kg, session_weight_N())
        inputs = inputs_on_grid(
            joints, bridged, float(td) + rel, insole_length, rel, dict(window.info), gain, offset
        )
        out.append(inputs)
    return out


def force_scale(
    mass_kg: float, standing_N: float | None, offset_N: float = 0.0
) -> tuple[float, float]:
    """(gain, offset per foot in N) that put the insoles' normal forces on the subject's
    weight: ``F_scaled = (F - offset) gain`` with ``gain = m g / standing_N`` and the unloaded
    reading ``offset_N`` (N, both feet) split between the feet (module docstring; docs/model.md
    §14 step 1). ``standing_N``: the insoles' standing force, offset removed (a jump's own
    standing), or the session's quiet-standing weight with ``offset_N`` 0; without a positive
    one (NaN, 0): the forces as read."""
    from pipeline.constants import GRAVITY_MPS2

    if standing_N is None or not standing_N > 0:
        return float("nan"), 0.0
    return mass_kg * GRAVITY_MPS2 / float(standing_N), 0.5 * float(offset_N)


def inputs_on_grid(
    joints: TimeSeries,
    bridged_insoles: TimeSeries,
    grid: np.ndarray,
    insole_length_m: float,
    time_s: np.ndarray,
    info: dict,
    force_gain: float,
    force_offset_N: float,
) -> LandingInputs:
    """The unfiltered inputs (module docstring) at the clock times ``grid`` (s), labelled with
    ``time_s`` (s since touchdown for a landing; the clock time for a whole session), the
    normal forces scaled by :func:`force_scale`'s ``force_gain`` (NaN: as read) and
    ``force_offset_N`` (N per foot); ``info["force_scale"]`` records the gain."""
    pos = spline_resampled(joints, joints.channels, grid)
    frc = bridged_insoles.resampled(grid)
    gain = 1.0 if np.isnan(force_gain) else force_gain
    force = {s: np.clip((frc[f"{s}_force_N"] - force_offset_N) * gain, 0.0, None) for s in SIDES}
    cop = {
        s: cop_x_m(
            pos[f"ANKLE_{s.upper()}"],
            pos[f"FOOT_{s.upper()}"],
            frc[f"{s}_cop"][:, 0],
            force[s],
            insole_length_m,
        )
        for s in SIDES
    }
    return LandingInputs(time_s, pos, force, cop, {**info, "force_scale": force_gain})


def landing_curve(
    inputs: LandingInputs,
    body,
    *,
    mass_kg: float,
    cutoff_hz: float,
    horizontal_force: str,
    min_force_N: float = MIN_FORCE_N,
) -> TimeSeries:
    """Per-leg ankle/knee/hip moments (N·m) of one landing, all inputs low-passed at
    ``cutoff_hz`` (module docstring), on the window's grid (-0.2 to 2.0 s since touchdown).

    ``body``: the fitted :class:`~pipeline.body.BodyModel` (segments and whole-body CoM);
    ``horizontal_force``: one of :data:`HORIZONTAL_FORCES` (ignored when the inputs carry a
    measured horizontal force). Channels ``{s}_ankle_Nm, {s}_knee_Nm, {s}_hip_Nm, {s}_fx_N,
    {s}_fy_N, {s}_cop_x_m``; ``info``: the landing window's, plus ``cutoff_hz``.
    """
    t = inputs.time_s
    # every input low-passed in one call (columns with the same gaps filtered together); the
    # moment of the normal force about the origin is filtered like the force
    raw = {
        **{("joint", name): v for name, v in inputs.joints.items()},
        **{("fy", s): inputs.force_N[s] for s in SIDES},
        **{("moment", s): inputs.cop_x_m[s] * inputs.force_N[s] for s in SIDES},
    }
    low = _lowpass_together(raw, cutoff_hz)
    joints = {name: low["joint", name] for name in inputs.joints}
    fy = {s: low["fy", s] for s in SIDES}
    cop = {}
    for s in SIDES:
        moment = low["moment", s]
        loaded = np.nan_to_num(fy[s]) >= min_force_N
        cop[s] = np.where(
            loaded, moment / np.where(loaded, fy[s], 1.0), joints[f"ANKLE_{s.upper()}"][:, 0]
        )
    fx = _horizontal(
        inputs, joints, fy, cop, body, mass_kg, cutoff_hz, horizontal_force, min_force_N
    )
    segments = body.summary()
    keep = slice(int(round(PAD_S * GRID_RATE_HZ)), len(t) - int(round(PAD_S * GRID_RATE_HZ)))
    data: dict[str, np.ndarray] = {}
    for s in SIDES:
        S = s.upper()
        legs = {
            "hip": joints[f"HIP_{S}"][:, :2],
            "knee": joints[f"KNEE_{S}"][:, :2],
            "ankle": joints[f"ANKLE_{S}"][:, :2],
            "toe": joints[f"FOOT_{S}"][:, :2],
        }
        moments = joint_moments_2d(
            t,
            legs,
            np.column_stack([fx[s], fy[s]]),
            np.column_stack([cop[s], np.zeros_like(cop[s])]),
            leg_segments(segments, s),
            lowpass_hz=0.0,  # every input is low-passed above, once
        )
        for j in ("ankle", "knee", "hip"):
            data[f"{s}_{j}_Nm"] = moments[f"{j}_Nm"].to_numpy()[keep]
        data[f"{s}_fx_N"] = fx[s][keep]
        data[f"{s}_fy_N"] = fy[s][keep]
        data[f"{s}_cop_x_m"] = cop[s][keep]
    units = {k: k.rsplit("_", 1)[1].replace("Nm", "N·m") for k in data}
    return TimeSeries(t[keep], data, units, [], {**inputs.info, "cutoff_hz": cutoff_hz})


def _lowpass_together(arrays: dict, cutoff_hz: float) -> dict:
    """:func:`~pipeline.filters.lowpass` of every array (first axis time, on the window grid),
    in one call on their columns side by side: the same numbers as one call per array."""
    flat = [np.asarray(v, dtype=float).reshape(len(v), -1) for v in arrays.values()]
    low = lowpass(np.concatenate(flat, axis=1), GRID_RATE_HZ, cutoff_hz)
    out, start = {}, 0
    for (key, v), f in zip(arrays.items(), flat, strict=True):
        out[key] = low[:, start : start + f.shape[1]].reshape(np.shape(v))
        start += f.shape[1]
    return out


def _horizontal(inputs, joints, fy, cop, body, mass_kg, cutoff_hz, how, min_force_N):
    """Each foot's horizontal GRF (N) on the grid (:data:`HORIZONTAL_FORCES`)."""
    from scipy.interpolate import CubicSpline

    if inputs.horizontal_N is not None:
        return {s: lowpass(inputs.horizontal_N[s], GRID_RATE_HZ, cutoff_hz) for s in SIDES}
    if how not in HORIZONTAL_FORCES:
        raise ValueError(f"horizontal_force must be one of {HORIZONTAL_FORCES}, not {how!r}")
    com = body.com(joints)
    if how == "com_direction":
        out = {}
        for s in SIDES:
            loaded = np.nan_to_num(fy[s]) >= min_force_N
            with np.errstate(invalid="ignore", divide="ignore"):
                slope = (com[:, 0] - cop[s]) / com[:, 1]
            out[s] = np.where(loaded, fy[s] * slope, 0.0)
        return out
    t = inputs.time_s
    ok = np.isfinite(com[:, 0])
    acc_x = np.full(len(t), np.nan)
    if ok.sum() >= 4:
        acc_x[ok] = CubicSpline(t[ok], com[ok, 0])(t[ok], 2)
    left, right = split_horizontal_force(
        mass_kg * acc_x, fy["left"], fy["right"], min_force_N=min_force_N
    )
    return {"left": left, "right": right}


def spline_resampled(
    ts: TimeSeries, names: Sequence[str], time_s: np.ndarray
) -> dict[str, np.ndarray]:
    """Channels ``names`` of ``ts`` at ``time_s`` (s) by cubic-spline interpolation (C2, so second derivatives are smooth), NaN
    where linear interpolation would be NaN (outside the record, next to a missing sample)."""
    from scipy.interpolate import CubicSpline

    linear = ts.select(names).resampled(time_s)
    span = (ts.time >= time_s[0] - 0.5) & (ts.time <= time_s[-1] + 0.5)
    t = ts.time[span]
    out = {}
    for name in names:
        values = np.asarray(ts[name], float)[span]
        good = np.isfinite(values).all(axis=1)
        bad = ~np.isfinite(linear[name]).all(axis=1)
        if good.sum() < 4:
            out[name] = np.full(linear[name].shape, np.nan)
            continue
        fitted = CubicSpline(t[good], values[good], axis=0)(time_s)
        fitted[bad] = np.nan
        out[name] = fitted
    return out
