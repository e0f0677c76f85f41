"""Leg stiffness identification (docs/model.md §2–3): parameter recovery on simulated landings.

Vertical landings are simulated with the reference model for the paper's Table-1 subject 1
(known k1/k2 per phase), sampled like the landings stage's insole-rate landing
(``info["insole_landing"]``, :mod:`pipeline.leg_kinematics`), optionally with noise, and
fitted. Recovery from generated sessions (Kinect + insoles) is tests/test_stiffness_recovery.py.
"""

from dataclasses import dataclass, field

import numpy as np
import pandas as pd
import pytest

from pipeline.constants import GRAVITY_MPS2
from pipeline.errors import JumplabError
from pipeline.leg_kinematics import com_hip_offset
from pipeline.model.equations import knee_angle
from pipeline.model.params import ModelParams
from pipeline.model.simulate import simulate_landing
from pipeline.stages import defaults
from pipeline.stiffness import PHASES, all_series, fit_stiffness, leg_stiffness_series
from pipeline.stiffness_figure import stiffness_figure
from pipeline.subject_params import segment_length, subject_model_params
from pipeline.timeseries import TimeSeries

PARAMS = ModelParams.for_table1_subject(1)
DROP_SD_M = 2e-4
"""The drop's error SD (m) in the noisy windows and the ``com_drop_sd_m`` they all carry."""
TRUTH = {
    "eccentric": (PARAMS.k1_ecc_N_per_m, PARAMS.k2_ecc_Nm_per_rad),
    "concentric": (PARAMS.k1_con_N_per_m, PARAMS.k2_con_Nm_per_rad),
}


def insole_window(params: ModelParams, traj, rate_hz: float, phase_s: float, jump: int):
    """A landing window carrying the insole-rate landing of a simulated vertical landing.

    Samples at ``rate_hz`` starting ``phase_s`` after touchdown, as the landings stage gives
    them: force on an insole scale whose standing force is m g · 1.03 (a 3 % gain error the fit
    must remove), the CoM drop r0 - r, r', r and the knee angle alpha(r).
    """
    t = np.arange(phase_s, 1.2, 1 / rate_hz)
    r0 = traj.r_m[0]
    r = np.interp(t, traj.t_s, traj.r_m)
    r_low = np.interp(traj.t_lowest_s, traj.t_s, traj.r_m)
    c, l = params.com_hip_offset_m, params.segment_length_m
    gain = 1.03
    landing = TimeSeries(
        t,
        {
            "grf_N": gain * np.interp(t, traj.t_s, traj.grf_N),
            "com_drop_m": r0 - r,
            "com_drop_sd_m": np.full(t.size, DROP_SD_M),
            "com_vy_mps": np.interp(t, traj.t_s, traj.r_dot_mps),
            "r_m": r,
            "knee_angle_rad": knee_angle(r, c, l),
        },
        info={
            "lowest_s": traj.t_lowest_s,
            "com_drop_lowest_m": r0 - r_low,
            "standing_force_N": gain * params.mass_kg * GRAVITY_MPS2,
            "r_td_m": r0,
            "knee_angle_td_rad": float(knee_angle(r0, c, l)),
            "knee_angle_lowest_rad": float(knee_angle(r_low, c, l)),
        },
    )
    grid = np.arange(-0.2, 2.0, 0.01)
    return TimeSeries(grid, {}, info={"jump": jump, "subject": "S1", "insole_landing": landing})


def vertical_windows(
    n_jumps: int, rate_hz: float, *, noisy: bool, seed: int = 0, params: ModelParams = PARAMS
):
    """Simulated vertical landings (speeds 1.4-2.2 m/s, touchdown heights up to 3 cm below the
    default) as insole-rate landing windows at ``rate_hz`` with random sample phases.

    Noise: 2 N on the force, ``DROP_SD_M`` on the drop (the force-platform drop's scatter, measured in
    :mod:`pipeline.leg_kinematics`) and 3 mm/s on r'.
    """
    rng = np.random.default_rng(seed)
    windows = []
    for j in range(n_jumps):
        vy0 = rng.uniform(-2.2, -1.4)
        y0 = params.touchdown_height_m - rng.uniform(0.0, 0.03)
        tr = simulate_landing(params, 0.0, 0.0, vy0_mps=vy0, y0_m=y0, output_dt_s=0.0005)
        w = insole_window(params, tr, rate_hz, rng.uniform(0, 1 / rate_hz), j)
        if noisy:
            land = w.info["insole_landing"]
            n = len(land)
            land = land.with_channels(
                {
                    "grf_N": land["grf_N"] + rng.normal(0, 2.0, n),
                    "com_drop_m": land["com_drop_m"] + rng.normal(0, DROP_SD_M),
                    "com_vy_mps": land["com_vy_mps"] + rng.normal(0, 0.003),
                }
            )
            w = TimeSeries(w.time, {}, info={**w.info, "insole_landing": land})
        windows.append(w)
    return windows


def relative_errors(fit):
    out = {}
    for _, row in fit.iterrows():
        k1, k2 = TRUTH[row["phase"]]
        out[row["phase"]] = (row["k1_N_per_m"] / k1 - 1, row["k2_Nm_per_rad"] / k2 - 1)
    return out


@pytest.mark.parametrize("rate_hz", [100.0, 50.0])
def test_noise_free_recovery_is_exact_and_ci_narrow(rate_hz):
    windows = vertical_windows(8, rate_hz, noisy=False)
    fit = fit_stiffness(windows, PARAMS.segment_length_m, mass_kg=PARAMS.mass_kg, n_boot=50, seed=0)
    assert list(fit["phase"]) == list(PHASES)
    for phase, (e1, e2) in relative_errors(fit).items():
        assert abs(e1) < 1e-3 and abs(e2) < 1e-3, (phase, e1, e2)
    for _, row in fit.iterrows():
        k1, k2 = TRUTH[row["phase"]]
        for name, truth, unit in (("k1", k1, "N_per_m"), ("k2", k2, "Nm_per_rad")):
            low, high = row[f"{name}_ci_low_{unit}"], row[f"{name}_ci_high_{unit}"]
            # contains the truth, up to 1e-4: the lowest point (which sets the ascent damping D)
            # is known only on the sample grid, a bias of about 5e-5 on the concentric k2
            assert low <= truth * (1 + 1e-4) and high >= truth * (1 - 1e-4), (row["phase"], name)
            assert (high - low) / truth < 0.01
        assert row["r2"] > 0.999
        assert row["n_jumps"] == 8 and row["n_samples"] > 8


def test_noisy_recovery_within_10_percent_at_100_hz():
    windows = vertical_windows(40, 100.0, noisy=True, seed=0)
    fit = fit_stiffness(
        windows, PARAMS.segment_length_m, mass_kg=PARAMS.mass_kg, n_boot=100, seed=0
    )
    for phase, (e1, e2) in relative_errors(fit).items():
        assert abs(e1) < 0.10 and abs(e2) < 0.10, (phase, e1, e2)
    for _, row in fit.iterrows():
        assert 0.0 <= row["r2"] <= 1.0
        assert row["k1_ci_low_N_per_m"] <= row["k1_N_per_m"] <= row["k1_ci_high_N_per_m"]
        assert row["k2_ci_low_Nm_per_rad"] <= row["k2_Nm_per_rad"] <= row["k2_ci_high_Nm_per_rad"]


def test_noisy_recovery_at_50_hz_k1_within_10_percent():
    """At 50 Hz the descent has ~5 samples per jump: k1 stays within 10 %, k2 is weaker."""
    windows = vertical_windows(40, 50.0, noisy=True, seed=0)
    fit = fit_stiffness(windows, PARAMS.segment_length_m, mass_kg=PARAMS.mass_kg, n_boot=0, seed=0)
    for phase, (e1, e2) in relative_errors(fit).items():
        assert abs(e1) < 0.10, (phase, e1)
        assert abs(e2) < 0.25, (phase, e2)


def test_damping_correction_is_what_makes_the_ascent_identifiable():
    windows = vertical_windows(6, 100.0, noisy=False)
    raw = fit_stiffness(
        windows,
        PARAMS.segment_length_m,
        mass_kg=PARAMS.mass_kg,
        damping_ratio=0.0,
        n_boot=0,
        seed=0,
    )
    e1, e2 = relative_errors(raw)["concentric"]
    assert abs(e1) > 0.10 or abs(e2) > 0.10  # the plain ratio F/Δ misreads the ascent
    corrected = fit_stiffness(
        windows, PARAMS.segment_length_m, mass_kg=PARAMS.mass_kg, n_boot=0, seed=0
    )
    e1, e2 = relative_errors(corrected)["concentric"]
    assert abs(e1) < 1e-3 and abs(e2) < 1e-3


def test_unphysical_eccentric_fit_leaves_the_ascent_unfitted():
    windows = []
    for w in vertical_windows(4, 100.0, noisy=False):
        land = w.info["insole_landing"]
        s2 = np.sin(land["knee_angle_rad"] / 2) ** 2
        # 1/k rising steeply with sin²(alpha/2): the line reaches sin² = 0 below zero (b < 0)
        land = land.with_channels({"grf_N": land["grf_N"] / (1 + 6 * (s2 - 0.85))})
        windows.append(TimeSeries(w.time, {}, info={**w.info, "insole_landing": land}))
    fit = fit_stiffness(
        windows, PARAMS.segment_length_m, mass_kg=PARAMS.mass_kg, n_boot=5, seed=0
    ).set_index("phase")
    assert np.isfinite(fit.loc["eccentric", "k1_N_per_m"])
    assert np.isnan(fit.loc["eccentric", "k2_Nm_per_rad"])
    assert fit.loc["concentric", ["k1_N_per_m", "k2_Nm_per_rad", "r2"]].isna().all()


def test_series_split_selection_and_calibration():
    (window,) = vertical_windows(1, 100.0, noisy=False)
    land = window.info["insole_landing"]
    s = leg_stiffness_series(window, mass_kg=74.0)
    ecc, con = s[s["phase"] == "eccentric"], s[s["phase"] == "concentric"]
    assert len(ecc) and len(con)
    # the lowest point separates the phases, with the guard band around it
    t_low = land.info["lowest_s"]
    assert ecc["t_s"].max() < t_low - 0.004 and con["t_s"].min() > t_low + 0.004
    assert (s["compression_m"] >= 0.01).all() and (s["t_s"] >= 0.02).all()
    # stiffness = force / compression, the force in newtons (the insole gain removed)
    np.testing.assert_allclose(s["stiffness_N_per_m"], s["grf_N"] / s["compression_m"])
    np.testing.assert_allclose(s["grf_N"], s["grf_insole_N"] / 1.03)
    # the knee angles are the landing's own, at the used samples
    used = np.isin(land.time, s["t_s"].to_numpy())
    np.testing.assert_allclose(s["knee_angle_rad"], land["knee_angle_rad"][used])
    # settled: the last used ascent sample still moves at >= 5 cm/s
    assert con["r_dot_mps"].iloc[-1] >= 0.05
    assert con["t_s"].max() < 1.0


def test_window_without_insole_landing_gives_no_samples():
    empty = TimeSeries(np.arange(-0.2, 0.5, 0.01), {}, info={"insole_landing": None})
    assert leg_stiffness_series(empty).empty
    with pytest.raises(JumplabError):
        fit_stiffness([empty], 0.43, mass_kg=70.0, **defaults("stiffness"))


@dataclass
class _Subject:
    id: str = "S1"
    height_m: float = 1.78
    mass_kg: float = 74.0
    foot_length_m: float | None = 0.27
    segment_lengths_m: dict = field(default_factory=lambda: {"thigh": 0.44, "shank": 0.42})


def _standing(c_m: float, leg_m: float, n: int = 50) -> TimeSeries:
    """Quiet standing: ankles at x = ±0.0 (z ±0.1), hips straight above, CoM c above the hips."""
    rng = np.random.default_rng(3)
    t = np.arange(n) / 30.0
    ankle_l = np.tile([0.0, 0.08, 0.1], (n, 1))
    ankle_r = np.tile([0.0, 0.08, -0.1], (n, 1))
    hip_l = ankle_l + [0.0, leg_m, 0.0]
    hip_r = ankle_r + [0.0, leg_m, 0.0]
    com = np.tile([0.0, 0.08 + leg_m + c_m, 0.0], (n, 1)) + rng.normal(0, 1e-4, (n, 3))
    return TimeSeries(
        t,
        {
            "com_m": com,
            "HIP_LEFT": hip_l,
            "HIP_RIGHT": hip_r,
            "ANKLE_LEFT": ankle_l,
            "ANKLE_RIGHT": ankle_r,
        },
    )


def _fit_frame():
    rows = [
        {"phase": phase, "k1_N_per_m": k1, "k2_Nm_per_rad": k2} for phase, (k1, k2) in TRUTH.items()
    ]
    return pd.DataFrame(rows)


def test_subject_model_params_and_toml_round_trip(tmp_path):
    subject = _Subject()
    standing = _standing(c_m=0.06, leg_m=0.84)
    assert com_hip_offset(standing) == pytest.approx(0.06, abs=1e-3)
    table = pd.DataFrame(
        {
            "type": ["forward", "forward", "vertical"],
            "y0_m": [0.88, 0.90, 0.5],
            "vy0_mps": [-1.2, -1.0, -3.0],
        }
    )
    params = subject_model_params(subject, _fit_frame(), standing, table)
    assert params.segment_length_m == pytest.approx(0.43)
    assert segment_length(subject) == pytest.approx(0.43)
    assert params.com_hip_offset_m == pytest.approx(0.06, abs=1e-3)
    assert params.touchdown_height_m == pytest.approx(0.89)  # forward jumps only
    assert params.vy0_mps == pytest.approx(-1.1)
    assert params.foot_heel_m == pytest.approx(-0.25 * 0.27)
    assert params.foot_toe_m == pytest.approx(0.75 * 0.27)
    assert params.k1_ecc_N_per_m == TRUTH["eccentric"][0]
    assert params.k2_con_Nm_per_rad == TRUTH["concentric"][1]
    path = params.to_toml(tmp_path / "model.toml")
    assert ModelParams.from_toml(path) == params


def test_subject_model_params_rejects_unphysical_fit_and_leg():
    subject = _Subject(segment_lengths_m={})
    assert segment_length(subject) == pytest.approx(0.245 * 1.78)
    standing = _standing(c_m=0.06, leg_m=0.84)
    table = pd.DataFrame({"type": ["forward"], "y0_m": [0.89], "vy0_mps": [-1.0]})
    bad = _fit_frame()
    bad.loc[1, "k2_Nm_per_rad"] = np.nan
    with pytest.raises(JumplabError, match="concentric"):
        subject_model_params(subject, bad, standing, table)
    too_high = pd.DataFrame({"type": ["forward"], "y0_m": [1.5], "vy0_mps": [-1.0]})
    with pytest.raises(JumplabError, match="leg"):
        subject_model_params(subject, _fit_frame(), standing, too_high)


def test_stiffness_figure_has_labelled_axes(tmp_path):
    from pipeline.figures import save

    windows = vertical_windows(4, 100.0, noisy=True, seed=2)
    fit = fit_stiffness(windows, PARAMS.segment_length_m, mass_kg=PARAMS.mass_kg, n_boot=0, seed=0)
    fig = stiffness_figure(all_series(windows), fit, PARAMS.segment_length_m, mass_kg=74.0)
    labels = sorted(ax.get_xlabel() for ax in fig.axes)
    assert labels == ["knee angle (deg)", "knee angle (deg)", "time after touchdown (s)"]
    assert all("(kN/m)" in ax.get_ylabel() for ax in fig.axes)
    # (a) is a mean over jumps sampled at different phases: its SD band must be drawn
    top = next(ax for ax in fig.axes if ax.get_xlabel() == "time after touchdown (s)")
    band_paths = [p for c in top.collections for p in c.get_paths() if len(p.vertices) > 10]
    assert len(band_paths) >= 2  # one band per curve (eccentric and concentric parts)
    mean_line = top.get_lines()[0].get_ydata()
    assert np.isfinite(mean_line).sum() > 50  # a mean on the common grid, not one jump's samples
    path = save(fig, tmp_path / "stiffness.png")
    assert path.stat().st_size > 10_000


def test_subject_params_toml_runs_in_jumplab_domain(tmp_path):
    from click.testing import CliRunner

    from cli.main import cli

    standing = _standing(c_m=0.06, leg_m=0.84)
    table = pd.DataFrame({"type": ["forward"], "y0_m": [0.89], "vy0_mps": [-1.1]})
    params = subject_model_params(_Subject(), _fit_frame(), standing, table)
    toml = params.to_toml(tmp_path / "S1_model.toml")
    out = tmp_path / "domain"
    args = ["domain", "--params", str(toml), "--x0", "-0.1:0.1:5", "--vx0", "0:1:4"]
    result = CliRunner().invoke(cli, [*args, "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert (out / "boundaries.csv").exists()


def test_fig3a_shows_the_model_k_alpha_next_to_the_measured_ratio():
    """Noise-free model landings: in descent the measured F / compression is the model's
    k(alpha) at the measured knee angle, so the two curves of Fig. 3a coincide there."""
    windows = vertical_windows(4, 100.0, noisy=False, seed=0)
    fit = fit_stiffness(windows, PARAMS.segment_length_m, mass_kg=PARAMS.mass_kg, n_boot=0, seed=0)
    fig = stiffness_figure(all_series(windows), fit, PARAMS.segment_length_m, mass_kg=74.0)
    top = next(ax for ax in fig.axes if ax.get_xlabel() == "time after touchdown (s)")
    lines = {line.get_label(): line for line in top.get_lines()}
    measured = lines["measured F / compression"]
    model = lines["model k(α) at the measured knee angle"]
    t = measured.get_xdata()
    lowest = float(lines["mean lowest CoM"].get_xdata()[0])
    # (the jumps reach their lowest points at different times: stop 10 ms before the mean one)
    descent = (
        (t < lowest - 0.01) & np.isfinite(measured.get_ydata()) & np.isfinite(model.get_ydata())
    )
    assert descent.sum() > 20
    np.testing.assert_allclose(model.get_ydata()[descent], measured.get_ydata()[descent], rtol=0.02)
