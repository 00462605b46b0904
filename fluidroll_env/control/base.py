"""The controller interface, and the paper's feed-forward inputs.

A controller maps the latest observation and ``info`` to an action in [-1, 1] (the motor
torque as a fraction of the env's ``max_torque``). ``reset(env)`` is called at the start of
every episode with the environment, so a controller can read ``dt`` and ``max_torque``.
``prepare(env, seeds)`` is called once before a set of seeded episodes (episode j starts
from ``env.reset(seed=seeds[j])``); controllers that tune themselves on those episodes
(``const:best``) or plan them (``best-plan``) do it there.
"""

from __future__ import annotations

import math

import numpy as np

from ..physics.settings import EnvSettings

__all__ = ["Controller", "ZeroTorque", "ConstantTorque", "PaperExponential"]


class Controller:
    """Base class: override `act`; `reset` stores the env's control step and torque scale."""

    name = "controller"

    def __init__(self):
        defaults = EnvSettings()
        self.dt = defaults.dt
        self.max_torque = defaults.max_torque

    def prepare(self, env, seeds) -> None:
        """Called once before the episodes ``env.reset(seed=s)`` for ``s`` in ``seeds``; nothing by default."""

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

    def details(self) -> dict:
        """JSON-ready facts about the controller (its settings, what it found), for reports."""
        return {}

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

    def prepare(self, env, seeds) -> None:
        self._check(env.unwrapped.max_torque)

    def _check(self, max_torque: float) -> None:
        if abs(self.torque) > max_torque * (1 + 1e-12):
            raise ValueError(
                f"constant torque {self.torque * 1e3:g} mN·m exceeds the env's max_torque "
                f"{max_torque * 1e3:g} mN·m; raise max_torque"
            )

    def reset(self, env) -> None:
        super().reset(env)
        self._check(self.max_torque)

    def act(self, obs, info):
        return self.torque_action(self.torque)

    def details(self) -> dict:
        return {"torque_mNm": self.torque * 1e3}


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

    def details(self) -> dict:
        return {"initial_mNm": self.initial * 1e3, "tau_s": self.tau}
