"""What every task is made of: the `Task` base class, the `Robots` it sees, and `Metric`.

A task adds observation entries, defines named reward terms, decides termination, draws
its per-episode variables (targets), names the figures of merit a benchmark reports for
it, and carries the outer loop of its classical baseline (the angle at which the `pd`
controller holds the core). A terrain task also makes the ground (`Task.episode_terrain`)
and says where on it an episode starts. It never touches the physics: every task runs on
the same simulator and environment classes, and sees the robots only through `Robots`.
All methods work on the whole batch (arrays with one row per robot).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from ...physics.dynamics import HORIZONTAL_POSITION
from ...physics.kernel_parameters import P_BODY_RADIUS, P_INERTIA_A, P_INERTIA_C, P_ROBOT_WEIGHT
from ...physics.observation import OBSERVATION_NAMES, THETA_DOT_SCALE
from ...physics.terrain import Terrain, path_profiles

__all__ = ["Task", "Robots", "Metric", "COMMON_METRICS", "ENERGY_METRICS", "control_cost", "carrier_speed",
           "BASE_OBSERVATIONS"]

BASE_OBSERVATIONS = len(OBSERVATION_NAMES)
"""Entries of the state observation that precede a task's own entries."""


class Robots:
    """What a task sees of a batch of robots: read-only arrays in physical units, and its own variables.

    ``x`` and ``prev_x`` are the carrier's position R θ now and before the last step (m, the
    distance rolled along the path), ``displacement`` the difference and ``speed`` R θ̇ (m/s,
    along the path); ``horizontal_position`` is X (m), the centre's horizontal position on the
    terrain, and `path` the terrain's shape around it; ``time`` (s); ``dt`` the control step
    (s); ``ctrl_cost_weight`` the env's torque-cost weight; ``task_state`` the task's own (N, k)
    variables, which the task may update in place.
    """

    __slots__ = ("_sim", "num_robots")

    def __init__(self, sim):
        self._sim = sim
        self.num_robots = sim.num_robots

    @property
    def x(self) -> np.ndarray:
        return self._sim.radius * self._sim.states[:, 0]

    @property
    def prev_x(self) -> np.ndarray:
        return self._sim.radius * self._sim.prev_theta

    @property
    def displacement(self) -> np.ndarray:
        """R (θ − θ before the last step): the carrier's forward displacement in the last step (m)."""
        return self._sim.radius * (self._sim.states[:, 0] - self._sim.prev_theta)

    @property
    def speed(self) -> np.ndarray:
        return self._sim.radius * self._sim.states[:, 1]

    @property
    def horizontal_position(self) -> np.ndarray:
        """X (m), the carrier centre's horizontal position (docs/model.md §11)."""
        return self._sim.states[:, HORIZONTAL_POSITION]

    @property
    def radius(self) -> np.ndarray:
        """R (m) of each robot."""
        return self._sim.radius

    @property
    def lost_contact(self) -> np.ndarray:
        """(N,) bool: the last step was refused because the carrier would have left the ground."""
        return self._sim.lost_contact

    @property
    def climb_gain(self) -> np.ndarray:
        """(N,) m per (m/s)²: the height each robot coasts up per (m/s)² of speed along the path.

        ½ (M_b + I_b/R² + m_c) over (M_b + m') g: the kinetic energy of carrier and core (the
        core at rest in the pipe) over the weight that climbing lifts (docs/model.md §11).
        """
        p = self._sim.param_matrix
        mass = (p[:, P_INERTIA_C] - p[:, P_INERTIA_A]) / p[:, P_BODY_RADIUS] ** 2
        return 0.5 * mass / p[:, P_ROBOT_WEIGHT]

    def path(self, offsets) -> np.ndarray:
        """(N, k, 3): (h, h', h'') of each robot's terrain at X + ``offsets`` (k,) (m), see `Terrain.shape`."""
        offsets = np.asarray(offsets, dtype=np.float64).reshape(1, -1)
        return path_profiles(self._sim.terrain_rows, self.horizontal_position[:, None] + offsets)

    @property
    def time(self) -> np.ndarray:
        return self._sim.time

    @property
    def dt(self) -> float:
        return self._sim.settings.dt

    @property
    def ctrl_cost_weight(self) -> float:
        return self._sim.settings.ctrl_cost_weight

    @property
    def task_state(self) -> np.ndarray:
        return self._sim.task_state


@dataclass(frozen=True)
class Metric:
    """A named per-episode figure of merit: ``compute(trajectory)`` → float, in ``unit``.

    ``trajectory`` maps info keys to arrays over the episode's control instants (reset
    included; see `fluidroll_env.control.rollout.Trajectory`) and has ``rewards``.
    """

    key: str
    label: str
    unit: str
    description: str
    compute: Callable

    def info(self) -> dict:
        return {"label": self.label, "unit": self.unit, "description": self.description}


def _mean_abs_torque_mNm(tr) -> float:
    return float(np.mean(np.abs(tr["motor_torque"][1:]))) * 1e3 if len(tr.rewards) else 0.0


COMMON_METRICS = (
    Metric("return", "return", "", "sum of the episode's rewards", lambda tr: tr.episode_return),
    Metric("mean_abs_torque_mNm", "mean |T_m|", "mN·m", "mean over the steps of the absolute motor torque",
           _mean_abs_torque_mNm),
)
"""Metrics of every task."""


def _electrical_energy(tr) -> float:
    return float(np.sum(tr["motor_electrical_energy"][1:]))


def _energy_per_metre(tr) -> float:
    distance = float(tr["x"][-1] - tr["x"][0])
    return _electrical_energy(tr) / distance if distance > 0 else float("nan")


ENERGY_METRICS = (
    Metric("electrical_energy_J", "electrical energy", "J", "the DC motor's electrical energy over the episode",
           _electrical_energy),
    Metric("energy_per_metre_J_per_m", "energy per metre", "J/m",
           "the DC motor's electrical energy over the forward distance rolled (none if it did not roll forward)",
           _energy_per_metre),
)
"""Metrics of an env with the DC motor (``motor="dc"``), whose info reports the motor's energy."""


def control_cost(robots: Robots, action: np.ndarray, weight: float) -> np.ndarray:
    """(N,) −weight · a²."""
    if weight == 0.0:
        return np.zeros(robots.num_robots)
    return -weight * action * action


class Task:
    """Base class of a task. Subclasses set the class attributes and override the methods.

    Attributes:
        name: short name of the task (its key in the task registry).
        episode_seconds: the episode length the task is registered with (s).
        extra_observations: names of the observation entries the task appends.
        extra_low, extra_high: their bounds.
        variables: names of the per-episode task variables (columns of ``robots.task_state``).
        terms: names of the reward terms `step` returns.
        metrics: the task's figures of merit, reported by the benchmark after `COMMON_METRICS`.
        showcase: the controller spec that shows the task off in pictures (its best classical law).
        baseline_gains: the gains of the outer loop of the classical baseline (`lean_target`),
            with their defaults; the `pd` controller's options of the same names override them.
        inner_gains: the inner loop's K_p (``kp_mNm``, mN·m/rad) and K_d (``kd_mNm``, mN·m·s/rad)
            of `pd` for this task, by the state it reads (``"state"``, ``"estimator"``, ``"raw"``),
            where they differ from pd's defaults (4 and 0.1); pd's kp and kd options override them.
        makes_terrain: the task makes its own terrain (`episode_terrain`) and refuses the env's
            ``terrain`` setting.
        return_unit: the unit of an episode's return with the task's default weights ('' where the
            reward is a score with no unit).
    """

    name = "task"
    episode_seconds = 4.0
    extra_observations: tuple[str, ...] = ()
    extra_low = np.zeros(0, dtype=np.float32)
    extra_high = np.zeros(0, dtype=np.float32)
    variables: tuple[str, ...] = ()
    terms: tuple[str, ...] = ()
    metrics: tuple[Metric, ...] = ()
    showcase = "pd"
    baseline_gains: Mapping[str, float] = {"target": -1.6}
    inner_gains: Mapping[str, Mapping[str, float]] = {}
    makes_terrain = False
    return_unit = ""

    def episode_terrain(self, rng: np.random.Generator) -> Terrain:
        """The terrain of a new episode, drawn from ``rng`` if it varies (only tasks with ``makes_terrain``).

        Other tasks run on the env's ``terrain`` setting (flat by default) and never call this.
        """
        raise NotImplementedError

    def start_position(self, terrain: Terrain) -> float:
        """X (m) at which an episode on ``terrain`` starts; 0 unless the task says otherwise."""
        return 0.0

    def sample(self, rng: np.random.Generator, robots: Robots, row: int) -> np.ndarray:
        """Draw the task variables of a new episode for robot ``row`` from ``rng``."""
        return np.zeros(len(self.variables))

    def observation_extras(self, robots: Robots) -> np.ndarray:
        """(N, len(extra_observations)) task entries of the observation, already scaled."""
        return np.zeros((robots.num_robots, 0))

    def step(self, robots: Robots, action: np.ndarray):
        """Score the step just taken (and update the task variables).

        Returns ``(terms, terminated)``: a dict of named (N,) reward terms, whose sum is the
        reward, and an (N,) bool array (the task is over; not a time limit).
        """
        raise NotImplementedError

    def info(self, robots: Robots) -> dict:
        """Task quantities reported in ``info``, each an (N,) array."""
        return {}

    def lean_target(self, obs: np.ndarray, radius: float, gains: Mapping[str, float]) -> np.ndarray:
        """The core angle φ* (rad) at which the classical baseline holds the core, for (N, obs_dim) observations.

        By default the constant ``gains["target"]`` (−1.6 rad: the core about 92° ahead of the
        bottom of the pipe, where it rolls the carrier forward hardest without tipping over).
        ``radius`` is the carrier's R (m).
        """
        return np.full(obs.shape[0], gains["target"])

    def extra(self, obs: np.ndarray, name: str) -> np.ndarray:
        """The task's observation entry ``name`` (still scaled) of (N, obs_dim) observations."""
        return obs[:, BASE_OBSERVATIONS + self.extra_observations.index(name)]

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"


def carrier_speed(obs: np.ndarray, radius: float) -> np.ndarray:
    """(N,) the carrier's speed R θ̇ (m/s) read from the state observation."""
    return obs[:, 2] * THETA_DOT_SCALE * radius
