"""Batch engine: many landings at once, fixed-step RK4 compiled with numba (docs/model.md §1–6).

The same equations as :mod:`pipeline.model.equations`, written for speed:

- Cartesian belt-frame state ``(x, y, vx, vy)`` plus the belt speed ``v_t``. With
  ``sin(theta) = y / r`` and ``cos(theta) = x / r`` the equations of docs/model.md §4 become
  ``x'' = (F_R / m) (x / r - u y^2 / r^3) - a_t`` and ``y'' = (F_R / m) (y / r) (1 + u x / r^2) - g``.
- Rational stiffness (docs/model.md §2) without trigonometry: ``s2 = sin^2(alpha / 2) =
  clip((r - c) / (2 l), 0, 1)^2``, ``k = k1 k2 / (2 k2 s2 + k1 l^2 (1 - s2))``.
- The lowest point (descent → ascent, docs/model.md §3) is detected at the step where
  ``r' = (x vx + y vy) / r`` turns positive; the switch time is found by linear interpolation
  of r' within that step and the step is re-integrated in two parts, descent then ascent.
- The virtual human's extensions of docs/model.md §3, the descent damping and the eccentric
  fade, are written out inline (numba), as :func:`equations.descent_damping_share` and
  :func:`equations.eccentric_share` have them.
- Early stops and the verdict are those of the reference (:func:`equations.landing_outcome`).
- Step: at most ``DEFAULT_DT_S`` = 4 ms (its agreement with the reference integrator:
  docs/validation.md "Batch engine"), shortened when needed so that ``w_max dt <= 0.2`` with
  ``w_max = sqrt(max(k1 / 2, k2 / l^2) / m)``, the fastest radial frequency the leg can reach
  (RK4 accuracy and stability for stiff legs).

All trajectories are integrated in parallel (``prange``); fastmath is off so results do not
depend on the thread count. Compilation is cached on disk (``cache=True``) in
:func:`kernel_cache_dir`, a folder of the installation (the virtual environment), not of the
source tree: ``make install`` fills it (:func:`warm_cache`), so no run pays for compiling.
The threads come from a fork-safe threading layer (numba's ``"forksafe"``: TBB when installed,
else numba's workqueue; not GNU OpenMP, whose pool breaks in a process forked after it started):
the study stages run in worker processes forked from one that may have integrated already (a
test session, a notebook running two studies). The workqueue runs one kernel at a time per
process, so calls take :data:`_KERNEL_LOCK` (Dask workers run stages in threads).
This module is the only one that imports numba and is itself imported lazily by
:mod:`pipeline.model.domain`.
"""

from __future__ import annotations

import hashlib
import inspect
import math
import os
import sys
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numba
import numpy as np

from pipeline.constants import GRAVITY_MPS2
from pipeline.model import controllers
from pipeline.model import equations as eq
from pipeline.model.controllers import (
    CONTROLLERS,
    LandingState,
    gains_of,
    get_controller,
)
from pipeline.model.params import ModelParams

DEFAULT_DT_S = 0.004
MAX_OMEGA_DT = 0.2

_STABLE, _OFF_FOOT, _NOT_SETTLED, _COLLAPSED, _FELL = range(5)
assert eq.OUTCOMES == ("stable", "off_foot", "not_settled", "collapsed", "fell")


class _Constants(NamedTuple):
    mass_kg: float
    gravity_mps2: float
    inv_gravity: float
    l: float
    c: float
    k1_ecc: float
    k2_ecc: float
    k1_con: float
    k2_con: float
    damping_ratio: float
    descent_damping_ratio: float
    inv_damping_onset: float
    fade_speed_mps: float
    heel_m: float
    toe_m: float
    collapse_r_m: float
    lean_sin: float
    settle_mps: float


@dataclass(frozen=True)
class BatchResult:
    """Per landing: ``final_state`` (n, 5) = (x, y, vx, vy, v_t) at the end of integration
    (m, m/s); ``outcome_code`` index into :data:`equations.OUTCOMES`; ``stable`` bool;
    ``t_lowest_s`` time of the lowest point (NaN if not reached); ``t_end_s``."""

    final_state: np.ndarray
    outcome_code: np.ndarray
    stable: np.ndarray
    t_lowest_s: np.ndarray
    t_end_s: np.ndarray

    @property
    def outcome(self) -> np.ndarray:
        """Outcome names (str array)."""
        return np.asarray(eq.OUTCOMES)[self.outcome_code]


def _law_dispatch(names: tuple[str, ...]):
    """A jitted ``belt_acc(law_id, t, state, grf, u_star, gains)`` calling law ``names[law_id]``.

    Generated from the registry so that a law added to ``CONTROLLERS`` needs no change here;
    numba cannot call through a tuple of functions, hence the generated ``if`` chain.
    """
    namespace: dict[str, object] = {}
    lines = ["def belt_acc(law_id, t, state, grf, u_star, gains):"]
    for i, name in enumerate(names):
        namespace[f"law_{i}"] = numba.njit(inline="always")(get_controller(name).law)
        lines.append(f"    if law_id == {i}:")
        lines.append(f"        return law_{i}(t, state, grf, u_star, gains)")
    lines.append("    return 0.0")
    exec("\n".join(lines), namespace)  # noqa: S102 - source built above from registry names
    return numba.njit(inline="always")(namespace["belt_acc"])


_LAW_NAMES = tuple(CONTROLLERS)
_belt_acc = _law_dispatch(_LAW_NAMES)


@numba.njit(inline="always")
def _stiffness(r, k1, k2, C):
    """Rational k(alpha(r)) (N/m), docs/model.md §2."""
    q = (r - C.c) / (2.0 * C.l)
    q = min(max(q, 0.0), 1.0)
    s2 = q * q
    return k1 * k2 / (2.0 * k2 * s2 + k1 * C.l * C.l * (1.0 - s2))


@numba.njit(inline="always")
def _accel(law_id, gains, C, t, x, y, vx, vy, vt, ascent, damping, r0):
    """(x'', y'', a_t) in the belt frame, docs/model.md §1, §3–5 (``damping`` of the phase)."""
    r2 = x * x + y * y
    r = math.sqrt(r2)
    inv_r = 1.0 / r
    r_dot = (x * vx + y * vy) * inv_r
    u_star = x + vx * math.sqrt(r * C.inv_gravity)
    u = min(max(u_star, C.heel_m), C.toe_m)
    k1 = C.k1_con if ascent else C.k1_ecc
    k2 = C.k2_con if ascent else C.k2_ecc
    k = _stiffness(r, k1, k2, C)
    if not ascent:  # descent damping builds up over the first DESCENT_DAMPING_ONSET_M
        damping = damping * min(max((r0 - r) * C.inv_damping_onset, 0.0), 1.0)
        if C.fade_speed_mps > 0.0:  # the eccentric law fades as r' -> 0
            q = min(max(-r_dot / C.fade_speed_mps, 0.0), 1.0)
            k += (1.0 - q * q * (3.0 - 2.0 * q)) * (_stiffness(r, C.k1_con, C.k2_con, C) - k)
    force = max(k * (r0 - r) - damping * r_dot, 0.0)
    a_t = _belt_acc(law_id, t, LandingState(x, y, vx, vy, vt), force, u_star, gains)
    f_m = force / C.mass_kg
    inv_r2 = inv_r * inv_r
    ax = f_m * (x - u * y * y * inv_r2) * inv_r - a_t
    ay = f_m * y * inv_r * (1.0 + u * x * inv_r2) - C.gravity_mps2
    return ax, ay, a_t


@numba.njit(inline="always")
def _rk4(law_id, gains, C, t, x, y, vx, vy, vt, h, ascent, damping, r0):
    """One RK4 step of size h; returns the new (x, y, vx, vy, vt)."""
    a1x, a1y, b1 = _accel(law_id, gains, C, t, x, y, vx, vy, vt, ascent, damping, r0)
    h2 = 0.5 * h
    x2 = x + h2 * vx
    y2 = y + h2 * vy
    u2 = vx + h2 * a1x
    v2 = vy + h2 * a1y
    a2x, a2y, b2 = _accel(
        law_id, gains, C, t + h2, x2, y2, u2, v2, vt + h2 * b1, ascent, damping, r0
    )
    x3 = x + h2 * u2
    y3 = y + h2 * v2
    u3 = vx + h2 * a2x
    v3 = vy + h2 * a2y
    a3x, a3y, b3 = _accel(
        law_id, gains, C, t + h2, x3, y3, u3, v3, vt + h2 * b2, ascent, damping, r0
    )
    x4 = x + h * u3
    y4 = y + h * v3
    u4 = vx + h * a3x
    v4 = vy + h * a3y
    a4x, a4y, b4 = _accel(law_id, gains, C, t + h, x4, y4, u4, v4, vt + h * b3, ascent, damping, r0)
    h6 = h / 6.0
    return (
        x + h6 * (vx + 2.0 * u2 + 2.0 * u3 + u4),
        y + h6 * (vy + 2.0 * v2 + 2.0 * v3 + v4),
        vx + h6 * (a1x + 2.0 * a2x + 2.0 * a3x + a4x),
        vy + h6 * (a1y + 2.0 * a2y + 2.0 * a3y + a4y),
        vt + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4),
    )


# the rare lowest-point split calls a separately compiled copy (compiles faster than inlining)
_rk4_call = numba.njit(_rk4.py_func)


@numba.njit(inline="always")
def _ascent_damping(r0, r_low, C):
    """D = 2 ζ sqrt(k_bar m), k_bar = mean eccentric k at touchdown and lowest point (§3)."""
    k_td = _stiffness(r0, C.k1_ecc, C.k2_ecc, C)
    k_low = _stiffness(r_low, C.k1_ecc, C.k2_ecc, C)
    return 2.0 * C.damping_ratio * math.sqrt(0.5 * (k_td + k_low) * C.mass_kg)


@numba.njit(inline="always")
def _descent_damping(r0, C):
    """D_d = 2 ζ_d sqrt(k_td m), k_td the eccentric k at touchdown (docs/model.md §3)."""
    return (
        2.0 * C.descent_damping_ratio * math.sqrt(_stiffness(r0, C.k1_ecc, C.k2_ecc, C) * C.mass_kg)
    )


_BLOCK = 64  # trajectories stepped together (SIMD lanes over a small, cache-resident block)


def _make_kernel(fingerprint: str):
    """The parallel integrator, as a closure over the laws' source fingerprint.

    numba keys its disk cache on the function's bytecode and closure values, not on the code
    of the functions it calls: closing over a hash of ``controllers.py`` makes a changed or
    added law recompile instead of silently reusing stale machine code.
    """

    @numba.njit(cache=True, parallel=True)
    def integrate(law_id, gains, C, x0, y0, vx0, vy0, n_steps, dt, final, code, t_low, t_end):
        fingerprint  # noqa: B018 - part of the cache key, see above
        n = x0.size
        n_blocks = (n + _BLOCK - 1) // _BLOCK
        for b in numba.prange(n_blocks):
            lo = b * _BLOCK
            m = min(_BLOCK, n - lo)
            # state (x, y, vx, vy, v_t) of the block's lanes, before and after a step
            S = np.empty((5, m))
            N = np.empty((5, m))
            S[0] = x0[lo : lo + m]
            S[1] = y0[lo : lo + m]
            S[2] = vx0[lo : lo + m]
            S[3] = vy0[lo : lo + m]
            S[4] = 0.0
            R0 = np.sqrt(S[0] * S[0] + S[1] * S[1])
            RD = (S[0] * S[2] + S[1] * S[3]) / R0
            ASC = RD >= 0.0  # moving away from the ankle already: lowest point at t = 0
            DAMP = np.zeros(m)
            active = np.ones(m, dtype=np.bool_)
            for j in range(m):
                code[lo + j] = -1
                t_low[lo + j] = np.nan
                t_end[lo + j] = n_steps * dt
                DAMP[j] = _descent_damping(R0[j], C)
                if ASC[j]:
                    DAMP[j] = _ascent_damping(R0[j], R0[j], C)
                    t_low[lo + j] = 0.0
            n_active = m
            for step in range(n_steps):
                t = step * dt
                # the SIMD part: one RK4 step for every lane of the block
                for j in range(m):
                    N[0, j], N[1, j], N[2, j], N[3, j], N[4, j] = _rk4(
                        law_id,
                        gains,
                        C,
                        t,
                        S[0, j],
                        S[1, j],
                        S[2, j],
                        S[3, j],
                        S[4, j],
                        dt,
                        ASC[j],
                        DAMP[j],
                        R0[j],
                    )
                # the rare parts, lane by lane: lowest point, early stops
                for j in range(m):
                    if not active[j]:
                        continue
                    r = math.sqrt(N[0, j] * N[0, j] + N[1, j] * N[1, j])
                    rd = (N[0, j] * N[2, j] + N[1, j] * N[3, j]) / r
                    if not ASC[j] and rd > 0.0:
                        # lowest point inside this step: redo it split at the r' = 0 crossing
                        h1 = dt * (-RD[j] / (rd - RD[j]))
                        mx, my, mvx, mvy, mvt = _rk4_call(
                            law_id,
                            gains,
                            C,
                            t,
                            S[0, j],
                            S[1, j],
                            S[2, j],
                            S[3, j],
                            S[4, j],
                            h1,
                            False,
                            DAMP[j],
                            R0[j],
                        )
                        ASC[j] = True
                        DAMP[j] = _ascent_damping(R0[j], math.sqrt(mx * mx + my * my), C)
                        t_low[lo + j] = t + h1
                        N[0, j], N[1, j], N[2, j], N[3, j], N[4, j] = _rk4_call(
                            law_id,
                            gains,
                            C,
                            t + h1,
                            mx,
                            my,
                            mvx,
                            mvy,
                            mvt,
                            dt - h1,
                            True,
                            DAMP[j],
                            R0[j],
                        )
                        r = math.sqrt(N[0, j] * N[0, j] + N[1, j] * N[1, j])
                        rd = (N[0, j] * N[2, j] + N[1, j] * N[3, j]) / r
                    RD[j] = rd
                    stop = -1
                    if abs(N[0, j]) > C.lean_sin * r:
                        stop = _FELL
                    elif r < C.collapse_r_m:
                        stop = _COLLAPSED
                    if stop >= 0:
                        active[j] = False
                        n_active -= 1
                        code[lo + j] = stop
                        t_end[lo + j] = (step + 1) * dt
                        for k in range(5):
                            final[lo + j, k] = N[k, j]
                        # park the lane at rest upright so it computes harmless numbers
                        N[0, j] = 0.0
                        N[1, j] = R0[j]
                        N[2, j] = 0.0
                        N[3, j] = 0.0
                        N[4, j] = 0.0
                S, N = N, S
                if n_active == 0:
                    break
            for j in range(m):
                if not active[j]:
                    continue
                for k in range(5):
                    final[lo + j, k] = S[k, j]
                if not (C.heel_m <= S[0, j] <= C.toe_m):
                    code[lo + j] = _OFF_FOOT
                elif not (abs(S[2, j]) < C.settle_mps):
                    code[lo + j] = _NOT_SETTLED
                else:
                    code[lo + j] = _STABLE

    return integrate


def _laws_fingerprint() -> str:
    """Hash of the control laws' module source and the registry order (cache key)."""
    source = inspect.getsource(controllers)
    return hashlib.sha256((source + repr(_LAW_NAMES)).encode()).hexdigest()


def kernel_cache_dir() -> Path:
    """Where numba keeps the compiled kernel: ``$NUMBA_CACHE_DIR`` when set, else
    ``<sys.prefix>/var/cache/jumplab-numba``, i.e. inside the virtual environment that
    ``make install`` made, so it lives as long as the installation and survives fresh clones of
    the source, ``git clean`` and new output folders. (numba falls back to its own locations
    when this folder cannot be written.)"""
    return Path(os.environ.get("NUMBA_CACHE_DIR") or Path(sys.prefix) / "var/cache/jumplab-numba")


# numba reads its cache folder when a cache=True function is decorated, not only at import
numba.config.CACHE_DIR = str(kernel_cache_dir())
numba.config.THREADING_LAYER = "forksafe"  # chosen when the first kernel runs
_KERNEL_LOCK = threading.Lock()
_integrate = _make_kernel(_laws_fingerprint())


def warm_cache() -> int:
    """Compile the kernel into :func:`kernel_cache_dir` (or load it from there) by integrating
    one small grid of every controller; ``make install`` runs this. Returns the number of
    compiled signatures (one: every call passes the same argument types)."""
    params = ModelParams.for_table1_subject(1)
    for name in _LAW_NAMES:
        simulate_batch(params, name, np.linspace(-0.1, 0.1, 4), np.linspace(0.0, 1.0, 4))
    return len(_integrate.signatures)


def max_stable_step(params: ModelParams) -> float:
    """Largest step (s) with ``w_max dt <= MAX_OMEGA_DT`` (see the module docstring)."""
    l2 = params.segment_length_m**2
    k_max = max(
        params.k1_ecc_N_per_m / 2,
        params.k1_con_N_per_m / 2,
        params.k2_ecc_Nm_per_rad / l2,
        params.k2_con_Nm_per_rad / l2,
    )
    return MAX_OMEGA_DT / math.sqrt(k_max / params.mass_kg)


def _constants(params: ModelParams) -> _Constants:
    return _Constants(
        mass_kg=params.mass_kg,
        gravity_mps2=GRAVITY_MPS2,
        inv_gravity=1.0 / GRAVITY_MPS2,
        l=params.segment_length_m,
        c=params.com_hip_offset_m,
        k1_ecc=params.k1_ecc_N_per_m,
        k2_ecc=params.k2_ecc_Nm_per_rad,
        k1_con=params.k1_con_N_per_m,
        k2_con=params.k2_con_Nm_per_rad,
        damping_ratio=params.damping_ratio,
        descent_damping_ratio=params.descent_damping_ratio,
        inv_damping_onset=1.0 / eq.DESCENT_DAMPING_ONSET_M,
        fade_speed_mps=params.fade_speed_mps,
        heel_m=params.foot_heel_m,
        toe_m=params.foot_toe_m,
        collapse_r_m=params.collapse_radius_m,
        lean_sin=math.sin(math.radians(eq.FALL_LEAN_DEG)),
        settle_mps=params.settle_speed_mps,
    )


def simulate_batch(
    params: ModelParams,
    controller: str,
    x0_m,
    vx0_mps,
    *,
    y0_m=None,
    vy0_mps=None,
    horizon_s: float | None = None,
    dt_s: float = DEFAULT_DT_S,
) -> BatchResult:
    """Integrate many landings with RK4 and judge each (docs/model.md §6).

    Parameters
    ----------
    params
        Model parameters.
    controller
        Name in :data:`~pipeline.model.controllers.CONTROLLERS`.
    x0_m, vx0_mps
        Touchdown CoM–ankle offset (m) and horizontal velocity (m/s); arrays of one shape
        (or broadcastable).
    y0_m, vy0_mps
        Touchdown height (m) and vertical velocity (m/s), scalars or arrays; default from
        ``params``.
    horizon_s
        Simulated time (s); default ``params.horizon_s``. Stepped with ``ceil(T / dt)`` equal
        steps no longer than ``dt_s``.
    dt_s
        Maximum step (s).
    """
    y0 = params.touchdown_height_m if y0_m is None else y0_m
    vy0 = params.vy0_mps if vy0_mps is None else vy0_mps
    arrays = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (x0_m, y0, vx0_mps, vy0)))
    shape = arrays[0].shape
    # copies: contiguous and writeable, so that every call has the one compiled signature
    # (numba types a read-only array, such as a pandas column's, as another signature)
    x0, y0a, vx0, vy0a = (a.ravel().copy() for a in arrays)
    horizon = params.horizon_s if horizon_s is None else horizon_s
    n_steps = max(1, math.ceil(horizon / min(dt_s, max_stable_step(params)) - 1e-9))
    dt = horizon / n_steps
    n = x0.size
    final = np.empty((n, 5))
    code = np.empty(n, dtype=np.int64)
    t_low = np.empty(n)
    t_end = np.empty(n)
    get_controller(controller)  # JumplabError for unknown names
    with _KERNEL_LOCK:
        _integrate(
            _LAW_NAMES.index(controller),
            gains_of(params),
            _constants(params),
            x0,
            y0a,
            vx0,
            vy0a,
            n_steps,
            dt,
            final,
            code,
            t_low,
            t_end,
        )
    return BatchResult(
        final_state=final.reshape(*shape, 5),
        outcome_code=code.reshape(shape),
        stable=(code == _STABLE).reshape(shape),
        t_lowest_s=t_low.reshape(shape),
        t_end_s=t_end.reshape(shape),
    )
