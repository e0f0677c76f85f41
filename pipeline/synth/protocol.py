"""The jump protocol: how each jump's touchdown state and the human's variability are drawn.

Paper protocol (docs/model.md §9): per subject 20 vertical jumps (stiffness) and 50 forward jumps
(stable domain), quiet standing 3–5 s after each. Here:

- vertical jumps: x0 ~ N(0.03, 0.01) m (the standing CoM offset), vx0 ~ N(0, 0.03) m/s, the feet
  landing within about 1 cm of where they took off;
- forward jumps, one plan per subject shared by every condition (:func:`forward_plan`), aimed
  at target distances marked on the belt (``DEFAULT_TARGETS_M`` = 0.20, 0.40, 0.60 m, in
  rotation: jump i aims at target i mod k). A target distance d is the distance between the
  take-off and the landing ankle position, ``d = takeoff_x + vx0 * flight - x0``. The aim is
  the vx0 at which a jump landing in the middle of the model's stable band of x0
  ``[lower(vx0), upper(vx0)]`` (the stable domain of the subject's nominal ModelParams without
  control, :func:`pipeline.model.domain.stable_domain`) with the mean take-off offset and the
  nominal flight covers d (:func:`aimed_vx0`); the human scatters around it:
  ``vx0 ~ N(aim, 0.04 m/s)`` and ``x0 = lower + s (upper - lower)`` with ``s ~ N(0.5, 0.12)``
  for a well-judged jump, while one jump in five (``MISJUDGED_SHARE``) is misjudged and lands
  ahead of the band, ``s ~ U(1.02, 1.30)``; the truth records each
  jump's target and the distance flown. The virtual human's CoP is held at the heel for the
  first tens of ms and is noisy (:func:`pipeline.synth.trial.human_cop_law`), so its outcome and
  the model's verdict do not always agree (how often: docs/validation.md "Virtual sessions");
- every jump: vy0 ~ N(params.vy0, 0.08) m/s, touchdown r0 ~ N(params.touchdown_height, 4 mm)
  (kept 3 mm under the straight-leg reach), countermovement 0.7–0.9 s, 10–18 cm deep;
  CoP-law gain 1 + |N(0, 0.08)| (never below the XCoM law's 1: a gain under 1 would make quiet
  standing itself slowly unstable), offset ~ N(0, 4 mm), opening time tau ~ U(30, 60) ms.
- recovery of an unstable landing: step and arms (60 %), step only (25 %), arms only (15 %);
  the stepping foot left or right at random; step 15–40 cm; arms raised 40–75° sideways and
  10–40° forward.
"""

from __future__ import annotations

import math

import numpy as np

from pipeline.constants import GRAVITY_MPS2
from pipeline.synth.trial import JumpPlan

INSOLE_RATE_HZ = 100.0
"""The generated insoles' rate (Hz): Moticon OpenGo's highest, that of the public example
recordings. At the paper's 50 Hz the force integration follows the smooth reversal of the force
at the lowest point less well, and the concentric k2 suffers (trial D of
docs/validation.md "Landing torques")."""
COP_TAU_S = (0.03, 0.06)
COP_GAIN_SD = 0.08
COP_OFFSET_SD_M = 0.004
STEP_LENGTH_M = (0.15, 0.40)
VERTICAL_X0_SD_M = 0.01
VERTICAL_VX0_SD_MPS = 0.03
DEFAULT_TARGETS_M = (0.20, 0.40, 0.60)
"""Forward-jump target distances (m, take-off to landing ankle position), as labs mark them."""
R0_SD_M = 0.004
"""SD of the touchdown leg length around the subject's touchdown height (m)."""
REACH_MARGIN_M = 0.003
"""The touchdown leg length stays this far under the straight-leg reach (m)."""
TAKEOFF_X_M = (0.05, 0.15)
"""Range of the forward take-off CoM–ankle offset (m), drawn uniformly."""
FORWARD_VX0_SD_MPS = 0.04
FORWARD_BAND_POSITION = (0.5, 0.12)
"""Mean and SD of s in ``x0 = lower + s (upper - lower)`` of a well-judged jump (module doc)."""
MISJUDGED_SHARE = 0.2
MISJUDGED_OVERSHOOT = (0.02, 0.30)
"""A misjudged jump lands with the CoM this far (fraction of the band width) ahead of the
band's upper bound."""
DOMAIN_GRID_X0_M = np.arange(-0.60, 0.30001, 0.005)
DOMAIN_GRID_VX0_MPS = np.arange(0.0, 2.00001, 0.05)


def domain_band(params, controller: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(vx0, lower x0, upper x0) of the model's stable band (m/s, m, m), NaN where empty."""
    from pipeline.model.domain import stable_domain

    dom = stable_domain(params, controller, DOMAIN_GRID_X0_M, DOMAIN_GRID_VX0_MPS)
    b = dom.boundaries
    return (
        np.asarray(b["vx0_mps"], float),
        np.asarray(b["lower_x0_m"], float),
        np.asarray(b["upper_x0_m"], float),
    )


PLAN_STREAM = 1_000_003
"""Seed-sequence entry of a subject's shared forward-jump plan (sessions use their index)."""


def aimed_vx0(params, band, target_m: float, reach_m: float) -> float:
    """The vx0 (m/s) aimed at for a target distance ``target_m`` (m), module docstring.

    Solves ``d(vx0) = mean take-off offset + vx0 * nominal flight - centre of the stable band``
    on the band's vx0 grid. The take-off offset is U(TAKEOFF_X_M) clipped, as in
    :func:`plan_jumps`, to what the leg reaches (``reach_m``) at the drawn touchdown leg length
    over the band's centre (mean over both draws); ``d`` increases with vx0 (the band moves
    back as vx0 grows).
    """
    vx_b, lo_b, hi_b = band
    ok = np.isfinite(lo_b) & np.isfinite(hi_b)
    flight = -2 * params.vy0_mps / GRAVITY_MPS2
    centre = 0.5 * (lo_b[ok] + hi_b[ok])
    from scipy.stats import norm

    z = norm.ppf((np.arange(41) + 0.5) / 41)  # quantiles of the touchdown leg length's N(0, 1)
    r0 = np.minimum(params.touchdown_height_m + R0_SD_M * z, reach_m)
    y0 = np.sqrt(np.maximum(r0[None, :] ** 2 - centre[:, None] ** 2, 0.0))
    limit = np.sqrt(np.maximum(reach_m**2 - y0**2, 0.0))  # (band rows, r0 draws)
    draws = np.linspace(*TAKEOFF_X_M, 41)
    takeoff = np.minimum(draws[None, None, :], limit[:, :, None]).mean(axis=(1, 2))
    distance = takeoff + vx_b[ok] * flight - centre
    if not np.all(np.diff(distance) > 0):
        raise ValueError("the jump distance does not grow with vx0 over the stable band")
    if not distance[0] <= target_m <= distance[-1]:
        raise ValueError(
            f"target {target_m:g} m is outside the reachable {distance[0]:.2f}-"
            f"{distance[-1]:.2f} m of the stable band"
        )
    return float(np.interp(target_m, distance, vx_b[ok]))


def forward_plan(
    subject, condition: str, n: int, seed: int, targets_m=DEFAULT_TARGETS_M
) -> list[JumpPlan]:
    """The first ``n`` jumps of the subject's one forward-jump plan, flown under ``condition``.

    Every condition's session lands the same planned jumps (same target, touchdown state, CoP
    law and recovery), drawn once per subject and seed around the targets ``targets_m`` (m),
    so that conditions differ only by the control (and the subject's response to it).
    """
    from dataclasses import replace

    from pipeline.model.controllers import NO_CONTROL

    rng = np.random.default_rng([seed, subject.number, PLAN_STREAM])
    band = domain_band(subject.params, NO_CONTROL)
    plans = plan_jumps(subject, "forward", NO_CONTROL, n, rng, band, tuple(targets_m))
    return [replace(p, condition=condition) for p in plans]


def plan_jumps(
    subject,
    kind: str,
    condition: str,
    n: int,
    rng: np.random.Generator,
    band: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    targets_m: tuple[float, ...] = DEFAULT_TARGETS_M,
) -> list[JumpPlan]:
    """Draw ``n`` jumps of ``kind`` ("vertical" | "forward") under ``condition`` (see module);
    forward jumps need the stable ``band`` and aim at ``targets_m`` (m) in rotation."""
    p = subject.params
    plans = []
    reach = subject.max_reach_m - REACH_MARGIN_M
    aims = [aimed_vx0(p, band, t, reach) for t in targets_m] if kind == "forward" else []
    for i in range(n):
        vy0 = min(float(rng.normal(p.vy0_mps, 0.08)), -0.6)
        r0 = min(float(rng.normal(p.touchdown_height_m, R0_SD_M)), reach)
        target = math.nan
        if kind == "vertical":
            x0 = float(rng.normal(subject.stand_x_m, VERTICAL_X0_SD_M))
            vx0 = float(rng.normal(0.0, VERTICAL_VX0_SD_MPS))
        else:
            vx_b, lo_b, hi_b = band
            ok = np.isfinite(lo_b) & np.isfinite(hi_b)
            target = float(targets_m[i % len(targets_m)])
            vx0 = float(rng.normal(aims[i % len(aims)], FORWARD_VX0_SD_MPS))
            lo = float(np.interp(vx0, vx_b[ok], lo_b[ok]))
            hi = float(np.interp(vx0, vx_b[ok], hi_b[ok]))
            if rng.random() < MISJUDGED_SHARE:
                where = 1.0 + float(rng.uniform(*MISJUDGED_OVERSHOOT))
            else:
                where = float(rng.normal(*FORWARD_BAND_POSITION))
            x0 = lo + where * (hi - lo)
        x0 = float(np.clip(x0, -0.6 * r0, 0.6 * r0))
        y0 = math.sqrt(r0**2 - x0**2)
        flight = -2 * vy0 / GRAVITY_MPS2
        if kind == "vertical":
            takeoff_x = x0 - vx0 * flight + float(rng.normal(0.0, 0.005))
        else:
            takeoff_x = float(rng.uniform(*TAKEOFF_X_M))
        takeoff_x = float(
            np.clip(takeoff_x, -math.sqrt(reach**2 - y0**2), math.sqrt(reach**2 - y0**2))
        )
        u = rng.random()
        recovery = "step+arms" if u < 0.6 else "step" if u < 0.85 else "arms"
        plans.append(
            JumpPlan(
                index=i + 1,
                kind=kind,
                target_m=target,
                condition=condition,
                quiet_s=float(rng.uniform(3.0, 5.0)),
                countermovement_s=float(rng.uniform(0.7, 0.9)),
                depth_m=float(rng.uniform(0.10, 0.18)),
                x0_m=x0,
                vx0_mps=vx0,
                vy0_mps=vy0,
                r0_m=r0,
                takeoff_x_m=takeoff_x,
                flight_tuck_m=float(rng.uniform(0.02, 0.05)),
                cop_gain=1.0 + abs(float(rng.normal(0.0, COP_GAIN_SD))),
                cop_offset_m=float(rng.normal(0.0, COP_OFFSET_SD_M)),
                cop_tau_s=float(rng.uniform(*COP_TAU_S)),
                sway_amp_m=(float(rng.uniform(0.001, 0.003)), float(rng.uniform(0.0005, 0.002))),
                sway_freq_hz=(float(rng.uniform(0.15, 0.4)), float(rng.uniform(0.6, 1.2))),
                sway_phase=(float(rng.uniform(0, 2 * np.pi)), float(rng.uniform(0, 2 * np.pi))),
                recovery=recovery,
                step_side="left" if rng.random() < 0.5 else "right",
                step_length_m=float(rng.uniform(*STEP_LENGTH_M)),
                arm_abduction_rad=(
                    math.radians(rng.uniform(40, 75)),
                    math.radians(rng.uniform(40, 75)),
                ),
                arm_flexion_rad=(
                    math.radians(rng.uniform(10, 40)),
                    math.radians(rng.uniform(10, 40)),
                ),
            )
        )
    return plans
