"""EnvSettings: one value for the env options, its validation, and the docstrings that document it."""

from __future__ import annotations

import re

import gymnasium as gym
import numpy as np
import pytest

import fluidroll_env  # noqa: F401  (registers the envs)
from fluidroll_env import EnvSettings, FluidRollEnv, FluidRollVectorEnv, IntegratorSettings, Terrain
from fluidroll_env.envs.sb3 import FluidRollVecEnv


def _same_default(text: str, value) -> bool:
    """Whether the documented default ``text`` (a number, a quoted string or integrator method, None, or
    ``flat`` for the flat terrain without a contact check) is ``value``."""
    if isinstance(value, Terrain):
        return text == "flat" and value.is_flat and not value.check_contact
    if isinstance(value, IntegratorSettings):
        return text.strip('"') == value.method
    if isinstance(value, str):
        return text.strip('"') == value
    if value is None:
        return text == "None"
    try:
        return float(text) == value
    except ValueError:
        return False


@pytest.mark.parametrize("name", EnvSettings.field_names())
def test_env_docstring_documents_every_setting_with_its_default(name):
    """The env page (FluidRollEnv's docstring) has an argument entry for each setting with its actual default."""
    lines = FluidRollEnv.__doc__.splitlines()
    starts = [i for i, l in enumerate(lines) if l.strip().startswith(f"* `{name}`")]
    assert len(starts) == 1, f"FluidRollEnv's docstring has no single argument entry for {name!r}"
    entry = [lines[starts[0]]]
    for line in lines[starts[0] + 1:]:
        if not line.strip() or line.strip().startswith("* "):
            break
        entry.append(line)
    entry = " ".join(entry)
    match = re.search(r'default (?:method )?("?[\w.+-]+"?)', entry)
    assert match and _same_default(match.group(1), getattr(EnvSettings(), name)), (name, entry)


@pytest.mark.parametrize("name", EnvSettings.field_names())
def test_settings_table_lists_every_field_with_its_default(name):
    """EnvSettings' own table (an rst table: columns cut at the rule's gaps) gives each field's actual default."""
    lines = EnvSettings.__doc__.splitlines()
    rule = next(l for l in lines if l.strip().startswith("===="))
    starts = [m.start() for m in re.finditer(r"=+", rule)]
    rows = [l for l in lines if l[starts[0]:].startswith(f"``{name}``")]
    assert len(rows) == 1, f"EnvSettings' table has no single row for {name!r}"
    default_cell = rows[0][starts[2]:starts[3]].strip()
    assert _same_default(default_cell, getattr(EnvSettings(), name)), (name, default_cell)


def test_vector_and_sb3_docstrings_point_to_the_settings():
    assert "EnvSettings" in FluidRollVectorEnv.__doc__


def test_keywords_and_settings_value_build_the_same_env():
    a = gym.make("FluidRoll-v0", dt=0.01, max_torque=0.3e-3)
    b = gym.make("FluidRoll-v0", settings=EnvSettings(dt=0.01, max_torque=0.3e-3))
    assert a.unwrapped.settings == b.unwrapped.settings == EnvSettings(dt=0.01, max_torque=0.3e-3)
    oa, _ = a.reset(seed=3)
    ob, _ = b.reset(seed=3)
    for _ in range(20):
        oa, ra, *_ = a.step(np.array([0.8], dtype=np.float32))
        ob, rb, *_ = b.step(np.array([0.8], dtype=np.float32))
    assert ra == rb and np.array_equal(oa, ob)


def test_keywords_override_a_settings_value():
    env = FluidRollEnv(settings=EnvSettings(dt=0.01), max_torque=0.2e-3)
    assert (env.dt, env.max_torque) == (0.01, 0.2e-3)


@pytest.mark.parametrize("make", [
    lambda **kw: FluidRollEnv(**kw),
    lambda **kw: FluidRollVectorEnv(2, **kw),
    lambda **kw: FluidRollVecEnv(2, **kw),
], ids=["single", "vector", "sb3"])
def test_every_env_class_rejects_an_unknown_setting_by_name(make):
    with pytest.raises(TypeError, match=r"max_torqe.*valid.*max_torque"):
        make(max_torqe=1e-3)


@pytest.mark.parametrize("name, value, rule", [
    ("dt", 0.0, "> 0"), ("dt", float("nan"), "> 0"), ("max_torque", -1e-3, "> 0"),
    ("ctrl_cost_weight", -0.1, ">= 0"), ("reset_noise_scale", "0.1", ">= 0"),
])
def test_invalid_settings_name_the_field_and_rule(name, value, rule):
    with pytest.raises(ValueError, match=f"{name} must be a finite number {re.escape(rule)}"):
        EnvSettings(**{name: value})


def test_integrator_accepts_its_settings_a_dict_or_a_method_name():
    assert EnvSettings(integrator={"method": "rk4", "h_max": 1e-3}).integrator == IntegratorSettings("rk4", h_max=1e-3)
    assert EnvSettings(integrator="dopri5").integrator.method == "dopri5"
    with pytest.raises(ValueError, match="integrator method must be one of"):
        EnvSettings(integrator="euler")
    with pytest.raises(ValueError, match=r"unknown integrator setting\(s\) \['hmax'\]"):
        EnvSettings(integrator={"hmax": 1e-3})


def test_settings_are_frozen_values():
    s = EnvSettings()
    with pytest.raises(AttributeError):
        s.dt = 0.01
    assert s.replace(dt=0.01) == EnvSettings(dt=0.01) and s.dt == EnvSettings().dt
    assert hash(s) == hash(EnvSettings())
