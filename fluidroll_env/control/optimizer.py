"""``best-plan``: the best torque sequence found for each episode by optimising on the model itself.

It is a lower bound on the best any controller can do on an episode (the search may miss better
sequences), never the optimum itself; the spec ``optimal`` is an older name of the same controller.
"""

from __future__ import annotations

import math
import time
import zlib

import numpy as np

from ..physics.simulator import Snapshot
from ..util.progress import progress_bar
from .base import Controller
from .pd import PDController
from .planning import (
    as_float32_actions,
    best_constant_torque_from,
    closed_loop_actions,
    core_of,
    episode_starts,
    horizon_from,
    rollout_returns,
)
from .pump import PumpController

__all__ = ["TrajectoryOptimizer", "WARM_STARTS"]

WARM_STARTS = ("pd", "const:best", "random")
"""The default restarts of `TrajectoryOptimizer`, one search from each warm start."""
OTHER_WARM_STARTS = ("pump", "zero")
"""Warm starts to ask for by name besides the defaults: the pumping law (for terrain), and zero torque."""
RANDOM_WARM_START_KNOTS = 10
"""Values of the piecewise-linear random warm start over the episode."""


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
    """``best-plan``: the best torque sequence found for each episode by optimising on the model itself.

    It plans the whole episode from the env's exact start state (in `prepare`, or at `reset`
    for an episode it was not prepared for), then plays the plan open loop. The plan is the
    best sequence a search found: a **lower bound** on the best any controller can do on that
    episode, not the optimum (a better sequence may exist that the search missed). To make
    the bound tighter and to show how much it depends on where the search starts, it restarts
    from several warm starts and keeps, per episode, the best plan of all of them; `details`
    reports every restart's result (the spread).

    Warm starts (``warm_starts``, default `WARM_STARTS`): ``"pd"``, the sequence the
    `PDController` plays (run on a copy of the simulator); ``"const:best"``, the constant torque
    that rolls farthest on that episode alone; ``"random"``, a piecewise-linear sequence
    through 10 evenly spaced values drawn uniformly in [-1, 1]; ``"pump"`` (`PumpController`); ``"zero"``; or any
    `Controller`.

    Method of each restart: the cross-entropy method over residuals added to the warm start,
    in stages of increasing resolution. Stage i perturbs the best sequence so far by a
    piecewise-linear residual through ``knots[i]`` evenly spaced values (``knots`` ≥ horizon:
    every step free), drawn from a diagonal Gaussian of initial spread ``sigmas[i]`` (in action
    units); each of ``iterations`` rounds samples ``population`` residuals (the first is the
    current mean), clips the actions to [-1, 1], rolls all of them out together in the
    batched simulator, and moves the mean and spread towards the best ``elite_fraction``
    (smoothing ``smoothing``). The best sequence ever evaluated is kept, so a restart never
    ends below its own warm start. Candidates are rounded to float32, so the plan replays
    exactly in the env.

    The random numbers come from ``seed``, the start state and the restart, so a plan depends
    only on the episode and the seed. `prepare` plans all the episodes of an evaluation in one
    batch (the kernel then uses every core); `reset` plans an episode it has not seen alone,
    with the same result. With the defaults (per restart 4 stages × 30 rounds × 256
    candidates, 30 720 rollouts of the episode) a restart takes about 4–10 s per 4 s episode
    on two cores.

    What it found on seeds 0–19 of the default env, from ``pd`` alone: 7.941 m against ``pd``'s
    7.873 m (+0.9 %); doubling the population or the rounds, or adding a stage with every step
    free, added under 0.01 %; searches from zero or from full torque ended 0.2–0.3 % lower than
    from ``pd``. The optimum lies next to the cliff where the core tips over the top.

    Args:
        population: candidates per round.
        iterations: rounds per stage.
        knots: residual resolution of each stage (number of values over the episode).
        sigmas: initial spread of each stage (action units).
        elite_fraction: share of each round that moves the distribution.
        smoothing: weight of the new elite statistics in the update (0–1].
        seed: random seed.
        warm_starts: the restarts: names of `WARM_STARTS` or `OTHER_WARM_STARTS`, or controllers.
        progress: show a progress bar over the rounds.
    """

    name = "best-plan"

    def __init__(self, population: int = 256, iterations: int = 30, knots=(10, 20, 40, 100),
                 sigmas=(0.3, 0.15, 0.1, 0.05), elite_fraction: float = 0.1, smoothing: float = 0.7, seed: int = 0,
                 warm_starts=WARM_STARTS, progress: bool = False):
        super().__init__()
        knots, sigmas = tuple(int(k) for k in knots), tuple(float(s) for s in sigmas)
        if len(knots) != len(sigmas) or not knots:
            raise ValueError(f"best-plan: knots {knots} and sigmas {sigmas} must be non-empty and of equal length")
        if population < 2 or iterations < 0 or min(knots) < 1 or min(sigmas) <= 0:
            raise ValueError("best-plan: population must be ≥ 2, iterations ≥ 0, knots ≥ 1 and sigmas > 0")
        if not (0 < elite_fraction <= 1 and 0 < smoothing <= 1):
            raise ValueError("best-plan: elite_fraction and smoothing must lie in (0, 1]")
        if isinstance(warm_starts, (str, Controller)):
            warm_starts = (warm_starts,)
        warm_starts = tuple(warm_starts)
        names = [w if isinstance(w, str) else w.name for w in warm_starts]
        bad = [w for w in warm_starts if isinstance(w, str) and w not in (*WARM_STARTS, *OTHER_WARM_STARTS)]
        if not warm_starts or bad or len(set(names)) != len(names):
            known = ", ".join((*WARM_STARTS, *OTHER_WARM_STARTS))
            raise ValueError(f"best-plan: warm_starts must be distinct names among {known} or controllers, got {names}")
        self.population = int(population)
        self.iterations = int(iterations)
        self.knots = knots
        self.sigmas = sigmas
        self.elite_fraction = float(elite_fraction)
        self.smoothing = float(smoothing)
        self.seed = int(seed)
        self.warm_starts = warm_starts
        self.restart_names = tuple(names)
        self.progress = progress
        self.plan = np.zeros(0)
        self.plan_return = math.nan
        self.restarts: dict[str, dict] = {}
        self.history: list[dict] = []
        self._plans: dict[bytes, tuple] = {}
        self._k = 0

    def only(self, warm_start) -> TrajectoryOptimizer:
        """A planner with these settings that restarts from ``warm_start`` alone (one restart of this one)."""
        return TrajectoryOptimizer(self.population, self.iterations, self.knots, self.sigmas, self.elite_fraction,
                                   self.smoothing, self.seed, (warm_start,), self.progress)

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
        self.plan, self.plan_return, self.restarts, seconds = self._plans[key]
        best = max(self.restarts, key=lambda name: self.restarts[name]["planned_return"])
        self.history.append({"planned_return": self.plan_return, "best_restart": best, "seconds": seconds,
                             "restarts": {k: dict(v) for k, v in self.restarts.items()}})
        self._k = 0

    def optimize(self, env, start: Snapshot) -> tuple[np.ndarray, float, dict]:
        """Plan from ``start`` (one row): returns (actions (horizon,), their return, each restart's results)."""
        return self.optimize_batch(env, start.take([0]))[0]

    def optimize_batch(self, env, starts: Snapshot) -> list[tuple[np.ndarray, float, dict]]:
        """Plan from each row of ``starts``; all episodes' candidates are stepped in one batch.

        Each episode's plan is the same as if it were planned alone (its own random streams,
        independent rows), only faster. Returns per row (the best plan's actions, its return,
        ``{restart: {"planned_return", "warm_start_return"}}``).
        """
        n_ep = len(starts)
        horizons = {horizon_from(env, starts.take([j])) for j in range(n_ep)}
        if len(horizons) != 1:
            return [self.optimize_batch(env, starts.take([j]))[0] for j in range(n_ep)]
        horizon = horizons.pop()
        if horizon == 0:
            return [(np.zeros(0), 0.0, {n: {"planned_return": 0.0, "warm_start_return": 0.0}
                                        for n in self.restart_names})] * n_ep
        best = np.zeros((n_ep, horizon))
        best_r = np.full(n_ep, -np.inf)
        restarts = [{} for _ in range(n_ep)]
        bar = progress_bar(len(self.warm_starts) * len(self.knots) * self.iterations,
                           f"best-plan: planning {n_ep} episode{'s' if n_ep > 1 else ''}", self.progress, leave=False)
        try:
            for warm, name in zip(self.warm_starts, self.restart_names):
                plans, returns, warm_r = self._search(env, starts, horizon, warm, name, bar)
                for j in range(n_ep):
                    restarts[j][name] = {"planned_return": float(returns[j]), "warm_start_return": float(warm_r[j])}
                    if returns[j] > best_r[j]:
                        best_r[j], best[j] = returns[j], plans[j]
        finally:
            bar.close()
        return [(best[j].copy(), float(best_r[j]), restarts[j]) for j in range(n_ep)]

    def _warm_start(self, env, starts: Snapshot, horizon: int, warm, rngs) -> tuple[np.ndarray, np.ndarray]:
        """(n_ep, horizon) warm-start actions (float32 values) and their returns."""
        n_ep = len(starts)
        actions = np.zeros((n_ep, horizon))
        if warm == "const:best":
            for j in range(n_ep):
                scan = best_constant_torque_from(env, starts.take([j]))
                actions[j] = scan.torque / core_of(env).settings.max_torque
        elif warm == "random":
            m = _interpolation_matrix(RANDOM_WARM_START_KNOTS, horizon)
            for j in range(n_ep):
                actions[j] = m @ rngs[j].uniform(-1.0, 1.0, m.shape[1])
        elif warm != "zero":
            # Full knowledge: the warm start reads the exact state, even on an env that observes its sensors.
            controller = ({"pd": PDController, "pump": PumpController}[warm](source="state") if isinstance(warm, str)
                          else warm)
            returns = np.zeros(n_ep)
            for j in range(n_ep):
                actions[j], returns[j] = closed_loop_actions(env, controller, starts.take([j]), horizon)
            return actions, returns
        actions = as_float32_actions(actions)
        return actions, rollout_returns(env, starts, actions, horizon)

    def _search(self, env, starts: Snapshot, horizon: int, warm, name: str, bar):
        """One restart for every row of ``starts``: (plans (n_ep, horizon), their returns, warm-start returns)."""
        n_ep = len(starts)
        rngs = [np.random.default_rng([self.seed, zlib.crc32(starts.key(j)), zlib.crc32(name.encode())])
                for j in range(n_ep)]
        best, best_r = self._warm_start(env, starts, horizon, warm, rngs)
        warm_r = best_r.copy()
        pop = self.population
        n_elite = max(2, int(round(pop * self.elite_fraction)))
        clone = core_of(env).clone(n_ep * pop)
        rows = starts.take(np.repeat(np.arange(n_ep), pop))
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
                bar.set_postfix_str(f"{name}: mean return {best_r.mean():.4f}")
        return best, best_r, warm_r

    def act(self, obs, info):
        """The plan's next action; after the planned horizon, the last one is held."""
        if self.plan.size == 0:
            return np.zeros(1, dtype=np.float32)
        a = self.plan[min(self._k, self.plan.size - 1)]
        self._k += 1
        return np.array([a], dtype=np.float32)

    def details(self) -> dict:
        """Settings, and per episode played: the best plan's return, each restart's, and their spread."""
        out = {"population": self.population, "iterations_per_stage": self.iterations, "knots": list(self.knots),
               "sigmas": list(self.sigmas), "elite_fraction": self.elite_fraction, "smoothing": self.smoothing,
               "seed": self.seed, "warm_starts": list(self.restart_names),
               "bound": "lower bound on the best return of any controller (best plan found)"}
        if self.history:
            out["planned_returns"] = [h["planned_return"] for h in self.history]
            out["best_restart"] = [h["best_restart"] for h in self.history]
            out["restarts"] = {name: {key: [h["restarts"][name][key] for h in self.history]
                                      for key in ("planned_return", "warm_start_return")}
                               for name in self.restart_names}
            out["restart_mean_returns"] = {name: float(np.mean(v["planned_return"]))
                                           for name, v in out["restarts"].items()}
            per_episode = np.array([[h["restarts"][n]["planned_return"] for n in self.restart_names]
                                    for h in self.history])
            out["spread"] = {"mean": float(np.mean(per_episode.max(axis=1) - per_episode.min(axis=1))),
                             "max": float(np.max(per_episode.max(axis=1) - per_episode.min(axis=1)))}
            out["planning_seconds"] = [h["seconds"] for h in self.history]
        return out
