"""``jumplab inspect FILE``: what a data file holds (format told by content, not extension)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import click

MANIFEST_KEYS = {"session.json": "files", "subject.json": "mass_kg"}


def _not_a_recording(path: Path) -> None:
    """Refuse a folder or a manifest with a sentence saying what it is and what reads it."""
    from pipeline.errors import JumplabError

    if not path.exists():
        raise JumplabError("no such file", path=path)
    if path.is_dir():
        raise JumplabError(
            "is a folder; inspect reads one recording (jumplab validate checks a session or "
            "study folder)",
            path=path,
        )
    if path.suffix == ".toml":
        raise JumplabError(
            "is a study manifest, not a recording; jumplab validate checks it", path=path
        )
    if path.suffix == ".json" and path.stat().st_size < 1_000_000:
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return
        if isinstance(doc, dict) and "frames" not in doc:
            for name, key in MANIFEST_KEYS.items():
                if key in doc or path.name == name:
                    kind = "session" if name == "session.json" else "subject"
                    raise JumplabError(
                        f"is a {kind} manifest ({name}), not a recording; jumplab validate "
                        "checks it and the files it names",
                        path=path,
                    )


def mcap_channels(path: str | Path) -> list[dict]:
    """Topic, schema, message count and span (s) of every channel of an MCAP file, from its
    summary section (empty when the file has none: a recording cut short)."""
    from mcap.reader import make_reader

    with open(path, "rb") as fh:
        try:
            summary = make_reader(fh).get_summary()
        except Exception:  # no or damaged summary: the recording reader reports what it can
            return []
    if summary is None:
        return []
    counts = summary.statistics.channel_message_counts if summary.statistics else {}
    return [
        {
            "topic": ch.topic,
            "schema": summary.schemas[ch.schema_id].name if ch.schema_id in summary.schemas else "",
            "messages": int(counts.get(ch.id, 0)),
        }
        for ch in sorted(summary.channels.values(), key=lambda c: c.topic)
    ]


def summarize(path: str) -> dict:
    """The facts ``inspect`` prints: format, streams, warnings and per-format details; for an
    MCAP file also its channels. A processed session from ``jumplab export-mcap`` (no raw
    recordings in it) has channels and no streams."""
    from pipeline.export_mcap import TOPICS as EXPORT_TOPICS
    from pipeline.io.registry import format_of

    _not_a_recording(Path(path))
    found = format_of(path)
    fmt = found.name
    channels = mcap_channels(path) if fmt == "mcap" else []
    exported = bool(channels) and {c["topic"] for c in channels} <= set(EXPORT_TOPICS)
    streams = {} if exported else found.read(path)  # a bad recording: its error
    out: dict = {"file": str(path), "format": fmt, "streams": [], "warnings": []}
    if fmt == "mcap":
        out["content"] = "a processed session (jumplab export-mcap)" if exported else "a recording"
        out["channels"] = channels
    for name, ts in streams.items():
        rate = ts.rate_hz
        out["streams"].append(
            {
                "name": name,
                "samples": len(ts),
                "rate_hz": None if math.isnan(rate) else round(rate, 6),
                "start_s": None if math.isnan(ts.start_s) else ts.start_s,
                "duration_s": ts.duration_s,
                "channels": ts.channels,
            }
        )
        out["warnings"] += [f"{name}: {w}" for w in ts.info.get("warnings", [])]
        info = ts.info
        if name == "kinect":
            for key in ("frames", "frames_without_body", "body_ids", "chosen_body_id",
                        "frame_id_gaps", "sdk_version"):  # fmt: skip
                out[key] = info.get(key)
            out["has_imu"] = "imu_acc_mps2" in ts
        elif name == "insoles":
            for key in ("sides", "insole_size", "start_time", "duration_s", "serial_left",
                        "serial_right", "recording_type"):  # fmt: skip
                out[key if key != "duration_s" else "header_duration_s"] = info.get(key)
            out["events"] = len(ts.events)
    return out


def _text(summary: dict) -> str:
    lines = [f"{summary['file']}: {summary['format']}"]
    for s in summary["streams"]:
        rate = "?" if s["rate_hz"] is None else f"{s['rate_hz']:.2f} Hz"
        start = "?" if s["start_s"] is None else f"{s['start_s']:.3f} s"
        lines.append(
            f"  {s['name']}: {s['samples']} samples at {rate}, start {start}, "
            f"duration {s['duration_s']:.3f} s, {len(s['channels'])} channels"
        )
    for c in summary.get("channels", []):
        lines.append(f"  channel {c['topic']}: {c['messages']} messages ({c['schema']})")
    skip = {"file", "format", "streams", "warnings", "channels"}
    for key, value in summary.items():
        if key not in skip:
            lines.append(f"  {key}: {value}")
    for w in summary["warnings"]:
        lines.append(f"  warning: {w}")
    return "\n".join(lines)


@click.command("inspect")
@click.argument("file", type=click.Path(dir_okay=True))
@click.option("--json", "as_json", is_flag=True, help="Print a JSON object instead of text.")
def inspect_command(file: str, as_json: bool) -> None:
    """Show what FILE holds: format, streams (samples, rate, span) and warnings.

    Reads Azure Kinect JSON (.json/.json.gz), Moticon text exports, treadmill CSV and MCAP;
    the format is told from the content.
    """
    summary = summarize(file)
    click.echo(json.dumps(summary, indent=2) if as_json else _text(summary))
