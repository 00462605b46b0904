"""Tasks: what the robot is asked to do, as small objects over the batched simulator.

A task adds observation entries, defines named reward terms, decides
termination and draws its per-episode variables (targets). It never touches
the physics: every task runs on the same simulator and environment classes.
All methods work on the whole batch (arrays with one row per robot).

=============  =====================  =========  ===============================================
task           id                     episode    goal
=============  =====================  =========  ===============================================
``distance``   ``FluidRoll-v0``       4 s        roll as far as possible (the paper's question)
``speed``      ``FluidRollSpeed-v0``  10 s       hold a target speed that changes once
``goal``       ``FluidRollGoal-v0``   10 s       roll to a target 2–10 m away and stop there
=============  =====================  =========  ===============================================
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .dynamics import THETA, THETA_DOT

if TYPE_CHECKING:
    from .simulator import FluidRollSimulator

__all__ = ["Task", "DistanceTask", "SpeedTask", "GoalTask", "TASKS", "make_task"]


class Task:
    """Base class of a task. Subclasses set the class attributes and override the methods.

    Attributes:
        name: short name of the task.
        episode_seconds: the episode length the task is registered with (s).
        extra_observations: names of the observation entries the task appends.
        extra_low, extra_high: their bounds.
        variables: names of the per-episode task variables (columns of ``sim.task_state``).
        terms: names of the reward terms `step` returns.
    """

    name = "task"
    episode_seconds = 4.0
    extra_observations: tuple[str, ...] = ()
    extra_low = np.zeros(0, dtype=np.float32)
    extra_high = np.zeros(0, dtype=np.float32)
    variables: tuple[str, ...] = ()
    terms: tuple[str, ...] = ()

    def sample(self, rng: np.random.Generator, sim: FluidRollSimulator, row: int) -> np.ndarray:
        """Draw the task variables of a new episode for robot ``row`` from ``rng``."""
        return np.zeros(len(self.variables))

    def observation_extras(self, sim: FluidRollSimulator) -> np.ndarray:
        """(N, len(extra_observations)) task entries of the observation, already scaled."""
        return np.zeros((sim.num_robots, 0))

    def step(self, sim: FluidRollSimulator, prev_theta: np.ndarray, action: np.ndarray):
        """Score the step just taken (and update the task variables).

        Returns ``(terms, terminated)``: a dict of named (N,) reward terms, whose sum is the
        reward, and an (N,) bool array (the task is over; not a time limit).
        """
        raise NotImplementedError

    def info(self, sim: FluidRollSimulator) -> dict:
        """Task quantities reported in ``info``, each an (N,) array."""
        return {}

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"


def _speed(sim) -> np.ndarray:
    """(N,) forward speed of the carrier, R θ̇ (m/s)."""
    return sim.radius * sim.states[:, THETA_DOT]


def _control_cost(sim, action, weight) -> np.ndarray:
    """(N,) −weight · a²."""
    if weight == 0.0:
        return np.zeros(sim.num_robots)
    return -weight * action * action


class DistanceTask(Task):
    """Roll as far as possible in the main direction in 4 s (the paper's question).

    Reward terms: ``distance`` = R Δθ, the carrier's forward displacement during the
    step (m); ``control`` = −``ctrl_cost_weight`` · a² · dt, the torque cost. The return of
    an episode is the distance rolled when the weight is 0 (the default). Never terminates.
    """

    name = "distance"
    episode_seconds = 4.0
    terms = ("distance", "control")

    def step(self, sim, prev_theta, action):
        terms = {
            "distance": sim.radius * (sim.states[:, THETA] - prev_theta),
            "control": _control_cost(sim, action, sim.ctrl_cost_weight * sim.dt),
        }
        return terms, np.zeros(sim.num_robots, dtype=bool)


SPEED_SCALE = 1.0  # m/s per unit of the speed observations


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
    """

    name = "speed"
    episode_seconds = 10.0
    extra_observations = ("target_speed", "speed_error")
    extra_low = np.array([-10.0, -10.0], dtype=np.float32)
    extra_high = np.array([10.0, 10.0], dtype=np.float32)
    variables = ("first_target", "second_target", "switch_time")
    terms = ("tracking", "control")

    def __init__(self, speed_range=(0.3, 1.5), switch_range=(3.0, 7.0), tolerance=1.5, ctrl_weight=0.001):
        self.speed_range = tuple(float(v) for v in speed_range)
        self.switch_range = tuple(float(v) for v in switch_range)
        self.tolerance = float(tolerance)
        self.ctrl_weight = float(ctrl_weight)
        if not (self.speed_range[0] <= self.speed_range[1] and self.switch_range[0] <= self.switch_range[1]):
            raise ValueError(f"speed_range and switch_range must be (low, high), got {speed_range}, {switch_range}")
        if not self.tolerance > 0:
            raise ValueError(f"tolerance must be > 0, got {tolerance!r}")

    def sample(self, rng, sim, row):
        first, second = rng.uniform(*self.speed_range, size=2)
        return np.array([first, second, rng.uniform(*self.switch_range)])

    def target(self, sim) -> np.ndarray:
        """(N,) the target speed now (m/s)."""
        v = sim.task_state
        return np.where(sim.time < v[:, 2], v[:, 0], v[:, 1])

    def observation_extras(self, sim):
        target = self.target(sim)
        return np.stack([target / SPEED_SCALE, (target - _speed(sim)) / SPEED_SCALE], axis=1)

    def step(self, sim, prev_theta, action):
        error = _speed(sim) - self.target(sim)
        terms = {
            "tracking": 1.0 - np.minimum(error * error, self.tolerance**2) / self.tolerance**2,
            "control": _control_cost(sim, action, self.ctrl_weight),
        }
        return terms, np.zeros(sim.num_robots, dtype=bool)

    def info(self, sim):
        target = self.target(sim)
        speed = _speed(sim)
        return {"target_speed": target, "speed": speed, "speed_error": speed - target}

    def __repr__(self) -> str:
        return f"SpeedTask(speed_range={self.speed_range}, switch_range={self.switch_range})"


GOAL_SCALE = 5.0  # m per unit of the coarse goal observation
FINE_DISTANCE = 0.1  # m: scale of the fine goal observation tanh((x* − x) / 0.1 m)
FINE_SPEED = 0.1  # m/s: scale of the fine speed observation tanh(v / 0.1 m/s)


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
    ``success`` (the hold is complete).
    """

    name = "goal"
    episode_seconds = 10.0
    extra_observations = ("distance_to_goal", "distance_to_goal_fine", "speed_fine", "hold_fraction")
    extra_low = np.array([-10.0, -1.0, -1.0, 0.0], dtype=np.float32)
    extra_high = np.array([10.0, 1.0, 1.0, 1.0], dtype=np.float32)
    variables = ("goal", "hold_time")
    terms = ("progress", "distance", "speed", "settled", "bonus", "control")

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

    def sample(self, rng, sim, row):
        start = sim.radius[row] * sim.states[row, THETA]
        return np.array([start + rng.uniform(*self.goal_range), 0.0])

    def distance_to_goal(self, sim) -> np.ndarray:
        """(N,) signed distance x* − x (m)."""
        return sim.task_state[:, 0] - sim.radius * sim.states[:, THETA]

    def observation_extras(self, sim):
        error = self.distance_to_goal(sim)
        return np.stack(
            [
                error / GOAL_SCALE,
                np.tanh(error / FINE_DISTANCE),
                np.tanh(_speed(sim) / FINE_SPEED),
                sim.task_state[:, 1] / self.hold_seconds,
            ],
            axis=1,
        )

    def step(self, sim, prev_theta, action):
        error = self.distance_to_goal(sim)
        speed = _speed(sim)
        settled = (np.abs(error) < self.tolerance) & (np.abs(speed) < self.speed_tolerance)
        hold = np.where(settled, sim.task_state[:, 1] + sim.dt, 0.0)
        sim.task_state[:, 1] = hold
        done = hold >= self.hold_seconds - 1e-9
        previous = sim.task_state[:, 0] - sim.radius * prev_theta
        terms = {
            "progress": np.abs(previous) - np.abs(error),
            "distance": -self.distance_weight * np.abs(error) * sim.dt,
            "speed": -self.speed_weight * np.abs(speed) * np.exp(-np.abs(error) / 0.1) * sim.dt,
            "settled": np.where(settled, self.settle_reward * sim.dt, 0.0),
            "bonus": np.where(done, self.bonus, 0.0),
            "control": _control_cost(sim, action, self.ctrl_weight * sim.dt),
        }
        return terms, done

    def info(self, sim):
        hold = sim.task_state[:, 1].copy()
        return {
            "goal": sim.task_state[:, 0].copy(),
            "distance_to_goal": self.distance_to_goal(sim),
            "hold_time": hold,
            "success": hold >= self.hold_seconds - 1e-9,
        }

    def __repr__(self) -> str:
        return f"GoalTask(goal_range={self.goal_range}, tolerance={self.tolerance})"


TASKS = {"distance": DistanceTask, "speed": SpeedTask, "goal": GoalTask}


def make_task(task) -> Task:
    """A `Task` from a name (``"distance"``, ``"speed"``, ``"goal"``), a `Task`, or None (distance)."""
    if task is None:
        return DistanceTask()
    if isinstance(task, Task):
        return task
    if isinstance(task, str) and task in TASKS:
        return TASKS[task]()
    raise ValueError(f"task must be one of {sorted(TASKS)} or a Task instance, got {task!r}")
