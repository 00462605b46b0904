"""The settings of a FluidRoll environment apart from the rolling body's physics.

`EnvSettings` is the one place where the env options (the control step, the torque scale,
the torque cost, the start noise, the integrator, the terrain, and the prototype's hardware:
action latency, the motor model, the sensors) are defined, defaulted and validated. The single
env, the vector env, the SB3 adapter, the simulator and the planners all take one `EnvSettings`
value; ``gym.make(id, dt=0.01)`` builds it from keyword arguments with
`EnvSettings.from_kwargs`. `IntegratorSettings` is its nested value for the integrator.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from .terrain import Terrain

__all__ = [
    "EnvSettings", "IntegratorSettings", "INTEGRATOR_METHODS", "RUNTIME_SETTABLE", "check_number", "MOTORS",
    "OBSERVATIONS", "RANDOMIZABLE_SETTINGS", "MAX_ACTION_DELAY_STEPS", "MAX_SENSOR_DELAY_STEPS", "delay_split",
]

INTEGRATOR_METHODS = {"auto": 0, "rk4": 1, "dopri5": 2}
"""The integrator methods by name, with the code the compiled kernels read."""
MOTORS = ("torque", "dc")
"""Motor models: the paper's ideal torque source, or a DC motor with a speed limit (docs/prototype.md)."""
OBSERVATIONS = ("state", "sensors")
"""What the env observes: the exact state (the paper's model), or what the prototype's sensors measure."""
MAX_ACTION_DELAY_STEPS = 4
"""Longest action latency, in control steps."""
MAX_SENSOR_DELAY_STEPS = 4
"""Longest sensor latency, in control steps."""
NO_LOAD_SPEED = 480.66
"""rad/s: 4 590 min⁻¹, the no-load speed of the FAULHABER 0816 K 003 SR at the voltage where its stall torque
is 0.4 mN·m (see `EnvSettings`)."""
ENCODER_RESOLUTION = 0.007 / 64.0
"""1.09375e-4 m: 64 counts per revolution of the 7 mm ball screw (see `EnvSettings`)."""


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

    ======================= ============ ============ =======================================================
    field                   unit         default      meaning
    ======================= ============ ============ =======================================================
    ``dt``                  s            0.02         control step: the motor command is held over it
    ``max_torque``          N·m          0.4e-3       motor torque at action 1 (actions are fractions of it)
    ``ctrl_cost_weight``    reward per s 0.0          weight of the torque cost −w a² dt of the distance task
    ``reset_noise_scale``   rad, rad/s   0.05         half-width of the uniform start noise on φ, θ̇ and γ̇
    ``integrator``          –            "auto"       an `IntegratorSettings` (or a dict of its fields)
    ``terrain``             –            flat         the `Terrain` under the robot (or a dict such as
                                                      ``{"slope": 0.1}``), docs/model.md §11; tasks that
                                                      draw their own terrain refuse any other than flat
    ``motor``               –            "torque"     ``"torque"``: the action is the torque (the paper's
                                                      ideal source); ``"dc"``: the action is the voltage
                                                      fraction u of a DC motor, T = T_stall (|u| − ω/ω_0)
    ``observation``         –            "state"      ``"state"``: the exact state; ``"sensors"``: gyro,
                                                      accelerometer, Hall ring, rod encoder, last command
    ``action_delay``        s            0.0          latency from command to motor, up to 4 control steps
                                                      (fractions of a step split it exactly)
    ``stall_torque``        N·m          None         T_stall of the DC motor (None: ``max_torque``)
    ``no_load_speed``       rad/s        480.66       ω_0 of the DC motor, at the screw
    ``motor_time_constant`` s            0.0          first-order lag of the applied voltage (0: none)
    ``gyro_noise``          rad/s        0.01         standard deviation of the gyro's white noise
    ``gyro_bias``           rad/s        0.02         standard deviation of the gyro's per-episode bias
    ``tilt_noise``          rad          0.02         standard deviation of the accelerometer's tilt noise
    ``hall_sensors``        –            16           Hall sensors evenly spaced round the pipe
    ``encoder_resolution``  m            1.09375e-4   rod encoder step (0: exact)
    ``sensor_delay``        s            0.0          sensor latency, rounded to whole control steps (≤ 4)
    ======================= ============ ============ =======================================================

    The motor and sensor options act only with ``motor="dc"`` and ``observation="sensors"``;
    with every option at its default the env is the paper's model exactly (docs/prototype.md).
    Their defaults describe a plausible prototype of the paper's robot:

    * DC motor: the FAULHABER DC-Micromotor 0816 K 003 SR (8 mm, 3 V; datasheet "Series
      0816 ... SR", values at 22 °C: stall torque 1.15 mN·m, no-load speed 13 250 min⁻¹,
      speed-torque gradient 11 475 min⁻¹/mN·m, terminal resistance 5.4 Ω, rotor inductance
      53 µH) on the ball screw, its driver limited to the voltage at which the stall torque is
      ``max_torque`` = 0.4 mN·m. The gradient does not depend on the voltage, so
      ω_0 = 0.4 mN·m × 11 475 min⁻¹/mN·m = 4 590 min⁻¹ = 480.66 rad/s. Its electrical time
      constant L/R = 53 µH / 5.4 Ω ≈ 10 µs is far below the control step, hence no lag.
    * Gyro and accelerometer: an InvenSense MPU-6050 (datasheet PS-MPU-6000A-00 rev. 3.4: gyro
      total noise 0.05 °/s rms at 100 Hz bandwidth, initial zero-rate offset ±20 °/s;
      accelerometer noise 400 µg/√Hz). The defaults are ten times the datasheet's noise
      (0.01 rad/s ≈ 0.57 °/s, 0.02 rad ≈ 1.1°) for the vibration of pump and motor, and a
      residual bias of 0.02 rad/s ≈ 1.1 °/s after the start-up calibration.
    * 16 Hall switches round the pipe, 22.5° apart, each seeing the magnetic core within
      ±11.25° (±2.6 cm at r = 0.131 m), so that exactly one fires at any time.
    * The rod encoder counts 64 steps per revolution of the 7 mm screw (a 16-line two-channel
      encoder read in quadrature): 0.109 mm.

    Every numeric option except ``hall_sensors`` (and the first five) can be drawn per episode
    with ``randomize`` (`RANDOMIZABLE_SETTINGS`). Every env class takes these as keyword
    arguments (``gym.make("FluidRoll-v0", dt=0.01)``) or as one value
    (``settings=EnvSettings(dt=0.01)``). Invalid values raise ``ValueError`` naming the field;
    unknown names raise ``TypeError`` listing the valid ones.
    """

    dt: float = 0.02
    max_torque: float = 0.4e-3
    ctrl_cost_weight: float = 0.0
    reset_noise_scale: float = 0.05
    integrator: IntegratorSettings = field(default_factory=IntegratorSettings)
    terrain: Terrain = field(default_factory=Terrain.flat)
    motor: str = "torque"
    observation: str = "state"
    action_delay: float = 0.0
    stall_torque: float | None = None
    no_load_speed: float = NO_LOAD_SPEED
    motor_time_constant: float = 0.0
    gyro_noise: float = 0.01
    gyro_bias: float = 0.02
    tilt_noise: float = 0.02
    hall_sensors: int = 16
    encoder_resolution: float = ENCODER_RESOLUTION
    sensor_delay: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "dt", check_number("dt", self.dt))
        object.__setattr__(self, "max_torque", check_number("max_torque", self.max_torque))
        for name in ("ctrl_cost_weight", "reset_noise_scale"):
            object.__setattr__(self, name, check_number(name, getattr(self, name), inclusive=True))
        object.__setattr__(self, "integrator", IntegratorSettings.coerce(self.integrator))
        object.__setattr__(self, "terrain", Terrain.coerce(self.terrain))
        for name, choices in (("motor", MOTORS), ("observation", OBSERVATIONS)):
            if getattr(self, name) not in choices:
                raise ValueError(f"{name} must be one of {choices}, got {getattr(self, name)!r}")
        if self.stall_torque is not None:
            object.__setattr__(self, "stall_torque", check_number("stall_torque", self.stall_torque))
        object.__setattr__(self, "no_load_speed", check_number("no_load_speed", self.no_load_speed))
        for name in ("action_delay", "motor_time_constant", "gyro_noise", "gyro_bias", "tilt_noise",
                     "encoder_resolution", "sensor_delay"):
            object.__setattr__(self, name, check_number(name, getattr(self, name), inclusive=True))
        hall = self.hall_sensors
        if isinstance(hall, bool) or not isinstance(hall, (int, np.integer)) or not 1 <= hall <= 1_000_000:
            raise ValueError(f"hall_sensors must be an integer from 1 to 1000000, got {hall!r}")
        object.__setattr__(self, "hall_sensors", int(hall))
        for name, most in (("action_delay", MAX_ACTION_DELAY_STEPS), ("sensor_delay", MAX_SENSOR_DELAY_STEPS)):
            if getattr(self, name) > most * self.dt * (1.0 + 1e-9):
                raise ValueError(f"{name} must be at most {most} control steps ({most * self.dt:g} s at "
                                 f"dt={self.dt:g}), got {getattr(self, name)!r}")

    @property
    def uses_hardware(self) -> bool:
        """True if any prototype option is on (a DC motor, sensors, or a latency): the kernel's hardware path."""
        return self.motor != "torque" or self.observation != "state" or self.action_delay > 0.0

    @property
    def motor_stall_torque(self) -> float:
        """T_stall of the DC motor (N·m): ``stall_torque``, or ``max_torque`` when that is None."""
        return self.max_torque if self.stall_torque is None else self.stall_torque

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """The names of the settings, in order."""
        return _SETTING_NAMES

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
            if not set(overrides).difference(_SETTING_NAMES):  # a copy with some fields changed, validated again
                return dataclasses.replace(settings, **overrides)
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


_SETTING_NAMES = tuple(f.name for f in dataclasses.fields(EnvSettings))

RUNTIME_SETTABLE = ("max_torque", "ctrl_cost_weight", "reset_noise_scale")
"""Settings that may change between steps of a running env (the SB3 adapter's ``set_attr``)."""

RANDOMIZABLE_SETTINGS = ("action_delay", "stall_torque", "no_load_speed", "motor_time_constant", "gyro_noise",
                         "gyro_bias", "tilt_noise", "encoder_resolution", "sensor_delay")
"""Settings that ``randomize`` may draw per robot and episode, like the physical parameters."""


def delay_split(delay: float, dt: float) -> tuple[int, float]:
    """A latency of ``delay`` s as (whole control steps k, fraction f of a step): delay = (k + f) dt, 0 ≤ f < 1.

    Within 1e-9 of a whole number of steps it is that number (f = 0), so that a delay of one
    step written as 0.02 s at dt = 0.02 s is one step exactly.
    """
    steps = delay / dt
    whole = round(steps)
    if abs(steps - whole) <= 1e-9 * max(1.0, steps):
        return int(whole), 0.0
    k = math.floor(steps)
    return int(k), steps - k
