"""The session physics timeline: its channels, the 1 kHz grid and the builder of its phases.

One session is a sequence of phases on a ``GRID_DT_S`` (1 ms) grid, session clock from 0, lab
frame (x forward, y up, z left; origin on the floor under the ankles' midpoint at the start).
:class:`Builder` appends phases keeping the state continuous between them: quiet standing is
here, the jump in :mod:`pipeline.synth.trial`, what follows the landing in
:mod:`pipeline.synth.recovery`, all through :meth:`Builder.grid` and :meth:`Builder.emit`.

Channels of :class:`Timeline` (SI units): ``com_m`` (n, 2) x, y; ``ankle_left_m`` and
``ankle_right_m`` (n, 2) x, y (z is ±half the stance width); ``grf_N`` total vertical GRF;
``unload_left``/``unload_right`` in [0, 1] (1 = foot in the air or unloaded); ``cop_left_m``,
``cop_right_m`` CoP along each foot relative to its ankle; ``belt_speed_mps``,
``belt_acc_mps2``; ``arm_abduction_rad``/``arm_flexion_rad`` (n, 2) left, right; ``phase``
(codes of :data:`PHASES`).

Quiet standing: the CoM over the ankles at the subject's standing pose plus a few mm of windowed
sway. A phase that does not set the CoP gets the inverted-pendulum balance
``u = x - x'' h / (g + y'')``, clipped to the foot; whenever the feet stand apart along x the CoM
sinks (smoothly with the spread) so that both legs reach their ankles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from pipeline.constants import GRAVITY_MPS2

if TYPE_CHECKING:
    from pipeline.synth.trial import JumpRecord

GRID_DT_S = 0.001

PHASES = {"quiet": 0, "countermovement": 1, "flight": 2, "landing": 3, "recovery": 4, "walk": 5}


@dataclass
class Timeline:
    """Session physics on the ``GRID_DT_S`` grid, session clock ``t_s`` from 0 (SI units)."""

    t_s: np.ndarray
    data: dict[str, np.ndarray]
    jumps: list[JumpRecord] = field(default_factory=list)

    def at(self, t_s: np.ndarray) -> dict[str, np.ndarray]:
        """All channels linearly interpolated at session times ``t_s`` (inside the span)."""
        idx = np.clip(np.searchsorted(self.t_s, t_s, side="right") - 1, 0, len(self.t_s) - 2)
        w = (t_s - self.t_s[idx]) / GRID_DT_S
        out = {}
        for name, v in self.data.items():
            if name == "phase":
                out[name] = v[idx]
                continue
            a, b = v[idx], v[idx + 1]
            ww = w.reshape(-1, *([1] * (v.ndim - 1)))
            out[name] = a + (b - a) * ww
        return out


# -- small kinematic building blocks ---------------------------------------------------------
def quintic(tau, T, p0, v0, a0, p1, v1, a1):
    """Quintic polynomial from (p0, v0, a0) at 0 to (p1, v1, a1) at T: (p, v, a) at ``tau``."""
    tau = np.clip(np.asarray(tau, float), 0.0, T)
    h = p1 - p0 - v0 * T - 0.5 * a0 * T**2
    dv = v1 - v0 - a0 * T
    da = a1 - a0
    c3 = (10 * h - 4 * dv * T + 0.5 * da * T**2) / T**3
    c4 = (-15 * h + 7 * dv * T - da * T**2) / T**4
    c5 = (6 * h - 3 * dv * T + 0.5 * da * T**2) / T**5
    p = p0 + v0 * tau + 0.5 * a0 * tau**2 + c3 * tau**3 + c4 * tau**4 + c5 * tau**5
    v = v0 + a0 * tau + 3 * c3 * tau**2 + 4 * c4 * tau**3 + 5 * c5 * tau**4
    a = a0 + 6 * c3 * tau + 12 * c4 * tau**2 + 20 * c5 * tau**3
    return p, v, a


def smoothstep(s):
    """Minimum-jerk 0 → 1 on s in [0, 1] (zero velocity and acceleration at both ends)."""
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10 - 15 * s + 6 * s**2)


def bump(s):
    """0 → 1 → 0 on s in [0, 1], zero slope at the ends: 16 s² (1 - s)²."""
    s = np.clip(s, 0.0, 1.0)
    return 16 * s**2 * (1 - s) ** 2


# -- the builder -------------------------------------------------------------------------------
class Builder:
    """Appends phases on the global grid, keeping the state continuous between them.

    State: ``s`` the subject (:class:`~pipeline.synth.subject.VirtualSubject`), ``rng``, ``t`` the
    session time reached (s), ``feet`` the lab x (m) of each ankle at rest, ``jumps`` the
    :class:`~pipeline.synth.trial.JumpRecord` of the jumps so far.
    """

    def __init__(self, subject, rng: np.random.Generator):
        self.s = subject
        self.rng = rng
        self.chunks: list[dict[str, np.ndarray]] = []
        self.t = 0.0  # session time reached (s)
        self.k = 0  # next grid index
        self.feet = {"left": 0.0, "right": 0.0}  # ankle x (lab) of each foot at rest
        self.jumps: list[JumpRecord] = []

    def grid(self, T: float) -> np.ndarray:
        """Advance by ``T`` s: the grid points of [t, t + T) as times since t (s)."""
        k_end = int(math.ceil((self.t + T) / GRID_DT_S - 1e-9))
        k = np.arange(self.k, k_end)
        tau = k * GRID_DT_S - self.t
        self.k = k_end
        self.t += T
        return tau

    def emit(self, n: int, phase: str, **ch) -> None:
        """Append ``n`` samples of ``phase``: the channels given in ``ch`` (``com_acc`` (n, 2),
        m/s², only for the balance CoP), the others at rest on the current feet."""
        s = self.s
        h_a = s.ankle_height_m
        full = {
            "com_m": None,
            "ankle_left_m": np.column_stack([np.full(n, self.feet["left"]), np.full(n, h_a)]),
            "ankle_right_m": np.column_stack([np.full(n, self.feet["right"]), np.full(n, h_a)]),
            "grf_N": np.full(n, s.mass_kg * GRAVITY_MPS2),
            "unload_left": np.zeros(n),
            "unload_right": np.zeros(n),
            "cop_left_m": None,
            "cop_right_m": None,
            "belt_speed_mps": np.zeros(n),
            "belt_acc_mps2": np.zeros(n),
            "arm_abduction_rad": np.zeros((n, 2)),
            "arm_flexion_rad": np.zeros((n, 2)),
            "phase": np.full(n, PHASES[phase], dtype=np.int8),
        }
        full.update(ch)
        apart = np.abs(full["ankle_left_m"][:, 0] - full["ankle_right_m"][:, 0])
        if phase in ("recovery", "walk", "quiet") and np.any(apart > 0.0):
            # feet apart (a step): the pelvis sinks so that both legs reach their ankles
            drop = self._stance_drop(apart)
            drop_acc = np.gradient(np.gradient(drop, GRID_DT_S), GRID_DT_S) if n > 2 else 0 * drop
            full["com_m"] = full["com_m"] - np.column_stack([np.zeros(n), drop])
            if "com_acc" in ch:
                full["com_acc"] = ch["com_acc"] - np.column_stack([np.zeros(n), drop_acc])
            full["grf_N"] = np.maximum(full["grf_N"] - s.mass_kg * drop_acc, 0.0)
            ch = {**ch, "com_acc": full.get("com_acc")}
        if full["cop_left_m"] is None:
            full["cop_left_m"], full["cop_right_m"] = self._balance_cop(
                full["com_m"], full["ankle_left_m"], full["ankle_right_m"], ch.get("com_acc")
            )
        full.pop("com_acc", None)
        self.chunks.append(full)

    def emit_planted(self, phase: str, ankle_x_m: np.ndarray, x_m, y_m, **ch) -> None:
        """Append samples with both ankles planted side by side at lab x ``ankle_x_m`` (m, (n,):
        riding the belt) and the CoM at (``x_m``, ``y_m``) relative to them; ``ch`` as :meth:`emit`."""
        n = len(ankle_x_m)
        h_a = self.s.ankle_height_m
        ankle = np.column_stack([ankle_x_m, np.full(n, h_a)])
        self.emit(
            n,
            phase,
            com_m=np.column_stack([ankle_x_m + x_m, h_a + y_m]),
            ankle_left_m=ankle,
            ankle_right_m=ankle.copy(),
            **ch,
        )

    def _stance_drop(self, apart: np.ndarray) -> np.ndarray:
        """How far (m) the CoM sinks with the feet ``apart`` (m) along x: the leg length a
        stride of half that size needs, plus up to 2 cm of extra knee flexion (smooth in apart)."""
        s = self.s
        leg = 2 * s.segment_length_m * math.sin(s.standing_knee_rad / 2)
        half = np.minimum(apart / 2, 0.9 * leg)
        return leg - np.sqrt(leg**2 - half**2) + 0.02 * smoothstep(apart / 0.15)

    def _balance_cop(self, com, ank_l, ank_r, acc):
        """CoP per foot from the point-mass balance u = x - x'' h / (g + y''), clipped to the foot:
        the GRF points from the CoP on the floor at the CoM, h its height above the floor."""
        p = self.s.params
        ax = np.zeros(len(com)) if acc is None else acc[:, 0]
        ay = np.zeros(len(com)) if acc is None else acc[:, 1]
        h = com[:, 1]
        u_lab = com[:, 0] - ax * h / np.maximum(GRAVITY_MPS2 + ay, 1.0)
        return (
            np.clip(u_lab - ank_l[:, 0], p.foot_heel_m, p.foot_toe_m),
            np.clip(u_lab - ank_r[:, 0], p.foot_heel_m, p.foot_toe_m),
        )

    def mid(self) -> float:
        """Lab x (m) of the ankles' midpoint at rest."""
        return 0.5 * (self.feet["left"] + self.feet["right"])

    # -- quiet standing --------------------------------------------------------------------
    def quiet(self, T: float, amp=(0.0, 0.0), freq=(0.3, 0.5), phase=(0.0, 0.0)) -> None:
        """Quiet standing for ``T`` s with two sines of sway (amplitude m, frequency Hz, phase)."""
        tau = self.grid(T)
        n = len(tau)
        s = self.s
        ramp = smoothstep(tau / 0.6) * smoothstep((T - tau) / 0.6)
        sway = sum(
            a * np.sin(2 * np.pi * f * tau + ph) for a, f, ph in zip(amp, freq, phase, strict=True)
        )
        x = self.mid() + s.stand_x_m + ramp * sway
        acc = np.zeros((n, 2))
        if n > 4:
            acc[:, 0] = np.gradient(np.gradient(x, GRID_DT_S), GRID_DT_S)
        com = np.column_stack([x, np.full(n, s.ankle_height_m + s.stand_y_m)])
        self.emit(n, "quiet", com_m=com, com_acc=acc)

    def finish(self) -> Timeline:
        """The :class:`Timeline` of everything appended."""
        data = {name: np.concatenate([c[name] for c in self.chunks]) for name in self.chunks[0]}
        t = np.arange(len(data["grf_N"])) * GRID_DT_S
        return Timeline(t, data, self.jumps)
