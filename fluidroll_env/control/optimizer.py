"""``optimal``: the best torque sequence found for each episode by optimising on the model itself."""

from __future__ import annotations

import math
import time
import zlib

import numpy as np

from ..physics.simulator import Snapshot
from ..util.progress import progress_bar
from .base import Controller
from .pd import PDController
from .planning import as_float32_actions, closed_loop_actions, core_of, episode_starts, horizon_from, rollout_returns

__all__ = ["TrajectoryOptimizer"]


def _setting_key(env) -> bytes:
    """Bytes that identify the physics, task, settings of ``env`` (what a plan depends on)."""
    core = core_of(env)
    return repr((core.sim.params, core.settings, repr(core.task))).encode()


def _interpolation_matrix(knots: int, horizon: int) -> np.ndarray:
    """(horizon, knots) weights of a piecewise-linear sequence through ``knots`` evenly spaced values."""
    if knots >= horizon:
        return np.eye(horizon)
    if knots < 2:
        return np.ones((horizon, 1))
    position = np.linspace(0.0, knots - 1.0, horizon)
    left = np.minimum(np.floor(position).astype(int), knots - 2)
    w = position - left
    m = np.zeros((horizon, knots))
    m[np.arange(horizon), left] = 1.0 - w
    m[np.arange(horizon), left + 1] = w
    return m


class TrajectoryOptimizer(Controller):
    """``optimal``: the best torque sequence found for each episode by optimising on the model itself.

    It plans the whole episode from the env's exact start state (in `prepare`, or at `reset`
    for an episode it was not prepared for), then plays the plan open loop. The plan is an
    estimate (from below) of the best any controller can do on that episode, the yardstick
    other controllers are divided by.

    Method: the cross-entropy method over residuals added to a warm start, in stages of
    increasing resolution. The warm start is the sequence of the `PDController` (run on a copy
    of the simulator), so the result is never worse than ``pd``. Stage i perturbs the best
    sequence so far by a piecewise-linear residual through ``knots[i]`` evenly spaced values
    (``knots`` ≥ horizon: every step free), drawn from a diagonal Gaussian of initial spread
    ``sigmas[i]`` (in action units); each of ``iterations`` rounds samples ``population``
    residuals (the first is the current mean), clips the actions to [-1, 1], rolls all of them
    out together in the batched simulator, and moves the mean and spread towards the best
    ``elite_fraction`` (smoothing ``smoothing``). The best sequence ever evaluated is kept.
    Candidates are rounded to float32, so the plan replays exactly in the env.

    The random numbers come from ``seed`` and the start state, so a plan depends only on the
    episode and the seed. `prepare` plans all the episodes of an evaluation in one batch (the
    kernel then uses every core); `reset` plans an episode it has not seen alone, with the same
    result. With the defaults (4 stages × 30 rounds × 256 candidates, 30 720 rollouts of the
    episode) that takes about 4–6 s per episode on two cores.

    How good it is, on seeds 0–19 of the default env: 7.941 m against ``pd``'s 7.873 m
    (+0.9 %). Doubling the population or the rounds, or adding a stage with every step free,
    adds under 0.01 %; a finite-difference gradient from its plans under 0.005 % (the optimum
    sits next to the cliff where the core tips over the top); searches from zero or from full
    torque, even with 8× the population, end 0.2–0.3 % lower than the ``pd`` warm start.

    Args:
        population: candidates per round.
        iterations: rounds per stage.
        knots: residual resolution of each stage (number of values over the episode).
        sigmas: initial spread of each stage (action units).
        elite_fraction: share of each round that moves the distribution.
        smoothing: weight of the new elite statistics in the update (0–1].
        seed: random seed.
        warm_start: the controller whose sequence seeds the search (``"pd"``, the default, is
            `PDController()`); None starts from zero torque.
        progress: show a progress bar over the rounds.
    """

    name = "optimal"

    def __init__(self, population: int = 256, iterations: int = 30, knots=(10, 20, 40, 100),
                 sigmas=(0.3, 0.15, 0.1, 0.05), elite_fraction: float = 0.1, smoothing: float = 0.7, seed: int = 0,
                 warm_start: Controller | None | str = "pd", progress: bool = False):
        super().__init__()
        knots, sigmas = tuple(int(k) for k in knots), tuple(float(s) for s in sigmas)
        if len(knots) != len(sigmas) or not knots:
            raise ValueError(f"optimal: knots {knots} and sigmas {sigmas} must be non-empty and of equal length")
        if population < 2 or iterations < 0 or min(knots) < 1 or min(sigmas) <= 0:
            raise ValueError("optimal: population must be ≥ 2, iterations ≥ 0, knots ≥ 1 and sigmas > 0")
        if not (0 < elite_fraction <= 1 and 0 < smoothing <= 1):
            raise ValueError("optimal: elite_fraction and smoothing must lie in (0, 1]")
        self.population = int(population)
        self.iterations = int(iterations)
        self.knots = knots
        self.sigmas = sigmas
        self.elite_fraction = float(elite_fraction)
        self.smoothing = float(smoothing)
        self.seed = int(seed)
        self.warm_start = PDController() if warm_start == "pd" else warm_start
        self.progress = progress
        self.plan = np.zeros(0)
        self.plan_return = math.nan
        self.warm_start_return = math.nan
        self.history: list[dict] = []
        self._plans: dict[bytes, tuple] = {}
        self._k = 0

    def prepare(self, env, seeds) -> None:
        """Plan every episode ``env.reset(seed=s)``, ``s`` in ``seeds``, in one batch (uses all cores)."""
        starts = episode_starts(env, seeds)
        t0 = time.perf_counter()
        plans = self.optimize_batch(env, starts)
        seconds = (time.perf_counter() - t0) / max(len(starts), 1)
        for j, plan in enumerate(plans):
            self._plans[_setting_key(env) + starts.key(j)] = (*plan, seconds)

    def reset(self, env) -> None:
        super().reset(env)
        start = core_of(env).snapshot([0])
        key = _setting_key(env) + start.key(0)
        if key not in self._plans:
            t0 = time.perf_counter()
            self._plans[key] = (*self.optimize_batch(env, start)[0], time.perf_counter() - t0)
        self.plan, self.plan_return, self.warm_start_return, seconds = self._plans[key]
        self.history.append({"planned_return": self.plan_return, "warm_start_return": self.warm_start_return,
                             "seconds": seconds})
        self._k = 0

    def optimize(self, env, start: Snapshot) -> tuple[np.ndarray, float, float]:
        """Plan from ``start`` (one row): returns (actions (horizon,), their return, the warm start's return)."""
        return self.optimize_batch(env, start.take([0]))[0]

    def optimize_batch(self, env, starts: Snapshot) -> list[tuple[np.ndarray, float, float]]:
        """Plan from each row of ``starts``; all episodes' candidates are stepped in one batch.

        Each episode's plan is the same as if it were planned alone (its own random stream,
        independent rows), only faster. Returns one (actions, return, warm-start return) per row.
        """
        n_ep = len(starts)
        horizons = {horizon_from(env, starts.take([j])) for j in range(n_ep)}
        if len(horizons) != 1:
            return [self.optimize_batch(env, starts.take([j]))[0] for j in range(n_ep)]
        horizon = horizons.pop()
        if horizon == 0:
            return [(np.zeros(0), 0.0, 0.0)] * n_ep
        best = np.zeros((n_ep, horizon))
        best_r = np.zeros(n_ep)
        for j in range(n_ep):
            if self.warm_start is None:
                best_r[j] = rollout_returns(env, starts.take([j]), best[j : j + 1], horizon)[0]
            else:
                best[j], best_r[j] = closed_loop_actions(env, self.warm_start, starts.take([j]), horizon)
        warm_r = best_r.copy()
        rngs = [np.random.default_rng([self.seed, zlib.crc32(starts.key(j))]) for j in range(n_ep)]
        pop = self.population
        n_elite = max(2, int(round(pop * self.elite_fraction)))
        clone = core_of(env).clone(n_ep * pop)
        rows = starts.take(np.repeat(np.arange(n_ep), pop))
        bar = progress_bar(len(self.knots) * self.iterations,
                           f"optimal: planning {n_ep} episode{'s' if n_ep > 1 else ''}", self.progress, leave=False)
        try:
            for knots, sigma in zip(self.knots, self.sigmas):
                m = _interpolation_matrix(knots, horizon)
                base = best.copy()
                mean = np.zeros((n_ep, m.shape[1]))
                spread = np.full((n_ep, m.shape[1]), sigma)
                for _ in range(self.iterations):
                    z = np.stack([rng.standard_normal((pop, m.shape[1])) for rng in rngs])
                    z = mean[:, None, :] + spread[:, None, :] * z
                    z[:, 0] = mean
                    candidates = as_float32_actions(base[:, None, :] + z @ m.T)
                    returns = rollout_returns(env, rows, candidates.reshape(n_ep * pop, horizon), horizon, core=clone)
                    returns = returns.reshape(n_ep, pop)
                    for j in range(n_ep):
                        i = int(np.argmax(returns[j]))
                        if returns[j, i] > best_r[j]:
                            best_r[j], best[j] = returns[j, i], candidates[j, i]
                        elite = z[j, np.argsort(-returns[j], kind="stable")[:n_elite]]
                        mean[j] = (1 - self.smoothing) * mean[j] + self.smoothing * elite.mean(axis=0)
                        spread[j] = (1 - self.smoothing) * spread[j] + self.smoothing * elite.std(axis=0) + 1e-4 * sigma
                    bar.update(1)
                    bar.set_postfix_str(f"mean return {best_r.mean():.4f}")
        finally:
            bar.close()
        return [(best[j].copy(), float(best_r[j]), float(warm_r[j])) for j in range(n_ep)]

    def act(self, obs, info):
        """The plan's next action; after the planned horizon, the last one is held."""
        if self.plan.size == 0:
            return np.zeros(1, dtype=np.float32)
        a = self.plan[min(self._k, self.plan.size - 1)]
        self._k += 1
        return np.array([a], dtype=np.float32)

    def details(self) -> dict:
        out = {"population": self.population, "iterations_per_stage": self.iterations, "knots": list(self.knots),
               "sigmas": list(self.sigmas), "elite_fraction": self.elite_fraction, "smoothing": self.smoothing,
               "seed": self.seed, "warm_start": getattr(self.warm_start, "name", None)}
        if self.history:
            out["planned_returns"] = [h["planned_return"] for h in self.history]
            out["warm_start_returns"] = [h["warm_start_return"] for h in self.history]
            out["planning_seconds"] = [h["seconds"] for h in self.history]
        return out
