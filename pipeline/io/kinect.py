"""Azure Kinect Body Tracking JSON: reader and writer (formats.md "Azure Kinect body tracking").

The reference layout is what the SDK sample ``offline_processor`` writes (nlohmann::json,
``setw(4)``): top-level ``bone_list``, ``frames``, ``joint_names``, ``k4abt_sdk_version``,
``source_file``; each frame ``bodies`` (``body_id``, ``joint_positions`` mm,
``joint_orientations`` w x y z), ``frame_id``, ``num_bodies``, ``timestamp_usec``.
The reader also accepts the field variants listed in formats.md (per-joint or per-body
``confidence_level``, per-frame ``imu``, ``camera_calibration``, ``floor``, the
``kinect_mocap_studio`` layout with ``bodies: [null]`` and concatenated bodies).

Reading is fast on the regular pretty layout: the frames array is cut into one text slice per
frame at the nlohmann frame separator and each slice is parsed with ``orjson``; anything
irregular falls back to parsing the whole document (same results, more memory).

Units: positions in the file are millimetres and come out in metres; the depth-camera frame is
kept (+X right, +Y down, +Z away from the camera). A file whose positions look like metres
(median pelvis distance from the camera under 20 "mm") is refused: the SDK always writes mm,
so such a file was produced by something else and its units cannot be trusted.
"""

from __future__ import annotations

import gzip
import json
import math
import mmap
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import orjson

from pipeline.errors import JumplabError
from pipeline.io.atomic import atomic_open
from pipeline.io.detect import GZIP_MAGIC, check_input_file, open_input, read_input_bytes
from pipeline.timeseries import TimeSeries

JOINT_NAMES: tuple[str, ...] = (
    "PELVIS", "SPINE_NAVEL", "SPINE_CHEST", "NECK", "CLAVICLE_LEFT", "SHOULDER_LEFT",
    "ELBOW_LEFT", "WRIST_LEFT", "HAND_LEFT", "HANDTIP_LEFT", "THUMB_LEFT", "CLAVICLE_RIGHT",
    "SHOULDER_RIGHT", "ELBOW_RIGHT", "WRIST_RIGHT", "HAND_RIGHT", "HANDTIP_RIGHT", "THUMB_RIGHT",
    "HIP_LEFT", "KNEE_LEFT", "ANKLE_LEFT", "FOOT_LEFT", "HIP_RIGHT", "KNEE_RIGHT", "ANKLE_RIGHT",
    "FOOT_RIGHT", "HEAD", "NOSE", "EYE_LEFT", "EAR_LEFT", "EYE_RIGHT", "EAR_RIGHT",
)  # fmt: skip
"""The 32 K4ABT joints in ``K4ABT_JOINT_*`` index order."""

BONE_LIST: tuple[tuple[str, str], ...] = (
    ("SPINE_CHEST", "SPINE_NAVEL"), ("SPINE_NAVEL", "PELVIS"), ("SPINE_CHEST", "NECK"),
    ("NECK", "HEAD"), ("HEAD", "NOSE"),
    ("SPINE_CHEST", "CLAVICLE_LEFT"), ("CLAVICLE_LEFT", "SHOULDER_LEFT"),
    ("SHOULDER_LEFT", "ELBOW_LEFT"), ("ELBOW_LEFT", "WRIST_LEFT"), ("WRIST_LEFT", "HAND_LEFT"),
    ("HAND_LEFT", "HANDTIP_LEFT"), ("WRIST_LEFT", "THUMB_LEFT"), ("PELVIS", "HIP_LEFT"),
    ("HIP_LEFT", "KNEE_LEFT"), ("KNEE_LEFT", "ANKLE_LEFT"), ("ANKLE_LEFT", "FOOT_LEFT"),
    ("NOSE", "EYE_LEFT"), ("EYE_LEFT", "EAR_LEFT"),
    ("SPINE_CHEST", "CLAVICLE_RIGHT"), ("CLAVICLE_RIGHT", "SHOULDER_RIGHT"),
    ("SHOULDER_RIGHT", "ELBOW_RIGHT"), ("ELBOW_RIGHT", "WRIST_RIGHT"),
    ("WRIST_RIGHT", "HAND_RIGHT"), ("HAND_RIGHT", "HANDTIP_RIGHT"), ("WRIST_RIGHT", "THUMB_RIGHT"),
    ("PELVIS", "HIP_RIGHT"), ("HIP_RIGHT", "KNEE_RIGHT"), ("KNEE_RIGHT", "ANKLE_RIGHT"),
    ("ANKLE_RIGHT", "FOOT_RIGHT"), ("NOSE", "EYE_RIGHT"), ("EYE_RIGHT", "EAR_RIGHT"),
)  # fmt: skip
"""The 31 [parent, child] bones of ``g_boneList`` (Azure-Kinect-Samples BodyTrackingHelpers.h),
in the order ``offline_processor`` writes them."""

SDK_VERSION = "1.1.2"
MISSPELLINGS = {"SPINE_NAVAL": "SPINE_NAVEL"}
CONFIDENCE_MEDIUM = 2
"""Confidence given to joints when the file carries none (K4ABT_JOINT_CONFIDENCE_MEDIUM)."""
METRES_SUSPECT_MM = 20.0
"""A median pelvis distance below this many "mm" means the positions are really metres."""
TRUNK_RANGE_MM = (250.0, 1500.0)
"""Plausible median PELVIS-HEAD distance (mm; about 700 for an adult). Outside it the positions
are in another unit (about 70: centimetres) or the file is not a person's skeleton."""
STITCH_BASE_M = 0.5
STITCH_SPEED_MPS = 3.0
"""A new body id continues the old body when its first pelvis position is within
``STITCH_BASE_M + STITCH_SPEED_MPS * gap_s`` of the old body's last one."""

# nlohmann frame separators in the pretty layout (frames are array items at indent 8), with
# "\n" line ends, or "\r\n" when offline_processor ran on Windows (text-mode ofstream)
_FRAMES_KEY = b'\n    "frames": ['
_FRAME_START = b"\n        {"
_FRAME_SEP = b"\n        },\n        {"
_FRAMES_END = b"\n        }\n    ]"


# --------------------------------------------------------------------------------------------
# writer
# --------------------------------------------------------------------------------------------
def _fmt_float(x: float) -> str:
    """A double as nlohmann::json prints it: shortest round-trip digits, ``1.0`` for integral
    values, exponent form (two-digit exponent) outside 1e-4 <= |x| < 1e15 (nlohmann
    ``to_chars``: kMinExp = -4, kMaxExp = digits10 = 15), ``null`` for NaN/inf.

    nlohmann <= 3.11 finds the digits with Grisu2, which in rare cases gives a longer (still
    round-tripping) digit string than Python's shortest ``repr``; such values differ textually
    but parse to the same double."""
    if not math.isfinite(x):
        return "null"
    text = repr(x)
    if 1e15 <= abs(x) < 1e16:  # Python prints these in fixed notation, nlohmann does not
        sign = "-" if x < 0 else ""
        whole, frac = repr(abs(x)).split(".")
        digits = (whole + frac).rstrip("0")
        mant = digits[0] + ("." + digits[1:] if len(digits) > 1 else "")
        return f"{sign}{mant}e+15"
    return text


def _dump(obj: Any, level: int, out: list[str]) -> None:
    """Append the nlohmann ``dump(4)`` text of ``obj`` at nesting ``level`` to ``out``."""
    if isinstance(obj, dict):
        if not obj:
            out.append("{}")
            return
        pad = " " * (4 * (level + 1))
        out.append("{\n")
        for i, key in enumerate(sorted(obj)):
            if i:
                out.append(",\n")
            out.append(pad + json.dumps(str(key), ensure_ascii=False) + ": ")
            _dump(obj[key], level + 1, out)
        out.append("\n" + " " * (4 * level) + "}")
    elif isinstance(obj, (list, tuple)):
        if not obj:
            out.append("[]")
            return
        pad = " " * (4 * (level + 1))
        if all(type(v) is float for v in obj):  # the common leaf: a list of doubles
            out.append("[\n" + pad + (",\n" + pad).join(map(_fmt_float, obj)))
        else:
            out.append("[\n")
            for i, item in enumerate(obj):
                if i:
                    out.append(",\n")
                out.append(pad)
                _dump(item, level + 1, out)
        out.append("\n" + " " * (4 * level) + "]")
    elif obj is None:
        out.append("null")
    elif isinstance(obj, bool):
        out.append("true" if obj else "false")
    elif isinstance(obj, (int, np.integer)):
        out.append(str(int(obj)))
    elif isinstance(obj, (float, np.floating)):
        out.append(_fmt_float(float(obj)))
    elif isinstance(obj, str):
        out.append(json.dumps(obj, ensure_ascii=False))
    elif isinstance(obj, np.ndarray):
        _dump(obj.tolist(), level, out)
    else:
        raise TypeError(f"cannot write {type(obj).__name__} to Kinect JSON")


def dumps_nlohmann(obj: Any) -> str:
    """``obj`` as nlohmann ``std::setw(4) << json`` prints it (sorted keys, 4-space indent)."""
    out: list[str] = []
    _dump(obj, 0, out)
    return "".join(out)


def write_kinect_json(
    path: str | Path,
    frames: Sequence[dict],
    *,
    joint_names: Sequence[str] = JOINT_NAMES,
    extra: dict | None = None,
) -> Path:
    """Write body frames exactly as ``offline_processor`` does (gzip if ``.json.gz``).

    Parameters
    ----------
    path
        Output file; ``.json.gz`` writes deterministic gzip (mtime 0).
    frames
        Frame dicts in the file's own layout: ``timestamp_usec`` (int, µs), ``frame_id``,
        ``num_bodies``, ``bodies`` (``body_id``, ``joint_positions`` mm (32 x 3),
        ``joint_orientations`` w x y z (32 x 4), optional ``confidence_level``), optional
        ``imu``. Floats should be Python floats (``ndarray.tolist()``).
    joint_names
        The 32 names written as ``joint_names``.
    extra
        Further top-level keys (``camera_calibration``, ``floor``, ``start_time``...) or
        replacements for ``k4abt_sdk_version`` / ``source_file``.
    """
    path = Path(path)
    doc: dict[str, Any] = {
        "bone_list": [list(b) for b in BONE_LIST],
        "frames": [],
        "joint_names": list(joint_names),
        "k4abt_sdk_version": SDK_VERSION,
        "source_file": path.name.split(".")[0] + ".mkv",
    }
    doc.update(extra or {})
    # Write the frames one by one so a long recording is never one giant string.
    out: list[str] = []
    _dump(doc, 0, out)
    head, tail = "".join(out).split('"frames": []', 1)
    gz = path.name.endswith(".gz")
    with atomic_open(path, "wb") as raw:
        fh = gzip.GzipFile(fileobj=raw, mode="wb", mtime=0, filename="") if gz else raw
        fh.write((head + '"frames": ').encode())
        if frames:
            fh.write(b"[\n")
            for i, frame in enumerate(frames):
                piece: list[str] = [",\n        " if i else "        "]
                _dump(frame, 2, piece)
                fh.write("".join(piece).encode())
            fh.write(b"\n    ]")
        else:
            fh.write(b"[]")
        fh.write((tail + "\n").encode())
        if gz:
            fh.close()
    return path


# --------------------------------------------------------------------------------------------
# reader: frame iteration
# --------------------------------------------------------------------------------------------
def _fast_frames(path: Path) -> Iterator[dict | None]:
    """Yield the top-level dict (without frames), then every frame dict, for the regular
    pretty layout; yield None first when the layout is not the regular one. Raises
    ``_Irregular`` if a frame slice does not parse."""
    with open(path, "rb") as fh:
        gz = fh.read(2) == GZIP_MAGIC
        buf: Any = (
            read_input_bytes(path) if gz else mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
        )
    try:
        crlf = buf.find(b"\r\n", 0, 4096) >= 0

        def sep(text: bytes) -> bytes:
            return text.replace(b"\n", b"\r\n") if crlf else text

        frames_key, frame_start, frame_sep, frames_end = map(
            sep, (_FRAMES_KEY, _FRAME_START, _FRAME_SEP, _FRAMES_END)
        )
        key = buf.find(frames_key)
        start = key + len(frames_key)
        first = buf[start : start + len(frame_start)]
        end = buf.rfind(frames_end) if first == frame_start else -1
        if key < 0 or (first[:1] != b"]" and end < start):
            yield None
            return
        rest = start + 1 if first[:1] == b"]" else end + len(frames_end)
        try:
            top = orjson.loads(bytes(buf[:key]) + b'\n    "frames": []' + bytes(buf[rest:]))
        except orjson.JSONDecodeError:
            top = None
        yield top if isinstance(top, dict) else None
        if first[:1] == b"]":
            return
        pos = start + len(frame_start)
        while True:
            nxt = buf.find(frame_sep, pos, end)
            stop = end if nxt < 0 else nxt
            try:
                yield orjson.loads(b"{" + buf[pos:stop] + b"}")
            except orjson.JSONDecodeError:
                raise _Irregular from None
            if nxt < 0:
                return
            pos = nxt + len(frame_sep)
    finally:
        if not gz:
            buf.close()


class _Irregular(Exception):
    """The fast path met a layout it does not handle; parse the whole document instead."""


def _load_document(path: Path) -> dict:
    """Parse the whole JSON document (general path), with a located error."""
    data = read_input_bytes(path)
    try:
        doc = orjson.loads(data)
    except orjson.JSONDecodeError as err:
        hint = " (the file ends early: truncated?)" if err.pos >= len(data) - 2 else ""
        line = err.lineno
        if "UTF-8" in err.msg:  # orjson reports bad UTF-8 at line 1: find the byte itself
            try:
                bytes(data).decode("utf-8")
            except UnicodeDecodeError as bad:
                line = data.count(b"\n", 0, bad.start) + 1
                hint = f" (byte {bad.start} is not UTF-8: a damaged file?)"
        raise JumplabError(
            f"invalid JSON: {err.msg}{hint}", path=path, where=f"line {line}"
        ) from None
    if not isinstance(doc, dict) or "frames" not in doc:
        raise JumplabError(
            'not an Azure Kinect body-tracking file: expected a JSON object with "frames"',
            path=path,
        )
    return doc


# --------------------------------------------------------------------------------------------
# reader: per-frame collection
# --------------------------------------------------------------------------------------------
def _joint_order(names: Any, path: Path) -> list[str]:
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


def _floor(value: Any) -> dict | None:
    """Normalise a floor record to ``{"point_m", "normal", "valid"}`` (point mm -> m)."""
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


class _Collector:
    """Accumulates what the frames hold; bodies are kept per frame until the subject is chosen."""

    def __init__(self, path: Path, n_joints: int):
        self.path = path
        self.n_joints = n_joints
        self.time_us: list[int] = []
        self.frame_id: list[int] = []
        self.bodies: list[list[tuple[int, np.ndarray, np.ndarray, np.ndarray]]] = []
        self.ambiguous: dict[int, list[tuple[int, np.ndarray, np.ndarray, np.ndarray]]] = {}
        self.imu: dict[int, tuple[list[float], list[float]]] = {}
        self.has_confidence = False
        self.floor: dict | None = None
        self.imu_unreadable = 0

    def where(self, i: int, frame: Any = None) -> str:
        fid = frame.get("frame_id") if isinstance(frame, dict) else None
        return f"frame {i}" + (f" (frame_id {fid})" if fid is not None else "")

    def add(self, frame: Any) -> None:
        try:
            self._add(frame)
        except (TypeError, ValueError, OverflowError) as err:
            i = len(self.bodies)
            raise JumplabError(
                f"unexpected value in the frame ({err})",
                path=self.path,
                where=self.where(i, frame),
            ) from None

    def _add(self, frame: Any) -> None:
        i = len(self.time_us)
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
        self.bodies.append([b[1:] for b in found])
        imu = frame.get("imu")
        if imu is not None:
            vec = _imu_vectors(imu)
            if vec is None:
                self.imu_unreadable += 1
            else:
                self.imu[i] = vec
        if self.floor is None and "floor" in frame:
            floor = _floor(frame["floor"])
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


# --------------------------------------------------------------------------------------------
# reader: choosing the subject
# --------------------------------------------------------------------------------------------
def _choose_chain(
    col: _Collector,
    time_s: np.ndarray,
    pelvis: int,
    subject: str,
    expected_m: np.ndarray | None,
) -> tuple[list[int], int | None]:
    """Body ids followed, in time order, and the seed id (see module constants)."""
    tracks: dict[int, list[int]] = {}
    for i, bodies in enumerate(col.bodies):
        for body_id, *_ in bodies:
            tracks.setdefault(body_id, []).append(i)
    if not tracks:
        return [], None

    def pelvis_at(body_id: int, i: int) -> np.ndarray:
        for bid, pos, _, _ in col.bodies[i]:
            if bid == body_id:
                return pos[pelvis] / 1000.0
        raise AssertionError("body not in frame")

    def limit(gap_s: float) -> float:
        return STITCH_BASE_M + STITCH_SPEED_MPS * max(gap_s, 0.0)

    def grow(seed: int) -> list[int]:
        """The ids followed from ``seed``: new ids that start where the chain ended, and
        ids that ended where it starts (tracker re-identification)."""
        chain = [seed]
        while True:  # forward: a new id starting after the chain's end, where the body was
            last = tracks[chain[-1]][-1]
            p_last = pelvis_at(chain[-1], last)
            best = None
            for bid, idx in tracks.items():
                if bid in chain or idx[0] <= last:
                    continue
                d = np.linalg.norm(pelvis_at(bid, idx[0]) - p_last)
                if d <= limit(time_s[idx[0]] - time_s[last]) and (best is None or idx[0] < best[0]):
                    best = (idx[0], bid)
            if best is None:
                break
            chain.append(best[1])
        while True:  # backward: an id that ended before the chain's start, where it begins
            first = tracks[chain[0]][0]
            p_first = pelvis_at(chain[0], first)
            best = None
            for bid, idx in tracks.items():
                if bid in chain or idx[-1] >= first:
                    continue
                d = np.linalg.norm(pelvis_at(bid, idx[-1]) - p_first)
                if d <= limit(time_s[first] - time_s[idx[-1]]) and (
                    best is None or idx[-1] > best[0]
                ):
                    best = (idx[-1], bid)
            if best is None:
                break
            chain.insert(0, best[1])
        return chain

    if subject == "nearest":

        def dist(bid: int) -> float:
            pts = np.array([pelvis_at(bid, i) for i in tracks[bid]])
            return float(np.median(np.linalg.norm(pts - expected_m, axis=1)))

        seed = min(tracks, key=dist)
        return grow(seed), seed
    # longest: the stitched track present in most frames (a subject re-identified once
    # outlasts a bystander who is seen longer than either of the subject's ids)
    chains = {bid: grow(bid) for bid in tracks}

    def rank(bid: int) -> tuple[int, int, int]:
        frames = sum(len(tracks[b]) for b in chains[bid])
        return (-frames, tracks[chains[bid][0]][0], -len(tracks[bid]))

    seed = min(tracks, key=rank)
    chain = chains[seed]
    return chain, seed


# --------------------------------------------------------------------------------------------
# reader
# --------------------------------------------------------------------------------------------
def read_kinect_json(
    path: str | Path,
    *,
    subject: str = "longest",
    expected_position_m: Sequence[float] | None = None,
) -> TimeSeries:
    """Read an Azure Kinect body-tracking JSON file (plain or gzip) into a TimeSeries.

    Parameters
    ----------
    path
        The ``.json`` / ``.json.gz`` file (gzip told by its magic bytes).
    subject
        ``"nearest"``: the body whose median pelvis position is nearest
        ``expected_position_m``; a new body id that starts where it ended (tracker
        re-identification) is followed. ``"longest"``: the track so stitched that is present
        in most frames (not the single id: a subject re-identified once can be seen longer
        than a bystander who outlasts each of the subject's ids). Other bodies are ignored
        with a warning.
    expected_position_m
        (3,) pelvis position in the depth-camera frame, metres (needed for ``"nearest"``).

    Returns
    -------
    TimeSeries
        ``time`` = ``timestamp_usec`` x 1e-6 s (device clock); per joint (n, 3) metres;
        ``joint_confidence`` (n, 32) int8 (-1 no body; 2 = MEDIUM for every joint when the
        file has no confidence, with ``info["confidence_in_file"]`` False);
        ``joint_orientation`` (n, 32, 4) w x y z;
        ``frame_id``, ``body_id`` (n,) int64; ``imu_acc_mps2``, ``imu_gyro_radps`` (n, 3)
        when present. See interfaces.md for ``info``.
    """
    path = check_input_file(path)
    if subject not in ("longest", "nearest"):
        raise JumplabError(f'subject must be "longest" or "nearest", not {subject!r}')
    expected = None
    if subject == "nearest":
        if expected_position_m is None:
            raise JumplabError('subject="nearest" needs expected_position_m (metres)')
        expected = np.asarray(expected_position_m, dtype=float).reshape(3)
    with open_input(path):  # permission / emptiness checks before any parsing
        pass

    frames = _fast_frames(path)
    try:
        top = next(frames)
        acc = FrameAccumulator(path, top) if top is not None else None
        if acc is not None:
            for frame in frames:
                acc.add(frame)
    except _Irregular:
        acc = None
    finally:
        frames.close()
    if acc is None:
        top = _load_document(path)
        if not isinstance(top["frames"], list):
            raise JumplabError("frames must be a list", path=path, where="field frames")
        return frames_to_timeseries(path, top, top["frames"], subject=subject, expected=expected)
    return acc.finish(subject=subject, expected=expected)


def frames_to_timeseries(
    source: Path,
    top: dict,
    frames: Iterable[Any],
    *,
    subject: str = "longest",
    expected: np.ndarray | None = None,
) -> TimeSeries:
    """The TimeSeries of :func:`read_kinect_json` from frame dicts in the file layout."""
    acc = FrameAccumulator(source, top)
    for frame in frames:
        acc.add(frame)
    return acc.finish(subject=subject, expected=expected)


class FrameAccumulator:
    """Builds the :func:`read_kinect_json` TimeSeries from frame dicts given one at a time
    (the MCAP reader's ``/kinect/body`` messages). ``top`` holds the top-level keys
    (``joint_names``, ``k4abt_sdk_version``, ...); ``source`` names the file in messages."""

    def __init__(self, source: Path, top: dict):
        self.source, self.top = Path(source), top
        self.names = _joint_order(top.get("joint_names"), self.source)
        self.collector = _Collector(self.source, len(self.names))

    def add(self, frame: Any) -> None:
        self.collector.add(frame)

    def finish(self, *, subject: str = "longest", expected: np.ndarray | None = None):
        return _build(self.source, self.top, self.names, self.collector, subject, expected)


def timeseries_to_frames(ts: TimeSeries) -> Iterator[dict]:
    """Frame dicts in the file layout (mm, one body per frame: the chosen subject) from a
    TimeSeries as :func:`read_kinect_json` returns it; the inverse of the reader for the
    subject's data (other bodies were not kept by the reader)."""
    names = ts.info.get("joint_names", list(JOINT_NAMES))
    pos_mm = np.stack([ts[n] for n in names], axis=1) * 1000.0
    has_imu = "imu_acc_mps2" in ts
    for i in range(len(ts)):
        bid = int(ts["body_id"][i])
        bodies = []
        if bid >= 0:
            body = {
                "body_id": bid,
                "joint_orientations": ts["joint_orientation"][i].tolist(),
                "joint_positions": pos_mm[i].tolist(),
            }
            if ts.info.get("confidence_in_file", True):
                body["confidence_level"] = ts["joint_confidence"][i].tolist()
            bodies.append(body)
        frame = {
            "bodies": bodies,
            "frame_id": int(ts["frame_id"][i]),
            "num_bodies": len(bodies),
            "timestamp_usec": int(round(ts.time[i] * 1e6)),
        }
        if has_imu and not np.isnan(ts["imu_acc_mps2"][i]).any():
            frame["imu"] = {
                "acc_sample": ts["imu_acc_mps2"][i].tolist(),
                "gyro_sample": ts["imu_gyro_radps"][i].tolist(),
            }
        yield frame


def _build(
    path: Path,
    top: dict,
    names: list[str],
    col: _Collector,
    subject: str,
    expected: np.ndarray | None,
) -> TimeSeries:
    n = len(col.time_us)
    nj = len(names)
    time_us = np.asarray(col.time_us, dtype=np.int64)
    time_s = time_us * 1e-6
    steps = np.diff(time_us)
    if np.any(steps <= 0):
        i = int(np.flatnonzero(steps <= 0)[0]) + 1
        kind = "repeats" if steps[i - 1] == 0 else "goes back from"
        raise JumplabError(
            f"timestamp_usec {kind} the previous frame ({col.time_us[i - 1]} -> "
            f"{col.time_us[i]}): timestamps must increase",
            path=path,
            where=f"frame {i} (t = {time_s[i]:.6f} s)",
        )
    frame_id = np.asarray(col.frame_id, dtype=np.int64)
    fsteps = np.diff(frame_id)
    if np.any(fsteps <= 0):
        i = int(np.flatnonzero(fsteps <= 0)[0]) + 1
        raise JumplabError(
            f"frame_id does not increase ({frame_id[i - 1]} -> {frame_id[i]})",
            path=path,
            where=f"frame {i}",
        )
    warnings: list[str] = []
    gaps = int(np.sum(fsteps[fsteps > 1] - 1))
    if gaps:
        warnings.append(f"{gaps} captures missing (frame_id gaps)")

    pelvis = names.index("PELVIS")
    all_ids = sorted({b[0] for bodies in col.bodies for b in bodies})
    for cands in col.ambiguous.values():
        all_ids = sorted(set(all_ids) | {c[0] for c in cands})
    chain, seed = _choose_chain(col, time_s, pelvis, subject, expected)

    pos = np.full((n, nj, 3), np.nan)
    ori = np.full((n, nj, 4), np.nan)
    conf = np.full((n, nj), -1, dtype=np.int8)
    body_id = np.full(n, -1, dtype=np.int64)
    chain_set = set(chain)
    for i, bodies in enumerate(col.bodies):
        for bid, p, o, c in bodies:
            if bid in chain_set:
                pos[i], ori[i], conf[i], body_id[i] = p, o, c, bid
                break
    if col.ambiguous:
        refused = _resolve_ambiguous(col, pos, ori, conf, body_id, pelvis, expected, time_s)
        msg = f"{len(col.ambiguous)} frames hold several bodies with their ids lost"
        if refused:
            msg += f"; {refused} of them could not be told apart and are left empty"
        warnings.append(msg)
    pos_m = pos / 1000.0

    have = body_id >= 0
    if have.any():
        median_mm = float(np.median(np.linalg.norm(pos[have, pelvis], axis=1)))
        if median_mm < METRES_SUSPECT_MM:
            raise JumplabError(
                f"joint positions look like metres (median pelvis distance {median_mm:.3g}), "
                "expected millimetres as the Body Tracking SDK writes them",
                path=path,
                where="joint_positions",
            )
        if "HEAD" in names:
            trunk = np.linalg.norm(pos[have, names.index("HEAD")] - pos[have, pelvis], axis=1)
            trunk = trunk[np.isfinite(trunk)]
            trunk_mm = float(np.median(trunk)) if len(trunk) else float("nan")
            low, high = TRUNK_RANGE_MM
            if not low <= trunk_mm <= high and len(trunk):
                unit = " (centimetres?)" if 25.0 <= trunk_mm <= 150.0 else ""
                raise JumplabError(
                    f"the skeleton measures {trunk_mm:.3g} from PELVIS to HEAD (median), expected "
                    f"{low:g} to {high:g} mm: joint positions in another unit{unit}",
                    path=path,
                    where="joint_positions",
                )
    followed = [b for b in chain if b != seed]
    if followed:
        warnings.append(f"body id changed mid-session; followed ids {chain} by position")
    ignored = [b for b in all_ids if b not in chain_set]
    if ignored and col.bodies:
        warnings.append(f"other bodies ignored: ids {ignored}")
    if col.imu_unreadable:
        warnings.append(f"{col.imu_unreadable} frames have an imu entry in an unknown layout")

    data: dict[str, np.ndarray] = {name: np.ascontiguousarray(pos_m[:, j]) for j, name in
                                   enumerate(names)}  # fmt: skip
    units = dict.fromkeys(names, "m")
    data["joint_confidence"] = conf
    data["joint_orientation"] = ori
    data["frame_id"] = frame_id
    data["body_id"] = body_id
    units.update(joint_confidence="", joint_orientation="", frame_id="", body_id="")
    if col.imu:
        acc = np.full((n, 3), np.nan)
        gyro = np.full((n, 3), np.nan)
        for i, (a, g) in col.imu.items():
            acc[i], gyro[i] = a, g
        data["imu_acc_mps2"], data["imu_gyro_radps"] = acc, gyro
        units.update(imu_acc_mps2="m/s^2", imu_gyro_radps="rad/s")

    calib = top.get("camera_calibration")
    extras = {
        k: top[k]
        for k in ("start_time", "depth_mode", "color_resolution", "frames_per_second",
                  "temporal_smoothing")
        if k in top
    }  # fmt: skip
    info = {
        "joint_names": names,
        "source": str(path),
        "sdk_version": top.get("k4abt_sdk_version"),
        "source_file": top.get("source_file"),
        "frames": n,
        "frames_without_body": int(n - have.sum()),
        "body_ids": all_ids,
        "chosen_body_id": seed,
        "followed_body_ids": chain,
        "frame_id_gaps": gaps,
        "camera_calibration": calib if isinstance(calib, dict) else None,
        "floor": _floor(top.get("floor")) or col.floor,
        "confidence_in_file": col.has_confidence,
        "recording": extras,
        "warnings": warnings,
    }
    return TimeSeries(time_s, data, units, [], info)


def _resolve_ambiguous(
    col: _Collector,
    pos: np.ndarray,
    ori: np.ndarray,
    conf: np.ndarray,
    body_id: np.ndarray,
    pelvis: int,
    expected: np.ndarray | None,
    time_s: np.ndarray,
) -> int:
    """Fill frames whose bodies lost their ids with the candidate nearest the subject's
    position in the closest resolved frame; refuse (leave empty) when two candidates are
    both plausible or none is. Returns the number refused."""
    refused = 0
    for i in sorted(col.ambiguous):
        known = np.flatnonzero(body_id >= 0)
        if len(known):
            j = known[np.argmin(np.abs(known - i))]
            ref_mm, gap_s = pos[j, pelvis], abs(time_s[i] - time_s[j])
        elif expected is not None:
            ref_mm, gap_s = expected * 1000.0, 0.0
        else:
            refused += 1
            continue
        cands = col.ambiguous[i]
        d_m = np.array([np.linalg.norm(c[1][pelvis] - ref_mm) / 1000.0 for c in cands])
        lim = STITCH_BASE_M + STITCH_SPEED_MPS * gap_s
        inside = np.flatnonzero(d_m <= lim)
        if len(inside) != 1:
            refused += 1
            continue
        bid, p, o, c = cands[int(inside[0])]
        pos[i], ori[i], conf[i], body_id[i] = p, o, c, bid
    return refused
