"""What the terrain tasks share: the ground's observation entries, the robot's energy as a height, metrics.

The pit and hill tasks append to the state observation what a robot can see of the ground
around it (`GROUND_OBSERVATIONS`): the slope and curvature under it and the height of the
centre path at a few distances ahead and behind, relative to its own. `reachable_height`
turns the robot's speed into the height it could coast up to, the quantity an
energy-pumping law watches and the pit's shaping reward follows.
"""

from __future__ import annotations

import numpy as np

from .base import Metric, Robots

__all__ = [
    "GROUND_OBSERVATIONS", "GROUND_LOW", "GROUND_HIGH", "LOOK_OFFSETS", "HEIGHT_SCALE", "ground_observation",
    "reachable_height", "terrain_metrics",
]

LOOK_OFFSETS = (-1.0, -0.5, 0.5, 1.0, 2.0)
"""m: where (relative to X) the observation samples the centre path's height."""
HEIGHT_SCALE = 0.5
"""m per unit of the height entries."""
GROUND_OBSERVATIONS = ("sin_slope", "curvature_radius_ratio") + tuple(
    f"height_{'ahead' if d > 0 else 'behind'}_{abs(d):g}m" for d in LOOK_OFFSETS)
"""The ground's entries: sin α, R κ (the carrier's radius over the path's curvature radius, signed; −1 would be
a crest with no ground under it) and h(X + d) − h(X) ÷ 0.5 m for d in `LOOK_OFFSETS`."""
GROUND_LOW = np.array([-1.0, -1.0] + [-10.0] * len(LOOK_OFFSETS), dtype=np.float32)
GROUND_HIGH = np.array([1.0, 10.0] + [10.0] * len(LOOK_OFFSETS), dtype=np.float32)


def ground_observation(robots: Robots) -> np.ndarray:
    """(N, len(`GROUND_OBSERVATIONS`)) the ground entries of the observation, scaled."""
    shape = robots.path((0.0,) + LOOK_OFFSETS)
    h, dh, ddh = shape[:, 0, 0], shape[:, 0, 1], shape[:, 0, 2]
    norm = np.sqrt(1.0 + dh * dh)
    ahead = (shape[:, 1:, 0] - h[:, None]) / HEIGHT_SCALE
    return np.column_stack([dh / norm, robots.radius * ddh / norm**3, ahead])


def reachable_height(robots: Robots) -> np.ndarray:
    """(N,) h(X) + k v² (m): each robot's centre height plus the height its speed v could buy (`Robots.climb_gain`)."""
    height = robots.path((0.0,))[:, 0, 0]
    return height + robots.climb_gain * robots.speed**2


def terrain_metrics(time_key: str, time_label: str, goal: str, episode_seconds: float) -> tuple[Metric, ...]:
    """The metrics of a terrain task: success rate, time to success (named ``time_key``), top passes, lost contact.

    ``goal`` says in words what success is (e.g. "passed the rim"). An episode that never
    succeeds counts at the task's episode length ``episode_seconds`` (s), or at its own end if
    that came later, so that failing fast (leaving the ground) never looks quick.
    """

    def time_to_success(tr) -> float:
        success = np.asarray(tr["success"], dtype=bool)
        if success.any():
            return float(tr["time"][np.argmax(success)])
        return max(float(tr["time"][-1]), episode_seconds)

    return (
        Metric("success", "success rate", "", f"1 if the carrier {goal}, else 0", lambda tr: float(tr["success"][-1])),
        Metric(time_key, time_label, "s",
               f"time at which the carrier {goal} ({episode_seconds:g} s, the episode's length, if it never did)",
               time_to_success),
        Metric("circulations", "circulations", "passes", "passes of the core over the top of the pipe",
               lambda tr: float(tr["circulations"][-1] - tr["circulations"][0])),
        Metric("lost_contact", "lost contact", "",
               "1 if the episode ended because the carrier would have left the ground, else 0",
               lambda tr: float(tr["lost_contact"][-1])),
    )
