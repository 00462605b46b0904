"""FluidRollParams: the Table I defaults and every validation rule of docs/model.md §7."""

from __future__ import annotations

import dataclasses
import json
import math
import os

import gymnasium as gym
import numpy as np
import pytest

from fluidroll_env import FluidRollParams
from fluidroll_env.physics.params import field_limits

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


# -- parameter files ----------------------------------------------------------------------------------

FITTED = {"drag_coefficient": 0.96, "screw_efficiency": 0.864, "injection_line_height": 0.01, "head_loss": "force"}


@pytest.mark.parametrize("suffix", [".json", ".yml", ".yaml"])
def test_params_file_round_trip(tmp_path, suffix):
    """to_file writes every field; from_file reads back the same value, whatever the format."""
    p = FluidRollParams(**FITTED)
    path = tmp_path / f"robot{suffix}"
    p.to_file(path, metadata={"source": "a test"})
    assert FluidRollParams.from_file(path) == p
    assert FluidRollParams.from_file(str(path)) == p
    assert not [f for f in os.listdir(tmp_path) if f.endswith(".tmp")]  # written atomically


def test_params_file_json_content(tmp_path):
    """The JSON file holds the schema, every field by name and the metadata."""
    path = tmp_path / "robot.json"
    FluidRollParams(**FITTED).to_file(path, metadata={"fitted": ["drag_coefficient"]})
    data = json.loads(path.read_text())
    assert data["schema"] == "fluidroll-params/1"
    assert data["params"] == {**TABLE_I, **FITTED}
    assert data["metadata"] == {"fitted": ["drag_coefficient"]}


def test_params_file_may_name_only_some_fields(tmp_path):
    """A hand-written file of field: value pairs overrides those fields; the others keep Table I."""
    path = tmp_path / "robot.yml"
    path.write_text("core_mass: 0.3\npipe_reynolds_speed: pump\n")
    p = FluidRollParams.from_file(path)
    assert p == FluidRollParams(core_mass=0.3, pipe_reynolds_speed="pump")


def test_params_file_reaches_the_env(tmp_path):
    """A parameter file's path is accepted wherever params are: gym.make builds the robot it describes."""
    path = tmp_path / "robot.json"
    FluidRollParams(**FITTED).to_file(path)
    env = gym.make("FluidRoll-v0", params=str(path))
    assert env.unwrapped.core.sim.params == FluidRollParams(**FITTED)
    env.close()


@pytest.mark.parametrize(
    ("name", "text", "expected"),
    [
        ("missing.json", None, "no such file"),
        ("robot.txt", "core_mass: 0.3", "must end in"),
        ("robot.json", '{"core_mass": 0.3,\n "rod_mass": }', "line 2, column"),
        ("robot.yml", "core_mass: [0.3\n", "not valid YAML"),
        ("robot.json", "[0.3]", "mapping"),
        ("robot.json", '{"core_mas": 0.3}', "core_mas"),
        ("robot.json", '{"core_mass": -1}', "core_mass must be > 0"),
        ("robot.json", '{"core_mass": NaN}', "core_mass must be finite"),
        ("robot.json", '{"schema": "fluidroll-params/9", "params": {}}', "schema"),
        ("robot.json", '{"schema": "fluidroll-params/1", "params": {}, "notes": 1}', "notes"),
    ],
    ids=["missing", "suffix", "json-syntax", "yaml-syntax", "not-mapping", "unknown", "invalid", "nan", "schema",
         "extra-entry"],
)
def test_bad_params_files_get_one_line_errors(tmp_path, name, text, expected):
    """A bad parameter file raises a one-line ValueError that names the file and what is wrong."""
    path = tmp_path / name
    if text is not None:
        path.write_text(text)
    with pytest.raises(ValueError) as excinfo:
        FluidRollParams.from_file(path)
    message = str(excinfo.value)
    assert str(path) in message and expected in message and "\n" not in message, message


@pytest.mark.parametrize("field", NUMERIC_FIELDS)
def test_field_limits_are_the_validation_rules(field):
    """Just inside the limits of field_limits a value is valid; just outside (or on an excluded limit) not."""
    low, high = field_limits(field)
    nominal = TABLE_I[field]
    assert low <= nominal <= high
    for limit, side in ((low, -1), (high, 1)):
        if not math.isfinite(limit):
            continue
        inside = limit - side * 1e-9 * max(abs(limit), 1.0)
        outside = limit + side * 1e-6 * max(abs(limit), 1.0)
        FluidRollParams(**{field: inside})
        with pytest.raises(ValueError):
            FluidRollParams(**{field: outside})


def test_field_limits_follow_the_other_fields():
    """The coupled rules use the other fields' values: r < R, m_c above the displaced fluid's mass."""
    p = FluidRollParams(body_radius=0.15)
    assert field_limits("pipe_radius", p)[1] == 0.15
    assert field_limits("core_mass", FluidRollParams(fluid_density=2000.0))[0] == pytest.approx(
        2000.0 * 4.0 * math.pi * 0.014**3 / 3.0)
    with pytest.raises(ValueError, match="head_loss"):
        field_limits("head_loss")


def test_field_units_name_every_field():
    """FIELD_UNITS gives a unit to every field, the same as the class docstring's table."""
    from fluidroll_env.physics.params import FIELD_UNITS

    assert list(FIELD_UNITS) == list(FluidRollParams.field_names())
    doc = FluidRollParams.__doc__
    for name, unit in FIELD_UNITS.items():
        line = next(line for line in doc.splitlines() if line.strip().startswith(f"``{name}``"))
        assert f" {unit} " in line, (name, unit, line)
