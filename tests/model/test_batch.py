"""The numba batch engine against the DOP853 reference and against itself (docs/model.md §1–6)."""

import subprocess
import sys

import numpy as np
import pytest

from pipeline.model import equations as eq
from pipeline.model.batch import DEFAULT_DT_S
from pipeline.model.params import ModelParams
from pipeline.model.simulate import simulate_landing

BASE = ModelParams.for_table1_subject(1)
RNG_SEED = 20260514


def test_model_modules_do_not_import_numba():
    code = (
        "import sys\n"
        "import pipeline.model.domain, pipeline.model.simulate, cli.domain\n"
        "print('numba' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_rational_stiffness_equals_trigonometric_form():
    from pipeline.model import batch

    constants = batch._constants(BASE)
    r = np.linspace(BASE.collapse_radius_m, BASE.touchdown_height_m + 0.05, 50)
    for k1, k2, phase in (
        (BASE.k1_ecc_N_per_m, BASE.k2_ecc_Nm_per_rad, eq.DESCENT),
        (BASE.k1_con_N_per_m, BASE.k2_con_Nm_per_rad, eq.ASCENT),
    ):
        rational = np.array([batch._stiffness(v, k1, k2, constants) for v in r])
        np.testing.assert_allclose(rational, eq.stiffness_at_radius(r, BASE, phase), rtol=1e-12)


def _random_points(n, seed):
    rng = np.random.default_rng(seed)
    vx0 = rng.uniform(-0.5, 2.0, n)
    x0 = rng.uniform(-0.45, 0.35, n)
    return x0, vx0


@pytest.mark.parametrize(
    ("controller", "descent_damping", "fade"),
    [
        ("none", 0.0, 0.0),
        ("force", 0.0, 0.0),
        ("buffer", 0.0, 0.0),
        ("buffer", 0.045, 0.0),
        ("none", 0.2, 0.0),
        ("buffer", 0.045, 0.3),
    ],
)
def test_batch_agrees_with_reference(controller, descent_damping, fade):
    """Both engines integrate the same model, also with the descent damping and the eccentric
    fade of §3 (the virtual human's)."""
    from dataclasses import replace

    from pipeline.model.batch import simulate_batch

    params = replace(BASE, descent_damping_ratio=descent_damping, fade_speed_mps=fade)
    x0, vx0 = _random_points(100, RNG_SEED + len(controller))
    res = simulate_batch(params, controller, x0, vx0)
    # points whose verdict is the same 5 mm either side are "away from the boundary"
    left = simulate_batch(params, controller, x0 - 0.005, vx0).stable
    right = simulate_batch(params, controller, x0 + 0.005, vx0).stable
    clear = (left == res.stable) & (right == res.stable)
    assert clear.sum() >= 80 and 10 <= res.stable.sum() <= 90  # both verdicts represented
    for i in range(x0.size):
        ref = simulate_landing(params, x0[i], vx0[i], controller, output_dt_s=0.05)
        if clear[i]:
            assert res.stable[i] == ref.stable, (x0[i], vx0[i])
        if ref.outcome in ("fell", "collapsed"):
            assert res.outcome[i] == ref.outcome
            # the batch stops at the end of a step; with the onset kink (descent damping) the
            # two engines may cross the fall threshold one step apart
            steps = 2 if descent_damping else 1
            assert abs(res.t_end_s[i] - ref.t_s[-1]) <= steps * DEFAULT_DT_S + 1e-9
        else:
            assert res.t_end_s[i] == pytest.approx(params.horizon_s)
            # RK4 at 4 ms: ~1e-7 typically, ~1e-5 where the CoP clip or F_R >= 0 kinks the
            # force (local order drops there); 1e-4 is still 500x below settle_speed_mps
            np.testing.assert_allclose(res.final_state[i], ref.final_state, rtol=1e-4, atol=1e-4)
            # the descent damping's onset kinks the force at 1 cm of compression, where RK4's
            # local order drops too: the lowest point then agrees to 2e-5 s instead of 1e-5 s
            tol = 2e-5 if descent_damping else 1e-5
            assert res.t_lowest_s[i] == pytest.approx(ref.t_lowest_s, abs=tol)


@pytest.mark.parametrize("controller", ["none", "buffer"])
def test_halving_dt_changes_no_verdict_away_from_boundary(controller):
    from pipeline.model.batch import simulate_batch

    x0 = np.linspace(-0.45, 0.35, 81)
    vx0 = np.linspace(-0.5, 2.0, 11)
    gx, gv = np.meshgrid(x0, vx0)
    coarse = simulate_batch(BASE, controller, gx, gv, dt_s=DEFAULT_DT_S).stable
    fine = simulate_batch(BASE, controller, gx, gv, dt_s=DEFAULT_DT_S / 2).stable
    # away from the boundary: both grid neighbours along x0 have the same verdict
    interior = np.zeros_like(coarse)
    interior[:, 1:-1] = (coarse[:, :-2] == coarse[:, 1:-1]) & (coarse[:, 2:] == coarse[:, 1:-1])
    assert interior.sum() > 0.8 * interior.size
    assert np.array_equal(coarse[interior], fine[interior])
    assert np.mean(coarse != fine) < 0.01


def test_per_point_touchdown_states_and_shapes():
    from pipeline.model.batch import simulate_batch

    x0 = np.array([[0.0, 0.05], [0.1, -0.05]])
    vy0 = np.array([[-0.5, -1.0], [-1.5, -2.0]])
    res = simulate_batch(BASE, "none", x0, 0.2, vy0_mps=vy0, y0_m=0.88)
    assert res.stable.shape == (2, 2) and res.final_state.shape == (2, 2, 5)
    for idx in np.ndindex(2, 2):
        ref = simulate_landing(BASE, x0[idx], 0.2, vy0_mps=vy0[idx], y0_m=0.88)
        assert res.outcome[idx] == ref.outcome
        np.testing.assert_allclose(res.final_state[idx], ref.final_state, rtol=0, atol=1e-4)


def test_unknown_controller_is_a_jumplab_error():
    from pipeline.errors import JumplabError
    from pipeline.model.batch import simulate_batch

    with pytest.raises(JumplabError, match="unknown controller"):
        simulate_batch(BASE, "sand", [0.0], [0.0])


def test_read_only_inputs_use_the_warmed_signature():
    """A read-only array (a pandas column's) compiles no second signature: the one
    ``make install`` warms serves every call (a second one cost a fresh install's first run
    tens of seconds in the classify stage)."""
    from pipeline.model import batch

    x0 = np.linspace(-0.1, 0.1, 4)
    x0.flags.writeable = False
    batch.simulate_batch(BASE, "none", x0, np.linspace(0.0, 1.0, 4))
    batch.simulate_batch(BASE, "none", x0, 0.5, y0_m=x0 + 0.9, vy0_mps=x0 - 1.0)
    assert len(batch._integrate.signatures) == 1
