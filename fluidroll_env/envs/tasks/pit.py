"""The pit task (``FluidRollPit-v0``): get out of a well whose walls are too steep to climb, by pumping."""

from __future__ import annotations

import math

import numpy as np

from ...physics.terrain import Terrain
from .base import Metric, Task, control_cost
from .ground import GROUND_HIGH, GROUND_LOW, GROUND_OBSERVATIONS, ground_observation, reachable_height, terrain_metrics

__all__ = ["PitTask"]


class PitTask(Task):
    """Start at rest at the bottom of a well and get out of it, past a rim (either side, or a named one).

    The well is docs/model.md §11's example: the carrier centre's path is a Gaussian
    h(X) = −``depth`` · exp(−X² / (2 ``width``²)), 0.25 m deep and 0.4 m wide, whose walls reach
    20.8°, steeper than the 10.0° on which the robot can hold still. Holding the core forward
    (the distance task's PD law) or a constant torque never gets out; rocking the carrier with
    the core in time with its motion does, in about 4 s. The rims are at X = ±``rim`` (1 m, 2.5
    widths, where the path is within 0.011 m of the level ground around it). ``side`` picks the
    way out: +1 (forward, the main direction), −1, or 0 (either, the default). The well is the
    same every episode; ``randomize`` varies the physics. Episodes last 10 s (500 steps).

    The terrain is the task's own: the env's ``terrain`` setting must stay flat. The
    episode starts at X = 0 with the env's usual start noise.

    Observation extras: X / ``rim`` (bounds ±10) and the ground entries of
    `fluidroll_env.envs.tasks.ground.GROUND_OBSERVATIONS` (slope, curvature, heights around).

    Reward terms:

    * ``climb`` = the rise, in the step, of the episode's record of the reachable height
      h + k v² (`ground.reachable_height`) ÷ ``depth``: every new record of amplitude pays,
      about 1 in all from the bottom to the rim, and rocking in place earns nothing;
    * ``escape`` = ``escape_bonus`` (1) in the step that passes the rim; the episode terminates;
    * ``time`` = −``time_cost`` · dt (0.1 per s), so that getting out sooner pays;
    * ``lift_off`` = −``escape_bonus`` if the carrier would have left the ground (the step is
      refused, docs/model.md §11 Contact); the episode terminates, a failure;
    * ``control`` = −``ctrl_weight`` · a² · dt (``ctrl_weight`` 0.01).

    ``info`` adds ``escaped`` and ``success`` (the same), ``climb_height`` (the rims' height h(rim),
    m), ``goal_side`` (``side``) and ``reachable_height`` (m). Metrics: the success rate, the time to
    escape (the episode's length if it never does), passes of the core over the top, the share of
    episodes that lost contact, and the largest |X| (m).

    Classical baselines: ``pd`` holds the core forward (the distance task's law, φ* = −1.6 rad)
    and stays in the well; ``pump`` (`fluidroll_env.control.pump`) leans the core towards the
    direction of motion until the reachable height passes ``climb_height``, then drives out.
    """

    name = "pit"
    showcase = "pump"
    episode_seconds = 10.0
    makes_terrain = True
    extra_observations = ("position_over_rim",) + GROUND_OBSERVATIONS
    extra_low = np.concatenate([[-10.0], GROUND_LOW]).astype(np.float32)
    extra_high = np.concatenate([[10.0], GROUND_HIGH]).astype(np.float32)
    variables = ("record_height", "escaped")
    terms = ("climb", "escape", "time", "lift_off", "control")
    metrics = terrain_metrics("time_to_escape", "time to escape", "passed the rim", episode_seconds) + (
        Metric("max_abs_position", "max |X|", "m", "largest distance from the bottom of the well reached",
               lambda tr: float(np.max(np.abs(tr["horizontal_position"])))),
    )

    def __init__(self, depth: float = 0.25, width: float = 0.4, rim: float = 1.0, side: int = 0,
                 escape_bonus: float = 1.0, time_cost: float = 0.1, ctrl_weight: float = 0.01, knot_spacing=0.05):
        for label, value in (("depth", depth), ("width", width), ("rim", rim), ("knot_spacing", knot_spacing)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"pit {label} must be a finite number > 0 (m), got {value!r}")
        if side not in (-1, 0, 1):
            raise ValueError(f"pit side must be -1, 0 (either) or +1, got {side!r}")
        self.depth, self.width, self.rim, self.side = float(depth), float(width), float(rim), int(side)
        self.escape_bonus, self.time_cost, self.ctrl_weight = float(escape_bonus), float(time_cost), float(ctrl_weight)
        reach = max(4.0 * self.width, 1.5 * self.rim)
        x = np.linspace(-reach, reach, 2 * int(math.ceil(reach / knot_spacing)) + 1)
        self.terrain = Terrain.profile(x, -self.depth * np.exp(-x * x / (2.0 * self.width**2)))
        self.climb_height = float(self.terrain.height(self.rim))

    def episode_terrain(self, rng):
        return self.terrain

    def sample(self, rng, robots, row):
        x = robots.horizontal_position[row]
        start = float(self.terrain.height(x)) + robots.climb_gain[row] * robots.speed[row] ** 2
        return np.array([start, 0.0])

    def escaped(self, robots) -> np.ndarray:
        """(N,) bool: the carrier is past the rim (on the named side)."""
        x = robots.horizontal_position
        if self.side == 0:
            return np.abs(x) >= self.rim
        return self.side * x >= self.rim

    def observation_extras(self, robots):
        return np.column_stack([robots.horizontal_position / self.rim, ground_observation(robots)])

    def step(self, robots, action):
        record = robots.task_state[:, 0].copy()
        new_record = np.maximum(record, reachable_height(robots))
        out = self.escaped(robots)
        lift_off = robots.lost_contact
        robots.task_state[:, 0] = new_record
        robots.task_state[:, 1] = out
        terms = {
            "climb": (new_record - record) / self.depth,
            "escape": np.where(out, self.escape_bonus, 0.0),
            "time": np.full(robots.num_robots, -self.time_cost * robots.dt),
            "lift_off": np.where(lift_off, -self.escape_bonus, 0.0),
            "control": control_cost(robots, action, self.ctrl_weight * robots.dt),
        }
        return terms, out | lift_off

    def info(self, robots):
        escaped = robots.task_state[:, 1] > 0.5
        n = robots.num_robots
        return {"escaped": escaped, "success": escaped.copy(), "climb_height": np.full(n, self.climb_height),
                "goal_side": np.full(n, self.side), "reachable_height": reachable_height(robots)}

    def __repr__(self) -> str:
        return f"PitTask(depth={self.depth}, width={self.width}, rim={self.rim}, side={self.side})"
