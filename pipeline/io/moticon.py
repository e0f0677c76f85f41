"""Moticon OpenGo insole text export: reader and writer.

The format is described in docs/formats.md "Moticon OpenGo insoles": tab-separated UTF-8 text,
``#`` header lines (start time, duration, serials, size, ...), the last ``#`` line naming the
columns. Left and right share one time axis (the insole clock); either side may be empty on a
row, which becomes NaN. Units are converted to SI: pressure N/cm² -> kPa (x 10), acceleration
g -> m/s² (x ``STANDARD_GRAVITY_MPS2``), angular rate deg/s -> rad/s. CoP stays in the
normalised insole coordinates [-0.5, 0.5] (X, Y as in the file); turn it into metres with
:func:`insole_outline_m`.

Event columns (``Left Events label[]`` / ``Left Events[]``, same for Right) become
:class:`~pipeline.timeseries.Event` named ``"<side> <label> <value>"``, e.g.
``"right Event 1"``.

Missing rows (a step of the time column longer than 1.5 sample intervals) and a side's empty
fields are reported in ``info["warnings"]`` with their place (:mod:`pipeline.io.gaps`); the rows
are returned as read, never filled in.
"""

from __future__ import annotations

import math
import re
from datetime import datetime
from pathlib import Path

import numpy as np

from pipeline.constants import STANDARD_GRAVITY_MPS2
from pipeline.errors import JumplabError, quote
from pipeline.io.atomic import write_text
from pipeline.io.channels import side_units
from pipeline.io.files import check_text_time, first_implausible, read_input_bytes, strict_float
from pipeline.io.gaps import empty_rows_warning, gap_warnings
from pipeline.timeseries import Event, TimeSeries

SIDES = ("left", "right")
XYZ = ("X", "Y", "Z")
TIME_FORMAT = "%d.%m.%Y %H:%M:%S.%f"
_DIGITS = re.compile(r"[0-9]{1,18}")
"""A header integer (size, start timestamp in ms): ASCII digits that fit in 64 bits (not
``str.isdigit``, which is true for '³')."""

INSOLE_SIZE_ANCHOR = 6
INSOLE_ANCHOR_M = (0.0975, 0.2742)
INSOLE_LENGTH_STEP_M = 0.010
INSOLE_SIZES = range(1, 11)


def insole_outline_m(size: int) -> tuple[float, float]:
    """Outline (width_m, length_m) of a Moticon OpenGo insole of the given size.

    Size 6 measures ``INSOLE_ANCHOR_M`` (docs/formats.md "Moticon OpenGo insoles"); other
    sizes are scaled linearly from it (an approximation): the length changes by
    ``INSOLE_LENGTH_STEP_M`` per size and the width keeps size 6's width/length ratio.
    Raises :class:`JumplabError` for a size that is not an integer 1..10.
    """
    if int(size) != size or int(size) not in INSOLE_SIZES:
        raise JumplabError(f"insole size must be an integer 1..10, got {size!r}")
    width0, length0 = INSOLE_ANCHOR_M
    length = length0 + INSOLE_LENGTH_STEP_M * (int(size) - INSOLE_SIZE_ANCHOR)
    return width0 * length / length0, length


def _side_columns(side: str) -> list[str]:
    """The 25 required columns of one side, in file order."""
    return (
        [f"{side} pressure {k}[N/cm²]" for k in range(1, 17)]
        + [f"{side} acceleration {a}[g]" for a in XYZ]
        + [f"{side} angular {a}[dps]" for a in XYZ]
        + [f"{side} total force[N]"]
        + [f"{side} center of pressure {a}[-0.5...+0.5]" for a in XYZ[:2]]
    )


def _duration_s(text: str) -> float | None:
    parts = text.strip().split(":")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        return None
    total = 0.0
    for v in values:
        total = total * 60 + v
    return total


def _format_duration(seconds: float) -> str:
    ms = int(round(seconds * 1000))
    h, rem = divmod(ms, 3_600_000)
    m, rem = divmod(rem, 60_000)
    s = rem / 1000
    return f"{h:02d}:{m:02d}:{s:06.3f}" if h else f"{m:02d}:{s:06.3f}"


def read_moticon(path: str | Path) -> TimeSeries:
    """Read a Moticon OpenGo text export into a TimeSeries (insole clock, SI units).

    Returns
    -------
    TimeSeries
        ``time`` s (the file's ``time`` column); per side present ``{s}_pressure_kPa``
        (n, 16), ``{s}_acc_mps2`` (n, 3), ``{s}_gyro_radps`` (n, 3), ``{s}_force_N`` (n,),
        ``{s}_cop`` (n, 2) normalised; optional ``{s}_steps``, ``{s}_cop_velocity``; NaN where
        a side is empty on a row. Events from the event columns. ``info`` as in docs/formats.md
        "Moticon OpenGo insoles".
    """
    path = Path(path)
    raw = read_input_bytes(path)
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        line = raw[: err.start].count(b"\n") + 1
        raise JumplabError("not UTF-8 text", path=path, where=f"line {line}") from None
    lines = [line.removesuffix("\r") for line in text.split("\n")]  # not splitlines(): U+2028
    n_head = 0
    while n_head < len(lines) and lines[n_head].startswith("#"):
        n_head += 1
    if n_head == 0:
        raise JumplabError(
            "not a Moticon export: expected '#' header lines", path=path, where="line 1"
        )
    header: dict[str, str] = {}
    for line in lines[: n_head - 1]:
        key, _, value = line[1:].partition(":")
        header[key.strip().lower()] = value.strip()
    columns = lines[n_head - 1][1:].strip().split("\t")
    col_line = f"line {n_head}"
    index = {name: k for k, name in enumerate(columns)}
    if "time" not in index:
        found = next((d for d in (";", ",", "|") if d in lines[n_head - 1]), None)
        hint = f": the column line is separated by {found!r}, expected tabs" if found else ""
        raise JumplabError(f"no 'time' column{hint}", path=path, where=col_line)
    sides = [s for s in SIDES if f"{s} pressure 1[N/cm²]" in index]
    if not sides:
        raise JumplabError("no left or right insole columns", path=path, where=col_line)
    for side in sides:
        missing = [c for c in _side_columns(side) if c not in index]
        if missing:
            raise JumplabError(
                f"missing column {missing[0]!r} ({len(missing)} missing)",
                path=path,
                where=col_line,
            )
    label_cols = {k: name for k, name in enumerate(columns) if name.endswith(" label[]")}
    numeric = [k for k in range(len(columns)) if k not in label_cols]

    rows = lines[n_head:]
    while rows and not rows[-1].strip():
        rows.pop()
    if not rows:
        raise JumplabError("no data rows after the header", path=path, where=col_line)
    n, ncol = len(rows), len(columns)
    values = np.full((n, ncol), np.nan)
    labels: dict[int, list[tuple[int, str]]] = {k: [] for k in label_cols}
    nan = math.nan
    # strict_float (refusing '3_7_5' and non-ASCII digits) only where a row could hold them
    number = float if all(r.isascii() and "_" not in r for r in rows) else strict_float
    for r, line in enumerate(rows):
        fields = line.split("\t")
        if len(fields) != ncol:
            raise JumplabError(
                f"expected {ncol} tab-separated fields, found {len(fields)}",
                path=path,
                where=f"line {n_head + r + 1}",
            )
        try:
            values[r, numeric] = [number(fields[k]) if fields[k] else nan for k in numeric]
        except ValueError:
            bad = next(k for k in numeric if fields[k] and not _is_float(fields[k]))
            hint = (
                " with a decimal point (this one has a decimal comma: export with '.')"
                if re.fullmatch(r"-?\d+,\d+", fields[bad])
                else ""
            )
            raise JumplabError(
                f"column {quote(columns[bad])} holds {quote(fields[bad])}, expected a number{hint}",
                path=path,
                where=f"line {n_head + r + 1}",
            ) from None
        for k in label_cols:
            if fields[k]:
                labels[k].append((r, fields[k]))

    huge = first_implausible(values)
    if huge is not None:
        r, k = huge
        raise JumplabError(
            f"column {columns[k]!r} holds {values[r, k]:g}, expected a finite number of "
            "plausible size",
            path=path,
            where=f"line {n_head + r + 1}",
        )
    time = values[:, index["time"]]
    check_text_time(time, path, n_head + 1)

    def col(name: str) -> np.ndarray:
        return values[:, index[name]]

    data: dict[str, np.ndarray] = {}
    units: dict[str, str] = {}
    for s in sides:
        cols = _side_columns(s)
        block = np.column_stack([col(c) for c in cols])
        data[f"{s}_pressure_kPa"] = block[:, :16] * 10.0
        data[f"{s}_acc_mps2"] = block[:, 16:19] * STANDARD_GRAVITY_MPS2
        data[f"{s}_gyro_radps"] = np.deg2rad(block[:, 19:22])
        data[f"{s}_force_N"] = block[:, 22].copy()
        data[f"{s}_cop"] = block[:, 23:25].copy()
        units.update(side_units(s))
        if f"{s} steps[]" in index:
            data[f"{s}_steps"] = col(f"{s} steps[]").copy()
            units[f"{s}_steps"] = "1"
        if f"{s} COP velocity[1]" in index:
            data[f"{s}_cop_velocity"] = col(f"{s} COP velocity[1]").copy()
            units[f"{s}_cop_velocity"] = "1/s"

    events: list[Event] = []
    for k, name in label_cols.items():
        group = name[: -len(" label[]")]
        side = group.split()[0].lower()
        value_col = index.get(group + "[]")
        for r, label in labels[k]:
            value = values[r, value_col] if value_col is not None else nan
            suffix = f" {value:g}" if not math.isnan(value) else ""
            events.append(Event(float(time[r]), f"{side} {label}{suffix}"))

    warnings = []
    known = {"time", *label_cols.values()}
    for s in SIDES:
        known |= set(_side_columns(s)) | {f"{s} steps[]", f"{s} COP velocity[1]"}
    known |= {name[: -len(" label[]")] + "[]" for name in label_cols.values()}
    unknown = [c for c in columns if c not in known]
    if unknown:
        warnings.append(f"columns ignored: {unknown}")
    warnings += gap_warnings(time)
    for s in sides:
        force = data[f"{s}_force_N"]
        empty = np.isnan(force)
        message = empty_rows_warning(time, empty, f"{s} insole")
        if message:
            warnings.append(message)
        if not empty.all() and np.nanmax(np.abs(force)) == 0.0:
            warnings.append(f"{s} total force is 0 N on every row: is that insole dead?")

    start = header.get("start time", "")
    try:
        start_iso = datetime.strptime(start, TIME_FORMAT).isoformat(timespec="milliseconds")
    except ValueError:
        if start:
            warnings.append(f"start time {quote(start)} not in the format dd.mm.yyyy HH:MM:SS.fff")
        start_iso = None
    stamp = header.get("start timestamp")
    serials = dict(re.findall(r"(Left|Right)\s+(\S+?)(?:,|$)", header.get("sensor insoles", "")))
    size_text = header.get("size", "")
    duration = _duration_s(header.get("duration", ""))
    info = {
        "sides": sides,
        "start_time": start_iso,
        "start_timestamp_ms": int(stamp) if stamp and _DIGITS.fullmatch(stamp) else None,
        "duration_s": duration if duration is not None else float(time[-1] - time[0]),
        "serial_left": serials.get("Left"),
        "serial_right": serials.get("Right"),
        "insole_size": int(size_text) if _DIGITS.fullmatch(size_text) else None,
        "recording_type": header.get("recording type"),
        "name": header.get("name"),
        "notes": header.get("notes"),
        "tag": header.get("tag"),
        "source": str(path),
        "warnings": warnings,
    }
    return TimeSeries(time, data, units, events, info)


def _is_float(text: str) -> bool:
    try:
        strict_float(text)
    except ValueError:
        return False
    return True


def _quantise(values: np.ndarray, step: float) -> np.ndarray:
    return np.round(values / step) * step


def write_moticon(path: str | Path, ts: TimeSeries) -> Path:
    """Write ``ts`` (as :func:`read_moticon` returns it) as a Moticon text export.

    Quantised like the real exports: time 2 decimals, pressure 0.25 N/cm², force 1 N,
    acceleration / angular rate / CoP 6 decimals; NaN -> empty field. The header comes from
    ``ts.info`` (``start_time`` ISO 8601, ``start_timestamp_ms``, ``duration_s``, serials,
    ``insole_size``, ``recording_type``, ``name``, ``notes``, ``tag``). Events named
    ``"<side> <label> <value>"`` go to that side's event columns.
    """
    info = ts.info
    sides = [s for s in SIDES if f"{s}_pressure_kPa" in ts]
    if not sides:
        raise ValueError("write_moticon needs left_* and/or right_* insole channels")
    n = len(ts)
    # (column names, cells) in the order of the real exports
    groups: list[tuple[list[str], np.ndarray]] = [(["time"], _cells(ts.time[:, None], "%.2f"))]
    for s in SIDES:
        if s in sides:
            cells = np.hstack(
                [
                    _cells(_quantise(ts[f"{s}_pressure_kPa"] / 10.0, 0.25), "%.2f"),
                    _cells(ts[f"{s}_acc_mps2"] / STANDARD_GRAVITY_MPS2, "%.6f"),
                    _cells(np.rad2deg(ts[f"{s}_gyro_radps"]), "%.6f"),
                    _cells(np.round(ts[f"{s}_force_N"])[:, None], "%.2f"),
                    _cells(ts[f"{s}_cop"], "%.6f"),
                ]
            )
        else:
            cells = np.full((n, 25), "", dtype=object)
        groups.append((_side_columns(s), cells))
    for s in ("right", "left"):
        if f"{s}_steps" in ts:
            groups.append(([f"{s} steps[]"], _cells(ts[f"{s}_steps"][:, None], "%.2f")))
    event_cols: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    pattern = re.compile(r"^(left|right) (.+?)(?: (-?[0-9.]+))?$")
    row_of = {float(t): r for r, t in enumerate(ts.time)}
    for ev in ts.events:
        m = pattern.match(ev.name)
        r = row_of.get(float(ev.time))
        if m is None or r is None:
            raise ValueError(f"event {ev.name!r} at {ev.time} s cannot be written to a row")
        group = m.group(1).capitalize() + " Events"
        labels, vals = event_cols.setdefault(
            group, (np.full(n, "", dtype=object), np.full(n, np.nan))
        )
        labels[r] = m.group(2)
        vals[r] = float(m.group(3)) if m.group(3) else np.nan
    for group in ("Right Events", "Left Events"):
        if group in event_cols:
            labels, vals = event_cols[group]
            cells = np.column_stack([labels, _cells(vals[:, None], "%.2f")[:, 0]])
            groups.append(([f"{group} label[]", f"{group}[]"], cells))
    for s in SIDES:
        if f"{s}_cop_velocity" in ts:
            groups.append(
                ([f"{s} COP velocity[1]"], _cells(ts[f"{s}_cop_velocity"][:, None], "%.6f"))
            )
    columns = [c for names, _ in groups for c in names]
    cells = np.hstack([c for _, c in groups])

    start = info.get("start_time")
    head = []
    if info.get("start_timestamp_ms") is not None:
        head.append(f"# Start timestamp: {int(info['start_timestamp_ms'])}")
    if start:
        head.append(f"# Start time: {datetime.fromisoformat(start).strftime(TIME_FORMAT)[:-3]}")
    duration = info.get("duration_s")
    if duration is None:
        duration = ts.duration_s
    serial_l, serial_r = info.get("serial_left"), info.get("serial_right")
    head += [
        f"# Duration: {_format_duration(float(duration))}",
        "# Sensor insoles: "
        + ", ".join(f"{side} {sn}" for side, sn in (("Left", serial_l), ("Right", serial_r)) if sn),
        f"# Size: {info.get('insole_size') or ''}",
        f"# Recording type: {info.get('recording_type') or 'normal'}",
        f"# Name: {info.get('name') or ''}",
        f"# Notes: {info.get('notes') or ''}",
        f"# Tag: {info.get('tag') or ''}",
        "# " + "\t".join(columns),
    ]
    body = "\n".join(map("\t".join, cells.tolist()))
    return write_text(path, "\n".join(head) + "\n" + body + "\n")


def _cells(values: np.ndarray, fmt: str) -> np.ndarray:
    """Format a (n, k) float array as strings, NaN -> ''."""
    values = np.asarray(values, dtype=float)
    out = np.array([fmt % v for v in values.ravel().tolist()], dtype=object).reshape(values.shape)
    out[np.isnan(values)] = ""
    return out
