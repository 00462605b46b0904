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

__all__ = ["Recording", "record_episode", "CONTROLLER_COLORS", "controller_color", "file_stem", "DRAWN_KEYS",
           "END_REASONS"]

CONTROLLER_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
                     "#bcbd22", "#17becf")
"""Controller i's colour (cycling), the same as in the benchmark's figures (matplotlib's tab10)."""


DRAWN_KEYS = ("x", "theta", "gamma", "motor_torque", "circulations")
"""The traces every drawing reads (and, on a terrain, ``horizontal_position`` too)."""

END_REASONS = (("escaped", "escaped the pit"), ("success", "reached its goal"), ("lost_contact", "lost contact"),
               ("numerical_error", "numerical error"))
"""The info flags that end an episode early, in the order they are named, and how a picture names them."""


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
        self.check()

    def check(self) -> None:
        """Raise ``ValueError`` naming the controller, trace and frame of the first value that cannot be drawn.

        Every trajectory needs the traces of `DRAWN_KEYS` (and ``horizontal_position`` on a terrain),
        all of one length of at least 1, with finite values only.
        """
        if not (isinstance(self.dt, (int, float)) and math.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"recording: the control step dt must be a positive number of seconds, got {self.dt!r}")
        keys = DRAWN_KEYS + (() if self.terrain is None or self.terrain.is_flat else ("horizontal_position",))
        for name, tr in zip(self.names, self.trajectories):
            lengths = set()
            for key in keys:
                try:
                    values = np.asarray(tr[key], dtype=float)
                except KeyError:
                    raise ValueError(f"recording of {name!r}: no {key!r} trace (it has "
                                     f"{', '.join(sorted(tr.traces)) or 'none'})") from None
                except (TypeError, ValueError) as exc:
                    raise ValueError(f"recording of {name!r}: the {key!r} trace is not numbers ({exc})") from None
                bad = np.flatnonzero(~np.isfinite(values))
                if bad.size:
                    j = int(bad[0])
                    raise ValueError(f"recording of {name!r}: {key}[{j}] (t = {j * self.dt:.2f} s) is {values[j]}, "
                                     f"not a finite number ({bad.size} such values)")
                lengths.add(values.shape)
            if len(lengths) != 1 or len(next(iter(lengths))) != 1 or next(iter(lengths))[0] < 1:
                raise ValueError(f"recording of {name!r}: the traces {', '.join(keys)} need one value per control "
                                 f"instant, all of one length, got shapes {sorted(lengths)}")

    def end(self, i: int) -> tuple[int, str] | None:
        """Where controller ``i``'s episode ended early: ``(its last frame, why)``, or None if it ran to the end.

        An episode ended early if it is shorter than the recording, or if its last instant carries
        one of the flags of `END_REASONS` (escaped, success, lost contact, numerical error).
        """
        tr = self.trajectories[i]
        last = len(tr["x"]) - 1
        for key, reason in END_REASONS:
            if key in tr.traces and float(tr[key][last]) > 0.5:
                return last, reason
        return (last, "episode ended") if last < self.num_frames - 1 else None

    @property
    def num_frames(self) -> int:
        """Control instants of the longest trajectory (an episode that ended early holds its last frame)."""
        return max(len(tr["x"]) for tr in self.trajectories)

    def frame_index(self, i: int, frame: int) -> int:
        """The row of trajectory ``i`` shown at ``frame`` (its last row once it has ended)."""
        return min(frame, len(self.trajectories[i]["x"]) - 1)

    def view(self, i: int, frame: int) -> RobotView:
        """Controller ``i``'s robot at ``frame``: from its end on (`end`), frozen at its last instant and marked,
        its motor off after it."""
        tr, j, p = self.trajectories[i], self.frame_index(i, frame), self.params
        end = self.end(i)
        ended = f"ended at {end[0] * self.dt:.2f} s: {end[1]}" if end is not None and frame >= end[0] else ""
        return RobotView(theta=float(tr["theta"][j]), phi=float(tr["theta"][j] + tr["gamma"][j]),
                         motor_torque=0.0 if end is not None and frame > end[0] else float(tr["motor_torque"][j]),
                         time=float(j * self.dt), x=float(tr["x"][j]),
                         circulations=int(tr["circulations"][j]), max_torque=self.max_torque,
                         body_radius=p.body_radius, pipe_radius=p.pipe_radius, core_diameter=p.core_diameter,
                         terrain=self.terrain, horizontal_position=float(tr["horizontal_position"][j])
                         if "horizontal_position" in tr.traces else float(tr["x"][j]), ended=ended)

    def track_range(self) -> tuple[float, float]:
        """The race track's ends (m): from the farthest back any robot gets (0 at most) to the farthest forward
        (0.5 at least), both rounded out to 0.5 m."""
        back = min(float(np.min(tr["x"])) for tr in self.trajectories)
        farthest = max(float(np.max(tr["x"])) for tr in self.trajectories)
        return min(0.0, math.floor(back / 0.5) * 0.5), max(0.5, math.ceil(farthest / 0.5) * 0.5)

    def track_length(self) -> float:
        """The race track's forward end (m): the farthest any robot gets, rounded up to 0.5 m."""
        return self.track_range()[1]

    def lanes(self, frame: int) -> list[Lane]:
        """Every controller's race lane at ``frame``: its label, colour and everyone's position."""
        positions = tuple(float(tr["x"][self.frame_index(i, frame)]) for i, tr in enumerate(self.trajectories))
        start, end = self.track_range()
        return [Lane(name, controller_color(i), positions, i, end, start) for i, name in enumerate(self.names)]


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
