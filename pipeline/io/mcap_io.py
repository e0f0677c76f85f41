"""One MCAP recording holding all streams: reader and writer (docs/formats.md "MCAP recordings").

Channel layout (JSON message encoding, JSON Schemas in ``pipeline/schemas/mcap/``):

==================  =============================  =============================================
topic               schema                         one message per
==================  =============================  =============================================
``/kinect/body``    ``kinect_body_frame.json``     Kinect frame: the frame dict of the JSON file
                                                   (mm) incl. ``timestamp_usec``
``/insole/left``    ``insole_sample.json``         insole sample (SI units, insole clock
``/insole/right``                                  ``time_s``); none where a side is empty
``/insole/events``  ``insole_event.json``          insole export event
``/treadmill/belt`` ``treadmill_belt.json``        belt sample (Kinect clock ``time_s``)
==================  =============================  =============================================

``log_time`` is each device's own time in integer nanoseconds (clamped at 0); messages are
written in ``log_time`` order. Recording-level facts (Kinect joint names, SDK version,
calibration; insole header) are MCAP metadata records ``jumplab.kinect`` /
``jumplab.insoles`` (JSON strings), user metadata goes to ``jumplab.session``.

The reader is sequential (``mcap.stream_reader.StreamReader``) and decodes into growing
arrays, so it never holds all messages; a file whose writer never called ``finish()`` is read
up to its last complete record with a warning in ``info["warnings"]``.
"""

from __future__ import annotations

import heapq
import math
import struct
from array import array
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import orjson

import pipeline
from pipeline.errors import JumplabError
from pipeline.io.atomic import atomic_open
from pipeline.io.body_frames import FrameAccumulator, timeseries_to_frames
from pipeline.io.channels import side_units
from pipeline.io.files import (
    MAX_SPAN_S,
    MCAP_MAGIC,
    first_beyond_span,
    first_not_increasing,
    open_input,
)
from pipeline.io.gaps import empty_rows_warning, gap_warnings
from pipeline.timeseries import Event, TimeSeries

SCHEMA_DIR = pipeline.SCHEMA_DIR / "mcap"
TOPICS = {
    "/kinect/body": "kinect_body_frame.json",
    "/insole/left": "insole_sample.json",
    "/insole/right": "insole_sample.json",
    "/insole/events": "insole_event.json",
    "/treadmill/belt": "treadmill_belt.json",
}
CHUNK_BYTES = 256 * 1024
"""Chunk size: small enough that a recording cut short loses little (only its last chunk)."""
_INSOLE_INFO_KEYS = (
    "sides", "start_time", "start_timestamp_ms", "duration_s", "serial_left", "serial_right",
    "insole_size", "recording_type", "name", "notes", "tag",
)  # fmt: skip
_KINECT_TOP_KEYS = ("joint_names", "sdk_version", "source_file", "camera_calibration", "floor")


def load_schema(name: str) -> dict:
    """A message JSON Schema from ``pipeline/schemas/mcap/``."""
    return orjson.loads((SCHEMA_DIR / name).read_bytes())


def _ns(t_s: float) -> int:
    return max(0, int(round(t_s * 1e9)))


def _num(x: float) -> float | None:
    return None if math.isnan(x) else float(x)


# --------------------------------------------------------------------------------------------
# writer
# --------------------------------------------------------------------------------------------
def _kinect_messages(ts: TimeSeries) -> Iterator[tuple[int, str, bytes]]:
    for frame in timeseries_to_frames(ts):
        yield frame["timestamp_usec"] * 1000, "/kinect/body", orjson.dumps(frame)


def _insole_messages(ts: TimeSeries, side: str) -> Iterator[tuple[int, str, bytes]]:
    s = side
    extra = [k for k in ("steps", "cop_velocity") if f"{s}_{k}" in ts]
    for i, t in enumerate(ts.time):
        force = float(ts[f"{s}_force_N"][i])
        if math.isnan(force) and np.isnan(ts[f"{s}_pressure_kPa"][i]).all():
            continue  # that side is empty on this row
        msg: dict[str, Any] = {
            "time_s": float(t),
            "pressure_kPa": ts[f"{s}_pressure_kPa"][i].tolist(),
            "acc_mps2": ts[f"{s}_acc_mps2"][i].tolist(),
            "gyro_radps": ts[f"{s}_gyro_radps"][i].tolist(),
            "force_N": _num(force),
            "cop": ts[f"{s}_cop"][i].tolist(),
        }
        for k in extra:
            msg[k] = _num(float(ts[f"{s}_{k}"][i]))
        yield _ns(t), f"/insole/{s}", orjson.dumps(msg)  # orjson writes NaN as null


def _event_messages(ts: TimeSeries) -> Iterator[tuple[int, str, bytes]]:
    for ev in ts.events:
        yield _ns(ev.time), "/insole/events", orjson.dumps({"time_s": ev.time, "name": ev.name})


def _belt_messages(ts: TimeSeries) -> Iterator[tuple[int, str, bytes]]:
    acc = ts["belt_acc_mps2"] if "belt_acc_mps2" in ts else None
    for i, t in enumerate(ts.time):
        msg = {"time_s": float(t), "belt_speed_mps": _num(float(ts["belt_speed_mps"][i]))}
        if acc is not None:
            msg["belt_acc_mps2"] = _num(float(acc[i]))
        yield _ns(t), "/treadmill/belt", orjson.dumps(msg)


def write_mcap(
    path: str | Path,
    *,
    kinect: TimeSeries | None = None,
    insoles: TimeSeries | None = None,
    treadmill: TimeSeries | None = None,
    metadata: dict[str, Any] | None = None,
) -> Path:
    """Write the given streams to one MCAP file (zstd chunks, JSON messages, see module doc).

    ``kinect``/``insoles``/``treadmill`` are TimeSeries as the file readers return them; only
    the chosen Kinect body is kept. ``metadata`` values that are not strings are JSON-encoded.
    """
    from mcap.writer import Writer

    streams: list[Iterator[tuple[int, str, bytes]]] = []
    meta: dict[str, dict[str, str]] = {}
    if kinect is not None:
        streams.append(_kinect_messages(kinect))
        meta["jumplab.kinect"] = {
            k: orjson.dumps(kinect.info.get(k)).decode() for k in _KINECT_TOP_KEYS
        }
    if insoles is not None:
        sides = [s for s in ("left", "right") if f"{s}_force_N" in insoles]
        streams += [_insole_messages(insoles, s) for s in sides]
        if insoles.events:
            streams.append(_event_messages(insoles))
        meta["jumplab.insoles"] = {
            k: orjson.dumps(insoles.info.get(k)).decode() for k in _INSOLE_INFO_KEYS
        }
    if treadmill is not None:
        streams.append(_belt_messages(treadmill))
    if metadata:
        meta["jumplab.session"] = {
            str(k): v if isinstance(v, str) else orjson.dumps(v).decode()
            for k, v in metadata.items()
        }
    with atomic_open(path, "wb") as fh:
        writer = Writer(fh, chunk_size=CHUNK_BYTES)
        writer.start(profile="", library="jumplab")
        channels: dict[str, int] = {}
        schemas: dict[str, int] = {}
        for topic, schema_file in TOPICS.items():
            if schema_file not in schemas:
                schema = load_schema(schema_file)
                schemas[schema_file] = writer.register_schema(
                    name=schema["title"],
                    encoding="jsonschema",
                    data=(SCHEMA_DIR / schema_file).read_bytes(),
                )
            channels[topic] = writer.register_channel(
                topic=topic, message_encoding="json", schema_id=schemas[schema_file]
            )
        for name, record in meta.items():  # first, so a reader has them before the frames
            writer.add_metadata(name, record)
        sequence = dict.fromkeys(TOPICS, 0)
        for log_time, topic, data in heapq.merge(*streams, key=lambda m: m[0]):
            writer.add_message(
                channel_id=channels[topic],
                log_time=log_time,
                publish_time=log_time,
                data=data,
                sequence=sequence[topic],
            )
            sequence[topic] += 1
        writer.finish()
    return Path(path)


# --------------------------------------------------------------------------------------------
# reader
# --------------------------------------------------------------------------------------------
class _Side:
    """Growing arrays of one insole's samples."""

    def __init__(self) -> None:
        self.time = array("d")
        self.values = array("d")  # 16 + 3 + 3 + 1 + 2 + 2 per sample
        self.has_extra = {"steps": False, "cop_velocity": False}

    def add(self, msg: dict) -> None:
        self.time.append(float(msg["time_s"]))
        row = [*msg["pressure_kPa"], *msg["acc_mps2"], *msg["gyro_radps"], msg["force_N"]]
        row += [*msg["cop"], msg.get("steps"), msg.get("cop_velocity")]
        if len(row) != 27:
            raise ValueError("wrong array length")
        for k in self.has_extra:
            self.has_extra[k] |= k in msg
        self.values.extend(math.nan if v is None else float(v) for v in row)


def read_mcap(path: str | Path) -> dict[str, TimeSeries]:
    """Read our MCAP layout into ``{"kinect", "insoles", "treadmill"}`` TimeSeries (those
    present), each as the matching file reader returns it."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Footer, Message, Metadata
    from mcap.stream_reader import CRCValidationError, StreamReader

    path = Path(path)
    warnings: list[str] = []
    topics: dict[int, str] = {}
    meta: dict[str, dict[str, str]] = {}
    kinect: FrameAccumulator | None = None
    sides = {"left": _Side(), "right": _Side()}
    events: list[Event] = []
    belt_t, belt_v, belt_a = array("d"), array("d"), array("d")
    belt_has_acc = False
    unknown: set[str] = set()
    n_messages = 0
    finished = False
    with open_input(path, decompress=False) as fh:
        if fh.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise JumplabError("not an MCAP file (bad magic bytes)", path=path, where="byte 0")
        fh.seek(0)
        records = StreamReader(fh, validate_crcs=True).records
        while True:
            try:
                record = next(records)
            except StopIteration:
                break
            except CRCValidationError:  # damage inside, not an unfinished writer
                raise JumplabError(
                    "damaged file: the data after this message fail their CRC check",
                    path=path,
                    where=f"message {n_messages}",
                ) from None
            except (McapError, EOFError, ValueError, OSError, struct.error) as err:
                warnings.append(
                    f"the file ends early or is damaged after {n_messages} messages "
                    f"({type(err).__name__}); the writer probably never finished: "
                    "read what was complete"
                )
                break
            except Exception as err:  # noqa: BLE001 - e.g. a zstd chunk that does not decompress
                raise JumplabError(
                    f"damaged file: the record after this message does not decode "
                    f"({type(err).__name__}: {err})",
                    path=path,
                    where=f"message {n_messages}",
                ) from None
            if isinstance(record, Footer):
                finished = True
            elif isinstance(record, Channel):
                topics[record.id] = record.topic
            elif isinstance(record, Metadata):
                meta[record.name] = dict(record.metadata)
            elif isinstance(record, Message):
                n_messages += 1
                topic = topics.get(record.channel_id, "?")
                try:
                    msg = orjson.loads(record.data)
                    if topic == "/kinect/body":
                        if kinect is None:
                            kinect = FrameAccumulator(path, _kinect_top(meta))
                        kinect.add(msg)
                    elif topic in ("/insole/left", "/insole/right"):
                        sides[topic.rsplit("/", 1)[1]].add(msg)
                    elif topic == "/insole/events":
                        events.append(Event(float(msg["time_s"]), str(msg["name"])))
                    elif topic == "/treadmill/belt":
                        belt_t.append(float(msg["time_s"]))
                        belt_v.append(_nan(msg["belt_speed_mps"]))
                        belt_has_acc |= "belt_acc_mps2" in msg
                        belt_a.append(_nan(msg.get("belt_acc_mps2")))
                    else:
                        unknown.add(topic)
                except (orjson.JSONDecodeError, KeyError, TypeError, ValueError) as err:
                    raise JumplabError(
                        f"bad {topic} message ({type(err).__name__}: {err})",
                        path=path,
                        where=f"message {n_messages} (log_time {record.log_time} ns)",
                    ) from None
    if not finished and not warnings:
        warnings.append("no MCAP footer: the writer never finished; read what was complete")
    if unknown:
        warnings.append(f"channels ignored: {sorted(unknown)}")

    out: dict[str, TimeSeries] = {}
    if kinect is not None:
        out["kinect"] = _with_meta(kinect.finish(), kinect.top, warnings)
    if any(len(s.time) for s in sides.values()):
        out["insoles"] = _insoles(path, sides, events, meta, warnings)
    if len(belt_t):
        t = np.frombuffer(belt_t, dtype=float).copy()
        _check_increasing(path, t, "/treadmill/belt")
        data = {"belt_speed_mps": np.frombuffer(belt_v, dtype=float).copy()}
        units = {"belt_speed_mps": "m/s"}
        if belt_has_acc:
            data["belt_acc_mps2"] = np.frombuffer(belt_a, dtype=float).copy()
            units["belt_acc_mps2"] = "m/s^2"
        belt_warnings = [*warnings, *gap_warnings(t)]
        empty = empty_rows_warning(t, np.isnan(data["belt_speed_mps"]), "belt speed")
        if empty:
            belt_warnings.append(empty)
        info = {"source": str(path), "warnings": belt_warnings}
        out["treadmill"] = TimeSeries(t, data, units, [], info)
    if not out:
        why = f" ({warnings[0]})" if warnings else ""
        raise JumplabError(
            f"no jumplab messages found{why}: expected some of {sorted(TOPICS)}", path=path
        )
    session = _decode_meta(meta.get("jumplab.session", {}))
    for ts in out.values():
        ts.info["session_metadata"] = session
    return out


def _nan(v: Any) -> float:
    return math.nan if v is None else float(v)


def _decode_meta(record: dict[str, str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in record.items():
        try:
            out[k] = orjson.loads(v)
        except orjson.JSONDecodeError:
            out[k] = v
    return out


def _kinect_top(meta: dict[str, dict[str, str]]) -> dict[str, Any]:
    """Top-level Kinect keys (file layout names) from the ``jumplab.kinect`` metadata."""
    top = _decode_meta(meta.get("jumplab.kinect", {}))
    top["k4abt_sdk_version"] = top.pop("sdk_version", None)
    return top


def _with_meta(ts: TimeSeries, top: dict, warnings: list[str]) -> TimeSeries:
    ts.info.update(
        camera_calibration=top.get("camera_calibration"),
        floor=top.get("floor"),
        source_file=top.get("source_file"),
    )
    ts.info["warnings"] = ts.info["warnings"] + warnings
    return ts


def _check_increasing(path: Path, t: np.ndarray, topic: str) -> None:
    """A channel's times (s) must increase and span at most ``MAX_SPAN_S``."""
    i = first_not_increasing(t)
    if i is not None:
        raise JumplabError(
            f"time_s does not increase ({t[i - 1]:g} -> {t[i]:g} s)",
            path=path,
            where=f"{topic} message {i + 1}",
        )
    i = first_beyond_span(t)
    if i is not None:
        raise JumplabError(
            f"time_s {t[i]:g} s is {t[i] - t[0]:.3g} s after the first message: expected a "
            f"recording shorter than {MAX_SPAN_S:g} s (a damaged time?)",
            path=path,
            where=f"{topic} message {i + 1}",
        )


def _insoles(
    path: Path,
    sides: dict[str, _Side],
    events: list[Event],
    meta: dict[str, dict[str, str]],
    warnings: list[str],
) -> TimeSeries:
    present = [s for s in ("left", "right") if len(sides[s].time)]
    times = {s: np.frombuffer(sides[s].time, dtype=float) for s in present}
    for s in present:
        _check_increasing(path, times[s], f"/insole/{s}")
    time = np.unique(np.concatenate(list(times.values())))
    n = len(time)
    data: dict[str, np.ndarray] = {}
    units: dict[str, str] = {}
    for s in present:
        vals = np.frombuffer(sides[s].values, dtype=float).reshape(-1, 27)
        rows = np.searchsorted(time, times[s])
        full = np.full((n, 27), np.nan)
        full[rows] = vals
        data[f"{s}_pressure_kPa"] = full[:, :16]
        data[f"{s}_acc_mps2"] = full[:, 16:19]
        data[f"{s}_gyro_radps"] = full[:, 19:22]
        data[f"{s}_force_N"] = full[:, 22]
        data[f"{s}_cop"] = full[:, 23:25]
        units.update(side_units(s))
        if sides[s].has_extra["steps"]:
            data[f"{s}_steps"], units[f"{s}_steps"] = full[:, 25], "1"
        if sides[s].has_extra["cop_velocity"]:
            data[f"{s}_cop_velocity"], units[f"{s}_cop_velocity"] = full[:, 26], "1/s"
    data = {k: np.ascontiguousarray(v) for k, v in data.items()}
    info: dict[str, Any] = dict.fromkeys(_INSOLE_INFO_KEYS)
    info.update(_decode_meta(meta.get("jumplab.insoles", {})))
    info["sides"] = present
    info["source"] = str(path)
    info["warnings"] = [*warnings, *gap_warnings(time)]
    for s in present:  # rows where only the other side sent a message
        empty = empty_rows_warning(time, np.isnan(data[f"{s}_force_N"]), f"{s} insole")
        if empty:
            info["warnings"].append(empty)
    return TimeSeries(time, data, units, events, info)
