"""A Stable-Baselines3 `VecEnv` over the batched FluidRoll simulator.

SB3 does not accept a Gymnasium `VectorEnv`; `FluidRollVecEnv` presents the
native vector env (same-step autoreset) in SB3's form:

* ``step_wait`` returns observations, float32 rewards, bool dones and a list of
  info dicts; an episode's last step carries ``terminal_observation``,
  ``TimeLimit.truncated`` and the physical diagnostics of the final state
  (``x``, ``circulations``, ``theta`` ...), and the returned observation is the
  reset one;
* ``seed()`` and the ``seed`` argument seed sub-env i with seed + i, exactly as
  ``gym.make(env_id)`` reset with that seed;
* ``get_attr``, ``set_attr``, ``env_method`` and ``env_is_wrapped`` answer for
  the sub-envs, so ``evaluate_policy``, ``EvalCallback`` and ``VecNormalize``
  accept it. Wrap it in ``VecMonitor`` for episode statistics, or build it with
  `make_sb3_env`, which does.

Example:
    >>> from stable_baselines3 import PPO
    >>> from fluidroll_env.envs.sb3 import make_sb3_env
    >>> venv = make_sb3_env("FluidRoll-v0", num_envs=4, seed=0)
    >>> model = PPO("MlpPolicy", venv, n_steps=32, batch_size=64, seed=0)
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env import VecEnv, VecMonitor

from ..physics.settings import RUNTIME_SETTABLE, EnvSettings
from .core import parse_reset_options, validate_actions
from .registry import fluidroll_spec
from .vector import RESET_OPTIONS, FluidRollVectorEnv

__all__ = ["FluidRollVecEnv", "make_sb3_env", "ENV_KWARGS"]

ENV_KWARGS = ("max_episode_steps", "params", "task", "randomize", "render_mode", "settings",
              *EnvSettings.field_names())
"""The env keyword arguments `FluidRollVecEnv` passes on to the vector env."""

# Sub-env attributes that `get_attr` answers, and whether they are per sub-env.
_SHARED_ATTRS = ("render_mode", "task", "settings", *(f for f in EnvSettings.field_names() if f != "terrain"),
                 "metadata", "spec", "observation_space", "action_space", "max_episode_steps")
_PER_ENV_ATTRS = ("params", "state", "np_random", "terrain")


def _spec_kwargs(env_id: str) -> tuple[dict, int | None, gym.envs.registration.EnvSpec]:
    spec = fluidroll_spec(env_id)
    return dict(spec.kwargs), spec.max_episode_steps, spec


class FluidRollVecEnv(VecEnv):
    """N FluidRoll environments of ``env_id`` as one SB3 `VecEnv`, stepped by the batched kernel.

    Args:
        num_envs: number of sub-environments.
        env_id: a registered FluidRoll id (its registered kwargs and time limit are used).
        seed: seed of the first reset (sub-env i gets seed + i); None for random.
        step_infos: if True, every step's info dicts carry the full diagnostics of the
            single env; by default only an episode's last step does (cheaper for large N).
        **env_kwargs: keyword arguments of the env (``params``, ``dt``, ``max_torque``, ...).
    """

    def __init__(self, num_envs: int, env_id: str = "FluidRoll-v0", seed: int | None = None,
                 step_infos: bool = False, **env_kwargs):
        kwargs, max_steps, spec = _spec_kwargs(env_id)
        unknown = sorted(set(env_kwargs) - set(ENV_KWARGS))
        if unknown:
            raise TypeError(f"unknown env keyword argument(s) {unknown}; valid: {', '.join(ENV_KWARGS)}")
        kwargs.update(env_kwargs)
        self.venv = FluidRollVectorEnv(
            num_envs, max_episode_steps=kwargs.pop("max_episode_steps", max_steps),
            autoreset_mode=AutoresetMode.SAME_STEP, **kwargs,
        )
        self.spec = spec
        self.step_infos = step_infos
        self.venv.infos_every_step = step_infos  # else only the steps that end an episode build infos
        self._actions = None
        super().__init__(num_envs, self.venv.single_observation_space, self.venv.single_action_space)
        if seed is not None:
            self.seed(seed)

    # -- VecEnv API ----------------------------------------------------------------------
    def reset(self):
        options = self._options[0] if all(o == self._options[0] for o in self._options) else None
        if options is None:
            raise ValueError("FluidRollVecEnv takes the same reset options for every sub-env")
        obs, infos = self.venv.reset(seed=list(self._seeds), options=options or None)
        self.reset_infos = self._split(infos, np.ones(self.num_envs, dtype=bool))
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        # Checked here, so that a bad action raises before anything is sent (and changes nothing).
        self._actions = validate_actions(actions, self.num_envs)

    def set_options(self, options=None) -> None:
        """Options of the next reset (one dict for all sub-envs, or a list of N); checked now."""
        previous = self._options
        super().set_options(options)
        try:
            for opts in self._options:
                parse_reset_options(opts, valid=RESET_OPTIONS)
        except ValueError:
            self._options = previous
            raise

    def step_wait(self):
        obs, rewards, terminated, truncated, infos = self.venv.step(self._actions)
        dones = terminated | truncated
        # SB3's own vector envs give every sub-env this key each step. One list and one dict literal
        # per sub-env cost half what indexing two arrays per sub-env did: a quarter of the step at N = 1024.
        time_limits = (truncated & ~terminated).tolist()
        if self.step_infos:
            out = self._split(infos, np.ones(self.num_envs, dtype=bool))
            for info, time_limit in zip(out, time_limits):
                info["TimeLimit.truncated"] = time_limit
        else:
            out = [{"TimeLimit.truncated": time_limit} for time_limit in time_limits]
        if dones.any():
            final = self._split(infos["final_info"], dones)
            started = self._split(infos, dones)  # the new episodes' reset infos
            for i in np.flatnonzero(dones):
                out[i].update(final[i])
                out[i]["TimeLimit.truncated"] = time_limits[i]
                out[i]["terminal_observation"] = infos["final_obs"][i]
                self.reset_infos[i] = started[i]
        return obs, rewards.astype(np.float32), dones, out

    @staticmethod
    def _split(infos: dict, mask: np.ndarray) -> list[dict]:
        """Gymnasium's vector info form → one dict of Python scalars per sub-env (rows in ``mask``)."""
        out = [{} for _ in range(len(mask))]
        for key, value in infos.items():
            if key.startswith("_") or key in ("final_obs", "final_info"):
                continue
            if isinstance(value, dict):
                for i, sub in enumerate(FluidRollVecEnv._split(value, mask)):
                    if mask[i]:
                        out[i][key] = sub
                continue
            for i in np.flatnonzero(mask):
                out[i][key] = value[i].item()
        return out

    def close(self) -> None:
        self.venv.close()

    def get_images(self):
        if self.render_mode != "rgb_array":
            return [None] * self.num_envs
        return list(self.venv.render())

    def seed(self, seed: int | None = None):
        """Seed the next reset: sub-env i gets ``seed + i``; returns the seeds."""
        if seed is None:
            seed = int(np.random.randint(0, 2**31 - 1))
        self._seeds = [int(seed) + i for i in range(self.num_envs)]
        return list(self._seeds)

    # -- sub-env access --------------------------------------------------------------------
    def _sub_env_attr(self, name: str, i: int):
        core = self.venv.core
        if name == "render_mode":
            return self.venv.render_mode
        if name == "task":
            return core.task
        if name == "settings":
            return core.settings
        if name == "terrain":  # the episode's: a task may draw one per episode
            return core.sim.row_terrains[i]
        if name in EnvSettings.field_names():
            return getattr(core.settings, name)
        if name == "metadata":
            return {**self.venv.metadata, "render_modes": ["human", "rgb_array"]}
        if name == "spec":
            return self.spec
        if name == "observation_space":
            return self.venv.single_observation_space
        if name == "action_space":
            return self.venv.single_action_space
        if name == "max_episode_steps":
            return self.venv.max_episode_steps
        if name == "params":
            return core.sim.row_params[i]
        if name == "state":
            return core.sim.states[i].copy()
        if name == "np_random":
            return self.venv._rng(i)
        raise AttributeError(
            f"FluidRoll sub-envs have no attribute {name!r}; available: {', '.join(_SHARED_ATTRS + _PER_ENV_ATTRS)}"
        )

    def get_attr(self, attr_name: str, indices=None) -> list:
        return [self._sub_env_attr(attr_name, i) for i in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value, indices=None) -> None:
        targets = list(self._get_indices(indices))
        if attr_name not in RUNTIME_SETTABLE:
            raise AttributeError(
                f"cannot set {attr_name!r} on FluidRoll sub-envs; settable: {', '.join(RUNTIME_SETTABLE)}"
            )
        if sorted(targets) != list(range(self.num_envs)):
            raise ValueError(f"{attr_name!r} is shared by all sub-envs; set it for all of them (indices=None)")
        core = self.venv.core
        core.settings = core.settings.replace(**{attr_name: value})

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list:
        targets = list(self._get_indices(indices))
        if method_name == "get_wrapper_attr":
            return [self._sub_env_attr(method_args[0], i) for i in targets]
        if method_name == "render":
            frames = self.venv.render()
            return [None if frames is None else frames[i] for i in targets]
        raise AttributeError(
            f"FluidRoll sub-envs have no method {method_name!r} here; available: get_wrapper_attr, render"
        )

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        # The sub-envs are rows of one simulator; no Gymnasium wrapper sits around them.
        return [False for _ in self._get_indices(indices)]


def make_sb3_env(env_id: str = "FluidRoll-v0", num_envs: int = 1, seed: int | None = None,
                 monitor: bool = True, **env_kwargs) -> VecEnv:
    """A `FluidRollVecEnv`, wrapped in ``VecMonitor`` (episode statistics) unless ``monitor=False``."""
    venv = FluidRollVecEnv(num_envs, env_id=env_id, seed=seed, **env_kwargs)
    return VecMonitor(venv) if monitor else venv
