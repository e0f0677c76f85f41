"""``jumplab torque2d`` end to end on CSV/TOML files made from a closed-form motion."""

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from cli.main import cli
from pipeline.constants import GRAVITY_MPS2 as G

SEGMENTS = {
    "thigh": (7.5, 0.11, 0.43),
    "shank": (3.5, 0.05, 0.43),
    "foot": (1.1, 0.004, 0.45),
}
# leg shape relative to the hip (m), x forward, y up; knee slightly bent
SHAPE = {
    "hip": np.array([0.0, 0.0]),
    "knee": np.array([0.03, -0.43]),
    "ankle": np.array([-0.02, -0.85]),
    "toe": np.array([0.15, -0.93]),
}
HIP = np.array([0.2, 1.0])
ENDS = {"thigh": ("hip", "knee"), "shank": ("knee", "ankle"), "foot": ("ankle", "toe")}


def segments_toml(segments=SEGMENTS):
    lines = []
    for seg, (m, i, f) in segments.items():
        lines += [f"[{seg}]", f"mass_kg = {m}", f"inertia_kgm2 = {i}", f"com_fraction = {f}", ""]
    return "\n".join(lines)


def pendulum(rate_hz, duration_s=2.0, t0=5.0):
    """Rigid leg swinging about a fixed hip, with a known GRF under a moving CoP.

    Returns kinematics and force frames and the closed-form hip moment (N·m):
    M_H = I_H φ'' + g Σ m_i (x_i - x_H) - (r_P - r_H) x F.
    """
    t = t0 + np.arange(0.0, duration_s, 1.0 / rate_hz)
    tau = t - t0
    omega, amp = 2 * np.pi * 0.9, 0.5
    phi = amp * np.sin(omega * tau)
    phi_dd = -amp * omega**2 * np.sin(omega * tau)
    c, s = np.cos(phi), np.sin(phi)

    def place(v):
        return HIP + np.column_stack([c * v[0] - s * v[1], s * v[0] + c * v[1]])

    kin = {"time_s": t}
    for j, v in SHAPE.items():
        p = place(v)
        kin[f"{j}_x_m"], kin[f"{j}_y_m"] = p[:, 0], p[:, 1]
    fx = 30.0 * np.sin(2.0 * tau)
    fy = 400.0 + 100.0 * np.cos(1.5 * tau)
    cop_x = 0.25 + 0.05 * np.sin(tau)
    frc = {"time_s": t, "fx_N": fx, "fy_N": fy, "cop_x_m": cop_x}
    i_hip, grav = 0.0, np.zeros_like(t)
    for seg, (prox, dist) in ENDS.items():
        m, inertia, f = SEGMENTS[seg]
        cb = SHAPE[prox] + f * (SHAPE[dist] - SHAPE[prox])
        i_hip += inertia + m * float(cb @ cb)
        grav += m * G * (place(cb)[:, 0] - HIP[0])
    grf_moment = (cop_x - HIP[0]) * fy - (0.0 - HIP[1]) * fx
    expected = i_hip * phi_dd + grav - grf_moment
    return pd.DataFrame(kin), pd.DataFrame(frc), expected


@pytest.fixture
def files(tmp_path):
    kin, frc, expected = pendulum(200.0)
    kin.to_csv(tmp_path / "K.csv", index=False, float_format="%.12g")
    frc.to_csv(tmp_path / "F.csv", index=False, float_format="%.12g")
    (tmp_path / "S.toml").write_text(segments_toml())
    return tmp_path, expected


def invoke(d, *extra, kin="K.csv", frc="F.csv", seg="S.toml"):
    args = ["torque2d", "--kinematics", str(d / kin), "--forces", str(d / frc)]
    args += ["--segments", str(d / seg), "--out", str(d / "out"), *extra]
    return CliRunner().invoke(cli, args)


def test_end_to_end_closed_form_hip_moment(files):
    d, expected = files
    res = invoke(d, "--lowpass-hz", "0")
    assert res.exit_code == 0, res.output
    out = pd.read_csv(d / "out" / "moments.csv")
    assert list(out.columns) == ["time_s", "ankle_Nm", "knee_Nm", "hip_Nm"]
    np.testing.assert_allclose(out["hip_Nm"][3:-3], expected[3:-3], atol=0.05)
    assert "resampled" not in res.output
    assert not list((d / "out").glob(".*tmp"))  # atomic write left no temporary file


def test_end_to_end_filtered_matches_inside_the_record(files):
    d, expected = files
    res = invoke(d, "--lowpass-hz", "15")
    assert res.exit_code == 0, res.output
    out = pd.read_csv(d / "out" / "moments.csv")
    inner = slice(60, -60)
    np.testing.assert_allclose(out["hip_Nm"][inner], expected[inner], atol=0.3)


def test_forces_at_another_rate_are_resampled_and_said_so(tmp_path):
    kin, _, expected = pendulum(200.0)
    _, frc, _ = pendulum(1000.0)  # same signals at 1 kHz, covering the kinematics' span
    kin.to_csv(tmp_path / "K.csv", index=False, float_format="%.12g")
    frc.to_csv(tmp_path / "F.csv", index=False, float_format="%.12g")
    (tmp_path / "S.toml").write_text(segments_toml())
    res = invoke(tmp_path, "--lowpass-hz", "0")
    assert res.exit_code == 0, res.output
    assert "resampled linearly" in res.output
    out = pd.read_csv(tmp_path / "out" / "moments.csv")
    assert len(out) == len(kin)
    np.testing.assert_allclose(out["hip_Nm"][3:-3], expected[3:-3], atol=0.05)


def test_kinematics_outside_the_force_record_are_dropped_and_said_so(files):
    d, _ = files
    frc = pd.read_csv(d / "F.csv")
    frc.iloc[20:].to_csv(d / "F.csv", index=False, float_format="%.12g")
    res = invoke(d)
    assert res.exit_code == 0, res.output
    assert "inside the force record" in res.output
    out = pd.read_csv(d / "out" / "moments.csv")
    assert out["time_s"].iloc[0] == pytest.approx(frc["time_s"].iloc[20])


def break_csv(path, line, column, text):
    rows = path.read_text().splitlines()
    header = rows[0].split(",")
    fields = rows[line - 1].split(",")
    fields[header.index(column)] = text
    rows[line - 1] = ",".join(fields)
    path.write_text("\n".join(rows) + "\n")


@pytest.mark.parametrize(
    ("target", "line", "column", "text", "expect"),
    [
        ("K.csv", 7, "knee_y_m", "abc", "K.csv, line 7, column knee_y_m: expected a number"),
        ("K.csv", 9, "toe_x_m", "nan", "K.csv, line 9, column toe_x_m: expected a finite"),
        ("F.csv", 5, "fy_N", "", "F.csv, line 5, column fy_N: expected a number, found an empty"),
        ("K.csv", 12, "time_s", "5.0", "K.csv, line 12, column time_s: time_s must increase"),
        ("K.csv", 12, "time_s", "5.053", "K.csv, line 12, column time_s: time_s must increase"),
    ],
)
def test_bad_values_exit_2_naming_file_and_place(files, target, line, column, text, expect):
    d, _ = files
    break_csv(d / target, line, column, text)
    res = invoke(d)
    assert res.exit_code == 2
    assert expect in res.output
    assert "Traceback" not in res.output and len(res.output.strip().splitlines()) == 1


def test_missing_column_exits_2(files):
    d, _ = files
    pd.read_csv(d / "F.csv").drop(columns="cop_x_m").to_csv(d / "F.csv", index=False)
    res = invoke(d)
    assert res.exit_code == 2
    assert "F.csv, line 1: missing column(s) cop_x_m" in res.output


@pytest.mark.parametrize(
    ("toml", "expect"),
    [
        ("[thigh]\nmass_kg = 7.5\n", "S.toml, key thigh.inertia_kgm2: missing key"),
        ('[thigh]\nmass_kg = "heavy"\n', "S.toml, key thigh.mass_kg: expected a finite number"),
        ("[thigh]\nmass = 7.5\n", "S.toml, key thigh.mass: unknown key"),
        (
            "[thigh]\nmass_kg = 7\ninertia_kgm2 = 0.1\ncom_fraction = 1.5\n",
            "S.toml, key thigh.com_fraction: expected a value",
        ),
        ("[thigh\n", "S.toml: not valid TOML"),
    ],
)
def test_bad_segments_exit_2(files, toml, expect):
    d, _ = files
    good = segments_toml().split("[shank]")[1]
    (d / "S.toml").write_text(toml + "\n[shank]" + good)
    res = invoke(d)
    assert res.exit_code == 2
    assert expect in res.output


def test_missing_segment_table_exits_2(files):
    d, _ = files
    (d / "S.toml").write_text(segments_toml({k: SEGMENTS[k] for k in ("thigh", "shank")}))
    res = invoke(d)
    assert res.exit_code == 2 and "S.toml, [foot]: missing table" in res.output


def test_no_overlap_and_bad_cutoff_exit_2(files):
    d, _ = files
    res = invoke(d, "--lowpass-hz", "150")
    assert res.exit_code == 2 and "--lowpass-hz 150" in res.output and "Nyquist" in res.output
    frc = pd.read_csv(d / "F.csv")
    frc["time_s"] += 100.0
    frc.to_csv(d / "F.csv", index=False, float_format="%.12g")
    res = invoke(d)
    assert res.exit_code == 2 and "F.csv, column time_s: the force record" in res.output


def test_times_printed_coarser_than_the_rate_are_the_uniform_sampling(tmp_path):
    """150 Hz written to the millisecond (OpenSim TRC style): steps of 6 and 7 ms, each time
    within half a sample of the uniform axis; the moments are those of the exact times."""
    kin, frc, expected = pendulum(150.0)
    exact = tmp_path / "exact"
    coarse = tmp_path / "coarse"
    for folder, digits in ((exact, 12), (coarse, 3)):
        folder.mkdir()
        k, f = kin.copy(), frc.copy()
        k["time_s"] = k["time_s"].round(digits)
        f["time_s"] = f["time_s"].round(digits)
        k.to_csv(folder / "K.csv", index=False, float_format="%.12g")
        f.to_csv(folder / "F.csv", index=False, float_format="%.12g")
        (folder / "S.toml").write_text(segments_toml())
    assert set(np.round(np.diff(pd.read_csv(coarse / "K.csv")["time_s"]), 6)) == {0.006, 0.007}
    res = invoke(coarse, "--lowpass-hz", "0")
    assert res.exit_code == 0, res.output
    assert "resampled" not in res.output  # the forces share the printed times
    assert "150 Hz; no low-pass filter" in res.output
    got = pd.read_csv(coarse / "out" / "moments.csv")["hip_Nm"]
    np.testing.assert_allclose(got[3:-3], expected[3:-3], atol=0.05)
    res = invoke(exact, "--lowpass-hz", "8")
    assert "low-pass filtered at 8 Hz (-3 dB, zero lag)" in res.output
