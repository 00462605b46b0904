"""The speed task (``FluidRollSpeed-v0``): hold a target rolling speed that changes once."""

from __future__ import annotations

import numpy as np

from .base import Metric, Task, control_cost

__all__ = ["SpeedTask", "SPEED_SCALE"]

SPEED_SCALE = 1.0
"""m/s per unit of the speed observations."""


class SpeedTask(Task):
    """Track a target rolling speed v* (m/s) that changes once, at a random time.

    Per episode, v* is drawn uniformly from ``speed_range`` (default 0.3–1.5 m/s, speeds the
    actuator reaches from rest within about 1.5 s and holds with the core near the bottom of
    the pipe), and replaced at a time drawn uniformly from ``switch_range`` (default 3–7 s)
    by a second draw from the same range. Episodes last 10 s (500 steps of 20 ms).

    Observation extras: v* and the speed error v* − v, both ÷ 1 m/s (bounds ±10).

    Reward terms (their sum, at most 1 per step):

    * ``tracking`` = 1 − min((v − v*)², e_max²) / e_max² with e_max = ``tolerance`` (1.5 m/s), in
      [0, 1]: while |v − v*| < e_max, maximising it is minimising the mean square speed error;
    * ``control`` = −``ctrl_weight`` · a² (``ctrl_weight`` 0.001; the env's ``ctrl_cost_weight``
      is not used by this task).

    Never terminates. ``info`` adds ``target_speed``, ``speed`` and ``speed_error`` (m/s).
    Metrics: the RMS and the mean absolute speed error (m/s).

    Classical baseline (the outer loop of `pd`): lean the core forward in proportion to the
    speed error, φ* = clip(−``speed_gain`` (v* − v), ±``max_lean``) (rad per m/s, rad); gains
    tuned on a grid over seeded episodes 100–119 (``speed_gain`` 1–8, ``max_lean`` 0.5–1.6),
    not on the benchmark's episodes.
    """

    name = "speed"
    episode_seconds = 10.0
    extra_observations = ("target_speed", "speed_error")
    extra_low = np.array([-10.0, -10.0], dtype=np.float32)
    extra_high = np.array([10.0, 10.0], dtype=np.float32)
    variables = ("first_target", "second_target", "switch_time")
    terms = ("tracking", "control")
    metrics = (
        Metric("rms_speed_error", "RMS speed error", "m/s", "root mean square of v − v* over the episode's steps",
               lambda tr: float(np.sqrt(np.mean(tr["speed_error"][1:] ** 2)))),
        Metric("mean_abs_speed_error", "mean |v − v*|", "m/s", "mean absolute speed error over the steps",
               lambda tr: float(np.mean(np.abs(tr["speed_error"][1:])))),
    )
    baseline_gains = {"speed_gain": 4.0, "max_lean": 1.5}

    def __init__(self, speed_range=(0.3, 1.5), switch_range=(3.0, 7.0), tolerance=1.5, ctrl_weight=0.001):
        self.speed_range = tuple(float(v) for v in speed_range)
        self.switch_range = tuple(float(v) for v in switch_range)
        self.tolerance = float(tolerance)
        self.ctrl_weight = float(ctrl_weight)
        if not (self.speed_range[0] <= self.speed_range[1] and self.switch_range[0] <= self.switch_range[1]):
            raise ValueError(f"speed_range and switch_range must be (low, high), got {speed_range}, {switch_range}")
        if not self.tolerance > 0:
            raise ValueError(f"tolerance must be > 0, got {tolerance!r}")

    def sample(self, rng, robots, row):
        first, second = rng.uniform(*self.speed_range, size=2)
        return np.array([first, second, rng.uniform(*self.switch_range)])

    def target(self, robots) -> np.ndarray:
        """(N,) the target speed now (m/s)."""
        v = robots.task_state
        return np.where(robots.time < v[:, 2], v[:, 0], v[:, 1])

    def observation_extras(self, robots):
        target = self.target(robots)
        return np.stack([target / SPEED_SCALE, (target - robots.speed) / SPEED_SCALE], axis=1)

    def step(self, robots, action):
        error = robots.speed - self.target(robots)
        terms = {
            "tracking": 1.0 - np.minimum(error * error, self.tolerance**2) / self.tolerance**2,
            "control": control_cost(robots, action, self.ctrl_weight),
        }
        return terms, np.zeros(robots.num_robots, dtype=bool)

    def info(self, robots):
        target = self.target(robots)
        speed = robots.speed
        return {"target_speed": target, "speed": speed, "speed_error": speed - target}

    def lean_target(self, obs, radius, gains):
        error = self.extra(obs, "speed_error") * SPEED_SCALE
        return np.clip(-gains["speed_gain"] * error, -gains["max_lean"], gains["max_lean"])

    def __repr__(self) -> str:
        return f"SpeedTask(speed_range={self.speed_range}, switch_range={self.switch_range})"
