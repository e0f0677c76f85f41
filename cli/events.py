"""``jumplab events``: the jumps (take-off, touchdown, flight, heights) in an insole record."""

from __future__ import annotations

from pathlib import Path

import click

FORMAT_WORDS = {
    "azure-kinect-json": "Azure Kinect body tracking",
    "treadmill-csv": "treadmill belt log",
    "mcap": "MCAP without insole channels",
}
# column -> format in the table (times to the ms, forces to the N, heights to the mm)
COLUMNS = {
    "takeoff_s": "{:.3f}",
    "touchdown_s": "{:.3f}",
    "flight_s": "{:.3f}",
    "jump_height_flight_m": "{:.3f}",
    "jump_height_impulse_m": "{:.3f}",
    "contact_time_s": "{:.3f}",
    "rsi": "{:.2f}",
    "peak_landing_force_N": "{:.0f}",
    "settled_s": "{:.3f}",
}


@click.command("events")
@click.argument("insole_file", type=click.Path(path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="Print JSON instead of a table.")
@click.option(
    "--body-weight-N",
    "body_weight_N",
    type=click.FloatRange(min=0.0, min_open=True),
    default=None,
    help="Body weight (N); from the stillest second of quiet standing when omitted.",
)
@click.option(
    "--insole-samples",
    type=click.Choice(["point", "interval_mean"]),
    default=None,
    help="What a sample is: the force at its time, or the mean force over its interval "
    "(sets the sub-sample timing of take-off and touchdown); default: the events stage's "
    "insole_samples (docs/interfaces.md).",
)
def events(
    insole_file: Path, as_json: bool, body_weight_N: float | None, insole_samples: str | None
) -> None:
    """List the jumps in an insole recording, in the file's own time.

    INSOLE_FILE is a Moticon .txt export or an MCAP recording with insoles.
    A flight is found below the force's unloaded baseline + max(20 N, 5 % body weight); its
    take-off and touchdown are where the force leaves and meets the flight's own noise floor,
    between samples. Only whole jumps are listed; the rest are "not counted", with the reason.
    Heights from flight time and (after quiet standing) from the take-off impulse; contact
    time and RSI for rebounds. "-" = not available.
    """
    import json

    from pipeline.errors import JumplabError
    from pipeline.events import detect_jumps
    from pipeline.io.registry import read_any
    from pipeline.stages import defaults

    if insole_file.is_dir():
        raise JumplabError(
            "is a folder; expected one insole recording (a Moticon .txt export or an MCAP file)",
            path=insole_file,
        )
    fmt, streams = read_any(insole_file)
    insoles = streams.get("insoles")
    if insoles is None:
        raise JumplabError(
            f"holds no insole data ({fmt} format: {FORMAT_WORDS.get(fmt, fmt)}); expected a "
            "Moticon insole export or an MCAP recording with insoles",
            path=insole_file,
        )
    try:
        params = defaults("events")
        params["insole_samples"] = insole_samples or params["insole_samples"]
        found = detect_jumps(insoles, body_weight_N=body_weight_N, **params)
    except JumplabError as err:
        raise JumplabError(err.problem, path=insole_file, where=err.where) from None
    bw = found.body_weight

    if as_json:
        doc = {
            "file": str(insole_file),
            "format": fmt,
            "body_weight_N": bw.value_N,
            "body_weight": bw.as_dict(),
            "warnings": list(insoles.info.get("warnings", [])),
            "jumps": [j.as_dict() for j in found.jumps],
            "not_counted": [
                {"start_s": r.start_s, "duration_s": r.duration_s, "reason": r.reason}
                for r in found.not_counted
            ],
        }
        click.echo(json.dumps(doc, indent=2))
        return
    n = len(found.jumps)
    weight = "unknown" if bw.value_N is None else f"{bw.value_N:.0f} N, {bw.source}"
    click.echo(f"{insole_file}: {n} jump{'s' if n != 1 else ''} (body weight {weight})")
    click.echo(f"  body weight: {bw.note}")
    for w in insoles.info.get("warnings", []):
        click.echo(f"  warning: {w}")
    for r in found.not_counted:
        click.echo(f"  not counted: {1000 * r.duration_s:.0f} ms at {r.start_s:.3f} s ({r.reason})")
    if not found.jumps:
        return
    header = ["#", *COLUMNS, "flags"]
    rows = [
        [
            str(k),
            *(
                "-" if getattr(j, c) is None else fmt.format(getattr(j, c))
                for c, fmt in COLUMNS.items()
            ),
        ]
        + [",".join(j.flags) or "-"]
        for k, j in enumerate(found.jumps, start=1)
    ]
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    for r in [header, *rows]:
        click.echo("  ".join(cell.rjust(w) for cell, w in zip(r, widths, strict=True)))
