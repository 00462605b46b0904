"""``pd``: the classical feedback baseline, a PD law on the core's absolute angle.

The inner loop is written here; the angle it holds comes from the task (each task's file
has its outer loop and gains), so the same controller serves every task.
"""

from __future__ import annotations

import math

import numpy as np

from ..physics.observation import GAMMA_DOT_SCALE, THETA_DOT_SCALE
from .base import Controller

__all__ = ["PDController"]


class PDController(Controller):
    r"""``pd``: hold the core at a chosen angle by feedback on its absolute angle (a cascade for tasks).

    The angle φ* the inner law below holds comes from the task's outer loop
    (`Task.lean_target`, written in the task's file with its gains, ``Task.baseline_gains``):
    the constant φ* = ``target`` for the distance task; for the speed and goal tasks the core
    leans forward to speed up and backward to slow down. Keyword arguments other than
    ``kp_mNm`` and ``kd_mNm`` override the task's gains (a gain the task does not have is an
    error at `reset`).

    The law (torques in N·m, angles in rad, rates in rad/s)::

        T_m = clip(K_p (φ − φ*) + K_d φ̇,  −max_torque, +max_torque)

    with φ = atan2(sin φ, cos φ) ∈ (−π, π] the core's absolute angle (0 at the bottom of the
    pipe, negative in front of the carrier) and φ̇ = θ̇ + γ̇, both read from the observation
    (entries 0–3). Defaults: K_p = 4 mN·m/rad, K_d = 0.1 mN·m·s/rad; for the distance task
    φ* = −1.6 rad (the core about 92° ahead of the bottom).

    Why it works. Held at a fixed φ, the core rolls the carrier with
    θ̈ = −m' g r sin φ / (M_b R² + I_b + m_c R² − m_c R r cos φ), largest near φ = −π/2
    (≈ 7.6 rad/s² with Table I). Holding it there takes a fluid torque on the core of
    m' g r |sin φ| ≈ 0.31 N·m plus the pipe losses ½ r³ k_loss θ̇² (≈ 5.8e-4 θ̇² N·m); positive
    T_m supplies about 0.94 N·m per mN·m on the extend stroke (1.23 on the retract stroke),
    less as the rod speeds up. A constant torque lifts the core like a pendulum released
    from the bottom: it overshoots to twice its equilibrium angle, which is why constant
    torques above ≈ 0.2487 mN·m tip the core over the top. The law instead lifts the core
    at full torque, brakes it with the φ̇ term (negative torque if need be) before it reaches
    φ*, holds it there while the motor can, and saturates at +max_torque once the losses
    exceed what the motor supplies (θ̇ ≳ 11 rad/s), the core then settling where the fluid
    can still hold it. If the core ever passed the top, the wrapped angle makes the law
    push it back over to the front.

    Tuning: φ*, K_p, K_d on a grid (φ* −1.7…−1.5, K_p 2–4.8, K_d 0.06–0.12, in the units
    above) over the seeded episodes 100–109 of the default env (not the benchmark seeds 0–19);
    the best region is flat to 0.2 %. Checks: in 200 seeded default episodes, with
    max_torque from 0.25 to 3 mN·m, θ̇(0) from −π to π rad/s, γ̇(0) within ±5 rad/s and core
    masses 0.2–0.4 kg the core never passed the top (largest |φ| 2.0 rad).
    """

    name = "pd"

    def __init__(self, kp_mNm: float = 4.0, kd_mNm: float = 0.1, **gains: float):
        super().__init__()
        for label, value in (("kp_mNm", kp_mNm), ("kd_mNm", kd_mNm), *gains.items()):
            if not (isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)):
                raise ValueError(f"pd {label} must be a finite number, got {value!r}")
        self.kp = float(kp_mNm) * 1e-3
        self.kd = float(kd_mNm) * 1e-3
        self.overrides = {k: float(v) for k, v in gains.items()}
        self.task = None
        self.gains: dict[str, float] = {}
        self.radius = None

    def reset(self, env) -> None:
        super().reset(env)
        base = env.unwrapped
        self.attach(base.task, base.params.body_radius)

    def attach(self, task, radius: float) -> None:
        """Follow the outer loop of ``task`` (a `Task`) for a carrier of radius ``radius`` (m).

        `reset` attaches the env's task; call it directly to use `torques` on observations of
        your own. Raises ``ValueError`` for a gain the task does not have.
        """
        unknown = sorted(set(self.overrides) - set(task.baseline_gains))
        if unknown:
            raise ValueError(f"pd option(s) {unknown} do not apply to the {task.name} task; its options: "
                             f"kp, kd, {', '.join(task.baseline_gains)}")
        self.task = task
        self.gains = {**task.baseline_gains, **self.overrides}
        self.radius = float(radius)

    def targets(self, obs: np.ndarray) -> np.ndarray:
        """The core angle φ* (rad) the inner loop holds, for (N, obs_dim) observations (the task's outer loop)."""
        return self.task.lean_target(obs, self.radius, self.gains)

    def torques(self, obs: np.ndarray) -> np.ndarray:
        """The law's torques (N·m, before clipping) for (N, obs_dim) observations."""
        obs = np.asarray(obs, dtype=np.float64).reshape(-1, np.shape(obs)[-1])
        phi = np.arctan2(obs[:, 0], obs[:, 1])
        phi_dot = obs[:, 2] * THETA_DOT_SCALE + obs[:, 3] * GAMMA_DOT_SCALE
        return self.kp * (phi - self.targets(obs)) + self.kd * phi_dot

    def act(self, obs, info):
        return self.torque_action(float(self.torques(obs)[0]))

    def details(self) -> dict:
        out = {"task": getattr(self.task, "name", None), "kp_mNm_per_rad": self.kp * 1e3,
               "kd_mNm_s_per_rad": self.kd * 1e3}
        out.update(self.gains or self.overrides)
        return out
