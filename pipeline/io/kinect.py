"""Azure Kinect Body Tracking JSON: the reader (docs/formats.md "Azure Kinect body tracking").

The layout is the one the Body Tracking SDK's ``offline_processor`` sample writes: top-level
``bone_list``, ``frames``, ``joint_names``, ``k4abt_sdk_version``, ``source_file``; each frame
``bodies`` (``body_id``, ``joint_positions`` mm, ``joint_orientations`` w x y z), ``frame_id``,
``num_bodies``, ``timestamp_usec``. The field variants of docs/formats.md are accepted
(:mod:`pipeline.io.body_collect`), including the ``kinect_mocap_studio`` layout.

The frames are read one at a time: each frame's text is parsed with ``orjson``, handed to the
collector (which keeps bodies only for the frames that hold one) and dropped, so the reading
costs the file's text plus 16 bytes a frame, never a Python object tree of the document; the
returned series has rows only for the frames that hold something (:mod:`pipeline.io.body_frames`).
The frames array is cut into one text slice per frame at the nlohmann frame separator in the
regular pretty layout, and by a scan with the standard library's decoder (values dropped once
scanned) in any other.
A document that neither cuts is parsed whole, which locates its JSON error; an error in a
frame is raised once the rest of the document has parsed, so a file that is not JSON says so
first, whatever its layout.

Units: positions in the file are millimetres and come out in metres, in the depth-camera frame
(+X right, +Y down, +Z away from the camera); a file whose positions are in another unit is
refused (:mod:`pipeline.io.body_frames`). The subject's body track is chosen by
:mod:`pipeline.io.body_track`.
"""

from __future__ import annotations

import json
import mmap
import re
from array import array
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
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
_FRAME_CLOSE = b"\n        }"
_FRAME_SEP = _FRAME_CLOSE + b"," + _FRAME_START
_FRAMES_END = _FRAME_CLOSE + b"\n    ]"
_BOM = b"\xef\xbb\xbf"
_SPACE = re.compile(r"[ \t\n\r]*")
_AFTER_ITEM = re.compile(r"[ \t\n\r]*([,\]])[ \t\n\r]*")
_scan = json.JSONDecoder().scan_once  # (text, start) -> (value, end); StopIteration if none


class _Irregular(Exception):
    """The document cannot be read frame by frame; parse it whole instead."""


@contextmanager
def _document(path: Path) -> Iterator[Any]:
    """The file's bytes: mapped when plain, inflated when gzip."""
    with open(path, "rb") as fh:
        if fh.read(2) == GZIP_MAGIC:
            yield read_input_bytes(path)
            return
        with mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as buf:
            yield buf


def _pretty_frames(buf: Any) -> tuple[dict, Iterator[bytes]] | None:
    """The top-level dict (``frames`` empty) and each frame's text, for the regular pretty
    layout; None for any other."""
    crlf = buf.find(b"\r\n", 0, 4096) >= 0

    def sep(text: bytes) -> bytes:
        return text.replace(b"\n", b"\r\n") if crlf else text

    frames_key, frame_start, frame_close, frame_sep, frames_end = map(
        sep, (_FRAMES_KEY, _FRAME_START, _FRAME_CLOSE, _FRAME_SEP, _FRAMES_END)
    )
    key = buf.find(frames_key)
    start = key + len(frames_key)
    first = buf[start : start + len(frame_start)]
    empty = first[:1] == b"]"
    end = buf.rfind(frames_end) if first == frame_start else -1
    if key < 0 or (not empty and end < start):
        return None
    rest = start + 1 if empty else end + len(frames_end)
    try:
        head = bytes(buf[:key]).removeprefix(_BOM)
        top = orjson.loads(head + b'\n    "frames": []' + bytes(buf[rest:]))
    except orjson.JSONDecodeError:
        return None
    if not isinstance(top, dict):
        return None

    def frames() -> Iterator[bytes]:
        if empty:
            return
        pos = start + len(frame_start) - 1  # at the frame's "{"
        while True:
            nxt = buf.find(frame_sep, pos, end)
            stop = end if nxt < 0 else nxt
            yield buf[pos : stop + len(frame_close)]
            if nxt < 0:
                return
            pos = nxt + len(frame_sep) - 1

    return top, frames()


def _scanned_frames(buf: Any) -> tuple[dict, Iterator[str]]:
    """The top-level dict (``frames`` empty) and each frame's text, for any layout: the
    standard library's decoder scans the document value by value (each value dropped once
    scanned) to find the frames array and its items. Raises ``_Irregular`` when the document
    is not a JSON object with one ``frames`` array (or nests deeper than the decoder goes)."""
    starts, stops = array("q"), array("q")  # where each frame's text begins and ends
    try:
        text = str(buf, "utf-8").removeprefix("\ufeff")
        pos = _skip(text, 0)
        frames_at = frames_end = -1
        if text[pos] != "{":
            raise _Irregular
        pos = _skip(text, pos + 1)
        while text[pos] != "}":
            key, pos = _scan(text, pos)
            pos = _skip(text, pos)
            if not isinstance(key, str) or text[pos] != ":":
                raise _Irregular
            pos = _skip(text, pos + 1)
            if key == "frames":
                if frames_at >= 0 or text[pos] != "[":
                    raise _Irregular
                frames_at, pos = pos, _items(text, pos, starts, stops)
                frames_end = pos
            else:
                pos = _scan(text, pos)[1]
            pos = _skip(text, pos)
            if text[pos] == ",":
                pos = _skip(text, pos + 1)
                if text[pos] == "}":
                    raise _Irregular
            elif text[pos] != "}":
                raise _Irregular
        if frames_at < 0 or _skip(text, pos + 1) != len(text):
            raise _Irregular
        top = orjson.loads(text[:frames_at] + "[]" + text[frames_end:])
    except (StopIteration, ValueError, RecursionError, IndexError):  # not JSON, not UTF-8, too deep
        raise _Irregular from None
    return top, (text[a:b] for a, b in zip(starts, stops, strict=True))


def _skip(text: str, pos: int) -> int:
    """The position of the first non-whitespace character at or after ``pos``."""
    return _SPACE.match(text, pos).end()


def _items(text: str, pos: int, starts: array, stops: array) -> int:
    """Scan the JSON array opening at ``pos``, appending where each item begins and ends to
    ``starts`` and ``stops``; the position after the array."""
    pos = _skip(text, pos + 1)
    if text[pos] == "]":
        return pos + 1
    while True:
        stop = _scan(text, pos)[1]
        starts.append(pos)
        stops.append(stop)
        after = _AFTER_ITEM.match(text, stop)
        if after is None:
            raise _Irregular
        pos = after.end()
        if after[1] == "]":
            return pos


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


def _collected(path: Path) -> FrameAccumulator:
    """The frames collected one at a time, cut at the pretty layout's separators or else by
    the scan; ``_Irregular`` when the document must be parsed whole."""
    with _document(path) as buf:
        pretty = _pretty_frames(buf)
        if pretty is not None:
            try:
                return _collect(path, *pretty)
            except _Irregular:  # a frame the separators cut wrongly: scan instead
                pass
        return _collect(path, *_scanned_frames(buf))


def _collect(path: Path, top: dict, texts: Iterator[bytes | str]) -> FrameAccumulator:
    """Parse and collect each frame's text; the first error in the frames is raised after
    the last frame has parsed (``_Irregular`` when one does not)."""
    error: JumplabError | None = None
    try:
        acc = FrameAccumulator(path, top)
    except JumplabError as err:
        error = err
    for text in texts:
        try:
            frame = orjson.loads(text)
        except orjson.JSONDecodeError:
            raise _Irregular from None
        if error is None:
            try:
                acc.add(frame)
            except JumplabError as err:
                error = err
    if error is not None:
        raise error
    return acc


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
        One row per frame holding the subject's body or an IMU sample, and the first and last
        frames (``info["frames"]`` counts every frame, ``info["frames_without_body"]`` those
        without the subject's body). ``time`` = ``timestamp_usec`` x 1e-6 s (device clock);
        per joint (n, 3) metres, NaN without a body;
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
    try:
        acc = _collected(path)
    except _Irregular:
        top = _load_document(path)
        if not isinstance(top["frames"], list):
            raise JumplabError("frames must be a list", path=path, where="field frames") from None
        return frames_to_timeseries(path, top, top["frames"], subject=subject, expected=expected)
    return acc.finish(subject=subject, expected=expected)
