"""Tasks: what the robot is asked to do, as small objects over the batched simulator.

A task adds observation entries, defines named reward terms, decides
termination and draws its per-episode variables (targets). It never touches
the physics: every task runs on the same simulator and environment classes.
All methods work on the whole batch (arrays with one row per robot).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .simulator import FluidRollSimulator

__all__ = ["Task", "DistanceTask"]


class Task:
    """Base class of a task. Subclasses set the class attributes and override the methods.

    Attributes:
        name: short name of the task.
        episode_seconds: the episode length the task is registered with (s).
        extra_observations: names of the observation entries the task appends.
        extra_low, extra_high: their bounds.
        variables: names of the per-episode task variables (stored in ``sim.task_state``).
    """

    name = "task"
    episode_seconds = 4.0
    extra_observations: tuple[str, ...] = ()
    extra_low = np.zeros(0, dtype=np.float32)
    extra_high = np.zeros(0, dtype=np.float32)
    variables: tuple[str, ...] = ()

    def sample(self, rng: np.random.Generator, sim: FluidRollSimulator, row: int) -> np.ndarray:
        """Draw the task variables of a new episode for robot ``row``."""
        return np.zeros(len(self.variables))

    def observation_extras(self, sim: FluidRollSimulator) -> np.ndarray:
        """(N, len(extra_observations)) task entries of the observation, already scaled."""
        return np.zeros((sim.num_robots, 0), dtype=np.float32)

    def reward_terms(self, sim: FluidRollSimulator, prev_theta: np.ndarray, action: np.ndarray) -> dict:
        """Named reward terms of the step just taken, each an (N,) array; the reward is their sum."""
        raise NotImplementedError

    def terminated(self, sim: FluidRollSimulator) -> np.ndarray:
        """(N,) booleans: has the task ended (not a time limit)?"""
        return np.zeros(sim.num_robots, dtype=bool)

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"


class DistanceTask(Task):
    """Roll as far as possible in the main direction (the paper's question).

    Reward terms: ``distance`` = R Δθ, the carrier's forward displacement during the
    step (m); ``control`` = −``ctrl_cost_weight`` · a² · dt, the torque cost.
    """

    name = "distance"
    episode_seconds = 4.0

    def reward_terms(self, sim, prev_theta, action):
        return {
            "distance": sim.radius * (sim.states[:, 0] - prev_theta),
            "control": -sim.ctrl_cost_weight * sim.dt * action * action,
        }
