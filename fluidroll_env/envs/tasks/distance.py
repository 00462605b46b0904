"""The distance task (``FluidRoll-v0``): roll as far as possible in the main direction in 4 s."""

from __future__ import annotations

import math

import numpy as np

from .base import Metric, Task, control_cost

__all__ = ["DistanceTask", "wrap_angle"]


def wrap_angle(angle):
    """Angles wrapped to [−π, π) (rad)."""
    return (np.asarray(angle) + math.pi) % (2.0 * math.pi) - math.pi


class DistanceTask(Task):
    """Roll as far as possible in the main direction in 4 s (the paper's question).

    Reward terms: ``distance`` = R Δθ, the carrier's forward displacement during the
    step (m); ``control`` = −``ctrl_cost_weight`` · a² · dt, the torque cost. The return of
    an episode is the distance rolled when the weight is 0 (the default). Never terminates.

    Metrics: the distance rolled (m), the passes of the core over the top, the largest |φ|.
    Classical baseline: hold the core at φ* = ``target`` (−1.6 rad), in front of the carrier.
    """

    name = "distance"
    episode_seconds = 4.0
    return_unit = "m"  # the distance rolled, with the default control weight of 0
    terms = ("distance", "control")
    metrics = (
        Metric("distance_m", "distance", "m", "forward displacement x(T) − x(0) = R (θ(T) − θ(0))",
               lambda tr: float(tr["x"][-1] - tr["x"][0])),
        Metric("circulations", "circulations", "passes", "passes of the core over the top of the pipe",
               lambda tr: float(tr["circulations"][-1] - tr["circulations"][0])),
        Metric("max_abs_phi_rad", "max |φ|", "rad", "largest |φ| of the core's absolute angle wrapped to [−π, π]",
               lambda tr: float(np.max(np.abs(wrap_angle(tr["theta"] + tr["gamma"]))))),
    )

    def step(self, robots, action):
        weight = robots.ctrl_cost_weight
        terms = {
            "distance": robots.displacement,
            "control": control_cost(robots, action, weight * robots.dt if weight else 0.0),
        }
        return terms, np.zeros(robots.num_robots, dtype=bool)
