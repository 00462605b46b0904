"""The settings of a FluidRoll environment that are not physical parameters of the robot.

`EnvSettings` is the one place where the env options (the control step, the torque scale,
the torque cost, the start noise, the integrator, the terrain) are defined, defaulted and validated. The
single env, the vector env, the SB3 adapter, the simulator and the planners all take one
`EnvSettings` value; ``gym.make(id, dt=0.01)`` builds it from keyword arguments with
`EnvSettings.from_kwargs`. `IntegratorSettings` is its nested value for the integrator.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from .terrain import Terrain

__all__ = ["EnvSettings", "IntegratorSettings", "INTEGRATOR_METHODS", "RUNTIME_SETTABLE", "check_number"]

INTEGRATOR_METHODS = {"auto": 0, "rk4": 1, "dopri5": 2}
"""The integrator methods by name, with the code the compiled kernels read."""


def check_number(name: str, value, *, minimum: float = 0.0, inclusive: bool = False) -> float:
    """``value`` as a float if it is a finite real number above ``minimum`` (or equal, if ``inclusive``).

    Raises ``ValueError`` naming ``name`` and the rule otherwise.
    """
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))
    if ok:
        value = float(value)
        ok = math.isfinite(value) and (value >= minimum if inclusive else value > minimum)
    if not ok:
        rule = f">= {minimum:g}" if inclusive else f"> {minimum:g}"
        raise ValueError(f"{name} must be a finite number {rule}, got {value!r}")
    return value


@dataclass(frozen=True)
class IntegratorSettings:
    """How the body's ODE is integrated inside a control step.

    ========== ========= ===========================================================================
    field      default   meaning
    ========== ========= ===========================================================================
    ``method`` "auto"    ``"rk4"`` (fixed substeps), ``"dopri5"`` (adaptive Dormand–Prince 5(4)),
                         or ``"auto"``: dopri5 for the ``pipe_reynolds_speed="pump"`` variant, else rk4
    ``h_max``  2.5e-3    largest RK4 substep (s)
    ``rtol``   1e-10     relative error tolerance of dopri5
    ``atol``   1e-10     absolute error tolerance of dopri5 (rad, rad/s)
    ========== ========= ===========================================================================
    """

    method: str = "auto"
    h_max: float = 2.5e-3
    rtol: float = 1e-10
    atol: float = 1e-10

    def __post_init__(self) -> None:
        if self.method not in INTEGRATOR_METHODS:
            raise ValueError(f"integrator method must be one of {sorted(INTEGRATOR_METHODS)}, got {self.method!r}")
        for name in ("h_max", "rtol", "atol"):
            object.__setattr__(self, name, check_number(f"integrator {name}", getattr(self, name)))

    @property
    def code(self) -> int:
        """The method's code in the compiled kernels (0 auto, 1 rk4, 2 dopri5)."""
        return INTEGRATOR_METHODS[self.method]

    @classmethod
    def coerce(cls, value) -> IntegratorSettings:
        """An `IntegratorSettings` from itself, a mapping of its fields, or a method name."""
        if isinstance(value, cls):
            return value
        if isinstance(value, str):
            return cls(method=value)
        if isinstance(value, Mapping):
            unknown = sorted(set(value) - {f.name for f in dataclasses.fields(cls)})
            if unknown:
                raise ValueError(f"unknown integrator setting(s) {unknown}; valid: method, h_max, rtol, atol")
            return cls(**dict(value))
        raise ValueError(f"integrator must be an IntegratorSettings, a dict of its fields or a method name, "
                         f"got {value!r}")


@dataclass(frozen=True)
class EnvSettings:
    """The options of a FluidRoll environment, apart from the physics (`FluidRollParams`) and the task.

    ===================== ================= ========== =========================================================
    field                 unit              default    meaning
    ===================== ================= ========== =========================================================
    ``dt``                s                 0.02       control step: the motor torque is held over it
    ``max_torque``        N·m               0.4e-3     motor torque at action 1 (actions are fractions of it)
    ``ctrl_cost_weight``  reward per s      0.0        weight of the torque cost −w a² dt of the distance task
    ``reset_noise_scale`` rad, rad/s        0.05       half-width of the uniform start noise on φ, θ̇ and γ̇
    ``integrator``        –                 "auto"     an `IntegratorSettings` (or a dict of its fields)
    ``terrain``           –                 flat       the `Terrain` under the robot (or a dict such as
                                                       ``{"slope": 0.1}``), docs/model.md §11; tasks that
                                                       draw their own terrain refuse any other than flat
    ===================== ================= ========== =========================================================

    Every env class takes these as keyword arguments (``gym.make("FluidRoll-v0", dt=0.01)``) or
    as one value (``settings=EnvSettings(dt=0.01)``). Invalid values raise ``ValueError`` naming
    the field; unknown names raise ``TypeError`` listing the valid ones.
    """

    dt: float = 0.02
    max_torque: float = 0.4e-3
    ctrl_cost_weight: float = 0.0
    reset_noise_scale: float = 0.05
    integrator: IntegratorSettings = field(default_factory=IntegratorSettings)
    terrain: Terrain = field(default_factory=Terrain.flat)

    def __post_init__(self) -> None:
        object.__setattr__(self, "dt", check_number("dt", self.dt))
        object.__setattr__(self, "max_torque", check_number("max_torque", self.max_torque))
        for name in ("ctrl_cost_weight", "reset_noise_scale"):
            object.__setattr__(self, name, check_number(name, getattr(self, name), inclusive=True))
        object.__setattr__(self, "integrator", IntegratorSettings.coerce(self.integrator))
        object.__setattr__(self, "terrain", Terrain.coerce(self.terrain))

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """The names of the settings, in order."""
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def from_kwargs(cls, settings: EnvSettings | Mapping | None = None, **overrides) -> EnvSettings:
        """``settings`` (an `EnvSettings`, a mapping of its fields, or None for the defaults) with ``overrides``.

        Raises ``TypeError`` listing the valid names for an unknown one.
        """
        if settings is None:
            base = {}
        elif isinstance(settings, cls):
            if not overrides:
                return settings
            base = {f: getattr(settings, f) for f in cls.field_names()}
        elif isinstance(settings, Mapping):
            base = dict(settings)
        else:
            raise ValueError(f"settings must be an EnvSettings or a dict of its fields, got {settings!r}")
        merged = {**base, **overrides}
        unknown = sorted(set(merged) - set(cls.field_names()))
        if unknown:
            raise TypeError(f"unknown env setting(s) {unknown}; valid: {', '.join(cls.field_names())}")
        return cls(**merged)

    def replace(self, **changes) -> EnvSettings:
        """A copy with the given settings changed (validated; unknown names raise ``TypeError``)."""
        return self.from_kwargs(self, **changes)

    def to_dict(self) -> dict:
        """The settings as plain values (the integrator and the terrain as dicts), for configs and JSON."""
        out = {f: getattr(self, f) for f in self.field_names()}
        out["integrator"] = dataclasses.asdict(self.integrator)
        out["terrain"] = self.terrain.to_dict()
        return out


RUNTIME_SETTABLE = ("max_torque", "ctrl_cost_weight", "reset_noise_scale")
"""Settings that may change between steps of a running env (the SB3 adapter's ``set_attr``)."""
