"""FluidRoll: the fluid-actuated rolling robot as a Gymnasium environment.

``import fluidroll_env`` registers ``FluidRoll-v0`` (the paper's distance task),
``FluidRollSpeed-v0`` (speed tracking), ``FluidRollGoal-v0`` (goal reaching) and
``FluidRollRandom-v0`` (the distance task on ±10 % randomised physics);
``gym.make("FluidRoll-v0")`` then builds the single environment.
"""

from gymnasium.envs.registration import register, registry

from .env import FluidRollEnv
from .integrate import IntegratorSettings
from .params import FluidRollParams
from .vector import FluidRollVectorEnv

__all__ = ["FluidRollEnv", "FluidRollVectorEnv", "FluidRollParams", "IntegratorSettings"]
__version__ = "0.1.0"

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
            vector_entry_point="fluidroll_env.vector:FluidRollVectorEnv",
            max_episode_steps=_steps,
            kwargs=_kwargs,
        )
