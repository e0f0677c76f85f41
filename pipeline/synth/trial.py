"""The jumps of a session: what the virtual human's body does, jump by jump (docs/model.md §1–6).

A session (:func:`build_timeline`) is quiet standing, the jumps of its plans in order and quiet
standing again, on the 1 kHz grid of :mod:`pipeline.synth.timeline` (lab frame: x forward, y up,
z left; origin on the floor under the ankles' midpoint at the start). Each jump:

1. quiet standing (3–5 s, drawn by :mod:`pipeline.synth.protocol`);
2. countermovement and push-off (0.7–0.9 s): quintic CoM paths down by 10–18 cm and up to the
   take-off state, ending with vertical acceleration -g (the force reaches zero at take-off);
   vertical GRF ``m (g + y'')``;
3. flight: the exact parabola; the CoM–ankle offset goes from its take-off value to the planned
   touchdown state (x0, y0) over the first ``LEGS_READY_SHARE`` (70 %) of the flight with a
   2–5 cm tuck (knees bent), then the legs stay extended until first contact (the feet moving
   with the CoM); the feet never go below the floor and the legs never beyond their reach. The
   CoM lands at its take-off height, so flight time t and apex height h obey h = g t² / 8;
4. landing: :func:`pipeline.model.simulate.simulate_landing` with the virtual human's CoP law
   (:func:`human_cop_law`: range opening from the heel to the toe over tau = 30–60 ms, per-jump
   gain and offset noise) under the session's treadmill control law. The ankles ride the belt:
   lab position = touchdown position + belt surface displacement ∫ v_t dt (the model's v_t, +x);
   the model's trajectory is the CoM relative to the ankles' midpoint;
5. after the landing (:mod:`pipeline.synth.recovery`): stable (the docs/model.md §6 verdict of
   the human's own simulation): from the horizon the CoM settles back to quiet standing;
   unstable: at the onset of the loss of balance (:func:`_onset`: the CoM leaving the foot, the
   knee collapsing, or ``ONSET_DEFAULT_S``; kept within ``ONSET_RANGE_S``) the human recovers
   with a step and/or arm excursions;
6. standing, and if the feet have ended more than ``WALK_THRESHOLD_M`` from the start (or apart
   after a step), a walk back there (begun at least ``WALK_START_AFTER_TD_S`` after touchdown,
   after the label window).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pipeline.constants import GRAVITY_MPS2
from pipeline.model.controllers import NO_CONTROL
from pipeline.synth.recovery import SETTLE_S, recover, settle, walk
from pipeline.synth.timeline import Builder, Timeline, bump, quintic, smoothstep

LEGS_READY_SHARE = 0.7
DESCENT_DAMPING_PER_RESPONSE = 0.06
"""Under belt control the virtual human absorbs its landing with this descent damping ratio
(times the belt response R): calibrated so that R = 1 lowers noise-free peak knee and ankle
moments by about 8 % (docs/model.md §16, docs/validation.md "Landing torques")."""
FADE_SPEED_MPS = 0.3
"""The virtual human's eccentric stiffness fades into its concentric one as the leg's
shortening slows below this speed (m/s; about the last 15 ms of the descent): a muscle's
eccentric force enhancement vanishes as its lengthening stops, so the force does not jump at
the lowest point (``ModelParams.fade_speed_mps``, docs/model.md §3)."""
ONSET_DEFAULT_S = 0.45
ONSET_RANGE_S = (0.25, 0.7)
WALK_THRESHOLD_M = 0.15
WALK_START_AFTER_TD_S = 2.5


@dataclass(frozen=True)
class JumpPlan:
    """Everything drawn at random for one jump before it is simulated (SI units)."""

    index: int
    kind: str  # "vertical" | "forward"
    target_m: float  # forward: the aimed distance, take-off to landing ankle (m); NaN vertical
    condition: str  # a control law of pipeline.model.controllers.CONTROLLERS
    quiet_s: float
    countermovement_s: float
    depth_m: float
    x0_m: float
    vx0_mps: float
    vy0_mps: float
    r0_m: float
    takeoff_x_m: float
    flight_tuck_m: float
    cop_gain: float
    cop_offset_m: float
    cop_tau_s: float
    sway_amp_m: tuple[float, float]
    sway_freq_hz: tuple[float, float]
    sway_phase: tuple[float, float]
    recovery: str  # "step+arms" | "step" | "arms" (used only if the landing is unstable)
    step_side: str  # "left" | "right"
    step_length_m: float
    arm_abduction_rad: tuple[float, float]
    arm_flexion_rad: tuple[float, float]


@dataclass
class JumpRecord:
    """What happened in one jump (session clock, s; lab/ankle-relative SI states)."""

    plan: JumpPlan
    takeoff_s: float
    touchdown_s: float
    flight_s: float
    jump_height_m: float
    y0_m: float
    observed_stable: bool
    outcome: str
    step_foot: str  # "left" | "right" | "none"
    arms_moved: bool
    onset_s: float  # since touchdown; NaN if stable


def human_cop_law(params, tau_s: float, gain: float, offset_m: float):
    """The virtual human's CoP law ``u(t, u*)`` for :func:`simulate_landing` (docs/model.md §1).

    ``u = clip(gain u* + offset, u_heel, u_max(t))`` with the range opening from heel to toe:
    ``u_max(t) = u_heel + (u_toe - u_heel) q (2 - q)``, ``q = min(1, t / tau)`` (heel strike,
    then the foot settles flat: the opening slows to a stop at tau instead of stopping at once,
    whose corner the ankle moment kept, docs/validation.md "Landing torques").
    """
    heel, toe = params.foot_heel_m, params.foot_toe_m

    def law(t: float, u_star: float) -> float:
        q = min(1.0, t / tau_s)
        u_max = heel + (toe - heel) * q * (2.0 - q)
        return min(max(gain * u_star + offset_m, heel), u_max)

    return law


# -- the jump: countermovement, flight, landing ---------------------------------------------
def landing_params(params, condition: str, belt_response: float):
    """The virtual human's landing parameters under ``condition``: its own with the eccentric
    fade (``FADE_SPEED_MPS``), under belt control also a damped descent
    (``DESCENT_DAMPING_PER_RESPONSE`` x ``belt_response``)."""
    from dataclasses import replace

    params = replace(params, fade_speed_mps=FADE_SPEED_MPS)
    if condition == NO_CONTROL or belt_response == 0:
        return params
    return replace(params, descent_damping_ratio=DESCENT_DAMPING_PER_RESPONSE * belt_response)


def jump(b: Builder, plan: JumpPlan, cop_law_factory, belt_response: float) -> None:
    """Append one jump of ``plan`` (steps 1–6 of the module docstring) and its record.

    ``cop_law_factory(plan)`` gives the landing's CoP law (:func:`human_cop_law`);
    ``belt_response`` R scales the human's response to belt control (:func:`landing_params`).
    """
    from pipeline.model.simulate import simulate_landing

    s, rng = b.s, b.rng
    p = s.params
    h_a = s.ankle_height_m
    b.quiet(plan.quiet_s, plan.sway_amp_m, plan.sway_freq_hz, plan.sway_phase)
    a0 = b.mid()
    # touchdown and take-off states (ankle-relative); CoM lands at its take-off height
    y0 = math.sqrt(plan.r0_m**2 - plan.x0_m**2)
    vy_to = -plan.vy0_mps
    flight = 2 * vy_to / GRAVITY_MPS2
    x_to = plan.takeoff_x_m
    # -- countermovement + push-off (both feet on the ground at a0)
    T = plan.countermovement_s
    t_b = 0.58 * T
    tau = b.grid(T)
    y_s, x_s = s.stand_y_m, s.stand_x_m
    y1, vy1, ay1 = quintic(tau, t_b, y_s, 0.0, 0.0, y_s - plan.depth_m, 0.0, 0.9 * GRAVITY_MPS2)
    y2, vy2, ay2 = quintic(
        tau - t_b,
        T - t_b,
        y_s - plan.depth_m,
        0.0,
        0.9 * GRAVITY_MPS2,
        y0,
        vy_to,
        -GRAVITY_MPS2,
    )
    first = tau < t_b
    y = np.where(first, y1, y2)
    ay = np.where(first, ay1, ay2)
    x, _, ax = quintic(tau, T, x_s, 0.0, 0.0, x_to, plan.vx0_mps, 0.0)
    com = np.column_stack([a0 + x, h_a + y])
    b.emit(
        len(tau),
        "countermovement",
        com_m=com,
        com_acc=np.column_stack([ax, ay]),
        grf_N=s.mass_kg * np.maximum(GRAVITY_MPS2 + ay, 0.0),
    )
    takeoff = b.t
    # -- flight: exact parabola; the legs (CoM relative to the ankles) go from the take-off
    # to the touchdown geometry with a tuck, done by LEGS_READY_SHARE of the flight: the
    # legs are extended for the last part, the feet arrive with the CoM's velocity
    land = a0 + x_to + plan.vx0_mps * flight - plan.x0_m
    tau = b.grid(flight)
    cx = a0 + x_to + plan.vx0_mps * tau
    cy = h_a + y0 + vy_to * tau - 0.5 * GRAVITY_MPS2 * tau**2
    ready = tau / (LEGS_READY_SHARE * flight)
    rel_x = x_to + (plan.x0_m - x_to) * smoothstep(ready)
    rel_y = y0 - plan.flight_tuck_m * bump(ready)
    ax_, ay_ = cx - rel_x, cy - rel_y
    apex = vy_to**2 / (2 * GRAVITY_MPS2)
    n = len(tau)
    ankles = np.column_stack([ax_, ay_])
    b.emit(
        n,
        "flight",
        com_m=np.column_stack([cx, cy]),
        ankle_left_m=ankles,
        ankle_right_m=ankles.copy(),
        grf_N=np.zeros(n),
        unload_left=np.ones(n),
        unload_right=np.ones(n),
        cop_left_m=np.zeros(n),
        cop_right_m=np.zeros(n),
    )
    touchdown = b.t
    b.feet = {"left": land, "right": land}
    # -- landing: the virtual human's own simulation
    law = cop_law_factory(plan)
    traj = simulate_landing(
        landing_params(p, plan.condition, belt_response),
        plan.x0_m,
        plan.vx0_mps,
        plan.condition,
        vy0_mps=plan.vy0_mps,
        y0_m=y0,
        cop_law=law,
    )
    stable = bool(traj.stable)
    if stable:
        t_end = float(traj.t_s[-1])
        onset = math.nan
    else:
        onset = _onset(traj, p)
        t_end = onset
    belt_disp, state = _landing(b, traj, land, t_end)
    record = JumpRecord(
        plan=plan,
        takeoff_s=takeoff,
        touchdown_s=touchdown,
        flight_s=flight,
        jump_height_m=apex,
        y0_m=y0,
        observed_stable=stable,
        outcome=traj.outcome,
        step_foot="none",
        arms_moved=False,
        onset_s=onset,
    )
    if stable:
        settle(b, state, land, belt_disp, SETTLE_S)
    else:
        record.step_foot, record.arms_moved = recover(b, plan, state, land, belt_disp)
    b.jumps.append(record)
    # stand until the label window is over, then walk back if needed
    since_td = b.t - touchdown
    b.quiet(max(0.6, WALK_START_AFTER_TD_S - since_td))
    target = float(rng.normal(0.0, 0.02))
    apart = abs(b.feet["left"] - b.feet["right"])
    if abs(b.mid() - target) > WALK_THRESHOLD_M or apart > 0.01:
        walk(b, target if abs(b.mid() - target) > WALK_THRESHOLD_M else b.mid())


def _landing(b: Builder, traj, land: float, t_end: float) -> tuple[float, tuple[float, ...]]:
    """The landing simulation on the grid up to ``t_end`` after touchdown.

    Returns the belt displacement (m) at ``t_end`` and the belt-frame end state
    ``(x, vx, ax, y, vy, ay, v_belt, a_belt)`` relative to the ankles (SI units).
    """
    tau = b.grid(t_end)
    t = traj.t_s

    def at(v):
        return np.interp(tau, t, v)

    x, y = at(traj.x_m), at(traj.y_m)
    vt, at_ = at(traj.belt_speed_mps), at(traj.belt_acc_mps2)
    disp = np.concatenate([[0.0], np.cumsum(0.5 * (vt[1:] + vt[:-1]) * np.diff(tau))])
    disp += vt[0] * tau[0]
    r, th = at(traj.r_m), at(traj.theta_rad)
    u, f_r = at(traj.cop_m), at(traj.grf_N)
    # vertical GRF m (g + y''): F_R sin(theta) (1 + u cos(theta) / r) (docs/model.md §4)
    grf = f_r * np.sin(th) * (1 + u * np.cos(th) / r)
    # the model applies the GRF at u on the ankles' level; the insoles see it where its line of
    # action meets the floor, h_a lower: F_x / F_y = (cos - u sin² / r) / (sin (1 + u cos / r))
    with np.errstate(invalid="ignore", divide="ignore"):
        slope = (np.cos(th) - u * np.sin(th) ** 2 / r) / (np.sin(th) * (1 + u * np.cos(th) / r))
    u_floor = u - np.where(f_r > 0, slope, 0.0) * b.s.ankle_height_m
    n = len(tau)
    b.emit_planted(
        "landing",
        land + disp,
        x,
        y,
        grf_N=grf,
        cop_left_m=u_floor,
        cop_right_m=u_floor.copy(),
        belt_speed_mps=vt,
        belt_acc_mps2=at_,
    )
    # exact end state (belt frame) for the phase that follows
    i = int(np.searchsorted(t, t_end))
    i = min(max(i, 2), len(t) - 1)
    vx_end = float(np.interp(t_end, t, traj.vx_mps))
    vy_end = float(np.interp(t_end, t, traj.vy_mps))
    ax_end = float((traj.vx_mps[i] - traj.vx_mps[i - 1]) / (t[i] - t[i - 1]))
    ay_end = float((traj.vy_mps[i] - traj.vy_mps[i - 1]) / (t[i] - t[i - 1]))
    v_end = float(np.interp(t_end, t, traj.belt_speed_mps))
    a_end = float(np.interp(t_end, t, traj.belt_acc_mps2))
    d_end = float(disp[-1] + v_end * (t_end - tau[-1])) if n else 0.0
    return d_end, (
        float(np.interp(t_end, t, traj.x_m)),
        vx_end,
        ax_end,
        float(np.interp(t_end, t, traj.y_m)),
        vy_end,
        ay_end,
        v_end,
        a_end,
    )


def _onset(traj, params) -> float:
    """When the virtual human starts its recovery (s after touchdown), docs/model.md §6 cues."""
    x, r, t = traj.x_m, traj.r_m, traj.t_s
    off = (x < params.foot_heel_m) | (x > params.foot_toe_m) | (r < params.collapse_radius_m)
    t_exit = float(t[np.argmax(off)]) if off.any() else ONSET_DEFAULT_S
    return float(np.clip(min(t_exit, t[-1]), ONSET_RANGE_S[0], min(ONSET_RANGE_S[1], t[-1])))


def build_timeline(
    subject, plans: list[JumpPlan], rng: np.random.Generator, *, belt_response: float
) -> Timeline:
    """Simulate a session: the jumps of ``plans`` in order, then 3 s of quiet standing."""
    b = Builder(subject, rng)
    b.quiet(2.5)  # pre-roll so that both devices see quiet standing before the first jump
    for plan in plans:
        jump(
            b,
            plan,
            lambda pl: human_cop_law(subject.params, pl.cop_tau_s, pl.cop_gain, pl.cop_offset_m),
            belt_response,
        )
    b.quiet(3.0)
    return b.finish()
