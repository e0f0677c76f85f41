"""Reference simulation of one landing: scipy ``solve_ivp`` (DOP853), docs/model.md §1–6.

The landing starts at touchdown (t = 0) with the CoM at ``(x0, y0)`` relative to the ankle and
velocity ``(vx0, vy0)`` relative to the belt; the belt speed is 0 at touchdown (only its change
matters). The descent phase (eccentric k1/k2, no damping) ends at the lowest point, the first
time r' turns positive (a terminal event); the ascent phase (concentric k1/k2, damping
D = 2 sqrt(k_bar m)) runs to the horizon T. The run stops early when the knee collapses
(r below ``params.collapse_radius_m``) or the leg leans past
:data:`~pipeline.model.equations.FALL_LEAN_DEG` from vertical.

State integrated: ``(r, theta, r', theta', v_t)`` (polar, docs/model.md §4) — the batch engine
uses a Cartesian form of the same equations, so the two are independent checks of each other.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

from pipeline.model import equations as eq
from pipeline.model.controllers import NO_CONTROL, LandingState, gains_of, get_controller
from pipeline.model.params import ModelParams

CopLaw = Callable[[float, float], float]


@dataclass(frozen=True)
class LandingTrajectory:
    """One simulated landing, sampled from touchdown (SI units; belt frame unless noted).

    Arrays (same length): ``t_s`` time since touchdown; ``r_m, theta_rad, r_dot_mps,
    theta_dot_radps`` polar state about the ankle; ``x_m, y_m, vx_mps, vy_mps`` CoM relative to
    the ankle; ``grf_N`` radial ground reaction force F_R; ``cop_m`` CoP u relative to the ankle;
    ``belt_acc_mps2`` a_t and ``belt_speed_mps`` v_t (0 at touchdown); ``com_abs_vx_mps`` = v_t + x'
    (absolute CoM velocity); ``phase`` 0 descent, 1 ascent.

    ``stable`` and ``outcome`` (one of :data:`~pipeline.model.equations.OUTCOMES`) are the
    docs/model.md §6 verdict; ``t_lowest_s`` the time of the lowest point (NaN if not reached);
    ``rest_length_m`` r0; ``controller`` the law's name.
    """

    t_s: np.ndarray
    r_m: np.ndarray
    theta_rad: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    r_dot_mps: np.ndarray
    theta_dot_radps: np.ndarray
    vx_mps: np.ndarray
    vy_mps: np.ndarray
    grf_N: np.ndarray
    cop_m: np.ndarray
    belt_acc_mps2: np.ndarray
    belt_speed_mps: np.ndarray
    com_abs_vx_mps: np.ndarray
    phase: np.ndarray
    stable: bool
    outcome: str
    t_lowest_s: float
    rest_length_m: float
    controller: str
    final_state: tuple[float, ...] = field(repr=False, default=())
    """(x, y, vx, vy, v_t) at the end of integration (exact, not interpolated)."""


class _Forces:
    """Evaluates CoP, GRF and belt acceleration for one landing (docs/model.md §1, §3, §5)."""

    def __init__(self, params: ModelParams, controller: str, cop_law: CopLaw | None, r0: float):
        self.p = params
        self.law = get_controller(controller).law
        self.gains = gains_of(params)
        self.cop_law = cop_law
        self.r0 = r0
        self.k_bar = math.nan  # set at the lowest point
        self.damping = 0.0
        k_td = eq.stiffness_at_radius(r0, params, eq.DESCENT)
        self.descent_damping = float(
            eq.leg_damping(k_td, params.mass_kg, params.descent_damping_ratio)
        )

    def enter_ascent(self, r_lowest: float) -> None:
        """Fix k_bar and D at the lowest point (docs/model.md §3)."""
        k_td = eq.stiffness_at_radius(self.r0, self.p, eq.DESCENT)
        k_low = eq.stiffness_at_radius(r_lowest, self.p, eq.DESCENT)
        self.k_bar = 0.5 * (k_td + k_low)
        self.damping = float(eq.leg_damping(self.k_bar, self.p.mass_kg, self.p.damping_ratio))

    def evaluate(self, t: float, y: np.ndarray, phase: int) -> tuple[float, float, float, float]:
        """(F_R, u, a_t, u*) at time t since touchdown for state y = (r, theta, r', theta', v_t)."""
        r, theta, r_dot, theta_dot, v_t = y
        x, yy, vx, vy = eq.polar_to_cartesian(r, theta, r_dot, theta_dot)
        u_star = float(eq.extrapolated_com(x, vx, r))
        if self.cop_law is None:
            u = float(eq.centre_of_pressure(u_star, self.p.foot_heel_m, self.p.foot_toe_m))
        else:
            u = float(self.cop_law(t, u_star))
        k = eq.stiffness_at_radius(r, self.p, phase)
        if phase == eq.ASCENT:
            damping = self.damping
        else:
            damping = self.descent_damping * float(eq.descent_damping_share(r, self.r0))
            if self.p.fade_speed_mps > 0:  # the eccentric law fades as r' -> 0 (§3)
                share = float(eq.eccentric_share(r_dot, self.p.fade_speed_mps))
                k += (1.0 - share) * (eq.stiffness_at_radius(r, self.p, eq.ASCENT) - k)
        grf = float(eq.ground_reaction_force(r, r_dot, self.r0, k, damping))
        a_t = float(self.law(t, LandingState(x, yy, vx, vy, v_t), grf, u_star, self.gains))
        return grf, u, a_t, u_star

    def rhs(self, phase: int) -> Callable[[float, np.ndarray], list[float]]:
        def f(t: float, y: np.ndarray) -> list[float]:
            grf, u, a_t, _ = self.evaluate(t, y, phase)
            r_ddot, theta_ddot = eq.polar_accelerations(
                y[0], y[1], y[2], y[3], grf, u, a_t, self.p.mass_kg
            )
            return [y[2], y[3], r_ddot, theta_ddot, a_t]

        return f


def simulate_landing(
    params: ModelParams,
    x0_m: float,
    vx0_mps: float,
    controller: str = NO_CONTROL,
    *,
    vy0_mps: float | None = None,
    y0_m: float | None = None,
    cop_law: CopLaw | None = None,
    horizon_s: float | None = None,
    rest_length_m: float | None = None,
    start_phase: int = eq.DESCENT,
    output_dt_s: float = 0.001,
    rtol: float = 1e-10,
    atol: float = 1e-12,
) -> LandingTrajectory:
    """Simulate one landing with DOP853 and judge it (docs/model.md §1–6).

    Parameters
    ----------
    params
        Model parameters.
    x0_m, vx0_mps
        CoM–ankle horizontal offset (m) and horizontal CoM velocity relative to the belt (m/s)
        at touchdown.
    controller
        Name of a law in :data:`~pipeline.model.controllers.CONTROLLERS`.
    vy0_mps, y0_m
        Vertical velocity (m/s) and CoM height above the ankle (m) at touchdown; default
        ``params.vy0_mps`` and ``params.touchdown_height_m``.
    cop_law
        ``cop_law(t_since_touchdown_s, u_star_m) -> u_m`` replacing the default CoP law
        ``clip(u*, foot_heel_m, foot_toe_m)`` (docs/model.md §1). Force compensation still uses u*.
    horizon_s
        Simulated time T (s); default ``params.horizon_s``.
    rest_length_m
        Spring rest length r0 (m); default the CoM–ankle distance at touchdown
        (docs/model.md §3).
    start_phase
        ``equations.DESCENT`` (default) or ``equations.ASCENT``: start after the lowest point
        (then the start is taken as the lowest point for k_bar). Used for equilibrium checks.
    output_dt_s
        Sampling interval of the returned arrays (s); the end time is always included.
    rtol, atol
        DOP853 tolerances.
    """
    vy0 = params.vy0_mps if vy0_mps is None else vy0_mps
    y0 = params.touchdown_height_m if y0_m is None else y0_m
    horizon = params.horizon_s if horizon_s is None else horizon_s
    r_init, th_init, rd_init, thd_init = eq.cartesian_to_polar(x0_m, y0, vx0_mps, vy0)
    r0 = float(r_init) if rest_length_m is None else float(rest_length_m)
    forces = _Forces(params, controller, cop_law, r0)

    state = np.array([r_init, th_init, rd_init, thd_init, 0.0], dtype=float)
    phase = start_phase
    if phase == eq.DESCENT and rd_init >= 0:  # already moving away from the ankle: lowest at 0
        phase = eq.ASCENT
    t_lowest = 0.0 if phase == eq.ASCENT else math.nan
    if phase == eq.ASCENT:
        forces.enter_ascent(float(r_init))

    collapse_r = params.collapse_radius_m
    lean = math.sin(math.radians(eq.FALL_LEAN_DEG))

    def collapse(t, y):
        return y[0] - collapse_r

    def fall(t, y):
        return lean - abs(math.cos(y[1]))

    def lowest(t, y):
        return y[2]

    collapse.terminal = fall.terminal = lowest.terminal = True
    collapse.direction = fall.direction = -1.0
    lowest.direction = 1.0

    grid = np.append(np.arange(0.0, horizon, output_dt_s), horizon)
    times: list[np.ndarray] = []
    states: list[np.ndarray] = []
    phases: list[np.ndarray] = []
    t_eval = grid
    t_start = 0.0
    stop = None
    while True:
        events = [collapse, fall] + ([lowest] if phase == eq.DESCENT else [])
        sol = solve_ivp(
            forces.rhs(phase),
            (t_start, horizon),
            state,
            method="DOP853",
            t_eval=t_eval,
            events=events,
            rtol=rtol,
            atol=atol,
        )
        if sol.status < 0:
            raise RuntimeError(f"DOP853 failed: {sol.message}")
        t_seg = np.asarray(sol.t, dtype=float)  # a list when no t_eval point was reached
        times.append(t_seg)
        states.append(np.asarray(sol.y, dtype=float).reshape(state.size, t_seg.size))
        phases.append(np.full(t_seg.size, phase, dtype=np.int8))
        hit = [i for i, te in enumerate(sol.t_events) if te.size]
        if not hit:  # reached the horizon, which is the last t_eval point
            break
        i = hit[0]
        t_event, state = float(sol.t_events[i][0]), sol.y_events[i][0].copy()
        if events[i] is lowest:
            t_lowest = t_event
            phase = eq.ASCENT
            forces.enter_ascent(float(state[0]))
            state[2] = 0.0
            t_start = t_event
            t_eval = grid[grid > t_event]
            continue
        stop = "collapsed" if events[i] is collapse else "fell"
        times.append(np.array([t_event]))
        states.append(state[:, None])
        phases.append(np.array([phase], dtype=np.int8))
        break

    t = np.concatenate(times)
    y = np.concatenate(states, axis=1)
    ph = np.concatenate(phases)
    return _trajectory(params, forces, controller, t, y, ph, stop, t_lowest, r0)


def _trajectory(params, forces, controller, t, y, ph, stop, t_lowest, r0) -> LandingTrajectory:
    r, theta, r_dot, theta_dot, v_t = y
    x, yy, vx, vy = eq.polar_to_cartesian(r, theta, r_dot, theta_dot)
    grf = np.empty_like(t)
    cop = np.empty_like(t)
    acc = np.empty_like(t)
    for i in range(t.size):
        grf[i], cop[i], acc[i], _ = forces.evaluate(float(t[i]), y[:, i], int(ph[i]))
    outcome = eq.landing_outcome(
        float(x[-1]), float(vx[-1]), stop == "collapsed", stop == "fell", params
    )
    return LandingTrajectory(
        t_s=t,
        r_m=r,
        theta_rad=theta,
        x_m=x,
        y_m=yy,
        r_dot_mps=r_dot,
        theta_dot_radps=theta_dot,
        vx_mps=vx,
        vy_mps=vy,
        grf_N=grf,
        cop_m=cop,
        belt_acc_mps2=acc,
        belt_speed_mps=v_t,
        com_abs_vx_mps=v_t + vx,
        phase=ph,
        stable=outcome == "stable",
        outcome=outcome,
        t_lowest_s=t_lowest,
        rest_length_m=r0,
        controller=controller,
        final_state=(float(x[-1]), float(yy[-1]), float(vx[-1]), float(vy[-1]), float(v_t[-1])),
    )
