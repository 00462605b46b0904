"""FluidRoll: the fluid-actuated rolling robot as a Gymnasium environment.

``import fluidroll_env`` registers ``FluidRoll-v0`` (the paper's distance task),
``FluidRollSpeed-v0`` (speed tracking), ``FluidRollGoal-v0`` (goal reaching) and
``FluidRollRandom-v0`` (the distance task on ±10 % randomised physics);
``gym.make("FluidRoll-v0")`` then builds the single environment. `fluidroll_spec` checks
that an id is a FluidRoll one (the tools' command lines use it), `fluidroll_ids` lists them.
"""

import gymnasium as gym
from gymnasium.envs.registration import register, registry

from . import _kernel_cache

_kernel_cache.refresh()  # before any kernel loads from numba's cache

from .env import FluidRollEnv  # noqa: E402
from .integrate import IntegratorSettings  # noqa: E402
from .params import FluidRollParams  # noqa: E402
from .vector import FluidRollVectorEnv  # noqa: E402

__all__ = [
    "FluidRollEnv", "FluidRollVectorEnv", "FluidRollParams", "IntegratorSettings", "fluidroll_spec", "fluidroll_ids",
]
__version__ = "0.1.0"

VECTOR_ENTRY_POINT = "fluidroll_env.vector:FluidRollVectorEnv"

# id: (max_episode_steps, kwargs). 200 and 500 steps are 4 s and 10 s at the default dt.
ENV_IDS = {
    "FluidRoll-v0": (200, {}),
    "FluidRollSpeed-v0": (500, {"task": "speed"}),
    "FluidRollGoal-v0": (500, {"task": "goal"}),
    "FluidRollRandom-v0": (200, {"randomize": "standard"}),
}

for _id, (_steps, _kwargs) in ENV_IDS.items():
    if _id not in registry:
        register(
            id=_id,
            entry_point="fluidroll_env.env:FluidRollEnv",
            vector_entry_point=VECTOR_ENTRY_POINT,
            max_episode_steps=_steps,
            kwargs=_kwargs,
        )


def fluidroll_spec(env_id: str) -> gym.envs.registration.EnvSpec:
    """The registration of a FluidRoll env id; ``ValueError`` listing the registered ones for any other id."""
    try:
        spec = gym.spec(env_id)
    except gym.error.Error:
        spec = None
    if spec is None or spec.vector_entry_point != VECTOR_ENTRY_POINT:
        what = f"unknown env id {env_id!r}" if spec is None else f"{env_id!r} is not a FluidRoll environment"
        raise ValueError(f"{what}; registered FluidRoll ids: {', '.join(fluidroll_ids())}")
    return spec


def fluidroll_ids() -> list[str]:
    """The registered FluidRoll env ids (those built on `FluidRollVectorEnv`), sorted."""
    return sorted(k for k, s in registry.items() if s.vector_entry_point == VECTOR_ENTRY_POINT)
