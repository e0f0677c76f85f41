"""Azure Kinect Body Tracking JSON: the reader (docs/formats.md "Azure Kinect body tracking").

The layout is the one the Body Tracking SDK's ``offline_processor`` sample writes: top-level
``bone_list``, ``frames``, ``joint_names``, ``k4abt_sdk_version``, ``source_file``; each frame
``bodies`` (``body_id``, ``joint_positions`` mm, ``joint_orientations`` w x y z), ``frame_id``,
``num_bodies``, ``timestamp_usec``. The field variants of docs/formats.md are accepted
(:mod:`pipeline.io.body_collect`), including the ``kinect_mocap_studio`` layout.

The regular pretty layout is read frame by frame: the frames array is cut into one text slice
per frame at the nlohmann frame separator and each slice is parsed with ``orjson``; anything
irregular falls back to parsing the whole document (same results, more memory).

Units: positions in the file are millimetres and come out in metres, in the depth-camera frame
(+X right, +Y down, +Z away from the camera); a file whose positions are in another unit is
refused (:mod:`pipeline.io.body_frames`). The subject's body track is chosen by
:mod:`pipeline.io.body_track`.
"""

from __future__ import annotations

import mmap
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import orjson

from pipeline.errors import JumplabError
from pipeline.io.body_frames import FrameAccumulator, frames_to_timeseries
from pipeline.io.files import GZIP_MAGIC, check_input_file, open_input, read_input_bytes
from pipeline.timeseries import TimeSeries

# nlohmann frame separators in the pretty layout (frames are array items at indent 8), with
# "\n" line ends, or "\r\n" when offline_processor ran on Windows (text-mode ofstream)
_FRAMES_KEY = b'\n    "frames": ['
_FRAME_START = b"\n        {"
_FRAME_SEP = b"\n        },\n        {"
_FRAMES_END = b"\n        }\n    ]"
_BOM = b"\xef\xbb\xbf"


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
            head = bytes(buf[:key]).removeprefix(_BOM)
            top = orjson.loads(head + b'\n    "frames": []' + bytes(buf[rest:]))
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
    if data[:3] == _BOM:  # a UTF-8 byte-order mark, as some editors write
        data = data[3:]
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
        when present. ``info`` as in docs/formats.md "Azure Kinect body tracking".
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
