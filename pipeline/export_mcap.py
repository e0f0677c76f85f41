"""Export a processed session to MCAP for replay in Foxglove.

Channels (JSON messages, ``jsonschema`` schemas from ``schemas/foxglove/``; log time = the
sample's Kinect-clock time in ns):

=================  =======================  =================================================
topic              schema                   content
=================  =======================  =================================================
``/skeleton``      ``foxglove.SceneUpdate`` per body frame: a sphere per joint, one line list
                                            of the bones
``/com``           ``jumplab.Com``          CoM ``x_m, y_m, z_m`` (lab frame), for plots
``/com/marker``    ``foxglove.SceneUpdate`` CoM as a sphere
``/grf``           ``jumplab.Grf``          ``left_N, right_N, total_N`` insole normal forces,
                                            ``horizontal_N`` (``grf_x_N``, if given) and the
                                            force-weighted CoP ``cop_x_m, cop_y_m, cop_z_m``
``/grf/markers``   ``foxglove.SceneUpdate`` an arrow (1 m per kN) and a sphere at the CoP of
                                            each loaded foot and of their total; the
                                            horizontal GRF is shared by normal force
``/belt``          ``jumplab.Belt``         ``speed_mps``, ``acc_mps2``
``/events``        ``foxglove.Log``         one message per event (``message`` = its name)
=================  =======================  =================================================

Frames: numeric channels keep the lab frame (x forward, y up, z left; interfaces.md). The lab
frame is left-handed (see :mod:`pipeline.align`), Foxglove draws right-handed z-up scenes, so
the 3-D scene (``frame_id`` ``"lab"``) holds the same coordinates in the order (lab x, lab z,
lab y) = (forward, left, up): the ROS body convention, so the subject is upright and not
mirrored. Missing values are ``null`` in numeric channels and left out of scenes; a frame
without a body sends an empty skeleton entity (clearing the previous one).

Times must be on one clock (the Kinect clock). If any is negative, every time is shifted by the
same amount so that the earliest is 0 (MCAP times are unsigned); the shift (s) is recorded in
the file's ``jumplab`` metadata record as ``time_shift_s``.
"""

from __future__ import annotations

import heapq
import json
from collections.abc import Iterator, Sequence
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

import pipeline
from pipeline import __version__
from pipeline.errors import JumplabError
from pipeline.io.atomic import atomic_open
from pipeline.qc import GRF_ARROW_M_PER_N, SIDES, bones_or_default, grf_and_cop, lab_forces
from pipeline.timeseries import Event, TimeSeries

SCHEMA_DIR = pipeline.SCHEMA_DIR / "foxglove"
FRAME_ID = "lab"
TOPICS = {
    "/skeleton": "foxglove.SceneUpdate",
    "/com": "jumplab.Com",
    "/com/marker": "foxglove.SceneUpdate",
    "/grf": "jumplab.Grf",
    "/grf/markers": "foxglove.SceneUpdate",
    "/belt": "jumplab.Belt",
    "/events": "foxglove.Log",
}
"""Topic -> schema name of every channel the export can write."""
JOINT_DIAMETER_M = 0.04
COM_DIAMETER_M = 0.08
COP_DIAMETER_M = 0.03
BONE_THICKNESS_M = 0.015
ARROW_HEAD_M = 0.05
DECIMALS = 5
"""Positions and values are rounded to 1e-5 of their unit (10 µm, 0.01 mN...)."""

_IDENTITY = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
_ZERO = {"sec": 0, "nsec": 0}
_COLORS = {
    "joint": {"r": 0.15, "g": 0.15, "b": 0.15, "a": 1.0},
    "bone": {"r": 0.35, "g": 0.45, "b": 0.85, "a": 1.0},
    "com": {"r": 1.0, "g": 0.84, "b": 0.0, "a": 1.0},
    "left": {"r": 0.12, "g": 0.47, "b": 0.71, "a": 1.0},
    "right": {"r": 0.84, "g": 0.15, "b": 0.16, "a": 1.0},
    "total": {"r": 0.17, "g": 0.63, "b": 0.17, "a": 1.0},
}


@cache
def _schema_bytes(name: str) -> bytes:
    return (SCHEMA_DIR / f"{name}.json").read_bytes()


def _stamp(t_ns: int) -> dict[str, int]:
    return {"sec": t_ns // 1_000_000_000, "nsec": t_ns % 1_000_000_000}


def _num(value: float) -> float | None:
    value = float(value)
    return round(value, DECIMALS) if np.isfinite(value) else None


def _scene_point(p_lab: np.ndarray) -> dict[str, float]:
    """Lab (x fwd, y up, z left) -> scene (x fwd, y left, z up), module docstring."""
    return {
        "x": round(float(p_lab[0]), DECIMALS),
        "y": round(float(p_lab[2]), DECIMALS),
        "z": round(float(p_lab[1]), DECIMALS),
    }


def _sphere(p_lab: np.ndarray, diameter: float, color: dict) -> dict:
    size = {"x": diameter, "y": diameter, "z": diameter}
    return {
        "pose": {"position": _scene_point(p_lab), "orientation": _IDENTITY},
        "size": size,
        "color": color,
    }


def _arrow(tail_lab: np.ndarray, force_lab: np.ndarray, color: dict) -> dict:
    """Arrow from ``tail_lab`` along a force with an upward part (lab components, N), 1 mm/N."""
    d = np.array([force_lab[0], force_lab[2], force_lab[1]], dtype=float)  # scene axes
    length = float(np.linalg.norm(d)) * GRF_ARROW_M_PER_N
    u = d / np.linalg.norm(d)
    # shortest rotation taking +x onto u: quaternion (x × u, 1 + x·u), normalised; the force
    # always has an upward part here, so u is never -x
    q_arr = np.array([0.0, -u[2], u[1], 1.0 + u[0]])
    q_arr /= np.linalg.norm(q_arr)
    q = {k: round(float(v), 6) for k, v in zip("xyzw", q_arr, strict=True)}
    head = min(ARROW_HEAD_M, length)
    return {
        "pose": {"position": _scene_point(tail_lab), "orientation": q},
        "shaft_length": round(length - head, DECIMALS),
        "shaft_diameter": 0.02,
        "head_length": round(head, DECIMALS),
        "head_diameter": 0.05,
        "color": color,
    }


def _entity(t_ns: int, entity_id: str, *, spheres=(), lines=(), arrows=()) -> dict:
    return {
        "timestamp": _stamp(t_ns),
        "frame_id": FRAME_ID,
        "id": entity_id,
        "lifetime": _ZERO,
        "frame_locked": False,
        "metadata": [],
        "arrows": list(arrows),
        "spheres": list(spheres),
        "lines": list(lines),
    }


def _scene(entity: dict) -> dict:
    return {"deletions": [], "entities": [entity]}


def _times_ns(time_s: np.ndarray, shift_s: float) -> np.ndarray:
    return np.round((np.asarray(time_s, dtype=float) + shift_s) * 1e9).astype(np.int64)


def _skeleton_messages(joints_lab: TimeSeries, bones, shift_s) -> Iterator[tuple[str, int, dict]]:
    names = sorted({n for bone in bones for n in bone if n in joints_lab})
    index = {n: i for i, n in enumerate(names)}
    pairs = [(index[a], index[b]) for a, b in bones if a in index and b in index]
    positions = np.stack([np.asarray(joints_lab[n], dtype=float) for n in names], axis=1)
    for t_ns, frame in zip(_times_ns(joints_lab.time, shift_s), positions, strict=True):
        ok = np.isfinite(frame).all(axis=1)
        spheres = [_sphere(p, JOINT_DIAMETER_M, _COLORS["joint"]) for p in frame[ok]]
        points = [_scene_point(frame[k]) for a, b in pairs if ok[a] and ok[b] for k in (a, b)]
        lines = []
        if points:
            lines.append(
                {
                    "type": 2,
                    "pose": {"position": {"x": 0.0, "y": 0.0, "z": 0.0}, "orientation": _IDENTITY},
                    "thickness": BONE_THICKNESS_M,
                    "scale_invariant": False,
                    "points": points,
                    "color": _COLORS["bone"],
                    "colors": [],
                    "indices": [],
                }
            )
        t_ns = int(t_ns)
        yield "/skeleton", t_ns, _scene(_entity(t_ns, "skeleton", spheres=spheres, lines=lines))


def _com_messages(com: TimeSeries, shift_s) -> Iterator[tuple[str, int, dict]]:
    xyz = np.asarray(com["com_m"], dtype=float)
    for t_ns, p in zip(_times_ns(com.time, shift_s), xyz, strict=True):
        t_ns = int(t_ns)
        yield (
            "/com",
            t_ns,
            {"timestamp": _stamp(t_ns), "x_m": _num(p[0]), "y_m": _num(p[1]), "z_m": _num(p[2])},
        )
        spheres = [_sphere(p, COM_DIAMETER_M, _COLORS["com"])] if np.isfinite(p).all() else []
        yield "/com/marker", t_ns, _scene(_entity(t_ns, "com", spheres=spheres))


def _force_messages(forces: TimeSeries, shift_s) -> Iterator[tuple[str, int, dict]]:
    n = len(forces)
    nan = np.full(n, np.nan)
    total, cop = grf_and_cop(forces)
    fx = np.asarray(forces["grf_x_N"], float) if "grf_x_N" in forces else nan
    side_f = {
        s: np.asarray(forces[f"{s}_force_N"], float) for s in SIDES if f"{s}_force_N" in forces
    }
    side_cop = {s: np.asarray(forces[f"{s}_cop_m"], float) for s in SIDES if f"{s}_cop_m" in forces}
    for i, t_ns in enumerate(_times_ns(forces.time, shift_s)):
        t_ns = int(t_ns)
        message = {
            "timestamp": _stamp(t_ns),
            "left_N": _num(side_f.get("left", nan)[i]),
            "right_N": _num(side_f.get("right", nan)[i]),
            "total_N": _num(total[i]),
            "horizontal_N": _num(fx[i]),
            "cop_x_m": _num(cop[i, 0]),
            "cop_y_m": _num(cop[i, 1]),
            "cop_z_m": _num(cop[i, 2]),
        }
        yield "/grf", t_ns, message
        if not side_cop:
            continue
        # horizontal GRF shared between the feet by their normal force, as the torque stage does
        fx_i = 0.0 if not np.isfinite(fx[i]) else fx[i]
        arrows, spheres = [], []
        for s, c in side_cop.items():
            f = side_f.get(s, nan)[i]
            if np.isfinite(c[i]).all() and np.isfinite(f) and f > 0:
                spheres.append(_sphere(c[i], COP_DIAMETER_M, _COLORS[s]))
                share = fx_i * f / total[i]
                arrows.append(_arrow(c[i], np.array([share, f, 0.0]), _COLORS[s]))
        if np.isfinite(cop[i]).all() and total[i] > 0:
            spheres.append(_sphere(cop[i], COP_DIAMETER_M, _COLORS["total"]))
            arrows.append(_arrow(cop[i], np.array([fx_i, total[i], 0.0]), _COLORS["total"]))
        yield "/grf/markers", t_ns, _scene(_entity(t_ns, "grf", spheres=spheres, arrows=arrows))


def _belt_messages(belt: TimeSeries, shift_s) -> Iterator[tuple[str, int, dict]]:
    speed = np.asarray(belt["belt_speed_mps"], dtype=float)
    acc = np.asarray(belt["belt_acc_mps2"], float) if "belt_acc_mps2" in belt else None
    for i, t_ns in enumerate(_times_ns(belt.time, shift_s)):
        t_ns = int(t_ns)
        yield (
            "/belt",
            t_ns,
            {
                "timestamp": _stamp(t_ns),
                "speed_mps": _num(speed[i]),
                "acc_mps2": None if acc is None else _num(acc[i]),
            },
        )


def _event_messages(events: Sequence[Event], shift_s) -> Iterator[tuple[str, int, dict]]:
    ordered = sorted(events)
    for t_ns, event in zip(_times_ns([e.time for e in ordered], shift_s), ordered, strict=True):
        t_ns = int(t_ns)
        yield (
            "/events",
            t_ns,
            {
                "timestamp": _stamp(t_ns),
                "level": 2,
                "message": event.name,
                "name": "jumplab.events",
                "file": "",
                "line": 0,
            },
        )


def export_session_mcap(
    out_path: str | Path,
    *,
    joints_lab: TimeSeries,
    com: TimeSeries,
    forces: TimeSeries | None,
    events: Sequence[Event],
    belt: TimeSeries | None,
    bones: Sequence[tuple[str, str]] | None = None,
    metadata: dict[str, str] | None = None,
) -> dict[str, int]:
    """Write the session as a Foxglove-playable MCAP file (atomically); messages per topic.

    Parameters
    ----------
    out_path
        The ``.mcap`` file to write.
    joints_lab
        Joint channels (n, 3), m, lab frame; the joints drawn are those named in ``bones``.
    com
        Channel ``com_m`` (n, 3), m, lab frame.
    forces
        As in :mod:`pipeline.qc`: ``{side}_force_N`` (n,), optional ``{side}_cop_m`` (n, 3)
        (see :func:`pipeline.qc.lab_forces`) and ``grf_x_N`` (n,); None: no ``/grf`` channels.
    events
        Named instants (s) on the same clock, e.g. touchdowns.
    belt
        Channel ``belt_speed_mps`` (n,), optional ``belt_acc_mps2``; None: no ``/belt``.
    bones
        Joint-name pairs; default :data:`pipeline.io.channels.BONE_LIST`.
    metadata
        Extra string pairs for the ``jumplab`` metadata record (subject, session...).
    """
    from mcap.writer import CompressionType, Writer

    bones = bones_or_default(bones)
    series = [s for s in (joints_lab, com, forces, belt) if s is not None and len(s)]
    starts = [s.start_s for s in series] + [e.time for e in events]
    shift_s = max(0.0, -min(starts)) if starts else 0.0
    streams: list[Iterator[tuple[str, int, dict]]] = [
        _skeleton_messages(joints_lab, bones, shift_s),
        _com_messages(com, shift_s),
        _event_messages(events, shift_s),
    ]
    if forces is not None:
        streams.append(_force_messages(forces, shift_s))
    if belt is not None:
        streams.append(_belt_messages(belt, shift_s))
    used = ["/skeleton", "/com", "/com/marker", "/events"]
    if forces is not None:
        used += ["/grf"] + (["/grf/markers"] if any(f"{s}_cop_m" in forces for s in SIDES) else [])
    if belt is not None:
        used.append("/belt")
    counts = dict.fromkeys(used, 0)
    record = {
        "jumplab_version": __version__,
        "frame": "numeric channels: lab frame x forward, y up, z left; scene: (x, z, y) of lab",
        "time_shift_s": repr(shift_s),
        **{str(k): str(v) for k, v in (metadata or {}).items()},
    }
    with atomic_open(out_path, "wb") as fh:
        writer = Writer(fh, compression=CompressionType.ZSTD)
        writer.start(profile="", library=f"jumplab {__version__}")
        schema_ids: dict[str, int] = {}
        channel_ids: dict[str, int] = {}
        for topic in used:
            name = TOPICS[topic]
            if name not in schema_ids:
                schema_ids[name] = writer.register_schema(name, "jsonschema", _schema_bytes(name))
            channel_ids[topic] = writer.register_channel(topic, "json", schema_ids[name])
        sequence = dict.fromkeys(used, 0)
        for topic, t_ns, message in heapq.merge(*streams, key=lambda item: item[1]):
            data = json.dumps(message, separators=(",", ":"), allow_nan=False).encode()
            writer.add_message(channel_ids[topic], t_ns, data, t_ns, sequence[topic])
            sequence[topic] += 1
            counts[topic] += 1
        writer.add_metadata("jumplab", record)
        writer.finish()
    return counts


def session_results(
    session_out_dir: str | Path, required: Sequence[str] = ("com", "ingest")
) -> dict[str, Any]:
    """The stored result of every session stage in a session's output folder, by stage name
    (the loader of every exporter: MCAP, C3D, OpenSim). A ``required`` stage without a result
    is a :class:`JumplabError` naming the folder and the stages found."""
    from pipeline.engine.chain import stored_results
    from pipeline.stages import BY_NAME, SESSION_STAGES

    folder = Path(session_out_dir)
    if not folder.is_dir():
        raise JumplabError(
            "expected a session output folder (OUT/<subject>/<session>)", path=folder
        )
    first = BY_NAME["ingest"].folder  # every session's output folder has it
    found = sorted(p.parent for p in (*folder.glob(f"*/*/{first}"), *folder.glob(f"*/{first}")))
    if found:  # a study's (or a subject's) output folder
        raise JumplabError(
            f"is not a session's output folder; pass OUT/<subject>/<session>, e.g. {found[0]}",
            path=folder,
        )
    results = stored_results(folder, SESSION_STAGES)
    for needed in required:
        if needed not in results:
            found = ", ".join(sorted(results)) or "none"
            raise JumplabError(
                f"no result of the {needed} stage ({BY_NAME[needed].folder}/; stages found: "
                f"{found}); "
                "run `jumplab run` on the session first",
                path=folder,
            )
    return results


def load_session_outputs(session_out_dir: str | Path) -> dict[str, Any]:
    """Keyword arguments of :func:`export_session_mcap` from a session's output folder.

    Reads the stored result of every session stage (:func:`session_results`) and takes: joints
    and CoM from the ``com`` stage (its series holds the filtered lab-frame joints and
    ``com_m``); the insoles from ``ingest`` put on the Kinect clock by ``sync`` and into the lab
    frame (:func:`pipeline.qc.lab_forces`); the belt log from ``ingest``; takeoff, touchdown and
    settled events from the ``events`` stage's jumps. Optional parts that are missing (no
    insoles, no sync, no events) are left out.
    """
    from pipeline.events import with_jump_events

    results = session_results(session_out_dir)
    com = results["com"].series
    session = results["ingest"].session
    forces = None
    insoles = getattr(session, "insoles", None)
    if insoles is not None and "sync" in results:
        forces = lab_forces(results["sync"].insoles, com, insole_size=session.subject.insole_size)
    jumps = results["events"].jumps if "events" in results else []
    events = with_jump_events(TimeSeries(np.zeros(0)), list(jumps)).events
    return {
        "joints_lab": com,
        "com": com,
        "forces": forces,
        "events": events,
        "belt": getattr(session, "treadmill", None),
        "metadata": {"subject": session.subject.id, "session": str(session.manifest.get("id", ""))},
    }
