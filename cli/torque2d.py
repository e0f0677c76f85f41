"""``jumplab torque2d``: sagittal-plane ankle, knee and hip moments of a leg (docs/model.md §8)."""

from __future__ import annotations

from pathlib import Path

import click


@click.command("torque2d")
@click.option(
    "--kinematics",
    "kinematics_path",
    required=True,
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    help="CSV: time_s, hip_x_m, hip_y_m, knee_x_m, knee_y_m, ankle_x_m, ankle_y_m, toe_x_m, "
    "toe_y_m (x forward, y up, uniform sampling).",
)
@click.option(
    "--forces",
    "forces_path",
    required=True,
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    help="CSV: time_s, fx_N, fy_N, cop_x_m (GRF on the foot; CoP on the floor, y = 0). "
    "Resampled linearly onto the kinematics' times if they differ.",
)
@click.option(
    "--segments",
    "segments_path",
    required=True,
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    help="TOML with tables [thigh], [shank], [foot]: mass_kg, inertia_kgm2 (about the CoM), "
    "com_fraction (from the proximal joint).",
)
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False, path_type=Path))
@click.option(
    "--lowpass-hz",
    default=6.0,
    show_default=True,
    type=click.FloatRange(min=0.0),
    help="Zero-lag Butterworth cutoff applied to positions and forces alike; 0 = no filtering.",
)
def torque2d(
    kinematics_path: Path,
    forces_path: Path,
    segments_path: Path,
    out_dir: Path,
    lowpass_hz: float,
) -> None:
    """Net joint moments (N·m) by 2-D inverse dynamics; writes OUT/moments.csv.

    Moment of the proximal on the distal segment, counter-clockwise positive with x forward
    drawn to the right and y up (seen from the subject's right side): ankle dorsiflexor, knee
    extensor, hip flexor > 0 (docs/torque_convention.md).
    """
    import numpy as np

    from pipeline.errors import JumplabError
    from pipeline.io.atomic import write_csv
    from pipeline.torque import (
        FORCES_COLUMNS,
        JOINTS,
        KINEMATICS_COLUMNS,
        joint_moments_2d,
        read_numeric_csv,
        read_segments_toml,
        uniform_time_axis,
    )

    kin, kin_lines = read_numeric_csv(kinematics_path, KINEMATICS_COLUMNS)
    frc, _ = read_numeric_csv(forces_path, FORCES_COLUMNS)
    segments = read_segments_toml(segments_path)

    t, i = uniform_time_axis(kin["time_s"])
    if i is not None:
        before = f"{kin['time_s'][i - 1]:g}" if i > 0 else "the start"
        raise JumplabError(
            f"time_s must increase in uniform steps (within half a sample), but "
            f"{kin['time_s'][i]:g} follows {before}",
            path=kinematics_path,
            where=f"line {kin_lines[i]}, column time_s",
        )
    tf = frc["time_s"]
    printed = kin["time_s"]  # as in the file; the forces may share those samples
    inside = (printed >= tf[0]) & (printed <= tf[-1])
    if inside.sum() < 3:
        raise JumplabError(
            f"the force record ({tf[0]:g} to {tf[-1]:g} s) overlaps fewer than 3 samples of "
            f"the kinematics ({t[0]:g} to {t[-1]:g} s)",
            path=forces_path,
            where="column time_s",
        )
    if not inside.all():
        click.echo(
            f"torque2d: using the {int(inside.sum())} of {len(t)} kinematic samples inside the "
            f"force record ({tf[0]:g} to {tf[-1]:g} s)",
            err=True,
        )
        kin = {k: v[inside] for k, v in kin.items()}
        printed = kin["time_s"]
        t, _ = uniform_time_axis(printed)
    same_times = len(tf) == len(t) and np.allclose(tf, printed, rtol=0.0, atol=1e-9)
    if same_times:
        fx, fy, cop_x = frc["fx_N"], frc["fy_N"], frc["cop_x_m"]
    else:
        click.echo(
            "torque2d: forces resampled linearly onto the kinematics' times "
            f"({len(tf)} -> {len(t)} samples)",
            err=True,
        )
        fx, fy, cop_x = (np.interp(t, tf, frc[c]) for c in ("fx_N", "fy_N", "cop_x_m"))

    joints = {j: np.column_stack([kin[f"{j}_x_m"], kin[f"{j}_y_m"]]) for j in JOINTS}
    rate_hz = 1.0 / float(np.median(np.diff(t)))
    if lowpass_hz >= 0.5 * rate_hz:
        raise JumplabError(
            f"the cutoff must be below the Nyquist frequency {0.5 * rate_hz:g} Hz of the "
            "kinematics, or 0 for no filtering",
            where=f"--lowpass-hz {lowpass_hz:g}",
        )
    moments = joint_moments_2d(
        t,
        joints,
        np.column_stack([fx, fy]),
        np.column_stack([cop_x, np.zeros_like(cop_x)]),
        segments,
        lowpass_hz=lowpass_hz,
    )
    path = write_csv(out_dir / "moments.csv", moments)
    filtered = (
        f"kinematics and forces low-pass filtered at {lowpass_hz:g} Hz (-3 dB, zero lag)"
        if lowpass_hz > 0
        else "no low-pass filter"
    )
    click.echo(f"torque2d: wrote {path} ({len(moments)} samples at {rate_hz:.4g} Hz; {filtered})")
