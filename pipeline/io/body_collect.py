"""Body-tracking frames, one at a time: the field variants a frame may hold, collected.

A frame is a dict in the layout of a Body Tracking JSON file's ``frames`` items (docs/formats.md
"Azure Kinect body tracking"), which is also the ``/kinect/body`` message of an MCAP recording
(docs/formats.md "MCAP recordings"). :class:`FrameCollector` checks each frame and keeps its
time, ``frame_id``, bodies (mm), IMU sample and floor, leaving the choice of the subject to
:mod:`pipeline.io.body_track` and the TimeSeries to :mod:`pipeline.io.body_frames`.

Variants accepted: per-joint or per-body ``confidence_level`` (absent: every joint MEDIUM),
per-frame ``imu`` (one sample, a list of samples, or six numbers), ``floor``, ``bodies: [null]``,
``num_bodies: 0`` with stale body objects, and the joints of several bodies concatenated in one
body object (their ids lost: kept as ambiguous).
"""

from __future__ import annotations

from array import array
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.errors import JumplabError
from pipeline.io.channels import JOINT_NAMES
from pipeline.io.files import MAX_COORDINATE_M

MISSPELLINGS = {"SPINE_NAVAL": "SPINE_NAVEL"}
CONFIDENCE_MEDIUM = 2
"""Confidence given to joints when the file carries none (K4ABT_JOINT_CONFIDENCE_MEDIUM)."""


def joint_order(names: Any, path: Path) -> list[str]:
    """The file's ``joint_names`` (the 32 K4ABT names in any order, known misspellings fixed;
    :data:`JOINT_NAMES` when absent); :class:`JumplabError` naming ``path`` otherwise."""
    if names is None:
        return list(JOINT_NAMES)
    if not isinstance(names, list) or len(names) != len(JOINT_NAMES):
        n = len(names) if isinstance(names, list) else "no list"
        raise JumplabError(
            f"expected 32 joint_names, found {n}", path=path, where="field joint_names"
        )
    fixed = [MISSPELLINGS.get(str(n), str(n)) for n in names]
    unknown = sorted(set(fixed) - set(JOINT_NAMES))
    if unknown or len(set(fixed)) != len(JOINT_NAMES):
        raise JumplabError(
            f"unknown or repeated joint names {unknown}: expected the 32 K4ABT names",
            path=path,
            where="field joint_names",
        )
    return fixed


def _int64(value: Any) -> int:
    """``int(value)``; OverflowError outside the int64 range the arrays hold."""
    out = int(value)
    if not -(2**63) <= out < 2**63:
        raise OverflowError(f"{value!r} does not fit in 64 bits")
    return out


def _imu_vectors(imu: Any) -> tuple[list[float], list[float]] | None:
    """(acc m/s², gyro rad/s) from the imu variants, averaging several samples; None if absent."""
    if imu is None:
        return None
    if isinstance(imu, dict):
        imu = [imu]
    if not isinstance(imu, list) or not imu:
        return None
    if all(isinstance(v, (int, float)) for v in imu) and len(imu) == 6:
        return [float(v) for v in imu[:3]], [float(v) for v in imu[3:]]
    accs, gyros = [], []
    for sample in imu:
        if not isinstance(sample, dict):
            return None
        acc = sample.get("acc_sample", sample.get("acc"))
        gyro = sample.get("gyro_sample", sample.get("gyro"))
        if acc is None or gyro is None:
            return None
        accs.append(np.asarray(acc, dtype=float).reshape(-1, 3))
        gyros.append(np.asarray(gyro, dtype=float).reshape(-1, 3))
    return np.vstack(accs).mean(axis=0).tolist(), np.vstack(gyros).mean(axis=0).tolist()


def normalise_floor(value: Any) -> dict | None:
    """A floor record (or the first of a list) as ``{"point_m", "normal", "valid"}`` (point
    mm -> m, other keys kept); None when there is none."""
    if isinstance(value, list):
        value = value[0] if value and isinstance(value[0], dict) else None
    if not isinstance(value, dict):
        return None
    out = dict(value)
    if "point" in out:
        out["point_m"] = (np.asarray(out.pop("point"), dtype=float).ravel() / 1000.0).tolist()
    if "normal" in out:
        out["normal"] = np.asarray(out["normal"], dtype=float).ravel().tolist()
    out["valid"] = bool(out.get("valid", True))
    return out


class FrameCollector:
    """Accumulates what the frames hold; bodies are kept per frame until the subject is chosen.

    Per frame ``i`` (in the order given): ``time_us[i]`` (µs) and ``frame_id[i]`` (int64
    arrays); only the frames that hold something have an entry in the dicts: ``bodies[i]``
    as ``(body_id, positions mm (J, 3), orientations w x y z (J, 4), confidence (J,))``,
    ``ambiguous[i]`` the candidates of a frame whose bodies lost their ids (then no
    ``bodies[i]``), ``imu[i]`` the (acc m/s², gyro rad/s) sample. So memory follows the
    content, plus 16 bytes a frame. A bad frame raises :class:`JumplabError` naming ``path``
    and the frame.
    """

    def __init__(self, path: Path, names: list[str]):
        self.path = path
        self.names = names
        self.n_joints = len(names)
        self.time_us = array("q")
        self.frame_id = array("q")
        self.bodies: dict[int, list[tuple[int, np.ndarray, np.ndarray, np.ndarray]]] = {}
        self.ambiguous: dict[int, list[tuple[int, np.ndarray, np.ndarray, np.ndarray]]] = {}
        self.imu: dict[int, tuple[list[float], list[float]]] = {}
        self.has_confidence = False
        self.floor: dict | None = None
        self.imu_unreadable = 0

    def where(self, i: int, frame: Any = None) -> str:
        fid = frame.get("frame_id") if isinstance(frame, dict) else None
        return f"frame {i}" + (f" (frame_id {fid})" if fid is not None else "")

    def add(self, frame: Any) -> None:
        i = len(self.time_us)
        try:
            self._add(frame, i)
        except (TypeError, ValueError, OverflowError) as err:
            raise JumplabError(
                f"unexpected value in the frame ({err})",
                path=self.path,
                where=self.where(i, frame),
            ) from None

    def _add(self, frame: Any, i: int) -> None:
        if not isinstance(frame, dict):
            raise JumplabError("expected a frame object", path=self.path, where=self.where(i))
        try:
            t = frame["timestamp_usec"]
            bodies = frame.get("bodies") or []
        except KeyError:
            raise JumplabError(
                "frame has no timestamp_usec", path=self.path, where=self.where(i, frame)
            ) from None
        if not isinstance(t, (int, float)) or isinstance(t, bool):
            raise JumplabError(
                f"timestamp_usec must be a number, found {t!r}",
                path=self.path,
                where=self.where(i, frame),
            )
        self.time_us.append(_int64(t))
        self.frame_id.append(_int64(frame.get("frame_id", i)))
        num = frame.get("num_bodies")
        found: list[tuple[int, np.ndarray, np.ndarray, np.ndarray]] = []
        for body in bodies:
            if body is None:
                continue
            found.extend(self._body(body, i, frame))
        if num == 0:  # num_bodies is the truth (kinect_mocap_studio keeps stale objects)
            found = []
        if len(found) > 1 and any(b[0] is None for b in found):
            self.ambiguous[i] = [b[1:] for b in found]
            found = []
        if found:
            self.bodies[i] = [b[1:] for b in found]
        imu = frame.get("imu")
        if imu is not None:
            vec = _imu_vectors(imu)
            if vec is None:
                self.imu_unreadable += 1
            else:
                self.imu[i] = vec
        if self.floor is None and "floor" in frame:
            floor = normalise_floor(frame["floor"])
            if floor is not None and floor["valid"]:
                self.floor = floor

    def _body(self, body: Any, i: int, frame: dict) -> list[tuple]:
        """One or several (marker, id, pos mm (32,3), orient (32,4), conf (32,)) from a body
        object; marker None means the id is lost (joints of several bodies concatenated)."""
        where = self.where(i, frame)
        if not isinstance(body, dict) or "joint_positions" not in body:
            raise JumplabError("body without joint_positions", path=self.path, where=where)
        try:
            pos = np.asarray(body["joint_positions"], dtype=float)
            ori = np.asarray(body.get("joint_orientations", []), dtype=float)
        except (TypeError, ValueError):
            raise JumplabError(
                "joint_positions / joint_orientations must be lists of numbers",
                path=self.path,
                where=where,
            ) from None
        nj = self.n_joints
        if pos.ndim != 2 or pos.shape[1] != 3 or len(pos) == 0 or len(pos) % nj:
            raise JumplabError(
                f"expected {nj} joint positions of 3 numbers, found shape {list(pos.shape)}",
                path=self.path,
                where=where,
            )
        far = np.abs(pos) > 1000.0 * MAX_COORDINATE_M  # NaN compares False
        if far.any():
            j = int(np.argwhere(far)[0][0])
            raise JumplabError(
                f"{self.names[j % nj]} is at {pos[j].tolist()} mm: expected joint positions "
                f"within {MAX_COORDINATE_M:g} m of the camera",
                path=self.path,
                where=where,
            )
        k = len(pos) // nj
        if ori.size == 0:
            ori = np.full((len(pos), 4), np.nan)
        if ori.shape != (len(pos), 4):
            raise JumplabError(
                f"expected {len(pos)} joint orientations of 4 numbers, found shape "
                f"{list(ori.shape)}",
                path=self.path,
                where=where,
            )
        conf_raw = body.get("confidence_level")
        if conf_raw is None:
            conf = np.full(len(pos), CONFIDENCE_MEDIUM, dtype=np.int8)
        else:
            self.has_confidence = True
            conf = np.asarray(conf_raw, dtype=np.int8).ravel()
            if conf.size == 1:
                conf = np.full(len(pos), conf[0], dtype=np.int8)
            elif conf.size != len(pos):
                raise JumplabError(
                    f"expected {len(pos)} confidence levels, found {conf.size}",
                    path=self.path,
                    where=where,
                )
        body_id = _int64(body.get("body_id", -1))
        marker = body_id if k == 1 else None
        return [
            (
                marker,
                body_id,
                pos[j * nj : (j + 1) * nj],
                ori[j * nj : (j + 1) * nj],
                conf[j * nj : (j + 1) * nj],
            )
            for j in range(k)
        ]
