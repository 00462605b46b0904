"""Controller specs: the strings of ``evaluate.py --controllers`` and `make_controller`.

=====================  ===========================================================
``zero``               T_m = 0 (`ZeroTorque`)
``const:<T>``          constant torque T in mN·m (`ConstantTorque`)
``const:best``         the constant torque that rolls farthest on the episodes (`BestConstantTorque`)
``paper-exp``          the paper's T_m = 0.3 e^(−t/4) mN·m (`PaperExponential`)
``pd[:k=v,...]``       feedback on the core's absolute angle, the task's outer loop (`PDController`)
``pump[:k=v,...]``     energy pumping: lean towards the motion until the energy suffices (`PumpController`)
``optimal[:k=v,...]``  cross-entropy trajectory optimisation on the model (`TrajectoryOptimizer`);
                       ``warm=pump`` starts it from the pumping law instead of ``pd``
``<file>.zip``         a Stable-Baselines3 model, algorithm read from the file (`SB3Agent`)
``<algo>:<file.zip>``  the same with the algorithm given
``<run folder>``       a run of ``train.py`` (zoo layout): its ``best_model.zip``
=====================  ===========================================================
"""

from __future__ import annotations

import os

from ..envs.registry import TASKS
from .agents import SB3_ALGOS, SB3Agent
from .base import ConstantTorque, Controller, PaperExponential, ZeroTorque
from .optimizer import TrajectoryOptimizer
from .pd import PDController
from .planning import BestConstantTorque
from .pump import PumpController

__all__ = ["CONTROLLER_KINDS", "PD_GAINS", "make_controller"]


PD_GAINS = tuple(dict.fromkeys(name for task in TASKS.values() for name in task.baseline_gains))
"""The outer-loop gains of every registered task's classical baseline (options of ``pd``)."""

CONTROLLER_KINDS = (
    "zero", "const:<torque in mN·m>", "const:best", "paper-exp",
    f"pd[:kp=..,kd=..,{','.join(f'{g}=..' for g in PD_GAINS)}]", "pump[:lean=..,margin=..,band=..,kp=..,kd=..]",
    "optimal[:population=..,iterations=..,knots=a/b/..,sigmas=a/b/..,warm=pd|pump|zero]", "<model>.zip",
    "<algo>:<model>.zip",
    "<run folder>",
)
"""The spec forms `make_controller` accepts."""


def _options(spec: str, text: str, allowed: dict) -> dict:
    """Parse ``k=v,k=v`` with each value converted by ``allowed[k]``."""
    out = {}
    for item in filter(None, (s.strip() for s in text.split(","))):
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or key not in allowed:
            raise ValueError(f"controller {spec!r}: bad option {item!r}; options: {', '.join(allowed)}")
        try:
            out[key] = allowed[key](value.strip())
        except ValueError:
            raise ValueError(f"controller {spec!r}: option {key} has a bad value {value!r}") from None
    return out


def _floats(text: str) -> tuple[float, ...]:
    return tuple(float(v) for v in text.split("/"))


def _ints(text: str) -> tuple[int, ...]:
    return tuple(int(v) for v in text.split("/"))


def _warm_start(text: str):
    """The warm start of ``optimal``: ``pd``, ``pump`` or ``zero`` (no warm start)."""
    starts = {"pd": lambda: "pd", "pump": PumpController, "zero": lambda: None}
    if text not in starts:
        raise ValueError(text)
    return starts[text]()


def make_controller(spec: str, *, seed: int = 0, progress: bool = False, device: str = "cpu") -> Controller:
    """The controller a spec string names (see the module docstring and `CONTROLLER_KINDS`).

    Args:
        spec: e.g. ``"const:0.27"``, ``"pd"``, ``"optimal:population=64"``, ``"ppo:agent.zip"``.
        seed: random seed of controllers that draw numbers (``optimal``).
        progress: let controllers that take long show a progress bar.
        device: torch device of SB3 agents.

    Raises:
        ValueError: an unknown or malformed spec (the message lists the valid kinds), a missing
            agent file, or one that cannot be loaded.
    """
    if not isinstance(spec, str) or not spec.strip():
        raise ValueError(f"controller spec must be a non-empty string, got {spec!r}; "
                         f"valid kinds: {', '.join(CONTROLLER_KINDS)}")
    spec = spec.strip()
    kind, sep, arg = spec.partition(":")
    if spec == "zero":
        return ZeroTorque()
    if spec == "paper-exp":
        return PaperExponential()
    if kind == "const" and sep:
        if arg == "best":
            return BestConstantTorque()
        try:
            value = float(arg)
        except ValueError:
            raise ValueError(f"controller {spec!r}: const needs a torque in mN·m or 'best', got {arg!r}") from None
        return ConstantTorque(value)
    if kind == "pd":
        opts = _options(spec, arg, {"kp": float, "kd": float, **dict.fromkeys(PD_GAINS, float)})
        renamed = {"kp": "kp_mNm", "kd": "kd_mNm"}
        ctrl = PDController(**{renamed.get(k, k): v for k, v in opts.items()})
        ctrl.name = spec
        return ctrl
    if kind == "pump":
        opts = _options(spec, arg, {"lean": float, "margin": float, "band": float, "kp": float, "kd": float})
        renamed = {"kp": "kp_mNm", "kd": "kd_mNm"}
        ctrl = PumpController(**{renamed.get(k, k): v for k, v in opts.items()})
        ctrl.name = spec
        return ctrl
    if kind == "optimal":
        opts = _options(spec, arg, {"population": int, "iterations": int, "knots": _ints, "sigmas": _floats,
                                    "elite_fraction": float, "smoothing": float, "seed": int, "warm": _warm_start})
        if "knots" in opts and "sigmas" not in opts:
            default = TrajectoryOptimizer().sigmas
            opts["sigmas"] = tuple(default[min(i, len(default) - 1)] for i in range(len(opts["knots"])))
        opts.setdefault("seed", seed)
        if "warm" in opts:
            opts["warm_start"] = opts.pop("warm")
        ctrl = TrajectoryOptimizer(progress=progress, **opts)
        ctrl.name = spec
        return ctrl
    if sep and kind.lower() in SB3_ALGOS and arg:
        return SB3Agent(arg, algo=kind.lower(), name=spec, device=device)
    if spec.endswith(".zip") or os.path.isdir(spec) or os.sep in spec or "/" in spec:
        return SB3Agent(spec, name=spec, device=device)
    raise ValueError(f"unknown controller {spec!r}; valid kinds: {', '.join(CONTROLLER_KINDS)}")
