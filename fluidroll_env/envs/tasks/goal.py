"""The goal task (``FluidRollGoal-v0``): roll to a target 2–10 m away and stop there."""

from __future__ import annotations

import numpy as np

from .base import Metric, Task, carrier_speed, control_cost

__all__ = ["GoalTask", "GOAL_SCALE"]

GOAL_SCALE = 5.0
"""m per unit of the coarse goal observation."""
FINE_DISTANCE = 0.1
"""m: scale of the fine goal observation tanh((x* − x) / 0.1 m)."""
FINE_SPEED = 0.1
"""m/s: scale of the fine speed observation tanh(v / 0.1 m/s)."""


class GoalTask(Task):
    """Roll to a target position x* (m) and stay there.

    Per episode, x* is drawn uniformly from ``goal_range`` (default 2–10 m ahead of the start,
    x = R θ): far enough that getting there and stopping within the 10 s episode (500 steps
    of 20 ms) takes hard acceleration and well-timed braking. The carrier is *settled* while
    it is within ``tolerance`` (0.05 m) of x* at a speed below ``speed_tolerance`` (0.05 m/s);
    the episode terminates, with a bonus, once it has stayed settled for ``hold_seconds``
    (1 s) without a break: a success.

    Observation extras: the distance to the goal x* − x ÷ 5 m (bounds ±10), the same near
    the goal, tanh((x* − x) / 0.1 m), the speed near zero, tanh(v / 0.1 m/s), and the settled
    time so far as a fraction of ``hold_seconds`` (the last three in [−1, 1] or [0, 1]).

    Reward terms:

    * ``progress`` = (|x* − x| before the step − |x* − x| after it) / 1 m: the distance to the
      goal gained in the step (over an episode, the initial distance less the final one);
    * ``distance`` = −``distance_weight`` · |x* − x| · dt / 1 m: the distance to the goal,
      integrated over time, so that getting there sooner pays (``distance_weight`` 0.1 per s);
    * ``speed`` = −``speed_weight`` · |v| · exp(−|x* − x| / 0.1 m) · dt: speed near the goal
      (``speed_weight`` 1 s/m);
    * ``settled`` = ``settle_reward`` · dt while settled (``settle_reward`` 2 per s);
    * ``bonus`` = ``bonus`` (10) in the step that completes the hold, else 0;
    * ``control`` = −``ctrl_weight`` · a² · dt (``ctrl_weight`` 0.1).

    ``info`` adds ``goal`` (m), ``distance_to_goal`` (x* − x, m), ``hold_time`` (s) and
    ``success`` (the hold is complete). Metrics: the success rate, the final |x* − x| (m) and
    the time to settle (s).

    Classical baseline (the outer loop of `pd`): φ* = clip(−``goal_gain`` (x* − x) +
    ``brake_gain`` v, ±``max_lean``) (rad per m and per m/s), so the core leans forward to go and
    backward to brake; gains tuned on a grid over seeded episodes 100–119 (``goal_gain``,
    ``brake_gain`` 1–8, ``max_lean`` 1–2), not on the benchmark's episodes.
    """

    name = "goal"
    episode_seconds = 10.0
    extra_observations = ("distance_to_goal", "distance_to_goal_fine", "speed_fine", "hold_fraction")
    extra_low = np.array([-10.0, -1.0, -1.0, 0.0], dtype=np.float32)
    extra_high = np.array([10.0, 1.0, 1.0, 1.0], dtype=np.float32)
    variables = ("goal", "hold_time")
    terms = ("progress", "distance", "speed", "settled", "bonus", "control")
    metrics = (
        Metric("success", "success rate", "", "1 if the carrier settled at the goal for the hold time, else 0",
               lambda tr: float(tr["success"][-1])),
        Metric("final_distance_to_goal", "final |x* − x|", "m", "distance to the goal at the episode's end",
               lambda tr: float(abs(tr["distance_to_goal"][-1]))),
        Metric("time_to_settle", "time to settle", "s",
               "time at which the hold was complete (the episode's length if it never was)",
               lambda tr: float(tr["time"][-1])),
    )
    baseline_gains = {"goal_gain": 2.0, "brake_gain": 2.0, "max_lean": 1.5}

    def __init__(self, goal_range=(2.0, 10.0), tolerance=0.05, speed_tolerance=0.05, hold_seconds=1.0,
                 bonus=10.0, distance_weight=0.1, speed_weight=1.0, settle_reward=2.0, ctrl_weight=0.1):
        self.goal_range = tuple(float(v) for v in goal_range)
        self.tolerance = float(tolerance)
        self.speed_tolerance = float(speed_tolerance)
        self.hold_seconds = float(hold_seconds)
        self.bonus = float(bonus)
        self.distance_weight = float(distance_weight)
        self.speed_weight = float(speed_weight)
        self.settle_reward = float(settle_reward)
        self.ctrl_weight = float(ctrl_weight)
        if not self.goal_range[0] <= self.goal_range[1]:
            raise ValueError(f"goal_range must be (low, high), got {goal_range}")
        if not (self.tolerance > 0 and self.speed_tolerance > 0 and self.hold_seconds > 0):
            raise ValueError("tolerance, speed_tolerance and hold_seconds must be > 0")

    def sample(self, rng, robots, row):
        start = robots.x[row]
        return np.array([start + rng.uniform(*self.goal_range), 0.0])

    def distance_to_goal(self, robots) -> np.ndarray:
        """(N,) signed distance x* − x (m)."""
        return robots.task_state[:, 0] - robots.x

    def observation_extras(self, robots):
        error = self.distance_to_goal(robots)
        return np.stack(
            [
                error / GOAL_SCALE,
                np.tanh(error / FINE_DISTANCE),
                np.tanh(robots.speed / FINE_SPEED),
                robots.task_state[:, 1] / self.hold_seconds,
            ],
            axis=1,
        )

    def step(self, robots, action):
        error = self.distance_to_goal(robots)
        speed = robots.speed
        settled = (np.abs(error) < self.tolerance) & (np.abs(speed) < self.speed_tolerance)
        hold = np.where(settled, robots.task_state[:, 1] + robots.dt, 0.0)
        robots.task_state[:, 1] = hold
        done = hold >= self.hold_seconds - 1e-9
        previous = robots.task_state[:, 0] - robots.prev_x
        terms = {
            "progress": np.abs(previous) - np.abs(error),
            "distance": -self.distance_weight * np.abs(error) * robots.dt,
            "speed": -self.speed_weight * np.abs(speed) * np.exp(-np.abs(error) / 0.1) * robots.dt,
            "settled": np.where(settled, self.settle_reward * robots.dt, 0.0),
            "bonus": np.where(done, self.bonus, 0.0),
            "control": control_cost(robots, action, self.ctrl_weight * robots.dt),
        }
        return terms, done

    def info(self, robots):
        hold = robots.task_state[:, 1].copy()
        return {
            "goal": robots.task_state[:, 0].copy(),
            "distance_to_goal": self.distance_to_goal(robots),
            "hold_time": hold,
            "success": hold >= self.hold_seconds - 1e-9,
        }

    def lean_target(self, obs, radius, gains):
        error = self.extra(obs, "distance_to_goal") * GOAL_SCALE
        speed = carrier_speed(obs, radius)
        lean = gains["max_lean"]
        return np.clip(-gains["goal_gain"] * error + gains["brake_gain"] * speed, -lean, lean)

    def __repr__(self) -> str:
        return f"GoalTask(goal_range={self.goal_range}, tolerance={self.tolerance})"
