"""Physical parameters of the fluid-actuated rolling robot (the paper's Table I).

`FluidRollParams` is a frozen value: build one, override fields with
``dataclasses.replace`` (or keyword arguments), and pass it explicitly to every
core call. Quantities derived from the parameters (areas, the apparent core
mass, the rod's acceleration gain) are computed properties, never stored, so
they can never go stale when a field is overridden.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..util.atomic import write_json, write_text

__all__ = [
    "FluidRollParams", "randomization_ranges", "randomize_range", "drawn_params", "STANDARD_RANDOMIZATION",
    "MODEL_SWITCHES", "PARAMS_FILE_SCHEMA", "PARAMS_FILE_SUFFIXES", "field_limits", "FIELD_UNITS",
]

PARAMS_FILE_SCHEMA = "fluidroll-params/1"
"""The ``schema`` entry of a parameter file written by `FluidRollParams.to_file`."""
PARAMS_FILE_SUFFIXES = (".json", ".yml", ".yaml")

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

    Parameter files: `to_file` writes every field to a JSON (``.json``) or YAML (``.yml``,
    ``.yaml``; needs pyyaml) file, `from_file` reads one back (see `from_file` for the format).
    A file path is accepted wherever params are (``gym.make("FluidRoll-v0", params="fit.json")``).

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
        for name in _FIELD_NAMES:
            value = getattr(self, name)
            if name in MODEL_SWITCHES:
                if not isinstance(value, str) or value not in MODEL_SWITCHES[name]:
                    raise ValueError(
                        f"FluidRollParams.{name} must be one of {MODEL_SWITCHES[name]}, got {value!r}"
                    )
                continue
            if type(value) is not float:  # plain floats (the common case, and every randomised draw) pass at once
                if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
                    raise ValueError(f"FluidRollParams.{name} must be a real number, got {value!r}")
                # Store plain floats so that params hash, compare and serialise predictably.
                object.__setattr__(self, name, float(value))
            if not math.isfinite(value):
                raise ValueError(f"FluidRollParams.{name} must be finite, got {value!r}")
            if name in _POSITIVE and not value > 0:
                raise ValueError(f"FluidRollParams.{name} must be > 0, got {value!r}")
            if name in _NON_NEGATIVE and not value >= 0:
                raise ValueError(f"FluidRollParams.{name} must be >= 0, got {value!r}")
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
                "FluidRollParams.core_mass must exceed the fluid it displaces, fluid_density·4π(R − r)³/3 = "
                f"{self.fluid_density * self.core_volume:.6g} kg (body_radius R, pipe_radius r), so that the core "
                f"sinks (apparent mass m' > 0); got core_mass={self.core_mass!r}, "
                f"fluid_density={self.fluid_density!r}"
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
        return _FIELD_NAMES

    def replace(self, **changes) -> FluidRollParams:
        """A copy with the given fields changed; unknown names raise ``ValueError`` listing the valid ones."""
        unknown = sorted(set(changes).difference(_FIELD_NAMES))
        if unknown:
            raise ValueError(
                f"unknown FluidRollParams field(s) {unknown}; valid fields: {', '.join(self.field_names())}"
            )
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """The parameters as a plain dict (for configs and JSON)."""
        return dataclasses.asdict(self)

    @classmethod
    def coerce(cls, params) -> FluidRollParams:
        """A `FluidRollParams` from itself, a mapping of field overrides, a parameter file's path, or None."""
        if params is None:
            return cls()
        if isinstance(params, cls):
            return params
        if isinstance(params, Mapping):
            return cls().replace(**dict(params))
        if isinstance(params, (str, os.PathLike)):
            return cls.from_file(params)
        raise ValueError(f"params must be a FluidRollParams, a mapping of its fields or a parameter file's path, "
                         f"got {type(params).__name__}")

    # -- parameter files -------------------------------------------------------------------
    def to_file(self, path: str | os.PathLike, metadata: Mapping | None = None) -> None:
        """Write every field to ``path`` (JSON for ``.json``, YAML for ``.yml``/``.yaml``), atomically.

        The file holds ``{"schema": "fluidroll-params/1", "params": {field: value, ...}}`` and, if
        given, ``"metadata"``: free-form information (where the values come from) that
        `from_file` ignores. Raises ``ValueError`` for another extension, or YAML without pyyaml.
        """
        path = os.fspath(path)
        suffix = _params_file_suffix(path)
        data = {"schema": PARAMS_FILE_SCHEMA, "params": self.to_dict()}
        if metadata:
            data["metadata"] = dict(metadata)
        if suffix == ".json":
            write_json(path, data, allow_nan=False)
        else:
            write_text(path, _yaml_module(path).safe_dump(data, sort_keys=False, allow_unicode=True))

    @classmethod
    def from_file(cls, path: str | os.PathLike) -> FluidRollParams:
        """Read a parameter file (JSON for ``.json``, YAML for ``.yml``/``.yaml``).

        The file is a mapping: either the form `to_file` writes (``schema``, ``params`` and an
        optional ``metadata``, which is ignored), or simply ``field: value`` pairs. Fields it
        does not name keep their Table I defaults. Raises a one-line ``ValueError`` naming the
        file for a missing or unreadable file, a syntax error (with its line), an unknown field
        or an invalid value.
        """
        path = os.fspath(path)
        suffix = _params_file_suffix(path)
        try:
            with open(path, encoding="utf-8") as f:
                text = f.read()
        except FileNotFoundError:
            raise ValueError(f"params file {path}: no such file") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise ValueError(f"params file {path} cannot be read: {exc}") from None
        if suffix == ".json":
            try:
                data = json.loads(text)
            except json.JSONDecodeError as exc:
                raise ValueError(f"params file {path}, line {exc.lineno}, column {exc.colno}: not valid JSON: "
                                 f"{exc.msg}") from None
        else:
            yaml = _yaml_module(path)
            try:
                data = yaml.safe_load(text)
            except yaml.YAMLError as exc:
                mark = getattr(exc, "problem_mark", None)
                where = f", line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
                problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
                raise ValueError(f"params file {path}{where}: not valid YAML: {problem}") from None
        if not isinstance(data, Mapping):
            raise ValueError(f"params file {path} must hold a mapping of parameter names to values, "
                             f"got {type(data).__name__}")
        if "params" in data or "schema" in data:
            extra = sorted(set(data) - {"schema", "params", "metadata"})
            if data.get("schema", PARAMS_FILE_SCHEMA) != PARAMS_FILE_SCHEMA:
                raise ValueError(f"params file {path}: schema {data['schema']!r} is not {PARAMS_FILE_SCHEMA!r}")
            if extra:
                raise ValueError(f"params file {path}: unknown entries {extra}; a file holds schema, params and "
                                 "metadata")
            data = data.get("params")
            if not isinstance(data, Mapping):
                raise ValueError(f"params file {path}: 'params' must be a mapping of parameter names to values")
        try:
            return cls().replace(**{str(k): v for k, v in data.items()})
        except ValueError as exc:
            raise ValueError(f"params file {path}: {exc}") from None


_FIELD_NAMES = tuple(f.name for f in dataclasses.fields(FluidRollParams))

STANDARD_RANDOMIZATION = {
    "body_mass": 0.1,
    "core_mass": 0.1,
    "rod_mass": 0.1,
    "fluid_viscosity": 0.1,
    "screw_efficiency": 0.1,
}
"""The ready ±10 % randomisation (``randomize="standard"``): the masses, the viscosity and the
efficiency of the motor's ball screw, each drawn uniformly within ±10 % of its nominal value
(the efficiency capped at its limit, 1)."""


def randomization_ranges(spec, params: FluidRollParams, others: tuple[str, ...] = ()
                         ) -> tuple[tuple[str, float, float], ...]:
    """Validate a domain-randomisation spec; returns ``((field, low, high), ...)`` sorted by field.

    ``spec`` is None (no randomisation), ``"standard"`` (`STANDARD_RANDOMIZATION`), or a mapping
    from `FluidRollParams` field names to either a ``(low, high)`` pair of absolute values or a
    number f in [0, 1), meaning ±f relative to the nominal value in ``params``. Names in
    ``others`` (the env settings that can be drawn too) are left to their own validation.
    Raises ``ValueError`` naming the field for an unknown name or a range that yields invalid
    parameters.
    """
    if spec is None:
        return ()
    if isinstance(spec, str):
        if spec != "standard":
            raise ValueError(f'randomize must be None, "standard" or a dict of field ranges, got {spec!r}')
        spec = STANDARD_RANDOMIZATION
    if not isinstance(spec, dict):
        raise ValueError(f"randomize must be a dict mapping parameter names to ranges, got {type(spec).__name__}")
    numeric = [name for name in FluidRollParams.field_names() if name not in MODEL_SWITCHES]
    ranges = []
    for name in sorted(spec):
        if name in others:
            continue
        if name not in numeric:
            raise ValueError(f"randomize: unknown parameter {name!r}; valid parameters: "
                             f"{', '.join([*numeric, *others])}")
        low, high = randomize_range(name, spec[name], getattr(params, name))
        if name == "screw_efficiency":
            high = min(high, 1.0)
        for bound in (low, high):
            try:
                params.replace(**{name: bound})
            except ValueError as exc:
                raise ValueError(
                    f"randomize[{name!r}] range ({low:g}, {high:g}) gives invalid parameters: {exc}"
                ) from None
        ranges.append((name, low, high))
    _check_corners(ranges, params)
    return tuple(ranges)


def randomize_range(name: str, value, nominal: float) -> tuple[float, float]:
    """The ``(low, high)`` range of one ``randomize`` entry: a ``(low, high)`` pair, or a relative half-width
    f in [0, 1) around ``nominal`` (low ≤ high either way). Raises ``ValueError`` naming ``name``."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        if not (math.isfinite(value) and 0 <= value < 1):
            raise ValueError(f"randomize[{name!r}]: a relative range must be in [0, 1), got {value!r}")
        low, high = nominal * (1 - value), nominal * (1 + value)
        return min(low, high), max(low, high)
    try:
        low, high = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"randomize[{name!r}] must be (low, high) or a relative half-width, got {value!r}") from None
    if not (math.isfinite(low) and math.isfinite(high) and low <= high):
        raise ValueError(f"randomize[{name!r}] must be finite with low <= high, got {value!r}")
    return low, high


_COUPLED = ("body_radius", "pipe_radius", "rod_diameter", "piston_diameter", "core_mass", "fluid_density")
"""The fields of the rules that tie several together (r < R, D_1 < D_2, m' > 0)."""


def _check_corners(ranges, params: FluidRollParams) -> None:
    """Every draw from the box of ``ranges`` is valid: each rule holds on a field's whole range when it holds at
    its ends, and the rules that tie fields together are monotone in each, so the box's corners decide."""
    coupled = [(name, low, high) for name, low, high in ranges if name in _COUPLED]
    for corner in itertools.product(*[(low, high) for _, low, high in coupled]):
        values = dict(zip([name for name, _, _ in coupled], corner))
        try:
            params.replace(**values)
        except ValueError as exc:
            raise ValueError(f"randomize: the ranges of {', '.join(values)} allow invalid parameters, e.g. "
                             f"{values}: {exc}") from None


def drawn_params(params: FluidRollParams, values: dict) -> FluidRollParams:
    """``params`` with the fields in ``values`` changed to floats drawn within ranges `randomization_ranges`
    accepted (so valid by construction, and not validated again: this is the per-episode path of ``randomize``)."""
    out = object.__new__(type(params))
    out.__dict__.update(params.__dict__, **values)  # a frozen dataclass: no __init__, no validation
    return out


def field_limits(name: str, params: FluidRollParams | None = None) -> tuple[float, float]:
    """The interval ``(low, high)`` of values of field ``name`` that the validation rules allow.

    The other fields are held at their values in ``params`` (default: Table I). The limits
    themselves may be excluded: a value must be > 0 for a positive field, r < R, D_1 < D_2 and
    the core must sink (m' > 0); η ≤ 1 and the ≥ 0 fields include their limit. Used as the
    bounds of a parameter fit. Raises ``ValueError`` for an unknown field or a model switch.
    """
    p = FluidRollParams() if params is None else params
    if name in MODEL_SWITCHES or name not in FluidRollParams.field_names():
        numeric = [n for n in FluidRollParams.field_names() if n not in MODEL_SWITCHES]
        raise ValueError(f"{name!r} is not a numeric FluidRollParams field; numeric fields: {', '.join(numeric)}")
    low, high = -math.inf, math.inf
    if name in _POSITIVE or name in _NON_NEGATIVE:
        low = 0.0
    # the core's radius R − r at which it would just float (m' = 0): 4π ρ (R − r)³ / 3 = m_c
    float_gap = (3.0 * p.core_mass / (4.0 * math.pi * p.fluid_density)) ** (1.0 / 3.0)
    if name == "screw_efficiency":
        high = 1.0
    elif name == "pipe_radius":
        low, high = max(low, p.body_radius - float_gap), p.body_radius
    elif name == "body_radius":
        low, high = max(low, p.pipe_radius), p.pipe_radius + float_gap
    elif name == "rod_diameter":
        high = p.piston_diameter
    elif name == "piston_diameter":
        low = max(low, p.rod_diameter)
    elif name == "core_mass":
        low = max(low, p.fluid_density * p.core_volume)
    elif name == "fluid_density":
        high = p.core_mass / p.core_volume
    return low, high


def _params_file_suffix(path: str) -> str:
    suffix = os.path.splitext(path)[1].lower()
    if suffix not in PARAMS_FILE_SUFFIXES:
        raise ValueError(f"params file {path}: the name must end in {', '.join(PARAMS_FILE_SUFFIXES)} "
                         "(JSON or YAML)")
    return suffix


def _yaml_module(path: str):
    try:
        import yaml
    except ImportError:
        raise ValueError(f"params file {path}: YAML files need pyyaml (pip install pyyaml); or use .json") from None
    return yaml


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
FIELD_UNITS = {
    "body_mass": "kg", "core_mass": "kg", "body_radius": "m", "pipe_radius": "m", "body_inertia": "kg·m²",
    "gravity": "m/s²", "core_diameter": "m", "pipe_length": "m", "bend_loss_coefficient": "–",
    "drag_coefficient": "–", "fluid_density": "kg/m³", "fluid_viscosity": "kg/(m·s)", "rod_mass": "kg",
    "rod_friction": "–", "screw_efficiency": "–", "screw_lead": "m", "stroke_length": "m", "rod_diameter": "m",
    "piston_diameter": "m", "injection_line_diameter": "m", "injection_line_length": "m",
    "expansion_loss_coefficient": "–", "injection_port_angle": "rad", "injection_line_height": "m",
    "pipe_port_height": "m", "reynolds_min": "–", "pipe_reynolds_speed": "–", "head_loss": "–",
}
"""The unit of every field (as in the class docstring's table)."""
MODEL_SWITCHES = {"pipe_reynolds_speed": PIPE_REYNOLDS_SPEEDS, "head_loss": HEAD_LOSS_FORMS}
"""The fields that choose a model variant (not numbers), with their values."""
