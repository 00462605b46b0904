"""FluidRoll: the fluid-actuated rolling robot of Koca et al. as a Gymnasium environment.

``import fluidroll_env`` registers ``FluidRoll-v0``; ``gym.make("FluidRoll-v0")``
then builds the single environment.
"""

from gymnasium.envs.registration import register, registry

from .env import FluidRollEnv
from .integrate import IntegratorSettings
from .params import FluidRollParams
from .vector import FluidRollVectorEnv

__all__ = ["FluidRollEnv", "FluidRollVectorEnv", "FluidRollParams", "IntegratorSettings"]
__version__ = "0.1.0"

if "FluidRoll-v0" not in registry:
    register(
        id="FluidRoll-v0",
        entry_point="fluidroll_env.env:FluidRollEnv",
        vector_entry_point="fluidroll_env.vector:FluidRollVectorEnv",
        max_episode_steps=200,
    )
