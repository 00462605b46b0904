"""One episode of several controllers, kept for drawing: what the videos and the replay page show.

A `Recording` holds, for one seeded episode, every controller's `Trajectory` (the info entries
at every control instant, reset included), the robot's geometry and the env's torque scale.
`record_episode` makes one from controller specs; `evaluate(..., videos=True)` and
``evaluate.py --video`` / ``--html`` make one from the benchmark's plotted episode.

    >>> from fluidroll_env.studies.recording import record_episode
    >>> rec = record_episode("FluidRoll-v0", ["const:0.27", "pd"], seed=0)
    >>> rec.names, rec.num_frames
    (['const:0.27', 'pd'], 201)
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..control import make_controller
from ..control.rollout import Trajectory, run_episode
from ..envs.render import Lane, RobotView
from ..physics.params import FluidRollParams

__all__ = ["Recording", "record_episode", "CONTROLLER_COLORS", "controller_color", "file_stem"]

CONTROLLER_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
                     "#bcbd22", "#17becf")
"""Controller i's colour (cycling), the same as in the benchmark's figures (matplotlib's tab10)."""


def controller_color(i: int) -> tuple[int, int, int]:
    """Controller ``i``'s colour as an RGB tuple."""
    h = CONTROLLER_COLORS[i % len(CONTROLLER_COLORS)]
    return int(h[1:3], 16), int(h[3:5], 16), int(h[5:7], 16)


def file_stem(name: str) -> str:
    """A file name for a controller: ``"const:0.27"`` → ``"const-0.27"``, ``"agents/ppo-X.zip"`` → ``"ppo-X"``."""
    base = name.rstrip("/").rsplit("/", 1)[-1]
    base = base[:-4] if base.endswith(".zip") else base
    return re.sub(r"[^A-Za-z0-9._-]+", "-", base).strip("-.") or "controller"


@dataclass
class Recording:
    """One seeded episode of several controllers.

    Attributes:
        env_id: the env the episode ran on.
        seed: the episode's ``reset`` seed (None: unseeded).
        names: the controllers' names, one per trajectory.
        trajectories: their `Trajectory` (traces at every control instant, reset included).
        params: the env's nominal `FluidRollParams` (the geometry drawn).
        max_torque: the env's torque at action 1 (N·m), a full gauge.
        dt: the control step (s), one frame.
        terrain: the episode's `Terrain` (None: flat ground), drawn under every lane.
    """

    env_id: str
    seed: int | None
    names: list[str]
    trajectories: list[Trajectory]
    params: FluidRollParams
    max_torque: float
    dt: float
    terrain: object = None

    def __post_init__(self):
        if not self.trajectories or len(self.names) != len(self.trajectories):
            raise ValueError(f"a recording needs one name per trajectory and at least one, got {len(self.names)} "
                             f"names and {len(self.trajectories)} trajectories")

    @property
    def num_frames(self) -> int:
        """Control instants of the longest trajectory (an episode that ended early holds its last frame)."""
        return max(len(tr["time"]) for tr in self.trajectories)

    def frame_index(self, i: int, frame: int) -> int:
        """The row of trajectory ``i`` shown at ``frame`` (its last row once it has ended)."""
        return min(frame, len(self.trajectories[i]["time"]) - 1)

    def view(self, i: int, frame: int) -> RobotView:
        """Controller ``i``'s robot at ``frame``."""
        tr, j, p = self.trajectories[i], self.frame_index(i, frame), self.params
        return RobotView(theta=float(tr["theta"][j]), phi=float(tr["theta"][j] + tr["gamma"][j]),
                         motor_torque=float(tr["motor_torque"][j]), time=float(frame * self.dt), x=float(tr["x"][j]),
                         circulations=int(tr["circulations"][j]), max_torque=self.max_torque,
                         body_radius=p.body_radius, pipe_radius=p.pipe_radius, core_diameter=p.core_diameter,
                         terrain=self.terrain, horizontal_position=float(tr["horizontal_position"][j]))

    def track_length(self) -> float:
        """The race track's length (m): the farthest any robot gets, rounded up to 0.5 m."""
        farthest = max(float(np.max(tr["x"])) for tr in self.trajectories)
        return max(0.5, math.ceil(farthest / 0.5) * 0.5)

    def lanes(self, frame: int) -> list[Lane]:
        """Every controller's race lane at ``frame``: its label, colour and everyone's position."""
        positions = tuple(float(tr["x"][self.frame_index(i, frame)]) for i, tr in enumerate(self.trajectories))
        length = self.track_length()
        return [Lane(name, controller_color(i), positions, i, length) for i, name in enumerate(self.names)]


def record_episode(env_id: str = "FluidRoll-v0", controllers: Sequence[str] = ("const:0.27", "const:best", "pd"),
                   *, seed: int = 0, env_kwargs: dict | None = None, device: str = "cpu") -> Recording:
    """Run every controller spec (`make_controller`) on the episode ``env.reset(seed=seed)``.

    Controllers that tune themselves on their episodes (``const:best``) tune on this one
    episode only; `evaluate` tunes them on all its episodes and records the plotted one.

    Raises:
        ValueError: a bad spec or env keyword, before any episode runs.
    """
    import gymnasium as gym

    built = [make_controller(spec, seed=seed, device=device) for spec in controllers]
    if not built:
        raise ValueError("no controllers to record")
    env = gym.make(env_id, **dict(env_kwargs or {}))
    try:
        trajectories = []
        for controller in built:
            controller.prepare(env, [seed])
            trajectories.append(run_episode(env, controller, seed=seed))
        sim = env.unwrapped.core.sim  # the env is still in the recorded episode
        return Recording(env_id, seed, [c.name for c in built], trajectories, sim.params,
                         env.unwrapped.max_torque, env.unwrapped.dt, sim.row_terrains[0])
    finally:
        env.close()
