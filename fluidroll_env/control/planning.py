"""Planning on the model itself: batched rollouts from an episode's exact start, and the best constant torque.

Every helper here steps clones of the env's own `FluidRollCore` (same physics, task, control
step and integrator) from `Snapshot`s of its state, so that a plan computed on them plays
back identically in the env. ``const:best`` (`BestConstantTorque`) is the first user: the
constant torque that rolls farthest on the very episodes being evaluated.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..envs.core import FluidRollCore
from ..envs.registry import episode_steps
from ..physics.simulator import Snapshot
from .base import ConstantTorque, Controller

__all__ = [
    "core_of", "episode_starts", "episode_horizon", "horizon_from", "as_float32_actions", "rollout_returns",
    "closed_loop_actions", "ConstantScan", "best_constant_torque", "best_constant_torque_from", "BestConstantTorque",
]


def core_of(env) -> FluidRollCore:
    """The `FluidRollCore` behind a FluidRoll env (through its wrappers); ``ValueError`` for another env."""
    core = getattr(env.unwrapped, "core", None)
    if not isinstance(core, FluidRollCore):
        raise ValueError(f"{env.unwrapped!r} is not a FluidRoll environment (no batched core to plan on)")
    return core


def episode_starts(env, seeds) -> Snapshot:
    """The start state of every episode ``env.reset(seed=s)``, ``s`` in ``seeds`` (one row each)."""
    rows = []
    for s in seeds:
        env.reset(seed=int(s))
        rows.append(core_of(env).snapshot([0]))
    return Snapshot.concatenate(rows)


def horizon_from(env, start: Snapshot) -> int:
    """Steps of an episode that begins at ``start`` (its clock): the env's time limit minus elapsed steps."""
    core = core_of(env)
    dt = core.settings.dt
    spec = getattr(env, "spec", None)
    total = getattr(spec, "max_episode_steps", None) or episode_steps(core.task, dt)
    return max(int(total) - int(round(float(start.time[0]) / dt)), 0)


def episode_horizon(env) -> int:
    """Control steps left in the current episode of ``env`` (its time limit, else the task's length)."""
    return horizon_from(env, core_of(env).snapshot([0]))


def as_float32_actions(actions) -> np.ndarray:
    """Actions rounded to float32 and clipped to [-1, 1], as float64: what the env applies to a float32 action."""
    return np.clip(np.asarray(actions, dtype=np.float32), -1.0, 1.0).astype(np.float64)


def rollout_returns(env, start: Snapshot, actions: np.ndarray, horizon: int,
                    core: FluidRollCore | None = None) -> np.ndarray:
    """Returns of open-loop action sequences from ``start``, all stepped together.

    Args:
        env: the FluidRoll env whose physics and task to use.
        start: start states, one row per sequence or a single row for all.
        actions: (P, horizon) actions per step, or (P,) constant actions, in [-1, 1].
        horizon: number of control steps.
        core: a clone of P robots to reuse (else one is made).

    Returns:
        (P,) sums of rewards until termination; −inf for a sequence whose integration failed.
    """
    actions = np.asarray(actions, dtype=np.float64)
    p = actions.shape[0]
    core = core_of(env).clone(p) if core is None else core
    core.restore(start)
    total = np.zeros(p)
    alive = np.ones(p, dtype=bool)
    for k in range(horizon):
        rewards, terminated, _, failed = core.step(actions if actions.ndim == 1 else actions[:, k])
        total += np.where(alive, rewards, 0.0)
        if failed.any():
            total[failed & alive] = -np.inf
            alive &= ~failed
        alive &= ~np.asarray(terminated, dtype=bool)
        if not alive.any():
            break
    total[~np.isfinite(total)] = -np.inf
    return total


def closed_loop_actions(env, controller: Controller, start: Snapshot, horizon: int) -> tuple[np.ndarray, float]:
    """Run ``controller`` from ``start`` (one row) on a clone of the env's core, with full knowledge.

    The controller is fed the state observation (`FluidRollCore.state_observations`), even
    where the env observes its sensors: this is planning on the model, not acting on the
    robot. Returns the (horizon,) actions it applied (float32 values) and the return. The env
    itself is not touched, and the actions replayed in the env give the same return.
    """
    core = core_of(env).clone(1)
    core.restore(start)
    controller.reset(env)
    actions = np.zeros(horizon)
    total = 0.0
    for k in range(horizon):
        info = core.info(0)
        a = as_float32_actions(np.asarray(controller.act(core.state_observations()[0], info)).reshape(1))
        actions[k] = a[0]
        rewards, terminated, _, failed = core.step(a)
        if failed[0]:
            return actions, -math.inf
        total += float(rewards[0])
        if terminated[0]:
            break
    return actions, total


# -- const:best -----------------------------------------------------------------------------------


@dataclass
class ConstantScan:
    """Result of `best_constant_torque`: the best torque (N·m), its mean return, and every torque tried."""

    torque: float
    mean_return: float
    torques: np.ndarray = field(repr=False)
    mean_returns: np.ndarray = field(repr=False)
    seconds: float = 0.0


def best_constant_torque(env, seeds, **scan_options) -> ConstantScan:
    """The constant motor torque with the largest mean return over the episodes ``seeds``.

    The scan of `best_constant_torque_from` over the start states of ``env.reset(seed=s)``.
    """
    return best_constant_torque_from(env, episode_starts(env, seeds), **scan_options)


def best_constant_torque_from(env, starts: Snapshot, *, coarse_points: int = 81, refine_points: int = 21,
                              levels: int = 5, beam: int = 3, low: float | None = None,
                              high: float | None = None) -> ConstantScan:
    """The constant motor torque with the largest mean return over the episodes starting at ``starts``.

    A grid of ``coarse_points`` torques over [low, high] (default [0, max_torque]) is refined
    ``levels`` times: around each of the ``beam`` best torques so far a grid of
    ``refine_points`` spans ± one previous spacing, so the spacing shrinks about tenfold per
    level (from 5 µN·m to 0.5 nN·m by default). The mean return rises with the torque up to
    each episode's critical torque and drops just above it (the core starts to circulate), so
    the best constant lies just below one of those jumps; the beam keeps several candidate
    jumps in play. All torques × episodes of a level are stepped in one batch. Torques are
    rounded as the env rounds a float32 action, so `ConstantTorque` reproduces each value.
    """
    t0 = time.perf_counter()
    max_torque = core_of(env).settings.max_torque
    low = 0.0 if low is None else float(low)
    high = max_torque if high is None else float(high)
    if not (-max_torque <= low < high <= max_torque):
        raise ValueError(f"scan range [{low}, {high}] N·m must lie within ±max_torque = {max_torque} N·m")
    n_ep = len(starts)
    horizon = horizon_from(env, starts)
    tried: dict[float, float] = {}

    def evaluate(torques):
        actions = np.unique(as_float32_actions(np.asarray(torques) / max_torque))
        actions = np.array([a for a in actions if float(a * max_torque) not in tried])
        if actions.size:
            rows = np.tile(np.arange(n_ep), actions.size)
            returns = rollout_returns(env, starts.take(rows), np.repeat(actions, n_ep), horizon)
            for a, r in zip(actions, returns.reshape(actions.size, n_ep).mean(axis=1)):
                tried[float(a * max_torque)] = float(r)

    grid = np.linspace(low, high, coarse_points)
    evaluate(grid)
    spacing = (high - low) / max(coarse_points - 1, 1)
    for _ in range(levels):
        ranked = sorted(tried, key=lambda t: (-tried[t], t))[:beam]
        points = [np.linspace(max(low, c - spacing), min(high, c + spacing), refine_points) for c in ranked]
        evaluate(np.concatenate(points))
        spacing *= 2.0 / max(refine_points - 1, 1)
    best = max(tried, key=lambda t: (tried[t], -abs(t)))
    torques = np.array(sorted(tried))
    return ConstantScan(best, tried[best], torques, np.array([tried[t] for t in torques]),
                        time.perf_counter() - t0)


class BestConstantTorque(ConstantTorque):
    """``const:best``: the constant torque that rolls farthest on the episodes being evaluated.

    `prepare(env, seeds)` finds it with `best_constant_torque` (mean return over exactly those
    seeded episodes); afterwards it is a `ConstantTorque`. In the default model the mean return
    jumps down just above the critical torque (≈ 0.2487 mN·m from rest, slightly different for
    each noisy start), so the torque found lies just below the lowest such jump that pays.
    """

    def __init__(self, **scan_options):
        Controller.__init__(self)
        self.torque = None
        self.scan: ConstantScan | None = None
        self.scan_options = scan_options
        self.name = "const:best"

    def prepare(self, env, seeds) -> None:
        self.scan = best_constant_torque(env, seeds, **self.scan_options)
        self.torque = self.scan.torque

    def reset(self, env) -> None:
        if self.torque is None:
            raise RuntimeError("const:best must be prepared on the episodes first: call prepare(env, seeds)")
        super().reset(env)

    def details(self) -> dict:
        if self.scan is None:
            return {}
        return {"torque_mNm": self.torque * 1e3, "scan_mean_return": self.scan.mean_return,
                "scan_evaluations": int(self.scan.torques.size), "scan_seconds": self.scan.seconds}
