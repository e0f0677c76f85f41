"""Treadmill belt log (CSV): reader and writer (docs/formats.md "Treadmill log").

Our writer's header is ``time_s,belt_speed_mps,belt_acc_mps2``; the reader also accepts
headers naming the units in brackets: ``time [s]``, ``speed [m/s]`` or ``speed [km/h]``,
``acceleration [m/s^2]`` (case and spacing free). ``time`` is on the Kinect clock: the
treadmill controller logs with the clock of the recording PC that also stamps the Kinect
(an assumption: docs/interfaces.md "Clock convention").
"""

from __future__ import annotations

import csv
import io
import math
import re
from pathlib import Path

import numpy as np

from pipeline.errors import JumplabError, quote
from pipeline.io.atomic import write_text
from pipeline.io.files import check_text_time, first_implausible, read_input_bytes, strict_float
from pipeline.io.gaps import empty_rows_warning, gap_warnings
from pipeline.timeseries import TimeSeries

# normalised header -> (channel, factor to SI)
_TIME = {"time_s": 1.0, "time[s]": 1.0, "t[s]": 1.0, "time[ms]": 1e-3}
_SPEED = {
    "belt_speed_mps": 1.0,
    "speed[m/s]": 1.0,
    "beltspeed[m/s]": 1.0,
    "speed[km/h]": 1 / 3.6,
    "beltspeed[km/h]": 1 / 3.6,
}
_ACC = {
    "belt_acc_mps2": 1.0,
    "acceleration[m/s^2]": 1.0,
    "acceleration[m/s2]": 1.0,
    "acceleration[m/s²]": 1.0,
    "beltacceleration[m/s^2]": 1.0,
}


def _norm(name: str) -> str:
    return re.sub(r"\s+", "", name.strip().lower())


def read_treadmill_csv(path: str | Path) -> TimeSeries:
    """Read a belt log into ``belt_speed_mps`` (n,) and optional ``belt_acc_mps2`` (n,).

    ``time`` in seconds on the Kinect clock; rows must have strictly increasing times. Missing
    rows and empty speeds are warnings with their place (:mod:`pipeline.io.gaps`).
    """
    path = Path(path)
    try:
        text = read_input_bytes(path).decode("utf-8-sig")
    except UnicodeDecodeError:
        raise JumplabError("not UTF-8 text", path=path) from None
    reader = csv.reader(io.StringIO(text))
    try:
        rows = list(reader)
    except csv.Error as err:
        raise JumplabError(
            f"not CSV text ({err})", path=path, where=f"line {reader.line_num}"
        ) from None
    while rows and not any(cell.strip() for cell in rows[-1]):
        rows.pop()
    if not rows:
        raise JumplabError("the file is empty", path=path)
    header = [_norm(h) for h in rows[0]]

    def find(table: dict[str, float], what: str, required: bool) -> tuple[int, float] | None:
        for k, h in enumerate(header):
            if h in table:
                return k, table[h]
        if required:
            raise JumplabError(
                f"no {what} column: expected one of {sorted(table)} in the header {rows[0]}",
                path=path,
                where="line 1",
            )
        return None

    t_col = find(_TIME, "time", True)
    v_col = find(_SPEED, "belt speed", True)
    a_col = find(_ACC, "belt acceleration", False)
    assert t_col is not None and v_col is not None
    cols = [t_col, v_col] + ([a_col] if a_col else [])
    values = np.full((len(rows) - 1, len(cols)), np.nan)
    for r, row in enumerate(rows[1:]):
        line = r + 2
        if len(row) != len(header):
            raise JumplabError(
                f"expected {len(header)} comma-separated fields, found {len(row)}",
                path=path,
                where=f"line {line}",
            )
        for j, (k, factor) in enumerate(cols):
            cell = row[k].strip()
            try:
                values[r, j] = strict_float(cell) * factor if cell else math.nan
            except ValueError:
                raise JumplabError(
                    f"column {quote(rows[0][k])} holds {quote(cell)}, expected a number",
                    path=path,
                    where=f"line {line}",
                ) from None
    if len(values) == 0:
        raise JumplabError("no data rows after the header", path=path, where="line 1")
    huge = first_implausible(values)
    if huge is not None:
        r, j = huge
        raise JumplabError(
            f"column {quote(rows[0][cols[j][0]])} holds {quote(rows[r + 1][cols[j][0]].strip())}, "
            "expected "
            "a finite number of plausible size",
            path=path,
            where=f"line {r + 2}",
        )
    time = values[:, 0]
    check_text_time(time, path, 2)
    empty = np.isnan(values[:, 1])
    if empty.all():
        raise JumplabError(
            f"column {rows[0][v_col[0]]!r} is empty on every row", path=path, where="line 2"
        )
    warnings = gap_warnings(time)
    message = empty_rows_warning(time, empty, "belt speed")
    if message:
        warnings.append(message)
    data = {"belt_speed_mps": values[:, 1].copy()}
    units = {"belt_speed_mps": "m/s"}
    if a_col:
        data["belt_acc_mps2"] = values[:, 2].copy()
        units["belt_acc_mps2"] = "m/s^2"
    return TimeSeries(time, data, units, [], {"source": str(path), "warnings": warnings})


def write_treadmill_csv(path: str | Path, ts: TimeSeries) -> Path:
    """Write ``time_s,belt_speed_mps[,belt_acc_mps2]`` (``%.10g``, empty cells for NaN)."""
    names = ["belt_speed_mps"] + (["belt_acc_mps2"] if "belt_acc_mps2" in ts else [])
    columns = [ts.time] + [ts[n] for n in names]

    def fmt(x: float) -> str:
        return "" if math.isnan(x) else f"{x:.10g}"

    lines = [",".join(["time_s", *names])]
    lines += [",".join(fmt(float(c[r])) for c in columns) for r in range(len(ts))]
    return write_text(path, "\n".join(lines) + "\n")
