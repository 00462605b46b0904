"""Physical parameters of the fluid-actuated rolling robot (the paper's Table I).

`FluidRollParams` is a frozen value: build one, override fields with
``dataclasses.replace`` (or keyword arguments), and pass it explicitly to every
core call. Quantities derived from the parameters (areas, the apparent core
mass, the rod's acceleration gain) are computed properties, never stored, so
they can never go stale when a field is overridden.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import numpy as np

__all__ = ["FluidRollParams", "kernel_parameters"]

PIPE_REYNOLDS_SPEEDS = ("core", "pump")
HEAD_LOSS_FORMS = ("paper", "force")


@dataclass(frozen=True)
class FluidRollParams:
    """Every parameter of the FluidRoll model, with the paper's defaults.

    ============================ ========== ============ ============== =====================================
    field                        symbol     unit         default        meaning
    ============================ ========== ============ ============== =====================================
    ``body_mass``                M_b        kg           1.0            carrier mass without the core
    ``core_mass``                m_c        kg           0.25           mass of the spherical core
    ``body_radius``              R          m            0.145          rolling radius of the carrier
    ``pipe_radius``              r          m            0.131          radius of the core's circular path
    ``body_inertia``             I_b        kg·m²        0.0140         carrier inertia about its centre
    ``gravity``                  g          m/s²         9.8            gravitational acceleration
    ``core_diameter``            D_c        m            0.028          diameter of the core
    ``pipe_length``              L_P        m            0.411          length of the circular pipe
    ``bend_loss_coefficient``    K_b        –            0.2            return-bend resistance coefficient
    ``drag_coefficient``         C_D        –            0.8            drag coefficient of the core
    ``fluid_density``            ρ_f        kg/m³        1000           density of the working fluid
    ``fluid_viscosity``          μ_f        kg/(m·s)     1.81e-3        dynamic viscosity of the fluid
    ``rod_mass``                 m_L        kg           0.2            mass of the pump rod and joint
    ``rod_friction``             μ_L        –            0.75           screw/rod friction coefficient
    ``screw_efficiency``         η          –            0.96           ball-screw efficiency
    ``screw_lead``               ℓ          m            0.007          ball-screw lead
    ``stroke_length``            L_T        m            0.05           stroke of the cylinder rod
    ``rod_diameter``             D_1        m            0.0047         diameter of the cylinder rod
    ``piston_diameter``          D_2        m            0.0097         diameter of the piston
    ``injection_line_diameter``  D_il       m            0.00635        diameter of the injection line
    ``injection_line_length``    L_IL       m            0.145          length of the injection line
    ``expansion_loss_coefficient`` K_S.E.   –            0.9            sudden-expansion loss coefficient
    ``injection_port_angle``     γ_il       rad          0.17453 (10°)  angle of the injection port
    ``injection_line_height``    Z_il       m            0.0            height of the injection line port
    ``pipe_port_height``         Z_p        m            0.0            height of the pipe port
    ``reynolds_min``             Re_min     –            1.0            floor guarding f = 64/Re at rest
    ``pipe_reynolds_speed``      –          –            "core"         speed in Re_p: "core" or "pump"
    ``head_loss``                –          –            "paper"        head-loss form: "paper" or "force"
    ============================ ========== ============ ============== =====================================

    Derived quantities (properties): ``core_area`` A_c = π(R − r)² (m²),
    ``core_volume`` v_c = 4π(R − r)³/3 (m³), ``apparent_core_mass``
    m' = m_c − ρ_f v_c (kg), ``rod_acceleration_gain`` k_rod = 2πη / (m_L ℓ (1 + μ_L))
    (m/s² per N·m), ``injection_line_area`` and the two cylinder areas (m²).

    Invalid values raise ``ValueError`` naming the field and the rule it breaks:
    masses, lengths, diameters, density, viscosity and gravity must be > 0;
    0 < r < R; D_1 < D_2; 0 < η ≤ 1; m' > 0 (the core must sink); the inertia,
    loss and friction coefficients must be ≥ 0; ``reynolds_min`` > 0; every
    number finite; the two model switches one of their listed values.

    Example:
        >>> from fluidroll_env import FluidRollParams
        >>> p = FluidRollParams(core_mass=0.3)
        >>> round(p.apparent_core_mass, 4)
        0.2885
    """

    body_mass: float = 1.0
    core_mass: float = 0.25
    body_radius: float = 0.145
    pipe_radius: float = 0.131
    body_inertia: float = 0.0140
    gravity: float = 9.8
    core_diameter: float = 0.028
    pipe_length: float = 0.411
    bend_loss_coefficient: float = 0.2
    drag_coefficient: float = 0.8
    fluid_density: float = 1000.0
    fluid_viscosity: float = 1.81e-3
    rod_mass: float = 0.2
    rod_friction: float = 0.75
    screw_efficiency: float = 0.96
    screw_lead: float = 0.007
    stroke_length: float = 0.05
    rod_diameter: float = 0.0047
    piston_diameter: float = 0.0097
    injection_line_diameter: float = 0.00635
    injection_line_length: float = 0.145
    expansion_loss_coefficient: float = 0.9
    injection_port_angle: float = math.radians(10.0)
    injection_line_height: float = 0.0
    pipe_port_height: float = 0.0
    reynolds_min: float = 1.0
    pipe_reynolds_speed: str = "core"
    head_loss: str = "paper"

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name in _CHOICES:
                if not isinstance(value, str) or value not in _CHOICES[f.name]:
                    raise ValueError(
                        f"FluidRollParams.{f.name} must be one of {_CHOICES[f.name]}, got {value!r}"
                    )
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
                raise ValueError(f"FluidRollParams.{f.name} must be a real number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"FluidRollParams.{f.name} must be finite, got {value!r}")
            # Store plain floats so that params hash, compare and serialise predictably.
            object.__setattr__(self, f.name, float(value))
            if f.name in _POSITIVE and not value > 0:
                raise ValueError(f"FluidRollParams.{f.name} must be > 0, got {value!r}")
            if f.name in _NON_NEGATIVE and not value >= 0:
                raise ValueError(f"FluidRollParams.{f.name} must be >= 0, got {value!r}")
        if not self.pipe_radius < self.body_radius:
            raise ValueError(
                "FluidRollParams.pipe_radius must be < body_radius (0 < r < R), got "
                f"pipe_radius={self.pipe_radius!r}, body_radius={self.body_radius!r}"
            )
        if not self.rod_diameter < self.piston_diameter:
            raise ValueError(
                "FluidRollParams.rod_diameter must be < piston_diameter (D_1 < D_2), got "
                f"rod_diameter={self.rod_diameter!r}, piston_diameter={self.piston_diameter!r}"
            )
        if not self.screw_efficiency <= 1.0:
            raise ValueError(
                f"FluidRollParams.screw_efficiency must be <= 1 (0 < η ≤ 1), got {self.screw_efficiency!r}"
            )
        if not self.apparent_core_mass > 0:
            raise ValueError(
                "FluidRollParams.core_mass must exceed the displaced fluid mass "
                f"ρ_f·v_c = {self.fluid_density * self.core_volume:.6g} kg so that the core sinks "
                f"(apparent mass m' > 0), got core_mass={self.core_mass!r}"
            )

    # -- derived quantities (never stored) ---------------------------------
    @property
    def core_area(self) -> float:
        """A_c = π (R − r)², the core's cross-section area in the pipe (m²), Eq. (11)."""
        return math.pi * (self.body_radius - self.pipe_radius) ** 2

    @property
    def core_volume(self) -> float:
        """v_c = 4π (R − r)³ / 3, the fluid volume the core displaces (m³), Eq. (12)."""
        return 4.0 * math.pi * (self.body_radius - self.pipe_radius) ** 3 / 3.0

    @property
    def apparent_core_mass(self) -> float:
        """m' = m_c − ρ_f v_c, the core's mass less its buoyancy (kg), Eq. (22)."""
        return self.core_mass - self.fluid_density * self.core_volume

    @property
    def rod_acceleration_gain(self) -> float:
        """k_rod = 2πη / (m_L ℓ (1 + μ_L)): rod acceleration per unit motor torque (m/s² per N·m), Eq. (8)."""
        return 2.0 * math.pi * self.screw_efficiency / (
            self.rod_mass * self.screw_lead * (1.0 + self.rod_friction)
        )

    @property
    def injection_line_area(self) -> float:
        """A_il = π D_il² / 4 (m²)."""
        return math.pi * self.injection_line_diameter**2 / 4.0

    @property
    def cylinder_area_extend(self) -> float:
        """A_cl while the rod extends (stroke +1): π D_2² / 4 (m²), Eq. (9)."""
        return math.pi * self.piston_diameter**2 / 4.0

    @property
    def cylinder_area_retract(self) -> float:
        """A_cl while the rod retracts (stroke −1): π (D_2² − D_1²) / 4 (m²), Eq. (9)."""
        return math.pi * (self.piston_diameter**2 - self.rod_diameter**2) / 4.0

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """The names of every parameter, in Table I order."""
        return tuple(f.name for f in dataclasses.fields(cls))

    def replace(self, **changes) -> FluidRollParams:
        """A copy with the given fields changed; unknown names raise ``ValueError`` listing the valid ones."""
        unknown = sorted(set(changes) - set(self.field_names()))
        if unknown:
            raise ValueError(
                f"unknown FluidRollParams field(s) {unknown}; valid fields: {', '.join(self.field_names())}"
            )
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """The parameters as a plain dict (for configs and JSON)."""
        return dataclasses.asdict(self)


_POSITIVE = frozenset(
    {
        "body_mass", "core_mass", "rod_mass",
        "body_radius", "pipe_radius", "core_diameter", "pipe_length", "screw_lead",
        "stroke_length", "injection_line_length",
        "rod_diameter", "piston_diameter", "injection_line_diameter",
        "fluid_density", "fluid_viscosity", "gravity", "screw_efficiency", "reynolds_min",
    }
)
_NON_NEGATIVE = frozenset(
    {"body_inertia", "bend_loss_coefficient", "drag_coefficient", "rod_friction", "expansion_loss_coefficient"}
)
_CHOICES = {"pipe_reynolds_speed": PIPE_REYNOLDS_SPEEDS, "head_loss": HEAD_LOSS_FORMS}


# -- the packed vector the compiled kernels read --------------------------------
# Indices into the float64 vector returned by `kernel_parameters`.
(
    P_BODY_MASS, P_CORE_MASS, P_BODY_RADIUS, P_PIPE_RADIUS, P_BODY_INERTIA, P_GRAVITY,
    P_CORE_DIAMETER, P_PIPE_LENGTH, P_BEND_LOSS, P_DRAG, P_DENSITY, P_VISCOSITY,
    P_SCREW_EFFICIENCY, P_SCREW_LEAD, P_STROKE_LENGTH, P_INJECTION_LINE_DIAMETER,
    P_INJECTION_LINE_LENGTH, P_EXPANSION_LOSS, P_INJECTION_PORT_ANGLE, P_INJECTION_LINE_HEIGHT,
    P_PIPE_PORT_HEIGHT, P_REYNOLDS_MIN, P_PUMP_REYNOLDS, P_FORCE_HEAD_LOSS,
    P_CORE_AREA, P_APPARENT_MASS, P_ROD_GAIN, P_AREA_EXTEND, P_AREA_RETRACT, P_INJECTION_AREA,
) = range(30)
N_KERNEL_PARAMETERS = 30


@functools.lru_cache(maxsize=256)
def kernel_parameters(params: FluidRollParams) -> np.ndarray:
    """Pack ``params`` (and its derived quantities) into the float64 vector the kernels read.

    The result is read-only and cached per parameter value.
    """
    p = params
    values = np.array(
        [
            p.body_mass, p.core_mass, p.body_radius, p.pipe_radius, p.body_inertia, p.gravity,
            p.core_diameter, p.pipe_length, p.bend_loss_coefficient, p.drag_coefficient,
            p.fluid_density, p.fluid_viscosity, p.screw_efficiency, p.screw_lead,
            p.stroke_length, p.injection_line_diameter, p.injection_line_length,
            p.expansion_loss_coefficient, p.injection_port_angle, p.injection_line_height,
            p.pipe_port_height, p.reynolds_min,
            1.0 if p.pipe_reynolds_speed == "pump" else 0.0,
            1.0 if p.head_loss == "force" else 0.0,
            p.core_area, p.apparent_core_mass, p.rod_acceleration_gain,
            p.cylinder_area_extend, p.cylinder_area_retract, p.injection_line_area,
        ],
        dtype=np.float64,
    )
    assert values.shape == (N_KERNEL_PARAMETERS,)
    values.setflags(write=False)
    return values
