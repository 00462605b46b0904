"""Controllers for FluidRoll: the paper's feed-forward inputs, classical baselines, a trajectory
optimiser on the model itself, and trained Stable-Baselines3 agents.

* `base`: the `Controller` interface and the feed-forward laws (`ZeroTorque`, `ConstantTorque`,
  `PaperExponential`);
* `pd`: the classical feedback baseline (`PDController`);
* `pump`: the energy-pumping law for terrain (`PumpController`);
* `planning`: batched rollouts on clones of the env's core, and `BestConstantTorque`;
* `optimizer`: `TrajectoryOptimizer` (``best-plan``), the best plan found per episode, a lower bound on
  the optimum;
* `agents`: SB3 model files and run folders (`SB3Agent`);
* `specs`: the spec strings of ``evaluate.py`` (`make_controller`);
* `exported`: policies exported to ONNX or C (`OnnxPolicy`, `CPolicy`);
* `external`: controllers written outside the package (`as_controller`, `load_controller`);
* `rollout`: running a controller through an episode (`run_episode`, `Trajectory`).
"""

from .agents import SB3_ALGOS, SB3Agent, detect_algorithm, resolve_agent
from .base import ConstantTorque, Controller, PaperExponential, ZeroTorque
from .exported import CPolicy, OnnxPolicy, compile_c
from .external import PolicyController, as_controller, load_controller
from .optimizer import TrajectoryOptimizer
from .pd import PDController
from .planning import (
    BestConstantTorque,
    ConstantScan,
    as_float32_actions,
    best_constant_torque,
    closed_loop_actions,
    core_of,
    episode_horizon,
    episode_starts,
    rollout_returns,
)
from .pump import PumpController
from .rollout import Trajectory, run_episode
from .specs import CONTROLLER_KINDS, make_controller

__all__ = [
    "Controller", "ZeroTorque", "ConstantTorque", "PaperExponential", "BestConstantTorque", "PDController",
    "PumpController", "TrajectoryOptimizer", "SB3Agent", "ConstantScan", "make_controller", "CONTROLLER_KINDS",
    "SB3_ALGOS",
    "best_constant_torque", "episode_starts", "episode_horizon", "rollout_returns", "closed_loop_actions",
    "as_float32_actions", "core_of", "detect_algorithm", "resolve_agent", "run_episode", "Trajectory",
    "as_controller", "load_controller", "PolicyController", "OnnxPolicy", "CPolicy", "compile_c",
]
