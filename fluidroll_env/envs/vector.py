"""`FluidRollVectorEnv`: N FluidRoll environments stepped in one call of the batched kernel."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..physics.diagnostics import DIAGNOSTICS
from ..physics.settings import EnvSettings
from .core import FluidRollCore, parse_reset_options, validate_actions
from .registry import episode_steps
from .tasks import Task

__all__ = ["FluidRollVectorEnv", "RESET_OPTIONS"]

RESET_OPTIONS = ("reset_mask", "state")
"""The keys ``FluidRollVectorEnv.reset(options=...)`` accepts."""


class FluidRollVectorEnv(VectorEnv):
    """A native vector env of FluidRoll: all sub-envs advance in one batched kernel call.

    It takes the single env's arguments (``params``, ``task``, ``randomize``, ``render_mode``, and
    the `EnvSettings` as keyword arguments or ``settings=``) plus:

    Args:
        num_envs: number of sub-environments N.
        max_episode_steps: truncation horizon in steps (default: the task's episode length
            over ``dt``, 200 for the distance task at 0.02 s; ``gym.make_vec`` passes the
            registered value).
        autoreset_mode: ``AutoresetMode.NEXT_STEP`` (Gymnasium's default: the step after an
            episode ends returns the reset observation, reward 0) or ``AutoresetMode.SAME_STEP``
            (the reset happens in the step that ends the episode; the last observation and
            info are in ``infos["final_obs"]`` and ``infos["final_info"]``). Strings are accepted.

    Each sub-env has its own random generator: ``reset(seed=s)`` seeds sub-env i with
    ``s + i``, so sub-env i behaves exactly like ``gym.make("FluidRoll-v0")`` reset with seed
    ``s + i`` and given the same actions (a task that draws its terrain per episode draws
    each sub-env's own). ``infos`` are in Gymnasium's vector form (an array
    per key, with a ``_key`` mask). ``reset(options=...)`` accepts the single env's options
    (applied to every sub-env being reset) and ``"reset_mask"``, a bool array of the
    sub-envs to reset.

    Example:
        >>> import gymnasium as gym
        >>> import fluidroll_env
        >>> envs = gym.make_vec("FluidRoll-v0", num_envs=8, vectorization_mode="vector_entry_point")
        >>> obs, infos = envs.reset(seed=0)
        >>> obs.shape
        (8, 7)
        >>> envs.close()
    """

    metadata = {
        "render_modes": ["rgb_array"],
        "render_fps": 50,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        max_episode_steps: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        params=None,
        task: Task | str | None = None,
        randomize=None,
        render_mode: str | None = None,
        settings: EnvSettings | None = None,
        **setting_kwargs,
    ):
        self.core = FluidRollCore(num_envs, params=params, task=task, randomize=randomize,
                                  settings=EnvSettings.from_kwargs(settings, **setting_kwargs))
        self.num_envs = self.core.num_robots
        if max_episode_steps is None:
            max_episode_steps = episode_steps(self.core.task, self.core.settings.dt)
        if isinstance(max_episode_steps, bool) or not isinstance(max_episode_steps, (int, np.integer)) or (
            max_episode_steps < 1
        ):
            raise ValueError(f"max_episode_steps must be a positive integer, got {max_episode_steps!r}")
        self.max_episode_steps = int(max_episode_steps)
        try:
            self.autoreset_mode = AutoresetMode(autoreset_mode)
        except ValueError:
            valid = [m.value for m in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP)]
            raise ValueError(f"autoreset_mode must be one of {valid}, got {autoreset_mode!r}") from None
        if self.autoreset_mode == AutoresetMode.DISABLED:
            raise ValueError("autoreset_mode DISABLED is not supported; use NextStep or SameStep")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.render_mode = render_mode
        fps = 1.0 / self.core.settings.dt
        self.metadata = {**self.metadata, "autoreset_mode": self.autoreset_mode, "render_fps": fps}

        self.single_action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.single_observation_space = spaces.Box(
            self.core.observation_low, self.core.observation_high, dtype=np.float32
        )
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)

        self._rngs: list[np.random.Generator | None] = [None] * self.num_envs
        self._steps = np.zeros(self.num_envs, dtype=np.int64)
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._term_names = self.core.task.terms
        self._renderers = None
        self.infos_every_step = True
        """False (same-step autoreset only): a step's infos are empty unless an episode ends (then complete,
        with ``final_info``), and the step kernel skips the diagnostics: the SB3 adapter's default."""

    # -- seeding and reset -------------------------------------------------------------
    def _rng(self, i: int) -> np.random.Generator:
        if self._rngs[i] is None:
            self._rngs[i], _ = seeding.np_random()
        return self._rngs[i]

    def reset(self, *, seed: int | list | None = None, options: dict | None = None):
        """Reset the sub-envs (all, or those in ``options["reset_mask"]``).

        ``seed``: None (keep each sub-env's generator, creating it if needed), an int s
        (sub-env i gets s + i) or a list of N ints or None.
        """
        parse_reset_options(options, valid=RESET_OPTIONS)  # a bad option raises before anything changes
        options = dict(options) if options else {}
        mask = options.pop("reset_mask", None)
        if mask is None:
            mask = np.ones(self.num_envs, dtype=bool)
        else:
            mask = np.asarray(mask)
            if mask.shape != (self.num_envs,) or mask.dtype != np.bool_:
                raise ValueError(
                    f'options["reset_mask"] must be a bool array of shape ({self.num_envs},), got {mask!r}'
                )
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(self.num_envs)]
            super().reset(seed=int(seed))
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed must be an int, None or a list of {self.num_envs} seeds, got {seed!r}")
        for i in np.flatnonzero(mask):
            if seeds[i] is not None:
                self._rngs[i], _ = seeding.np_random(seeds[i])
            self.core.reset_row(int(i), self._rng(int(i)), options or None)
        self._steps[mask] = 0
        self._autoreset[mask] = False
        zero_terms = {name: np.zeros(self.num_envs) for name in self._term_names}
        infos = self._vector_info(self.core.infos(), zero_terms, np.zeros(self.num_envs, dtype=bool), mask)
        return self.core.observations(), infos

    # -- step --------------------------------------------------------------------------
    def step(self, actions):
        a = validate_actions(actions, self.num_envs)
        # info's arrays are views of the block the step kernel writes: a fresh one every step
        lean = not self.infos_every_step and self.autoreset_mode == AutoresetMode.SAME_STEP
        block = None if lean else np.empty((self.num_envs, len(DIAGNOSTICS)))
        rewards, terminated, terms, failed = self.core.step(a, block)
        self._steps += 1
        truncated = (self._steps >= self.max_episode_steps) | failed
        terminated = np.asarray(terminated, dtype=bool)
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            resetting = self._autoreset
            if resetting.any():
                rows = np.flatnonzero(resetting)
                self.core.reset_rows(rows, [self._rng(i) for i in rows.tolist()])
                self.core.sim.diagnostics(rows, block)
                self._steps[resetting] = 0
                rewards = np.where(resetting, 0.0, rewards)
                terminated = terminated & ~resetting
                truncated = truncated & ~resetting
                failed = failed & ~resetting
                terms = {k: np.where(resetting, 0.0, v) for k, v in terms.items()}
            observations = self.core.observations()
            infos = self._vector_info(self.core.infos(block), terms, failed)
            self._autoreset = terminated | truncated
        else:  # same-step autoreset
            done = terminated | truncated
            observations = self.core.observations()
            if not done.any():
                infos = self._vector_info(self.core.infos(block), terms, failed) if block is not None else {}
            else:
                block = self.core.sim.diagnostics() if block is None else block
                final_obs = np.full(self.num_envs, None, dtype=object)
                for i in np.flatnonzero(done):
                    final_obs[i] = observations[i]
                final_info = self._vector_info(self.core.infos(block), terms, failed, done)
                block = block.copy()  # the final info keeps its views of the old one
                rows = np.flatnonzero(done)
                self.core.reset_rows(rows, [self._rng(i) for i in rows.tolist()])
                self.core.sim.diagnostics(rows, block)
                self._steps[done] = 0
                observations = self.core.observations()
                zero = {k: np.where(done, 0.0, v) for k, v in terms.items()}
                infos = self._vector_info(self.core.infos(block), zero, failed & ~done)
                infos["final_obs"], infos["_final_obs"] = final_obs, done.copy()
                infos["final_info"], infos["_final_info"] = final_info, done.copy()
        return observations, np.asarray(rewards, dtype=np.float64), terminated, truncated, infos

    def _vector_info(self, arrays: dict, terms: dict, failed: np.ndarray, mask: np.ndarray | None = None) -> dict:
        """Gymnasium's vector info form: each key an (N,) array beside a ``_key`` mask.

        Every ``_key`` is the same read-only array (one per call): a write to one mask raises
        instead of changing every key's.
        """
        mask = np.ones(self.num_envs, dtype=bool) if mask is None else mask.copy()
        mask.flags.writeable = False
        reward_terms = {k: np.asarray(v, dtype=np.float64) for k, v in terms.items()}
        failed = np.asarray(failed, dtype=bool)
        lost_contact = failed & self.core.sim.lost_contact
        return _with_masks({**arrays, "reward_terms": reward_terms, "numerical_error": failed & ~lost_contact,
                            "lost_contact": lost_contact}, mask)

    # -- rendering -----------------------------------------------------------------------
    def render(self):
        """A tuple of N (400, 600, 3) uint8 frames, one per sub-env, in ``"rgb_array"`` mode (None without one).

        Gymnasium's ``gymnasium.wrappers.vector.RecordVideo`` records them, tiled side by side.
        """
        if self.render_mode is None:
            gym.logger.warn("You are calling render method without specifying any render mode.")
            return None
        if self._renderers is None:
            from .render import Renderer

            self._renderers = Renderer("rgb_array", self.metadata["render_fps"])
        return tuple(self._renderers.draw(self.core, i) for i in range(self.num_envs))

    def close_extras(self, **kwargs):
        if self._renderers is not None:
            self._renderers.close()
            self._renderers = None

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_renderers"] = None
        return state


def _with_masks(arrays: dict, mask: np.ndarray) -> dict:
    """Add ``mask`` as the ``_key`` mask beside every entry, recursing into nested dicts."""
    out = {}
    for key, value in arrays.items():
        out[key] = _with_masks(value, mask) if isinstance(value, dict) else value
        out["_" + key] = mask
    return out
