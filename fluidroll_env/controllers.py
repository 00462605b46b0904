"""Controllers for FluidRoll: the paper's feed-forward inputs and classical baselines.

A controller maps the latest observation and ``info`` to an action in [-1, 1]
(the motor torque as a fraction of the env's ``max_torque``). ``reset(env)`` is
called at the start of every episode with the (unwrapped) environment, so a
controller can read ``dt`` and ``max_torque``.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["Controller", "ZeroTorque", "ConstantTorque", "PaperExponential"]


class Controller:
    """Base class: override `act`; `reset` stores the env's control step and torque scale."""

    name = "controller"

    def __init__(self):
        self.dt = 0.02
        self.max_torque = 0.4e-3

    def reset(self, env) -> None:
        """Prepare for a new episode of ``env`` (reads ``dt`` and ``max_torque``)."""
        base = env.unwrapped
        self.dt = base.dt
        self.max_torque = base.max_torque

    def act(self, obs: np.ndarray, info: dict) -> np.ndarray:
        """The action (shape (1,), float32) for the current observation and info."""
        raise NotImplementedError

    def torque_action(self, torque: float) -> np.ndarray:
        """The action that asks for motor torque ``torque`` (N·m); clipped to [-1, 1]."""
        return np.array([np.clip(torque / self.max_torque, -1.0, 1.0)], dtype=np.float32)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r})"


class ZeroTorque(Controller):
    """T_m = 0: the motor is off (the rod coasts if it was moving, see erratum E6)."""

    name = "zero"

    def act(self, obs, info):
        return np.zeros(1, dtype=np.float32)


class ConstantTorque(Controller):
    """The paper's feed-forward baseline: a constant motor torque ``torque_mNm`` (mN·m)."""

    def __init__(self, torque_mNm: float):
        super().__init__()
        if not math.isfinite(torque_mNm):
            raise ValueError(f"constant torque must be finite, got {torque_mNm!r} mN·m")
        self.torque = torque_mNm * 1e-3
        self.name = f"const:{torque_mNm:g}"

    def reset(self, env) -> None:
        super().reset(env)
        if abs(self.torque) > self.max_torque * (1 + 1e-12):
            raise ValueError(
                f"constant torque {self.torque * 1e3:g} mN·m exceeds the env's max_torque "
                f"{self.max_torque * 1e3:g} mN·m; raise max_torque"
            )

    def act(self, obs, info):
        return self.torque_action(self.torque)


class PaperExponential(Controller):
    """The paper's second case: T_m = T0 · exp(−t / tau), T0 in mN·m, tau in s.

    t is the time at the start of each control step (zero-order hold).
    """

    def __init__(self, initial_mNm: float = 0.3, tau: float = 4.0):
        super().__init__()
        self.initial = initial_mNm * 1e-3
        self.tau = tau
        self.name = "paper-exp"

    def act(self, obs, info):
        return self.torque_action(self.initial * math.exp(-info["time"] / self.tau))
