"""Controller specs: the strings of ``evaluate.py --controllers`` and `make_controller`.

=====================  ===========================================================
``zero``               T_m = 0 (`ZeroTorque`)
``const:<T>``          constant torque T in mN·m (`ConstantTorque`)
``const:best``         the constant torque that rolls farthest on the episodes (`BestConstantTorque`)
``paper-exp``          the paper's T_m = 0.3 e^(−t/4) mN·m (`PaperExponential`)
``pd[:k=v,...]``       feedback on the core's absolute angle, the task's outer loop (`PDController`)
``pd-estimator[:...]`` the same on the state a particle filter estimates from the sensors (``particles=``);
                       ``pd`` itself does so on an env that observes its sensors
``pd-raw[:k=v,...]``   the same on the raw sensor readings
``best-plan[:k=v,..]`` the best plan found by trajectory optimisation on the model, restarted
                       from several warm starts: a lower bound on the optimum (`TrajectoryOptimizer`)
``optimal[:k=v,...]``  the same as ``best-plan`` (its older name)
``pump[:k=v,...]``     energy pumping: lean towards the motion until the energy suffices (`PumpController`)
``<file>.zip``         a Stable-Baselines3 model, algorithm read from the file (`SB3Agent`)
``<algo>:<file.zip>``  the same with the algorithm given
``<run folder>``       a run of ``train.py`` (zoo layout): its ``best_model.zip``
``<file>.onnx``        a policy exported by ``python -m fluidroll_env.export`` to ONNX (`OnnxPolicy`)
``c:<folder>``         a C export of it, compiled with the system's C compiler (`CPolicy`)
``<module>:<name>``    a controller written anywhere: a `Controller` subclass or instance, a factory,
``<file>.py:<name>``   or a callable ``policy(obs) -> action`` (`fluidroll_env.control.external`)
=====================  ===========================================================
"""

from __future__ import annotations

import os

from .agents import SB3_ALGOS, SB3Agent
from .base import ConstantTorque, Controller, PaperExponential, ZeroTorque
from .exported import CPolicy, OnnxPolicy
from .external import is_external_spec, load_controller
from .optimizer import TrajectoryOptimizer
from .pd_spec import PD_KINDS, make_pd, pd_gains
from .pd_spec import parse_options as _options
from .planning import BestConstantTorque
from .pump import PumpController

__all__ = ["CONTROLLER_KINDS", "pd_gains", "make_controller"]


CONTROLLER_KINDS = (
    "zero", "const:<torque in mN·m>", "const:best", "paper-exp",
    f"pd[:kp=..,kd=..,{','.join(f'{g}=..' for g in pd_gains())}]", "pd-estimator[:...,particles=..]", "pd-raw[:...]",
    "pump[:lean=..,margin=..,band=..,kp=..,kd=..]",
    "best-plan[:population=..,iterations=..,knots=a/b/..,sigmas=a/b/..,warm_starts=pd/const:best/random/pump/zero]",
    "optimal (= best-plan)", "<model>.zip", "<algo>:<model>.zip", "<export>.onnx", "c:<export folder>",
    "<run folder>", "<module>:<name>", "<file>.py:<name>",
)
"""The spec forms `make_controller` accepts."""


def _floats(text: str) -> tuple[float, ...]:
    return tuple(float(v) for v in text.split("/"))


def _ints(text: str) -> tuple[int, ...]:
    return tuple(int(v) for v in text.split("/"))


def make_controller(spec: str, *, seed: int = 0, progress: bool = False, device: str = "cpu") -> Controller:
    """The controller a spec string names (see the module docstring and `CONTROLLER_KINDS`).

    Args:
        spec: e.g. ``"const:0.27"``, ``"pd"``, ``"best-plan:population=64"``, ``"ppo:agent.zip"``.
        seed: random seed of controllers that draw numbers (``best-plan``).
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
    if kind in PD_KINDS:
        return make_pd(spec, seed=seed)
    if kind == "pump":
        opts = _options(spec, arg, {"lean": float, "margin": float, "band": float, "kp": float, "kd": float})
        renamed = {"kp": "kp_mNm", "kd": "kd_mNm"}
        ctrl = PumpController(**{renamed.get(k, k): v for k, v in opts.items()})
        ctrl.name = spec
        return ctrl
    if kind in ("best-plan", "optimal"):
        opts = _options(spec, arg, {"population": int, "iterations": int, "knots": _ints, "sigmas": _floats,
                                    "elite_fraction": float, "smoothing": float, "seed": int,
                                    "warm_starts": lambda text: tuple(text.split("/"))})
        if "knots" in opts and "sigmas" not in opts:
            default = TrajectoryOptimizer().sigmas
            opts["sigmas"] = tuple(default[min(i, len(default) - 1)] for i in range(len(opts["knots"])))
        opts.setdefault("seed", seed)
        ctrl = TrajectoryOptimizer(progress=progress, **opts)
        ctrl.name = spec
        return ctrl
    if kind == "c" and sep and arg:  # before the <module>:<name> form, which "c:folder" also has
        return CPolicy(arg, name=spec)
    if spec.endswith(".onnx"):
        return OnnxPolicy(spec, name=spec)
    if sep and kind.lower() in SB3_ALGOS and arg:
        return SB3Agent(arg, algo=kind.lower(), name=spec, device=device)
    if is_external_spec(spec):
        return load_controller(spec)
    if spec.endswith(".zip") or os.path.isdir(spec) or os.sep in spec or "/" in spec:
        return SB3Agent(spec, name=spec, device=device)
    raise ValueError(f"unknown controller {spec!r}; valid kinds: {', '.join(CONTROLLER_KINDS)}")
