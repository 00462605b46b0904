"""FluidRollParams: the Table I defaults and every validation rule of docs/model.md §7."""

from __future__ import annotations

import dataclasses
import math

import gymnasium as gym
import numpy as np
import pytest

from fluidroll_env import FluidRollParams

# docs/model.md §7, Table I, in the same order.
TABLE_I = {
    "body_mass": 1.0,
    "core_mass": 0.25,
    "body_radius": 0.145,
    "pipe_radius": 0.131,
    "body_inertia": 0.0140,
    "gravity": 9.8,
    "core_diameter": 0.028,
    "pipe_length": 0.411,
    "bend_loss_coefficient": 0.2,
    "drag_coefficient": 0.8,
    "fluid_density": 1000.0,
    "fluid_viscosity": 1.81e-3,
    "rod_mass": 0.2,
    "rod_friction": 0.75,
    "screw_efficiency": 0.96,
    "screw_lead": 0.007,
    "stroke_length": 0.05,
    "rod_diameter": 0.0047,
    "piston_diameter": 0.0097,
    "injection_line_diameter": 0.00635,
    "injection_line_length": 0.145,
    "expansion_loss_coefficient": 0.9,
    "injection_port_angle": math.radians(10.0),
    "injection_line_height": 0.0,
    "pipe_port_height": 0.0,
    "reynolds_min": 1.0,
    "pipe_reynolds_speed": "core",
    "head_loss": "paper",
}
SWITCHES = {"pipe_reynolds_speed": ("core", "pump"), "head_loss": ("paper", "force")}
NUMERIC_FIELDS = [name for name in TABLE_I if name not in SWITCHES]

# Must be > 0: masses, lengths, diameters, density, viscosity, gravity (§7); η > 0; Re_min > 0 (docstring).
POSITIVE = [
    "body_mass", "core_mass", "rod_mass",
    "body_radius", "pipe_radius", "core_diameter", "pipe_length", "screw_lead", "stroke_length",
    "injection_line_length",
    "rod_diameter", "piston_diameter", "injection_line_diameter",
    "fluid_density", "fluid_viscosity", "gravity", "screw_efficiency", "reynolds_min",
]
# Must be >= 0: the inertia, the loss and friction coefficients (docstring).
NON_NEGATIVE = [
    "body_inertia", "bend_loss_coefficient", "drag_coefficient", "rod_friction", "expansion_loss_coefficient",
]


def raises_naming(field, **values):
    """Building FluidRollParams(**values) raises ValueError and the message names ``field``."""
    with pytest.raises(ValueError) as excinfo:
        FluidRollParams(**values)
    assert field in str(excinfo.value), str(excinfo.value)
    return str(excinfo.value)


def test_defaults_are_table_one():
    """Every default equals Table I of docs/model.md §7, and the field list is exactly Table I's."""
    p = FluidRollParams()
    assert FluidRollParams.field_names() == tuple(TABLE_I)
    for name, value in TABLE_I.items():
        assert getattr(p, name) == (value if isinstance(value, str) else pytest.approx(value, rel=1e-12)), name
    assert round(p.injection_port_angle, 5) == 0.17453


def test_derived_quantities():
    """A_c = π(R − r)², v_c = 4π(R − r)³/3 and m' = m_c − ρ_f v_c ≈ 0.2385 kg at the defaults."""
    p = FluidRollParams()
    assert p.core_area == pytest.approx(math.pi * 0.014**2, rel=1e-12)
    assert p.core_volume == pytest.approx(4.0 * math.pi * 0.014**3 / 3.0, rel=1e-12)
    assert round(p.apparent_core_mass, 4) == 0.2385
    heavy = p.replace(core_mass=0.3)
    assert heavy.apparent_core_mass == pytest.approx(0.3 - 1000.0 * 4.0 * math.pi * 0.014**3 / 3.0, rel=1e-12)


@pytest.mark.parametrize("field", POSITIVE)
@pytest.mark.parametrize("value", [0.0, -1e-3], ids=["zero", "negative"])
def test_positive_fields_reject_non_positive(field, value):
    """Masses, lengths, diameters, density, viscosity, gravity, η and Re_min must be > 0."""
    raises_naming(field, **{field: value})


@pytest.mark.parametrize("field", NON_NEGATIVE)
def test_non_negative_fields(field):
    """The inertia, loss and friction coefficients may be 0 but not negative."""
    assert getattr(FluidRollParams(**{field: 0.0}), field) == 0.0
    raises_naming(field, **{field: -1e-6})


@pytest.mark.parametrize("pipe_radius", [0.145, 0.2], ids=["equal", "larger"])
def test_pipe_radius_below_body_radius(pipe_radius):
    """0 < r < R: a pipe radius equal to or above the body radius is rejected."""
    message = raises_naming("pipe_radius", pipe_radius=pipe_radius)
    assert "body_radius" in message
    raises_naming("body_radius", body_radius=0.1)  # now r = 0.131 > R


@pytest.mark.parametrize("rod_diameter", [0.0097, 0.01], ids=["equal", "larger"])
def test_rod_diameter_below_piston_diameter(rod_diameter):
    """D_1 < D_2: a rod as wide as the piston or wider is rejected."""
    message = raises_naming("rod_diameter", rod_diameter=rod_diameter)
    assert "piston_diameter" in message
    raises_naming("piston_diameter", piston_diameter=0.004)


def test_screw_efficiency_at_most_one():
    """0 < η ≤ 1: η = 1 is accepted, η > 1 is rejected."""
    assert FluidRollParams(screw_efficiency=1.0).screw_efficiency == 1.0
    raises_naming("screw_efficiency", screw_efficiency=1.01)


@pytest.mark.parametrize("core_mass", [0.011, 0.005], ids=["just-floats", "floats"])
def test_core_must_sink(core_mass):
    """m' > 0: a core lighter than the fluid it displaces (ρ_f v_c ≈ 0.0115 kg) is rejected."""
    raises_naming("core_mass", core_mass=core_mass)
    assert FluidRollParams(core_mass=0.012).apparent_core_mass > 0


def test_core_must_sink_in_a_denser_fluid():
    """m' > 0 also fails when the fluid is dense enough to float the default core."""
    with pytest.raises(ValueError):
        FluidRollParams(fluid_density=25000.0)


@pytest.mark.parametrize("field", NUMERIC_FIELDS)
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf], ids=["nan", "inf", "-inf"])
def test_non_finite_values_rejected(field, value):
    """Every number must be finite: NaN and ±inf are rejected for every numeric field."""
    raises_naming(field, **{field: value})


@pytest.mark.parametrize("field", NUMERIC_FIELDS)
@pytest.mark.parametrize("value", ["0.1", None, True, 1 + 0j, [0.1]], ids=["str", "None", "bool", "complex", "list"])
def test_wrong_types_rejected(field, value):
    """A numeric field given a string, None, a bool, a complex or a list raises ValueError naming it."""
    raises_naming(field, **{field: value})


def test_integers_and_numpy_scalars_accepted():
    """Python ints and numpy scalars are accepted as numbers and stored as floats."""
    p = FluidRollParams(body_mass=2, core_mass=np.float32(0.25), rod_mass=np.int64(1))
    assert p.body_mass == 2.0 and type(p.body_mass) is float
    assert type(p.core_mass) is float and type(p.rod_mass) is float


@pytest.mark.parametrize("field", list(SWITCHES))
@pytest.mark.parametrize("value", ["Core", "", "literal", None, 1], ids=["case", "empty", "other", "None", "int"])
def test_bad_switch_values_rejected(field, value):
    """The two model switches accept only their listed values."""
    raises_naming(field, **{field: value})


@pytest.mark.parametrize("field", list(SWITCHES))
def test_switch_values_accepted(field):
    """Each listed value of a model switch is accepted."""
    for value in SWITCHES[field]:
        assert getattr(FluidRollParams(**{field: value}), field) == value


def test_replace_unknown_field():
    """`.replace(...)` with an unknown field raises ValueError naming it and listing the valid fields."""
    with pytest.raises(ValueError) as excinfo:
        FluidRollParams().replace(core_mas=0.3)
    message = str(excinfo.value)
    assert "core_mas" in message and "core_mass" in message and "head_loss" in message


def test_replace_validates_and_copies():
    """`.replace(...)` returns a validated copy and leaves the original as it was."""
    p = FluidRollParams()
    q = p.replace(core_mass=0.3, head_loss="force")
    assert (q.core_mass, q.head_loss) == (0.3, "force")
    assert (p.core_mass, p.head_loss) == (0.25, "paper")
    with pytest.raises(ValueError, match="core_mass"):
        p.replace(core_mass=-1.0)
    with pytest.raises(ValueError, match="pipe_radius"):
        dataclasses.replace(p, pipe_radius=1.0)


def test_params_are_frozen():
    """FluidRollParams is a frozen value: assigning a field fails."""
    p = FluidRollParams()
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.core_mass = 0.3  # type: ignore[misc]
    assert p == FluidRollParams() and hash(p) == hash(FluidRollParams())


@pytest.mark.parametrize(
    ("params", "field"),
    [({"core_mas": 0.3}, "core_mas"), ({"core_mass": -1.0}, "core_mass"), ({"head_loss": "x"}, "head_loss")],
    ids=["unknown", "bad-value", "bad-switch"],
)
def test_env_rejects_bad_params(params, field):
    """gym.make with a bad params mapping raises ValueError naming the field."""
    with pytest.raises(ValueError) as excinfo:
        gym.make("FluidRoll-v0", params=params)
    assert field in str(excinfo.value)
