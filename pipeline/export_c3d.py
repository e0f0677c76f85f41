"""Export a processed session as a C3D file (ezc3d) for Visual3D, Mokka, Vicon Nexus, OpenSim.

Contents (docs/interfaces.md "C3D and OpenSim"):

- **points**: the Kinect joints of the ``com`` stage (filtered, lab frame, gaps bridged), named
  as the Azure Kinect joints (``PELVIS``, ``KNEE_LEFT``...), in mm at the Kinect rate
  (``POINT:RATE``); a frame without a joint is NaN (ezc3d writes residual -1).
- **analogs** at ``ANALOG:RATE = POINT:RATE x ratio`` (C3D needs an integer ratio; the smallest
  one whose rate is not below the insoles' own): per foot ``L_FORCE``/``R_FORCE`` (N, insole
  normal force), ``L_COP_X``, ``L_COP_Y`` (mm, lab CoP on the floor), then the channels of two
  force platforms ``FX1 FY1 FZ1 MX1 MY1 MZ1`` (left) and ``...2`` (right), N and N·mm. The
  insoles (on the Kinect clock, ``sync``) are resampled linearly onto the analog grid; a
  missing sample is 0.
- **force platforms** (``FORCE_PLATFORM:TYPE`` 2, one per foot): virtual plates covering that
  foot's half of the belt, axes those of the file, origin at the plate's centre on the floor;
  channels the ground reaction force on the foot and its moment about the centre, so a C3D
  tool computes the GRF vector and the CoP. The insoles measure no shear: ``FX = FY = 0``.
- **events**: per foot ``Foot Off`` (takeoff) and ``Foot Strike`` (touchdown), context
  ``Left``/``Right``, times since the first frame.

Axes: the file's frame is right-handed, z up: (X, Y, Z) = (lab x, lab z, lab y) = (forward,
left, up), the same as the MCAP scene's (the lab frame, x forward, y up, z left, is
left-handed). ``JUMPLAB:TIME_ZERO_S`` is the Kinect-clock time (s) of the first frame.
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from pipeline.errors import JumplabError
from pipeline.io.channels import JOINT_NAMES
from pipeline.timeseries import TimeSeries

SIDES = ("left", "right")
PREFIX = {"left": "L", "right": "R"}
CONTEXT = {"left": "Left", "right": "Right"}
EVENT_LABELS = {"takeoff": "Foot Off", "touchdown": "Foot Strike"}
PLATE_HALF_WIDTH_MM = 500.0
"""Lateral extent (mm) of each virtual plate, from the belt's midline to one side."""
PLATE_MARGIN_MM = 200.0
"""The plates reach this far (mm) beyond the CoP's forward range."""


def lab_to_c3d(p_lab_m: np.ndarray) -> np.ndarray:
    """Lab (x fwd, y up, z left; m) -> C3D (X fwd, Y left, Z up; mm), (..., 3)."""
    p = np.asarray(p_lab_m, dtype=float)
    return 1000.0 * p[..., [0, 2, 1]]


def analog_ratio(point_rate_hz: float, insole_rate_hz: float) -> int:
    """The smallest integer ``k`` with ``k * point_rate_hz >= insole_rate_hz`` (C3D's analog
    rate must be an integer multiple of the point rate)."""
    return max(1, math.ceil(insole_rate_hz / point_rate_hz - 1e-9))


def jump_events(jumps: Sequence) -> list[tuple[str, str, float]]:
    """(context, label, Kinect-clock time s) of every foot's takeoff and touchdown of
    ``jumps`` (:class:`pipeline.events.Jump`); a side's own time, else the jump's."""
    out = []
    for jump in jumps:
        for side in SIDES:
            for kind, label in EVENT_LABELS.items():
                t = getattr(jump, f"{side}_{kind}_s", None)
                t = getattr(jump, f"{kind}_s") if t is None else t
                if t is not None and np.isfinite(t):
                    out.append((CONTEXT[side], label, float(t)))
    return sorted(out, key=lambda e: e[2])


def _plate(side: str, cop_mm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(corners (3, 4) mm, centre (3,) mm) of one foot's virtual plate in the file's axes."""
    x = cop_mm[:, 0][np.isfinite(cop_mm[:, 0])]
    lo, hi = (x.min(), x.max()) if len(x) else (0.0, 0.0)
    x0, x1 = lo - PLATE_MARGIN_MM, hi + PLATE_MARGIN_MM
    y0, y1 = (0.0, PLATE_HALF_WIDTH_MM) if side == "left" else (-PLATE_HALF_WIDTH_MM, 0.0)
    corners = np.array([[x1, y1, 0.0], [x0, y1, 0.0], [x0, y0, 0.0], [x1, y0, 0.0]]).T
    return corners, corners.mean(axis=1)


def _set(c3d, group: str, name: str, value) -> None:
    """Set a parameter, keeping its declared type when the group already has it."""
    params = c3d["parameters"]
    if group in params and name in params[group]:
        params[group][name]["value"] = value
    else:
        c3d.add_parameter(group, name, value)


def export_session_c3d(
    out_path: str | Path,
    *,
    joints_lab: TimeSeries,
    forces: TimeSeries | None,
    jumps: Sequence = (),
    metadata: dict[str, str] | None = None,
) -> dict[str, int]:
    """Write the session as C3D (atomically, module docstring); counts of points, frames,
    analog channels, analog frames, platforms and events.

    ``joints_lab``: Kinect joints (n, 3), m, lab frame, uniformly sampled (the ``com`` series);
    ``forces``: :func:`pipeline.qc.lab_forces` (``{side}_force_N``, ``{side}_cop_m``), same
    clock, or None (no analogs, no platforms); ``jumps``: the ``events`` stage's jumps.
    """
    import ezc3d

    from pipeline.torque import sampling_rate_hz

    names = [n for n in JOINT_NAMES if n in joints_lab]
    if not names:
        raise JumplabError("the session has no Kinect joints to export")
    point_rate = sampling_rate_hz(joints_lab.time)
    t0 = float(joints_lab.time[0])
    n_frames = len(joints_lab)
    c3d = ezc3d.c3d()
    points = np.ones((4, len(names), n_frames))
    for k, name in enumerate(names):
        points[:3, k, :] = lab_to_c3d(np.asarray(joints_lab[name], float)).T
    c3d["parameters"]["POINT"]["RATE"]["value"] = [point_rate]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = names
    c3d["parameters"]["POINT"]["DESCRIPTIONS"]["value"] = ["Azure Kinect joint"] * len(names)
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    c3d["data"]["points"] = points
    counts = {"points": len(names), "frames": n_frames, "analogs": 0, "platforms": 0}
    sides = [s for s in SIDES if forces is not None and f"{s}_cop_m" in forces]
    if sides:
        insole_rate = 1.0 / float(np.median(np.diff(forces.time)))
        ratio = analog_ratio(point_rate, insole_rate)
        grid = t0 + np.arange(n_frames * ratio) / (point_rate * ratio)
        on_grid = forces.select([f"{s}_{c}" for s in sides for c in ("force_N", "cop_m")])
        sampled = on_grid.resampled(grid)
        labels, units, descriptions, rows = [], [], [], []
        feet = []
        for s in sides:
            p = PREFIX[s]
            f = np.nan_to_num(np.clip(sampled[f"{s}_force_N"], 0.0, None))
            cop = lab_to_c3d(sampled[f"{s}_cop_m"])
            labels += [f"{p}_FORCE", f"{p}_COP_X", f"{p}_COP_Y"]
            units += ["N", "mm", "mm"]
            descriptions += [f"{s} insole normal force", f"{s} CoP forward", f"{s} CoP left"]
            rows += [f, np.nan_to_num(cop[:, 0]), np.nan_to_num(cop[:, 1])]
            feet.append((s, f, cop))
        channel, plates = [], []
        for k, (s, f, cop) in enumerate(feet, start=1):
            corners, centre = _plate(s, cop)
            force = np.column_stack([np.zeros_like(f), np.zeros_like(f), f])
            lever = np.nan_to_num(cop - centre) * (f > 0)[:, None]
            moment = np.cross(lever, force)
            first = len(labels) + 1
            labels += [f"{a}{k}" for a in ("FX", "FY", "FZ", "MX", "MY", "MZ")]
            units += ["N"] * 3 + ["Nmm"] * 3
            descriptions += [f"{s} plate {a}" for a in ("Fx", "Fy", "Fz", "Mx", "My", "Mz")]
            rows += [force[:, 0], force[:, 1], force[:, 2], *moment.T]
            channel.append(list(range(first, first + 6)))
            plates.append(corners)
        c3d["parameters"]["ANALOG"]["RATE"]["value"] = [point_rate * ratio]
        c3d["parameters"]["ANALOG"]["LABELS"]["value"] = labels
        c3d["parameters"]["ANALOG"]["UNITS"]["value"] = units
        c3d["parameters"]["ANALOG"]["DESCRIPTIONS"]["value"] = descriptions
        c3d["data"]["analogs"] = np.array(rows)[np.newaxis]
        fp = c3d["parameters"]["FORCE_PLATFORM"]
        fp["USED"]["value"] = [len(plates)]
        fp["TYPE"]["value"] = [2] * len(plates)
        fp["ZERO"]["value"] = [1, 0]
        fp["CORNERS"]["value"] = np.stack(plates, axis=2)
        fp["ORIGIN"]["value"] = np.zeros((3, len(plates)))
        fp["CHANNEL"]["value"] = np.array(channel).T
        fp["CAL_MATRIX"]["value"] = np.zeros((6, 6, len(plates)))
        counts.update(analogs=len(labels), analog_frames=len(grid), platforms=len(plates))
    events = jump_events(jumps)
    for context, label, t in events:
        since = t - t0
        minutes = math.floor(since / 60.0)
        c3d.add_event([minutes, since - 60.0 * minutes], context, label, label.lower())
    counts["events"] = len(events)
    _set(c3d, "JUMPLAB", "TIME_ZERO_S", [t0])
    for key, value in (metadata or {}).items():
        _set(c3d, "JUMPLAB", key.upper(), str(value))
    _write_atomically(c3d, Path(out_path))
    return counts


def _write_atomically(c3d, path: Path) -> None:
    """ezc3d writes to a path: write beside ``path``, then rename onto it."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".c3d", dir=path.parent or ".")
    os.close(fd)
    try:
        c3d.write(tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def load_c3d_inputs(session_out_dir: str | Path) -> dict:
    """Keyword arguments of :func:`export_session_c3d` from a session's output folder, through
    the exporters' loader (:func:`pipeline.export_mcap.load_session_outputs`)."""
    from pipeline.export_mcap import load_session_outputs, session_results

    outputs = load_session_outputs(session_out_dir)
    results = session_results(session_out_dir)
    jumps = results["events"].jumps if "events" in results else []
    return {
        "joints_lab": outputs["joints_lab"],
        "forces": outputs["forces"],
        "jumps": list(jumps),
        "metadata": outputs["metadata"],
    }
