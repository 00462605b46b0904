"""FluidRoll: the fluid-actuated rolling robot as a Gymnasium environment.

``import fluidroll_env`` registers ``FluidRoll-v0`` (the paper's distance task),
``FluidRollSpeed-v0`` (speed tracking), ``FluidRollGoal-v0`` (goal reaching),
``FluidRollRandom-v0`` (the distance task on ±10 % randomised physics),
``FluidRollPit-v0`` (get out of a well), ``FluidRollHill-v0`` (over a steep hill) and
``FluidRollPrototype-v0`` (the distance task with a DC motor, latency and sensors);
``gym.make("FluidRoll-v0")`` then builds the single environment, and
``gym.make("FluidRoll-v0", terrain=Terrain.slope(0.1))`` puts it on a slope.

The package is layered; each subpackage uses only those listed before it:

* `fluidroll_env.util`: atomic file writes and progress bars;
* `fluidroll_env.physics`: parameters, equations of motion, integration, the batched simulator;
* `fluidroll_env.envs`: tasks and the Gymnasium shells (single, vector, Stable-Baselines3);
* `fluidroll_env.control`: controllers (feed-forward, PD, trajectory optimisation, trained agents);
* `fluidroll_env.train`: training, hyper-parameter files and sweeps;
* `fluidroll_env.studies`: benchmarking and the paper's study;
* `fluidroll_env.deploy`: exports of a policy to ONNX and C, and the hardware-in-the-loop harness.

The names below are the public API; `make_sb3_env` and `FluidRollVecEnv` need
Stable-Baselines3 and are imported when first used.
"""

import importlib
import importlib.abc
import importlib.metadata
import importlib.util
import sys

from .physics import kernel_cache

kernel_cache.refresh()  # before any kernel loads from numba's cache

from .envs import FluidRollEnv, FluidRollVectorEnv  # noqa: E402
from .envs.registry import fluidroll_ids, fluidroll_spec, register_envs  # noqa: E402
from .physics import EnvSettings, FluidRollParams, IntegratorSettings, Terrain  # noqa: E402

__all__ = [
    "FluidRollEnv", "FluidRollVectorEnv", "FluidRollParams", "EnvSettings", "IntegratorSettings", "Terrain",
    "fluidroll_spec",
    "fluidroll_ids", "make_sb3_env", "FluidRollVecEnv",
]
try:
    __version__ = importlib.metadata.version("fluidroll_env")
except importlib.metadata.PackageNotFoundError:  # a source tree that was never installed
    __version__ = "unknown"

register_envs()

_LAZY = {"make_sb3_env": "fluidroll_env.envs.sb3", "FluidRollVecEnv": "fluidroll_env.envs.sb3"}

MODULE_ALIASES = {
    # the command lines: python -m fluidroll_env.<name>
    "fluidroll_env.paper": "fluidroll_env.studies.paper",
    "fluidroll_env.benchmark": "fluidroll_env.studies.benchmark",
    "fluidroll_env.identify": "fluidroll_env.studies.identify",
    "fluidroll_env.play": "fluidroll_env.envs.play",
    "fluidroll_env.export": "fluidroll_env.deploy.export",
    "fluidroll_env.hil": "fluidroll_env.deploy.hil",
    # module paths of the first release
    "fluidroll_env.sb3": "fluidroll_env.envs.sb3",
    "fluidroll_env.tasks": "fluidroll_env.envs.tasks",
    "fluidroll_env.controllers": "fluidroll_env.control",
}
"""Short names that import the module they point to: the command lines, and the first release's module paths."""


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'fluidroll_env' has no attribute {name!r}")


class _AliasFinder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Imports a name of `MODULE_ALIASES` as a module holding the names of the module it points to."""

    def find_spec(self, fullname, path=None, target=None):
        if fullname not in MODULE_ALIASES:
            return None
        real = importlib.util.find_spec(MODULE_ALIASES[fullname])
        if real is None:
            return None
        spec = importlib.util.spec_from_loader(fullname, self, is_package=real.submodule_search_locations is not None)
        if real.submodule_search_locations is not None:
            spec.submodule_search_locations = list(real.submodule_search_locations)
        return spec

    def create_module(self, spec):
        return None

    def exec_module(self, module):
        real = importlib.import_module(MODULE_ALIASES[module.__name__])
        module.__dict__.update({k: v for k, v in vars(real).items() if not k.startswith("__")})
        module.__doc__ = f"An alias of `{real.__name__}`.\n\n{real.__doc__ or ''}"


if not any(isinstance(f, _AliasFinder) for f in sys.meta_path):
    sys.meta_path.append(_AliasFinder())
