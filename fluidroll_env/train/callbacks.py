"""Stable-Baselines3 callbacks of the FluidRoll trainer: progress, diagnostics, evaluation, checkpoints."""

from __future__ import annotations

import os
import time

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from ..util.atomic import atomic_save, atomic_write

__all__ = ["ProgressBar", "Diagnostics", "PeriodicEvaluation", "CheckpointSaver", "BEST_NORMALIZATION"]


def _mean_return(model) -> float | None:
    buffer = getattr(model, "ep_info_buffer", None)
    if not buffer:
        return None
    return float(np.mean([ep["r"] for ep in buffer]))


class ProgressBar(BaseCallback):
    """A tqdm bar over the run's env steps, showing the latest mean episode return."""

    def __init__(self, total: int, start: int = 0):
        super().__init__()
        self.total = total
        self.start = start
        self.bar = None

    def _on_training_start(self) -> None:
        from tqdm.auto import tqdm

        self.bar = tqdm(total=self.total, unit="step", unit_scale=True, dynamic_ncols=True, mininterval=0.5)
        self._last = self.num_timesteps

    def _on_step(self) -> bool:
        done = self.num_timesteps - self._last
        if done > 0:
            self._last = self.num_timesteps
            self.bar.update(done)
            mean = _mean_return(self.model)
            if mean is not None:
                self.bar.set_postfix_str(f"mean return {mean:.3f}", refresh=False)
        return True

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


class Diagnostics(BaseCallback):
    """Logs the physics of recent episodes: mean distance (m) and passes of the core over the top."""

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        buffer = getattr(self.model, "ep_info_buffer", None)
        if not buffer:
            return
        for key, name in (("x", "ep_distance_mean"), ("circulations", "ep_circulations_mean")):
            values = [ep[key] for ep in buffer if key in ep]
            if values:
                self.logger.record(f"fluidroll/{name}", float(np.mean(values)))


BEST_NORMALIZATION = "best_model_vecnormalize.pkl"
"""The normalisation statistics saved with ``best_model.zip`` (those of its step), beside it."""


class PeriodicEvaluation(BaseCallback):
    """Evaluates the deterministic policy on the same seeded episodes every ``eval_every`` env steps.

    Writes ``evaluations.npz`` atomically (SB3's keys timesteps, results, ep_lengths, plus
    ``seconds``: wall-clock seconds since training started, evaluations included, and
    ``cpu_seconds``: the CPU seconds of this process over the same span, which other jobs on a
    shared machine do not inflate, and ``training_seconds``: the wall-clock seconds of training
    alone, the evaluations' own time left out) and
    ``best_model.zip``; with observation normalisation, the statistics of the best model's step
    go beside it as `BEST_NORMALIZATION`. With ``final_timesteps``, the evaluation due at or
    after that step is made once training has ended, on the final model (after the last
    update), so the last row of ``evaluations.npz`` is the final model's.
    ``on_result(mean_return, num_timesteps)`` may return False to stop training (used for
    pruning in hyper-parameter searches).
    """

    def __init__(self, eval_env, eval_every: int, n_episodes: int, seed: int, run_dir: str | None,
                 params_dir: str | None = None, on_result=None, final_timesteps: int | None = None):
        super().__init__()
        self.eval_env = eval_env
        self.eval_every = eval_every
        self.n_episodes = n_episodes
        self.seed = seed
        self.run_dir = run_dir
        self.params_dir = params_dir
        self.on_result = on_result
        self.final_timesteps = final_timesteps
        self.timesteps: list[int] = []
        self.results: list[list[float]] = []
        self.lengths: list[list[int]] = []
        self.seconds: list[float] = []
        self.cpu_seconds: list[float] = []
        self.training_seconds: list[float] = []
        self.best_mean = -np.inf
        self.last_mean = None
        self._next = None
        self._t0 = time.perf_counter()
        self._cpu0 = time.process_time()
        self._evaluating = 0.0  # wall-clock seconds spent in evaluations since training started

    def _on_training_start(self) -> None:
        self._next = self.num_timesteps + self.eval_every
        self._t0 = time.perf_counter()
        self._cpu0 = time.process_time()
        self._evaluating = 0.0  # wall-clock seconds spent in evaluations since training started

    def _on_step(self) -> bool:
        if self.num_timesteps < self._next:
            return True
        if self.final_timesteps is not None and self.num_timesteps >= self.final_timesteps:
            return True  # made in _on_training_end, on the model after its last update
        self._next += self.eval_every * max(1, (self.num_timesteps - self._next) // self.eval_every + 1)
        return self.evaluate()

    def _on_training_end(self) -> None:
        if self.final_timesteps is not None and self.num_timesteps >= self.final_timesteps and (
                not self.timesteps or self.timesteps[-1] != self.num_timesteps):
            self.evaluate()

    def evaluate(self) -> bool:
        """Run one evaluation now; returns False if ``on_result`` asks to stop."""
        from stable_baselines3.common.evaluation import evaluate_policy
        from stable_baselines3.common.vec_env import sync_envs_normalization, unwrap_vec_normalize

        start = time.perf_counter()
        if unwrap_vec_normalize(self.training_env) is not None:
            sync_envs_normalization(self.training_env, self.eval_env)
        self.eval_env.seed(self.seed)
        returns, lengths = evaluate_policy(
            self.model, self.eval_env, n_eval_episodes=self.n_episodes, deterministic=True,
            return_episode_rewards=True, warn=False,
        )
        mean = float(np.mean(returns))
        self.last_mean = mean
        self.timesteps.append(self.num_timesteps)
        self.results.append(list(returns))
        self.lengths.append(list(lengths))
        now = time.perf_counter()
        self._evaluating += now - start
        self.seconds.append(now - self._t0)
        self.cpu_seconds.append(time.process_time() - self._cpu0)
        self.training_seconds.append(now - self._t0 - self._evaluating)
        self.logger.record("eval/mean_reward", mean)
        self.logger.record("eval/std_reward", float(np.std(returns)))
        if self.run_dir is not None:
            with atomic_write(os.path.join(self.run_dir, "evaluations.npz"), "wb") as f:
                np.savez(f, timesteps=np.array(self.timesteps), results=np.array(self.results),
                         ep_lengths=np.array(self.lengths), seconds=np.array(self.seconds),
                         cpu_seconds=np.array(self.cpu_seconds),
                         training_seconds=np.array(self.training_seconds))
            if mean > self.best_mean:
                # The statistics first: a best model present means its statistics are too.
                env = unwrap_vec_normalize(self.model.get_env())  # under the frame stack, if any
                if env is not None:
                    atomic_save(env.save, os.path.join(self.run_dir, BEST_NORMALIZATION))
                atomic_save(self.model.save, os.path.join(self.run_dir, "best_model.zip"), suffix=".zip")
        self.best_mean = max(self.best_mean, mean)
        if self.on_result is not None:
            return self.on_result(mean, self.num_timesteps) is not False
        return True


class CheckpointSaver(BaseCallback):
    """Saves ``rl_model_<steps>_steps.zip`` every ``save_every`` env steps (atomically).

    Off-policy algorithms also get ``rl_model_replay_buffer_<steps>_steps.pkl`` and runs with
    observation normalisation ``rl_model_vecnormalize_<steps>_steps.pkl``, so a killed run
    can continue from its last checkpoint with ``-i``. A checkpoint is written at the end of
    the first rollout that reaches each multiple of ``save_every``: there the replay buffer
    holds every step the step count has counted (within a rollout, SB3 counts a step before
    it stores it).
    """

    def __init__(self, save_every: int, run_dir: str, params_dir: str | None = None):
        super().__init__()
        self.save_every = save_every
        self.run_dir = run_dir
        self._next = None

    def _on_training_start(self) -> None:
        self._next = self.num_timesteps + self.save_every

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        if self.num_timesteps >= self._next:
            self._next += self.save_every * max(1, (self.num_timesteps - self._next) // self.save_every + 1)
            self.save()

    def save(self) -> None:
        from stable_baselines3.common.vec_env import unwrap_vec_normalize

        steps = self.num_timesteps
        # The replay buffer and statistics first: a model file present means its companions are too.
        if getattr(self.model, "replay_buffer", None) is not None:
            atomic_save(self.model.save_replay_buffer,
                        os.path.join(self.run_dir, f"rl_model_replay_buffer_{steps}_steps.pkl"), suffix=".pkl")
        env = unwrap_vec_normalize(self.model.get_env())
        if env is not None:
            atomic_save(env.save, os.path.join(self.run_dir, f"rl_model_vecnormalize_{steps}_steps.pkl"))
        atomic_save(self.model.save, os.path.join(self.run_dir, f"rl_model_{steps}_steps.zip"), suffix=".zip")
