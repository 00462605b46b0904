"""Controllers written outside FluidRoll: whatever ``evaluate.py`` and the benchmark can put in their tables.

`as_controller` turns any of these into a `Controller`:

* a `Controller` instance: itself;
* a `Controller` subclass: an instance made with no arguments;
* a factory, i.e. a class that is not a `Controller` or a function with no required argument:
  it is called once, and what it returns is turned into a controller by these same rules;
* a policy, i.e. a callable of one required argument, ``policy(obs) -> action``, or of two,
  ``policy(obs, info) -> action``: wrapped in `PolicyController`.

`load_controller` finds the object a spec names: ``<module>:<name>`` (an importable module,
e.g. ``my_package.mpc:MPC``) or ``<file>.py:<name>`` (a Python file anywhere, imported under
a name of its own), ``<name>`` possibly dotted (``module:Class.factory``).
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import inspect
import os
import re
import sys

import numpy as np

from .base import Controller

__all__ = ["as_controller", "load_controller", "PolicyController", "is_external_spec"]

_MODULE = re.compile(r"[A-Za-z_][\w]*(\.[A-Za-z_][\w]*)*")
_ATTRIBUTE = _MODULE


def is_external_spec(spec: str) -> bool:
    """Whether ``spec`` has the form ``<module>:<name>`` or ``<file>.py:<name>``."""
    target, sep, attr = spec.rpartition(":")
    return bool(sep) and _ATTRIBUTE.fullmatch(attr) is not None and (
        target.endswith(".py") or _MODULE.fullmatch(target) is not None)


class PolicyController(Controller):
    """A plain callable ``policy(obs) -> action`` (or ``policy(obs, info) -> action``) as a controller.

    The action may be a number, a sequence, a NumPy array or a torch tensor; it must hold one
    finite value (the torque as a fraction of ``max_torque``; the env clips it to [-1, 1]).
    If the policy has a ``reset()`` method, it is called at the start of every episode (a
    recurrent policy clears its state there).
    """

    def __init__(self, policy, name: str, takes_info: bool = False):
        super().__init__()
        self.policy = policy
        self.name = name
        self.takes_info = takes_info

    def reset(self, env) -> None:
        super().reset(env)
        reset = getattr(self.policy, "reset", None)
        if callable(reset):
            reset()

    def act(self, obs, info):
        action = self.policy(obs, info) if self.takes_info else self.policy(obs)
        if hasattr(action, "detach"):  # a torch tensor
            action = action.detach().cpu().numpy()
        try:
            action = np.asarray(action, dtype=np.float32).reshape(-1)
        except (TypeError, ValueError):
            raise ValueError(f"controller {self.name!r} returned {action!r}, not a number") from None
        if action.shape != (1,):
            raise ValueError(f"controller {self.name!r} returned {action.size} values; FluidRoll takes one action "
                             "(the motor torque as a fraction of max_torque)")
        if not np.isfinite(action[0]):
            raise ValueError(f"controller {self.name!r} returned a non-finite action {action[0]!r}")
        return action

    def details(self) -> dict:
        return {"policy": getattr(self.policy, "__qualname__", type(self.policy).__qualname__)}


def _required_arguments(fn) -> int | None:
    """How many positional arguments ``fn`` needs (None if its signature cannot be read)."""
    try:
        signature = inspect.signature(fn)
    except (TypeError, ValueError):
        return None
    kinds = (inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)
    return sum(p.kind in kinds and p.default is inspect.Parameter.empty for p in signature.parameters.values())


def as_controller(obj, name: str | None = None, _depth: int = 0) -> Controller:
    """A `Controller` made from ``obj`` by the rules of the module docstring.

    ``name`` names it in the tables (default: the controller's own name, else the object's
    ``__name__``). Raises ``ValueError`` naming what ``obj`` is when it fits none of the rules.
    """
    label = name or getattr(obj, "__name__", None) or type(obj).__name__
    if isinstance(obj, Controller):
        if name is not None and obj.name == Controller.name:
            obj.name = name
        return obj
    if inspect.isclass(obj):
        try:
            made = obj()
        except TypeError as exc:
            raise ValueError(f"controller {label!r}: the class {obj.__qualname__} must be callable with no "
                             f"arguments ({exc}); pass an instance or a factory instead") from None
        if isinstance(made, Controller):
            if made.name == Controller.name:
                made.name = label
            return made
        return as_controller(made, label, _depth + 1)
    if not callable(obj):
        raise ValueError(f"controller {label!r} is a {type(obj).__name__}: expected a Controller, a Controller "
                         "subclass, a factory of one, or a callable policy(obs) -> action")
    needed = _required_arguments(obj)
    if needed == 0 and _depth < 3:
        return as_controller(obj(), label, _depth + 1)
    if needed in (None, 1, 2):
        return PolicyController(obj, label, takes_info=needed == 2)
    raise ValueError(f"controller {label!r} takes {needed} required arguments; a policy takes obs (and "
                     "optionally info), a factory none")


def _import_file(path: str):
    """Import the Python file ``path`` as a module of its own (its folder first on ``sys.path`` meanwhile)."""
    path = os.path.abspath(path)
    if not os.path.isfile(path):
        raise ValueError(f"controller file {path} does not exist")
    name = "fluidroll_user_" + hashlib.sha256(path.encode()).hexdigest()[:12]
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    sys.path.insert(0, os.path.dirname(path))
    try:
        spec.loader.exec_module(module)
    except Exception as exc:
        del sys.modules[name]
        raise ValueError(f"controller file {path} fails to import: {type(exc).__name__}: {exc}") from None
    finally:
        sys.path.remove(os.path.dirname(path))
    return module


def load_controller(spec: str) -> Controller:
    """The controller that ``<module>:<name>`` or ``<file>.py:<name>`` names (see `as_controller`)."""
    target, _, attr = spec.rpartition(":")
    if target.endswith(".py"):
        module = _import_file(target)
    else:
        try:
            module = importlib.import_module(target)
        except ImportError as exc:
            raise ValueError(f"controller {spec!r}: module {target!r} cannot be imported ({exc}); is it on "
                             "PYTHONPATH? A file can be named as <file>.py:<name>") from None
    obj = module
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise ValueError(f"controller {spec!r}: {target} has no attribute {attr!r}") from None
    return as_controller(obj, spec)
