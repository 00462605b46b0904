"""The hill task (``FluidRollHill-v0``): a run-up, a hill too steep to climb slowly, flat ground, a goal beyond."""

from __future__ import annotations

import math

import numpy as np

from ...physics.terrain import Terrain
from .base import Task, control_cost
from .ground import GROUND_HIGH, GROUND_LOW, GROUND_OBSERVATIONS, ground_observation, reachable_height, terrain_metrics

__all__ = ["HillTask", "hill_terrain", "GOAL_SCALE"]

GOAL_SCALE = 5.0
"""m per unit of the goal-distance observation."""
BUMP_SLOPE = 6.0 * 5.0**-0.5 * (4.0 / 5.0) ** 2
"""Largest slope of the bump shape (1 − u²)³ over u ∈ [−1, 1], at u² = 1/5: 24 / (5√5) ≈ 1.717."""


def hill_terrain(runup: float, height: float, slope_deg: float, bump_knots: int = 21, pad_knots: int = 3):
    """The centre path of a hill episode: flat to ``runup`` (m), a bump, flat again; returns (terrain, the hill's end).

    The bump is h = ``height`` · (1 − u²)³ with u = (X − X_c) / w, twice continuously
    differentiable where it meets the flat ground; its half-width w = 1.717 ``height`` / tan
    ``slope_deg`` makes its steepest slope ``slope_deg`` degrees, and its crest has curvature
    radius w² / (6 ``height``). It is sampled at ``bump_knots`` points, with ``pad_knots`` flat
    points on either side (every episode's terrain has the same number of knots).
    """
    w = BUMP_SLOPE * height / math.tan(math.radians(slope_deg))
    centre = runup + w
    u = np.linspace(-1.0, 1.0, bump_knots)
    pad = np.arange(1, pad_knots + 1) * w / 4.0
    x = np.concatenate([centre - w - pad[::-1], centre + w * u, centre + w + pad])
    h = np.concatenate([np.zeros(pad_knots), height * (1.0 - u * u) ** 3, np.zeros(pad_knots)])
    return Terrain.profile(x, h), centre + w


class HillTask(Task):
    """Roll over a hill that is too steep to climb without momentum, and on to a goal beyond it.

    Per episode the centre path is drawn (`hill_terrain`): flat ground for a run-up of
    ``runup_range`` (0.3–2 m) from the start at X = 0, then a smooth bump ``height_range``
    (0.15–0.3 m) high whose steepest slope is ``slope_range_deg`` (15–25°, steeper than the
    10.0° on which the robot can hold still), then flat ground. The goal is ``goal_beyond``
    (0.5 m) past the foot of the hill; reaching it (X ≥ goal) ends the episode, a success.
    Too little speed at the foot and the robot rolls back; too much over the crest and the
    carrier leaves the ground (docs/model.md §11 Contact), which also ends the episode, a
    failure. The flat ground behind the start is unlimited, so a short run-up can be made
    longer by backing up first. Episodes last 10 s (500 steps).

    The terrain is the task's own: the env's ``terrain`` setting must stay flat.

    Observation extras: the distance to the goal (goal − X) ÷ 5 m (bounds ±10) and the ground
    entries of `fluidroll_env.envs.tasks.ground.GROUND_OBSERVATIONS` (slope, curvature, the
    path's height 1 and 0.5 m behind and 0.5, 1 and 2 m ahead).

    Reward terms:

    * ``progress`` = the rise of X in the step (m): over an episode, the distance towards the goal;
    * ``goal`` = ``goal_bonus`` (1) in the step that reaches the goal; the episode terminates;
    * ``time`` = −``time_cost`` · dt (0.1 per s);
    * ``lift_off`` = −``goal_bonus`` if the carrier would have left the ground; the episode terminates;
    * ``control`` = −``ctrl_weight`` · a² · dt (``ctrl_weight`` 0.01).

    ``info`` adds ``goal`` (m), ``distance_to_goal`` (m), ``success``, ``hill_height`` (m, also as
    ``climb_height``, the crest's height), ``hill_slope_deg``, ``runup`` (m), ``goal_side`` (+1) and
    ``reachable_height`` (m). Metrics: the success rate, the time to reach the goal (the episode's
    length if it never does), passes of the core over the top and the share that lost contact.

    Classical baselines: ``pd`` holds the core forward (the distance task's law, φ* = −1.6 rad),
    which fails where the run-up is short or the crest sharp; ``pump``
    (`fluidroll_env.control.pump`) regulates the reachable height to the crest's.
    """

    name = "hill"
    showcase = "pump"
    episode_seconds = 10.0
    makes_terrain = True
    extra_observations = ("distance_to_goal",) + GROUND_OBSERVATIONS
    extra_low = np.concatenate([[-10.0], GROUND_LOW]).astype(np.float32)
    extra_high = np.concatenate([[10.0], GROUND_HIGH]).astype(np.float32)
    variables = ("goal", "hill_height", "hill_slope_deg", "runup", "last_position", "reached")
    terms = ("progress", "goal", "time", "lift_off", "control")
    metrics = terrain_metrics("time_to_goal", "time to goal", "reached the goal", episode_seconds)

    def __init__(self, runup_range=(0.2, 1.5), height_range=(0.15, 0.35), slope_range_deg=(18.0, 30.0),
                 goal_beyond: float = 0.5, goal_bonus: float = 1.0, time_cost: float = 0.1, ctrl_weight: float = 0.01):
        self.runup_range = _range("runup_range", runup_range, 0.0, math.inf)
        self.height_range = _range("height_range", height_range, 0.0, math.inf)
        self.slope_range_deg = _range("slope_range_deg", slope_range_deg, 0.0, 60.0)
        if not (math.isfinite(goal_beyond) and goal_beyond > 0):
            raise ValueError(f"hill goal_beyond must be a finite number > 0 (m), got {goal_beyond!r}")
        self.goal_beyond = float(goal_beyond)
        self.goal_bonus, self.time_cost, self.ctrl_weight = float(goal_bonus), float(time_cost), float(ctrl_weight)
        self._last_draw = None  # what episode_terrain drew, for the sample that follows it (same robot)

    def episode_terrain(self, rng):
        runup, height, slope = (rng.uniform(*r) for r in (self.runup_range, self.height_range, self.slope_range_deg))
        terrain, end = hill_terrain(runup, height, slope)
        self._last_draw = (end + self.goal_beyond, height, slope, runup)
        return terrain

    def sample(self, rng, robots, row):
        goal, height, slope, runup = self._last_draw  # the core calls sample right after episode_terrain
        return np.array([goal, height, slope, runup, robots.horizontal_position[row], 0.0])

    def observation_extras(self, robots):
        return np.column_stack([(robots.task_state[:, 0] - robots.horizontal_position) / GOAL_SCALE,
                                ground_observation(robots)])

    def step(self, robots, action):
        x = robots.horizontal_position
        v = robots.task_state
        reached = x >= v[:, 0]
        lift_off = robots.lost_contact
        terms = {
            "progress": x - v[:, 4],
            "goal": np.where(reached, self.goal_bonus, 0.0),
            "time": np.full(robots.num_robots, -self.time_cost * robots.dt),
            "lift_off": np.where(lift_off, -self.goal_bonus, 0.0),
            "control": control_cost(robots, action, self.ctrl_weight * robots.dt),
        }
        v[:, 4] = x
        v[:, 5] = reached
        return terms, reached | lift_off

    def info(self, robots):
        v = robots.task_state
        return {"goal": v[:, 0].copy(), "distance_to_goal": v[:, 0] - robots.horizontal_position,
                "success": v[:, 5] > 0.5, "hill_height": v[:, 1].copy(), "climb_height": v[:, 1].copy(),
                "hill_slope_deg": v[:, 2].copy(), "runup": v[:, 3].copy(), "goal_side": np.ones(robots.num_robots),
                "reachable_height": reachable_height(robots)}

    def __repr__(self) -> str:
        return (f"HillTask(runup_range={self.runup_range}, height_range={self.height_range}, "
                f"slope_range_deg={self.slope_range_deg}, goal_beyond={self.goal_beyond})")


def _range(name: str, value, low: float, high: float) -> tuple[float, float]:
    try:
        a, b = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"hill {name} must be a pair (low, high), got {value!r}") from None
    if not (low < a <= b < high) or not (math.isfinite(a) and math.isfinite(b)):
        raise ValueError(f"hill {name} must satisfy {low:g} < low <= high < {high:g}, got {value!r}")
    return a, b
