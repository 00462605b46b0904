"""Run a controller through an episode and keep the trajectory."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Trajectory", "run_episode", "TRACE_KEYS"]

TRACE_KEYS = ("time", "theta", "theta_dot", "gamma", "gamma_dot", "x", "motor_torque", "circulations")


@dataclass
class Trajectory:
    """One episode: the scalar info entries (`TRACE_KEYS` and the task's) at every control instant.

    The reset instant is included.

    ``traces[k]`` is an array of length steps + 1 (``motor_torque[j]`` is the torque held over
    the step that ended at instant j, 0 at reset); ``rewards`` has one entry per step.
    """

    traces: dict = field(default_factory=dict)
    rewards: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def episode_return(self) -> float:
        """Sum of the rewards."""
        return float(np.sum(self.rewards))

    @property
    def phi(self) -> np.ndarray:
        """The core's absolute angle φ = θ + γ (rad)."""
        return self.traces["theta"] + self.traces["gamma"]

    def __getitem__(self, key: str) -> np.ndarray:
        return self.traces[key]


def run_episode(env, controller, seed: int | None = None, options: dict | None = None,
                max_steps: int | None = None) -> Trajectory:
    """Run ``controller`` on ``env`` from ``reset(seed=seed, options=options)`` to the episode's end.

    Stops at termination, truncation, or after ``max_steps`` steps if given.
    """
    obs, info = env.reset(seed=seed, options=options)
    controller.reset(env)
    rows = [info]
    rewards = []
    while max_steps is None or len(rewards) < max_steps:
        obs, reward, terminated, truncated, info = env.step(controller.act(obs, info))
        rows.append(info)
        rewards.append(reward)
        if terminated or truncated:
            break
    keys = [k for k, v in rows[0].items() if isinstance(v, (bool, int, float)) and all(k in r for r in rows)]
    traces = {k: np.array([row[k] for row in rows], dtype=float) for k in keys}
    return Trajectory(traces=traces, rewards=np.array(rewards, dtype=float))
