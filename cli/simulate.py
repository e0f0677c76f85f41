"""``jumplab simulate``: write a virtual study in the real file formats (pipeline.synth)."""

from __future__ import annotations

import click

from pipeline.model.controllers import CONTROLLERS, described
from pipeline.synth.protocol import DEFAULT_TARGETS_M, INSOLE_RATE_HZ


def _int_list(value: str, option: str) -> list[int]:
    from pipeline.errors import JumplabError

    try:
        items = [int(v) for v in value.split(",") if v.strip()]
    except ValueError:
        raise JumplabError(
            f"expected comma-separated subject numbers like 1,2,3,4, got {value!r}",
            where=f"option {option}",
        ) from None
    if not items or any(i not in (1, 2, 3, 4) for i in items) or len(set(items)) != len(items):
        raise JumplabError(
            f"expected distinct paper Table-1 subjects among 1-4, got {value!r}",
            where=f"option {option}",
        )
    return items


def _conditions(value: str) -> list[str]:
    from pipeline.errors import JumplabError

    items = [v.strip() for v in value.split(",") if v.strip()]
    bad = [v for v in items if v not in CONTROLLERS]
    if not items or bad or len(set(items)) != len(items):
        raise JumplabError(
            f"expected distinct conditions among {', '.join(CONTROLLERS)}, got {value!r}",
            where="option --conditions",
        )
    return items


def _targets(value: str, subjects: list[int]) -> tuple[float, ...]:
    """Target distances (m) from ``--targets``; each must be reachable by every subject."""
    from pipeline.errors import JumplabError
    from pipeline.model.controllers import NO_CONTROL
    from pipeline.synth.protocol import REACH_MARGIN_M, aimed_vx0, domain_band
    from pipeline.synth.subject import VirtualSubject

    try:
        items = tuple(float(v) for v in value.split(",") if v.strip())
    except ValueError:
        items = ()
    if not items or len(set(items)) != len(items):
        raise JumplabError(
            f"expected distinct distances in metres like 0.2,0.35,0.5, got {value!r}",
            where="option --targets",
        )
    for number in subjects:
        subject = VirtualSubject.from_table1(number)
        band = domain_band(subject.params, NO_CONTROL)
        for target in items:
            try:
                aimed_vx0(subject.params, band, target, subject.max_reach_m - REACH_MARGIN_M)
            except ValueError as err:
                raise JumplabError(f"subject {number}: {err}", where="option --targets") from None
    return items


@click.command("simulate")
@click.option(
    "--out",
    "out_dir",
    required=True,
    type=click.Path(file_okay=False),
    help="Study folder to write (created; existing files are replaced).",
)
@click.option(
    "--subjects",
    default="1,2,3,4",
    show_default=True,
    help="Paper Table-1 subjects to simulate, comma-separated.",
)
@click.option(
    "--vertical",
    default=20,
    show_default=True,
    type=click.IntRange(0, 500),
    help="Vertical jumps per subject (session 'vertical').",
)
@click.option(
    "--forward",
    default=50,
    show_default=True,
    type=click.IntRange(0, 500),
    help="Forward jumps per subject, split evenly over the conditions.",
)
@click.option(
    "--conditions",
    default="none,buffer",
    show_default=True,
    help=f"Treadmill control conditions of the forward sessions: {described()}.",
)
@click.option(
    "--targets",
    default=",".join(f"{t:g}" for t in DEFAULT_TARGETS_M),
    show_default=True,
    help="Forward-jump target distances marked on the belt (m, take-off to landing ankle), "
    "comma-separated; the jumps aim at them in rotation.",
)
@click.option("--seed", default=0, show_default=True, type=int, help="Random seed.")
@click.option(
    "--kinect-gzip/--no-kinect-gzip",
    default=True,
    show_default=True,
    help="Write the Kinect JSON gzip-compressed (.json.gz).",
)
@click.option(
    "--mcap/--no-mcap",
    default=True,
    show_default=True,
    help="Also write each session as one MCAP recording (<session>_mcap/).",
)
@click.option(
    "--insole-rate",
    default=INSOLE_RATE_HZ,
    show_default=True,
    type=click.FloatRange(10.0, 200.0),
    help="Insole sampling rate (Hz).",
)
@click.option(
    "--belt-response",
    default=1.0,
    show_default=True,
    type=click.FloatRange(0.0, 3.0),
    help="How strongly the virtual subject responds to belt control: 0 = physics only; 1 = "
    "calibrated to the paper (about 8 % lower peak knee and ankle moments under buffer control).",
)
def simulate(out_dir, subjects, vertical, forward, conditions, targets, seed, kinect_gzip, mcap,
             insole_rate, belt_response):  # fmt: skip
    """Generate a virtual study: Table-1 subjects jumping on the treadmill.

    Writes study.toml, S<i>/subject.json and per session the Kinect JSON, Moticon insole
    export, belt log (and an MCAP copy) plus truth/ tables the pipeline never reads (with
    truth/torque_effect.csv per subject: the effect of belt control planted in its landings).
    Same seed, same bytes.
    """
    import time

    from pipeline.errors import JumplabError
    from pipeline.synth.study import write_study

    if abs(100.0 / insole_rate - round(100.0 / insole_rate)) > 1e-9:
        raise JumplabError(
            f"the Moticon export writes time with 2 decimals, so the rate must divide 100 Hz "
            f"(e.g. 25, 50, 100), got {insole_rate:g}",
            where="option --insole-rate",
        )
    numbers = _int_list(subjects, "--subjects")
    conds = _conditions(conditions)
    target_list = _targets(targets, numbers)
    if vertical == 0 and forward == 0:
        raise JumplabError("nothing to simulate", where="options --vertical/--forward")
    start = time.perf_counter()
    path = write_study(
        out_dir,
        subjects=numbers,
        vertical=vertical,
        forward=forward,
        conditions=conds,
        seed=seed,
        kinect_gzip=kinect_gzip,
        mcap=mcap,
        insole_rate_hz=insole_rate,
        belt_response=belt_response,
        targets_m=target_list,
        progress=lambda line: click.echo(f"  {line}", err=True),
    )
    click.echo(f"wrote {path} in {time.perf_counter() - start:.1f} s")
