"""The Gymnasium side of FluidRoll: the shared core, the single env, the vector env, the SB3 adapter, tasks.

`core.FluidRollCore` is N robots of the physics simulator doing one task; `single.FluidRollEnv`
presents one of them, `vector.FluidRollVectorEnv` N, and `sb3.FluidRollVecEnv` the vector env
in Stable-Baselines3's form (imported on its own, as it needs SB3). `registry` names the tasks
and env ids; `render` draws a robot (with pygame, on demand).
"""

from .core import FluidRollCore
from .registry import ENV_IDS, TASKS, fluidroll_ids, fluidroll_spec, make_task
from .single import FluidRollEnv
from .vector import FluidRollVectorEnv

__all__ = ["FluidRollCore", "FluidRollEnv", "FluidRollVectorEnv", "ENV_IDS", "TASKS", "make_task", "fluidroll_spec",
           "fluidroll_ids"]
